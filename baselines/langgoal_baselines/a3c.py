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

The loss of a rollout, as in ``a3c_train.py``: GAE advantages (``gae_tau``,
1.0 gives the n-step return's advantage) for the policy gradient, minus
``entropy_coef`` times the policy's entropy, plus ``value_coef`` times the
summed squared error of the value against the n-step return, summed over
the rollout's steps (not averaged). Choices, documented in the README:

* ``value_coef`` 0.5 on the squared error, the usual A3C/A2C weight; their
  code takes ``0.5 * (0.5 * adv**2)``, an effective 0.25 (``--value-coef 0.25``
  reproduces it).
* Their code steps plain SGD on the shared parameters; ``optimizer`` picks
  ``adam`` (a shared Adam, the default: it learned KGW-Single faster in a
  side-by-side measurement, README) or ``sgd``.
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
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.multiprocessing as mp
from torch.nn import functional as F

import langgoal_envs  # noqa: F401  (registers the envs)

from langgoal_baselines.agent import (QAgent, batch_of_one, build_network, env_facts, float_weights, obs_tensors, played_obs,
                                      save_agent)
from langgoal_baselines.networks import PolicyValue
from langgoal_baselines.run import Run

OPTIMIZERS = ("adam", "sgd")


@dataclass
class Config:
    """Hyperparameters of one A3C run (defaults: Chaplot et al.'s, see the module docstring for the choices)."""

    env_id: str = "LangGoal/KGW-Single-v0"
    algo: str = "a3c"
    encoder: str = "gru"  # gru | onehot | pretrained
    total_frames: int = 2_000_000
    seed: int = 0
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)  # Hogwild processes, one compute thread each
    learning_rate: float = 1e-3
    optimizer: str = "adam"  # adam (shared state) | sgd (their code); see the README's measurement
    gamma: float = 0.99
    gae_tau: float = 1.0
    rollout: int = 20  # steps per update (fewer where an episode ends)
    entropy_coef: float = 0.01
    value_coef: float = 0.5  # on the summed squared error; their code's effective weight is 0.25
    grad_clip: float = 40.0  # gradient-norm clip
    frame: str = ""  # Doom: "HxW" the agent shrinks frames to in its forward pass (e.g. "84x150"); "" = the full frame
    eval_every: int = 100_000  # frames between MT evaluations
    eval_episodes: int = 240
    log_every: int = 10_000
    checkpoint_every: int = 100_000
    init_from: str = ""  # optional A3C agent/checkpoint whose weights start the run
    learn: bool = True  # False: act and count frames only (the speed bench's loop without learning)

    def __post_init__(self) -> None:
        if self.algo != "a3c":
            raise ValueError(f"algo={self.algo!r}; this Config is A3C's ('a3c')")
        for name in ("total_frames", "workers", "rollout", "eval_every", "eval_episodes", "log_every", "checkpoint_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}={value!r}; it must be a positive int")
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer={self.optimizer!r}; choose one of {OPTIMIZERS}")
        for name in ("learning_rate", "grad_clip"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}; it must be > 0")
        for name in ("gamma", "gae_tau"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name}={getattr(self, name)!r}; it must be in [0, 1]")
        for name in ("entropy_coef", "value_coef"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}={getattr(self, name)!r}; it must be >= 0")
        parse_frame(self.frame)


def parse_frame(text: str) -> tuple[int, int] | None:
    """``"84x150"`` -> ``(84, 150)``; ``""`` -> None (the full frame)."""
    if not text:
        return None
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() and int(p) > 0 for p in parts):
        raise ValueError(f"frame={text!r}; write HxW with positive integers, such as '84x150', or '' for the full frame")
    return int(parts[0]), int(parts[1])


def net_options(cfg: Config) -> dict[str, Any]:
    """How the agent's net is built (saved in its metadata, so ``load_agent`` rebuilds it)."""
    frame = parse_frame(cfg.frame)
    return {"head": "actor-critic", **({"frame": list(frame)} if frame else {})}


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


def learn(local: torch.nn.Module, model: torch.nn.Module, optimizer: torch.optim.Optimizer, rollout: Rollout,
          cfg: Config) -> dict[str, float]:
    """One asynchronous update: the rollout's loss on the worker's copy ``local``, its clipped gradient
    applied by ``optimizer`` to the shared ``model``'s parameters. Returns the loss terms."""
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
    for p, mine in zip(model.parameters(), local.parameters()):
        p.grad = mine.grad  # Hogwild: no lock; the shared step reads this worker's gradient
    optimizer.step()
    return stats


