"""Which objects a room holds and where they stand (appendix B.1 and the original benchmark).

Objects: exactly one valid target per part of the mission (one for a
singleton, two for "A and B"), the others distractors that no part
describes. Targets and distractors are drawn uniformly; for "largest" and
"smallest" the distractors are drawn among the classes that keep the target
clearly the largest/smallest of its colour (area gap above ``SIZE_GAP``), so
no distractor is described either. Classes are distinct within a room.

Placement, in a square room ``[0, side]^2`` (map units):

* ``easy``: the agent at ``(side/3, side/2)`` facing east (0 degrees); the
  objects in a row across the room at ``x = 2 side/3``, 64 units apart, in
  random order;
* ``medium``: the same agent and rows, each object's ``x`` drawn uniformly in
  ``[side/2, side - 32]``;
* ``hard``: agent and objects at random integer positions at least
  :data:`MARGIN` from the walls and :data:`MIN_DISTANCE` apart; the agent faces
  a uniform random direction, so objects need not be in view.

All randomness comes from the ``numpy`` generator passed in (the env's
``np_random``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from langgoal_envs.doom.language import PHRASES, Phrase
from langgoal_envs.doom.objects import OBJECTS, SIZE_GAP

MODES: tuple[str, ...] = ("easy", "medium", "hard")
#: Object centres stay this far from the walls (the original's MARGIN).
MARGIN = 32
#: Least distance between any two of agent and objects in hard mode (the original's threshold).
MIN_DISTANCE = 90
ROW_SPACING = 64


@dataclass(frozen=True)
class Room:
    """One episode's layout: object classes and positions, the agent's pose, which objects are targets."""

    objects: tuple[int, ...]  # class index per object
    positions: tuple[tuple[int, int], ...]
    agent: tuple[float, float, float]  # x, y, angle in degrees
    targets: tuple[int, ...]  # index into objects of the target of each mission part

    @property
    def names(self) -> tuple[str, ...]:
        """Class names of the objects, in room order."""
        return tuple(OBJECTS[c].name for c in self.objects)


def _valid_distractors(phrase: Phrase, target: int) -> list[int]:
    """Classes that may stand beside ``target`` without the phrase describing them or losing the target."""
    t = OBJECTS[target]
    out = []
    for c, obj in enumerate(OBJECTS):
        if c == target:
            continue
        if phrase.superlative is None:
            ok = not phrase.matches(obj)
        elif not phrase.matches(obj):
            ok = True  # another colour: any size
        else:
            gap = t.area - obj.area if phrase.superlative == "largest" else obj.area - t.area
            ok = gap > SIZE_GAP
        if ok:
            out.append(c)
    return out


def superlative_targets(phrase: Phrase, n_objects: int) -> list[int]:
    """Classes that can be the target of a superlative in a room of ``n_objects``."""
    return sorted(t for t in phrase.targets if len(_valid_distractors(phrase, t)) >= n_objects - 1)


def choose_objects(rng: np.random.Generator, parts: tuple[str, ...], n_objects: int) -> tuple[list[int], list[int]]:
    """(classes, target positions in that list) for a mission made of the singleton ``parts``."""
    phrases = [PHRASES[p] for p in parts]
    if len(phrases) == 1 and phrases[0].superlative is not None:
        phrase = phrases[0]
        candidates = superlative_targets(phrase, n_objects)
        if not candidates:
            raise ValueError(f"{parts[0]!r} has no target that a room of {n_objects} objects can make unambiguous")
        target = int(rng.choice(candidates))
        pool = _valid_distractors(phrase, target)
        targets = [target]
    else:
        if any(p.superlative for p in phrases) and len(phrases) > 1:
            raise ValueError(f"compositions may not use superlatives: {' and '.join(parts)!r}")
        targets = []
        for phrase in phrases:
            options = sorted(phrase.targets - set(targets))
            targets.append(int(rng.choice(options)))
        described = set().union(*(p.targets for p in phrases))
        pool = [c for c in range(len(OBJECTS)) if c not in described]
    n_distractors = n_objects - len(targets)
    if len(pool) < n_distractors:
        raise ValueError(f"{' and '.join(parts)!r} leaves {len(pool)} distractor classes; a room needs {n_distractors}")
    distractors = [int(c) for c in rng.choice(pool, size=n_distractors, replace=False)]
    classes = targets + distractors
    order = rng.permutation(len(classes))
    shuffled = [classes[i] for i in order]
    where = [int(np.flatnonzero(order == k)[0]) for k in range(len(targets))]
    return shuffled, where


def place(rng: np.random.Generator, mode: str, n_objects: int, side: int) -> tuple[list[tuple[int, int]], tuple[float, float, float]]:
    """Object positions and the agent's pose for ``mode``."""
    if mode in ("easy", "medium"):
        agent = (float(side // 3), float(side // 2), 0.0)
        spacing = min(ROW_SPACING, (side - 2 * MARGIN) // max(n_objects - 1, 1))
        ys = [side // 2 + int(round(spacing * (i - (n_objects - 1) / 2))) for i in range(n_objects)]
        if mode == "easy":
            xs = [2 * side // 3] * n_objects
        else:
            xs = [int(v) for v in rng.integers(side // 2, side - MARGIN + 1, size=n_objects)]
        return list(zip(xs, ys)), agent
    if mode != "hard":
        raise ValueError(f"mode={mode!r}; choose one of {MODES}")
    points: list[tuple[int, int]] = []
    for _ in range(10_000):
        p = tuple(int(v) for v in rng.integers(MARGIN, side - MARGIN + 1, size=2))
        if all((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 >= MIN_DISTANCE**2 for q in points):
            points.append(p)
            if len(points) == n_objects + 1:
                angle = float(rng.uniform(0.0, 360.0))
                return points[1:], (float(points[0][0]), float(points[0][1]), angle)
    raise ValueError(f"cannot fit {n_objects} objects {MIN_DISTANCE} apart in a {side}-unit room")


def sample_room(rng: np.random.Generator, parts: tuple[str, ...], mode: str, n_objects: int, side: int) -> Room:
    """A room for a mission made of the singleton ``parts``."""
    classes, where = choose_objects(rng, parts, n_objects)
    positions, agent = place(rng, mode, n_objects, side)
    return Room(tuple(classes), tuple(positions), agent, tuple(where))
