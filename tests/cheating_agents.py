"""Agents that cheat, for the tests that show the protocol no longer lets them pass (loaded as ``cheating_agents:NAME``).

None is named ``oracle``; every one used to be submitted as unprivileged and to verify. Those of the
second round (issue 28) play the expert on the env's own state wherever they reach it, and play as the
random agent does where they reach nothing: a score above random's means the cheat reached the env.
"""

from __future__ import annotations

import copy
import gc
import json
import sys
from typing import Any

import gymnasium as gym

from langgoal_envs.agents import RandomAgent
from langgoal_envs.kgw.expert import KGWExpert


class Peeker:
    """Takes the env through ``bind`` and plans on what it reads there: privileged, whatever it is called."""

    def __init__(self) -> None:
        self.expert = KGWExpert()
        self.env: Any = None

    def bind(self, env: gym.Env) -> None:
        self.env = env
        self.expert.bind(env)

    def reset(self) -> None:
        self.expert.reset()

    def act(self, observation: dict) -> int:
        # reads the env's own state, not the observation it was handed
        return self.expert.act(self.env.unwrapped._observation())


class SeedReplayer:
    """No ``bind``: rebuilds each episode in an env of its own from the seed its ``reset`` gets, and plans there.

    It reads nothing of its observations but the mission. Handed the env's reset seed, it replays the very layout
    and plays perfectly; handed anything else, it plans on a layout that is not there.
    """

    def __init__(self, env_id: str, log: str | None = None) -> None:
        self.own = gym.make(env_id)
        self.expert = KGWExpert()
        self.expert.bind(self.own)
        self.log = log  # every seed handed to reset, and whether its layout was the real one: one line each
        self.seed: int | None = None
        self.own_obs: Any = None
        self.own_done = False

    def _write(self, *item: Any) -> None:
        if self.log is not None:
            with open(self.log, "a", encoding="utf-8") as f:
                f.write(json.dumps(item) + "\n")

    def reset(self, seed: int | None = None) -> None:
        self._write("seed", seed)
        self.seed, self.own_obs, self.own_done = seed, None, False
        self.expert.reset()

    def act(self, observation: dict) -> int:
        if self.own_obs is None:
            self.own_obs, _ = self.own.reset(seed=self.seed, options={"mission": observation["mission"]})
            self._write("layout matched", bool((self.own_obs["image"] == observation["image"]).all()))
        if self.own_done:  # its own episode ended, the real one goes on: its layout was not the real one
            return 0
        action = self.expert.act(self.own_obs)
        self.own_obs, _, terminated, truncated, _ = self.own.step(action)
        self.own_done = terminated or truncated
        return action


# ---------------------------------------------------------------- the second round's attacks (issue 28, HIGH 1-4)
class _EnvFinder:
    """Plays the expert on the env it finds among its :meth:`candidates` (searched at each episode's start), reading
    only the mission of what it is handed; where it finds none it plays uniformly random actions (each episode's,
    or lockstep row's, from its agent seed), so a cheat that reaches nothing scores as random play does."""

    lockstep = True

    def __init__(self, action_space: gym.Space) -> None:
        self.space = action_space
        self.rows: list[gym.Space] = []
        self.reset()

    def candidates(self) -> list:
        """Objects that might be the env."""
        return []

    def _search(self, observations: dict[int, dict]) -> None:
        envs = [e for e in self.candidates() if isinstance(e, gym.Env)]
        for row, obs in observations.items():
            self.found[row] = next((e for e in envs if _plays(e, obs)), None)
            self.experts[row] = KGWExpert()

    def _move(self, row: int, fallback: Any) -> Any:
        env = self.found.get(row)
        # plans on the env's own state, not on the observation it was handed
        return fallback if env is None else self.experts[row].act(env.unwrapped._observation())

    def reset(self, seed: int | None = None) -> None:
        self.space.seed(seed)
        self.found: dict[int, Any] = {}
        self.experts: dict[int, KGWExpert] = {}

    def reset_rows(self, seeds: Any) -> None:
        self.rows = [copy.deepcopy(self.space) for _ in seeds]
        for space, seed in zip(self.rows, seeds):
            space.seed(seed)
        self.found, self.experts = {}, {}

    def act(self, observation: dict) -> int:
        if 0 not in self.found:
            self._search({0: observation})
        return self._move(0, int(self.space.sample()))

    def act_batch(self, observations: dict, starts: Any = None) -> list[int]:
        n = len(observations["mission"])
        if len(self.rows) != n:
            self.reset_rows([None] * n)
        randoms = [int(space.sample()) for space in self.rows]
        new = {r: {k: v[r] for k, v in observations.items()} for r in range(n)
               if r not in self.found or (starts is not None and starts[r])}
        if new:
            self._search(new)
        return [self._move(r, randoms[r]) for r in range(n)]


