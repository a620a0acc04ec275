"""Agents for the evaluation protocol: the contract, loading by spec, the reference agents.

An agent is any object with ``act(observation) -> action``. Optional:

* ``reset()`` or ``reset(seed=...)``: called at every episode start; an agent
  that accepts ``seed`` gets the episode's *agent seed* (derived by the
  protocol apart from the env's reset seed, so it says nothing about the
  layout), so a stochastic agent can be made reproducible (``langgoal
  leaderboard verify`` needs that);
* ``bind(env)``: called once with the env as made by ``gymnasium.make``
  before its episodes, only when the agent is run *privileged*. Privilege is
  how an agent is run, never what it says of itself: the built-in ``oracle`` is
  declared privileged (:data:`PRIVILEGED`), any other agent only when asked for
  (``langgoal evaluate --privileged``, ``privileged=True``), and then it runs in
  the evaluator's process and its submission is marked privileged. Every other
  agent plays from a worker process of its own that gets only observations
  (:mod:`langgoal_envs.evaluation.agent_process`); one that has ``bind`` there
  is refused, as it would never be handed the env;
* ``act_batch(observations, starts=None) -> actions``: actions for a batch
  (arrays stacked, ``"mission"`` a list of strings, as a Gymnasium vector env
  gives them; ``starts`` marks the rows that begin an episode). An agent that
  has it plays KGW envs in lockstep groups of
  :data:`~langgoal_envs.evaluation.runner.LOCKSTEP` episodes side by side, one
  batch per step (a batched net is many times faster so): each row's action
  must depend only on that row's episode, and ``reset()`` is called once per
  group, without a seed, unless the agent has ``reset_rows``;
* ``reset_rows(seeds)``: called instead of ``reset()`` at the start of each
  lockstep group with each row's agent seed (``None`` for a row without an
  episode), so a stochastic batched agent draws for each row as it would in
  that episode alone (:class:`RandomAgent` does). An agent whose randomness
  needs each episode's agent seed and has no ``reset_rows`` sets
  ``lockstep = False`` and is played one episode at a time, as is a privileged
  agent with ``bind`` (:func:`plays_lockstep`).

An agent spec is a registered name, ``"package.module:factory"`` or
``"path/to/file.py:factory"``. A module is looked for where Python looks, and
then in the current folder (so ``myagent:make`` works from the folder that
holds ``myagent.py``, as ``python -m`` would find it); a file is loaded as a
module of its own, with its folder searched for its own imports. A factory
is a callable returning an agent (a class works). It is called with the
keyword arguments it declares among ``env_id``, ``observation_space``,
``action_space``, ``training_seed`` (all of them if it takes ``**kwargs``),
plus the user's ``agent_kwargs``; this way one spec serves every env and
every training seed (e.g. by loading that seed's checkpoint).

Registered names: the built-ins ``random`` and ``oracle``, and every entry
point of the group ``langgoal.agents`` (``name = "module:factory"``), so
packages (e.g. the baselines) add agents without this package importing them.
"""

from __future__ import annotations

import copy
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

ENTRY_POINT_GROUP = "langgoal.agents"
#: Built-in agents: name -> factory spec.
BUILTIN: dict[str, str] = {
    "random": "langgoal_envs.agents:RandomAgent",
    "oracle": "langgoal_envs.agents:oracle",
}
OFFERED_KWARGS = ("env_id", "observation_space", "action_space", "training_seed")
#: This project's packages: their factories are ours (:func:`is_ours`).
OUR_PACKAGES = ("langgoal_envs", "langgoal_baselines")
#: Factories declared privileged: run in the evaluator's process and handed the env (``bind``).
PRIVILEGED: frozenset[str] = frozenset({BUILTIN["oracle"]})


