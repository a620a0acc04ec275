"""The Doom rooms against the original benchmark (Chaplot et al. 2018, the public DeepRL-Grounding code).

Each test states the original's value and where it comes from; the README's
fidelity table lists these rules and the few deliberate differences.
"""

from __future__ import annotations

import math

import cv2
import gymnasium as gym
import numpy as np
import pytest

import langgoal_envs  # noqa: F401  (registers the ids)
from langgoal_envs.doom.env import DoomRoomEnv
from langgoal_envs.doom.game import EPISODE_START_TIME, DoomEngine
from langgoal_envs.doom.language import PHRASES
from langgoal_envs.doom.objects import OBJECT_INDEX, OBJECTS, REACH_DISTANCE
from langgoal_envs.doom.rooms import MIN_DISTANCE, Room, place, superlative_targets
from langgoal_envs.doom.wad import room_textmap


def test_frame_is_the_whole_400x225_view_area_resized_to_300x168():
    # Original (utils/doom.py): RES_400X225, then cv2.resize(screen, (300, 168), interpolation=cv2.INTER_AREA).
    env = DoomRoomEnv(mode="easy")
    try:
        assert (env.engine.width, env.engine.height) == (400, 225)
        obs, _ = env.reset(seed=3)
        screen = env.engine.game.get_state().screen_buffer
        assert screen.shape == (225, 400, 3)
        np.testing.assert_array_equal(obs["image"], cv2.resize(screen, (300, 168), interpolation=cv2.INTER_AREA))
        for _ in range(3):
            obs, *_ = env.step(0)
            screen = env.engine.game.get_state().screen_buffer
            np.testing.assert_array_equal(obs["image"], cv2.resize(screen, (300, 168), interpolation=cv2.INTER_AREA))
    finally:
        env.close()


def _room(cls: str, at: tuple[int, int], agent: tuple[float, float, float]) -> Room:
    return Room((OBJECT_INDEX[cls], OBJECT_INDEX["RedTorch"]), (at, (60, 60)), agent, (0,))


@pytest.mark.parametrize(
    "offset, reached",
    [
        ((39.0, 0.0), True),  # 39 units ahead: within the original's 40
        ((27.0, 27.0), True),  # 38.2 units on the diagonal
        ((41.0, 0.0), False),  # 41 units: not reached
        ((29.0, 29.0), False),  # 41.0 on the diagonal: inside the old 44-unit square, not within 40
    ],
)
def test_reached_means_ending_a_step_within_40_units(offset, reached):
    # Original (env.py get_reward, constants.py): L2 distance of the end-of-step position <= REWARD_THRESHOLD_DISTANCE = 40.
    assert REACH_DISTANCE == 40
    env = DoomRoomEnv(mode="easy")
    try:
        env.reset(seed=0)
        ox, oy = 250, 200
        env._start(_room("BlueCard", (ox, oy), (ox - offset[0], oy - offset[1], 90.0)), "Go to the blue keycard")
        _, reward, terminated, _, info = env.step(0)  # a turn: the agent does not move
        assert math.dist(env.agent_pose[:2], (ox - offset[0], oy - offset[1])) < 0.01
        assert (info["reached"] == (0,)) is reached and terminated is reached and reward == float(reached)
    finally:
        env.close()


def test_pickups_stay_when_walked_through_and_the_engine_own_ones_vanish():
    # In Doom a key or armor vanishes when the player's box touches it (16 + 20 units along an axis), also
    # where the end-of-step position never comes within 40: the rooms spawn copies that look the same and stay.
    for vanishing in (False, True):
        engine = DoomEngine(384, 400, 225, labels=True, vanishing_pickups=vanishing)
        try:
            card = OBJECT_INDEX["RedCard"]
            engine.start([(card, 192, 200)], (192.0, 100.0, 90.0))
            names = [o.name for o in engine.game.get_state().objects if o.name != "DoomPlayer"]
            assert names == [OBJECTS[card].name if vanishing else OBJECTS[card].engine_name]
            for _ in range(8):
                engine.act([1.0, 0.0], 5)  # walk north through it
            assert engine.pose()[1] > 250
            left = [o.name for o in engine.game.get_state().objects if o.name != "DoomPlayer"]
            assert left == ([] if vanishing else names)
        finally:
            engine.close()


