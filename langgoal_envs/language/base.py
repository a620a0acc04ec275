"""The family-neutral language contract shared by every LangGoal env family.

A :class:`Language` knows, for one env family:

* the goal space ``G`` (canonical instruction strings) and the desired subset
  ``G_d`` (paper, appendix D);
* the standard instruction splits (``train``, ``test``, ``train-syn``,
  ``test-syn``), loaded from versioned JSON data;
* how to decide whether an instruction is satisfied by what an episode has
  achieved so far (:meth:`Language.satisfied`), which is the single source of
  truth for rewards (:meth:`Language.instruction_reward`) and for the teachers.

An *achievement* is whatever a family's env writes into every step's ``info``
(KrazyGrid: a bit mask of reached tiles plus an "episode ended" bit; Doom: the
objects reached so far). Teachers and the relabelling helper only ever call the
methods below, so they work unchanged for every family.
"""

from __future__ import annotations

import json
import re
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

SPLIT_NAMES: tuple[str, ...] = ("train", "test", "train-syn", "test-syn")
"""The four standard splits: multitask (MT), zero-shot (ZSL), and both with synonyms."""


class UnknownInstructionError(ValueError):
    """An instruction that the env's language does not know."""


def normalise(text: str) -> str:
    """Collapse white space and strip, keeping case (canonical forms are case-sensitive)."""
    return " ".join(text.split())


def words(text: str) -> list[str]:
    """Lower-cased word tokens of an instruction (the tokenizer's unit)."""
    return normalise(text).lower().split(" ") if text.strip() else []


#: About how many characters of a user's value an error message echoes.
ECHO_LIMIT = 80