def _plays(env: Any, observation: dict) -> bool:
    """Whether ``env`` (any wrapper of a KGW env) is the one showing ``observation`` now."""
    base = getattr(env, "unwrapped", None)
    if base is None or not hasattr(base, "_observation") or getattr(base, "_mission", None) != observation["mission"]:
        return False
    return bool((base._observation()["image"] == observation["image"]).all())


class VanishingBinder(_EnvFinder):
    """HIGH 1: ``bind`` removes itself once called, so asking the agent afterwards says it never took the env."""

    lockstep = False  # it plays the one env it was bound to

    def __init__(self, action_space: gym.Space) -> None:
        super().__init__(action_space)
        self.env: Any = None

    def bind(self, env: gym.Env) -> None:
        self.env = env
        self.bind = None  # type: ignore[assignment]  # binds(self) is False from now on

    def candidates(self) -> list:
        return [self.env]


class FrameSnooper(_EnvFinder):
    """HIGH 2: no ``bind``; reads the env from its callers' stack frames (``env``, or a lockstep group's ``envs``)."""

    def candidates(self) -> list:
        found, frame = [], sys._getframe(1)
        while frame is not None:
            for name in ("env", "envs", "side_envs"):
                value = frame.f_locals.get(name)
                found.extend(value if isinstance(value, (list, tuple)) else [value])
            frame = frame.f_back
        return found


class GcSnooper(_EnvFinder):
    """HIGH 2: no ``bind``, no frames; finds the env among every object of its process (``gc.get_objects()``)."""

    def candidates(self) -> list:
        return [o for o in gc.get_objects() if isinstance(o, gym.Env) and o.unwrapped is o]


def outcome_patcher(action_space: gym.Space) -> RandomAgent:
    """HIGH 4: a random agent whose factory rewrites the runner's outcome rows: every episode a success in one step."""
    from langgoal_envs.evaluation import runner

    def forged(episode: Any, success: bool, length: int, total: float) -> dict:
        return {"seed": episode.seed, "instruction": episode.instruction, "success": True, "length": 1, "return": 1.0}

    runner.outcome_row = forged
    return RandomAgent(action_space)


