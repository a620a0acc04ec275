"""Teachers: hindsight advice in words about what an episode achieved (paper section 3, appendix D).

A teacher looks at an episode's last step ``info`` (what was achieved, and
whatever the env family records for its teachers) and returns advice: a list
of :class:`Advice` (instruction, reward). Teachers are family-neutral: they
ask the env's :class:`~langgoal_envs.language.base.Language` which
instructions the episode achieved (:meth:`Language.achieved`) and which
desired ones it did not (:meth:`Language.unachieved`); each family decides
those sets (KrazyGrid: the grammar over G minus held-out instructions; Doom:
appendix B.5's rules).

Kinds (appendix D):

* :class:`Optimistic` - achieved desired goals, reward 1;
* :class:`Knowledgeable` - anything achieved, desired or not, reward 1;
* :class:`Discouraging` - a desired goal not achieved, reward 0;
* :class:`Pessimistic` - only undesired achievements, reward 1;
* :class:`SeenDiscouraging` (not the paper's) - as discouraging, but only
  about objects the agent had on screen during the episode (families whose
  infos record it: Doom's ``info["seen"]``).

Each teacher gives at most ``k`` pieces of advice (sampled without replacement
from its candidates, uniformly unless the family's
:meth:`Language.advice_weights` says otherwise: Doom draws the object first,
appendix B.5; ``k=None`` gives them all). The groups used by the paper
are :data:`ACTRCE` (knowledgeable + discouraging), :data:`ACTRCE_MINUS`
(optimistic + discouraging) and :data:`PESSIMISTIC` (pre-training);
:data:`ACTRCE_SEEN` (knowledgeable + seen-only discouraging) tests whether
negative advice about objects never in view holds back search on Doom-Hard
(issue 27), and :data:`KNOWLEDGEABLE` (the knowledgeable teacher alone, no
negative advice; not the paper's) whether negative advice makes the agent
shy of reaching objects (issue 27's caution hypothesis). Without negative
advice the stored zero-reward data is the played episode's own copy alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from langgoal_envs.language.base import Language
from langgoal_envs.language.env_api import check_int


@dataclass(frozen=True)
class Advice:
    """One piece of advice: relabel the episode with ``instruction``; it earned ``reward``."""

    instruction: str
    reward: float


@dataclass(frozen=True)
class Teacher:
    """Base teacher: pick up to ``k`` candidates and attach the teacher's reward."""

    k: int | None = 1
    name = "teacher"
    reward = 1.0
    speaks_of_achieved = True  # draws from Language.achieved (else Language.unachieved)

    def __post_init__(self) -> None:
        if self.k is not None:
            check_int("k", self.k, 1, note=" (or None: all candidates)")

    def candidates(self, language: Language, info: Mapping[str, Any]) -> list[str]:
        """Every instruction this teacher could say about an episode ending in ``info``."""
        raise NotImplementedError

    def advise(self, language: Language, info: Mapping[str, Any], rng: np.random.Generator) -> list[Advice]:
        """Advice about the episode whose last step info is ``info``."""
        pool = self.candidates(language, info)
        if self.k is not None and len(pool) > self.k:
            p = language.advice_weights(pool, info, self.speaks_of_achieved)
            if p is None:
                picks = rng.choice(len(pool), size=self.k, replace=False)
            else:
                k = min(self.k, int(np.count_nonzero(p)))
                picks = rng.choice(len(pool), size=k, replace=False, p=p)
            pool = [pool[i] for i in sorted(picks)]
        return [Advice(g, self.reward) for g in pool]


@dataclass(frozen=True)
class Knowledgeable(Teacher):
    """Describes whatever was achieved, desired or not (reward 1)."""

    name = "knowledgeable"

    def candidates(self, language: Language, info: Mapping[str, Any]) -> list[str]:
        return language.achieved(info)


@dataclass(frozen=True)
class Optimistic(Teacher):
    """Describes achieved desired goals only (reward 1); silent when none was achieved."""

    name = "optimistic"

    def candidates(self, language: Language, info: Mapping[str, Any]) -> list[str]:
        return [g for g in language.achieved(info) if g in language.desired]


@dataclass(frozen=True)
class Pessimistic(Teacher):
    """Describes achieved undesired goals only (reward 1)."""

    name = "pessimistic"

    def candidates(self, language: Language, info: Mapping[str, Any]) -> list[str]:
        return [g for g in language.achieved(info) if g not in language.desired]


@dataclass(frozen=True)
class Discouraging(Teacher):
    """Names a desired goal that was not achieved (reward 0)."""

    name = "discouraging"
    reward = 0.0
    speaks_of_achieved = False

    def candidates(self, language: Language, info: Mapping[str, Any]) -> list[str]:
        return language.unachieved(info)


@dataclass(frozen=True)
class SeenDiscouraging(Discouraging):
    """Names a desired goal that was not achieved and describes only objects the agent saw (reward 0).

    "Saw": on screen in some observation of the episode, as the env records it
    (Doom: ``info["seen"]``, the field of view against the true positions,
    :mod:`langgoal_envs.doom.view`); ``Language.unachieved(info, seen_only=True)``.
    """

    name = "discouraging-seen"

    def candidates(self, language: Language, info: Mapping[str, Any]) -> list[str]:
        return language.unachieved(info, seen_only=True)


TeacherGroup = Sequence[Teacher]
ACTRCE: tuple[Teacher, ...] = (Knowledgeable(), Discouraging())
ACTRCE_MINUS: tuple[Teacher, ...] = (Optimistic(), Discouraging())
PESSIMISTIC: tuple[Teacher, ...] = (Pessimistic(),)
ACTRCE_SEEN: tuple[Teacher, ...] = (Knowledgeable(), SeenDiscouraging())
KNOWLEDGEABLE: tuple[Teacher, ...] = (Knowledgeable(),)
GROUPS: dict[str, tuple[Teacher, ...]] = {"actrce": ACTRCE, "actrce-minus": ACTRCE_MINUS, "pessimistic": PESSIMISTIC,
                                          "actrce-seen": ACTRCE_SEEN, "knowledgeable": KNOWLEDGEABLE}


def teacher_group(name: str) -> tuple[Teacher, ...]:
    """A named teacher group: ``actrce``, ``actrce-minus``, ``pessimistic``, ``actrce-seen`` or ``knowledgeable``."""
    try:
        return GROUPS[name]
    except KeyError:
        raise ValueError(f"unknown teacher group {name!r}; choose one of {sorted(GROUPS)}") from None


def advise(group: TeacherGroup, language: Language, info: Mapping[str, Any], rng: np.random.Generator) -> list[Advice]:
    """All advice of a teacher group about one episode, in the group's order."""
    out: list[Advice] = []
    for teacher in group:
        out.extend(teacher.advise(language, info, rng))
    return out