# ------------------------------------------------------------------ worker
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
    # never the layouts or samples of another worker or of an earlier segment
    sampling_seed, env_seed = (int(v) for v in np.random.SeedSequence([cfg.seed, rank, start_frame]).generate_state(2))
    generator = torch.Generator().manual_seed(sampling_seed)
    local, table = build_network(cfg.env_id, cfg.encoder, instructions, **net_options(cfg))
    model = copy.deepcopy(local)  # the shared weights, seen through a net of the same shape
    for name, p in model.named_parameters():
        p.data = shared.params[name]
    optimizer = make_optimizer(cfg, model, shared.optimizer)
    recurrent = getattr(local, "recurrent", False)
    bootstrap_truncated = not getattr(local, "timed", False)
    env = gym.make(cfg.env_id)
    obs, _ = env.reset(seed=env_seed)
    ids = torch.as_tensor(table.ids([obs["mission"]]))
    state, episode_return, episode_length = None, 0.0, 0
    try:
        while not shared.stop.is_set() and shared.frames.value < cfg.total_frames and os.getppid() == parent:
            with shared.locks[rank]:
                local.load_state_dict(model.state_dict())
                first_state = state
                images, histories, actions, rewards = [], [], [], []
                ended = terminated = False
                with torch.no_grad():
                    goal = local.encoder(ids)
                    for _ in range(cfg.rollout):
                        image, history = obs_tensors(played_obs(local, batch_of_one(obs)))  # shrunk once (Doom --frame)
                        out, state = local(image, goal, state) if recurrent else (local(image, goal, history), None)
                        action = int(torch.multinomial(F.softmax(out.logits, 1)[0], 1, generator=generator))
                        images.append(image[0])
                        if history is not None:
                            histories.append(history[0])
                        actions.append(action)
                        obs, reward, terminated, truncated, info = env.step(action)
                        rewards.append(float(reward))
                        episode_return += float(reward)
                        episode_length += 1
                        if terminated or truncated:
                            ended = True
                            break
                    if terminated or (ended and not bootstrap_truncated):
                        bootstrap = 0.0
                    else:  # the value of the next observation (the state is not advanced by this look)
                        image, history = obs_tensors(played_obs(local, batch_of_one(obs)))
                        out = local(image, goal, state)[0] if recurrent else local(image, goal, history)
                        bootstrap = float(out.value[0])
                stats = {}
                if cfg.learn:
                    rollout = Rollout(ids, first_state, images, histories, actions, rewards, bootstrap)
                    stats = learn(local, model, optimizer, rollout, cfg)
                    with shared.updates.get_lock():
                        shared.updates.value += 1
                with shared.frames.get_lock():
                    shared.frames.value += len(actions)
                if ended:
                    stats.update(success=bool(info["success"]), length=episode_length, ret=episode_return)
                shared.messages.put(("rollout", rank, stats))
            if ended:
                obs, _ = env.reset()
                ids = torch.as_tensor(table.ids([obs["mission"]]))
                state, episode_return, episode_length = None, 0.0, 0
            elif recurrent:
                state = tuple(s.detach() for s in state)
    finally:
        env.close()


# ------------------------------------------------------------------ train
PROGRESS_COLUMNS = ["frame", "wall", "fps", "episodes", "train_success", "mean_length", "policy_loss", "value_loss", "entropy",
                    "updates", "workers"]


