"""GA-A3C on LangGoal envs, in one file (CleanRL style): Hogwild worker processes on shared parameters.

The gated-attention A3C of Chaplot et al. (2018), as in their public code
(``DeepRL-Grounding``: ``models.py``, ``a3c_train.py``, ``a3c_test.py``); on
ViZDoom its net is :class:`~langgoal_baselines.networks.DoomNet` with the
actor-critic head (convs 128 8x8/4, 64 4x4/2, 64 4x4/2; GRU 256 over 32-d
word embeddings; a sigmoid gate of 64 over the conv channels; FC 256;
LSTMCell 256; a 32-d embedding of the episode's step; actor and critic). On
KGW it is appendix C's KGW net with actor and critic layers on its FC 256.
Advice relabelling does not apply to on-policy A3C: this is the no-advice
reference, as in the paper.

How it runs: the main process holds the shared net (``share_memory``) and,
for Adam, the shared optimizer state (moments and step count). ``workers``
processes (``torch.multiprocessing``, spawned, one compute thread each) each
play their own env and loop: copy the shared weights, play up to
``rollout`` steps (an episode's end cuts a rollout short, as in their code),
compute the loss on the rollout, clip the gradient norm to ``grad_clip``
and step the optimizer on the shared parameters with it, without locks
(Hogwild). The main process meanwhile logs, evaluates and checkpoints
through :class:`~langgoal_baselines.run.Run`, the machinery ``dqn.py`` uses.
For a checkpoint or an evaluation it takes every worker's lock, which a
worker holds for one rollout and update, so it copies a state between
updates (counters and weights agree), then lets them go on.
The pieces are shared with :mod:`langgoal_baselines.a3c_ray` (the same
algorithm with Ray actors as workers): :class:`Player` plays rollouts,
:func:`compute_gradient` and :func:`apply_gradient` make an update, and
:class:`Monitor` is the main process's side (run folder, logs, evaluations,
checkpoints, in one format for both).

The loss of a rollout, as in ``a3c_train.py``: GAE advantages (``gae_tau``,
1.0 gives the n-step return's advantage) for the policy gradient, minus
``entropy_coef`` times the policy's entropy, plus ``value_coef`` times the
summed squared error of the value against the n-step return, summed over
the rollout's steps (not averaged). Choices, documented in the README:

* ``value_coef`` 0.5 on the squared error, the usual A3C/A2C weight; their
  code takes ``0.5 * (0.5 * adv**2)``, an effective 0.25 (``--value-coef 0.25``
  reproduces it).
* ``optimizer``: ``sgd``, their code's plain SGD on the shared parameters (the
  default), or ``adam`` (a shared Adam). At their learning rate Adam killed the
  Doom net: after 600k Doom-Easy frames the last conv layer and the FC layer
  had no unit above zero on any frame, so the policy could not see (README,
  "GA-A3C"; ``langgoal-analyze activity``); SGD's net kept seeing.
* Actions are sampled without gradients and the rollout's loss is computed
  afterwards in one batched pass over its frames (an LSTM unrolled from the
  rollout's first state on Doom). The weights do not change during a
  rollout, so this is the same loss as keeping each step's graph, at a
  fraction of the cost.
* A step limit ends an episode: where the net reads the step (the Doom net's
  time embedding) that state is terminal, as in their code; where it does
  not (KGW), the return is bootstrapped from the value of the last observation.
* Evaluation is greedy (the most probable action), as in ``a3c_test.py``.

Frames are env steps, summed over workers. Asynchronous training is not
reproducible step for step; each worker's env and sampling are seeded from
(seed, worker, frame at start), so a resumed run plays new layouts.
"""

from __future__ import annotations

import copy
import os
import queue
import time
import traceback
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.multiprocessing as mp
from torch.nn import functional as F

import langgoal_envs  # noqa: F401  (registers the envs)

from langgoal_baselines.agent import (QAgent, batch_of_one, build_network, env_facts, float_weights, obs_tensors,
                                      played_obs, save_agent)
from langgoal_baselines.config import A3CConfig as Config
from langgoal_baselines.networks import PolicyValue
from langgoal_baselines.run import Run

