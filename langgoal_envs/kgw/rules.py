"""KrazyGrid World rules as lookup tables, shared by the single and the batched env.

Both envs step through the same tables (moves, tile events, termination) and
draw layouts from the same counter-based sampler, so the same seed gives the
same trajectory in either (tested). Keeping every rule in a table makes the
batched env a handful of numpy gathers per step.

Achievement code (7 bits, what a step's ``info["achieved_mask"]`` and
``info["ended"]`` encode): bits 0-2 red/blue/green goal reached, bits 3-5
red/blue/green lava reached, bit 6 the episode has ended at this step.
"""

from __future__ import annotations

import numpy as np

from langgoal_envs.env_registry import KGW

SIZE = 9
N_CELLS = SIZE * SIZE
COLOURS: tuple[str, ...] = ("red", "blue", "green")
FUNCTIONS: tuple[str, ...] = ("normal", "goal", "lava")
NORMAL, GOAL, LAVA = 0, 1, 2
N_GOALS = 3

# Observation channels: one-hot function ++ one-hot colour ++ agent plane.
CHANNELS: tuple[str, ...] = FUNCTIONS + COLOURS + ("agent",)
AGENT_CHANNEL = len(CHANNELS) - 1

ACTIONS: tuple[str, ...] = ("up", "down", "left", "right", "flag")
UP, DOWN, LEFT, RIGHT, FLAG = range(5)
_DELTAS = {UP: (-1, 0), DOWN: (1, 0), LEFT: (0, -1), RIGHT: (0, 1), FLAG: (0, 0)}

GOAL_BITS = 0b000111
LAVA_BITS = 0b111000
ENDED_BIT = 1 << 6
N_CODES = 1 << 7

#: History vector order (compose observation ``"history"``).
EVENT_NAMES: tuple[str, ...] = tuple(f"{c} goal" for c in COLOURS) + tuple(f"{c} lava" for c in COLOURS)


def _next_position_table() -> np.ndarray:
    """NEXT[cell, action] -> cell after the move; bumping into the border stays put."""
    table = np.zeros((N_CELLS, len(ACTIONS)), dtype=np.int64)
    for cell in range(N_CELLS):
        r, c = divmod(cell, SIZE)
        for a, (dr, dc) in _DELTAS.items():
            nr, nc = min(max(r + dr, 0), SIZE - 1), min(max(c + dc, 0), SIZE - 1)
            table[cell, a] = nr * SIZE + nc
    return table


NEXT = _next_position_table()
#: NEXT flattened: the cell after ``action`` from ``cell`` is ``NEXT_FLAT[cell * N_ACTIONS_ALL + action]``.
N_ACTIONS_ALL = len(ACTIONS)
NEXT_FLAT = NEXT.reshape(-1).copy()

# A tile's kind is one number, ``function * 3 + colour`` (0..8); normal tiles
# always have colour 0, so kinds 1 and 2 never occur.
N_KINDS = len(FUNCTIONS) * len(COLOURS)
#: EVENT[kind] -> achievement bit set by entering a tile of that kind.
EVENT = np.array([0, 0, 0, 1, 2, 4, 8, 16, 32], dtype=np.uint8)
#: KIND_PLANES[kind] -> the tile's observation channels (agent plane 0).
KIND_PLANES = np.zeros((N_KINDS, len(CHANNELS)), dtype=np.uint8)
for _kind in range(N_KINDS):
    _function, _colour = divmod(_kind, len(COLOURS))
    KIND_PLANES[_kind, _function] = 1
    if _function != NORMAL:
        KIND_PLANES[_kind, len(FUNCTIONS) + _colour] = 1
_GOALS_REACHED = np.array([bin(m & GOAL_BITS).count("1") for m in range(N_CODES)])
#: Termination by what has been reached, per variant (the flag is handled by the envs): any lava, or as many
#: different goals as the variant's ``ends_after`` (single: any goal, compose: two different goals).
TERMINATES = {
    name: np.array([(m & LAVA_BITS) != 0 or _GOALS_REACHED[m] >= v.ends_after for m in range(N_CODES)])
    for name, v in KGW.variants.items()
}
#: Step limits from appendix A, and actions, per variant (:data:`langgoal_envs.env_registry.KGW` holds them).
MAX_STEPS = {name: v.max_steps for name, v in KGW.variants.items()}
N_ACTIONS = {name: v.n_actions for name, v in KGW.variants.items()}
#: HISTORY[code] -> the compose observation's history vector (reached events, :data:`EVENT_NAMES` order).
HISTORY = np.array([[m >> i & 1 for i in range(len(EVENT_NAMES))] for m in range(N_CODES)], dtype=np.int8)

