"""A toy algorithm in its own file, as a contributor adds one (baselines/README.md, "Adding an algorithm").

One-step Q-learning on a single env: epsilon-greedy, a Huber TD(0) step with SGD after every step, no
replay buffer, no target net. It learns next to nothing in the few hundred frames of a test; it
exists to show that an algorithm is its Config, its ``train`` and one registry line
(tests/test_algorithms.py registers it as ``toy``): the CLI, resume, submissions and verification
then take it as they take the built-in ones.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from torch.nn import functional as F

from langgoal_baselines.agent import QAgent, batch_of_one, build_network, float_weights, obs_tensors, save_agent
from langgoal_baselines.config import TrainConfig, hp, unit_interval
from langgoal_baselines.run import Run


@dataclass
class ToyConfig(TrainConfig):
    """The toy's settings: the shared ones, and its exploration rate (a flag, ``--epsilon``, by being here)."""

    learner: ClassVar[str] = "toy"

    epsilon: float = hp(0.2, "probability of a random action", check=unit_interval)


PROGRESS_COLUMNS = ["frame", "wall", "fps", "episodes", "train_success", "loss", "updates"]


def train(cfg: ToyConfig, run_dir: str | Path, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Train the toy agent in ``run_dir`` through :class:`~langgoal_baselines.run.Run`; returns the run's summary."""
    run = Run.open(ToyConfig, cfg, run_dir, resume, PROGRESS_COLUMNS, progress=progress)
    cfg, state, c = run.cfg, run.state, run.counters
    torch.manual_seed(cfg.seed)
    net, table = build_network(cfg.env_id, cfg.encoder, state["instructions"] if state else None)
    if state:
        net.load_state_dict(float_weights(state["model"]))
    optimizer = torch.optim.SGD(net.parameters(), lr=cfg.learning_rate)
    rng = np.random.default_rng([cfg.seed, c["frame"]])
    env = gym.make(cfg.env_id)
    obs, _ = env.reset(seed=cfg.seed * 1_000_003 + c["frame"])
    losses: list[float] = []
    recent: deque[float] = deque(maxlen=20)  # success of the last episodes

    def evaluate() -> None:
        run.evaluate(QAgent(net, table))
        net.train()

    if c["frame"] == 0 and c["last_eval"] is None:
        evaluate()
    while c["frame"] < cfg.total_frames:
        goal = net.encoder(torch.as_tensor(table.ids([obs["mission"]])))
        q = net(*_view(obs, goal))[0]
        action = int(rng.integers(len(q))) if rng.random() < cfg.epsilon else int(q.argmax())
        after, reward, terminated, truncated, info = env.step(action)
        with torch.no_grad():
            bootstrap = 0.0 if terminated else cfg.gamma * float(net(*_view(after, goal.detach()))[0].max())
        loss = F.smooth_l1_loss(q[action], torch.tensor(float(reward) + bootstrap))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        c["frame"] += 1
        c["updates"] += 1
        losses.append(float(loss.detach()))
        if terminated or truncated:
            c["episodes"] += 1
            recent.append(float(info["success"]))
            after, _ = env.reset()
        obs = after
        if run.log_due.due(c["frame"]):
            run.log_progress({"episodes": c["episodes"], "train_success": round(float(np.mean(recent)), 4) if recent else 0.0,
                              "loss": round(float(np.mean(losses)), 6), "updates": c["updates"]}, ("train_success", "loss"))
            losses.clear()
        if run.eval_due.due(c["frame"]):
            evaluate()
        if run.checkpoint_due.due(c["frame"]):
            run.checkpoint({"model": net.state_dict()}, table.strings)
    env.close()
    if c.get("last_eval_frame") != c["frame"]:
        evaluate()
    run.checkpoint({"model": net.state_dict()}, table.strings)
    return run.finish(lambda path, meta: save_agent(path, net, table, {**meta, "name": f"toy-{cfg.encoder}"}))


def _view(obs: dict[str, Any], goal: Any) -> tuple[Any, Any, Any]:
    """The net's inputs for one observation: image, goal encoding, history (None where the env has none)."""
    image, history = obs_tensors(batch_of_one(obs))
    return image, goal, history
