"""KrazyGrid World with language goals (ACTRCE paper, appendix A)."""

from __future__ import annotations

import string
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from langgoal_envs.env_registry import KGW
from langgoal_envs.kgw import rules
from langgoal_envs.kgw.language import kgw_language
from langgoal_envs.kgw.render import MAX_TILE_SIZE, draw
from langgoal_envs.language.actions import check_action
from langgoal_envs.language.base import brief_repr
from langgoal_envs.language.env_api import LanguageGoalMixin, RenderModes, check_int
from langgoal_envs.language.mission_space import MissionText

MISSION_CHARSET = string.ascii_letters + " "


def observation_space(variant: str, mission_length: int) -> spaces.Dict:
    """The observation space of one KGW env (shared with the batched env)."""
    obs = {
        "image": spaces.Box(0, 1, (rules.SIZE, rules.SIZE, len(rules.CHANNELS)), np.uint8),
        "mission": MissionText(max_length=mission_length, min_length=1, charset=MISSION_CHARSET),
    }
    if KGW.variant(variant).has_history:
        obs["history"] = spaces.MultiBinary(len(rules.EVENT_NAMES))
    return spaces.Dict(obs)


def check_config(variant: str, n_lava: int, max_steps: int | None, tile_size: int) -> int:
    """Validate constructor arguments shared by both envs; return the step limit."""
    if not isinstance(variant, str) or variant not in KGW.variants:
        raise ValueError(f"variant={brief_repr(variant)}; choose one of {tuple(KGW.variants)}")
    check_int("n_lava", n_lava, 3, rules.N_CELLS - 1 - rules.N_GOALS, " (at least one lava per colour)")
    check_int("tile_size", tile_size, 1, MAX_TILE_SIZE, " (pixels per cell when rendering)")
    if max_steps is None:
        return KGW.variants[variant].max_steps
    return check_int("max_steps", max_steps, 1, None, " (or None for the paper's T)")