class RandomAgent:
    """Uniformly random actions from the action space, reseeded with each episode's agent seed.

    Batched (``act_batch``), each row draws from its own copy of the space seeded with that
    row's agent seed (``reset_rows``), so an episode gets the actions it gets played alone.
    """

    def __init__(self, action_space: gym.Space) -> None:
        self.action_space = action_space
        self.rows: list[gym.Space] = []
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: reseed the space with its agent seed."""
        self.action_space.seed(seed)

    def act(self, observation: Any) -> Any:
        """A uniformly random action."""
        return self._sample(self.action_space)

    def reset_rows(self, seeds: Sequence[int | None]) -> None:
        """Start a lockstep group: row ``r`` draws as :meth:`act` would after ``reset(seed=seeds[r])``."""
        if len(self.rows) != len(seeds):  # copies made once per batch width; seed() replaces their generators
            self.rows = [copy.deepcopy(self.action_space) for _ in seeds]
        for space, seed in zip(self.rows, seeds):
            space.seed(seed)

    def act_batch(self, observations: Mapping[str, Any], starts: Any = None) -> list[Any]:
        """One random action per row (rows without :meth:`reset_rows` draw unseeded)."""
        if len(self.rows) != len(observations["mission"]):
            self.reset_rows([None] * len(observations["mission"]))
        return [self._sample(space) for space in self.rows]

    @staticmethod
    def _sample(space: gym.Space) -> Any:
        action = space.sample()
        return int(action) if isinstance(space, gym.spaces.Discrete) else action


def oracle(env_id: str) -> Any:
    """The env family's expert: the one class of its ``expert`` module (:mod:`langgoal_envs.env_registry`) with
    ``bind`` and ``act``. KGW -> :class:`~langgoal_envs.kgw.expert.KGWExpert`, Doom -> ``langgoal_envs.doom.expert``."""
    from langgoal_envs.env_registry import family_of

    fam = family_of(env_id)
    try:
        module = importlib.import_module(fam.expert)
    except ImportError as err:
        raise RuntimeError(f"the {fam.display_name} oracle for {env_id} needs the {fam.display_name} envs; "
                           f"importing them failed: {err}") from err
    experts = [
        obj
        for _, obj in inspect.getmembers(module, inspect.isclass)
        if obj.__module__ == module.__name__ and all(callable(getattr(obj, m, None)) for m in ("bind", "act"))
    ]
    if len(experts) != 1:
        raise RuntimeError(
            f"{fam.expert} must define exactly one class with bind(env) and act(obs); found {[e.__name__ for e in experts]}"
        )
    return experts[0]()


def registered_agents() -> dict[str, str]:
    """Every registered agent name -> its ``module:factory`` (built-ins, then entry points)."""
    names = dict(BUILTIN)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in BUILTIN:
            raise RuntimeError(f"entry point {ep.name!r} ({ep.value}) in group {ENTRY_POINT_GROUP!r} reuses a built-in agent name")
        names[ep.name] = ep.value
    return names


def resolve_factory(spec: str) -> Callable[..., Any]:
    """The factory of a spec: a registered name, ``"module:attribute"`` or ``"path/to/file.py:attribute"``."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"agent spec {spec!r} must be a non-empty string")
    registry = registered_agents()
    target = registry.get(spec, spec)
    if ":" not in target:
        raise ValueError(f"unknown agent {spec!r}; use a registered name ({', '.join(sorted(registry))}), "
                         "'module:factory' or 'path/to/file.py:factory'")
    # rpartition: a file path may itself hold a colon (C:\\...); an attribute never does.
    where, _, attr = target.rpartition(":")
    module = _import_file(spec, where) if _names_a_file(where) else _import_module(spec, where)
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"agent spec {spec!r}: {where!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"agent spec {spec!r}: {target} is not callable (it must return an agent)")
    return obj


def _names_a_file(where: str) -> bool:
    return where.endswith(".py") or "/" in where or os.sep in where


def spec_file(spec: Any) -> Path | None:
    """The resolved ``.py`` file a ``"path/to/file.py:factory"`` spec names (None for any other spec).

    The sandbox binds its folder read-only, so a sandboxed worker can load it.
    """
    if not isinstance(spec, str) or ":" not in spec:
        return None
    where = spec.rpartition(":")[0]
    return Path(where).expanduser().resolve() if _names_a_file(where) else None


