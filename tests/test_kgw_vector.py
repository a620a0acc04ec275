"""The native batched KrazyGrid equals SyncVectorEnv of single envs (hypothesis), and its own API."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import langgoal_envs  # noqa: F401
from langgoal_envs.kgw.vector import KrazyGridVectorEnv

KGW = ("LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0", "LangGoal/KGW-Compose-v0")


def assert_same_step(a, b):
    for x, y in zip(a[1:4], b[1:4]):  # reward, terminated, truncated
        np.testing.assert_array_equal(x, y)
    assert a[1].dtype == np.float32 and a[2].dtype == bool
    for key in a[0]:
        if key == "mission":
            assert tuple(a[0][key]) == tuple(b[0][key])
        else:
            np.testing.assert_array_equal(a[0][key], b[0][key])
            assert a[0][key].dtype == b[0][key].dtype
    for key in ("success", "achieved_mask", "ended", "step"):
        np.testing.assert_array_equal(a[-1][key], np.asarray(b[-1][key]))


def assert_same_reset(a, b):
    zeros = (np.zeros(1, np.float32), np.zeros(1, bool), np.zeros(1, bool))
    assert_same_step((a[0], *zeros, a[1]), (b[0], *zeros, b[1]))


@settings(max_examples=40, deadline=None)
@given(
    env_id=st.sampled_from(KGW),
    num_envs=st.integers(1, 6),
    seed=st.integers(0, 2**31 - 1),
    steps=st.integers(1, 150),
    action_seed=st.integers(0, 1000),
    instructions=st.sampled_from(["train", "goal_space", "test-syn"]),
)
def test_batched_equals_sync_of_single_envs(env_id, num_envs, seed, steps, action_seed, instructions):
    kwargs = {"instructions": instructions}
    batched = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync", **kwargs)
    assert isinstance(batched.unwrapped, KrazyGridVectorEnv)
    assert batched.observation_space == sync.observation_space
    assert batched.action_space == sync.action_space
    assert_same_reset(batched.reset(seed=seed), sync.reset(seed=seed))
    rng = np.random.default_rng(action_seed)
    for _ in range(steps):
        actions = rng.integers(0, batched.single_action_space.n, size=num_envs)
        b, s = batched.step(actions), sync.step(actions)
        assert_same_step(b, s)
        assert batched.observation_space.contains(b[0])
    # a mid-run reset with a new seed re-synchronises both
    assert_same_reset(batched.reset(seed=seed + 1), sync.reset(seed=seed + 1))


def test_autoreset_is_next_step():
    envs = gym.make_vec("LangGoal/KGW-Single-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        obs, reward, terminated, truncated, info = envs.step(rng.integers(0, 4, 3))
        ended = terminated | truncated
        if ended.any():
            i = int(np.flatnonzero(ended)[0])
            # the next step resets that sub-env: action ignored, reward 0, flags false, step 0
            obs, reward, terminated, truncated, info = envs.step(rng.integers(0, 4, 3))
            assert reward[i] == 0 and not terminated[i] and not truncated[i]
            assert info["step"][i] == 0 and info["achieved_mask"][i] == 0 and not info["success"][i]
            assert obs["image"][i][..., 6].sum() == 1
            return
    pytest.fail("no episode ended")


def test_options_mission_and_seed_lists():
    envs = gym.make_vec("LangGoal/KGW-Compose-v0", num_envs=2, vectorization_mode="vector_entry_point")
    obs, info = envs.reset(seed=[5, 9], options={"mission": ["Reach red lava", "Reach blue goal or Reach red goal"]})
    assert obs["mission"] == ("Reach red lava", "Reach blue goal or Reach red goal")
    assert info["mission_index"].tolist() == [-1, -1]
    single = gym.make("LangGoal/KGW-Compose-v0")
    np.testing.assert_array_equal(obs["image"][1], single.reset(seed=9)[0]["image"])
    obs, _ = envs.reset(seed=0, options={"mission": "Reach green lava"})
    assert obs["mission"] == ("Reach green lava",) * 2
    with pytest.raises(ValueError, match="Fly"):
        envs.reset(options={"mission": "Fly"})
    with pytest.raises(ValueError, match="2 envs"):
        envs.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="only option"):
        envs.reset(options={"missions": "Reach red lava"})


def test_bad_actions_raise():
    envs = gym.make_vec("LangGoal/KGW-Single-v0", num_envs=2, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        envs.step(np.array([0, 4]))
    with pytest.raises(ValueError, match="out of range"):
        envs.step(np.array([-1, 0]))
    with pytest.raises(ValueError, match="2 integers"):
        envs.step(np.array([0, 1, 2]))
    with pytest.raises(ValueError, match="2 integers"):
        envs.step(np.array([0.5, 1.0]))
    with pytest.raises(ValueError, match="num_envs"):
        KrazyGridVectorEnv(0)


def test_returned_arrays_are_not_changed_by_later_steps():
    envs = gym.make_vec("LangGoal/KGW-Compose-v0", num_envs=8, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    rng = np.random.default_rng(1)
    kept = []
    for _ in range(60):
        out = envs.step(rng.integers(0, 5, 8))
        kept.append((out, {k: np.copy(v) for k, v in out[-1].items()}, out[0]["image"].copy()))
    for (obs, *_, info), info_copy, image in kept:
        np.testing.assert_array_equal(obs["image"], image)
        for k in info_copy:
            np.testing.assert_array_equal(info[k], info_copy[k])


def test_rgb_array_render():
    envs = gym.make_vec("LangGoal/KGW-Single-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        render_mode="rgb_array", tile_size=8)
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 2 and frames[0].shape == (72, 72, 3) and frames[0].dtype == np.uint8
    single = gym.make("LangGoal/KGW-Single-v0", render_mode="rgb_array", tile_size=8)
    single.reset(seed=0)
    np.testing.assert_array_equal(frames[0], single.render())


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_mid_episode_continues_like_the_original(how):
    envs = gym.make_vec("LangGoal/KGW-Compose-v0", num_envs=3, vectorization_mode="vector_entry_point")
    envs.reset(seed=2)
    envs.step(np.array([0, 1, 2]))
    clone = pickle.loads(pickle.dumps(envs)) if how == "pickle" else copy.deepcopy(envs)
    actions = np.random.default_rng(3).integers(0, 5, size=(80, 3))
    original = [envs.step(a) for a in actions]
    for a, theirs in zip(actions, original):
        assert_same_step(clone.step(a), theirs)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_of_a_never_reset_batched_env_resets_like_the_original(how):
    envs = gym.make_vec("LangGoal/KGW-Single-v0", num_envs=3, vectorization_mode="vector_entry_point")
    clone = pickle.loads(pickle.dumps(envs)) if how == "pickle" else copy.deepcopy(envs)
    assert_same_reset(clone.reset(), envs.reset())
    actions = np.random.default_rng(0).integers(0, 4, size=(30, 3))
    for a in actions:
        assert_same_step(clone.step(a), envs.step(a))
    assert_same_reset(clone.reset(), envs.reset())


def test_unseeded_resets_continue_each_sub_env_like_the_single_envs():
    """As in ``SyncVectorEnv``: ``reset()`` after ``reset(seed=s)`` goes on with each sub-env's stream."""
    batched = gym.make_vec("LangGoal/KGW-Compose-v0", num_envs=3, vectorization_mode="vector_entry_point")
    sync = gym.make_vec("LangGoal/KGW-Compose-v0", num_envs=3, vectorization_mode="sync")
    rng = np.random.default_rng(4)
    for seed in (9, None, None, [1, None, 3], None):
        assert_same_reset(batched.reset(seed=seed), sync.reset(seed=seed))
        for _ in range(30):
            a = rng.integers(0, 5, 3)
            assert_same_step(batched.step(a), sync.step(a))
    sync.close()
