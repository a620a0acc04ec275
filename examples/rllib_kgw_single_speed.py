"""Speed of RLlib PPO on KGW-Single with the example's settings (a measurement, not a test).

::

    python examples/rllib_kgw_single_speed.py --iterations 6 --num-cpus 2

Trains ``examples/rllib_kgw_single.py``'s PPO (its :class:`Config` defaults, any of its
flags accepted) and prints, for every iteration after the first (which warms up), env
steps/s of the whole loop (sampling and learning), and env steps per CPU-second (this
process, which holds the Learner, plus every EnvRunner actor: a figure that other
processes on a shared machine change much less). For scale it also prints the env's own speed:
``TokenizedMission(KGW-Single)`` stepped with random actions in one process. The load
average is printed before and after: on a shared machine other processes take cores.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import ray
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import rllib_kgw_single as example  # noqa: E402

from langgoal_envs.rllib import make_env, register_envs  # noqa: E402


def env_steps_per_s(env_id: str, steps: int = 20_000) -> float:
    """Random-action steps/s of the tokenized env alone (resets included)."""
    env = make_env(env_id)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def cpu_seconds(algo: Any) -> float:
    """CPU seconds used so far by this process (driver and local Learner) and every remote EnvRunner."""
    remote = algo.env_runner_group.foreach_env_runner(lambda runner: time.process_time(), local_env_runner=False)
    return time.process_time() + sum(remote)


def main(argv: list[str] | None = None) -> None:
    """Measure and print (see the module docstring)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if "--iterations" not in args:
        args += ["--iterations", "6"]
    cfg = example.parse_args(args)  # nothing is saved: --out is not used
    if cfg.iterations < 2:
        raise ValueError(f"--iterations {cfg.iterations}: need >= 2 (the first one warms up and is not counted)")
    print(f"cores {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}; {cfg}")
    print(f"env alone: {env_steps_per_s(cfg.env_id):,.0f} steps/s (one process, random actions)")
    if cfg.torch_threads is not None:
        torch.set_num_threads(cfg.torch_threads)  # as example.train does
    ray.init(num_cpus=cfg.num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        register_envs(cfg.env_id)
        algo = example.ppo_config(cfg).build_algo()
        try:
            rates, per_cpu, prev = [], [], None
            for i in range(1, cfg.iterations + 1):
                result = algo.train()
                now = (time.perf_counter(), cpu_seconds(algo), example.env_steps(result))
                if prev is not None:
                    steps = now[2] - prev[2]
                    rates.append(steps / (now[0] - prev[0]))
                    per_cpu.append(steps / (now[1] - prev[1]))
                    print(f"iteration {i}: {rates[-1]:7.0f} env steps/s, {per_cpu[-1]:7.0f} per CPU-second", flush=True)
                prev = now
        finally:
            algo.stop()
    finally:
        ray.shutdown()
    print(f"PPO over iterations 2..{cfg.iterations}: env steps/s median {np.median(rates):.0f} "
          f"(min {min(rates):.0f}, max {max(rates):.0f}); per CPU-second of the driver and EnvRunners "
          f"median {np.median(per_cpu):.0f}; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
