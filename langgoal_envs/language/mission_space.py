"""The mission's observation space: a ``Text`` that also works in shared-memory vector envs.

Gymnasium 1.x's ``AsyncVectorEnv(shared_memory=True)`` reads a ``Text``
space's shared buffer once, when the vector env is built, and returns that
stale tuple of strings ever after (numpy buffers are live views; strings are
not). Every LangGoal env declares its mission as :class:`MissionText`, whose
shared-memory reader returns a live view instead, so the batched missions are
the sub-envs' current missions, as with every other observation key.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import read_from_shared_memory


class MissionText(spaces.Text):
    """``Text`` for missions; identical to ``gymnasium.spaces.Text`` except in shared memory."""


class SharedMissions(Sequence):
    """The missions of ``n`` sub-envs, decoded from a shared buffer whenever read.

    Behaves as a read-only sequence of str; ``copy.deepcopy`` (what
    ``AsyncVectorEnv`` applies unless ``copy=False``) and :meth:`snapshot`
    give a plain tuple.
    """

    def __init__(self, space: spaces.Text, shared_memory: Any, n: int) -> None:
        self._space = space
        self._codes = np.frombuffer(shared_memory.get_obj(), dtype=np.int32).reshape(n, space.max_length)

    def _decode(self, row: np.ndarray) -> str:
        chars, end = self._space.character_list, len(self._space.character_set)
        return "".join(chars[v] for v in row.tolist() if v < end)

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return tuple(self._decode(row) for row in self._codes[index])
        return self._decode(self._codes[index])

    def __len__(self) -> int:
        return len(self._codes)

    def __iter__(self) -> Iterator[str]:
        return (self._decode(row) for row in self._codes)

    def snapshot(self) -> tuple[str, ...]:
        """The current missions as a tuple."""
        return tuple(self)

    def __deepcopy__(self, memo: dict) -> tuple[str, ...]:
        return self.snapshot()

    def __copy__(self) -> tuple[str, ...]:
        return self.snapshot()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, (tuple, list, SharedMissions)) and tuple(self) == tuple(other)

    def __repr__(self) -> str:
        return f"SharedMissions({self.snapshot()!r})"


@read_from_shared_memory.register(MissionText)
def _read_missions(space: MissionText, shared_memory: Any, n: int = 1) -> SharedMissions:
    return SharedMissions(space, shared_memory, n)


__all__ = ["MissionText", "SharedMissions"]
