"""Trained agents for evaluation: ``act(observation) -> action``, greedy.

An agent is built from a saved network (:func:`load_agent`: Q-nets of DQN and
ACTRCE-DQN, actor-critic nets of A3C, told apart by the file's metadata) or
from the reference checkpoints shipped in ``langgoal_baselines/checkpoints/``.
The factories :func:`actrce_dqn`, :func:`dqn` and :func:`a3c` are registered in the
``langgoal.agents`` entry-point group, so::

    langgoal evaluate --agent actrce-dqn --env LangGoal/KGW-Single-v0 ...

loads the shipped ACTRCE-DQN checkpoint of that env. One checkpoint is
shipped per training seed: the protocol hands the factory each submission's
``training_seed``, so a two-seed entry verifies with the agent of each seed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

import langgoal_envs  # registers the envs
from langgoal_envs.env_registry import entry_of
from langgoal_baselines.checkpoints import FOREIGN_HINT, checkpoint_error, load_checkpoint, save_checkpoint
from langgoal_baselines.encoders import GoalEncoding, InstructionTable
from langgoal_baselines.networks import action_scores, make_network


def env_kind(env_id: str) -> str:
    """Which appendix-C net fits ``env_id`` (a key of :data:`~langgoal_baselines.networks.NETS`), by the env
    registry's facts (:func:`langgoal_envs.env_registry.entry_of`): the first-person net for a first-person
    family; on the grid, the net that reads the observation's ``history`` where the variant has one."""
    entry = entry_of(env_id)
    if entry.family.first_person:
        return "doom"
    return "kgw-compose" if entry.variant.has_history else "kgw-single"


def env_facts(env_id: str) -> dict[str, Any]:
    """What a net for ``env_id`` needs to know: language, net kind, n_actions, step limit, image shape (public attributes)."""
    env = gym.make(env_id)
    try:
        return {"language": env.unwrapped.language, "kind": env_kind(env_id), "n_actions": int(env.action_space.n),
                "max_steps": int(env.unwrapped.max_steps), "image_shape": tuple(env.observation_space["image"].shape)}
    finally:
        env.close()


def env_info(env_id: str) -> tuple[Any, str, int]:
    """``(language, net kind, n_actions)`` of a registered env."""
    facts = env_facts(env_id)
    return facts["language"], facts["kind"], facts["n_actions"]


def build_network(env_id: str, encoder: str, instructions: Sequence[str] | None = None, head: str = "q",
                  frame: Sequence[int] | None = None) -> tuple[nn.Module, InstructionTable]:
    """A fresh net for ``env_id`` with goal encoder ``encoder``, and its instruction table.

    ``head``: ``"q"`` (DQN) or ``"actor-critic"`` (A3C); ``frame``: the (H, W) a Doom net
    shrinks frames to. Saved agents record both under ``metadata["net"]``.
    """
    facts = env_facts(env_id)
    table = InstructionTable(facts["language"], instructions)
    net = make_network(facts["kind"], encoder, table, facts["n_actions"], head=head,
                       frame=None if frame is None else tuple(frame), max_steps=facts["max_steps"],
                       image_shape=facts["image_shape"])
    return net, table


def obs_tensors(obs: Mapping[str, Any]) -> tuple[torch.Tensor, torch.Tensor | None]:
    """``(image, history)`` tensors of a batched observation (history is None when absent)."""
    image = torch.as_tensor(np.asarray(obs["image"]))
    history = obs.get("history")
    return image, (None if history is None else torch.as_tensor(np.asarray(history)))


def played_obs(net: nn.Module, obs: Mapping[str, Any]) -> Mapping[str, Any]:
    """A batched observation with its images as ``net`` takes them: a Doom net's frames shrunk once
    (:meth:`~langgoal_baselines.networks.DoomNet.shrink`, so training stores them small); else ``obs`` itself."""
    if getattr(net, "frame", None) is None:
        return obs
    return {**obs, "image": net.shrink(torch.as_tensor(np.asarray(obs["image"]))).numpy()}