def train(cfg: Config, run_dir: str | Path, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Train one A3C agent; logs, checkpoints, curves and the final agent go to ``run_dir`` (:class:`~langgoal_baselines.run.Run`).

    Returns a summary dict (frames, wall time, frames/s, updates, last MT evaluation).
    """
    run = Run.open(Config, cfg, run_dir, resume, PROGRESS_COLUMNS, head="actor-critic")
    cfg, state, init, c = run.cfg, run.state, run.init, run.counters
    torch.set_num_threads(1)  # the workers use the cores; the monitor's evaluation takes one
    instructions = state["instructions"] if state else (init["instructions"] if init else None)
    torch.manual_seed(cfg.seed)  # the shared net's initial weights
    net, table = build_network(cfg.env_id, cfg.encoder, instructions, **net_options(cfg))
    run.meta.update(kind=env_facts(cfg.env_id)["kind"], net=net_options(cfg))
    if state:
        net.load_state_dict(state["model"])
    elif init:
        net.load_state_dict(float_weights(init["model"]))
    net.share_memory()
    opt_state = shared_optimizer_state(cfg, net)
    if state and opt_state:
        for name, entry in state["optimizer"].items():
            for k, v in entry.items():
                opt_state[name][k].copy_(v)
    ctx = mp.get_context("spawn")
    shared = Shared(params={n: p.data for n, p in net.named_parameters()}, optimizer=opt_state,
                    frames=ctx.Value("q", int(c["frame"])), updates=ctx.Value("q", int(c["updates"])),
                    locks=[ctx.Lock() for _ in range(cfg.workers)], stop=ctx.Event(), messages=ctx.Queue())
    snapshot, _ = build_network(cfg.env_id, cfg.encoder, table.strings, **net_options(cfg))
    snapshot.encoder.table = table

    def between_updates(action):
        """Run ``action`` while no worker is inside a rollout or update (weights and counters agree)."""
        for lock in shared.locks:
            lock.acquire()
        try:
            c["frame"], c["updates"] = int(shared.frames.value), int(shared.updates.value)
            return action()
        finally:
            for lock in shared.locks:
                lock.release()

    def copy_weights() -> None:
        snapshot.load_state_dict(net.state_dict())

    def checkpoint() -> None:
        saved = between_updates(lambda: {
            "model": {k: v.clone() for k, v in net.state_dict().items()},
            "optimizer": {n: {k: v.clone() for k, v in e.items()} for n, e in opt_state.items()},
        })
        run.checkpoint(saved, table.strings)

    def run_eval() -> None:
        between_updates(copy_weights)
        run.evaluate(QAgent(snapshot, table))

    if c["frame"] == 0 and c["last_eval"] is None:
        run_eval()
    procs = [ctx.Process(target=worker, args=(rank, cfg, shared, list(table.strings), int(c["frame"]), os.getpid()),
                         daemon=True, name=f"a3c-worker-{rank}") for rank in range(cfg.workers)]
    for p in procs:
        p.start()
    bar = run.progress_bar(f"a3c/{cfg.encoder}") if progress else None
    recent, lengths = deque(maxlen=200), deque(maxlen=200)
    losses = {k: deque(maxlen=200) for k in ("policy_loss", "value_loss", "entropy")}
    def receive(message: tuple[str, int, Any]) -> None:
        kind, rank, stats = message
        if kind == "error":
            raise RuntimeError(f"A3C worker {rank} failed:\n{stats}")
        for k in losses:
            if k in stats:
                losses[k].append(stats[k])
        if "success" in stats:
            recent.append(float(stats["success"]))
            lengths.append(stats["length"])
            c["episodes"] += 1

    try:
        while True:
            try:
                receive(shared.messages.get(timeout=0.2))
                for _ in range(10_000):  # then whatever else is queued, before the bookkeeping
                    receive(shared.messages.get_nowait())
            except queue.Empty:
                pass
            frame, c["updates"] = int(shared.frames.value), int(shared.updates.value)
            if bar is not None:
                bar.update(frame - c["frame"])
            c["frame"] = frame
            if run.log_due.due(frame):
                row = {"fps": round(run.fps(), 1), "episodes": c["episodes"],
                       "train_success": round(float(np.mean(recent)), 4) if recent else 0.0,
                       "mean_length": round(float(np.mean(lengths)), 2) if lengths else "",
                       **{k: (round(float(np.mean(v)), 5) if v else "") for k, v in losses.items()},
                       "updates": c["updates"], "workers": cfg.workers}
                run.log_progress(row, ("fps", "train_success", "policy_loss", "value_loss", "entropy"))
                if bar is not None:
                    bar.set_postfix(fps=f"{row['fps']:.0f}", success=f"{row['train_success']:.2f}", mt=c["last_eval"])
            if run.eval_due.due(frame):
                run_eval()
            if run.checkpoint_due.due(frame):
                checkpoint()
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
        if bar is not None:
            bar.close()
    c["frame"], c["updates"] = int(shared.frames.value), int(shared.updates.value)
    copy_weights()
    if c.get("last_eval_frame") != c["frame"]:
        run.evaluate(QAgent(snapshot, table))
    checkpoint()
    return run.finish(lambda path, m: save_agent(path, snapshot, table, {**m, "name": f"a3c-{cfg.encoder}"}),
                      {"workers": cfg.workers})


def config_fields() -> list[str]:
    """Names of the :class:`Config` fields (for the CLI)."""
    return [f.name for f in fields(Config)]