def net_options(cfg: Config) -> dict[str, Any]:
    """How the agent's net is built (saved in its metadata, so ``load_agent`` rebuilds it)."""
    return {"head": "actor-critic", **({"frame": list(cfg.frame_shape)} if cfg.frame_shape else {})}


# ------------------------------------------------------------------ the loss
def a3c_loss(out: PolicyValue, actions: torch.Tensor, rewards: list[float], bootstrap: float,
             cfg: Config) -> tuple[torch.Tensor, dict[str, float]]:
    """The rollout's loss (``a3c_train.py``): policy gradient with GAE, entropy bonus, weighted value error.

    Args:
        out: logits ``(n, A)`` and values ``(n,)`` of the rollout's ``n`` observations.
        actions: the ``n`` actions taken.
        rewards: the ``n`` rewards.
        bootstrap: value of the observation after the last step (0 where the episode ended there).
    """
    log_probs = F.log_softmax(out.logits, dim=1)
    entropy = -(log_probs.exp() * log_probs).sum(1)
    values = out.value.detach().tolist() + [float(bootstrap)]
    n = len(rewards)
    returns, advantages = [0.0] * n, [0.0] * n
    ret, gae = float(bootstrap), 0.0
    for i in reversed(range(n)):
        ret = rewards[i] + cfg.gamma * ret
        gae = gae * cfg.gamma * cfg.gae_tau + rewards[i] + cfg.gamma * values[i + 1] - values[i]
        returns[i], advantages[i] = ret, gae
    chosen = log_probs.gather(1, actions[:, None]).squeeze(1)
    policy_loss = -(chosen * torch.tensor(advantages)).sum() - cfg.entropy_coef * entropy.sum()
    value_loss = (torch.tensor(returns) - out.value).pow(2).sum()
    loss = policy_loss + cfg.value_coef * value_loss
    return loss, {"policy_loss": float(policy_loss.detach()), "value_loss": float(value_loss.detach()),
                  "entropy": float(entropy.detach().mean())}


# ------------------------------------------------------- shared optimizer
def shared_optimizer_state(cfg: Config, net: torch.nn.Module) -> dict[str, dict[str, torch.Tensor]]:
    """Adam's per-parameter state (step, first and second moments) in shared memory; empty for SGD."""
    if cfg.optimizer == "sgd":
        return {}
    state = {name: {"step": torch.zeros(()), "exp_avg": torch.zeros_like(p.data), "exp_avg_sq": torch.zeros_like(p.data)}
             for name, p in net.named_parameters()}
    for entry in state.values():
        for t in entry.values():
            t.share_memory_()
    return state


def make_optimizer(cfg: Config, shared: torch.nn.Module, state: dict[str, dict[str, torch.Tensor]]) -> torch.optim.Optimizer:
    """The optimizer over the shared parameters; Adam reads and writes the shared ``state`` in place."""
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(shared.parameters(), lr=cfg.learning_rate)
    # fused: one kernel for the whole update (measured 1.0 ms against 6.6 ms per step, KGW-Single net, one thread)
    optimizer = torch.optim.Adam(shared.parameters(), lr=cfg.learning_rate, fused=True)
    for name, p in shared.named_parameters():
        optimizer.state[p] = state[name]  # the same tensors in every worker (Adam updates them in place)
    return optimizer


# ------------------------------------------------------------------ update
@dataclass
class Rollout:
    """Up to ``rollout`` consecutive steps of one episode, as a worker played them."""

    ids: torch.Tensor  # (1,) the mission's instruction id
    first_state: tuple[torch.Tensor, ...] | None  # recurrent state before the first step (None: an episode start)
    images: list[torch.Tensor]
    histories: list[torch.Tensor]  # empty where the env has no history vector
    actions: list[int]
    rewards: list[float]
    bootstrap: float  # value of the observation after the last step (0 where the episode ended there)


