"""Build the room map at run time: a one-sector UDMF map in a three-lump PWAD.

No map editor, node builder or download is involved: the engine's own node
builder accepts a map without nodes (``notes/vizdoom-engine.md``). The room is
a square ``[0, side] x [0, side]`` box with blocking walls and one player
start facing north (90 degrees), which is where ``summon`` placement starts.
"""

from __future__ import annotations

import struct
from pathlib import Path

MAP_NAME = "MAP01"
WALL_TEXTURE = "STARTAN2"
FLOOR_TEXTURE = "FLOOR0_1"
CEILING_TEXTURE = "CEIL5_1"
CEILING_HEIGHT = 128
LIGHT_LEVEL = 192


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
    """Write the room PWAD (``MAP01``, ``TEXTMAP``, ``ENDMAP``) to ``path`` and return it."""
    path = Path(path)
    data = pwad([(MAP_NAME, b""), ("TEXTMAP", room_textmap(side).encode("ascii")), ("ENDMAP", b"")])
    path.write_bytes(data)
    return path