# The 6 permutations of the three colours, indexed by a random draw.
_PERMS3 = np.array([[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]], dtype=np.uint8)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_CELLS = np.arange(N_CELLS, dtype=np.uint8)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser on a uint64 array (wrap-around arithmetic is intended)."""
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


def draw_keys(rng: np.random.Generator, n: int = 1) -> np.ndarray:
    """Layout-stream keys drawn from an env's ``np_random`` (the only source of randomness)."""
    return rng.integers(0, np.iinfo(np.int64).max, size=n, dtype=np.int64).astype(np.uint64)


def sample_layouts(
    keys: np.ndarray, episodes: np.ndarray, n_lava: int, n_missions: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Layouts for episode number ``episodes[i]`` of the stream ``keys[i]``.

    Counter-based, so any batch of envs resets in one vectorised call and a
    single env gets the same layout for the same (key, episode).

    Returns ``(kinds, agent_cell, mission_draw)`` with shapes ``(R, 81)``
    uint8 (tile kind ``function * 3 + colour`` per cell), ``(R,)``, ``(R,)``:
    the agent, goals and lavas take distinct cells; the three goals take one
    colour each; the first three lavas take one colour each (so every colour
    has a lava) and further lavas a random colour.
    """
    rows = len(keys)
    n_items = 1 + N_GOALS + n_lava
    base = _mix(keys.astype(np.uint64) ^ _mix(episodes.astype(np.uint64) + np.uint64(1)))
    draws = np.arange(1, n_items + 4 + n_lava, dtype=np.uint64)
    u = _mix(base[:, None] + draws[None, :] * _GOLDEN)  # (R, n_draws)

    # Partial Fisher-Yates shuffle of the 81 cells: the first n_items are distinct.
    # Flat indexing into one uint8 buffer keeps this loop cheap for large batches.
    perm = np.tile(_CELLS, rows)
    row_start = np.arange(rows, dtype=np.int64) * N_CELLS
    offsets = (u[:, :n_items] % (N_CELLS - np.arange(n_items, dtype=np.uint64))).astype(np.int64)
    for i in range(n_items):
        here = row_start + i
        there = here + offsets[:, i]
        a = perm[here]
        perm[here] = perm[there]
        perm[there] = a
    cells = perm.reshape(rows, N_CELLS)[:, :n_items].astype(np.int64)

    goal_colours = _PERMS3[(u[:, n_items] % np.uint64(6)).astype(np.int64)]
    lava_colours = np.empty((rows, n_lava), dtype=np.uint8)
    lava_colours[:, :3] = _PERMS3[(u[:, n_items + 1] % np.uint64(6)).astype(np.int64)][:, : min(3, n_lava)]
    if n_lava > 3:
        lava_colours[:, 3:] = (u[:, n_items + 2 : n_items + n_lava - 1] % np.uint64(3)).astype(np.uint8)
    kinds = np.zeros((rows, N_CELLS), dtype=np.uint8)
    ridx = np.arange(rows)[:, None]
    kinds[ridx, cells[:, 1 : 1 + N_GOALS]] = GOAL * 3 + goal_colours
    kinds[ridx, cells[:, 1 + N_GOALS :]] = LAVA * 3 + lava_colours
    mission_draw = (base % np.uint64(max(n_missions, 1))).astype(np.int64)
    return kinds, cells[:, 0].copy(), mission_draw


def encode_grid(kinds: np.ndarray) -> np.ndarray:
    """One-hot tile planes ``(R, 81, 7)`` uint8 of layouts ``(R, 81)``, agent plane left empty."""
    return KIND_PLANES.take(kinds.astype(np.intp), axis=0)
