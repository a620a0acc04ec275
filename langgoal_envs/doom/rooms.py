"""Which objects a room holds and where they stand (appendix B.1 and the original benchmark).

Objects: exactly one valid target per part of the mission (one for a
singleton, two for "A and B"), the others distractors that no part
describes. Targets and distractors are drawn uniformly; for "largest" and
"smallest" the distractors are drawn among the classes that keep the target
clearly the largest/smallest of its colour (area gap above ``SIZE_GAP``), so
no distractor is described either. Classes are distinct within a room (the
original can draw a class twice for a coloured superlative; see the README's
fidelity table). The classes a superlative may target are the original's
training file's (:data:`SUPERLATIVE_TARGETS`).

Placement, in a square room ``[0, side]^2`` (map units; the original's room
is ``[0, 384] x [320, 704]``, the same room shifted by 320 in y):

* ``easy``: the agent at ``(side/3, side/2)`` facing east (0 degrees); the
  objects in a row across the room at ``x = 2 side/3``, 64 units apart, in
  random order;
* ``medium``: the same agent and rows, each object's ``x`` drawn uniformly
  from the integers ``side/2 .. side - 33`` (the original's
  ``randint(192, 352)``, whose upper end is excluded);
* ``hard``: agent and objects from a Poisson-disc sampler
  (:func:`poisson_disc`, the original's algorithm and parameters, with its
  minimum distance :data:`MIN_DISTANCE` kept for every pair) at least
  :data:`MARGIN` from the walls; the agent faces one of 0, 90, 180 or 270
  degrees (the original's ``randint(4)``), so objects need not be in view.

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
#: Attempts per active point of the Poisson-disc sampler: the original passes its number of points.
#: Whole retries (from the same first point) before giving up: the original's 100.
POISSON_RETRIES = 100
#: Classes "largest object" / "smallest object" may target: the original's data/instructions_train.json.
#: Coloured superlatives may target every class of their colour, as there.
SUPERLATIVE_TARGETS: dict[str, frozenset[str]] = {
    "largest": frozenset({
        "ShortBlueTorch", "ShortGreenTorch", "GreenTorch", "RedTorch", "ShortRedTorch", "ShortGreenColumn",
        "BlueArmor", "TallGreenColumn", "ShortRedColumn", "GreenArmor", "TallRedColumn",
    }),
    "smallest": frozenset({
        "RedSkull", "YellowSkull", "ShortBlueTorch", "ShortGreenTorch", "YellowCard", "ShortRedTorch", "RedCard",
        "BlueCard", "BlueArmor", "GreenArmor", "BlueSkull",
    }),
}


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
    """Classes that can be the target of a superlative in a room of ``n_objects``.

    The original training file's classes (:data:`SUPERLATIVE_TARGETS` for a
    superlative without a colour, every class of the colour otherwise) that
    leave enough distinct distractors.
    """
    allowed = phrase.targets if phrase.colour is not None else {
        c for c, o in enumerate(OBJECTS) if o.name in SUPERLATIVE_TARGETS[phrase.superlative]}
    return sorted(t for t in allowed if len(_valid_distractors(phrase, t)) >= n_objects - 1)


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
            xs = [int(v) for v in rng.integers(side // 2, side - MARGIN, size=n_objects)]
        return list(zip(xs, ys)), agent
    if mode != "hard":
        raise ValueError(f"mode={mode!r}; choose one of {MODES}")
    points = poisson_disc(rng, MIN_DISTANCE, side - 2 * MARGIN, n_objects + 1)
    (ax, ay), objects = points[0], [(x + MARGIN, y + MARGIN) for x, y in points[1:]]
    angle = 90.0 * int(rng.integers(4))
    return objects, (float(ax + MARGIN), float(ay + MARGIN), angle)


def poisson_disc(rng: np.random.Generator, r: float, length: int, n: int) -> list[tuple[int, int]]:
    """``n`` integer points in ``(0, length)^2``, every two at least ``r`` apart, in the order generated.

    Bridson's Poisson-disc sampling with the original benchmark's choices
    (its ``utils/points.py``): the first point is uniform in the square; a
    new point is tried around a random active point, offset uniformly in
    ``[-2r, 2r]`` along each axis, at most ``n`` times before that point is
    retired; a try that ends with fewer than ``n`` points starts again from
    the same first point, up to :data:`POISSON_RETRIES` times. The original
    compares a new point only with the points in nearby grid cells and so
    sometimes keeps two points closer than ``r`` (2.9% of its hard layouts);
    here every pair is checked. Points are truncated to integers (the map
    positions) before the check. The first point is the agent's: objects
    grow outwards from it, which is why agent-object distances are shorter
    than with points drawn independently.
    """
    seed = (int(rng.uniform(0, length)), int(rng.uniform(0, length)))
    for _ in range(POISSON_RETRIES):
        points, active = [seed], [0]
        while len(points) < n and active:
            k = int(rng.integers(len(active)))
            px, py = points[active[k]]
            for _ in range(n):
                dx, dy = rng.uniform(-2 * r, 2 * r, size=2)
                q = (int(px + dx), int(py + dy))
                if 0 < px + dx < length and 0 < py + dy < length and all(
                        (q[0] - a) ** 2 + (q[1] - b) ** 2 >= r * r for a, b in points):
                    points.append(q)
                    active.append(len(points) - 1)
                    break
            else:
                active.pop(k)
        if len(points) == n:
            return points
    raise ValueError(f"cannot fit {n} points {r} apart in a {length}-unit square ({POISSON_RETRIES} tries)")


def sample_room(rng: np.random.Generator, parts: tuple[str, ...], mode: str, n_objects: int, side: int) -> Room:
    """A room for a mission made of the singleton ``parts``."""
    classes, where = choose_objects(rng, parts, n_objects)
    positions, agent = place(rng, mode, n_objects, side)
    return Room(tuple(classes), tuple(positions), agent, tuple(where))
