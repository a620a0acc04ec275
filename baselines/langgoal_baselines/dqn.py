"""ACTRCE-DQN and DQN on LangGoal envs, in one file (CleanRL style).

Double DQN with Huber loss (delta 1) and Adam (paper appendix E); data from
16 parallel sub-envs of the env's native batched implementation
(``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``);
epsilon-greedy from 1.0 to 0.01 linearly over 10k frames; one gradient step
every ``train_every`` frames; the target net copied every
``target_sync_frames`` frames.

Settings (:class:`~langgoal_baselines.config.DQNConfig`, torch-free, imported
here as ``Config``): its defaults are KrazyGrid's; its ``presets`` hold what
appendix E sets differently for ViZDoom, and ``Config.for_env`` resolves a
run's config as defaults < the env's preset < explicit values (the command
line's flags). ViZDoom runs train the recurrent
:class:`~langgoal_baselines.networks.DoomNet` on sequential minibatches
(:func:`minibatch`): ``batch_size`` runs of ``sequence_length`` consecutive
frames, each from the start of a random stored episode (one-step targets by
default; ``n_step`` > 1: :func:`n_step_targets`). ``frame="HxW"``
makes the Doom agent shrink frames in its own forward pass (saved with the
agent, so evaluation on the protocol's full frames does the same).

ACTRCE (Algorithm 1, :func:`relabel_and_store`): every finished episode of
every sub-env is written to the replay buffer under its own mission and,
while the advice budget lasts,
once more per piece of advice from the teacher group, with the mission
replaced by the advice and every step's reward recomputed by the env's reward
rule (``langgoal_envs.relabel.relabel``). Keeping the original-mission copy
as well (Algorithm 1 lists only the advice copies) is our choice: it makes
DQN exactly ACTRCE without teachers; ``stored_copies="advice"`` stores the
advice copies alone, as Algorithm 1 does. The learning step is
:func:`gradient_step`. Teacher groups (``Config.teachers``): ``actrce`` (knowledgeable +
discouraging), ``actrce-minus`` (optimistic + discouraging), ``pessimistic``
(pre-training, appendix F), ``actrce-seen`` (knowledgeable + discouraging
about objects seen during the episode only; the Doom envs), ``knowledgeable``
(the knowledgeable teacher alone, no negative advice), ``none`` (DQN).

A "frame" is one env step of one sub-env in which the agent acted (the
ignored autoreset steps of the batched env are not counted).

Checkpoints hold everything the run needs to go on (networks, optimizer,
replay buffer, RNG states, counters); ``resume`` restarts from the last one,
or from the run's light checkpoint where the full one is gone
(:mod:`langgoal_baselines.run`: the buffer then refills for
``learning_starts`` frames before learning resumes).
Episodes in progress at the checkpoint are not in it: after a resume the
sub-envs start fresh episodes (reset seed derived from the run seed and the
frame), so at most the unfinished episodes' frames are played again.
"""

from __future__ import annotations

import functools
import sys
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch.nn import functional as F

import langgoal_envs  # noqa: F401  (registers the envs)
from langgoal_envs.relabel import AdviceBudget, Episode, relabel
from langgoal_envs.teachers import teacher_group

from langgoal_baselines import precision as precisions
from langgoal_baselines.agent import QAgent, build_network, env_kind, float_weights, obs_tensors, played_obs, save_agent
from langgoal_baselines.algorithms import NO_TEACHERS
from langgoal_baselines.buffer import ReplayBuffer
from langgoal_baselines.config import DQNConfig as Config
from langgoal_baselines.run import Run


def net_options(cfg: Config) -> dict[str, Any]:
    """How the agent's net is built beyond env and encoder (saved in its metadata, so ``load_agent`` rebuilds it)."""
    return {"frame": list(cfg.frame_shape)} if cfg.frame_shape else {}