def compute_gradient(local: torch.nn.Module, rollout: Rollout, cfg: Config) -> dict[str, float]:
    """The rollout's loss on the worker's net ``local``, backpropagated and clipped to ``grad_clip``.

    The gradient is left in ``local``'s ``.grad`` (``None`` for a parameter the loss does not reach);
    every backend applies it with :func:`apply_gradient`. Returns the loss terms.
    """
    n = len(rollout.actions)
    goal = local.encoder(rollout.ids.expand(n))
    images = torch.stack(rollout.images)
    if getattr(local, "recurrent", False):  # the LSTM unrolled from the rollout's first state
        seq = local.unroll(images[:, None], goal, torch.zeros(n, 1, dtype=torch.bool), rollout.first_state)
        out = PolicyValue(seq.logits[:, 0], seq.value[:, 0])
    else:
        out = local(images, goal, torch.stack(rollout.histories) if rollout.histories else None)
    loss, stats = a3c_loss(out, torch.as_tensor(rollout.actions), rollout.rewards, rollout.bootstrap, cfg)
    local.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(local.parameters(), cfg.grad_clip)
    return stats


def apply_gradient(model: torch.nn.Module, optimizer: torch.optim.Optimizer, grads: list[torch.Tensor | None]) -> None:
    """One optimizer step on ``model``'s parameters with ``grads`` (one per parameter, in order; ``None``: skipped)."""
    for p, grad in zip(model.parameters(), grads, strict=True):
        p.grad = grad
    optimizer.step()


def learn(local: torch.nn.Module, model: torch.nn.Module, optimizer: torch.optim.Optimizer, rollout: Rollout,
          cfg: Config) -> dict[str, float]:
    """One asynchronous update: the rollout's loss on the worker's copy ``local``, its clipped gradient
    applied by ``optimizer`` to the shared ``model``'s parameters. Returns the loss terms."""
    stats = compute_gradient(local, rollout, cfg)
    # Hogwild: no lock; the shared step reads this worker's gradient
    apply_gradient(model, optimizer, [mine.grad for mine in local.parameters()])
    return stats


# ------------------------------------------------------------------ worker
class Player:
    """One worker's env, sampling and net: plays rollouts (Hogwild processes and Ray actors alike).

    Its env and sampling are seeded from (seed, rank, frame at start), so no two workers, and no
    two segments of a resumed run, play the same layouts or samples. ``local`` is the net it
    acts with: the caller loads the current weights into it before :meth:`play`.
    """

    def __init__(self, cfg: Config, rank: int, instructions: list[str], start_frame: int) -> None:
        self.cfg = cfg
        sampling_seed, env_seed = (int(v) for v in np.random.SeedSequence([cfg.seed, rank, start_frame]).generate_state(2))
        self.generator = torch.Generator().manual_seed(sampling_seed)
        self.local, self.table = build_network(cfg.env_id, cfg.encoder, instructions, **net_options(cfg))
        self.recurrent = getattr(self.local, "recurrent", False)
        self.bootstrap_truncated = not getattr(self.local, "timed", False)
        self.env = gym.make(cfg.env_id)
        self.obs, _ = self.env.reset(seed=env_seed)
        self.ids = torch.as_tensor(self.table.ids([self.obs["mission"]]))
        self.state, self.episode_return, self.episode_length = None, 0.0, 0
        self.ended = False

    def play(self) -> tuple[Rollout, dict[str, Any] | None]:
        """Play up to ``rollout`` steps with ``local`` (an episode's end cuts it short).

        Returns the rollout and, where the episode ended in it, ``{"success", "length", "ret"}``
        (else None); call :meth:`next_episode` after the update.
        """
        local, obs, state = self.local, self.obs, self.state
        first_state = state
        images, histories, actions, rewards = [], [], [], []
        ended = terminated = False
        info: dict[str, Any] = {}
        with torch.no_grad():
            goal = local.encoder(self.ids)
            for _ in range(self.cfg.rollout):
                image, history = obs_tensors(played_obs(local, batch_of_one(obs)))  # shrunk once (Doom --frame)
                out, state = local(image, goal, state) if self.recurrent else (local(image, goal, history), None)
                action = int(torch.multinomial(F.softmax(out.logits, 1)[0], 1, generator=self.generator))
                images.append(image[0])
                if history is not None:
                    histories.append(history[0])
                actions.append(action)
                obs, reward, terminated, truncated, info = self.env.step(action)
                rewards.append(float(reward))
                self.episode_return += float(reward)
                self.episode_length += 1
                if terminated or truncated:
                    ended = True
                    break
            if terminated or (ended and not self.bootstrap_truncated):
                bootstrap = 0.0
            else:  # the value of the next observation (the state is not advanced by this look)
                image, history = obs_tensors(played_obs(local, batch_of_one(obs)))
                out = local(image, goal, state)[0] if self.recurrent else local(image, goal, history)
                bootstrap = float(out.value[0])
        self.obs, self.state, self.ended = obs, state, ended
        episode = ({"success": bool(info["success"]), "length": self.episode_length, "ret": self.episode_return}
                   if ended else None)
        return Rollout(self.ids, first_state, images, histories, actions, rewards, bootstrap), episode

    def next_episode(self) -> None:
        """After a rollout: reset the env where its episode ended, else carry the recurrent state on."""
        if self.ended:
            self.obs, _ = self.env.reset()
            self.ids = torch.as_tensor(self.table.ids([self.obs["mission"]]))
            self.state, self.episode_return, self.episode_length = None, 0.0, 0
        elif self.recurrent:
            self.state = tuple(s.detach() for s in self.state)

    def close(self) -> None:
        """Close the env."""
        self.env.close()


