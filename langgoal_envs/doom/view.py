"""Which objects the agent has in view: its field of view against the objects' positions.

Doom draws a sprite as an upright billboard facing the viewer: its centre
lands at screen column ``c - f * lateral / depth`` and it spans
``f * half_width / depth`` columns either side, where ``depth`` and
``lateral`` are the object's offsets along and across the view direction
and ``f`` is the focal length in pixels. Every Doom room renders a 16:9
screen mode (:mod:`langgoal_envs.doom.screen`), whose horizontal field of
view is Doom's 90 degrees for 4:3 widened to 16:9: ``tan(half) = 4/3``
(106.3 degrees in all; ``f`` = 150 pixels at 400x225). So an object shows
on screen when it is in front (``depth > 0``) and
``|lateral| - half_width < 4/3 * depth``.

Nothing else can hide an object in these rooms: a room is one convex box
with no inner walls, every object stands inside it, and the view's vertical
extent shows the top of any object that is not already reached. Objects can
hide one another, which this test ignores; measured against the engine's
labels buffer (which marks each pixel an object shows) over 200 random-play
Doom-Hard episodes (24,365 step-object pairs, ``half_width`` from
:mod:`langgoal_envs.doom.objects`): the two agree on 99.77% of pairs, the
geometry never misses an object the labels show (0 pairs) and calls 0.23%
in view that the labels do not (another object in front, or under a pixel
at the screen's edge); the sets of objects seen over an episode are equal
in 99% of episodes. The labels buffer would cost every step 60% more CPU
(engine and Python together, 400x225, 5 tics: 1.03 -> 1.64 ms, measured),
this test about 2 microseconds (5 objects), so the envs use the test.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

#: ``tan`` of half the horizontal field of view of a 16:9 screen mode (90 degrees at 4:3, widened).
TAN_HALF_FOV = 4.0 / 3.0


def in_view(pose: Sequence[float], objects: Sequence[tuple[float, float, float]]) -> list[int]:
    """Indices of ``objects`` (x, y, half-width) that the agent at ``pose`` (x, y, angle in degrees) has on screen."""
    x, y, angle = float(pose[0]), float(pose[1]), math.radians(float(pose[2]))
    c, s = math.cos(angle), math.sin(angle)
    out = []
    for i, (ox, oy, half_width) in enumerate(objects):
        dx, dy = ox - x, oy - y
        depth = dx * c + dy * s
        if depth > 0.0 and abs(dy * c - dx * s) - half_width < TAN_HALF_FOV * depth:
            out.append(i)
    return out