def epsilon(cfg: Config, frame: int) -> float:
    """Linear decay from ``eps_start`` to ``eps_end`` over ``eps_frames`` frames, then constant."""
    return cfg.eps_end + (cfg.eps_start - cfg.eps_end) * max(0.0, 1.0 - frame / cfg.eps_frames)


def advice_teachers(cfg: Config) -> tuple:
    """The run's teacher group, each teacher giving ``teacher_k`` / ``discouraging_k`` pieces of advice (0: all)."""
    if cfg.teachers == NO_TEACHERS:
        return ()
    return tuple(type(t)(k=(cfg.teacher_k if t.speaks_of_achieved else cfg.discouraging_k) or None)
                 for t in teacher_group(cfg.teachers))


def build_learner(cfg: Config, instructions: Sequence[str] | None = None) -> tuple[torch.nn.Module, torch.nn.Module, Any, torch.optim.Optimizer]:
    """``(online net, target net, instruction table, optimizer)`` of a run; the target shares the table."""
    net, table = build_network(cfg.env_id, cfg.encoder, instructions, **net_options(cfg))
    target, _ = build_network(cfg.env_id, cfg.encoder, table.strings, **net_options(cfg))
    target.encoder.table = table
    # fused: one kernel for the whole update (measured 1-2 ms faster per step than foreach on 2 cores)
    optimizer = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate, fused=True)
    return net, target, table, optimizer


def obs_layout(space: gym.spaces.Dict, frame: Sequence[int] | None = None) -> dict[str, tuple[tuple[int, ...], Any]]:
    """Replay-buffer arrays for the array parts of an observation (the mission is stored as an id).

    ``frame``: the (H, W) a Doom agent shrinks frames to; they are stored at that size.
    """
    shape = space["image"].shape if frame is None else (*frame, space["image"].shape[-1])
    out = {"image": (tuple(shape), np.uint8)}
    if "history" in space.spaces:
        out["history"] = (space["history"].shape, np.int8)
    return out