@dataclass
class Shared:
    """What the main process shares with the workers (all picklable through torch.multiprocessing)."""

    params: dict[str, torch.Tensor]
    optimizer: dict[str, dict[str, torch.Tensor]]
    frames: Any  # mp.Value('q'): env steps played, all workers
    updates: Any  # mp.Value('q')
    locks: list  # one mp.Lock per worker, held for one rollout and update
    stop: Any  # mp.Event
    messages: Any  # mp.Queue: ("rollout", rank, stats) / ("error", rank, traceback)


def worker(rank: int, cfg: Config, shared: Shared, instructions: list[str], start_frame: int, parent: int) -> None:
    """One Hogwild worker: play, compute the rollout's loss, step the shared parameters; until the frame budget."""
    try:
        _worker(rank, cfg, shared, instructions, start_frame, parent)
    except BaseException:
        shared.messages.put(("error", rank, traceback.format_exc()))
        raise


def _worker(rank: int, cfg: Config, shared: Shared, instructions: list[str], start_frame: int, parent: int) -> None:
    torch.set_num_threads(1)
    player = Player(cfg, rank, instructions, start_frame)
    model = copy.deepcopy(player.local)  # the shared weights, seen through a net of the same shape
    for name, p in model.named_parameters():
        p.data = shared.params[name]
    optimizer = make_optimizer(cfg, model, shared.optimizer)
    try:
        while not shared.stop.is_set() and shared.frames.value < cfg.total_frames and os.getppid() == parent:
            with shared.locks[rank]:
                player.local.load_state_dict(model.state_dict())
                rollout, episode = player.play()
                stats = {}
                if cfg.learn:
                    stats = learn(player.local, model, optimizer, rollout, cfg)
                    with shared.updates.get_lock():
                        shared.updates.value += 1
                with shared.frames.get_lock():
                    shared.frames.value += len(rollout.actions)
                if episode is not None:
                    stats.update(episode)
                shared.messages.put(("rollout", rank, stats))
            player.next_episode()
    finally:
        player.close()


# ------------------------------------------------------------------ train
PROGRESS_COLUMNS = ["frame", "wall", "fps", "episodes", "train_success", "mean_length", "policy_loss", "value_loss", "entropy",
                    "updates", "workers"]


