"""Training-speed benchmark: frames/s of the whole ACTRCE-DQN or A3C loop, next to references measured in the same run.

    python -m langgoal_baselines.bench --frames 60000 --threads 2 --train-every 32
    python -m langgoal_baselines.bench --algo a3c --workers 2 --frames 60000
    python -m langgoal_baselines.bench --algo a3c --env LangGoal/Doom-Easy-v0 --frame 84x150 --frames 6000
    python -m langgoal_baselines.bench --env LangGoal/Doom-Easy-v0 --frame 84x150 --frames 3000 --train-every 4

Prints, for the same machine and moment: the batched env alone (random
actions), the loop without gradient steps (acting, recording, relabelling,
buffer writes), and the full training loop (everything: acting, relabelling,
learning, logging, evaluation off), each in frames/s; and the milliseconds of
one gradient step alone (Double-DQN loss, backward, Adam) on a minibatch of
the env's own observations, which bounds the full loop's rate, with its
arithmetic (GFLOP counted by torch's ``FlopCounterMode``) as a share of this
machine's float32 peak, a 2048x2048 matmul on the same threads timed in the
same run. Then each part's cost per frame played, from the same run's rates: the env (1 / env
alone), acting (the loop without learning less the env: inference, the frame shrink, recording,
relabelling, buffer writes) and learning (the full loop less the loop without learning), and each
loop's rate as a share of the env alone's (ratios to a reference timed minutes apart under the same
load: on a shared machine they move less than the rates). ``--against DIR`` runs another checkout's
bench (``git worktree add DIR REV``) at the same time and prints this version's speed-up on every line
(:func:`side_by_side`). ``--precision`` (DQN) times the step at
that precision; ``auto`` and ``bfloat16`` first print the probe of
:func:`langgoal_baselines.precision.probe` (a forward and backward pass in float32 and in bfloat16
autocast) and what ``auto`` picks from it. Runs take
the env's preset (``Config.for_env`` of the algorithm's Config, from the
registry: for DQN on ViZDoom one update every 4 frames on easy, 16 on hard,
each on a run of 32 consecutive frames, frames shrunk to
``config.DOOM_FRAME``); ``--train-every`` and ``--frame`` override it
(``--frame ''`` for the full frame). ``--algo`` takes the registry's names and
labels (``actrce``, the default, is DQN with the ACTRCE teachers); the bench
has a step-cost measurement for DQN and A3C (:data:`BENCHES`).

``--algo a3c``: the env alone is one single env per worker process (random
actions, all workers at once), the loop without learning is
:func:`langgoal_baselines.a3c.train` with ``learn=False`` (acting with the
net, sampling, counting; no loss or update), the full loop is training, and
the step cost is one update on a full rollout (loss on ``rollout`` frames,
backward, clip, optimizer step on the shared parameters, one thread).
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np

from langgoal_baselines import a3c, algorithms
from langgoal_baselines.agent import played_obs
from langgoal_baselines.buffer import ReplayBuffer
from langgoal_baselines.config import PRECISIONS, family_facts
from langgoal_baselines.dqn import Config, build_learner, gradient_step, loss_for, minibatch, obs_layout, train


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


def matmul_gflops(threads: int, n: int = 2048, repeats: int = 5) -> float:
    """GFLOP/s of the best of ``repeats`` float32 ``n x n`` matmuls on ``threads`` torch threads: the machine's peak here."""
    import torch

    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    return 2 * n**3 / best / 1e9


def counted_gflop(fn) -> float:
    """GFLOP that torch's ``FlopCounterMode`` counts in one call of ``fn`` (convolutions and matmuls, forward and backward)."""
    from torch.utils.flop_counter import FlopCounterMode

    from langgoal_baselines import networks

    # counted on the module path: the fused conv+ReLU kernels do the same arithmetic, in an op the counter skips
    fused, networks.FUSED_CONV_RELU = networks.FUSED_CONV_RELU, False
    counter = FlopCounterMode(display=False)
    try:
        with counter:
            fn()
    finally:
        networks.FUSED_CONV_RELU = fused
    return counter.get_total_flops() / 1e9


