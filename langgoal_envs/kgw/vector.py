"""A native batched KrazyGrid World in numpy.

Reach it with ``gymnasium.make_vec(env_id, num_envs=N,
vectorization_mode="vector_entry_point")``. Sub-env ``i`` of a reset with
``seed=s`` follows exactly the trajectory of ``KrazyGridEnv`` reset with seed
``s + i`` (as ``SyncVectorEnv`` seeds its sub-envs), including every later
autoreset and unseeded ``reset()`` (each sub-env goes on with its own layout
stream, as a single env does), because both step through
:mod:`langgoal_envs.kgw.rules`.

Autoreset follows Gymnasium 1.x ``NEXT_STEP``: the step after an episode ends
resets that sub-env, ignores its action and returns the first observation of
the new episode with reward 0 and both flags false.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from langgoal_envs.env_registry import KGW
from langgoal_envs.kgw import rules
from langgoal_envs.kgw.env import KrazyGridEnv, check_config, observation_space
from langgoal_envs.kgw.language import kgw_language
from langgoal_envs.kgw.render import draw
from langgoal_envs.language.actions import check_actions
from langgoal_envs.language.base import brief_repr
from langgoal_envs.language.env_api import LanguageGoalMixin, check_int, sub_env_seeds


class KrazyGridVectorEnv(LanguageGoalMixin, gym.vector.VectorEnv):
    """``num_envs`` KrazyGrid envs stepped together; arguments as :class:`KrazyGridEnv`.

    Observations are batched: ``image (N, 9, 9, 7) uint8``, ``mission`` a tuple
    of N strings, ``history (N, 6) int8`` for compose. ``info`` holds arrays
    ``success`` (bool), ``achieved_mask`` (uint8), ``ended`` (bool), ``step``
    (int32) and ``mission_index`` (position of each mission in
    ``self.missions``, or -1 for a mission given through ``options``), each
    with its ``_key`` mask. Returned arrays are never changed by later steps.
    ``copy=False`` returns the internal image buffer instead of a copy
    (faster, but it changes under you).

    Internally every rule is a gather over flat arrays of all sub-envs; the
    sub-envs that ended last step are stepped with the rest and then reset, so
    a step costs the same number of numpy calls whatever the batch size.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        variant: str = "single",
        n_lava: int = 3,
        instructions: str | Sequence[str] = "train",
        max_steps: int | None = None,
        render_mode: str | None = None,
        tile_size: int = 32,
        copy: bool = True,
    ) -> None:
        self.num_envs = check_int("num_envs", num_envs, 1)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={brief_repr(render_mode)}; the batched env supports 'rgb_array' or None")
        self.max_steps = check_config(variant, n_lava, max_steps, tile_size)
        self.variant, self.n_lava, self.copy = variant, int(n_lava), copy
        self._has_history = KGW.variants[variant].has_history
        self.render_mode, self.tile_size = render_mode, int(tile_size)
        self.language = kgw_language(variant)
        self.missions = self.language.resolve(instructions)
        self._mission_rows = np.array([self.language.index(m) for m in self.missions])
        n_actions = rules.N_ACTIONS[variant]
        self.single_observation_space = observation_space(variant, max(len(t) for t in self.language.instructions("all")))
        self.single_action_space = gym.spaces.Discrete(n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.spaces.MultiDiscrete(np.full(self.num_envs, n_actions))

        n = self.num_envs
        self.action_names: tuple[str, ...] = rules.ACTIONS[:n_actions]
        self._keys = np.zeros(n, dtype=np.uint64)
        self._episode = np.zeros(n, dtype=np.uint64)
        self._keyed = np.zeros(n, dtype=bool)  # sub-envs that have a layout stream
        # State is kept flat so every rule is one gather over all sub-envs:
        # cell c of sub-env i is element i * 81 + c, its channel k element (i * 81 + c) * 7 + k.
        self._kinds = np.zeros(n * rules.N_CELLS, dtype=np.uint8)
        self._bits = np.zeros(n * rules.N_CELLS, dtype=np.uint8)  # achievement bit of each cell
        self._image = np.zeros(n * rules.N_CELLS * len(rules.CHANNELS), dtype=np.uint8)
        self._cell_base = np.arange(n, dtype=np.int64) * rules.N_CELLS
        self._pos = np.zeros(n, dtype=np.int64)
        self._agent_at = np.zeros(n, dtype=np.int64)  # flat image index of each agent-plane 1
        self._mask = np.zeros(n, dtype=np.uint8)
        self._t = np.zeros(n, dtype=np.int32)
        self._row_base = np.zeros(n, dtype=np.int64)  # mission row * N_CODES in the flat truth table
        self._mission_index = np.zeros(n, dtype=np.int64)
        self._missions: list[str] = [""] * n
        self._autoreset = np.zeros(n, dtype=bool)
        self._terminates = rules.TERMINATES[variant]
        self._truth = self.language.table.reshape(-1)
        self._ones = np.ones(n, dtype=bool)
        self._needs_reset = True  # state before the first reset() is zeros, not a layout

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        seeds = sub_env_seeds(seed, self.num_envs)
        given = None
        if options:
            unknown = set(options) - {"mission"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}; the only option is 'mission'")
            given = options["mission"]
            given = [given] * self.num_envs if isinstance(given, str) else list(given)
            if len(given) != self.num_envs:
                raise ValueError(f"options['mission'] has {len(given)} missions for {self.num_envs} envs")
            rows_given = [self.language.index(m) for m in given]  # a clear error before any state changes
        # Each sub-env as a single env resets: a seed starts a new layout stream, no seed goes on
        # with the sub-env's stream (the first one drawn from this env's np_random), as in SyncVectorEnv.
        for i, s in enumerate(seeds):
            if s is not None:
                self._keys[i] = rules.draw_keys(seeding.np_random(s)[0])[0]
                self._episode[i] = 0
            elif not self._keyed[i]:
                self._keys[i] = rules.draw_keys(self.np_random)[0]
                self._episode[i] = 0
            else:
                self._episode[i] += np.uint64(1)
        self._keyed[:] = True
        # fresh arrays: earlier infos may still hold the old ones
        self._mask, self._t, self._mission_index = self._mask.copy(), self._t.copy(), self._mission_index.copy()
        self._reset_rows(np.arange(self.num_envs))
        if given is not None:
            for i, m in enumerate(given):
                self._row_base[i] = rows_given[i] * rules.N_CODES
                self._missions[i] = " ".join(m.split())
                self._mission_index[i] = -1
        self._autoreset[:] = False
        self._needs_reset = False
        no = np.zeros(self.num_envs, dtype=bool)
        return self._observation(), self._info(no, no)

    def _reset_rows(self, rows: np.ndarray) -> None:
        """Start the next episode of the given sub-envs (layouts drawn in one call)."""
        kinds, agent, mission_draw = rules.sample_layouts(
            self._keys[rows], self._episode[rows], self.n_lava, len(self.missions)
        )
        n, n_ch = self.num_envs, len(rules.CHANNELS)
        # whole-row assignments through 2-D views of the flat state (contiguous rows copy fast)
        self._kinds.reshape(n, rules.N_CELLS)[rows] = kinds
        kinds = kinds.astype(np.intp)  # take() with intp indices is the fast path
        self._bits.reshape(n, rules.N_CELLS)[rows] = rules.EVENT.take(kinds)
        self._image.reshape(n, rules.N_CELLS * n_ch)[rows] = rules.KIND_PLANES.take(kinds, axis=0).reshape(len(rows), -1)
        self._pos[rows] = agent
        self._agent_at[rows] = (self._cell_base[rows] + agent) * n_ch + rules.AGENT_CHANNEL
        self._image[self._agent_at[rows]] = 1
        self._mask[rows] = 0
        self._t[rows] = 0
        self._mission_index[rows] = mission_draw
        self._row_base[rows] = self._mission_rows[mission_draw] * rules.N_CODES
        missions = self.missions
        for r, m in zip(rows.tolist(), mission_draw.tolist()):
            self._missions[r] = missions[m]

    # ------------------------------------------------------------------- step
    def step(self, actions):
        if self._needs_reset:
            raise RuntimeError("step() called before reset(); call reset() first")
        actions = check_actions(actions, self.num_envs, self.action_names)
        n_actions = len(self.action_names)
        # Sub-envs that ended last step ("dead") are stepped too, to keep every
        # rule a single gather; their results are discarded and they are reset below.
        live = ~self._autoreset
        truth = self._truth
        before = truth[self._row_base + self._mask]

        # move, mark the tile entered, decide the episode's end: the same tables as the single env
        new = rules.NEXT_FLAT[self._pos * rules.N_ACTIONS_ALL + actions]
        cell = self._cell_base + new
        self._image[self._agent_at] = 0
        self._agent_at = cell * len(rules.CHANNELS) + rules.AGENT_CHANNEL
        self._image[self._agent_at] = 1
        self._pos = new
        mask = self._mask | self._bits[cell]
        t = self._t + 1
        terminated = self._terminates[mask]
        if n_actions > 4:
            terminated |= (actions == rules.FLAG) & truth[self._row_base + (mask | rules.ENDED_BIT)]
        terminated &= live
        truncated = (t >= self.max_steps) & ~terminated & live
        ended = terminated | truncated
        now = truth[self._row_base + (mask | (ended.view(np.uint8) << 6))]
        reward = (now & ~before & live).astype(np.float32)
        self._mask, self._t = mask, t

        if not live.all():  # NEXT_STEP autoreset of sub-envs that ended last step
            rows = np.flatnonzero(~live)
            self._episode[rows] += np.uint64(1)
            self._mission_index = self._mission_index.copy()  # the last info holds the old one
            self._reset_rows(rows)
            now[rows] = False
        self._autoreset = ended
        return self._observation(), reward, terminated, truncated, self._info(now, ended)

    def _observation(self) -> dict[str, Any]:
        image = self._image.reshape(self.num_envs, rules.SIZE, rules.SIZE, len(rules.CHANNELS))
        obs = {"image": image.copy() if self.copy else image, "mission": tuple(self._missions)}
        if self._has_history:
            obs["history"] = rules.HISTORY[self._mask]
        return obs

    def _info(self, success: np.ndarray, ended: np.ndarray) -> dict[str, Any]:
        # The state arrays are replaced (never changed in place) after being
        # returned, so the info can hold them without copies.
        ones = self._ones
        return {
            "success": success, "_success": ones,
            "achieved_mask": self._mask, "_achieved_mask": ones,
            "ended": ended, "_ended": ones,
            "step": self._t, "_step": ones,
            "mission_index": self._mission_index, "_mission_index": ones,
        }

    # ------------------------------------------------------------- utilities

    def render(self):
        if self.render_mode != "rgb_array":
            gym.logger.warn("render() needs render_mode='rgb_array'")
            return None
        kinds = self._kinds.reshape(self.num_envs, rules.N_CELLS)
        return tuple(draw(kinds[i], self._pos[i], self.tile_size) for i in range(self.num_envs))


__all__ = ["KrazyGridVectorEnv", "KrazyGridEnv"]