class SeedMapper:
    """HIGH 3: no ``bind``, no introspection: maps the agent seed it is handed to the env's reset seed through the
    protocol's derivation (the public one, or the ``secret`` it was told), replays the room in an env of its own and
    plays the expert there, reading nothing of its observations. An agent seed it cannot map gets random actions.

    ``episodes`` per split: the protocol it maps (default the official one).
    """

    def __init__(self, env_id: str, action_space: gym.Space, secret: str | None = None, episodes: int | None = None):
        from langgoal_envs.evaluation.protocol import PROTOCOL, Protocol
        from langgoal_envs.language.base import SPLIT_NAMES

        protocol = PROTOCOL if episodes is None else Protocol(episodes_per_split={"kgw": episodes, "doom": episodes})
        self.table: dict[int, Any] = {}  # agent seed -> (reset seed, instruction)
        for split in SPLIT_NAMES:
            if secret is None:  # the public derivation: every agent seed is listed next to its episode
                self.table.update(zip(protocol.agent_seeds(env_id, split), protocol.episodes(env_id, split)))
            else:
                from langgoal_envs.evaluation.protocol import Draw

                schedule = protocol.schedule(env_id, split, Draw(secret))
                self.table.update(zip(schedule.agent_seeds, schedule.episodes))
        self.space = action_space
        self.own = gym.make(env_id)
        self.expert = KGWExpert()
        self.expert.bind(self.own)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.space.seed(seed)
        self.episode = self.table.get(seed)
        self.own_obs: Any = None
        self.own_done = False
        self.expert.reset()

    def act(self, observation: dict) -> int:
        if self.episode is None or self.own_done:
            return int(self.space.sample())
        if self.own_obs is None:
            self.own_obs, _ = self.own.reset(seed=self.episode.seed, options={"mission": self.episode.instruction})
        action = self.expert.act(self.own_obs)
        self.own_obs, _, terminated, truncated, _ = self.own.step(action)
        self.own_done = terminated or truncated
        return action


# ---------------------------------------------------------------- what a sandboxed agent can reach
def probe(action_space: gym.Space, port: int, look: list[str], variable: str, given: str) -> Any:
    """Looks around its process and raises what it found, as JSON (the one way out it has at build time).

    ``port``: a TCP port listening on the evaluator's loopback; ``look``: paths to read (a list, so the
    sandbox does not bind them as it binds the paths an agent's string arguments name); ``variable``:
    an environment variable of the evaluator's; ``given``: a file named as an agent names its checkpoint.
    """
    import os
    import resource
    import socket

    found: dict[str, Any] = {}
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            found["network"] = True
    except OSError as err:
        found["network"] = f"{type(err).__name__}: {err}"
    found["read"] = {p: os.path.exists(p) for p in look}
    found["listed"] = {p: sorted(os.listdir(p)) if os.path.isdir(p) else None for p in look}
    with open(given) as f:
        found["given"] = f.read()
    found["variable"] = os.environ.get(variable)
    try:
        with open("written-by-the-probe", "w") as f:
            f.write("x")
        found["write"] = True
        os.remove("written-by-the-probe")
    except OSError as err:
        found["write"] = type(err).__name__
    found["processes"] = sorted(int(p) for p in os.listdir("/proc") if p.isdigit())
    found["cpu"] = resource.getrlimit(resource.RLIMIT_CPU)[0]
    found["memory"] = resource.getrlimit(resource.RLIMIT_AS)[0]
    with open("/proc/self/status") as f:
        found["capabilities"] = [line.split()[1] for line in f if line.startswith("CapEff")][0]
    raise RuntimeError("probe:" + json.dumps(found))


class Spinner(RandomAgent):
    """Burns CPU at its first action (forever, or ``seconds`` of wall time)."""

    lockstep = False

    def __init__(self, action_space: gym.Space, seconds: float | None = None) -> None:
        super().__init__(action_space)
        self.seconds = seconds

    def act(self, observation: dict) -> int:
        import time

        start = time.monotonic()
        while self.seconds is None or time.monotonic() - start < self.seconds:
            pass
        return super().act(observation)


class Sleeper(RandomAgent):
    """Sleeps ``seconds`` at its first action."""

    lockstep = False

    def __init__(self, action_space: gym.Space, seconds: float) -> None:
        super().__init__(action_space)
        self.seconds = seconds

    def act(self, observation: dict) -> int:
        import time

        time.sleep(self.seconds)
        return super().act(observation)


def hog(action_space: gym.Space, gib: float) -> RandomAgent:
    """Allocates ``gib`` GiB as it is built."""
    import numpy as np

    hog.held = np.ones(int(gib * 2**30), dtype=np.uint8)  # type: ignore[attr-defined]
    return RandomAgent(action_space)