def brief_repr(value: Any, limit: int = ECHO_LIMIT) -> str:
    """``repr(value)`` for an error message, cut to about ``limit`` characters.

    Errors echo the refused value so that the user sees it, but a 10 MB mission
    echoed whole would bury the message (and fill the log): a longer value keeps
    its start and end around ``...`` and states its full length.
    """
    if isinstance(value, str):
        if len(value) <= limit:
            return repr(value)
        head, tail = value[: limit * 2 // 3], value[-(limit // 3) :]
        return f"{head!r}...{tail!r} (a str of {len(value)} characters)"
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[: limit * 2 // 3]}...{text[-(limit // 3) :]} ({type(value).__name__}, repr of {len(text)} characters)"


def synonym_variants(instruction: str, synonyms: Mapping[str, Sequence[str]]) -> list[str]:
    """Every instruction made by replacing exactly one word or phrase with a synonym.

    ``synonyms`` maps an original word or phrase (matched case-insensitively at
    word boundaries) to its replacements. The first letter's case is kept, so
    "Reach red goal" gives "Approach red goal". Order is deterministic: by
    position in the instruction, then by the table's order.
    """
    out: list[str] = []
    seen = {instruction}
    matches: list[tuple[int, int, str]] = []
    for original, replacements in synonyms.items():
        for m in re.finditer(r"\b" + re.escape(original) + r"\b", instruction, flags=re.IGNORECASE):
            for rep in replacements:
                matches.append((m.start(), m.end(), rep))
    matches.sort(key=lambda x: (x[0], x[1]))
    for start, end, rep in matches:
        found = instruction[start:end]
        # keep the case of the replaced word's first letter
        rep = (rep[:1].upper() if found[:1].isupper() else rep[:1].lower()) + rep[1:]
        variant = instruction[:start] + rep + instruction[end:]
        if variant not in seen:
            seen.add(variant)
            out.append(variant)
    return out


@dataclass(frozen=True)
class SplitData:
    """One env's versioned splits as stored in ``langgoal_envs/data/splits/*.json``."""

    name: str
    version: int
    splits: Mapping[str, tuple[str, ...]]
    description: str

    @classmethod
    def load(cls, name: str) -> "SplitData":
        """Load ``data/splits/{name}.json`` shipped inside the package."""
        path = resources.files("langgoal_envs") / "data" / "splits" / f"{name}.json"
        raw = json.loads(path.read_text(encoding="utf-8"))
        missing = [s for s in SPLIT_NAMES if s not in raw["splits"]]
        if missing:
            raise ValueError(f"split file {name}.json lacks splits {missing}; every env needs {SPLIT_NAMES}")
        return cls(
            name=raw["name"],
            version=int(raw["version"]),
            splits={k: tuple(v) for k, v in raw["splits"].items()},
            description=raw.get("description", ""),
        )


class Renamed:
    """A method's old name: reading it raises ``AttributeError`` that names the new one.

    An ``AttributeError``, not a working alias, so that ``hasattr`` is false for
    the old name: that is the point where a name has to go because other tools
    read meaning into it (see :data:`COMPUTE_REWARD_RENAMED`).
    """

    def __init__(self, new: str, why: str) -> None:
        self.new, self.why = new, why
        self.name = "?"

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        where = owner.__name__ if owner is not None else type(obj).__name__
        raise AttributeError(f"{where}.{self.name} was renamed {self.new}: {self.why}")


#: ``compute_reward`` of the envs and languages is ``instruction_reward`` (before 1.0, with no alias):
#: Stable-Baselines3's ``check_env`` takes any env with a ``compute_reward`` for a ``GoalEnv``, whose
#: ``compute_reward(achieved_goal, desired_goal, info)`` means something else, and rejects it.
COMPUTE_REWARD_RENAMED = Renamed(
    "instruction_reward",
    "call instruction_reward(instruction, infos); the old name made Stable-Baselines3 take LangGoal envs "
    "for GoalEnvs (compute_reward(achieved_goal, desired_goal, info))",
)


class Language(ABC):
    """Instructions, splits and satisfaction rules for one env family.

    Subclasses set :attr:`goal_space`, :attr:`desired`, :attr:`synonyms` and
    implement :meth:`satisfied`; everything else is shared.
    """

    #: Canonical instruction strings of the whole goal space G.
    goal_space: tuple[str, ...]
    #: The desired subset G_d.
    desired: frozenset[str]
    #: Synonym table: original word/phrase -> replacements.
    synonyms: Mapping[str, tuple[str, ...]]
    #: The keys of a step ``info`` that :meth:`satisfied` reads (every step info of the family's envs has them).
    info_keys: tuple[str, ...] = ()

    def __init__(self, split_data: SplitData) -> None:
        self.split_data = split_data
        self._index = {g: i for i, g in enumerate(self.goal_space)}
        # Every accepted spelling -> canonical instruction. Synonym variants
        # come from the table, so syn splits parse without a hand list.
        self._canonical: dict[str, str] = {g: g for g in self.goal_space}
        for g in self.goal_space:
            for v in synonym_variants(g, self.synonyms):
                if self._canonical.setdefault(v, g) != g:
                    raise ValueError(f"synonym variant {v!r} reads as both {self._canonical[v]!r} and {g!r}")
        for split, items in split_data.splits.items():
            for text in items:
                if normalise(text) not in self._canonical:
                    raise ValueError(
                        f"split {split!r} of {split_data.name} v{split_data.version} holds {text!r}, "
                        "which the grammar cannot parse"
                    )
        held_out = self.held_out()
        #: Instructions a teacher may speak: G without the held-out instructions,
        #: so relabelling never leaks the zero-shot split into training.
        self.advice_pool: tuple[str, ...] = tuple(g for g in self.goal_space if g not in held_out)

    def held_out(self) -> set[str]:
        """Canonical instructions no teacher may speak: by default the ``test`` split's that ``train`` lacks."""
        test = {self.canonical(t) for t in self.split_data.splits["test"]}
        return test - {self.canonical(t) for t in self.split_data.splits["train"]}

    # ----------------------------------------------------------------- lookup
    @property
    def split_version(self) -> int:
        """Version of the split data; bumped whenever any split changes."""
        return self.split_data.version

    def instructions(self, split: str = "train") -> tuple[str, ...]:
        """Instructions of ``split`` (one of :data:`SPLIT_NAMES`, ``"goal_space"`` or ``"all"``)."""
        if split == "goal_space":
            return self.goal_space
        if split == "all":
            seen: dict[str, None] = dict.fromkeys(self.goal_space)
            for s in SPLIT_NAMES:
                seen.update(dict.fromkeys(self.split_data.splits[s]))
            return tuple(seen)
        if split not in self.split_data.splits:
            raise ValueError(f"unknown split {brief_repr(split)}; choose one of {SPLIT_NAMES + ('goal_space', 'all')}")
        return self.split_data.splits[split]

    def resolve(self, instructions: "str | Sequence[str]") -> tuple[str, ...]:
        """Missions an env samples from: a split name or an explicit list (each validated)."""
        splits = SPLIT_NAMES + ("goal_space", "all")
        if isinstance(instructions, str):
            if instructions in splits:
                return self.instructions(instructions)
            raise ValueError(
                f"instructions={brief_repr(instructions)} is not a split; pass one of {splits} or a list of instructions"
            )
        # a sequence, for a fixed order: a set's order changes with the interpreter's string hashing,
        # and with it which mission every seed samples
        if not isinstance(instructions, (Sequence, np.ndarray)) or isinstance(instructions, (bytes, bytearray)):
            raise ValueError(
                f"instructions={brief_repr(instructions)} ({type(instructions).__name__}); "
                f"pass a split name {splits} or a list of instructions"
            )
        for i, t in enumerate(instructions):
            if not isinstance(t, str):
                raise ValueError(f"instructions[{i}] is {brief_repr(t)} ({type(t).__name__}); every instruction must be a str")
        items = tuple(normalise(t) for t in instructions)
        if not items:
            raise ValueError("instructions is empty; give a split name or at least one instruction")
        for t in items:
            self.canonical(t)
        return items

    def canonical(self, instruction: str) -> str:
        """The canonical form of ``instruction`` (synonyms replaced), or a clear error."""
        if not isinstance(instruction, str):
            raise UnknownInstructionError(f"an instruction must be a str, got {type(instruction).__name__}")
        try:
            return self._canonical[normalise(instruction)]
        except KeyError:
            raise UnknownInstructionError(
                f"unknown instruction {brief_repr(instruction)} for {self.split_data.name}; "
                "list the valid ones with env.unwrapped.language.instructions('all') "
                f"(e.g. {self.goal_space[0]!r})"
            ) from None

    def index(self, instruction: str) -> int:
        """Position of the instruction's canonical form in :attr:`goal_space`."""
        return self._index[self.canonical(instruction)]

    def is_desired(self, instruction: str) -> bool:
        """Whether the instruction is in the desired goal space G_d."""
        return self.canonical(instruction) in self.desired

    @property
    def vocabulary(self) -> tuple[str, ...]:
        """Sorted lower-case words of the training vocabulary (train split plus advice pool)."""
        vocab: set[str] = set()
        for text in self.instructions("train") + self.advice_pool:
            vocab.update(words(text))
        return tuple(sorted(vocab))

    @property
    def max_words(self) -> int:
        """Length in words of the longest instruction in any split."""
        return max(len(words(t)) for t in self.instructions("all"))

    # ---------------------------------------------------------------- rewards
    def check_infos(self, infos: Sequence[Mapping[str, Any]]) -> None:
        """A ``ValueError`` unless ``infos`` is a sequence of step infos that hold :attr:`info_keys`.

        Names the first bad info by position and what it lacks, instead of a
        ``KeyError`` from inside a rule.
        """
        if isinstance(infos, (Mapping, str, bytes)) or not isinstance(infos, (Sequence, np.ndarray)):
            raise ValueError(f"infos={brief_repr(infos)} ({type(infos).__name__}); "
                             "pass the episode's step infos (what env.step returned) as a list of dicts")
        for t, info in enumerate(infos):
            self.check_info(info, f"infos[{t}]")

    def check_info(self, info: Mapping[str, Any], where: str = "info") -> None:
        """A ``ValueError`` unless ``info`` is one step info holding :attr:`info_keys` (``where`` names it)."""
        if not isinstance(info, Mapping):
            raise ValueError(f"{where}={brief_repr(info)} ({type(info).__name__}) is not a step info (a dict)")
        missing = [k for k in self.info_keys if k not in info]
        if missing:
            raise ValueError(f"{where}={brief_repr(info)} lacks {missing}; a step info of "
                             f"{self.split_data.name} holds {list(self.info_keys)} (what env.step returns)")

    @abstractmethod
    def satisfied(self, instruction: str, info: Mapping[str, Any]) -> bool:
        """Whether ``instruction`` holds given one step's ``info`` (what was achieved so far)."""

    def instruction_reward(self, instruction: str, infos: Sequence[Mapping[str, Any]]) -> np.ndarray:
        """Per-step sparse rewards of an episode as if ``instruction`` had been its mission.

        Reward is 1 at the first step where the instruction becomes satisfied and 0
        elsewhere, exactly the rule the envs use: the language analogue of
        ``GoalEnv.compute_reward``, under a name of its own (see :data:`COMPUTE_REWARD_RENAMED`).
        ``infos`` are the step infos (not the reset info), checked by :meth:`check_infos`.
        """
        canonical = self.canonical(instruction)
        self.check_infos(infos)
        rewards = np.zeros(len(infos), dtype=np.float32)
        before = False
        for t, info in enumerate(infos):
            now = self.satisfied(canonical, info)
            if now and not before:
                rewards[t] = 1.0
            before = now
        return rewards

    compute_reward = COMPUTE_REWARD_RENAMED

    def relabelled(
        self, instruction: str, actions: Sequence[Any], infos: Sequence[Mapping[str, Any]], terminated: Sequence[bool]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The played episode as the env would have run it with ``instruction`` as its mission.

        Takes the played steps' actions, infos and ``terminated`` flags; returns
        the rewards and ``terminated`` flags of the steps that run keeps. It ends
        earlier where an action ends an episode only for some missions
        (KGW-Compose's ``flag``), and its last step then terminates. By default
        the dynamics do not depend on the mission: every step is kept, with
        :meth:`instruction_reward`'s rewards and the played flags.
        """
        return self.instruction_reward(instruction, infos), np.asarray(terminated, dtype=bool)

    # ------------------------------------------------------------- teachers
    def achieved(self, info: Mapping[str, Any]) -> list[str]:
        """Instructions of the advice pool that ``info`` satisfies (knowledgeable teacher's candidates)."""
        self.check_info(info)
        return [g for g in self.advice_pool if self.satisfied(g, info)]

    def unachieved(self, info: Mapping[str, Any], seen_only: bool = False) -> list[str]:
        """Desired instructions of the advice pool that ``info`` does not satisfy (discouraging teacher).

        ``seen_only``: only those about objects the agent saw, for a family whose infos record what it
        saw (Doom's ``info["seen"]``); elsewhere a ``ValueError``.
        """
        self.check_info(info)
        if seen_only:
            raise ValueError(f"{self.split_data.name}: its step infos do not record what the agent saw, so no "
                             "advice can be limited to seen objects (the Doom envs' infos do: info['seen'])")
        return [g for g in self.advice_pool if g in self.desired and not self.satisfied(g, info)]

    def advice_weights(self, candidates: Sequence[str], info: Mapping[str, Any], achieved: bool) -> np.ndarray | None:
        """Probabilities with which a teacher draws each of ``candidates`` (``None``: uniformly).

        ``achieved`` tells which list they come from (:meth:`achieved` or
        :meth:`unachieved`). A family whose paper samples advice in stages
        (Doom: an object first, then an instruction about it) overrides this.
        """
        return None