def arithmetic(ms: float, gflop: float, peak: float) -> str:
    """`` (5.06 GFLOP: 50.6 GFLOP/s, 38% of the matmul peak)``: a step's work and its share of ``peak``."""
    rate = gflop / (ms / 1e3)
    return f" ({gflop:.2f} GFLOP: {rate:.1f} GFLOP/s, {rate / peak:.0%} of the matmul peak)"


def gradient_step_ms(cfg: Config, steps: int = 100, precision: str = "float32") -> tuple[float, float]:
    """``(milliseconds, GFLOP)`` per gradient step of ``cfg``'s run (its loss, backward, fused Adam, as in training).

    The minibatch is drawn as training draws it (:func:`~langgoal_baselines.dqn.minibatch`: transitions,
    or runs of consecutive frames for a recurrent net) from a buffer of the env's own random-play
    episodes (their values do not change the cost); the first steps are warm-up, not timed.
    """
    import torch

    torch.set_num_threads(cfg.threads)
    net, target, table, optimizer = build_learner(cfg)
    target.load_state_dict(net.state_dict())
    recurrent = getattr(net, "recurrent", False)
    need = cfg.batch_size * (cfg.sequence_length if recurrent else 1)
    env = gym.make(cfg.env_id)
    buffer = ReplayBuffer(max(need, 64) * 4, obs_layout(env.observation_space, cfg.frame_shape), store_next=not recurrent)
    rng = np.random.default_rng(0)
    seed = 0
    while len(buffer) < need:
        obs, _ = env.reset(seed=seed)
        seed += 1
        frames, actions, rewards, flags = [obs], [], [], []
        while True:
            actions.append(int(rng.integers(env.action_space.n)))
            obs, reward, term, trunc, _ = env.step(actions[-1])
            frames.append(obs)
            rewards.append(reward)
            flags.append(term)
            if term or trunc:
                break
        arrays = played_obs(net, {k: np.stack([f[k] for f in frames]) for k in buffer.obs})  # stored as training stores them
        buffer.add_episode(arrays, np.asarray(actions), np.asarray(rewards, dtype=np.float32), np.asarray(flags),
                           table.id(frames[0]["mission"]))
    env.close()
    batch = minibatch(cfg, buffer, rng, recurrent)
    loss_fn = loss_for(net, cfg.n_step)

    def step() -> None:
        gradient_step(net, target, optimizer, loss_fn, batch, cfg.gamma, precision)

    for _ in range(max(1, steps // 10)):
        step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return (time.perf_counter() - start) / steps * 1e3, counted_gflop(step)


def loop(env_id: str, frames: int, threads: int, learn: bool, **overrides) -> tuple[float, float]:
    """Frames/s of :func:`langgoal_baselines.dqn.train` (with or without gradient steps): (steady, whole run)."""
    cfg = Config.for_env(env_id, total_frames=frames, eval_every=10**12, checkpoint_every=10**12,
                         log_every=max(1, frames // 10), eval_episodes=16, threads=threads,
                         learning_starts=0 if learn else 10**12, **overrides)
    return timed_run(train, cfg)


def timed_run(train_fn, cfg) -> tuple[float, float]:
    """``(steady, whole run)`` frames/s of one training run in a temporary folder.

    ``steady`` is read from the run's own progress log between its first and
    last rows (a tenth of the frames apart), so it leaves out what a long run
    pays once: imports, worker start-up, the first and last evaluations, the
    final checkpoint. ``whole run`` includes them.
    """
    with tempfile.TemporaryDirectory() as d:
        start = time.perf_counter()
        summary = train_fn(cfg, d, progress=False)
        whole = summary["frames"] / (time.perf_counter() - start)
        with open(f"{d}/progress.csv") as f:
            rows = list(csv.DictReader(f))
    first, last = rows[0], rows[-1]
    steady = (int(last["frame"]) - int(first["frame"])) / max(float(last["wall"]) - float(first["wall"]), 1e-9)
    return steady, whole


def _env_alone(env_id: str, steps: int, seed: int) -> float:
    """Frames/s of one single env with random actions (one A3C worker's env)."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n = int(env.action_space.n)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(n)))
        if term or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def envs_alone(env_id: str, frames: int, workers: int) -> float:
    """Frames/s of ``workers`` processes each stepping its own env at once (the sum of their rates)."""
    import torch.multiprocessing as mp

    with mp.get_context("spawn").Pool(workers) as pool:
        return float(sum(pool.starmap(_env_alone, [(env_id, frames // workers, k) for k in range(workers)])))


def a3c_update_ms(cfg: a3c.Config, steps: int = 50) -> tuple[float, float]:
    """``(milliseconds, GFLOP)`` of one A3C update on a full rollout (loss, backward, clip, optimizer step), one thread."""
    import copy

    import torch

    torch.set_num_threads(1)
    net, table = a3c.build_network(cfg.env_id, cfg.encoder, **a3c.net_options(cfg))
    shared = copy.deepcopy(net)
    optimizer = a3c.make_optimizer(cfg, shared, a3c.shared_optimizer_state(cfg, shared))
    env = gym.make(cfg.env_id)
    obs, _ = env.reset(seed=0)
    env.close()
    image, history = a3c.obs_tensors(a3c.batch_of_one(obs))
    n = cfg.rollout
    rollout = a3c.Rollout(torch.as_tensor(table.ids([obs["mission"]])), None, [image[0]] * n,
                          [] if history is None else [history[0]] * n, [0] * n, [0.0] * n, 0.0)

    def update() -> None:
        net.load_state_dict(shared.state_dict())  # a worker's sync, then its update
        a3c.learn(net, shared, optimizer, rollout, cfg)

    for _ in range(5):
        update()
    start = time.perf_counter()
    for _ in range(steps):
        update()
    return (time.perf_counter() - start) / steps * 1e3, counted_gflop(update)


def main_a3c(args: argparse.Namespace) -> int:
    """The ``--algo a3c`` bench (see the module docstring)."""
    base = dict(env_id=args.env, total_frames=args.frames, workers=args.workers, frame=args.frame, eval_every=10**12,
                eval_episodes=min(16, a3c.Config.eval_episodes), checkpoint_every=10**12, log_every=max(1, args.frames // 10))
    frame = a3c.Config(**base).frame  # resolved: the env's default where --frame is not given (None)
    print(f"{args.env}, A3C, {args.frames} frames, {args.workers} workers (one thread each), rollout {a3c.Config.rollout}"
          + (f", frames shrunk to {frame}" if frame else ""))
    print(f"env alone, one per worker (random actions): {envs_alone(args.env, args.frames, args.workers):>10,.0f} frames/s")
    print("                                    steady frames/s  (whole run, start-up included)")
    for name, learn in (("loop without learning:", False), ("full A3C training loop:", True)):
        steady, whole = timed_run(a3c.train, a3c.Config(**base, learn=learn))
        print(f"{name:<36}{steady:>10,.0f}       ({whole:,.0f})")
    peak = matmul_gflops(1)
    print(f"float32 matmul peak, 1 thread: {peak:>10,.1f} GFLOP/s")
    ms, gflop = a3c_update_ms(a3c.Config(**base))
    print(f"one update alone, rollout of {a3c.Config.rollout}: {ms:>7.1f} ms" + arithmetic(ms, gflop, peak))
    return 0


def main_dqn(args: argparse.Namespace) -> int:
    """The DQN bench (see the module docstring)."""
    given = {"algo": args.algo, "teachers": args.teachers, "teacher_k": args.teacher_k,
             **({} if args.frame is None else {"frame": args.frame}),
             **({} if args.train_every is None else {"train_every": args.train_every})}
    cfg = Config.for_env(args.env, threads=args.threads, **given)
    recurrent = family_facts(cfg.env_id).first_person  # the first-person (Doom) net is recurrent
    shape = f"{cfg.batch_size} x {cfg.sequence_length} consecutive frames" if recurrent else f"{cfg.batch_size}"
    print(f"{args.env}, {args.frames} frames, torch threads {args.threads}, train every {cfg.train_every} frames, "
          f"batch {shape}, " + (f"frames shrunk to {cfg.frame}, " if cfg.frame else "") + f"teacher k {args.teacher_k}")
    env_rate = env_only(args.env, args.frames, cfg.num_envs)
    print(f"batched env alone (random actions): {env_rate:>10,.0f} frames/s")
    print("                                    steady frames/s  (whole run, start-up included)")
    full = f"full {algorithms.ALGORITHMS['dqn'].display_name(cfg.teachers)} training loop:"  # ACTRCE-DQN by default
    rates = []
    for name, learn in (("loop without learning:", False), (full, True)):
        steady, whole = loop(args.env, args.frames, args.threads, learn, precision=args.precision, **given)
        rates.append(steady)
        print(f"{name:<36}{steady:>10,.0f}       ({whole:,.0f})")
    print(per_frame(env_rate, *rates))
    peak = matmul_gflops(args.threads)
    print(f"float32 matmul peak, {args.threads} thread{'s' if args.threads > 1 else ''}: {peak:>10,.1f} GFLOP/s")
    precision = args.precision
    if precision != "float32":
        precision, ms = precision_probe(cfg, precision)
        print(f"precision probe, one forward and backward pass: float32 {ms['float32']:.1f} ms, bfloat16 autocast "
              f"{ms['bfloat16']:.1f} ms ({ms['bfloat16'] / ms['float32']:.2f}x); {args.precision} -> {precision}")
    ms, gflop = gradient_step_ms(cfg, args.steps, precision)
    print(f"one gradient step alone, batch {shape}: {ms:>7.1f} ms" + arithmetic(ms, gflop, peak)
          + ("" if precision == "float32" else f" [{precision} autocast]"))
    return 0


def per_frame(env: float, acting: float, full: float) -> str:
    """Lines of each part's milliseconds per frame played (env; acting = the loop without learning less the env;
    learning = the full loop less the loop without learning), with each loop's rate as a share of the env alone's."""
    return (f"{'env, per frame played:':<36}{1e3 / env:>10.2f} ms\n"
            f"{'acting, per frame played:':<36}{1e3 / acting - 1e3 / env:>10.2f} ms  (loop without learning / env alone "
            f"{acting / env:.2f})\n"
            f"{'learning, per frame played:':<36}{1e3 / full - 1e3 / acting:>10.2f} ms  (full loop / env alone "
            f"{full / env:.2f})")


def precision_probe(cfg: Config, requested: str) -> tuple[str, dict[str, float]]:
    """``(what requested resolves to, probe milliseconds)`` on a fresh learner of ``cfg`` (as a run's start probes)."""
    import gymnasium as gym

    from langgoal_baselines import precision as precisions
    from langgoal_baselines.dqn import Learner

    env = gym.make(cfg.env_id)
    learner = Learner(replace(cfg, precision="float32"), None, obs_layout(env.observation_space, cfg.frame_shape),
                      int(env.action_space.n))
    env.close()
    work = learner.probe_work(obs_layout(env.observation_space, cfg.frame_shape))
    ms = precisions.probe(work)
    return (precisions.pick(ms) if requested == "auto" else requested), ms


#: The bench of each registered algorithm that has one (by learner name).
BENCHES = {"dqn": main_dqn, "a3c": main_a3c}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="LangGoal/KGW-Single-v0")
    p.add_argument("--frames", type=int, default=30_000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--train-every", type=int, default=None, help="frames per gradient step (default: the env's preset)")
    p.add_argument("--precision", default="float32", choices=PRECISIONS,
                   help="DQN: the gradient step's arithmetic (auto and bfloat16 print the probe first; default %(default)s)")
    p.add_argument("--steps", type=int, default=100, help="DQN gradient steps timed for the step cost (after a tenth as warm-up)")
    p.add_argument("--teacher-k", type=int, default=Config.teacher_k, help="advice per teacher and episode (0 = every description)")
    p.add_argument("--algo", default="actrce", choices=algorithms.algo_choices(),
                   help="which training loop: a learner or a run label of the registry (default %(default)s)")
    p.add_argument("--teachers", default=None, choices=algorithms.teacher_groups(),
                   help="the teacher group (default: the one --algo names)")
    p.add_argument("--workers", type=int, default=a3c.Config().workers, help="A3C worker processes (default: the CPU count)")
    p.add_argument("--frame", default=None, help="Doom: HxW frames shrunk to in the agent, '' for the full frame "
                                                 "(default: the training default, config.DOOM_FRAME on Doom)")
    p.add_argument("--against", default=None, metavar="DIR",
                   help="a checkout of another version (git worktree add DIR REV): its own bench runs with the same "
                        "flags at the same time, side by side, and each line is printed as a ratio to its")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = p.parse_args(argv)
    try:
        algorithm, _ = algorithms.resolve(args.algo, args.teachers)
    except ValueError as e:
        p.error(str(e))
    if algorithm.name not in BENCHES:
        p.error(f"--algo {args.algo}: no bench for {algorithm.name!r}; benches exist for {sorted(BENCHES)}")
    if args.against is None:
        return BENCHES[algorithm.name](args)
    if not (Path(args.against) / "baselines" / "langgoal_baselines" / "bench.py").is_file():
        p.error(f"--against {args.against!r}: no baselines/langgoal_baselines/bench.py there; name a checkout of this "
                "repository (git worktree add DIR REV)")
    return side_by_side(argv, Path(args.against), lambda: BENCHES[algorithm.name](args))


def _rates(text: str) -> dict[str, tuple[float, bool]]:
    """``{line name: (its number, whether it is a time)}`` of a bench's output (lines ``name: number ...``)."""
    out = {}
    for line in text.splitlines():
        name, _, rest = line.partition(":")
        words = rest.split()
        try:
            out[name.strip()] = (float(words[0].replace(",", "")), len(words) > 1 and words[1] == "ms")
        except (IndexError, ValueError):
            continue
    return out


def side_by_side(argv: list[str], other: Path, here: Callable[[], int]) -> int:
    """This version's bench and ``other``'s (its own code, the same flags but ``--against``), run at the same time,
    one process each; then each line both print as this version's speed-up over the other's (rates: here /
    there; milliseconds: there / here). Both share the machine's load alike, so the ratios hold where rates move;
    but the two go through their parts at their own pace, so a short part (the env alone) may overlap another
    part of the other run: give enough ``--frames`` that each loop runs for a minute or more."""
    import contextlib
    import io
    import os
    import subprocess

    flags = [a for i, a in enumerate(argv) if not (a == "--against" or a.startswith("--against=")
                                                   or (i and argv[i - 1] == "--against"))]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(other), str(other / "baselines")])}
    proc = subprocess.Popen([sys.executable, "-m", "langgoal_baselines.bench", *flags], cwd=other, env=env,
                            stdout=subprocess.PIPE, text=True)
    mine = io.StringIO()
    with contextlib.redirect_stdout(mine):
        code = here()
    theirs, _ = proc.communicate()
    print(mine.getvalue(), end="")
    if code or proc.returncode:
        print(f"--against {other}: its bench exited with {proc.returncode}", file=sys.stderr)
        return code or proc.returncode
    a, b = _rates(mine.getvalue()), _rates(theirs)
    print(f"side by side with {other} (run at the same time; speed-up of this version, > 1 is faster):")
    for name, (value, is_time) in a.items():
        if name in b and value > 0 and b[name][0] > 0:
            ratio = b[name][0] / value if is_time else value / b[name][0]
            print(f"  {name:<58} {ratio:>6.2f}x  ({value:,.1f} against {b[name][0]:,.1f}{' ms' if is_time else ''})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
