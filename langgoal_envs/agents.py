"""Agents for the evaluation protocol: the contract, loading by spec, the reference agents.

An agent is any object with ``act(observation) -> action``. Optional:

* ``reset()`` or ``reset(seed=...)``: called at every episode start; an agent
  that accepts ``seed`` gets the episode's *agent seed* (derived by the
  protocol apart from the env's reset seed, so it says nothing about the
  layout), so a stochastic agent can be made reproducible (``langgoal
  leaderboard verify`` needs that);
* ``bind(env)``: called once with the env as made by ``gymnasium.make``
  before its episodes. An agent that has it is *privileged*: privilege is what
  an agent is given (the env, not just observations), never its name, so
  ``evaluate_submission``, ``langgoal evaluate`` and ``langgoal leaderboard
  verify`` mark or check it from the agent itself (:func:`binds`);
* ``act_batch(observations, starts=None) -> actions``: actions for a batch
  (arrays stacked, ``"mission"`` a list of strings, as a Gymnasium vector env
  gives them; ``starts`` marks the rows that begin an episode). An agent that
  has it plays KGW envs in lockstep groups of
  :data:`~langgoal_envs.evaluation.runner.LOCKSTEP` episodes side by side, one
  batch per step (a batched net is many times faster so): each row's action
  must depend only on that row's episode, and ``reset()`` is called once per
  group, without a seed. An agent whose randomness needs each episode's agent
  seed sets ``lockstep = False`` and is played one episode at a time, as is
  an agent with ``bind`` (:func:`plays_lockstep`).

An agent spec is a registered name or ``"package.module:factory"``. A factory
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

import importlib
import inspect
from collections.abc import Callable, Mapping
from importlib.metadata import entry_points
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


class RandomAgent:
    """Uniformly random actions from the action space, reseeded with each episode's agent seed."""

    def __init__(self, action_space: gym.Space) -> None:
        self.action_space = action_space
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.action_space.seed(seed)

    def act(self, observation: Any) -> Any:
        action = self.action_space.sample()
        return int(action) if isinstance(self.action_space, gym.spaces.Discrete) else action


def oracle(env_id: str) -> Any:
    """The env family's expert: KGW -> :class:`~langgoal_envs.kgw.expert.KGWExpert`, Doom -> ``langgoal_envs.doom.expert``."""
    from langgoal_envs.evaluation.protocol import family

    fam = family(env_id)
    if fam == "kgw":
        from langgoal_envs.kgw.expert import KGWExpert

        return KGWExpert()
    try:
        module = importlib.import_module("langgoal_envs.doom.expert")
    except ImportError as err:
        raise RuntimeError(f"the Doom oracle for {env_id} needs the Doom envs; importing them failed: {err}") from err
    experts = [
        obj
        for _, obj in inspect.getmembers(module, inspect.isclass)
        if obj.__module__ == module.__name__ and all(callable(getattr(obj, m, None)) for m in ("bind", "act"))
    ]
    if len(experts) != 1:
        raise RuntimeError(
            f"langgoal_envs.doom.expert must define exactly one class with bind(env) and act(obs); found {[e.__name__ for e in experts]}"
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
    """The factory of a spec: a registered name or ``"module:attribute"``."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"agent spec {spec!r} must be a non-empty string")
    registry = registered_agents()
    target = registry.get(spec, spec)
    if ":" not in target:
        raise ValueError(f"unknown agent {spec!r}; use a registered name ({', '.join(sorted(registry))}) or 'module:factory'")
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"agent spec {spec!r}: cannot import module {module_name!r}: {err}") from err
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"agent spec {spec!r}: module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"agent spec {spec!r}: {target} is not callable (it must return an agent)")
    return obj


def binds(agent: Any) -> bool:
    """Whether ``agent`` takes the env (a callable ``bind``), which makes it privileged, whatever its name or spec."""
    return callable(getattr(agent, "bind", None))


def make_agent(
    spec: Any,
    env: gym.Env,
    *,
    env_id: str,
    training_seed: int | None = None,
    agent_kwargs: Mapping[str, Any] | None = None,
) -> Any:
    """Build an agent for ``env`` from a spec, a factory or a ready agent; bind it if it can be bound; check it.

    A ready agent (an object, not a class, with ``act``) is used as it is.
    """
    if not isinstance(spec, str) and not inspect.isclass(spec) and callable(getattr(spec, "act", None)):
        if binds(spec):
            spec.bind(env)
        return spec
    factory = resolve_factory(spec) if isinstance(spec, str) else spec
    offered = {
        "env_id": env_id,
        "observation_space": env.observation_space,
        "action_space": env.action_space,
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
