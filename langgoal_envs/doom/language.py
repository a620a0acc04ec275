"""The Doom rooms' grammar: 70 singleton instructions, "A and B" compositions, teacher rules.

## Singletons ("Go to the ...")
Generated from the object attributes (:mod:`langgoal_envs.doom.objects`),
keeping every phrase with a non-empty target set (70, the original
gated-attention benchmark's list):

* a type alone: torch, pillar, keycard, skullkey, armor;
* colour + type; colour + "object";
* size (short/tall) + type or "object";
* colour and size together, in either order, before a type or "object";
* "largest"/"smallest" [colour] "object".

An attribute phrase *describes* an object when every attribute it names
matches. A superlative describes object ``o`` among the objects present when
``o`` has the colour asked (if any) and every other present object of that
colour is smaller (largest) or larger (smallest) than ``o`` by more than
:data:`~langgoal_envs.doom.objects.SIZE_GAP` pixels of area; the rooms are
generated so that this holds for the target and for no distractor.

## Compositions ("A and B")
Two singletons joined with "and" (both full instructions: "Go to the red torch
and Go to the pillar"), no superlatives, unambiguous (disjoint target sets),
and leaving at least three object classes described by neither part (a
5-object room needs three distractors). Both orders are kept. ``train``: both
parts from the singleton train split; ``test``: at least one part held out.

## Satisfaction (what rewards and teachers use)
A step's ``info`` carries ``objects`` (class names present in the room, in a
fixed order) and ``reached`` (indices into ``objects`` of the distinct objects
reached so far, in order). A singleton holds when a reached object is
described by it; "A and B" holds when two different reached objects are
described, one by A and the other by B.

## Teachers (appendix B.5)
:meth:`DoomLanguage.achieved` gives positive advice candidates: the train
instructions that describe the reached object (with two objects reached in
the composition env: train compositions whose parts describe the two reached
objects). :meth:`DoomLanguage.unachieved` gives negative candidates: train
instructions that describe a present object that was not reached and never
describe a reached one (with two reached: train compositions whose two parts
describe two different unreached objects and no reached one). With no object
reached there is no positive advice and the negative candidates describe any
present object. Teachers draw from these lists in the paper's two stages
(:meth:`DoomLanguage.advice_weights`): first the object (for "A and B", the
ordered pair of distinct objects) uniformly among those some candidate
describes, then uniformly an instruction about it. The desired set ``G_d`` is the train split (the missions an
agent is asked to perform); teachers speak only ``train`` instructions, so no
held-out instruction leaks into relabelled data.

``unachieved(info, seen_only=True)`` (the seen-only discouraging teacher,
not the paper's) keeps only the negative candidates that describe no object
outside ``info["seen"]`` (the objects on screen at some step of the
episode): the advice then never names an object the agent never had in
view. The two-stage draw needs no change: no such candidate describes an
object never seen, so that object is never drawn.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from langgoal_envs.env_registry import DOOM
from langgoal_envs.doom.objects import COLOURS, KINDS, OBJECT_INDEX, OBJECTS, SIZE_GAP, SIZES, DoomObject
from langgoal_envs.language.base import Language, SplitData, synonym_variants

PREFIX = "Go to the"
#: The 15 held-out zero-shot instructions of the original benchmark.
TEST_INSTRUCTIONS: tuple[str, ...] = tuple(
    f"{PREFIX} {p}"
    for p in (
        "green tall torch", "red short pillar", "smallest yellow object", "blue torch", "red short torch",
        "short blue object", "largest blue object", "short green torch", "blue keycard", "short red torch",
        "short green pillar", "tall green object", "green armor", "tall red pillar", "tall pillar",
    )
)

#: The paper's synonym table (appendix B.4). "skull", "key" and "card" appear
#: in the grammar only inside the compounds "skullkey" and "keycard", so their
#: synonyms replace that part of the compound, written as two words.
DOOM_SYNONYMS: dict[str, tuple[str, ...]] = {
    "Go to": ("Reach", "Approach", "Get to"),
    "largest": ("biggest",),
    "smallest": ("littlest",),
    "small": ("tiny",),
    "large": ("big", "huge"),
    "short": ("low", "little"),
    "tall": ("big", "towering"),
    "red": ("crimson",),
    "blue": ("indigo", "teal"),
    "green": ("olive", "lime"),
    "yellow": ("amber", "gold", "sunny"),
    "torch": ("lamp", "beacon", "lantern", "flaming object"),
    "pillar": ("column", "pedestal"),
    "skullkey": ("cranium key", "head key", "skull opener", "skull unlocker"),
    "keycard": ("opener card", "unlocker card", "key badge", "key pass"),
    "armor": ("shield",),
    "object": ("thing", "item"),
}
#: Distractors a composition must leave (a 5-object room holds two targets and three others).
COMPOSE_MIN_DISTRACTORS = 3


@dataclass(frozen=True)
class Phrase:
    """A singleton's meaning: the attributes it names (``None``: not named)."""

    kind: str | None = None
    colour: str | None = None
    size: str | None = None
    superlative: str | None = None  # "largest" / "smallest"

    def matches(self, obj: DoomObject) -> bool:
        """Whether ``obj`` has every attribute named (superlatives: the colour only)."""
        return (
            (self.kind is None or obj.kind == self.kind)
            and (self.colour is None or obj.colour == self.colour)
            and (self.size is None or obj.size == self.size)
        )

    def describes(self, i: int, objects: Sequence[DoomObject]) -> bool:
        """Whether the phrase describes ``objects[i]`` among the ``objects`` present."""
        obj = objects[i]
        if not self.matches(obj):
            return False
        if self.superlative is None:
            return True
        for j, other in enumerate(objects):
            if j == i or not self.matches(other):
                continue
            gap = obj.area - other.area if self.superlative == "largest" else other.area - obj.area
            if gap <= SIZE_GAP:
                return False
        return True

    @property
    def targets(self) -> frozenset[int]:
        """Classes that match the attributes (superlatives: the colour's classes)."""
        return frozenset(i for i, o in enumerate(OBJECTS) if self.matches(o))


