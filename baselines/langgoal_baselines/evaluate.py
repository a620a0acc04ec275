"""Periodic success-rate evaluation during training, on the env's own batched implementation.

This is the training-time monitor (greedy policy, a fixed list of episodes
from a fixed reset seed, so successive evaluations are comparable). The
benchmark's official numbers come from the protocol in
``langgoal_envs.evaluation`` (see :mod:`langgoal_baselines.submit`).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

EVAL_SEED = 1_000_003  # far from training seeds, so evaluation layouts are not training layouts


@dataclass(frozen=True)
class EvalResult:
    """Success rate over ``episodes`` episodes, their mean length, and the share that ``terminated``.

    ``terminated``: episodes that ended by the env's own rule rather than its step limit (ViZDoom: an object,
    right or wrong, was reached; KGW: a goal or lava was entered, or a flag succeeded), so a net that has
    stopped finding objects shows apart from one that finds the wrong ones.
    """

    split: str
    episodes: int
    success: float
    mean_length: float
    terminated: float = float("nan")


def evaluate_split(agent, env_id: str, split: str = "train", episodes: int = 240, seed: int = EVAL_SEED, num_envs: int = 16,
                   progress: str | None = None) -> EvalResult:
    """Run ``agent.act_batch`` greedily on ``episodes`` episodes of ``split`` (missions drawn by the env).

    ``act_batch(obs, starts=)`` is told which sub-envs begin an episode, so a recurrent
    agent's state never runs on from one episode into the next.

    Each of the ``num_envs`` sub-envs plays ``ceil(episodes / num_envs)``
    episodes; exactly ``episodes`` are counted (the first ones to finish per env).
    ``progress``: a label for a progress bar over the episodes (None: no bar).
    """
    per_env = -(-episodes // num_envs)
    bar = None
    if progress is not None:
        from tqdm import tqdm

        bar = tqdm(total=per_env * num_envs, desc=progress, unit="episode", dynamic_ncols=True, leave=False)
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", instructions=split)
    try:
        obs, _ = envs.reset(seed=seed)
        done_count = np.zeros(num_envs, dtype=np.int64)
        successes: list[list[bool]] = [[] for _ in range(num_envs)]
        lengths: list[list[int]] = [[] for _ in range(num_envs)]
        ends: list[list[bool]] = [[] for _ in range(num_envs)]
        autoreset = np.zeros(num_envs, dtype=bool)
        starts = np.ones(num_envs, dtype=bool)
        while (done_count < per_env).any():
            actions = agent.act_batch(obs, starts=starts)
            obs, _, term, trunc, info = envs.step(actions)
            ended = (term | trunc) & ~autoreset
            for i in np.flatnonzero(ended):
                if done_count[i] < per_env:
                    successes[i].append(bool(info["success"][i]))
                    lengths[i].append(int(info["step"][i]))
                    ends[i].append(bool(term[i]))
                    done_count[i] += 1
                    if bar is not None:
                        bar.update(1)
            starts = autoreset  # this step reset those sub-envs: their observation begins an episode
            autoreset = term | trunc
    finally:
        envs.close()
        if bar is not None:
            bar.close()
    # round-robin over envs, then exactly `episodes`, so no env is over-represented
    flat_s = [successes[i][r] for r in range(per_env) for i in range(num_envs)][:episodes]
    flat_l = [lengths[i][r] for r in range(per_env) for i in range(num_envs)][:episodes]
    flat_t = [ends[i][r] for r in range(per_env) for i in range(num_envs)][:episodes]
    return EvalResult(split, len(flat_s), float(np.mean(flat_s)), float(np.mean(flat_l)), float(np.mean(flat_t)))
