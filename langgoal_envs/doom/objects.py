"""The 18 Doom object classes of the language rooms and the attributes the grammar reads.

Each class is a real Freedoom actor (spawned with the ``summon`` console
command) with the attributes it visibly shows:

* ``kind``: torch, pillar, keycard, skullkey, armor;
* ``colour``: red, green, blue or yellow. Freedoom draws ``BlueArmor`` red, so
  it counts as *red* armor (as in the original gated-attention benchmark);
* ``size``: ``"tall"``/``"short"`` for torches and pillars, ``None`` for keys
  and armor. "Tall torch" means the torches whose class name lacks "Short";
* ``area``: apparent size, the sprite's pixel area (measured, see
  ``docs/vizdoom-engine.md``; the same numbers as the original's
  ``data/object_sizes.txt``). "largest"/"smallest" compare these;
* ``radius`` (map units) and ``solid``: torches and pillars block the player
  (Doom collides axis-aligned squares: the player, half-side 16, stops at
  ``16 + radius`` from the centre along an axis); keys and armor are walked
  through. In Doom they are pickups that vanish when touched; the rooms
  spawn identical-looking copies that stay (``engine_name``, see
  :mod:`langgoal_envs.doom.wad`).
* ``half_width`` (map units): half the width of the drawn sprite, the
  lateral extent :mod:`langgoal_envs.doom.view` tests against the field of
  view (measured from the engine's labels buffer: a sprite's box 200 units
  straight ahead at 400x225, half its pixel width times 200 / 150, 150
  pixels being the focal length of a 400-pixel-wide 16:9 view).

An object is *reached* when the agent's position at the end of a step is
within :data:`REACH_DISTANCE` map units (Euclidean) of its centre: the
original benchmark's rule (its ``REWARD_THRESHOLD_DISTANCE``).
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
#: An object is reached when the agent ends a step within this Euclidean distance of it (the original's 40).
REACH_DISTANCE = 40.0
#: Engine class names of the non-vanishing pickup copies start with this (``wad.PROP_PREFIX``).
PROP_PREFIX = "LangGoal"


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
    half_width: float

    @property
    def engine_name(self) -> str:
        """The class the engine spawns: the Doom class itself, or for a pickup its non-vanishing copy."""
        return self.name if self.solid else PROP_PREFIX + self.name


def _obj(name: str, kind: str, colour: str, size: str | None, area: int, half_width: float) -> DoomObject:
    solid = kind in ("torch", "pillar")
    return DoomObject(name, kind, colour, size, area, 16 if solid else 20, solid, half_width)


#: All classes, in a fixed order (their index is the object id used in infos).
OBJECTS: tuple[DoomObject, ...] = (
    _obj("RedTorch", "torch", "red", "tall", 2487, 10.7),
    _obj("GreenTorch", "torch", "green", "tall", 1963, 10.7),
    _obj("BlueTorch", "torch", "blue", "tall", 2409, 12.0),
    _obj("ShortRedTorch", "torch", "red", "short", 828, 10.7),
    _obj("ShortGreenTorch", "torch", "green", "short", 813, 9.3),
    _obj("ShortBlueTorch", "torch", "blue", "short", 805, 12.0),
    _obj("TallRedColumn", "pillar", "red", "tall", 2667, 19.3),
    _obj("TallGreenColumn", "pillar", "green", "tall", 2632, 17.3),
    _obj("ShortRedColumn", "pillar", "red", "short", 2052, 19.3),
    _obj("ShortGreenColumn", "pillar", "green", "short", 1911, 17.3),
    _obj("RedCard", "keycard", "red", None, 315, 6.7),
    _obj("BlueCard", "keycard", "blue", None, 333, 7.3),
    _obj("YellowCard", "keycard", "yellow", None, 315, 6.7),
    _obj("RedSkull", "skullkey", "red", None, 236, 6.7),
    _obj("BlueSkull", "skullkey", "blue", None, 236, 6.7),
    _obj("YellowSkull", "skullkey", "yellow", None, 236, 6.7),
    _obj("GreenArmor", "armor", "green", None, 616, 18.7),
    _obj("BlueArmor", "armor", "red", None, 851, 18.7),  # Freedoom draws it red
)
OBJECT_NAMES: tuple[str, ...] = tuple(o.name for o in OBJECTS)
OBJECT_INDEX: dict[str, int] = {o.name: i for i, o in enumerate(OBJECTS)}