class Monitor:
    """The main process's side of a run, whatever plays the rollouts (Hogwild processes, Ray actors).

    It opens the :class:`~langgoal_baselines.run.Run` (resuming from its checkpoint), holds the net
    that is trained (``net``, in shared memory) and Adam's state (``opt_state``, in the format of
    every checkpoint), takes the workers' rollout stats, and logs, evaluates and checkpoints on
    schedule. ``counts()`` gives the run's (frames, updates) so far; ``hold(action)`` runs
    ``action`` while no update is under way (Hogwild: every worker's lock), so weights and
    counters agree in a checkpoint or an evaluation.
    """

    def __init__(self, cfg: Config, run_dir: str | Path, resume: bool, progress: bool) -> None:
        self.run = run = Run.open(Config, cfg, run_dir, resume, PROGRESS_COLUMNS, head="actor-critic", progress=progress)
        self.cfg, state, init, self.c = run.cfg, run.state, run.init, run.counters
        cfg = self.cfg
        torch.set_num_threads(1)  # the workers use the cores; the monitor's evaluation takes one
        instructions = state["instructions"] if state else (init["instructions"] if init else None)
        torch.manual_seed(cfg.seed)  # the shared net's initial weights
        self.net, self.table = build_network(cfg.env_id, cfg.encoder, instructions, **net_options(cfg))
        run.meta.update(kind=env_facts(cfg.env_id)["kind"], net=net_options(cfg))
        if state:
            self.net.load_state_dict(float_weights(state["model"]))
        elif init:
            self.net.load_state_dict(float_weights(init["model"]))
        self.net.share_memory()
        self.opt_state = shared_optimizer_state(cfg, self.net)
        if state and self.opt_state and not state.get("light"):  # a light checkpoint's optimizer starts afresh
            for name, entry in state["optimizer"].items():
                for k, v in entry.items():
                    self.opt_state[name][k].copy_(v)
        self.snapshot, _ = build_network(cfg.env_id, cfg.encoder, self.table.strings, **net_options(cfg))
        self.snapshot.encoder.table = self.table
        self.counts: Any = lambda: (int(self.c["frame"]), int(self.c["updates"]))
        self.hold: Any = lambda action: action()
        self.progress, self.bar = progress, None
        self.recent, self.lengths = deque(maxlen=200), deque(maxlen=200)
        self.losses = {k: deque(maxlen=200) for k in ("policy_loss", "value_loss", "entropy")}

    def between_updates(self, action: Any) -> Any:
        """Run ``action`` while no worker is inside a rollout or update (weights and counters agree)."""
        def synced():
            self.c["frame"], self.c["updates"] = self.counts()
            return action()
        return self.hold(synced)

    def copy_weights(self) -> None:
        """The trained weights into ``snapshot``, the net that is evaluated and saved."""
        self.snapshot.load_state_dict(self.net.state_dict())

    def checkpoint(self) -> None:
        """Write ``checkpoint.pt`` (the weights and Adam state between updates, plus the run's counters)."""
        saved = self.between_updates(lambda: {
            "model": {k: v.clone() for k, v in self.net.state_dict().items()},
            "optimizer": {n: {k: v.clone() for k, v in e.items()} for n, e in self.opt_state.items()},
        })
        self.run.checkpoint(saved, self.table.strings)

    def evaluate(self) -> None:
        """The MT monitor on the weights between updates."""
        self.between_updates(self.copy_weights)
        self.run.evaluate(QAgent(self.snapshot, self.table))

    def start(self) -> None:
        """Before the workers start: the MT evaluation of the initial weights (a fresh run only)."""
        if self.c["frame"] == 0 and self.c["last_eval"] is None:
            self.evaluate()

    def open_bar(self) -> None:
        """Once the workers run: the progress bar over the run's frames (if ``progress``)."""
        if self.progress:
            self.bar = self.run.progress_bar(f"a3c/{self.cfg.encoder}")

    def receive(self, stats: dict[str, Any]) -> None:
        """One rollout's stats: loss terms, and the episode's outcome where it ended."""
        for k in self.losses:
            if k in stats:
                self.losses[k].append(stats[k])
        if "success" in stats:
            self.recent.append(float(stats["success"]))
            self.lengths.append(stats["length"])
            self.c["episodes"] += 1

    def tick(self) -> None:
        """Bookkeeping at the current counts: the progress bar, and the log, evaluation and checkpoint when due."""
        c, run = self.c, self.run
        frame, c["updates"] = self.counts()
        if self.bar is not None:
            self.bar.update(frame - c["frame"])
        c["frame"] = frame
        if run.log_due.due(frame):
            row = {"fps": round(run.fps(), 1), "episodes": c["episodes"],
                   "train_success": round(float(np.mean(self.recent)), 4) if self.recent else 0.0,
                   "mean_length": round(float(np.mean(self.lengths)), 2) if self.lengths else "",
                   **{k: (round(float(np.mean(v)), 5) if v else "") for k, v in self.losses.items()},
                   "updates": c["updates"], "workers": self.cfg.workers}
            run.log_progress(row, ("fps", "train_success", "policy_loss", "value_loss", "entropy"))
            if self.bar is not None:
                self.bar.set_postfix(fps=f"{row['fps']:.0f}", success=f"{row['train_success']:.2f}", entropy=row["entropy"],
                                     value_loss=row["value_loss"], mt=c["last_eval"])
        if run.eval_due.due(frame):
            self.evaluate()
        if run.checkpoint_due.due(frame):
            self.checkpoint()

    def close_bar(self) -> None:
        """Close the progress bar."""
        if self.bar is not None:
            self.bar.close()

    def finish(self, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        """After the workers stopped: the last evaluation and checkpoint, ``agent.pt`` and the summary."""
        c = self.c
        c["frame"], c["updates"] = self.counts()
        self.copy_weights()
        if c.get("last_eval_frame") != c["frame"]:
            self.run.evaluate(QAgent(self.snapshot, self.table))
        self.checkpoint()
        return self.run.finish(lambda path, m: save_agent(path, self.snapshot, self.table, {**m, "name": f"a3c-{self.cfg.encoder}"}),
                               {"workers": self.cfg.workers, **(extra or {})})


def train(cfg: Config, run_dir: str | Path, resume: bool = False, progress: bool = True,
          ray: str | None = None) -> dict[str, Any]:
    """Train one A3C agent; logs, checkpoints, curves and the final agent go to ``run_dir`` (:class:`~langgoal_baselines.run.Run`).

    Hogwild worker processes on this machine; ``ray`` (``langgoal-train --ray [ADDRESS]``) runs the same
    with Ray actors instead (:func:`langgoal_baselines.a3c_ray.train`: ``""`` starts Ray here, else the
    cluster's address). Returns a summary dict (frames, wall time, frames/s, updates, last MT evaluation).
    """
    if ray is not None:
        from langgoal_baselines import a3c_ray

        return a3c_ray.train(cfg, run_dir, resume=resume, progress=progress, address=ray or None)
    monitor = Monitor(cfg, run_dir, resume, progress)
    cfg, c, net = monitor.cfg, monitor.c, monitor.net
    ctx = mp.get_context("spawn")
    shared = Shared(params={n: p.data for n, p in net.named_parameters()}, optimizer=monitor.opt_state,
                    frames=ctx.Value("q", int(c["frame"])), updates=ctx.Value("q", int(c["updates"])),
                    locks=[ctx.Lock() for _ in range(cfg.workers)], stop=ctx.Event(), messages=ctx.Queue())
    monitor.counts = lambda: (int(shared.frames.value), int(shared.updates.value))

    def hold(action):
        for lock in shared.locks:
            lock.acquire()
        try:
            return action()
        finally:
            for lock in shared.locks:
                lock.release()

    monitor.hold = hold
    monitor.start()
    procs = [ctx.Process(target=worker, args=(rank, cfg, shared, list(monitor.table.strings), int(c["frame"]), os.getpid()),
                         daemon=True, name=f"a3c-worker-{rank}") for rank in range(cfg.workers)]
    for p in procs:
        p.start()
    monitor.open_bar()

    def receive(message: tuple[str, int, Any]) -> None:
        kind, rank, stats = message
        if kind == "error":
            raise RuntimeError(f"A3C worker {rank} failed:\n{stats}")
        monitor.receive(stats)

    try:
        while True:
            try:
                receive(shared.messages.get(timeout=0.2))
                for _ in range(10_000):  # then whatever else is queued, before the bookkeeping
                    receive(shared.messages.get_nowait())
            except queue.Empty:
                pass
            monitor.tick()
            if all(not p.is_alive() for p in procs) and shared.messages.empty():
                break
            dead = [p for p in procs if not p.is_alive() and p.exitcode not in (0, None)]
            if dead and shared.messages.empty():
                time.sleep(0.5)  # a failing worker's traceback may still be on its way
                if shared.messages.empty():
                    raise RuntimeError(f"A3C worker {dead[0].name} died with exit code {dead[0].exitcode}")
    finally:
        shared.stop.set()
        for p in procs:
            p.join(timeout=30)
            if p.is_alive():
                p.terminate()
        monitor.close_bar()
    return monitor.finish()

