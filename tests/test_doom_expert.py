"""The scripted Doom expert solves >= 95% of the episodes of every Doom env (so every env is solvable)."""

from __future__ import annotations

import gymnasium as gym
import pytest

import langgoal_envs
from langgoal_envs.agents import oracle
from langgoal_envs.doom.expert import DoomExpert

EPISODES = 100


@pytest.mark.parametrize("env_id", tuple(langgoal_envs.DOOM_ENVS))
def test_expert_succeeds_on_95_percent(env_id):
    env = gym.make(env_id)
    expert = DoomExpert().bind(env)
    successes, lengths = 0, []
    for seed in range(EPISODES):
        obs, info = env.reset(seed=10_000 + seed)
        expert.reset()
        while True:
            obs, reward, terminated, truncated, info = env.step(expert.act(obs))
            if terminated or truncated:
                break
        successes += info["success"]
        lengths.append(info["step"])
    env.close()
    assert successes / EPISODES >= 0.95, f"{env_id}: {successes}/{EPISODES}"
    assert max(lengths) <= env.unwrapped.max_steps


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
