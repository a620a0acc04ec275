"""RGB drawing of KrazyGrid layouts from tile sprites (numpy only)."""

from __future__ import annotations

from functools import cache

import numpy as np

from langgoal_envs.kgw.rules import GOAL, LAVA, SIZE

RGB = {"red": (220, 50, 47), "blue": (38, 110, 220), "green": (50, 170, 70)}
_FLOOR = np.array((225, 225, 225), dtype=np.uint8)
_GRID_LINE = np.array((170, 170, 170), dtype=np.uint8)
#: Largest tile side in pixels: a 2304-pixel square frame (16 MB), larger than screens; a frame
#: grows with the square of the tile, so an unbounded one (20,000: 97 GB) only exhausts memory.
MAX_TILE_SIZE = 256


@cache
def sprites(tile: int) -> tuple[np.ndarray, np.ndarray]:
    """(tiles[9, T, T, 3] indexed by tile kind = function * 3 + colour, agent mask[T, T])."""
    yy, xx = np.mgrid[0:tile, 0:tile]
    centre = (tile - 1) / 2
    out = np.empty((9, tile, tile, 3), dtype=np.uint8)
    for function in range(3):
        for c, name in enumerate(RGB):
            s = np.empty((tile, tile, 3), dtype=np.uint8)
            s[:] = _FLOOR
            col = np.array(RGB[name], dtype=np.uint8)
            if function == GOAL:
                # a filled diamond: goals read as "targets"
                s[np.abs(yy - centre) + np.abs(xx - centre) <= tile * 0.45] = col
            elif function == LAVA:
                # the whole tile in the colour with dark diagonal stripes: lava reads as "danger"
                s[:] = col
                s[((yy + xx) // max(tile // 6, 1)) % 2 == 0] = (col * 0.45).astype(np.uint8)
            s[0, :] = _GRID_LINE
            s[:, 0] = _GRID_LINE
            out[function * 3 + c] = s
    agent = (yy - centre) ** 2 + (xx - centre) ** 2 <= (tile * 0.3) ** 2
    return out, agent


def draw(kinds: np.ndarray, agent_cell: int, tile: int) -> np.ndarray:
    """Frame ``(9*tile, 9*tile, 3)`` uint8 of one layout (tile kinds, see :mod:`rules`) with the agent as a black disc."""
    tiles, agent = sprites(tile)
    frame = tiles[np.asarray(kinds).reshape(SIZE, SIZE)].transpose(0, 2, 1, 3, 4).reshape(SIZE * tile, SIZE * tile, 3)
    r, c = divmod(int(agent_cell), SIZE)
    cell = frame[r * tile : (r + 1) * tile, c * tile : (c + 1) * tile]
    cell[agent] = 0
    return frame
