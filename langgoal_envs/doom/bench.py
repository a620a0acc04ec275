"""Doom env speed next to a raw ViZDoom loop measured in the same run.

``python -m langgoal_envs.doom.bench [--steps N] [--rounds R] [--envs ID ...]``
(also reachable as ``main(argv)``). For each env it measures, interleaved
over ``R`` rounds (the best round is reported, since other processes on a
shared machine only ever slow a round down):

* ``env``: ``gymnasium.make(id)`` (with Gymnasium's default wrappers) under
  random actions, resetting at episode ends;
* ``raw``: the same engine configuration (room, 5 or 7 objects, screen mode
  400x225, tics per action, buttons) driven directly with the same actions,
  producing the same frames: ``make_action(a, tics)`` +
  ``get_state().screen_buffer`` resized to 168x300 (``cv2.INTER_AREA``, as
  the original) per step, and a new episode with the objects placed at the
  same steps as the env's resets; ``env/raw`` is the env's share of the raw
  rate; ``engine``: the same loop without the resize (what the resize costs);
* ``reset``: mean milliseconds per ``env.reset()``;
* ``vec x2``: ``make_vec(id, 2, vectorization_mode="vector_entry_point")``
  total env steps/s and its ratio to the single env.
The machine's load average (``os.getloadavg``) is printed with the results,
and a parallel reference: the speedup of two busy processes over one, the
ceiling for the batched env's gain on the machine at that moment.

On a crowded machine wall-clock rates say more about the other processes
than about the env, so the bench also measures CPU time per step (this
process plus its engine process, from ``/proc``), which other processes do
not inflate: ``env/raw cpu`` is the raw loop's CPU time per step over the
env's (median over rounds).
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import gymnasium as gym
import numpy as np

DEFAULT_ENVS = ("LangGoal/Doom-Easy-v0", "LangGoal/Doom-Hard-v0", "LangGoal/Doom-Hard7-v0", "LangGoal/Doom-Compose-v0")


def cpu_seconds(engine: Any) -> float:
    """CPU seconds used so far by this process and by ``engine``'s engine process (``/proc``; 0 for it if unknown)."""
    total = time.process_time()
    pid = engine._watchdog.pid()
    if pid is not None:
        try:
            with open(f"/proc/{pid}/stat", encoding="ascii") as f:
                fields = f.read().rpartition(")")[2].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime
        except (OSError, IndexError, ValueError):
            pass
    return total


def raw_loop(env_id: str, actions: np.ndarray, starts: set[int], seed: int = 0, resize: bool = True,
             stats: dict[str, float] | None = None) -> float:
    """Steps/s of the bare engine with the env's configuration, producing the env's frames (``resize=False``: not).

    A room drawn by the env is played with the same ``actions`` and started
    anew (``new_episode`` + placement) at the same steps ``starts`` as the
    env's episodes, so both loops do the same engine work. ``stats`` gets
    ``cpu_ms``, CPU milliseconds per step (:func:`cpu_seconds`).
    """
    import cv2

    env = gym.make(env_id)
    core = env.unwrapped
    try:
        core.reset(seed=seed)
        room, engine, game = core.room, core.engine, core.engine.game
        buttons, tics = core._buttons, core.tics
        size = core.frame_shape[::-1]
        layout = [(c, x, y) for c, (x, y) in zip(room.objects, room.positions)]
        c0, t0 = cpu_seconds(engine), time.perf_counter()
        for t, a in enumerate(actions.tolist()):
            if t in starts:
                engine.start(layout, room.agent)
            game.make_action(buttons[a], tics)
            screen = game.get_state().screen_buffer
            if resize:
                cv2.resize(screen, size, interpolation=cv2.INTER_AREA)
        wall = time.perf_counter() - t0
        if stats is not None:
            stats["cpu_ms"] = (cpu_seconds(engine) - c0) / len(actions) * 1000
        return len(actions) / wall
    finally:
        env.close()


def env_loop(env: Any, actions: np.ndarray, seed: int = 0,
             stats: dict[str, float] | None = None) -> tuple[float, set[int]]:
    """Steps/s of a (single) env under ``actions`` and the steps at which it reset (``stats``: as :func:`raw_loop`)."""
    env.reset(seed=seed)
    engine = env.unwrapped.engine
    starts = {0}
    c0, t0 = cpu_seconds(engine), time.perf_counter()
    for t, a in enumerate(actions.tolist()):
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
            starts.add(t + 1)
    wall = time.perf_counter() - t0
    if stats is not None:
        stats["cpu_ms"] = (cpu_seconds(engine) - c0) / len(actions) * 1000
    return len(actions) / wall, starts


def reset_ms(env: Any, n: int, seed: int = 0) -> float:
    """Mean milliseconds per reset."""
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for _ in range(n):
        env.reset()
    return (time.perf_counter() - t0) / n * 1000


