"""A fixed-vocabulary word tokenizer and a wrapper exposing missions as integer arrays.

Libraries that cannot read strings (Stable-Baselines3, shared-memory vector
envs, most replay buffers) get the mission as ``MultiDiscrete`` token ids.
Ids: 0 is ``<pad>``, 1 is ``<unk>``, then the vocabulary in sorted order.
Words are lower-cased white-space tokens; a mission longer than the fixed
length is an error, never truncated.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from langgoal_envs.language.base import brief_repr, words
from langgoal_envs.language.env_api import check_int

PAD, UNK = "<pad>", "<unk>"


class Tokenizer:
    """Turns an instruction into ``length`` token ids over a fixed vocabulary.

    ``on_unknown`` decides what a word outside the vocabulary does: ``"error"``
    raises a ``ValueError`` naming the word; ``"unk"`` maps it to ``<unk>``
    (what synonym splits need, whose words the agent never trained on).
    """

    def __init__(self, vocabulary: Sequence[str], length: int, on_unknown: str = "error") -> None:
        if on_unknown not in ("error", "unk"):
            raise ValueError(f"on_unknown={on_unknown!r}; choose 'error' or 'unk'")
        check_int("length", length, 1, note=" (tokens per mission)")
        vocab = list(dict.fromkeys(w.lower() for w in vocabulary))
        if PAD in vocab or UNK in vocab:
            raise ValueError(f"the vocabulary may not contain the reserved tokens {PAD!r}, {UNK!r}")
        self.tokens: tuple[str, ...] = (PAD, UNK, *vocab)
        self.ids = {w: i for i, w in enumerate(self.tokens)}
        self.length = int(length)
        self.on_unknown = on_unknown

    @classmethod
    def for_language(cls, language: Any, on_unknown: str = "error") -> "Tokenizer":
        """The standard tokenizer of an env's language: its training vocabulary, its longest instruction."""
        return cls(language.vocabulary, language.max_words, on_unknown)

    @property
    def vocab_size(self) -> int:
        """Number of ids, ``<pad>`` and ``<unk>`` included."""
        return len(self.tokens)

    def encode(self, text: str) -> np.ndarray:
        """``int64`` ids of ``text``, right-padded with 0 to :attr:`length`; a ``ValueError`` for anything but a str."""
        if not isinstance(text, str):
            raise ValueError(
                f"mission {brief_repr(text)} ({type(text).__name__}) is not a str; the tokenizer encodes text")
        toks = words(text)
        if len(toks) > self.length:
            raise ValueError(f"mission {brief_repr(text)} has {len(toks)} words; this tokenizer holds at most {self.length}")
        out = np.zeros(self.length, dtype=np.int64)
        for i, w in enumerate(toks):
            idx = self.ids.get(w)
            if idx is None:
                if self.on_unknown == "error":
                    raise ValueError(
                        f"word {brief_repr(w)} of mission {brief_repr(text)} is not in the vocabulary "
                        f"({', '.join(self.tokens[2:])}); use on_unknown='unk' to map it to {UNK}"
                    )
                idx = 1
            out[i] = idx
        return out

    def decode(self, ids: Sequence[int]) -> str:
        """The words of ``ids`` with padding dropped."""
        return " ".join(self.tokens[int(i)] for i in ids if int(i) != 0)


class TokenizedMission(gym.ObservationWrapper):
    """Replace ``obs["mission"]`` with ``MultiDiscrete`` token ids (works on single envs).

    By default unknown words map to ``<unk>`` so that synonym splits can be
    evaluated; pass ``on_unknown="error"`` to refuse them.
    """

    def __init__(self, env: gym.Env, tokenizer: Tokenizer | None = None, on_unknown: str = "unk") -> None:
        super().__init__(env)
        self.tokenizer = tokenizer or Tokenizer.for_language(env.unwrapped.language, on_unknown)
        spaces = dict(env.observation_space.spaces)
        spaces["mission"] = gym.spaces.MultiDiscrete(np.full(self.tokenizer.length, self.tokenizer.vocab_size))
        self.observation_space = gym.spaces.Dict(spaces)
        self._cache: dict[str, np.ndarray] = {}

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        text = observation["mission"]
        ids = self._cache.get(text)
        if ids is None:
            ids = self._cache[text] = self.tokenizer.encode(text)
        return {**observation, "mission": ids.copy()}