def _singletons() -> list[tuple[str, Phrase]]:
    """(text, phrase) of the 70 singletons, in grammar order."""
    kinds_with_size = [k for k in KINDS if any(o.size for o in OBJECTS if o.kind == k)]
    cands: list[tuple[str, Phrase]] = []
    cands += [(k, Phrase(kind=k)) for k in KINDS]
    cands += [(f"{c} {k}", Phrase(kind=k, colour=c)) for k in KINDS for c in COLOURS]
    cands += [(f"{c} object", Phrase(colour=c)) for c in COLOURS]
    cands += [(f"{s} {k}", Phrase(kind=k, size=s)) for k in kinds_with_size + [None] for s in SIZES]
    for noun in kinds_with_size + [None]:
        for c in COLOURS:
            for s in SIZES:
                p = Phrase(kind=noun, colour=c, size=s)
                cands += [(f"{s} {c} {noun}", p), (f"{c} {s} {noun}", p)]
    for sup in ("largest", "smallest"):
        cands += [(f"{sup} object", Phrase(superlative=sup))]
        cands += [(f"{sup} {c} object", Phrase(colour=c, superlative=sup)) for c in COLOURS]
    out = []
    for text, phrase in cands:
        if phrase.targets:
            out.append((f"{PREFIX} {text.replace('None', 'object')}", phrase))
    return out


SINGLETONS: tuple[tuple[str, Phrase], ...] = tuple(_singletons())
PHRASES: dict[str, Phrase] = dict(SINGLETONS)
TRAIN_INSTRUCTIONS: tuple[str, ...] = tuple(t for t, _ in SINGLETONS if t not in TEST_INSTRUCTIONS)


def compositions(parts_a: Sequence[str], parts_b: Sequence[str]) -> list[str]:
    """Every valid ordered "A and B" with A from ``parts_a`` and B from ``parts_b`` (rule in the module doc)."""
    out = []
    for a in parts_a:
        for b in parts_b:
            pa, pb = PHRASES[a], PHRASES[b]
            if a == b or pa.superlative or pb.superlative or pa.targets & pb.targets:
                continue
            if len(OBJECTS) - len(pa.targets | pb.targets) < COMPOSE_MIN_DISTRACTORS:
                continue
            out.append(f"{a} and {b}")
    return out


def split_composition(instruction: str) -> tuple[str, str] | None:
    """``(A, B)`` of a canonical composition, ``None`` for a singleton."""
    a, sep, b = instruction.partition(f" and {PREFIX} ")
    return (a, f"{PREFIX} {b}") if sep else None


