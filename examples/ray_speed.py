"""Speed of evaluation and A3C through Ray against the local paths, in one run (a measurement, not a test).

::

    python examples/ray_speed.py --workers 2
    python examples/ray_speed.py --workers 2 --chunks 25,50,100 --a3c-frames 0   # the chunk-size sweep only

Ray is started here with ``--workers`` CPUs (its start is timed apart). Then:

* Evaluation: ``--agent`` on ``--env``'s four splits (``--episodes`` per split), with the local
  ``workers=N`` pool (what ``langgoal evaluate --workers N`` runs: N spawned processes) and
  with :class:`~langgoal_envs.evaluation.ray_backend.RayCluster` (``--ray``) at each chunk size
  of ``--chunks``; episodes/s of each, Ray's as a share of local, and whether the outcomes are
  identical. Ray's workers are warmed by one small evaluation first (on a running cluster
  they stay up between evaluations); the local pool starts its processes in every run, as the
  command does.
* A3C: ``--a3c-frames`` KGW-Single frames with ``--workers`` Hogwild processes
  (:func:`langgoal_baselines.a3c.train`) and with as many Ray actors
  (:func:`langgoal_baselines.a3c_ray.train`); frames/s over the run (start-up included) and
  between its last two progress rows (steady state); and the Ray driver's own time per update
  (the Adam step and the weights it sends back), which caps A3C on Ray whatever the worker count.

The load average is printed before and after: on a shared machine other processes take
cores, which lowers both figures alike; the ratios measured in the same run are what carry over.
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
import time
from pathlib import Path

import ray

from langgoal_envs.evaluation import Protocol, run_protocol
from langgoal_envs.evaluation.ray_backend import RAY_CHUNK, RayCluster


def _timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def bench_eval(args: argparse.Namespace) -> None:
    """Episodes/s of the local pool and of Ray at each chunk size (see the module docstring)."""
    protocol = Protocol(episodes_per_split={"kgw": args.episodes, "doom": args.episodes})
    n = 4 * args.episodes

    def play(workers):
        return run_protocol(args.agent, args.env, "all", protocol=protocol, workers=workers, progress=False).outcomes

    small = Protocol(episodes_per_split={"kgw": 2 * args.workers, "doom": 2 * args.workers})
    run_protocol(args.agent, args.env, "train", protocol=small, workers=RayCluster(chunk=1), progress=False)  # warm
    print(f"\nevaluation: {args.agent} on {args.env}, {n} episodes, {args.workers} workers")
    for rep in range(args.repeats):
        local, t_local = _timed(lambda: play(args.workers))
        print(f"  local --workers {args.workers}: {n / t_local:8.1f} episodes/s ({t_local:.1f} s)")
        for chunk in args.chunks:
            remote, t_ray = _timed(lambda: play(RayCluster(chunk=chunk)))
            print(f"  ray, chunk {chunk:>4}:     {n / t_ray:8.1f} episodes/s ({t_ray:.1f} s)  "
                  f"{t_local / t_ray:6.1%} of local  identical: {remote == local}")


def _fps(run: Path) -> tuple[float, float]:
    """(frames/s over the run, frames/s between its last two progress rows)."""
    with (run / "progress.csv").open() as f:
        rows = list(csv.DictReader(f))
    a, b = rows[-2], rows[-1]
    steady = (int(b["frame"]) - int(a["frame"])) / max(float(b["wall"]) - float(a["wall"]), 1e-9)
    return float(b["fps"]), steady


def driver_ms_per_update(cfg, updates: int = 300) -> float:
    """The Ray driver's own work per A3C update: a gradient taken from the object store, the Adam step,
    the weights put there for the worker (as :func:`langgoal_baselines.a3c_ray.train` does them).

    This bounds A3C on Ray at ``rollout / (this)`` frames/s however many workers play.
    """
    import torch

    from langgoal_baselines import a3c
    from langgoal_baselines.a3c_ray import flat, unflat
    from langgoal_baselines.agent import build_network

    torch.set_num_threads(1)
    net, _ = build_network(cfg.env_id, cfg.encoder, **a3c.net_options(cfg))
    params = list(net.parameters())
    optimizer = a3c.make_optimizer(cfg, net, a3c.shared_optimizer_state(cfg, net))
    grad = ray.put(flat([torch.randn_like(p) * 1e-3 for p in params]))
    start = time.perf_counter()
    for _ in range(updates):
        a3c.apply_gradient(net, optimizer, unflat(ray.get(grad), params))
        ray.put(flat(params))
    return 1000 * (time.perf_counter() - start) / updates


def bench_a3c(args: argparse.Namespace) -> None:
    """Frames/s of Hogwild A3C and of A3C on Ray at the same worker count."""
    from langgoal_baselines import a3c, a3c_ray

    frames = args.a3c_frames
    settings = dict(env_id="LangGoal/KGW-Single-v0", total_frames=frames, workers=args.workers, eval_every=10**9,
                    eval_episodes=16, log_every=max(frames // 5, 1), checkpoint_every=10**9)
    print(f"\nA3C on KGW-Single: {frames} frames, {args.workers} workers (frames/s: whole run / steady)")
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeats):
            local_dir, ray_dir = Path(tmp) / f"local{rep}", Path(tmp) / f"ray{rep}"
            a3c.train(a3c.Config(**settings), local_dir, progress=False)
            a3c_ray.train(a3c.Config(**settings), ray_dir, progress=False)
            (lw, ls), (rw, rs) = _fps(local_dir), _fps(ray_dir)
            print(f"  local Hogwild: {lw:7.1f} / {ls:7.1f}   ray actors: {rw:7.1f} / {rs:7.1f}   "
                  f"ray/local {rw / lw:6.1%} / {rs / ls:6.1%}")
    cfg = a3c.Config(**settings)
    ms = driver_ms_per_update(cfg)
    print(f"  ray driver: {ms:.2f} ms per update (gradient get, Adam step, weights put): at most {1000 * cfg.rollout / ms:,.0f} frames/s "
          f"with {cfg.rollout}-step rollouts, however many workers")


def main(argv: list[str] | None = None) -> None:
    """Measure and print (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--workers", type=int, default=2, help="local processes, Ray CPUs and A3C workers (default %(default)s)")
    p.add_argument("--agent", default="actrce-dqn", help="agent spec for the evaluation (default %(default)s: a shipped net)")
    p.add_argument("--env", default="LangGoal/KGW-Single-v0")
    p.add_argument("--episodes", type=int, default=1000, help="episodes per split (default %(default)s, the protocol's)")
    p.add_argument("--chunks", default=str(RAY_CHUNK), help="comma list of Ray chunk sizes (default %(default)s)")
    p.add_argument("--a3c-frames", type=int, default=10_000, help="A3C frames per run; 0 skips A3C (default %(default)s)")
    p.add_argument("--repeats", type=int, default=1)
    args = p.parse_args(argv)
    args.chunks = [int(c) for c in args.chunks.split(",")]
    print(f"load average before: {os.getloadavg()}, {os.cpu_count()} CPUs")
    _, t_init = _timed(lambda: ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False))
    print(f"ray.init: {t_init:.1f} s")
    try:
        if args.episodes > 0:
            bench_eval(args)
        if args.a3c_frames > 0:
            bench_a3c(args)
    finally:
        ray.shutdown()
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
