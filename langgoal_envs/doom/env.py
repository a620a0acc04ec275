"""ViZDoom language rooms (ACTRCE paper appendix B; Chaplot et al. 2018's gated-attention rooms)."""

from __future__ import annotations

import math
import string
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from langgoal_envs.env_registry import DOOM
from langgoal_envs.doom.game import DEFAULT_TIMEOUT_S, RESOLUTIONS, DoomEngine, check_timeout
from langgoal_envs.doom.hud import Hud
from langgoal_envs.doom.language import PHRASES, doom_language
from langgoal_envs.doom.objects import OBJECTS, REACH_DISTANCE
from langgoal_envs.doom.rooms import MODES, Room, sample_room
from langgoal_envs.doom.screen import ORIGINAL_FRAME, area_resize, screen_mode
from langgoal_envs.doom.view import in_view
from langgoal_envs.language.actions import check_action
from langgoal_envs.language.mission_space import MissionText
from langgoal_envs.language.env_api import LanguageGoalMixin, RenderModes, check_flag, check_int

MISSION_CHARSET = string.ascii_letters + " "
ACTION_NAMES: tuple[str, ...] = ("turn_left", "turn_right", "forward")
TURN_LEFT, TURN_RIGHT, FORWARD = range(3)
#: Degrees turned per tic: Doom's own walking turn rate (640/65536 of a circle).
TURN_DEGREES_PER_TIC = 640 * 360 / 65536
DEFAULT_TICS = 5
DEFAULT_FRAME = ORIGINAL_FRAME
#: Step limits T: 30 for single targets (appendix B.1); the paper gives none for compositions, so
#: like KrazyGrid's compositional variant (25 -> 50) the composition env doubles it.
MAX_STEPS = {name: v.max_steps for name, v in DOOM.variants.items()}
class DoomRoomEnv(LanguageGoalMixin, gym.Env):
    """Go to the object the English instruction describes, in a ViZDoom room seen in first person.

    A square room (``room_side`` map units, 384 by default) holds ``n_objects``
    Doom objects of distinct classes (18 classes: torches, pillars, keycards,
    skullkeys, armor; see :mod:`langgoal_envs.doom.objects`). Exactly one
    object is a valid target of each part of the mission; the others are
    distractors the mission does not describe (:mod:`langgoal_envs.doom.rooms`).
    The room map is generated at run time; nothing is downloaded.

    ## Observation
    ``Dict``:
    - ``"image"``: ``Box(0, 255, (H, W, 3), uint8)``, the first-person RGB view,
      ``frame_shape=(H, W)`` (default ``(168, 300)`` as in the paper). As in
      the original, the engine renders the whole view at 400x225 and the
      frame is that view resized with area interpolation
      (:mod:`langgoal_envs.doom.screen`). The engine's own HUD, weapon,
      crosshair, messages and screen flashes are off.
      Composition env: a black rectangle at the bottom left shows a thumbnail
      of each object reached so far (up to 2; :mod:`langgoal_envs.doom.hud`).
    - ``"mission"``: ``Text`` (:class:`~langgoal_envs.language.mission_space.MissionText`,
      which also works in ``AsyncVectorEnv(shared_memory=True)``), e.g.
      ``"Go to the short red torch"``.

    ## Actions
    ``Discrete(3)``, :attr:`action_names` ``("turn_left", "turn_right",
    "forward")``; each is held for ``tics`` engine tics (default 5, as in the
    original benchmark; 35 tics are one second of game time).
    Motion (a design choice, tested): turns use the ``TURN_LEFT_RIGHT_DELTA``
    button at Doom's walking turn rate, 3.515625 degrees per tic (17.58 per
    action), exact and history-free (no slow start as with the binary turn
    keys); ``forward`` holds the binary ``MOVE_FORWARD`` key, so it keeps
    Doom's physics: walking speed builds up over consecutive forward steps
    (about 10, 22, 30, ... up to 42 units per 5-tic step), momentum carries on
    for a while after (a turn right after running still drifts), and walls and
    solid objects block the player.

    ## Rewards
    1 at the step the mission becomes satisfied (the correct object reached;
    for "A and B" the second of the two targets reached), 0 otherwise. The
    same rule for any instruction over recorded infos is
    ``env.unwrapped.instruction_reward``.

    ## Episode end
    An object counts as *reached* when the player's position at the end of a
    step is within 40 map units (Euclidean) of its centre, the original's
    rule; every object within 40 then counts, nearest first. Torches and
    pillars stop the player at ``16 + 16`` units along an axis (Doom collides
    axis-aligned squares), so they are reached from in front of a face, not
    at a corner (45 units). Keys and armor are walked through and do not
    vanish when touched (in Doom they would, possibly out of reach: see
    :mod:`langgoal_envs.doom.wad`).
    - ``terminated``: single envs when any object is reached (correct or not);
      the composition env when a second, different object is reached;
    - ``truncated``: after ``max_steps`` steps unless terminated then: T = 30
      (appendix B.1); the paper states no T for compositions, so the
      composition env doubles it to 60, as KrazyGrid's compositional variant
      does (25 -> 50): two objects must be reached, and walking from one
      object of the row to another needs backing away and turning round.

    ## Info
    ``success`` (mission satisfied), ``objects`` (class names in the room, in
    a fixed order), ``reached`` (indices into ``objects`` of the objects
    reached so far, in order), ``seen`` (indices into ``objects`` of the
    objects that have been on screen in some observation of the episode so
    far, the first one included, in the order first seen: the field of view
    against the true positions, :mod:`langgoal_envs.doom.view`), ``step``,
    ``mission``. Teachers read ``objects`` and ``reached``
    (:class:`~langgoal_envs.doom.language.DoomLanguage`); the seen-only
    discouraging teacher also ``seen``.

    ## Arguments
    - ``mode``: ``"easy"`` (agent fixed, facing a row of objects), ``"medium"``
      (agent fixed, objects at random depths in front of it) or ``"hard"``
      (agent, facing and objects at random).
    - ``n_objects``: objects per room (5; 7 for ``Doom-Hard7-v0``).
    - ``room_side``: room side in map units (384; 470 for ``Doom-Hard7-v0``,
      whose room is 50% larger in area: 384 * sqrt(1.5) = 470. A 50% longer
      side, 576, more than doubles the area, and the longest walks then
      outlast T = 30: the scripted expert timed out on 7 of 150 episodes).
    - ``variant``: ``"single"`` or ``"compose"`` ("A and B" missions, HUD,
      episode ends at the second object).
    - ``instructions``: a split name (``"train"``, ``"test"``, ``"train-syn"``,
      ``"test-syn"``, ``"goal_space"``, ``"all"``) or a list of instructions to
      sample missions from; ``reset(options={"mission": m})`` overrides it for
      one episode.
    - ``max_steps``: step limit (``None``: T = 30, compose 60). ``tics``: tics per action.
    - ``frame_shape``: ``(height, width)`` of the image. ``hud``: draw the HUD, ``True`` or
      ``False`` (default ``None``: only for ``variant="compose"``).
    - ``render_mode``: ``"rgb_array"`` (the observation's frame) or ``"human"``.
    - ``engine_timeout``: seconds one call into the engine may take before the
      engine is killed and :class:`~langgoal_envs.doom.game.DoomEngineError`
      raised (default 60; a step takes under a millisecond).

    The env holds one ViZDoom engine process: :meth:`close` frees it (and its
    shared memory and temp files) and may be called any number of times. A
    pickled env re-creates its engine and replays the current episode.

    ## Version History
    - v0: first release (langgoal-envs 0.1.0). An env's id gains a version (``-v1``) whenever a change
      can alter what an agent sees, earns or is told for the same seed and actions; see CHANGELOG.md.
    """

    metadata = {"render_modes": RenderModes(["human", "rgb_array"]), "render_fps": 7}
    action_names: tuple[str, ...] = ACTION_NAMES

    def __init__(
        self,
        mode: str = "easy",
        n_objects: int = 5,
        room_side: int = 384,
        variant: str = "single",
        instructions: str | Sequence[str] = "train",
        max_steps: int | None = None,
        tics: int = DEFAULT_TICS,
        frame_shape: tuple[int, int] = DEFAULT_FRAME,
        hud: bool | None = None,
        render_mode: str | None = None,
        engine_timeout: float = DEFAULT_TIMEOUT_S,
    ) -> None:
        self._kwargs = dict(mode=mode, n_objects=n_objects, room_side=room_side, variant=variant,
                            instructions=instructions, max_steps=max_steps, tics=tics,
                            frame_shape=frame_shape, hud=hud, render_mode=render_mode,
                            engine_timeout=engine_timeout)
        self._engine: DoomEngine | None = None
        self._window = None
        if mode not in MODES:
            raise ValueError(f"mode={mode!r}; choose one of {MODES}")
        n_objects = check_int("n_objects", n_objects, 2, 9)
        room_side = check_int("room_side", room_side, 256, 2048, " map units")
        tics = check_int("tics", tics, 1, 35, " (engine tics per action)")
        limit = MAX_STEPS.get(variant, 30) if max_steps is None else check_int(
            "max_steps", max_steps, 1, note=" (or None for T: 30, compose 60)")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}; choose one of {self.metadata['render_modes']} or None")
        if not (isinstance(frame_shape, (tuple, list)) and len(frame_shape) == 2):
            raise ValueError(f"frame_shape={frame_shape!r}; give (height, width)")
        self._mode_w, self._mode_h = screen_mode(*frame_shape, modes=tuple(RESOLUTIONS))  # validates frame_shape
        hud = check_flag("hud", hud, " (None: only for variant='compose')")
        self.mode, self.n_objects, self.room_side = mode, int(n_objects), int(room_side)
        self.variant, self.tics, self.max_steps = variant, int(tics), int(limit)
        self.render_mode = render_mode
        self.language = doom_language(variant)  # validates variant
        facts = DOOM.variants[variant]
        self.missions = self.language.resolve(instructions)
        self.frame_shape = (int(frame_shape[0]), int(frame_shape[1]))
        self.engine_timeout = check_timeout(engine_timeout)
        self.hud = Hud(*self.frame_shape) if (facts.hud if hud is None else hud) else None
        self._needed = facts.ends_after
        self.observation_space = spaces.Dict({
            "image": spaces.Box(0, 255, (*self.frame_shape, 3), np.uint8),
            "mission": MissionText(max_length=max(len(t) for t in self.language.instructions("all")),
                                   min_length=1, charset=MISSION_CHARSET),
        })
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        turn = TURN_DEGREES_PER_TIC
        self._buttons = ([0.0, -turn], [0.0, turn], [1.0, 0.0])  # delta v turns by -v degrees
        self._engine = DoomEngine(self.room_side, self._mode_w, self._mode_h, timeout_s=self.engine_timeout)
        self._room: Room | None = None
        self._actions: list[int] = []
        self._ended = True
        self._mission = ""

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        mission = self._mission_option(options)
        if mission is None:
            mission = self.missions[int(self.np_random.integers(len(self.missions)))]
        parts = self.language.parts(mission)
        room = sample_room(self.np_random, parts, self.mode, self.n_objects, self.room_side)
        obs = self._start(room, mission)
        if self.render_mode == "human":
            self.render()
        return obs, self._info(False)

    def _start(self, room: Room, mission: str) -> dict[str, Any]:
        """Play ``room`` under ``mission`` from its first frame."""
        self._room, self._mission, self._actions = room, mission, []
        self._names = room.names
        present = [OBJECTS[c] for c in room.objects]
        # Which objects each mission part describes in this room (the language's rule, fixed per episode).
        self._described = [frozenset(i for i in range(len(present)) if PHRASES[p].describes(i, present))
                           for p in self.language.parts(mission)]
        # (x, y, reach distance) per object; the expert plans with them too.
        self._boxes = [(float(x), float(y), REACH_DISTANCE) for x, y in room.positions]
        # (x, y, sprite half-width) per object: what the field of view is tested against (doom.view).
        self._sprites = [(float(x), float(y), OBJECTS[c].half_width)
                         for c, (x, y) in zip(room.objects, room.positions)]
        self._reached: list[int] = []
        self._seen: list[int] = []
        self._t = 0
        self._ended = False
        self._success = False
        frame, pose = self.engine.start([(c, x, y) for c, (x, y) in zip(room.objects, room.positions)], room.agent)
        self._look(pose)
        return self._observation(frame)

    def _look(self, pose) -> None:
        """Add the objects on screen at ``pose`` (x, y, angle) to those seen this episode."""
        for i in in_view(pose, self._sprites):
            if i not in self._seen:
                self._seen.append(i)

    # ------------------------------------------------------------------- step
    def step(self, action):
        if self._ended:
            raise RuntimeError("step() called after the episode ended (or before reset()); call reset() first")
        a = check_action(action, ACTION_NAMES)
        self._actions.append(a)
        frame, pose = self.engine.act(self._buttons[a], self.tics)
        self._t += 1
        x, y = float(pose[0]), float(pose[1])
        self._look(pose)
        # The original's rule: where the agent stands at the end of the step, within 40 units (Euclidean).
        hits = []
        for i, (ox, oy, reach) in enumerate(self._boxes):
            if i not in self._reached:
                d = math.hypot(x - ox, y - oy)
                if d <= reach:
                    hits.append((d, i))
        reward = 0.0
        if hits:
            self._reached.extend(i for _, i in sorted(hits))  # nearest first
            if not self._success and self._satisfied():
                self._success, reward = True, 1.0
        terminated = len(self._reached) >= self._needed
        truncated = not terminated and self._t >= self.max_steps
        self._ended = terminated or truncated
        obs = self._observation(frame)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, self._info(self._success)

    def _satisfied(self) -> bool:
        """The language's rule for this episode's mission, from the per-episode tables."""
        if len(self._described) == 1:
            return any(r in self._described[0] for r in self._reached)
        a, b = self._described
        return any(r in a and s in b for r in self._reached for s in self._reached if r != s)

    def _observation(self, frame: np.ndarray) -> dict[str, Any]:
        image = area_resize(frame, *self.frame_shape)
        if self.hud is not None:
            self.hud.draw(image, tuple(self._room.objects[i] for i in self._reached))
        self._image = image
        return {"image": image, "mission": self._mission}

    def _info(self, success: bool) -> dict[str, Any]:
        return {"success": bool(success), "objects": self._names, "reached": tuple(self._reached),
                "seen": tuple(self._seen), "step": self._t, "mission": self._mission}

    # ------------------------------------------------------------- utilities
    @property
    def engine(self) -> DoomEngine:
        """The engine process of this env (an error once closed)."""
        if self._engine is None:
            from langgoal_envs.doom.game import DoomEngineError

            raise DoomEngineError("this env is closed; create a new one")
        return self._engine

    @property
    def room(self) -> Room | None:
        """The current episode's layout (true positions; what the scripted expert reads)."""
        return self._room

    @property
    def agent_pose(self) -> tuple[float, float, float]:
        """The agent's true (x, y, angle in degrees)."""
        return self.engine.pose()


    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._room is None:
            raise RuntimeError("render() before reset(); call reset() first")
        if self.render_mode == "rgb_array":
            return self._image.copy()
        big = np.repeat(np.repeat(self._image, 2, axis=0), 2, axis=1)
        self._show_in_window(f"LangGoal Doom ({self.mode}, {self.variant})", big, ", ".join(self._names[i] for i in self._reached))
        return None

    def close(self) -> None:
        """Free the engine process, its shared memory and temp files, and the window; idempotent."""
        self._close_window()
        if self._engine is not None:
            self._engine.close()
            self._engine = None

    # --------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        rng = self._np_random.bit_generator.state if self._np_random is not None else None
        return {"kwargs": self._kwargs, "rng": rng, "seed": self._np_random_seed, "room": self._room,
                "mission": self._mission, "actions": list(self._actions), "ended": self._ended}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["kwargs"])
        if state["rng"] is not None:
            self._np_random = np.random.Generator(getattr(np.random, state["rng"]["bit_generator"])())
            self._np_random.bit_generator.state = state["rng"]
            self._np_random_seed = state["seed"]
        if state["room"] is not None:
            render_mode, self.render_mode = self.render_mode, None  # replay silently
            try:
                self._start(state["room"], state["mission"])
                for a in state["actions"]:
                    self.step(a)
            finally:
                self.render_mode = render_mode
            self._ended = state["ended"]