def build_splits(variant: str) -> dict[str, Any]:
    """The split file content of ``variant`` (``"single"`` or ``"compose"``), from the grammar.

    ``*-syn``: single: every variant of each instruction with exactly one word
    (or phrase of the synonym table) replaced; compose: one such variant per
    composition, drawn with a fixed seed (all of them would be ~20 per
    composition).
    """
    test_singletons = list(TEST_INSTRUCTIONS)
    if not DOOM.variant(variant).compositional:  # a ValueError naming the variants for any other value
        train, test = list(TRAIN_INSTRUCTIONS), test_singletons
        train_syn = [v for t in train for v in synonym_variants(t, DOOM_SYNONYMS)]
        test_syn = [v for t in test for v in synonym_variants(t, DOOM_SYNONYMS)]
        description = (
            "Doom singleton splits (the original gated-attention benchmark): train = the 55 seen instructions, "
            "test = its 15 held-out zero-shot instructions. *-syn: every instruction with exactly one word "
            "replaced by a synonym from the paper's table B.4 (DOOM_SYNONYMS)."
        )
    else:
        train = compositions(TRAIN_INSTRUCTIONS, TRAIN_INSTRUCTIONS)
        test = [c for c in compositions(TRAIN_INSTRUCTIONS + tuple(test_singletons), TRAIN_INSTRUCTIONS + tuple(test_singletons))
                if any(p in test_singletons for p in split_composition(c))]
        rng = np.random.default_rng(20190301)

        def one_variant(items: list[str]) -> list[str]:
            return [str(rng.choice(synonym_variants(t, DOOM_SYNONYMS))) for t in items]

        train_syn, test_syn = one_variant(train), one_variant(test)
        description = (
            "Doom 'A and B' compositions (appendix B.2): two singletons joined with 'and', no superlatives, "
            "disjoint target sets, at least 3 classes described by neither part; both orders. "
            f"train = both parts from the singleton train split ({len(train)}); test = at least one part from "
            f"the 15 held-out singletons ({len(test)}). *-syn: one variant per composition with exactly one "
            "word replaced by a synonym (table B.4), drawn with numpy seed 20190301."
        )
    return {
        "name": f"doom-{variant}",
        "version": 1,
        "description": description,
        "splits": {"train": train, "test": test, "train-syn": train_syn, "test-syn": test_syn},
    }