def q_values(net: nn.Module, table: InstructionTable, obs: Mapping[str, Any]) -> torch.Tensor:
    """Q-values of a batched observation whose ``"mission"`` is a sequence of strings."""
    ids = torch.as_tensor(table.ids(list(obs["mission"])))
    image, history = obs_tensors(obs)
    return net(image, net.encoder(ids), history)


def batch_of_one(observation: Mapping[str, Any]) -> dict[str, Any]:
    """One env observation as a batch of one (arrays gain a leading axis, the mission becomes a list)."""
    return {k: (np.asarray(v)[None] if k != "mission" else [v]) for k, v in observation.items()}


class QAgent:
    """Greedy agent over a trained net; ``act`` takes one observation of ``gymnasium.make(env_id)``.

    Greedy is the action of highest Q-value, or, for an actor-critic net (A3C), of
    highest policy probability (as Chaplot et al.'s ``a3c_test.py`` evaluates).
    Recurrent nets (ViZDoom) keep their state between ``act`` calls;
    ``reset()`` clears it at the start of each episode.

    ``epsilon`` > 0 takes a uniformly random action with that probability
    (the protocol's ``reset(seed=...)`` reseeds it per episode, so results
    stay reproducible); 0 (the default) is purely greedy.
    """

    def __init__(self, net: nn.Module, table: InstructionTable, name: str = "q-agent", metadata: dict | None = None,
                 epsilon: float = 0.0) -> None:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon={epsilon!r}; it must be in [0, 1]")
        self.net = net.eval()
        self.table = table
        self.name = name
        self.metadata = dict(metadata or {})
        self.epsilon = float(epsilon)
        self._rng = np.random.default_rng(0)
        self._state = None
        self.last_scores: torch.Tensor | None = None  # the last step's action scores (_greedy)
        self._goals: dict[str, GoalEncoding] = {}
        self._batch_goals: tuple[tuple[str, ...], GoalEncoding] | None = None

    @property
    def lockstep(self) -> bool:
        """Whether the protocol may play this agent in lockstep batches: only greedy (exploration draws
        from one generator that the per-episode agent seeds reseed; a batch has no such seed)."""
        return self.epsilon == 0.0

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: forget the recurrent state and the cached goal encodings; reseed the exploration."""
        self._state = None
        self._goals = {}
        self._batch_goals = None
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def encode(self, missions: Sequence[str]) -> GoalEncoding:
        """The net's encoding of a batch of mission strings."""
        return self.net.encoder(torch.as_tensor(self.table.ids(list(missions))))

    @torch.no_grad()
    def goal_embedding(self, instructions: Sequence[str]) -> np.ndarray:
        """``(n, d)`` vectors the goal encoder hands the gating/attention layer (``GoalEncoding.summary``).

        Used by ``langgoal-analyze embeddings``; the one-hot encoder raises
        ``UnseenInstructionError`` for an instruction it never trained on.
        """
        return self.encode(instructions).summary.float().numpy()

    @torch.no_grad()
    def act(self, observation: Mapping[str, Any]) -> int:
        """Greedy action for one observation (``"mission"`` a string).

        The mission's encoding is computed on its first step and reused until the next
        ``reset()``: the goal encoder was half the time of a step, and a mission does not
        change within an episode. The cached tensor is the one the net would compute, so
        actions are unchanged; the cache assumes the weights do not change mid-episode.
        """
        mission = observation["mission"]
        goal = self._goals.get(mission)
        if goal is None:
            goal = self._goals[mission] = self.encode([mission])
        return int(self._greedy(batch_of_one(observation), goal)[0])

    @torch.no_grad()
    def act_batch(self, obs: Mapping[str, Any], starts: np.ndarray | None = None) -> np.ndarray:
        """Greedy actions for a batched observation (``"mission"`` a sequence of strings).

        ``starts (B,)``: rows that begin a new episode (a recurrent net's state is reset
        there; a batched env's autoreset starts episodes without a ``reset()`` call).
        """
        if starts is not None and getattr(self.net, "recurrent", False):
            self._state = self.net.reset_state(self._state, torch.as_tensor(np.asarray(starts, dtype=bool)))
        missions = tuple(obs["mission"])
        if self._batch_goals is None or self._batch_goals[0] != missions:  # a lockstep group keeps its missions
            self._batch_goals = (missions, self.encode(missions))
        return self._greedy(obs, self._batch_goals[1])

    def _greedy(self, obs: Mapping[str, Any], goal: GoalEncoding) -> np.ndarray:
        image, history = obs_tensors(obs)
        if getattr(self.net, "recurrent", False):
            out, self._state = self.net(image, goal, self._state)
        else:
            out = self.net(image, goal, history)
        q = action_scores(out)
        self.last_scores = q  # (B, n_actions): what langgoal-analyze behaviour reads for the action gap
        actions = q.argmax(1).numpy()
        if self.epsilon > 0.0:
            explore = self._rng.random(len(actions)) < self.epsilon
            actions = np.where(explore, self._rng.integers(0, q.shape[1], len(actions)), actions)
        return actions