def test_pickup_copies_render_exactly_like_the_engine_pickups():
    frames = {}
    for vanishing in (False, True):
        engine = DoomEngine(384, 400, 225, vanishing_pickups=vanishing)
        try:
            shots = []
            for c, obj in enumerate(OBJECTS):
                if not obj.solid:
                    engine.start([(c, 192, 200)], (192.0, 120.0, 90.0))
                    for _ in range(4):  # through the blinking animation (6-10 tics a frame)
                        frame, _ = engine.act([0.0, 0.0], 5)
                        shots.append(frame.copy())
            frames[vanishing] = np.stack(shots)
        finally:
            engine.close()
    np.testing.assert_array_equal(frames[False], frames[True])


def test_hard_mode_faces_one_of_four_directions():
    # Original (env.py): agent_orientation = np.random.randint(4), set as 0, 90, 180 or 270 degrees.
    rng = np.random.default_rng(0)
    angles = [place(rng, "hard", 5, 384)[1][2] for _ in range(400)]
    assert set(angles) == {0.0, 90.0, 180.0, 270.0}
    assert min(angles.count(a) for a in set(angles)) > 70


def test_superlative_targets_are_the_original_training_files():
    # Original data/instructions_train.json: "largest object" 11 classes (not BlueTorch), "smallest object" 11.
    def names(instruction: str, n: int = 5) -> set[str]:
        return {OBJECTS[c].name for c in superlative_targets(PHRASES[instruction], n)}

    largest = names("Go to the largest object")
    smallest = names("Go to the smallest object")
    assert len(largest) == 11 and "BlueTorch" not in largest and {"GreenArmor", "TallRedColumn"} <= largest
    assert smallest == {"RedSkull", "YellowSkull", "BlueSkull", "RedCard", "YellowCard", "BlueCard", "GreenArmor",
                        "BlueArmor", "ShortRedTorch", "ShortGreenTorch", "ShortBlueTorch"}
    assert len(names("Go to the largest red object")) == len(names("Go to the smallest red object")) == 7
    assert names("Go to the largest yellow object") == {"YellowCard", "YellowSkull"}
    assert names("Go to the largest object", 7) == largest  # Hard7 rooms keep every one of them


def test_medium_depths_are_the_original_range():
    # Original (constants.py, env.py): x = np.random.randint(192, 352), i.e. 192..351.
    rng = np.random.default_rng(0)
    xs = [x for _ in range(3000) for x, _ in place(rng, "medium", 5, 384)[0]]
    assert min(xs) == 192 and max(xs) == 351


def test_hard_placement_keeps_90_apart_and_the_original_distances():
    # Original (utils/points.py, 20,000 layouts measured): mean agent-object distance 180.5 (issue: 180), median 170,
    # but 3.2% of its layouts hold a pair closer than its own minimum of 90. LangGoal's old sampler gave 192.
    rng = np.random.default_rng(1)
    distances, closest = [], math.inf
    for _ in range(3000):
        objects, agent = place(rng, "hard", 5, 384)
        points = [agent[:2], *objects]
        closest = min(closest, min(math.dist(p, q) for i, p in enumerate(points) for q in points[i + 1:]))
        distances += [math.dist(agent[:2], o) for o in objects]
        assert all(32 <= v <= 352 for p in points for v in p)
    assert closest >= MIN_DISTANCE == 90
    assert np.mean(distances) == pytest.approx(180.5, abs=3.0)
    assert np.median(distances) == pytest.approx(170, abs=5.0)


def test_the_room_looks_like_the_original():
    # Original maps/room.wad: GSTONE1 walls, FLAT1 floor, CEIL4_1 ceiling at 104, light 210; episodes start after 10 tics.
    textmap = room_textmap(384)
    for fact in ('texturemiddle = "GSTONE1"', 'texturefloor = "FLAT1"', 'textureceiling = "CEIL4_1"',
                 "heightceiling = 104", "lightlevel = 210"):
        assert fact in textmap
    assert EPISODE_START_TIME == 10
    env = gym.make("LangGoal/Doom-Easy-v0")
    try:
        env.reset(seed=0)
        assert env.unwrapped.engine.game.get_episode_start_time() == 10
    finally:
        env.close()


def test_the_vanishing_pickup_measurement_runs(capsys):
    from langgoal_envs.doom import fidelity

    result = fidelity.vanishing_pickups("LangGoal/Doom-Hard-v0", 3, "random")
    assert result["episodes"] == 3 and 0 <= result["target_lost"] <= result["pickup_lost"] <= result["with_pickup"] <= 1
    assert fidelity.main(["--episodes", "1", "--envs", "LangGoal/Doom-Easy-v0"]) == 0
    assert "Doom-Easy-v0" in capsys.readouterr().out