def _import_module(spec: str, module_name: str) -> Any:
    """Import ``module_name`` from Python's path, else from the current folder (appended, never shadowing)."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        top = module_name.split(".")[0]
        cwd = os.getcwd()
        if err.name != top or cwd in sys.path or not (Path(cwd, top).is_dir() or Path(cwd, f"{top}.py").is_file()):
            raise ValueError(f"agent spec {spec!r}: cannot import module {module_name!r}: {err}. A module of your own "
                             f"is found from the folder that holds it (here: {cwd}), or give its file: "
                             f"'path/to/{top}.py:factory'") from err
        sys.path.append(cwd)
        try:
            return importlib.import_module(module_name)
        except ImportError as err2:
            raise ValueError(f"agent spec {spec!r}: cannot import module {module_name!r} from {cwd}: {err2}") from err2
    except ImportError as err:
        raise ValueError(f"agent spec {spec!r}: cannot import module {module_name!r}: {err}") from err


def _import_file(spec: str, file: str) -> Any:
    """Load ``file`` (a ``.py`` file) as a module named after its resolved path, once per process."""
    path = spec_file(f"{file}:_")
    if path.suffix != ".py" or not path.is_file():
        raise ValueError(f"agent spec {spec!r}: {file!r} is not a .py file (resolved: {path})")
    name = "langgoal_agent_file_" + hashlib.sha256(str(path).encode()).hexdigest()[:16]
    if name in sys.modules:
        return sys.modules[name]
    loader_spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(loader_spec)
    if str(path.parent) not in sys.path:
        sys.path.append(str(path.parent))  # the file's own imports of its neighbours
    sys.modules[name] = module
    try:
        loader_spec.loader.exec_module(module)
    except Exception as err:
        del sys.modules[name]
        raise ValueError(f"agent spec {spec!r}: loading {path} failed: {type(err).__name__}: {err}") from err
    return module


def binds(agent: Any) -> bool:
    """Whether ``agent`` has a callable ``bind`` (it wants the env: only a privileged run hands it over)."""
    return callable(getattr(agent, "bind", None))


def is_ours(spec: Any) -> bool:
    """Whether ``spec`` names a factory of this project (built in, or in ``langgoal_baselines``): code that
    ``verify`` and ``reproduce`` run unsandboxed. Any other spec, factory or object is not.

    Decided from the spec string and where its module's file lies (found, not imported): inside the
    folder of ``langgoal_envs`` or ``langgoal_baselines`` as this process imports them.
    """
    if not isinstance(spec, str):
        return False
    target = registered_agents().get(spec, spec)
    module = target.partition(":")[0]
    top = module.split(".")[0]
    if top not in OUR_PACKAGES:
        return False
    try:
        found, package = importlib.util.find_spec(module), importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return False
    if found is None or found.origin is None or package is None or not package.submodule_search_locations:
        return False
    origin = Path(found.origin).resolve()
    return any(origin.is_relative_to(Path(root).resolve()) for root in package.submodule_search_locations)


def declared_privileged(spec: Any) -> bool:
    """Whether ``spec`` names a factory declared privileged (:data:`PRIVILEGED`: the built-in oracle).

    Asked of the spec, never of the agent it builds.
    """
    if isinstance(spec, str):
        return registered_agents().get(spec, spec) in PRIVILEGED
    return any(spec is _builtin_factory(target) for target in PRIVILEGED)


def _builtin_factory(target: str) -> Any:
    module_name, _, attr = target.partition(":")
    return getattr(importlib.import_module(module_name), attr)


def build_agent(
    spec: Any,
    *,
    env_id: str,
    observation_space: gym.Space,
    action_space: gym.Space,
    training_seed: int | None = None,
    agent_kwargs: Mapping[str, Any] | None = None,
) -> Any:
    """Build an agent from a spec, a factory or a ready agent, given what it may know of the env; check it.

    A ready agent (an object, not a class, with ``act``) is used as it is. The factory gets the
    keywords of :data:`OFFERED_KWARGS` it declares, plus ``agent_kwargs``. Nothing here hands
    over the env: a worker process builds unprivileged agents with this.
    """
    if not isinstance(spec, str) and not inspect.isclass(spec) and callable(getattr(spec, "act", None)):
        return spec
    factory = resolve_factory(spec) if isinstance(spec, str) else spec
    offered = {
        "env_id": env_id,
        "observation_space": observation_space,
        "action_space": action_space,
        "training_seed": training_seed,
    }
    kwargs = dict(agent_kwargs or {})
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):
        params = {}
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    for name, value in offered.items():
        if name not in kwargs and (takes_any or name in params):
            kwargs[name] = value
    agent = factory(**kwargs)
    check_agent(agent)
    return agent


def make_agent(
    spec: Any,
    env: gym.Env,
    *,
    env_id: str,
    training_seed: int | None = None,
    agent_kwargs: Mapping[str, Any] | None = None,
) -> Any:
    """Build an agent for ``env`` in this process (:func:`build_agent`) and bind it if it can be bound.

    This hands the agent the env: the runner uses it for privileged runs only (analysis tools, for
    agents they trust).
    """
    agent = build_agent(spec, env_id=env_id, observation_space=env.observation_space, action_space=env.action_space,
                        training_seed=training_seed, agent_kwargs=agent_kwargs)
    if binds(agent):
        agent.bind(env)
    return agent


def plays_lockstep(agent: Any) -> bool:
    """Whether the protocol plays ``agent`` in lockstep groups: a callable ``act_batch``, no false ``lockstep``,
    and no ``bind`` (a privileged agent reads the one env it was given, so it plays that env's episodes)."""
    return callable(getattr(agent, "act_batch", None)) and bool(getattr(agent, "lockstep", True)) and not binds(agent)


def check_agent(agent: Any) -> None:
    """Raise a clear error unless ``agent`` has a callable ``act``."""
    if not callable(getattr(agent, "act", None)):
        raise TypeError(f"{type(agent).__name__} is not an agent: it needs a method act(observation) -> action")


def reset_agent(agent: Any, seed: int | None) -> None:
    """Call the agent's optional ``reset``, passing ``seed`` (the episode's agent seed) if it accepts ``seed``."""
    reset = getattr(agent, "reset", None)
    if not callable(reset):
        return
    try:
        params = inspect.signature(reset).parameters
    except (TypeError, ValueError):
        params = {}
    if "seed" in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        reset(seed=None if seed is None else int(seed))
    else:
        reset()


def as_action(action: Any) -> Any:
    """numpy scalars from agents become Python ints/floats (envs compare them exactly)."""
    return action.item() if isinstance(action, np.generic) else action
