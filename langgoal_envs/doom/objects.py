"""The 18 Doom object classes of the language rooms and the attributes the grammar reads.

Each class is a real Freedoom actor (spawned with the ``summon`` console
command) with the attributes it visibly shows:

* ``kind``: torch, pillar, keycard, skullkey, armor;
* ``colour``: red, green, blue or yellow. Freedoom draws ``BlueArmor`` red, so
  it counts as *red* armor (as in the original gated-attention benchmark);
* ``size``: ``"tall"``/``"short"`` for torches and pillars, ``None`` for keys
  and armor. "Tall torch" means the torches whose class name lacks "Short";
* ``area``: apparent size, the sprite's pixel area (measured, see
  ``notes/vizdoom-engine.md``; the same numbers as the original's
  ``object_sizes.txt``). "largest"/"smallest" compare these;
* ``radius`` (map units) and ``solid``: torches and pillars block the player,
  keys and armor are pickups that vanish when touched.
"""

from __future__ import annotations

from dataclasses import dataclass

KINDS: tuple[str, ...] = ("torch", "pillar", "keycard", "skullkey", "armor")
COLOURS: tuple[str, ...] = ("red", "green", "blue", "yellow")
SIZES: tuple[str, ...] = ("short", "tall")

#: Two objects differ "clearly" in size when their areas differ by more than
#: this (pixels); the original benchmark's SIZE_THRESHOLD.
SIZE_GAP = 100
#: The player's collision half-width (map units).
PLAYER_RADIUS = 16


@dataclass(frozen=True)
class DoomObject:
    """One object class: engine class name and the attributes the grammar reads."""

    name: str
    kind: str
    colour: str
    size: str | None
    area: int
    radius: int
    solid: bool


def _obj(name: str, kind: str, colour: str, size: str | None, area: int) -> DoomObject:
    solid = kind in ("torch", "pillar")
    return DoomObject(name, kind, colour, size, area, 16 if solid else 20, solid)


#: All classes, in a fixed order (their index is the object id used in infos).
OBJECTS: tuple[DoomObject, ...] = (
    _obj("RedTorch", "torch", "red", "tall", 2487),
    _obj("GreenTorch", "torch", "green", "tall", 1963),
    _obj("BlueTorch", "torch", "blue", "tall", 2409),
    _obj("ShortRedTorch", "torch", "red", "short", 828),
    _obj("ShortGreenTorch", "torch", "green", "short", 813),
    _obj("ShortBlueTorch", "torch", "blue", "short", 805),
    _obj("TallRedColumn", "pillar", "red", "tall", 2667),
    _obj("TallGreenColumn", "pillar", "green", "tall", 2632),
    _obj("ShortRedColumn", "pillar", "red", "short", 2052),
    _obj("ShortGreenColumn", "pillar", "green", "short", 1911),
    _obj("RedCard", "keycard", "red", None, 315),
    _obj("BlueCard", "keycard", "blue", None, 333),
    _obj("YellowCard", "keycard", "yellow", None, 315),
    _obj("RedSkull", "skullkey", "red", None, 236),
    _obj("BlueSkull", "skullkey", "blue", None, 236),
    _obj("YellowSkull", "skullkey", "yellow", None, 236),
    _obj("GreenArmor", "armor", "green", None, 616),
    _obj("BlueArmor", "armor", "red", None, 851),  # Freedoom draws it red
)
OBJECT_NAMES: tuple[str, ...] = tuple(o.name for o in OBJECTS)
OBJECT_INDEX: dict[str, int] = {o.name: i for i, o in enumerate(OBJECTS)}


def reach_distance(obj: DoomObject) -> float:
    """Chebyshev distance (player centre to object centre) at which an object counts as reached.

    Doom collides axis-aligned squares, so a solid object stops the player at
    ``16 + radius`` along the square's edge (up to 1.41x that diagonally in
    Euclidean terms); a pickup is touched at the same distance. The 8-unit
    slack makes a solid object reached when the player is pushing against it.
    """
    return PLAYER_RADIUS + obj.radius + 8