class DoomLanguage(Language):
    """Goal space, splits, satisfaction and teacher rules of the Doom rooms (``"single"`` or ``"compose"``).

    Goal space: single, the 70 singletons; compose, the 70 singletons (for
    singleton advice when fewer than two objects were reached, and for
    ``options={"mission": ...}``) plus every train and test composition.
    ``satisfied`` reads ``info["objects"]`` and ``info["reached"]``.
    """

    synonyms = DOOM_SYNONYMS
    info_keys = ("objects", "reached")

    def __init__(self, variant: str) -> None:
        facts = DOOM.variant(variant)  # a ValueError naming the variants for any other value
        self.variant = variant
        #: Missions join two singletons ("A and B"): advice on two reached objects is a composition.
        self.compositional = facts.compositional
        data = SplitData.load(f"doom-{variant}")
        singles = tuple(t for t, _ in SINGLETONS)
        if not self.compositional:
            self.goal_space = singles
            self._train_singles = tuple(data.splits["train"])
        else:
            self.goal_space = singles + tuple(data.splits["train"]) + tuple(data.splits["test"])
            self._train_singles = TRAIN_INSTRUCTIONS
        self.desired = frozenset(data.splits["train"])
        super().__init__(data)
        self._train_set = frozenset(data.splits["train"])
        self._parts = {g: split_composition(g) for g in self.goal_space}
        # Train compositions indexed by their parts, for the teachers.
        self._train_pairs = [(PHRASES[a], PHRASES[b], f"{a} and {b}") for a, b in
                             (split_composition(c) for c in data.splits["train"])] if self.compositional else []

    def held_out(self) -> set[str]:
        """The 15 zero-shot singletons and every test composition: teachers never speak them."""
        return set(TEST_INSTRUCTIONS) | set(self.split_data.splits["test"])

    # ------------------------------------------------------------ predicates
    @staticmethod
    def present(info: Mapping[str, Any]) -> tuple[DoomObject, ...]:
        """The ``DoomObject`` of every object in the room of ``info``."""
        return tuple(OBJECTS[OBJECT_INDEX[n]] for n in info["objects"])

    def satisfied(self, instruction: str, info: Mapping[str, Any]) -> bool:
        canonical = self.canonical(instruction)
        reached = info["reached"]
        if not reached:
            return False
        objects = self.present(info)
        parts = self._parts.get(canonical) or split_composition(canonical)
        if parts is None:
            phrase = PHRASES[canonical]
            return any(phrase.describes(r, objects) for r in reached)
        pa, pb = PHRASES[parts[0]], PHRASES[parts[1]]
        return any(
            pa.describes(r, objects) and pb.describes(s, objects)
            for r, s in itertools.permutations(reached, 2)
        )

    # --------------------------------------------------------------- teachers
    def achieved(self, info: Mapping[str, Any]) -> list[str]:
        """Positive advice candidates (appendix B.5): train instructions describing the reached object(s)."""
        self.check_info(info)
        reached = list(info["reached"])
        objects = self.present(info)
        if len(reached) >= 2 and self.compositional:
            return [
                text for pa, pb, text in self._train_pairs
                if any(pa.describes(r, objects) and pb.describes(s, objects) for r, s in itertools.permutations(reached, 2))
            ]
        return [t for t in self._train_singles if any(PHRASES[t].describes(r, objects) for r in reached)]

    def unachieved(self, info: Mapping[str, Any], seen_only: bool = False) -> list[str]:
        """Negative advice candidates (appendix B.5): describe unreached objects, never a reached one.

        ``seen_only``: and never an object outside ``info["seen"]`` (module doc).
        """
        self.check_info(info)
        reached = set(info["reached"])
        objects = self.present(info)
        free = [j for j in range(len(objects)) if j not in reached]
        banned = set(reached)  # objects no candidate may describe
        if seen_only:
            if "seen" not in info:
                raise ValueError(f"seen_only needs info['seen'] (the objects that were on screen, what the Doom envs' "
                                 f"step infos hold); this info has {sorted(info)}")
            seen = set(info["seen"])
            banned |= {j for j in free if j not in seen}
            free = [j for j in free if j in seen]

        def clean(phrase: Phrase) -> bool:
            return not any(phrase.describes(r, objects) for r in banned)

        if len(reached) >= 2 and self.compositional:
            return [
                text for pa, pb, text in self._train_pairs
                if clean(pa) and clean(pb)
                and any(pa.describes(j, objects) and pb.describes(k, objects) for j, k in itertools.permutations(free, 2))
            ]
        return [
            t for t in self._train_singles
            if clean(PHRASES[t]) and any(PHRASES[t].describes(j, objects) for j in free)
        ]

    def advice_weights(self, candidates: Sequence[str], info: Mapping[str, Any], achieved: bool) -> np.ndarray:
        """Appendix B.5's two-stage draw as probabilities over ``candidates``.

        Stage one picks the object the advice is about: a reached one for
        positive advice, an unreached one for negative advice (an ordered pair
        of distinct ones for "A and B" advice), uniformly among those that
        some candidate describes. Stage two picks uniformly among the
        candidates that describe it. So an object that few instructions
        describe is spoken of as often as one that many describe.
        """
        objects = self.present(info)
        reached = list(info["reached"])
        pool = reached if achieved else [j for j in range(len(objects)) if j not in set(reached)]
        m = 2 if self.compositional and len(reached) >= 2 else 1
        phrases = [[PHRASES[p] for p in self.parts(g)] for g in candidates]
        fits = []
        for chosen in itertools.permutations(pool, m):
            fit = [i for i, ps in enumerate(phrases)
                   if len(ps) == m and all(p.describes(o, objects) for p, o in zip(ps, chosen))]
            if fit:
                fits.append(fit)
        if not fits:
            raise ValueError(f"no candidate describes the {'reached' if achieved else 'unreached'} objects of {info!r}")
        weights = np.zeros(len(candidates))
        for fit in fits:
            weights[fit] += 1.0 / (len(fits) * len(fit))
        return weights

    def parts(self, instruction: str) -> tuple[str, ...]:
        """The singleton parts of an instruction (one for a singleton, two for "A and B")."""
        canonical = self.canonical(instruction)
        p = self._parts.get(canonical)
        return p if p is not None else (canonical,)


@cache
def doom_language(variant: str) -> DoomLanguage:
    """The shared (immutable) language object of a Doom variant."""
    return DoomLanguage(variant)


def write_split_files() -> None:
    """Regenerate ``data/splits/doom-*.json`` from the grammar (``python -m langgoal_envs.doom.language``)."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "data" / "splits"
    for variant in DOOM.variants:
        path = root / f"doom-{variant}.json"
        path.write_text(json.dumps(build_splits(variant), indent=1) + "\n", encoding="utf-8")
        print(f"wrote {path}")


if __name__ == "__main__":
    write_split_files()
