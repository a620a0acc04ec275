"""Build the room map at run time: a one-sector UDMF map and a DECORATE lump in a PWAD.

No map editor, node builder or download is involved: the engine's own node
builder accepts a map without nodes (``docs/vizdoom-engine.md``). The room is
a square ``[0, side] x [0, side]`` box with blocking walls and one player
start facing north (90 degrees), which is where ``summon`` placement starts.

Its look is the original benchmark's ``maps/room.wad`` (Chaplot et al. 2018):
walls ``GSTONE1``, floor ``FLAT1``, ceiling ``CEIL4_1`` at height 104, light
level 210 (all in the freedoom2.wad that ViZDoom ships).

The DECORATE lump defines :data:`PROPS`: for each pickup class (keycards,
skullkeys, armor) an actor with the same radius, height and spawn animation
(same sprites, same tics, same bright frames: rendered frames are identical,
tested) that is *not* an inventory item, so touching it does not remove it.
In the original a pickup vanishes when the player's box touches it, which
can happen without the agent's end-of-step position ever coming within the
reach distance: the target is then gone from view for the rest of the
episode (measured: ``python -m langgoal_envs.doom.fidelity``). A plain actor
cannot be told "not a pickup" by inheriting (``Inventory.BeginPlay`` sets the
``SPECIAL`` flag again), hence the copies. DECORATE needs the multi-line
syntax used below; a malformed lump crashes the engine process.
"""

from __future__ import annotations

import struct
from pathlib import Path

from langgoal_envs.doom.objects import PROP_PREFIX

MAP_NAME = "MAP01"
#: The original's room: walls, floor, ceiling, ceiling height and light level (its maps/room.wad).
WALL_TEXTURE = "GSTONE1"
FLOOR_TEXTURE = "FLAT1"
CEILING_TEXTURE = "CEIL4_1"
CEILING_HEIGHT = 104
LIGHT_LEVEL = 210

#: Pickup class -> (sprite, tics of frame A, tics of frame B, which is bright): the spawn
#: animation of each in the engine's own actor definitions.
PROPS: dict[str, tuple[str, int, int]] = {
    "RedCard": ("RKEY", 10, 10),
    "BlueCard": ("BKEY", 10, 10),
    "YellowCard": ("YKEY", 10, 10),
    "RedSkull": ("RSKU", 10, 10),
    "BlueSkull": ("BSKU", 10, 10),
    "YellowSkull": ("YSKU", 10, 10),
    "GreenArmor": ("ARM1", 6, 7),
    "BlueArmor": ("ARM2", 6, 6),
}
#: Radius and height of every pickup above (map units).
PROP_RADIUS, PROP_HEIGHT = 20, 16


def room_textmap(side: int) -> str:
    """UDMF TEXTMAP of a square room of ``side`` map units with the player start in its centre."""
    if not isinstance(side, int) or not 128 <= side <= 4096:
        raise ValueError(f"side={side!r}; a room side must be an int from 128 to 4096 map units")
    # Clockwise from above, so each wall's front side faces into the room.
    corners = [(0, 0), (0, side), (side, side), (side, 0)]
    parts = ['namespace = "zdoom";']
    parts += [f"vertex {{ x = {x}.0; y = {y}.0; }}" for x, y in corners]
    for i in range(4):
        parts.append(f"linedef {{ v1 = {i}; v2 = {(i + 1) % 4}; sidefront = {i}; blocking = true; }}")
    parts += [f'sidedef {{ sector = 0; texturemiddle = "{WALL_TEXTURE}"; }}' for _ in range(4)]
    parts.append(
        f'sector {{ heightfloor = 0; heightceiling = {CEILING_HEIGHT}; texturefloor = "{FLOOR_TEXTURE}"; '
        f'textureceiling = "{CEILING_TEXTURE}"; lightlevel = {LIGHT_LEVEL}; }}'
    )
    skills = " ".join(f"skill{i} = true;" for i in range(1, 6))
    parts.append(f"thing {{ x = {side / 2}; y = {side / 2}; angle = 90; type = 1; {skills} single = true; }}")
    return "\n".join(parts) + "\n"


def props_decorate() -> str:
    """DECORATE source of the non-vanishing copies of the pickups (:data:`PROPS`)."""
    actors = []
    for name, (sprite, tics_a, tics_b) in PROPS.items():
        actors.append(
            f"actor {PROP_PREFIX}{name}\n{{\n  Radius {PROP_RADIUS}\n  Height {PROP_HEIGHT}\n  States\n  {{\n"
            f"  Spawn:\n    {sprite} A {tics_a}\n    {sprite} B {tics_b} Bright\n    Loop\n  }}\n}}"
        )
    return "\n".join(actors) + "\n"


def pwad(lumps: list[tuple[str, bytes]]) -> bytes:
    """A PWAD file holding ``lumps`` (name, data) in order."""
    header_size = 12
    body = b"".join(data for _, data in lumps)
    directory = []
    offset = header_size
    for name, data in lumps:
        if not 1 <= len(name) <= 8 or not name.isascii():
            raise ValueError(f"lump name {name!r} must be 1-8 ASCII characters")
        directory.append(struct.pack("<ii8s", offset, len(data), name.encode("ascii")))
        offset += len(data)
    return struct.pack("<4sii", b"PWAD", len(lumps), header_size + len(body)) + body + b"".join(directory)


def write_room_wad(path: str | Path, side: int) -> Path:
    """Write the room PWAD (``DECORATE``, ``MAP01``, ``TEXTMAP``, ``ENDMAP``) to ``path`` and return it."""
    path = Path(path)
    data = pwad([("DECORATE", props_decorate().encode("ascii")), (MAP_NAME, b""),
                 ("TEXTMAP", room_textmap(side).encode("ascii")), ("ENDMAP", b"")])
    path.write_bytes(data)
    return path
