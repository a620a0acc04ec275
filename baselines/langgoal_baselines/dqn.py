"""ACTRCE-DQN and DQN on LangGoal envs, in one file (CleanRL style).

Double DQN with Huber loss (delta 1) and Adam (paper appendix E); data from
16 parallel sub-envs of the env's native batched implementation
(``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``);
epsilon-greedy from 1.0 to 0.01 linearly over 10k frames; one gradient step
every ``train_every`` frames; the target net copied every
``target_sync_frames`` frames.

Settings per env family: :class:`Config`'s defaults are KrazyGrid's;
:data:`PRESETS` holds what appendix E sets differently for ViZDoom, and
:func:`config_for` resolves a run's config as defaults < the env's preset <
explicit values (the command line's flags). ViZDoom runs train the recurrent
:class:`~langgoal_baselines.networks.DoomNet` on sequential minibatches
(:func:`minibatch`): ``batch_size`` runs of ``sequence_length`` consecutive
frames, each from the start of a random stored episode. ``frame="HxW"``
makes the Doom agent shrink frames in its own forward pass (saved with the
agent, so evaluation on the protocol's full frames does the same).

ACTRCE (Algorithm 1): every finished episode of every sub-env is written to
the replay buffer under its own mission and, while the advice budget lasts,
once more per piece of advice from the teacher group, with the mission
replaced by the advice and every step's reward recomputed by the env's reward
rule (``langgoal_envs.relabel.relabel``). Keeping the original-mission copy
as well (Algorithm 1 lists only the advice copies) is our choice: it makes
DQN exactly ACTRCE without teachers; ``stored_copies="advice"`` stores the
advice copies alone, as Algorithm 1 does. Groups: ``actrce`` (knowledgeable +
discouraging), ``actrce-minus`` (optimistic + discouraging), ``pessimistic``
(pre-training, appendix F), ``actrce-seen`` (knowledgeable + discouraging
about objects seen during the episode only; the Doom envs).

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

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch.nn import functional as F

import langgoal_envs  # noqa: F401  (registers the envs)
from langgoal_envs.relabel import AdviceBudget, Episode, relabel
from langgoal_envs.teachers import teacher_group

from langgoal_baselines.a3c import parse_frame
from langgoal_baselines.agent import (DOOM_FRAME, QAgent, build_network, env_family, env_kind, float_weights,
                                      obs_tensors, played_obs, save_agent)
from langgoal_baselines.buffer import ReplayBuffer
from langgoal_baselines.run import Run

ALGOS: dict[str, str | None] = {"actrce": "actrce", "actrce-minus": "actrce-minus", "pessimistic": "pessimistic",
                                "actrce-seen": "actrce-seen", "dqn": None}
#: What goes into the replay buffer per finished episode: ``all`` (its played copy and the advice copies),
#: ``advice`` (the advice copies only: Algorithm 1 as written).
STORED_COPIES = ("all", "advice")


@dataclass
class Config:
    """Hyperparameters of one run (defaults: KrazyGrid, chosen within appendix E's ranges where it gives them)."""

    env_id: str = "LangGoal/KGW-Single-v0"
    algo: str = "actrce"  # actrce | actrce-minus | pessimistic | actrce-seen | dqn
    encoder: str = "gru"  # gru | onehot | pretrained
    total_frames: int = 2_000_000
    seed: int = 0
    num_envs: int = 16
    learning_rate: float = 1e-3  # appendix E range {3e-4, 1e-3, 3e-3}
    buffer_size: int = 100_000  # transitions, advice copies included
    batch_size: int = 64  # transitions (KGW), or sequences of sequence_length frames (recurrent Doom net)
    sequence_length: int = 32  # consecutive frames per sequence of a recurrent net's minibatch (appendix E)
    gamma: float = 0.9  # not given for KGW; 0.99 left action gaps of ~1% that the net could not resolve (measured)
    train_every: int = 16  # frames per gradient step (one step per batched env step)
    target_sync_frames: int = 8_000
    learning_starts: int = 1_000  # frames before the first gradient step (appendix E)
    eps_start: float = 1.0
    eps_end: float = 0.01
    eps_frames: int = 10_000
    advice_fraction: float = 1.0  # advice only in the first fraction of frames (1.0, 0.1, 0.01)
    # Pieces of advice per episode from each teacher that describes what was achieved (knowledgeable,
    # optimistic, pessimistic) and from the discouraging teacher; 0 = every candidate. Section 3 makes
    # "each different description of the goal" its own teacher: KGW-Compose needs that (teacher_k=0),
    # since one episode there fits ~7 descriptions and one of them alone was too little (measured).
    teacher_k: int = 1
    discouraging_k: int = 1
    eval_every: int = 100_000  # frames between MT evaluations
    eval_episodes: int = 240
    log_every: int = 10_000
    checkpoint_every: int = 100_000
    threads: int = 2  # torch threads: 2 measured faster than 1 (875 vs 659 frames/s, bench.py); the reproduction runs used 1
    init_from: str = ""  # optional agent/checkpoint file whose weights start the run (pre-training)
    frame: str = ""  # "HxW" a Doom agent shrinks frames to; "" = the full frame (the Doom presets: agent.DOOM_FRAME)
    stored_copies: str = "all"  # STORED_COPIES; older config.json files lack it: "all", what they did

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo={self.algo!r}; choose one of {tuple(ALGOS)}")
        for name in ("total_frames", "num_envs", "train_every", "batch_size", "sequence_length", "buffer_size",
                     "target_sync_frames"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}={value!r}; it must be a positive int")
        if self.sequence_length < 2:
            raise ValueError(f"sequence_length={self.sequence_length!r}; it must be >= 2 (the last frame only bootstraps)")
        for name in ("teacher_k", "discouraging_k"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}={getattr(self, name)!r}; it must be >= 0 (0: every candidate)")
        if not 0.0 <= self.advice_fraction <= 1.0:
            raise ValueError(f"advice_fraction={self.advice_fraction!r}; it must be in [0, 1]")
        parse_frame(self.frame)
        if self.stored_copies not in STORED_COPIES:
            raise ValueError(f"stored_copies={self.stored_copies!r}; choose one of {STORED_COPIES}")
        if self.stored_copies == "advice" and (ALGOS[self.algo] is None or self.advice_fraction < 1.0):
            raise ValueError(f"stored_copies='advice' with algo={self.algo!r} and advice_fraction="
                             f"{self.advice_fraction!r} would store nothing where no advice is given; it needs a "
                             "teacher group and advice_fraction 1")


#: Appendix E's ViZDoom DQN settings, shared by both modes: Adam 1e-4, epsilon 1.0 -> 0.01 over 10k frames,
#: learning from frame 1,000, 16 parallel envs (the paper's 16 threads). A minibatch is one run of 32 consecutive
#: frames (appendix E samples "the start of a random episode and select[s] 32 consecutive frames"; its 16 threads
#: each stepped on such a batch), so an update costs 32 frames of work: 8 per frame played at every-4, 2 at
#: every-16. Gamma is not given for ViZDoom: 0.99 is Arnold's default (the DQN code the paper built on) and
#: Chaplot et al.'s. Frames are shrunk to :data:`~langgoal_baselines.agent.DOOM_FRAME` in the agent (measured).
DOOM_DQN: dict[str, Any] = dict(learning_rate=1e-4, gamma=0.99, eps_start=1.0, eps_end=0.01, eps_frames=10_000,
                                learning_starts=1_000, num_envs=16, batch_size=1, sequence_length=32, frame=DOOM_FRAME)
#: Settings that differ from :class:`Config`'s defaults, per env family (:func:`preset_name`). The buffer is
#: 10k transitions on easy and 20k on hard, with one update every 4 / 16 frames (appendix E).
PRESETS: dict[str, dict[str, Any]] = {
    "kgw": {},
    "doom-easy": {**DOOM_DQN, "buffer_size": 10_000, "train_every": 4},
    "doom-hard": {**DOOM_DQN, "buffer_size": 20_000, "train_every": 16},
}
#: Gradient steps between target-net copies on ViZDoom (appendix E); :func:`config_for` turns it into
#: ``target_sync_frames`` at the run's ``train_every`` unless ``target_sync_frames`` is given.
DOOM_TARGET_SYNC_UPDATES = 500


def preset_name(env_id: str) -> str:
    """The :data:`PRESETS` entry of a registered env: ``kgw``, or ``doom-easy`` / ``doom-hard`` by the room's mode.

    Doom-Easy and Doom-Compose (easy rooms, as the paper's composition task) take ``doom-easy``; Doom-Hard,
    Doom-Hard7 and Doom-Medium (a mode the paper does not have) take ``doom-hard``.
    """
    if env_family(env_id) == "kgw":
        return "kgw"
    return "doom-easy" if gym.spec(env_id).kwargs.get("mode", "easy") == "easy" else "doom-hard"


def config_for(env_id: str, **values: Any) -> Config:
    """The :class:`Config` of a run on ``env_id``: defaults, then the env's :data:`PRESETS` entry, then ``values``.

    ``values`` are the explicitly chosen fields (command-line flags); they always win. On ViZDoom,
    ``target_sync_frames`` defaults to :data:`DOOM_TARGET_SYNC_UPDATES` updates at the resolved ``train_every``.
    """
    unknown = sorted(set(values) - set(config_fields()) - {"env_id"})
    if unknown:
        raise ValueError(f"unknown Config fields {unknown}; known: {config_fields()}")
    name = preset_name(env_id)
    resolved = {**PRESETS[name], **values}
    if name.startswith("doom") and "target_sync_frames" not in values:
        resolved["target_sync_frames"] = DOOM_TARGET_SYNC_UPDATES * resolved.get("train_every", Config.train_every)
    return Config(env_id=env_id, **resolved)


def net_options(cfg: Config) -> dict[str, Any]:
    """How the agent's net is built beyond env and encoder (saved in its metadata, so ``load_agent`` rebuilds it)."""
    frame = parse_frame(cfg.frame)
    return {"frame": list(frame)} if frame else {}


def epsilon(cfg: Config, frame: int) -> float:
    """Linear decay from ``eps_start`` to ``eps_end`` over ``eps_frames`` frames, then constant."""
    return cfg.eps_end + (cfg.eps_start - cfg.eps_end) * max(0.0, 1.0 - frame / cfg.eps_frames)


def advice_teachers(cfg: Config) -> tuple:
    """The run's teacher group, each teacher giving ``teacher_k`` / ``discouraging_k`` pieces of advice (0: all)."""
    name = ALGOS[cfg.algo]
    if name is None:
        return ()
    return tuple(type(t)(k=(cfg.teacher_k if t.speaks_of_achieved else cfg.discouraging_k) or None) for t in teacher_group(name))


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
    q = net(image, goal, history).gather(1, torch.as_tensor(batch["action"])[:, None]).squeeze(1)
    with torch.no_grad():
        # Double DQN: the online net picks the next action (same mission: its encoding is reused), the target net values it
        next_action = net(next_image, goal.detach(), next_history).argmax(1, keepdim=True)
        next_q = target(next_image, target.encoder(ids), next_history).gather(1, next_action).squeeze(1)
        done = torch.as_tensor(batch["terminated"]).float()
        y = torch.as_tensor(batch["reward"]) + gamma * (1.0 - done) * next_q
    return F.smooth_l1_loss(q, y, beta=1.0), q.detach().mean()


def recurrent_dqn_loss(net, target, batch: dict[str, Any], gamma: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Double-DQN Huber loss over sequential minibatches ``(T, B)`` for a recurrent net (ViZDoom, appendix E).

    Both nets are unrolled over the T frames from a zero state (reset at each
    episode start); the value of step t's next state is read at step t + 1
    of the same unroll, so the last step of each sequence is not trained on.
    """
    ids = torch.as_tensor(batch["mission"]).reshape(-1)  # time-major, one mission per frame
    images = torch.as_tensor(batch["obs"]["image"])
    starts = torch.as_tensor(batch["start"])
    q_seq = net.unroll(images, net.encoder(ids), starts)
    actions = torch.as_tensor(batch["action"])
    q = q_seq.gather(2, actions[..., None]).squeeze(2)[:-1]
    with torch.no_grad():
        tq_seq = target.unroll(images, target.encoder(ids), starts)
        next_action = q_seq[1:].argmax(2, keepdim=True)
        next_q = tq_seq[1:].gather(2, next_action).squeeze(2)
        done = torch.as_tensor(batch["terminated"][:-1]).float()
        boundary = starts[1:].float()  # the next slot begins another episode: no bootstrap across it
        y = torch.as_tensor(batch["reward"][:-1]) + gamma * (1.0 - done) * (1.0 - boundary) * next_q
    valid = 1.0 - boundary * (1.0 - done)  # a truncated episode's last step has no next value here
    loss = (F.smooth_l1_loss(q, y, beta=1.0, reduction="none") * valid).sum() / valid.sum().clamp(min=1.0)
    return loss, q.detach().mean()


def loss_for(net: torch.nn.Module):
    """The loss a net trains with: :func:`recurrent_dqn_loss` for a recurrent net, else :func:`dqn_loss`."""
    return recurrent_dqn_loss if getattr(net, "recurrent", False) else dqn_loss


def minibatch(cfg: Config, buffer: ReplayBuffer, rng: np.random.Generator, recurrent: bool) -> dict[str, Any]:
    """One minibatch: ``batch_size`` transitions, or for a recurrent net ``batch_size`` runs of ``sequence_length`` frames."""
    if recurrent:
        return buffer.sample_sequences(cfg.batch_size, cfg.sequence_length, rng)
    return buffer.sample(cfg.batch_size, rng)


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
    kind = env_kind(envs.single_observation_space)
    run.meta.update(kind=kind, net=net_options(cfg))
    layout = obs_layout(envs.single_observation_space, parse_frame(cfg.frame))
    instructions = state["instructions"] if state else (init["instructions"] if init else None)
    torch.manual_seed(cfg.seed)  # before the nets are built: a run's initial weights follow its seed
    net, target, table, optimizer = build_learner(cfg, instructions)
    recurrent = getattr(net, "recurrent", False)
    buffer = ReplayBuffer(cfg.buffer_size, layout, store_next=not recurrent)
    group = advice_teachers(cfg)
    budget = AdviceBudget(cfg.advice_fraction, cfg.total_frames)
    rng = np.random.default_rng(cfg.seed)  # actions, minibatches
    advice_rng = np.random.default_rng([cfg.seed, 1])  # teachers' sampling
    c.setdefault("advice", 0)
    if state:
        net.load_state_dict(float_weights(state["model"]))
        if state.get("light"):  # run.LIGHT: no target, optimizer or buffer; refill before learning again
            target.load_state_dict(net.state_dict())
            c["learn_from"] = c["frame"] + cfg.learning_starts
            c["next_sync"] = c["frame"] + cfg.target_sync_frames
        else:
            target.load_state_dict(state["target"])
            optimizer.load_state_dict(state["optimizer"])
            buffer.load_state_dict(state["buffer"])
        if "rng" in state:  # a light copy made from a shipped agent has none: the seeds above go on
            rng.bit_generator.state = state["rng"]
            advice_rng.bit_generator.state = state["advice_rng"]
            torch.set_rng_state(state["torch_rng"])
    else:
        if init:
            net.load_state_dict(float_weights(init["model"]))
        target.load_state_dict(net.state_dict())
    loss_fn = loss_for(net)
    min_fill = cfg.sequence_length if recurrent else cfg.batch_size  # what one minibatch needs in the buffer

    def checkpoint() -> None:
        run.checkpoint({
            "model": net.state_dict(),
            "target": target.state_dict(),
            "optimizer": optimizer.state_dict(),
            "buffer": buffer.state_dict(),
            "rng": rng.bit_generator.state,
            "advice_rng": advice_rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
        }, table.strings, light=("rng", "advice_rng", "torch_rng"))

    def run_eval() -> None:
        run.evaluate(QAgent(net, table))
        net.train()

    keys = tuple(layout)
    recorder = EpisodeRecorder(cfg.num_envs, keys)
    # a fresh reset seed per (run, resume point): never the layouts of an earlier segment
    obs, _ = envs.reset(seed=int(cfg.seed) * 1_000_003 + c["frame"])
    obs = played_obs(net, obs)  # Doom frames shrunk once, here, to the agent's size (acting and the buffer use them)
    for i in range(cfg.num_envs):
        recorder.start(i, obs)
    autoreset = np.zeros(cfg.num_envs, dtype=bool)
    starts = np.ones(cfg.num_envs, dtype=bool)  # sub-envs whose observation begins an episode
    recent = deque(maxlen=10 * cfg.num_envs)
    losses, qs = deque(maxlen=100), deque(maxlen=100)
    n_actions = int(envs.single_action_space.n)
    next_sync = c.get("next_sync", cfg.target_sync_frames)
    train_credit = c.get("train_credit", 0)
    rnn_state = None
    if c["frame"] == 0 and c["last_eval"] is None:
        run_eval()

    bar = run.progress_bar(f"{cfg.algo}/{cfg.encoder}") if progress else None
    net.train()
    while c["frame"] < cfg.total_frames:
        # ---- act (epsilon-greedy over the 16 sub-envs)
        eps = epsilon(cfg, c["frame"])
        ids = torch.as_tensor(table.ids(obs["mission"]))
        with torch.inference_mode():
            image, history = obs_tensors(obs)
            if recurrent:
                rnn_state = net.reset_state(rnn_state, torch.as_tensor(starts))
                q, rnn_state = net(image, net.encoder(ids), rnn_state)
            else:
                q = net(image, net.encoder(ids), history)
        actions = q.argmax(1).numpy()
        explore = rng.random(cfg.num_envs) < eps
        actions = np.where(explore, rng.integers(0, n_actions, cfg.num_envs), actions)

        next_obs, reward, term, trunc, info = envs.step(actions)
        next_obs = played_obs(net, next_obs)
        live = ~autoreset
        info_keys = [k for k in info if not k.startswith("_")]
        for i in range(cfg.num_envs):
            if autoreset[i]:  # NEXT_STEP autoreset: this obs starts a new episode, the action was ignored
                recorder.start(i, next_obs)
                continue
            step_info = {k: info[k][i] for k in info_keys}
            recorder.step(i, int(actions[i]), next_obs, float(reward[i]), bool(term[i]), bool(trunc[i]), step_info)
            if term[i] or trunc[i]:
                arrays, episode = recorder.episode(i)
                acts = np.asarray(episode.actions)
                flags = np.asarray(episode.terminated)
                if cfg.stored_copies == "all":
                    played = np.asarray(episode.rewards, dtype=np.float32)
                    buffer.add_episode(arrays, acts, played, flags, table.id(episode.mission))
                for goal in relabel(episode, language, group, advice_rng, budget, c["frame"]) if group else ():
                    n = len(goal)  # fewer steps where the advice's episode would have ended earlier (a flag)
                    kept = {k: v[: n + 1] for k, v in arrays.items()}
                    buffer.add_episode(kept, acts[:n], goal.rewards, goal.terminated, table.id(goal.mission))
                    c["advice"] += 1
                recent.append(float(sum(episode.rewards) > 0))
                c["episodes"] += 1
        starts = autoreset  # this step reset those sub-envs: their next observation begins an episode
        autoreset = term | trunc
        new_frames = int(live.sum())
        c["frame"] += new_frames

        # ---- learn
        if c["frame"] >= c.get("learn_from", cfg.learning_starts) and len(buffer) >= min_fill:
            train_credit += new_frames
            while train_credit >= cfg.train_every:
                train_credit -= cfg.train_every
                batch = minibatch(cfg, buffer, rng, recurrent)
                loss, qmean = loss_fn(net, target, batch, cfg.gamma)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                c["updates"] += 1
                losses.append(float(loss.detach()))
                qs.append(float(qmean))
        if c["frame"] >= next_sync:
            target.load_state_dict(net.state_dict())
            next_sync += cfg.target_sync_frames
        c["next_sync"], c["train_credit"] = next_sync, train_credit
        obs = next_obs

        # ---- report
        if bar is not None:
            bar.update(new_frames)
        if run.log_due.due(c["frame"]):
            row = {
                "fps": round(run.fps(), 1), "episodes": c["episodes"],
                "train_success": round(float(np.mean(recent)) if recent else 0.0, 4), "epsilon": round(eps, 4),
                "loss": round(float(np.mean(losses)), 6) if losses else "", "q": round(float(np.mean(qs)), 4) if qs else "",
                "advice": c["advice"], "buffer": len(buffer), "updates": c["updates"],
            }
            run.log_progress(row, ("fps", "train_success", "epsilon", "loss", "q"))
            if bar is not None:
                bar.set_postfix(fps=f"{row['fps']:.0f}", success=f"{row['train_success']:.2f}", loss=row["loss"],
                                mt=c["last_eval"], eps=f"{eps:.2f}")
        if run.eval_due.due(c["frame"]):
            run_eval()
        if run.checkpoint_due.due(c["frame"]):
            checkpoint()

    if bar is not None:
        bar.close()
    envs.close()
    if c.get("last_eval_frame") != c["frame"]:
        run_eval()
    checkpoint()
    return run.finish(lambda path, m: save_agent(path, net, table, {**m, "name": f"{cfg.algo}-dqn-{cfg.encoder}"}),
                      {"advice_episodes": c["advice"]})


def config_fields() -> list[str]:
    """Names of the :class:`Config` fields (for the CLI)."""
    return [f.name for f in fields(Config)]