def save_agent(path: str | Path, net: nn.Module, table: InstructionTable, metadata: dict, half: bool = False) -> None:
    """Save what an agent needs (weights, instruction table, metadata with ``env_id`` and ``encoder``).

    ``half`` stores float weights as float16 (half the size; the shipped
    checkpoints use it and are evaluated as shipped).
    """
    state = net.state_dict()
    if half:
        state = {k: (v.half() if v.is_floating_point() else v) for k, v in state.items()}
    save_checkpoint({"metadata": dict(metadata), "instructions": list(table.strings), "model": state}, path)


def float_weights(state: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """A state dict with float weights in float32 (shipped agents store float16)."""
    return {k: (v.float() if v.is_floating_point() else v) for k, v in state.items()}


def load_agent(path: str | Path, name: str | None = None, epsilon: float | None = None) -> QAgent:
    """Load an agent saved by :func:`save_agent` or a training checkpoint.

    ``epsilon`` defaults to the one stored with the agent (0: greedy). The file is read by
    :func:`~langgoal_baselines.checkpoints.load_checkpoint`: no code in it runs, and a damaged
    or foreign file raises :class:`~langgoal_baselines.checkpoints.CheckpointError` naming it.
    """
    data = load_checkpoint(path)
    meta = data["metadata"]
    if not (isinstance(meta, dict) and isinstance(meta.get("env_id"), str) and isinstance(meta.get("encoder"), str)
            and isinstance(meta.get("net", {}), dict)):
        have = sorted(map(str, meta))[:10] if isinstance(meta, dict) else f"a {type(meta).__name__}"
        raise checkpoint_error(path, f"its metadata ({have}) lacks what an agent is built from: the strings env_id "
                                     "and encoder (and net, a dict, if any)", FOREIGN_HINT)
    if meta["env_id"] not in langgoal_envs.env_ids():
        raise checkpoint_error(path, f"its metadata's env_id {meta['env_id']!r} is not a LangGoal env "
                                     f"({', '.join(langgoal_envs.env_ids())})", FOREIGN_HINT)
    net, table = build_network(meta["env_id"], meta["encoder"], data["instructions"], **meta.get("net", {}))
    net.load_state_dict(float_weights(data["model"]))
    eps = meta.get("eval_epsilon", 0.0) if epsilon is None else epsilon
    return QAgent(net, table, name or meta.get("name", Path(path).stem), meta, epsilon=eps)


def checkpoint_name(env_id: str, algo: str, encoder: str = "gru", seed: int = 0) -> str:
    """File name of a shipped reference checkpoint (training seed 0 has no suffix)."""
    return f"{env_id.split('/')[-1]}_{algo}_{encoder}{'' if seed == 0 else f'_s{seed}'}.pt"


def shipped_checkpoint(env_id: str, algo: str, encoder: str = "gru", seed: int = 0) -> Path:
    """Path of the reference checkpoint shipped for ``env_id`` and training ``seed``; a clear error when there is none."""
    folder = resources.files("langgoal_baselines") / "checkpoints"
    path = Path(str(folder / checkpoint_name(env_id, algo, encoder, seed)))
    if not path.exists():
        have = sorted(p.name for p in Path(str(folder)).glob("*.pt"))
        raise FileNotFoundError(f"no shipped {algo}/{encoder} checkpoint for {env_id!r}, training seed {seed}; shipped: {have}")
    return path


def ship(source: str | Path, folder: str | Path | None = None, half: bool = False) -> Path:
    """Copy an agent (a run folder's ``agent.pt``, or any agent/checkpoint file) into the shipped checkpoints.

    The file is named after the agent's env, algo, encoder and training
    seed (its metadata). Full precision by default, so the shipped agent
    reproduces its leaderboard entry episode for episode (``langgoal
    leaderboard verify``); ``half=True`` halves the size but changes a few
    greedy actions (8 of 4,000 episodes on KGW-Single).
    """
    source = Path(source)
    agent = load_agent(source / "agent.pt" if source.is_dir() else source)
    meta = agent.metadata
    folder = Path(folder) if folder else Path(str(resources.files("langgoal_baselines") / "checkpoints"))
    out = folder / checkpoint_name(meta["env_id"], meta["algo"], meta["encoder"], int(meta.get("seed", 0)))
    save_agent(out, agent.net, agent.table, meta, half=half)
    return out


def actrce_dqn(env_id: str, training_seed: int | None = None) -> QAgent:
    """Entry point ``actrce-dqn``: the shipped ACTRCE-DQN (GRU) agent of ``env_id`` (training seed 0 by default)."""
    return load_agent(shipped_checkpoint(env_id, "actrce", seed=training_seed or 0), name="actrce-dqn")


def dqn(env_id: str, training_seed: int | None = None) -> QAgent:
    """Entry point ``dqn``: the shipped DQN (GRU, no advice) agent of ``env_id`` (training seed 0 by default)."""
    return load_agent(shipped_checkpoint(env_id, "dqn", seed=training_seed or 0), name="dqn")


def a3c(env_id: str, training_seed: int | None = None) -> QAgent:
    """Entry point ``a3c``: the shipped GA-A3C (GRU) agent of ``env_id`` (training seed 0 by default), greedy."""
    return load_agent(shipped_checkpoint(env_id, "a3c", seed=training_seed or 0), name="a3c")


def _training_facts(algo: str) -> Callable[..., dict[str, Any]]:
    """The ``training_facts`` of a shipped-agent factory: what its checkpoint's metadata says of the training."""

    def training_facts(env_id: str, training_seed: int | None = None) -> dict[str, Any]:
        """Training frames, encoder and advice (None: none; True: given, its budget not recorded) of the shipped
        ``algo`` checkpoint of ``env_id`` and ``training_seed``: the leaderboard checks a submission's claims
        against these (``langgoal_envs.leaderboard.board.check_claims``)."""
        from langgoal_baselines.algorithms import NO_TEACHERS, resolve

        meta = load_checkpoint(shipped_checkpoint(env_id, algo, seed=training_seed or 0))["metadata"]
        _, teachers = resolve(meta["algo"])  # the agent file's algo is the run's label
        advice = None if teachers == NO_TEACHERS else meta.get("advice_fraction", True)
        return {"training_frames": int(meta["frames"]), "encoder": meta["encoder"], "advice": advice}

    return training_facts


actrce_dqn.training_facts = _training_facts("actrce")  # type: ignore[attr-defined]
dqn.training_facts = _training_facts("dqn")  # type: ignore[attr-defined]
a3c.training_facts = _training_facts("a3c")  # type: ignore[attr-defined]

#: The agent class under its general name (it is greedy over Q-values or policy logits).
GreedyAgent = QAgent
