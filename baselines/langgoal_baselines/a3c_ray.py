"""GA-A3C on a Ray cluster: ``langgoal-train --algo a3c --ray ADDRESS --workers N``.

The algorithm of :mod:`langgoal_baselines.a3c`, with its workers as Ray actors (one CPU
each) instead of Hogwild processes. Each actor holds an :class:`~langgoal_baselines.a3c.Player`
(its env, sampling and copy of the net, seeded as a Hogwild worker of the same rank
is). Asked for a rollout with the current weights, it loads them, plays up to
``rollout`` steps and computes the rollout's clipped gradient
(:func:`~langgoal_baselines.a3c.compute_gradient`), which it sends back with the
frames played and the episode's outcome. The driver holds the parameters: it applies
each gradient as it arrives with the run's one optimizer
(:func:`~langgoal_baselines.a3c.apply_gradient`; one Adam state for every worker,
stepped in arrival order) and hands that worker the fresh weights. As in the Hogwild
run, a gradient is computed on the weights its rollout started from and lands on
whatever the other workers' updates made of them meanwhile.

The rest is :class:`~langgoal_baselines.a3c.Monitor`, as in the local run: the same
:class:`~langgoal_baselines.a3c.Config`, outputs (``progress.csv``, ``eval.csv``,
``checkpoint.pt``, ``agent.pt``, ``summary.json``) and checkpoint format, so a run
started on Ray resumes locally and the other way round. The driver applies one update
at a time, so every evaluation and checkpoint falls between updates.

``address=None`` starts Ray on this machine; an already connected Ray is used as it is
(and left running). Every worker takes one CPU: a cluster with fewer CPUs than
``workers`` is refused rather than left waiting. A worker that fails or dies stops the
run with its error, as in the local run; ``--resume`` goes on from the last checkpoint.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from langgoal_baselines import a3c


def flat(tensors: list[torch.Tensor]) -> np.ndarray:
    """The tensors as one float32 vector: one buffer crosses Ray (a state dict of tensors, pickled one by one,
    took twice as long to put: 6.1 against 3.1 ms for the KGW-Single net's 0.5M parameters, measured)."""
    return torch.cat([t.detach().reshape(-1) for t in tensors]).numpy()


def unflat(vector: np.ndarray, like: list[torch.Tensor]) -> list[torch.Tensor]:
    """:func:`flat` undone: tensors shaped as ``like``, in a fresh (writable) copy of ``vector``."""
    return [t.view_as(ref) for t, ref in zip(torch.from_numpy(np.array(vector)).split([r.numel() for r in like]), like)]


def apply_flat(model: torch.nn.Module, optimizer: torch.optim.Optimizer,
               grads: tuple[np.ndarray, list[bool]]) -> None:
    """A worker's gradient (as :meth:`RolloutWorker.rollout` returns it) applied to ``model`` by ``optimizer``."""
    vector, present = grads
    params = list(model.parameters())
    pieces = iter(unflat(vector, [p for p, has in zip(params, present, strict=True) if has]))
    a3c.apply_gradient(model, optimizer, [next(pieces) if has else None for has in present])


class RolloutWorker:
    """A Ray actor's body: one :class:`~langgoal_baselines.a3c.Player` that returns rollout gradients."""

    def __init__(self, cfg: a3c.Config, rank: int, instructions: list[str], start_frame: int) -> None:
        torch.set_num_threads(1)
        self.cfg = cfg
        self.player = a3c.Player(cfg, rank, instructions, start_frame)

    def rollout(self, weights: np.ndarray) -> tuple[tuple[np.ndarray, list[bool]] | None, int, dict[str, Any]]:
        """Play a rollout with ``weights`` (the parameters, :func:`flat`); ``(gradient, frames, stats)``.

        The gradient is :func:`flat` over the parameters that have one, with a flag per parameter
        (a frozen one has none, and the optimizer skips it, as in the Hogwild run); None without learning.
        """
        player = self.player
        params = list(player.local.parameters())
        with torch.no_grad():
            for p, w in zip(params, unflat(weights, params)):
                p.copy_(w)
        rollout, episode = player.play()
        stats: dict[str, Any] = {}
        grads = None
        if self.cfg.learn:
            stats = a3c.compute_gradient(player.local, rollout, self.cfg)
            present = [p.grad is not None for p in params]
            grads = flat([p.grad for p in params if p.grad is not None]), present
        player.next_episode()
        if episode is not None:
            stats.update(episode)
        return grads, len(rollout.actions), stats

    def close(self) -> None:
        """Close the env."""
        self.player.close()


def train(cfg: a3c.Config, run_dir: str | Path, resume: bool = False, progress: bool = True,
          address: str | None = None) -> dict[str, Any]:
    """Train one A3C agent with ``cfg.workers`` Ray actors; what :func:`langgoal_baselines.a3c.train` writes and returns.

    ``address``: the Ray cluster to join (``auto``, ``HOST:6379``, ``ray://HOST:10001``); ``None`` or
    ``""`` starts Ray here, unless this process is connected to one already.
    """
    from langgoal_envs.evaluation.ray_backend import import_ray

    ray = import_ray()
    monitor = a3c.Monitor(cfg, run_dir, resume, progress)
    cfg, c, model = monitor.cfg, monitor.c, monitor.net
    optimizer = a3c.make_optimizer(cfg, model, monitor.opt_state)
    started = not ray.is_initialized()
    if started:
        ray.init(address=address or None)
    actors: list[Any] = []
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        if cfg.workers > cpus:
            raise ValueError(f"workers={cfg.workers}; the Ray cluster has {cpus:g} CPUs and each worker takes one")
        frames, updates = int(c["frame"]), int(c["updates"])
        monitor.counts = lambda: (frames, updates)
        monitor.start()
        remote = ray.remote(num_cpus=1)(RolloutWorker)
        actors = [remote.remote(cfg, rank, list(monitor.table.strings), frames) for rank in range(cfg.workers)]
        pending: dict[Any, int] = {}

        params = list(model.parameters())

        def ask(rank: int, weights: Any) -> None:
            pending[actors[rank].rollout.remote(weights)] = rank

        weights = ray.put(flat(params))  # a copy: later updates do not reach it
        for rank in range(cfg.workers):
            ask(rank, weights)
        monitor.open_bar()
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            rank = pending.pop(ref)
            try:
                grads, n, stats = ray.get(ref)
            except ray.exceptions.RayError as err:
                raise RuntimeError(f"A3C worker {rank} failed:\n{err}") from err
            if grads is not None:
                apply_flat(model, optimizer, grads)
                updates += 1
            frames += n
            monitor.receive(stats)
            monitor.tick()
            if frames < cfg.total_frames:  # as a Hogwild worker checks before each rollout
                ask(rank, ray.put(flat(params)))
        for actor in actors:
            ray.get(actor.close.remote())
    finally:
        for actor in actors:
            ray.kill(actor)
        monitor.close_bar()
        if started:
            ray.shutdown()
    return monitor.finish()