class KrazyGridEnv(LanguageGoalMixin, gym.Env):
    """KrazyGrid World: reach coloured goals, avoid coloured lava, as told in English.

    A 9x9 grid, seen whole. Three goals, one red, one blue, one green, and
    ``n_lava`` lavas with at least one of each colour sit on distinct random
    cells; the agent starts on a random free cell. Layout, colours, start and
    (unless given) the mission are redrawn from ``np_random`` at every reset.

    ## Observation
    ``Dict``:
    - ``"image"``: ``Box(0, 1, (9, 9, 7), uint8)``; per cell one-hot function
      (normal, goal, lava) ++ one-hot colour (red, blue, green; zeros on normal
      tiles) ++ agent plane (1 where the agent stands).
    - ``"mission"``: ``Text`` (:class:`~langgoal_envs.language.mission_space.MissionText`,
      which also works in ``AsyncVectorEnv(shared_memory=True)``), the
      instruction, e.g. ``"Reach red goal"``.
    - ``"history"`` (compose only): ``MultiBinary(6)``, what has been reached so
      far: red/blue/green goal, red/blue/green lava.

    ## Actions
    ``Discrete(4)``: 0 up, 1 down, 2 left, 3 right (moving into the border stays
    put). Compose adds 4 ``flag``: it ends the episode if the mission is then
    accomplished (judged as if the episode ended now) and otherwise changes
    nothing but the step count.

    ## Rewards
    1 at the step where the mission becomes satisfied, 0 otherwise (so at most
    1 per episode). "Avoid any X" goals become satisfied only when the episode
    ends (see :mod:`langgoal_envs.kgw.language`). The same rule, for any
    instruction over recorded infos, is ``env.unwrapped.instruction_reward``.

    ## Episode end
    - single: ``terminated`` on entering any goal or lava;
    - compose: ``terminated`` on entering lava, on having entered two different
      goals, or on a successful ``flag``;
    - ``truncated`` after ``max_steps`` steps (T = 25 single, 50 compose),
      unless terminated at that same step.

    ## Info
    ``success`` (mission satisfied, judged with the episode's end if this step
    ends it), ``achieved_mask`` (bits of :data:`rules.EVENT_NAMES` reached so
    far), ``achieved`` (their names), ``ended`` (this step ends the episode),
    ``step``, ``mission``.

    ## Arguments
    - ``variant``: ``"single"`` or ``"compose"``.
    - ``n_lava``: number of lavas (>= 3). Registered: 3, and 6 for ``KGW-Single-6Lava-v0``.
    - ``instructions``: a split name (``"train"``, ``"test"``, ``"train-syn"``,
      ``"test-syn"``, ``"goal_space"``, ``"all"``) or a list of instructions the
      env samples missions from at reset. ``reset(options={"mission": m})``
      overrides it for one episode with any instruction the language knows.
    - ``max_steps``: step limit; ``None`` keeps the paper's T.
    - ``render_mode``: ``"rgb_array"`` or ``"human"``; ``tile_size``: pixels per cell (1 to 256).

    ## Version History
    - v0: first release (langgoal-envs 0.1.0). An env's id gains a version (``-v1``) whenever a change
      can alter what an agent sees, earns or is told for the same seed and actions; see CHANGELOG.md.
    """

    metadata = {"render_modes": RenderModes(["human", "rgb_array"]), "render_fps": 8}

    def __init__(
        self,
        variant: str = "single",
        n_lava: int = 3,
        instructions: str | Sequence[str] = "train",
        max_steps: int | None = None,
        render_mode: str | None = None,
        tile_size: int = 32,
    ) -> None:
        self.max_steps = check_config(variant, n_lava, max_steps, tile_size)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={brief_repr(render_mode)}; choose one of {self.metadata['render_modes']} or None")
        self.variant = variant
        self._has_history = KGW.variants[variant].has_history
        self.n_lava = int(n_lava)
        self.language = kgw_language(variant)
        self.missions = self.language.resolve(instructions)
        self.render_mode = render_mode
        self.tile_size = int(tile_size)
        self.observation_space = observation_space(variant, max(len(t) for t in self.language.instructions("all")))
        self.action_space = spaces.Discrete(rules.N_ACTIONS[variant])

        #: Name of each action, by index (``langgoal play`` maps keys by these names).
        self.action_names: tuple[str, ...] = rules.ACTIONS[: rules.N_ACTIONS[variant]]

        # Rule tables as Python lists: scalar indexing of lists is the fastest path.
        self._next = rules.NEXT.tolist()
        self._event = rules.EVENT.tolist()
        self._terminates = rules.TERMINATES[variant].tolist()
        self._names = [tuple(n for i, n in enumerate(rules.EVENT_NAMES) if m >> i & 1) for m in range(64)]
        self._history = list(rules.HISTORY[:64])
        self._key: np.ndarray | None = None
        self._episode = 0
        self._mission = ""
        self._truth: list[bool] = []
        self._ended = True  # no episode yet: step() needs a reset() first

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None or self._key is None:
            self._key = rules.draw_keys(self.np_random)
            self._episode = 0
        else:
            self._episode += 1
        kinds, agent, draw_ = rules.sample_layouts(
            self._key, np.array([self._episode], dtype=np.uint64), self.n_lava, len(self.missions)
        )
        mission = self._mission_option(options) or self.missions[int(draw_[0])]
        self._mission = mission
        self._truth = self.language.table[self.language.index(mission)].tolist()
        self._kinds = kinds[0]
        self._kinds_l = self._kinds.tolist()
        # The one image buffer, flat (cell, channel); observations reshape it. A second attribute
        # holding a (9, 9, 7) view of it would come apart from it in a copy (deepcopy and pickle
        # copy the view as an array of its own), freezing the copy's observed agent plane.
        self._flat = rules.encode_grid(kinds)[0]
        self._pos = int(agent[0])
        self._flat[self._pos, rules.AGENT_CHANNEL] = 1
        self._mask = 0
        self._t = 0
        self._ended = False
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info(False, False)

    # ------------------------------------------------------------------- step
    def step(self, action):
        if self._ended:
            raise RuntimeError("step() called after the episode ended (or before reset()); call reset() first")
        a = check_action(action, self.action_names)
        self._t += 1
        before = self._truth[self._mask]
        new = self._next[self._pos][a]
        if new != self._pos:
            self._flat[self._pos, rules.AGENT_CHANNEL] = 0
            self._flat[new, rules.AGENT_CHANNEL] = 1
            self._pos = new
        self._mask |= self._event[self._kinds_l[new]]
        terminated = self._terminates[self._mask]
        if a == rules.FLAG and self._truth[self._mask | rules.ENDED_BIT]:
            terminated = True
        truncated = not terminated and self._t >= self.max_steps
        self._ended = terminated or truncated
        now = self._truth[self._mask | (rules.ENDED_BIT if self._ended else 0)]
        reward = 1.0 if now and not before else 0.0
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, truncated, self._info(now, self._ended)

    def _observation(self) -> dict[str, Any]:
        obs = {"image": self._flat.reshape(rules.SIZE, rules.SIZE, len(rules.CHANNELS)).copy(), "mission": self._mission}
        if self._has_history:
            obs["history"] = self._history[self._mask & 63].copy()
        return obs

    def _info(self, success: bool, ended: bool) -> dict[str, Any]:
        return {
            "success": bool(success),
            "achieved_mask": self._mask,
            "achieved": self._names[self._mask & 63],
            "ended": ended,
            "step": self._t,
            "mission": self._mission,
        }

    # ------------------------------------------------------------- utilities

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        frame = draw(self._kinds, self._pos, self.tile_size)
        if self.render_mode == "rgb_array":
            return frame
        self._show_in_window(f"LangGoal KrazyGrid ({self.variant})", frame, ", ".join(self._names[self._mask & 63]))
        return None

    def close(self) -> None:
        self._close_window()
