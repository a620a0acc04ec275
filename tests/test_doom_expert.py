"""The scripted Doom expert solves >= 95% of the episodes of every Doom env (so every env is solvable)."""

from __future__ import annotations

import gymnasium as gym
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