def vector_loop(env_id: str, num_envs: int, steps: int, seed: int = 0) -> float:
    """Total env steps/s of the batched env (autoreset)."""
    vec = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    rng = np.random.default_rng(seed)
    try:
        vec.reset(seed=seed)
        n = max(1, steps // num_envs)
        actions = rng.integers(0, 3, size=(n, num_envs))
        t0 = time.perf_counter()
        for t in range(n):
            vec.step(actions[t])
        return n * num_envs / (time.perf_counter() - t0)
    finally:
        vec.close()


def _burn(n: int) -> float:
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i
    return time.perf_counter() - t0


def parallel_reference(n: int = 3_000_000) -> float:
    """Speedup of two busy processes over one: what 2-way parallel work can gain on this machine now.

    On an idle 2-core machine it is about 2; on a shared one it shows how much
    of the second core is really free, the ceiling for ``vec x2 / env``.
    """
    import multiprocessing as mp

    one = _burn(n)
    with mp.get_context("fork").Pool(2) as pool:
        t0 = time.perf_counter()
        pool.map(_burn, [n, n])
        two = time.perf_counter() - t0
    return 2 * one / two


def bench(env_id: str, steps: int, rounds: int) -> dict[str, float]:
    """Best-of-rounds figures for one env id."""
    import langgoal_envs  # noqa: F401  (registers the ids)

    best = {"raw": 0.0, "engine": 0.0, "env": 0.0, "reset_ms": float("inf"), "vec2": 0.0}
    cpu_ratios, env_cpu, raw_cpu = [], [], []
    env = gym.make(env_id)
    try:
        for r in range(rounds):
            actions = np.random.default_rng(r).integers(0, 3, size=steps)
            env_stats: dict[str, float] = {}
            raw_stats: dict[str, float] = {}
            rate, starts = env_loop(env, actions, seed=r, stats=env_stats)
            best["env"] = max(best["env"], rate)
            best["raw"] = max(best["raw"], raw_loop(env_id, actions, starts, seed=r, stats=raw_stats))
            cpu_ratios.append(raw_stats["cpu_ms"] / env_stats["cpu_ms"])
            env_cpu.append(env_stats["cpu_ms"])
            raw_cpu.append(raw_stats["cpu_ms"])
            best["engine"] = max(best["engine"], raw_loop(env_id, actions, starts, seed=r, resize=False))
            best["reset_ms"] = min(best["reset_ms"], reset_ms(env, max(50, steps // 10), seed=r))
            best["vec2"] = max(best["vec2"], vector_loop(env_id, 2, steps, seed=r))
    finally:
        env.close()
    best["cpu_ratio"] = float(np.median(cpu_ratios))
    best["env_cpu_ms"], best["raw_cpu_ms"] = float(np.median(env_cpu)), float(np.median(raw_cpu))
    return best


def main(argv: list[str] | None = None) -> int:
    """Print the table; returns 0."""
    parser = argparse.ArgumentParser(prog="langgoal-doom-bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per measurement (default 3000)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds; the best is reported (default 3)")
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS), help="env ids")
    parser.add_argument("--plot", metavar="PNG", help="also save a bar chart of raw / env / batched steps/s")
    args = parser.parse_args(argv)
    if args.steps < 30 or args.rounds < 1:
        parser.error(f"--steps must be >= 30 and --rounds >= 1 (got {args.steps}, {args.rounds})")
    try:
        from tqdm import tqdm
    except ImportError:  # progress is a nicety
        def tqdm(x, **_):
            return x
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}  (cores: {os.cpu_count()})")
    print(f"parallel reference (2 busy processes vs 1): {parallel_reference():.2f}x  (2.00x on an idle 2-core machine)")
    rows = []
    for env_id in tqdm(args.envs, desc="doom bench", unit="env"):
        rows.append((env_id, bench(env_id, args.steps, args.rounds)))
    print(f"{'env':<28} {'engine /s':>10} {'raw steps/s':>12} {'env steps/s':>12} {'env/raw':>8} "
          f"{'raw cpu ms':>11} {'env cpu ms':>11} {'env/raw cpu':>12} {'reset ms':>9} {'vec x2 /s':>10} {'vec/env':>8}")
    for env_id, b in rows:
        print(f"{env_id:<28} {b['engine']:>10.0f} {b['raw']:>12.0f} {b['env']:>12.0f} {b['env'] / b['raw']:>8.1%} "
              f"{b['raw_cpu_ms']:>11.3f} {b['env_cpu_ms']:>11.3f} {b['cpu_ratio']:>12.1%} "
              f"{b['reset_ms']:>9.2f} {b['vec2']:>10.0f} {b['vec2'] / b['env']:>7.2f}x")
    load = f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    print(load)
    if args.plot:
        plot(rows, args.plot, load)
        print(f"wrote {args.plot}")
    return 0


def plot(rows: list[tuple[str, dict[str, float]]], path: str, note: str) -> None:
    """Bar chart of raw, env and batched (x2) steps/s per env."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [env_id.split("/")[-1] for env_id, _ in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, (key, name) in enumerate((("raw", "raw ViZDoom loop"), ("env", "env"), ("vec2", "batched env, 2 sub-envs"))):
        ax.bar(x + (k - 1) * 0.27, [b[key] for _, b in rows], 0.27, label=name)
    ax.set_xticks(x, labels)
    ax.set_ylabel("env steps / s")
    ax.set_title(f"Doom rooms, 168x300 frames, 5 tics per action ({note})", fontsize=9)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
