"""The scripted Doom expert solves >= 95% of the episodes of every Doom env (so every env is solvable)."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

import langgoal_envs
from langgoal_envs.agents import oracle
from langgoal_envs.doom.env import MAX_STEPS
from langgoal_envs.doom.expert import DoomExpert, success

EPISODES = 100


@pytest.mark.parametrize("env_id", tuple(langgoal_envs.DOOM_ENVS))
def test_expert_succeeds_on_95_percent(env_id):
    successes, longest = success(env_id, EPISODES, first_seed=10_000)
    assert successes / EPISODES >= 0.95, f"{env_id}: {successes}/{EPISODES}"
    assert longest <= MAX_STEPS[gym.spec(env_id).kwargs.get("variant", "single")]


def test_expert_refuses_other_envs_and_unbound_use():
    with pytest.raises(RuntimeError, match="bind"):
        DoomExpert().act(None)
    env = gym.make("LangGoal/KGW-Single-v0")
    with pytest.raises(TypeError, match="Doom"):
        DoomExpert().bind(env)
    env.close()


def test_the_evaluation_oracle_is_this_expert():
    assert isinstance(oracle("LangGoal/Doom-Hard-v0"), DoomExpert)


def test_gallery_picture(tmp_path):
    from langgoal_envs.doom import gallery

    out = tmp_path / "gallery.png"
    assert gallery.main([str(out), "--seed", "4"]) == 0
    assert out.stat().st_size > 10_000
    title, frames = gallery.episode_frames("LangGoal/Doom-Easy-v0", 4)
    # labelled first and last frames, and the frame before the target is reached, where it is still in view
    assert frames[0][1] == "step 0: start" and frames[-1][1].endswith("last frame (success)")
    assert re.fullmatch(r"step \d+: [A-Za-z]+ next", frames[1][1]) and len(frames) == 3
    assert not np.array_equal(frames[1][0], frames[2][0])
    rows = [gallery.episode_frames(env_id, 4 + k)[0] for k, env_id in enumerate(["LangGoal/Doom-Easy-v0", "LangGoal/Doom-Medium-v0"])]
    missions = [t.split('"')[1] for t in rows]
    assert missions[0] != missions[1]  # each row its own mission (seed S + row)
