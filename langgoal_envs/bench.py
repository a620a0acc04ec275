"""``langgoal bench``: env steps per second next to a reference loop measured in the same run.

``langgoal bench kgw`` times, for every KrazyGrid env, random-action loops with
resets included:

* the single env through ``gymnasium.make`` (env checker and order
  enforcing wrappers included, as users get it);
* the native batched env at B = 1, 64, 4096 (``make_vec(...,
  vectorization_mode="vector_entry_point")``) returning full observations
  (image copies, missions, infos);
* reset time of the single env and of a seeded batched reset;

and, as the reference, Minigrid's ``MiniGrid-LavaGapS7-v0`` random-action
loop if ``minigrid`` is installed, otherwise Gymnasium's ``FrozenLake-v1``
(another tabular grid world shipped with Gymnasium). Actions are drawn in
advance so that every loop only pays for the env.

``langgoal bench doom ...`` runs the ViZDoom benchmark,
``langgoal_envs.doom.bench:main``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import langgoal_envs
from langgoal_envs import env_registry

KGW_IDS: tuple[str, ...] = tuple(langgoal_envs.KGW_ENVS)
BATCH_SIZES: tuple[int, ...] = (1, 64, 4096)


@dataclass
class Result:
    """One measured loop: ``count`` units (env-steps or resets) in ``seconds``."""

    name: str
    count: int
    seconds: float
    unit: str = "steps/s"

    @property
    def rate(self) -> float:
        return self.count / self.seconds


def single_loop(env: gym.Env, actions: np.ndarray) -> int:
    """Step ``env`` with ``actions`` (ints), resetting at episode ends; returns the number of steps."""
    step, reset = env.step, env.reset
    for a in actions.tolist():
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()
    return len(actions)


def batched_loop(envs: gym.vector.VectorEnv, actions: np.ndarray) -> int:
    """Step a vector env with rows of ``actions`` (autoreset inside); returns env-steps taken."""
    step = envs.step
    for row in actions:
        step(row)
    return actions.size


def timed(name: str, run: Callable[[int], int], seconds: float, chunk: int, unit: str = "steps/s", repeats: int = 3) -> Result:
    """Best of ``repeats`` windows of ``seconds / repeats``, each calling ``run(chunk)`` until it is over.

    The best window is reported (as ``timeit`` advises): on a shared machine
    the slower windows measure the neighbours, not the env.
    """
    run(chunk)  # warm-up
    best: Result | None = None
    for _ in range(repeats):
        count, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds / repeats:
            count += run(chunk)
        if best is None or count / elapsed > best.rate:
            best = Result(name, count, elapsed, unit)
    assert best is not None
    return best


def _single(env_id: str, seed: int = 0) -> Callable[[int], int]:
    env = gym.make(env_id)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    return lambda n: single_loop(env, rng.integers(0, env.action_space.n, size=n))


def _batched(env_id: str, num_envs: int, seed: int = 0) -> Callable[[int], int]:
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n_actions = envs.single_action_space.n
    return lambda n: batched_loop(envs, rng.integers(0, n_actions, size=(max(n // num_envs, 1), num_envs)))


def _single_resets(env_id: str) -> Callable[[int], int]:
    env = gym.make(env_id)
    env.reset(seed=0)

    def run(n: int) -> int:
        for _ in range(n):
            env.reset()
        return n

    return run


def _batched_resets(env_id: str, num_envs: int) -> Callable[[int], int]:
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    seeds = iter(range(10**9))

    def run(n: int) -> int:
        for _ in range(n):
            envs.reset(seed=next(seeds))
        return n * num_envs

    return run


def reference() -> tuple[str, Callable[[int], int]]:
    """The reference loop: Minigrid's LavaGapS7 if installed, else Gymnasium's FrozenLake."""
    try:
        import minigrid  # noqa: F401  (registers the MiniGrid envs)

        name = f"MiniGrid-LavaGapS7-v0 (minigrid {minigrid.__version__})"
        env_id = "MiniGrid-LavaGapS7-v0"
    except ImportError:
        name = "FrozenLake-v1 (gymnasium; pip install minigrid for the Minigrid reference)"
        env_id = "FrozenLake-v1"
    return name, _single(env_id)


def plan(seconds: float, batch_sizes: Sequence[int], env_ids: Sequence[str]) -> list[tuple[str, Callable[[], Result]]]:
    """Every measurement of ``langgoal bench kgw``, in order, as (label, thunk)."""
    ref_name, ref = reference()
    jobs: list[tuple[str, Callable[[], Result]]] = [
        (ref_name, lambda: timed("reference: " + ref_name, ref, seconds, 2_000))
    ]
    for env_id in env_ids:
        jobs.append((env_id, lambda e=env_id: timed(f"{e}  single (gym.make)", _single(e), seconds, 2_000)))
        for b in batch_sizes:
            jobs.append((env_id, lambda e=env_id, b=b: timed(f"{e}  batched B={b}", _batched(e, b), seconds, max(b * 20, 200))))
    for env_id in env_ids[:1]:
        jobs.append((env_id, lambda e=env_id: timed(f"{e}  reset, single", _single_resets(e), seconds, 500, "resets/s")))
        big = max(batch_sizes)
        jobs.append((env_id, lambda e=env_id: timed(f"{e}  reset(seed=...), batched B={big}", _batched_resets(e, big), seconds, 1, "env-resets/s")))
    return jobs


def report(results: Sequence[Result]) -> str:
    """The table ``langgoal bench kgw`` prints: rates and speed-up over the reference (first row)."""
    ref = results[0].rate
    width = max(len(r.name) for r in results)
    lines = [f"{'loop':<{width}}  {'rate':>14}  unit          vs reference"]
    for r in results:
        ratio = f"{r.rate / ref:8.1f}x" if r.unit == "steps/s" else ""
        lines.append(f"{r.name:<{width}}  {r.rate:>14,.0f}  {r.unit:<12}  {ratio}")
    return "\n".join(lines)


def _progress(jobs: list) -> object:
    """Jobs wrapped in a tqdm bar on stderr (a plain counter when tqdm is not installed)."""
    try:
        from tqdm import tqdm

        return tqdm(jobs, desc="langgoal bench", unit="loop", file=sys.stderr)
    except ImportError:
        return (print(f"[{i + 1}/{len(jobs)}] {job[0]}", file=sys.stderr) or job for i, job in enumerate(jobs))


def main_kgw(argv: Sequence[str]) -> int:
    """``langgoal bench kgw [--seconds S] [--batch 1,64,4096] [--env ID ...]``."""
    parser = argparse.ArgumentParser(prog="langgoal bench kgw", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds per measurement, best of 3 windows (default 3)")
    parser.add_argument("--batch", default=",".join(map(str, BATCH_SIZES)), help="batch sizes, comma-separated")
    parser.add_argument("--env", action="append", choices=KGW_IDS, help="env id (repeatable; default: all KGW envs)")
    args = parser.parse_args(argv)
    try:
        batch_sizes = [int(b) for b in args.batch.split(",") if b]
        assert batch_sizes and min(batch_sizes) >= 1
    except (ValueError, AssertionError):
        parser.error(f"--batch {args.batch!r}: give positive integers separated by commas, e.g. 1,64,4096")
    if args.seconds <= 0:
        parser.error(f"--seconds {args.seconds}: it must be positive")
    jobs = plan(args.seconds, batch_sizes, args.env or KGW_IDS)
    results = [job() for _, job in _progress(jobs)]
    cpu = platform.processor() or platform.machine()
    print(f"langgoal bench kgw: langgoal_envs {langgoal_envs.__version__}, gymnasium {gym.__version__}, "
          f"numpy {np.__version__}, Python {platform.python_version()}, {os.cpu_count()} CPUs ({cpu}); "
          f"random actions, resets included, best of 3 windows of {args.seconds / 3:g} s per loop")
    print(report(results))
    return 0


#: family -> its bench's ``module:function`` (:attr:`langgoal_envs.env_registry.Family.bench`).
FAMILIES: dict[str, str] = {name: fam.bench for name, fam in env_registry.FAMILIES.items()}


def main(argv: Sequence[str] | None = None) -> int:
    """``langgoal bench FAMILY [ARGS]`` with FAMILY one of :data:`FAMILIES` (``kgw``, ``doom``)."""
    argv = list(argv or [])
    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: langgoal bench {{{','.join(FAMILIES)}}} [ARGS]   (langgoal bench {next(iter(FAMILIES))} --help "
              "for the options)")
        return 0 if argv else 2
    family, rest = argv[0], argv[1:]
    if family not in FAMILIES:
        print(f"langgoal bench: unknown family {family!r}; choose one of {', '.join(FAMILIES)}", file=sys.stderr)
        return 2
    module, func = FAMILIES[family].split(":")
    return int(getattr(importlib.import_module(module), func)(rest) or 0)
