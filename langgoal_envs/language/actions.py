"""The one action check every LangGoal env uses (single and batched, every family).

An action is an index into the env's ``action_names``. Accepted are Python
ints, numpy integers and 0-d integer arrays (what Gymnasium's
``Discrete.contains`` accepts, less bools). Refused, with an error naming the
value and the allowed actions: bools (``True == 1`` to Python, but an agent
that passes one has a bug the env should reveal), floats
(``1.0`` included: a float action is a bug upstream, not an index), strings
(``"1"`` is not an integer, so it is not "out of range" either) and anything
else. A batched env takes one integer per sub-env, under the same rules.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from langgoal_envs.language.base import brief_repr


def allowed_actions(action_names: Sequence[str]) -> str:
    """The allowed actions as error messages state them: ``0..3 ('up', 'down', 'left', 'right')``."""
    return f"0..{len(action_names) - 1} {tuple(action_names)}"


def check_action(action: Any, action_names: Sequence[str]) -> int:
    """One env's action as a Python int.

    Args:
        action: what was passed to ``step()``.
        action_names: the env's actions, by index.

    Returns:
        The action's index.

    Raises:
        ValueError: naming the action and the allowed ones, if it is not an
            integer (see the module docstring) or not in ``0..len(action_names) - 1``.
    """
    if type(action) is int:  # the usual case first: this runs at every step
        index = action
    elif isinstance(action, np.integer) or (isinstance(action, int) and not isinstance(action, bool)):
        index = int(action)
    elif isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
        index = int(action)
    else:
        raise ValueError(
            f"action {brief_repr(action)} ({type(action).__name__}) is not an integer; "
            f"allowed: {allowed_actions(action_names)}"
        )
    if not 0 <= index < len(action_names):
        raise ValueError(f"action {brief_repr(action)} is out of range; allowed: {allowed_actions(action_names)}")
    return index


def check_actions(actions: Any, num_envs: int, action_names: Sequence[str]) -> np.ndarray:
    """A batched env's actions, one per sub-env, as an integer array.

    Args:
        actions: what was passed to ``step()``: an array or a sequence of ``num_envs`` integers.
        num_envs: the number of sub-envs.
        action_names: the actions of one sub-env, by index.

    Returns:
        ``actions`` as an integer array of shape ``(num_envs,)`` (the same array if it was one).

    Raises:
        ValueError: naming the shape and dtype if they are not ``num_envs``
            integers (bools and floats are not integers), or the first
            out-of-range action and its sub-env.
    """
    if isinstance(actions, (list, tuple)) and any(isinstance(a, (bool, np.bool_)) for a in actions):
        # np.asarray([True, 2]) would silently read True as 1
        i = next(i for i, a in enumerate(actions) if isinstance(a, (bool, np.bool_)))
        raise ValueError(f"action {actions[i]!r} of env {i} is a bool, not an integer; allowed: {allowed_actions(action_names)}")
    array = np.asarray(actions)
    if array.shape != (num_envs,) or array.dtype.kind not in "iu":
        raise ValueError(
            f"actions must be {num_envs} integers (one per sub-env), got shape {array.shape} dtype {array.dtype}; "
            f"allowed per sub-env: {allowed_actions(action_names)}"
        )
    n = len(action_names)
    if array.min() < 0 or array.max() >= n:
        i = int(np.flatnonzero((array < 0) | (array >= n))[0])
        raise ValueError(f"action {array[i]} of env {i} is out of range; allowed: {allowed_actions(action_names)}")
    return array


__all__ = ["allowed_actions", "check_action", "check_actions"]