def dqn_loss(net, target, batch: dict[str, Any], gamma: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Double-DQN Huber loss of a minibatch of independent transitions; returns (loss, mean Q)."""
    ids = torch.as_tensor(batch["mission"])
    image, history = obs_tensors(batch["obs"])
    next_image, next_history = obs_tensors(batch["next_obs"])
    goal = net.encoder(ids)
    # .float(): Q-values back to float32 under bfloat16 autocast (precision.py); a no-op in float32
    q = net(image, goal, history).float().gather(1, torch.as_tensor(batch["action"])[:, None]).squeeze(1)
    with torch.no_grad():
        # Double DQN: the online net picks the next action (same mission: its encoding is reused), the target net values it
        next_action = net(next_image, goal.detach(), next_history).argmax(1, keepdim=True)
        next_q = target(next_image, target.encoder(ids), next_history).float().gather(1, next_action).squeeze(1)
        done = torch.as_tensor(batch["terminated"]).float()
        y = torch.as_tensor(batch["reward"]) + gamma * (1.0 - done) * next_q
    return F.smooth_l1_loss(q, y, beta=1.0), q.detach().mean()


def n_step_targets(reward: torch.Tensor, done: torch.Tensor, boundary: torch.Tensor, next_q: torch.Tensor,
                   gamma: float, n: int) -> torch.Tensor:
    """The ``n``-step Double-DQN targets of the first ``L`` steps of time-major sequences, all ``(L, B)``.

    ``reward[t]``, ``done[t]`` (step t ended its episode in a terminal state), ``boundary[t]`` (the slot after
    step t begins another episode) and ``next_q[t]`` (the target net's value of the state after step t, at the
    online net's action). ``y[t]`` sums ``gamma**k * reward[t + k]`` for ``k < n`` and adds
    ``gamma**n * next_q[t + n - 1]``, stopping early where its episode ends: at a terminal step (no bootstrap),
    and at a truncated one (a boundary that is not terminal: no value of the state after it is stored) or at
    the end of the sequence, where it bootstraps from the last state it has (``next_q`` of the step before).
    ``n=1`` is the one-step target ``reward + gamma * (1 - done) * (1 - boundary) * next_q``; the caller
    masks out a truncated step's own target, which has no value to bootstrap from.
    """
    steps = reward.shape[0]
    truncated = boundary * (1.0 - done)

    def ahead(x: torch.Tensor, k: int, fill: float) -> torch.Tensor:  # x[t + k], ``fill`` past the sequence's end
        return torch.cat([x[k:], x.new_full((min(k, steps), *x.shape[1:]), fill)]) if k else x

    y = torch.zeros_like(reward)
    alive = torch.ones_like(reward)  # the return from t is still adding steps
    discount = 1.0
    for k in range(n):
        if k:  # the episode was cut (or the sequence ended) before step t + k: bootstrap from the state it reached
            stop = ahead(truncated, k, 1.0)
            y = y + alive * stop * discount * ahead(next_q, k - 1, 0.0)
            alive = alive * (1.0 - stop)
        y = y + alive * discount * ahead(reward, k, 0.0)
        alive = alive * (1.0 - ahead(done, k, 0.0))
        if k == 0:
            alive = alive * (1.0 - truncated)  # a truncated step's own target: none (the caller masks it)
        discount *= gamma
    return y + alive * discount * ahead(next_q, n - 1, 0.0)


def recurrent_dqn_loss(net, target, batch: dict[str, Any], gamma: float, n_step: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    """Double-DQN Huber loss over sequential minibatches ``(T, B)`` for a recurrent net (ViZDoom, appendix E).

    Both nets are unrolled over the T frames from a zero state (reset at each
    episode start); the value of step t's next state is read at step t + 1
    of the same unroll, so the last step of each sequence is not trained on.
    ``n_step`` > 1: :func:`n_step_targets` (``DQNConfig.n_step``; appendix E allows it, gives no n).
    """
    ids = torch.as_tensor(batch["mission"]).reshape(-1)  # time-major, one mission per frame
    images = torch.as_tensor(batch["obs"]["image"])
    starts = torch.as_tensor(batch["start"])
    q_seq = net.unroll(images, net.encoder(ids), starts).float()  # float32 under bfloat16 autocast too (precision.py)
    actions = torch.as_tensor(batch["action"])
    q = q_seq.gather(2, actions[..., None]).squeeze(2)[:-1]
    with torch.no_grad():
        tq_seq = target.unroll(images, target.encoder(ids), starts).float()
        next_action = q_seq[1:].argmax(2, keepdim=True)
        next_q = tq_seq[1:].gather(2, next_action).squeeze(2)
        done = torch.as_tensor(batch["terminated"][:-1]).float()
        boundary = starts[1:].float()  # the next slot begins another episode: no bootstrap across it
        reward = torch.as_tensor(batch["reward"][:-1])
        if n_step == 1:
            y = reward + gamma * (1.0 - done) * (1.0 - boundary) * next_q
        else:
            y = n_step_targets(reward, done, boundary, next_q, gamma, n_step)
    valid = 1.0 - boundary * (1.0 - done)  # a truncated episode's last step has no next value here
    loss = (F.smooth_l1_loss(q, y, beta=1.0, reduction="none") * valid).sum() / valid.sum().clamp(min=1.0)
    return loss, q.detach().mean()


def loss_for(net: torch.nn.Module, n_step: int = 1):
    """The loss a net trains with: :func:`recurrent_dqn_loss` (with ``n_step``) for a recurrent net, else
    :func:`dqn_loss` (one-step only: ``DQNConfig`` refuses ``n_step`` > 1 off the Doom net)."""
    if getattr(net, "recurrent", False):
        return recurrent_dqn_loss if n_step == 1 else functools.partial(recurrent_dqn_loss, n_step=n_step)
    if n_step != 1:
        raise ValueError(f"n_step={n_step!r}: n-step returns need the recurrent Doom net's sequences; {type(net).__name__} "
                         "learns from single transitions (n_step 1)")
    return dqn_loss


def minibatch(cfg: Config, buffer: ReplayBuffer, rng: np.random.Generator, recurrent: bool) -> dict[str, Any]:
    """One minibatch: ``batch_size`` transitions, or for a recurrent net ``batch_size`` runs of ``sequence_length`` frames."""
    if recurrent:
        return buffer.sample_sequences(cfg.batch_size, cfg.sequence_length, rng)
    return buffer.sample(cfg.batch_size, rng)


def gradient_step(net: torch.nn.Module, target: torch.nn.Module, optimizer: torch.optim.Optimizer, loss_fn: Any,
                  batch: dict[str, Any], gamma: float, precision: str = "float32") -> tuple[float, float]:
    """The learning step: the minibatch's Double-DQN loss (``loss_fn``, :func:`loss_for`), backward, one optimizer
    step on the online net. ``precision``: ``float32`` or ``bfloat16`` (autocast of the forward passes, whose
    backward follows; weights, optimizer and loss float32: :mod:`langgoal_baselines.precision`).
    Returns ``(loss, mean Q)``."""
    with precisions.autocast(precision):
        loss, qmean = loss_fn(net, target, batch, gamma)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return float(loss.detach()), float(qmean)


@dataclass
class Teachers:
    """The run's hindsight teachers: the group (empty for DQN), the env's language (whose reward rule relabels),
    the teachers' own RNG and the advice budget."""

    group: tuple
    language: Any
    rng: np.random.Generator
    budget: AdviceBudget

    def advice(self, episode: Episode, frame: int) -> list:
        """The relabelled goals of the group's advice on a finished ``episode`` at ``frame`` (none once the budget
        is spent, or without teachers)."""
        return relabel(episode, self.language, self.group, self.rng, self.budget, frame) if self.group else []


def relabel_and_store(buffer: ReplayBuffer, table: Any, arrays: dict[str, np.ndarray], episode: Episode, advice: list,
                      stored_copies: str, timeouts: str = "bootstrap") -> int:
    """ACTRCE's idea (Algorithm 1): a finished episode goes into the replay buffer once per piece of hindsight advice.

    Each advice copy replaces the mission by the advice and takes the rewards and flags the env's reward
    rule gives the played steps under it (``advice``: :meth:`Teachers.advice`); where the advice's episode
    would have ended earlier (a flag) the copy is cut there. With ``stored_copies="all"`` the episode is
    also stored as played, under its own mission, first (so DQN is ACTRCE without teachers).
    ``timeouts="terminal"``: a copy that runs to the played episode's time-out (truncated at the step
    limit, not ended by the env's rule under its mission) is stored with its last step terminal.
    Returns the number of advice copies stored.
    """
    acts = np.asarray(episode.actions)
    timed_out = timeouts == "terminal" and bool(episode.truncated[-1])

    def flags(terminated: Sequence[bool]) -> np.ndarray:
        out = np.array(terminated, dtype=bool)
        if timed_out and len(out) == len(acts) and not out[-1]:
            out[-1] = True  # the step limit ends the task: no value after it
        return out

    if stored_copies == "all":
        played = np.asarray(episode.rewards, dtype=np.float32)
        buffer.add_episode(arrays, acts, played, flags(episode.terminated), table.id(episode.mission))
    for goal in advice:
        n = len(goal)
        kept = {k: v[: n + 1] for k, v in arrays.items()}
        buffer.add_episode(kept, acts[:n], goal.rewards, flags(goal.terminated), table.id(goal.mission))
    return len(advice)


class EpisodeRecorder:
    """Per-sub-env episodes in progress: observations, actions, rewards, flags and step infos."""

    def __init__(self, num_envs: int, keys: tuple[str, ...]) -> None:
        self.keys = keys
        self.obs: list[dict[str, list]] = [{k: [] for k in keys} for _ in range(num_envs)]
        self.mission = [""] * num_envs
        self.actions: list[list[int]] = [[] for _ in range(num_envs)]
        self.rewards: list[list[float]] = [[] for _ in range(num_envs)]
        self.terminated: list[list[bool]] = [[] for _ in range(num_envs)]
        self.truncated: list[list[bool]] = [[] for _ in range(num_envs)]
        self.infos: list[list[dict]] = [[] for _ in range(num_envs)]

    def start(self, i: int, obs: dict[str, Any]) -> None:
        for k in self.keys:
            self.obs[i][k] = [obs[k][i]]
        self.mission[i] = obs["mission"][i]
        self.actions[i], self.rewards[i], self.terminated[i], self.truncated[i], self.infos[i] = [], [], [], [], []

    def step(self, i: int, action: int, obs: dict[str, Any], reward: float, term: bool, trunc: bool, info: dict) -> None:
        for k in self.keys:
            self.obs[i][k].append(obs[k][i])
        self.actions[i].append(action)
        self.rewards[i].append(reward)
        self.terminated[i].append(term)
        self.truncated[i].append(trunc)
        self.infos[i].append(info)

    def record(self, actions: np.ndarray, obs: dict[str, Any], reward: np.ndarray, term: np.ndarray, trunc: np.ndarray,
               info: dict[str, Any], autoreset: np.ndarray) -> list[int]:
        """One batched env step: sub-envs in ``autoreset`` start a new episode with ``obs`` (their action was ignored,
        NEXT_STEP autoreset), the others record the step. Returns the sub-envs whose episode ended, in order."""
        info_keys = [k for k in info if not k.startswith("_")]
        ended = []
        for i in range(len(actions)):
            if autoreset[i]:
                self.start(i, obs)
                continue
            self.step(i, int(actions[i]), obs, float(reward[i]), bool(term[i]), bool(trunc[i]),
                      {k: info[k][i] for k in info_keys})
            if term[i] or trunc[i]:
                ended.append(i)
        return ended

    def episode(self, i: int) -> tuple[dict[str, np.ndarray], Episode]:
        """Stacked observation arrays and the ``relabel`` view of sub-env ``i``'s finished episode."""
        arrays = {k: np.stack(v) for k, v in self.obs[i].items()}
        m = self.mission[i]
        episode = Episode(
            observations=[{"mission": m, **{k: arrays[k][t] for k in self.keys}} for t in range(len(self.actions[i]) + 1)],
            actions=self.actions[i],
            rewards=self.rewards[i],
            terminated=self.terminated[i],
            truncated=self.truncated[i],
            infos=self.infos[i],
        )
        return arrays, episode


class Learner:
    """A run's learning side: online and target nets, instruction table, optimizer, replay buffer, and the RNG of
    acting and minibatches (:meth:`act`, :meth:`learn`, :meth:`sync`)."""

    def __init__(self, cfg: Config, instructions: Sequence[str] | None, layout: dict[str, Any], n_actions: int) -> None:
        self.cfg, self.n_actions = cfg, n_actions
        torch.manual_seed(cfg.seed)  # before the nets are built: a run's initial weights follow its seed
        self.net, self.target, self.table, self.optimizer = build_learner(cfg, instructions)
        self.recurrent = getattr(self.net, "recurrent", False)
        self.buffer = ReplayBuffer(cfg.buffer_size, layout, store_next=not self.recurrent)
        self.loss_fn = loss_for(self.net, cfg.n_step)
        self.min_fill = cfg.sequence_length if self.recurrent else cfg.batch_size  # what one minibatch needs
        self.rng = np.random.default_rng(cfg.seed)  # actions, minibatches
        self.rnn_state = None
        self._goals: tuple[tuple[str, ...], Any] | None = None  # acting's goal encodings: (missions, encoding)
        # cfg.precision resolved on this machine (auto: a probe of this net, on inputs of its own generator)
        self.precision, self.probe_ms = precisions.resolve(cfg.precision, self.probe_work(layout))

    def probe_work(self, layout: dict[str, Any]):
        """One forward and backward pass of the online net on a small synthetic minibatch of the run's shapes
        (what :func:`~langgoal_baselines.precision.probe` times); it leaves no gradients behind."""
        g = torch.Generator().manual_seed(0)
        frames = min(self.cfg.sequence_length, 8) if self.recurrent else self.cfg.batch_size
        obs = {k: torch.randint(0, 2 if dtype == np.int8 else 256, (frames, *shape), generator=g,
                                dtype=torch.int8 if dtype == np.int8 else torch.uint8) for k, (shape, dtype) in layout.items()}
        ids = torch.zeros(frames, dtype=torch.long)

        def work() -> None:
            if self.recurrent:
                starts = torch.zeros(frames, 1, dtype=torch.bool)
                starts[0] = True
                out = self.net.unroll(obs["image"][:, None], self.net.encoder(ids), starts)
            else:
                out = self.net(obs["image"], self.net.encoder(ids), obs.get("history"))
            out.float().sum().backward()
            for p in self.net.parameters():
                p.grad = None

        return work

    def act(self, obs: dict[str, Any], starts: np.ndarray, eps: float) -> np.ndarray:
        """Epsilon-greedy actions of the sub-envs (``starts``: those whose observation begins an episode)."""
        missions = tuple(obs["mission"])
        with torch.inference_mode():
            # a mission's encoding changes only with the weights (learn, restore): reused until then
            if self._goals is None or self._goals[0] != missions:
                self._goals = (missions, self.net.encoder(torch.as_tensor(self.table.ids(missions))))
            goal = self._goals[1]
            image, history = obs_tensors(obs)
            if self.recurrent:
                self.rnn_state = self.net.reset_state(self.rnn_state, torch.as_tensor(starts))
                q, self.rnn_state = self.net(image, goal, self.rnn_state)
            else:
                q = self.net(image, goal, history)
        n = len(missions)
        explore = self.rng.random(n) < eps
        return np.where(explore, self.rng.integers(0, self.n_actions, n), q.argmax(1).numpy())

    def ready(self, frame: int, learn_from: int) -> bool:
        """Whether learning is on at ``frame``: past ``learn_from`` with a minibatch's worth of buffer."""
        return frame >= learn_from and len(self.buffer) >= self.min_fill

    def learn(self) -> tuple[float, float]:
        """One :func:`gradient_step` on a fresh :func:`minibatch`; ``(loss, mean Q)``."""
        batch = minibatch(self.cfg, self.buffer, self.rng, self.recurrent)
        self._goals = None  # the weights change
        return gradient_step(self.net, self.target, self.optimizer, self.loss_fn, batch, self.cfg.gamma, self.precision)

    def sync(self) -> None:
        """Copy the online net into the target net."""
        self.target.load_state_dict(self.net.state_dict())

    def restore(self, state: dict[str, Any] | None, init: dict[str, Any] | None, c: dict[str, Any],
                advice_rng: np.random.Generator) -> None:
        """Load a resumed run's checkpoint (``state``; a light one refills the buffer before learning again) or the
        ``init_from`` weights; the target starts as a copy of the online net where the checkpoint has none."""
        self._goals = None
        if not state:
            if init:
                self.net.load_state_dict(float_weights(init["model"]))
            self.sync()
            return
        self.net.load_state_dict(float_weights(state["model"]))
        if state.get("light"):  # run.LIGHT: no target, optimizer or buffer; refill before learning again
            self.sync()
            c["learn_from"] = c["frame"] + self.cfg.learning_starts
            c["next_sync"] = c["frame"] + self.cfg.target_sync_frames
        else:
            self.target.load_state_dict(state["target"])
            self.optimizer.load_state_dict(state["optimizer"])
            self.buffer.load_state_dict(state["buffer"])
        if "rng" in state:  # a light copy made from a shipped agent has none: the seeds go on
            self.rng.bit_generator.state = state["rng"]
            advice_rng.bit_generator.state = state["advice_rng"]
            torch.set_rng_state(state["torch_rng"])

    def state(self, advice_rng: np.random.Generator) -> dict[str, Any]:
        """What a checkpoint holds of the learning side (and the teachers' RNG)."""
        return {"model": self.net.state_dict(), "target": self.target.state_dict(), "optimizer": self.optimizer.state_dict(),
                "buffer": self.buffer.state_dict(), "rng": self.rng.bit_generator.state,
                "advice_rng": advice_rng.bit_generator.state, "torch_rng": torch.get_rng_state()}


#: What a light checkpoint carries of :meth:`Learner.state` besides the weights: the small RNG states.
LIGHT_KEYS = ("rng", "advice_rng", "torch_rng")


def progress_row(run: Run, c: dict[str, Any], eps: float, recent: deque, losses: deque, qs: deque, buffer: int) -> dict[str, Any]:
    """Write one ``progress.csv`` row (and TensorBoard scalars) of the run's counters and recent statistics; returns it."""
    row = {
        "fps": round(run.fps(), 1), "episodes": c["episodes"],
        "train_success": round(float(np.mean(recent)) if recent else 0.0, 4), "epsilon": round(eps, 4),
        "loss": round(float(np.mean(losses)), 6) if losses else "", "q": round(float(np.mean(qs)), 4) if qs else "",
        "advice": c["advice"], "buffer": buffer, "updates": c["updates"],
    }
    run.log_progress(row, ("fps", "train_success", "epsilon", "loss", "q"))
    return row


PROGRESS_COLUMNS = ["frame", "wall", "fps", "episodes", "train_success", "epsilon", "loss", "q", "advice", "buffer", "updates"]


def train(cfg: Config, run_dir: str | Path, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Train one agent; logs, checkpoints, curves and the final agent go to ``run_dir`` (:class:`~langgoal_baselines.run.Run`).

    Returns a summary dict (frames, wall time, frames/s, last MT evaluation).
    """
    run = Run.open(Config, cfg, run_dir, resume, PROGRESS_COLUMNS, progress=progress)
    cfg, state, init, c = run.cfg, run.state, run.init, run.counters
    torch.set_num_threads(cfg.threads)

    envs = gym.make_vec(cfg.env_id, num_envs=cfg.num_envs, vectorization_mode="vector_entry_point")
    language = envs.unwrapped.language if hasattr(envs.unwrapped, "language") else gym.make(cfg.env_id).unwrapped.language
    run.meta.update(kind=env_kind(cfg.env_id), net=net_options(cfg))
    layout = obs_layout(envs.single_observation_space, cfg.frame_shape)
    learner = Learner(cfg, state["instructions"] if state else (init["instructions"] if init else None), layout,
                      int(envs.single_action_space.n))
    teachers = Teachers(advice_teachers(cfg), language, np.random.default_rng([cfg.seed, 1]),
                        AdviceBudget(cfg.advice_fraction, cfg.total_frames))
    c.setdefault("advice", 0)
    learner.restore(state, init, c, teachers.rng)
    # each segment's arithmetic: a resumed run may run on another machine (precision.py)
    segment = {"frame": c["frame"], "precision": learner.precision}
    c["precision"] = [*c.get("precision", []), {**segment, **({"probe_ms": learner.probe_ms} if learner.probe_ms else {})}]
    if learner.probe_ms:
        print(f"langgoal-train: precision auto -> {learner.precision} from frame {c['frame']:,} (a forward and backward "
              f"pass: float32 {learner.probe_ms['float32']:.0f} ms, bfloat16 {learner.probe_ms['bfloat16']:.0f} ms)",
              file=sys.stderr, flush=True)
    net, table = learner.net, learner.table

    def run_eval() -> None:
        run.evaluate(QAgent(net, table))
        net.train()

    recorder = EpisodeRecorder(cfg.num_envs, tuple(layout))
    # a fresh reset seed per (run, resume point): never the layouts of an earlier segment
    obs, _ = envs.reset(seed=int(cfg.seed) * 1_000_003 + c["frame"])
    obs = played_obs(net, obs)  # Doom frames shrunk once, here, to the agent's size (acting and the buffer use them)
    for i in range(cfg.num_envs):
        recorder.start(i, obs)
    autoreset = np.zeros(cfg.num_envs, dtype=bool)
    starts = np.ones(cfg.num_envs, dtype=bool)  # sub-envs whose observation begins an episode
    recent = deque(maxlen=10 * cfg.num_envs)
    losses, qs = deque(maxlen=100), deque(maxlen=100)
    next_sync = c.get("next_sync", cfg.target_sync_frames)
    train_credit = c.get("train_credit", 0)
    if c["frame"] == 0 and c["last_eval"] is None:
        run_eval()

    bar = run.progress_bar(f"{cfg.label}/{cfg.encoder}") if progress else None
    net.train()
    while c["frame"] < cfg.total_frames:
        eps = epsilon(cfg, c["frame"])
        actions = learner.act(obs, starts, eps)
        next_obs, reward, term, trunc, info = envs.step(actions)
        next_obs = played_obs(net, next_obs)
        for i in recorder.record(actions, next_obs, reward, term, trunc, info, autoreset):
            arrays, episode = recorder.episode(i)
            c["advice"] += relabel_and_store(learner.buffer, table, arrays, episode, teachers.advice(episode, c["frame"]),
                                             cfg.stored_copies, cfg.timeouts)
            recent.append(float(sum(episode.rewards) > 0))
            c["episodes"] += 1
        new_frames = int((~autoreset).sum())  # the autoreset sub-envs' actions were ignored: no frame
        starts = autoreset  # this step reset those sub-envs: their next observation begins an episode
        autoreset = term | trunc
        c["frame"] += new_frames

        if learner.ready(c["frame"], c.get("learn_from", cfg.learning_starts)):
            train_credit += new_frames
            while train_credit >= cfg.train_every:
                train_credit -= cfg.train_every
                loss, q = learner.learn()
                c["updates"] += 1
                losses.append(loss)
                qs.append(q)
        if c["frame"] >= next_sync:
            learner.sync()
            next_sync += cfg.target_sync_frames
        c["next_sync"], c["train_credit"] = next_sync, train_credit
        obs = next_obs

        if bar is not None:
            bar.update(new_frames)
        if run.log_due.due(c["frame"]):
            row = progress_row(run, c, eps, recent, losses, qs, len(learner.buffer))
            if bar is not None:
                bar.set_postfix(fps=f"{row['fps']:.0f}", success=f"{row['train_success']:.2f}", loss=row["loss"],
                                mt=c["last_eval"], eps=f"{eps:.2f}")
        if run.eval_due.due(c["frame"]):
            run_eval()
        if run.checkpoint_due.due(c["frame"]):
            run.checkpoint(learner.state(teachers.rng), table.strings, light=LIGHT_KEYS)

    if bar is not None:
        bar.close()
    envs.close()
    if c.get("last_eval_frame") != c["frame"]:
        run_eval()
    run.checkpoint(learner.state(teachers.rng), table.strings, light=LIGHT_KEYS)
    return run.finish(lambda path, m: save_agent(path, net, table, {**m, "name": f"{cfg.label}-dqn-{cfg.encoder}"}),
                      {"advice_episodes": c["advice"]})

