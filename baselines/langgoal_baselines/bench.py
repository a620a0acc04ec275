"""Training-speed benchmark: frames/s of the whole ACTRCE-DQN loop, next to references measured in the same run.

    python -m langgoal_baselines.bench --frames 60000 --threads 2 --train-every 32

Prints, for the same machine and moment: the batched env alone (random
actions), the loop without gradient steps (acting, recording, relabelling,
buffer writes), and the full training loop (everything: acting, relabelling,
learning, logging, evaluation off), each in frames/s; and the milliseconds of
one gradient step alone (Double-DQN loss, backward, Adam) on a minibatch of
the env's own observations, which bounds the full loop's rate.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time

import gymnasium as gym
import numpy as np

from langgoal_baselines.dqn import Config, build_learner, dqn_loss, train


def env_only(env_id: str, frames: int, num_envs: int = 16) -> float:
    """Frames/s of the batched env with random actions."""
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    n = int(envs.single_action_space.n)
    start = time.perf_counter()
    for _ in range(frames // num_envs):
        envs.step(rng.integers(0, n, num_envs))
    return frames / (time.perf_counter() - start)


def gradient_step_ms(env_id: str, threads: int, batch_size: int, steps: int = 100) -> float:
    """Milliseconds per gradient step (``dqn_loss``, backward, fused Adam, as in training) at ``batch_size``.

    The minibatch holds the env's own observations from random play (their
    values do not change the cost); the first steps are warm-up, not timed.
    """
    import torch

    torch.set_num_threads(threads)
    envs = gym.make_vec(env_id, num_envs=batch_size, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, int(envs.single_action_space.n), batch_size)
    next_obs, reward, term, _, _ = envs.step(actions)
    envs.close()
    net, target, table, optimizer = build_learner(Config(env_id=env_id))
    target.load_state_dict(net.state_dict())

    def arrays(o: dict) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in o.items() if k != "mission"}

    batch = {"mission": table.ids(list(obs["mission"])), "obs": arrays(obs), "next_obs": arrays(next_obs), "action": actions,
             "reward": reward.astype(np.float32), "terminated": term}

    def step() -> None:
        loss, _ = dqn_loss(net, target, batch, Config.gamma)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    for _ in range(max(1, steps // 10)):
        step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return (time.perf_counter() - start) / steps * 1e3


def loop(env_id: str, frames: int, threads: int, learn: bool, **overrides) -> tuple[float, float]:
    """Frames/s of :func:`langgoal_baselines.dqn.train` (with or without gradient steps): (steady, whole run).

    ``steady`` is read from the run's own progress log between its first and
    last rows (a tenth of the frames apart), so it leaves out what a long run
    pays once: imports, the first and last evaluations, the final checkpoint.
    ``whole run`` includes them.
    """
    cfg = Config(env_id=env_id, total_frames=frames, eval_every=10**12, checkpoint_every=10**12, log_every=max(1, frames // 10),
                 threads=threads, learning_starts=0 if learn else 10**12, **overrides)
    with tempfile.TemporaryDirectory() as d:
        start = time.perf_counter()
        summary = train(cfg, d, progress=False)
        whole = summary["frames"] / (time.perf_counter() - start)
        with open(f"{d}/progress.csv") as f:
            rows = list(csv.DictReader(f))
    first, last = rows[0], rows[-1]
    steady = (int(last["frame"]) - int(first["frame"])) / max(float(last["wall"]) - float(first["wall"]), 1e-9)
    return steady, whole


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="LangGoal/KGW-Single-v0")
    p.add_argument("--frames", type=int, default=30_000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--train-every", type=int, default=Config.train_every)
    p.add_argument("--teacher-k", type=int, default=Config.teacher_k, help="advice per teacher and episode (0 = every description)")
    args = p.parse_args(argv)
    print(f"{args.env}, {args.frames} frames, torch threads {args.threads}, train every {args.train_every} frames, "
          f"teacher k {args.teacher_k}")
    print(f"batched env alone (random actions): {env_only(args.env, args.frames):>10,.0f} frames/s")
    print("                                    steady frames/s  (whole run, start-up included)")
    for name, learn, extra in (("loop without learning:", False, {}), ("full ACTRCE-DQN training loop:", True, {"train_every": args.train_every})):
        steady, whole = loop(args.env, args.frames, args.threads, learn, teacher_k=args.teacher_k, **extra)
        print(f"{name:<36}{steady:>10,.0f}       ({whole:,.0f})")
    ms = gradient_step_ms(args.env, args.threads, Config.batch_size)
    print(f"one gradient step alone, batch {Config.batch_size}: {ms:>7.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
