"""What every LangGoal env (single or batched, any family) shares on top of Gymnasium."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from langgoal_envs.language.base import Language


class LanguageGoalMixin:
    """Gives an env with a ``language`` attribute the language analogue of ``GoalEnv.compute_reward``."""

    language: Language

    def compute_reward(self, instruction: str, infos: Sequence[dict[str, Any]]) -> np.ndarray:
        """Per-step rewards of one (sub-)env's recorded step infos as if ``instruction`` were the mission."""
        return self.language.compute_reward(instruction, infos)


def sub_env_seeds(seed: int | Sequence[int] | None, num_envs: int) -> list[int | None]:
    """Per-sub-env seeds of a batched reset, as ``SyncVectorEnv`` spreads them: ``seed + i``."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"got {len(seeds)} seeds for {num_envs} envs")
    return seeds
