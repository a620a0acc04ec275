"""What every LangGoal env (single or batched, any family) shares on top of Gymnasium."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from langgoal_envs.language.base import COMPUTE_REWARD_RENAMED, Language, brief_repr


class LanguageGoalMixin:
    """What every LangGoal env adds to Gymnasium's API: ``instruction_reward`` and its human window.

    The env provides ``language``, ``metadata["render_fps"]``, ``max_steps`` and
    its current ``_mission`` and step ``_t``.
    """

    language: Language
    _window: Any = None

    def __new__(cls, *args: Any, **kwargs: Any):
        env = super().__new__(cls)
        # The generator is drawn (from OS entropy) when the env is made, not lazily at the first
        # reset: a copy or pickle of a never-reset env then carries it, so its first unseeded
        # reset gives the same episode as the original's. Pickling restores the original's state.
        env._np_random, env._np_random_seed = seeding.np_random()
        return env

    def instruction_reward(self, instruction: str, infos: Sequence[dict[str, Any]]) -> np.ndarray:
        """Per-step rewards of one (sub-)env's recorded step infos as if ``instruction`` were the mission.

        The language analogue of ``GoalEnv.compute_reward``; it does not take that
        name because Stable-Baselines3's ``check_env`` would then check the env as
        a ``GoalEnv`` and reject it (``compute_reward`` raises ``AttributeError``
        naming this method, so ``hasattr(env, "compute_reward")`` is false).
        """
        return self.language.instruction_reward(instruction, infos)

    compute_reward = COMPUTE_REWARD_RENAMED

    def _mission_option(self, options: dict[str, Any] | None) -> str | None:
        """The mission given through ``reset(options={"mission": ...})``, validated, or ``None``."""
        if not options:
            return None
        unknown = set(options) - {"mission"}
        if unknown:
            raise ValueError(f"unknown reset options {brief_repr(sorted(unknown, key=str))}; the only option is 'mission'")
        if "mission" not in options:
            return None
        self.language.canonical(options["mission"])  # a clear error for an unknown one
        return " ".join(options["mission"].split())

    def _show_in_window(self, title: str, frame: np.ndarray, reached: str) -> None:
        """``render_mode="human"``: the frame with the mission and progress in a pygame window."""
        from langgoal_envs.window import Window

        if self._window is None:
            self._window = Window(title, self.metadata["render_fps"])  # type: ignore[attr-defined]
        self._window.show(frame, [self._mission, f"step {self._t}/{self.max_steps}  reached: {reached or '-'}"])  # type: ignore[attr-defined]

    def _close_window(self) -> None:
        """Close the human window if one is open; idempotent."""
        if self._window is not None:
            self._window.close()
            self._window = None


class RenderModes(list):
    """An env's ``metadata["render_modes"]``: a list whose membership test refuses a mode that is no string.

    ``gymnasium.make`` asks ``render_mode in render_modes`` and then calls
    ``render_mode.endswith(...)``, so ``render_mode=1`` used to end in an
    ``AttributeError`` from inside Gymnasium; the membership test is the one
    point where the env's own error can come first. ``None`` is simply not a mode.
    """

    def __contains__(self, mode: object) -> bool:
        if mode is not None and not isinstance(mode, str):
            raise ValueError(
                f"render_mode={brief_repr(mode)} ({type(mode).__name__}); choose one of {list(self)} or None")
        return super().__contains__(mode)


def check_flag(name: str, value: Any, note: str = "") -> bool | None:
    """A constructor argument that must be ``True``, ``False`` or ``None``, as given (a numpy bool as a bool).

    Anything else is refused, a truthy string such as ``"no"`` or a ``1`` included.

    Raises:
        ValueError: naming the argument, its value and what is allowed (``note`` is appended).
    """
    if value is None or isinstance(value, (bool, np.bool_)):
        return None if value is None else bool(value)
    raise ValueError(f"{name}={brief_repr(value)} ({type(value).__name__}); it must be True, False or None{note}")


def check_int(name: str, value: Any, low: int, high: int | None = None, note: str = "") -> int:
    """A constructor argument that must be an integer from ``low`` to ``high``, as an int.

    Python and numpy integers are accepted; bools are not (``True`` is 1 to
    Python, so ``num_envs=True`` would otherwise quietly mean one env), nor floats.

    Raises:
        ValueError: naming the argument, its value and what is allowed (``note`` is appended).
    """
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        if low <= value and (high is None or value <= high):
            return int(value)
    allowed = f"an int from {low} to {high}" if high is not None else f"an int >= {low}"
    raise ValueError(f"{name}={brief_repr(value)} ({type(value).__name__}); it must be {allowed}{note}")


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
