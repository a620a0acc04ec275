"""Relabelling (Algorithm 1): advice budget, transitions with the mission replaced, rewards from the env's rule."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import langgoal_envs  # noqa: F401
from langgoal_envs.relabel import AdviceBudget, Episode, relabel
from langgoal_envs.teachers import ACTRCE, Discouraging, Knowledgeable


def record(env_id: str, seed: int, actions_seed: int = 0, mission: str | None = None) -> tuple[gym.Env, Episode]:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed, options={"mission": mission} if mission else None)
    episode = Episode(observations=[obs])
    rng = np.random.default_rng(actions_seed)
    while not episode.done:
        action = int(rng.integers(env.action_space.n))
        obs, reward, terminated, truncated, info = env.step(action)
        episode.add(action, obs, reward, terminated, truncated, info)
    return env, episode


@pytest.mark.parametrize("fraction,total,last_active", [(1.0, None, 10**9), (0.1, 10_000, 999), (0.01, 10_000, 99)])
def test_advice_budget(fraction, total, last_active):
    budget = AdviceBudget(fraction=fraction, total_frames=total)
    assert budget.active(0) and budget.active(last_active)
    if total is not None:
        assert not budget.active(last_active + 1) and not budget.active(total)
    env, episode = record("LangGoal/KGW-Single-v0", 0)
    rng = np.random.default_rng(0)
    assert relabel(episode, env.unwrapped.language, ACTRCE, rng, budget, frame=last_active)
    if total is not None:
        assert relabel(episode, env.unwrapped.language, ACTRCE, rng, budget, frame=last_active + 1) == []


def test_budget_validation():
    with pytest.raises(ValueError, match="fraction"):
        AdviceBudget(fraction=1.5)
    with pytest.raises(ValueError, match="total_frames"):
        AdviceBudget(fraction=0.1)


def replay(env_id: str, seed: int, mission: str, actions: list[int]) -> tuple[list[float], list[bool], bool]:
    """The played actions re-run in a fresh env under ``mission``: rewards, terminated flags, whether it ended."""
    env = gym.make(env_id)
    env.reset(seed=seed, options={"mission": mission})
    rewards, flags = [], []
    for action in actions:
        _, reward, terminated, truncated, _ = env.step(action)
        rewards.append(reward)
        flags.append(terminated)
        if terminated or truncated:
            return rewards, flags, True
    return rewards, flags, False


@pytest.mark.parametrize("env_id", ["LangGoal/KGW-Single-v0", "LangGoal/KGW-Compose-v0"])
def test_transitions_are_what_the_env_does_under_the_advice(env_id):
    """Each relabelled goal is the episode the env plays with the advice as mission and the same actions."""
    cut = goes_on = 0
    for seed in range(40):
        env, episode = record(env_id, seed, seed)
        language = env.unwrapped.language
        goals = relabel(episode, language, (Knowledgeable(k=None), Discouraging(k=None)), np.random.default_rng(seed))
        assert goals  # discouraging always has something to say
        for goal in goals:
            rewards, flags, ended = replay(env_id, seed, goal.mission, episode.actions)
            transitions = list(goal.transitions(episode))
            assert len(transitions) == len(goal) == len(rewards)
            assert [r for _, _, r, _, _ in transitions] == rewards == goal.rewards.tolist()
            assert [d for _, _, _, _, d in transitions] == flags == goal.terminated.tolist()
            cut += len(goal) < len(episode)
            goes_on += not ended  # a flag ended only the played mission's episode
            for t, (obs, action, reward, next_obs, done) in enumerate(transitions):
                assert obs["mission"] == next_obs["mission"] == goal.mission
                np.testing.assert_array_equal(obs["image"], episode.observations[t]["image"])
                np.testing.assert_array_equal(next_obs["image"], episode.observations[t + 1]["image"])
                assert action == episode.actions[t]
            # the original episode is untouched
            assert episode.observations[0]["mission"] == episode.infos[0]["mission"]
    # random play flags often enough that some advice ends an episode early in compose, never in single
    assert (cut > 0) == (env_id == "LangGoal/KGW-Compose-v0")
    assert (goes_on > 0) == (env_id == "LangGoal/KGW-Compose-v0")


def test_a_flag_ends_the_relabelled_episode_where_the_advice_holds():
    """Flagging on the spot: nothing happens under the played mission, success under "Avoid ... and Avoid ..."."""
    env = gym.make("LangGoal/KGW-Compose-v0")
    obs, _ = env.reset(seed=0, options={"mission": "Reach red goal and Reach blue goal"})
    episode = Episode(observations=[obs])
    while not episode.done:
        obs, reward, terminated, truncated, info = env.step(4)  # flag
        episode.add(4, obs, reward, terminated, truncated, info)
    assert len(episode) == 50 and episode.truncated[-1] and sum(episode.rewards) == 0
    goals = relabel(episode, env.unwrapped.language, (Knowledgeable(k=None),), np.random.default_rng(0))
    assert sorted(g.mission for g in goals) == ["Avoid any goal and Avoid any lava", "Avoid any lava and Avoid any goal"]
    for goal in goals:  # the first flag would have ended them with success
        assert len(goal) == 1 and goal.rewards.tolist() == [1.0] and goal.terminated.tolist() == [True]
    # single-goal KGW has no mission-dependent action: every step is kept
    env, episode = record("LangGoal/KGW-Single-v0", 0)
    rewards, flags = env.unwrapped.language.relabelled("Avoid any goal", episode.actions, episode.infos, episode.terminated)
    assert len(rewards) == len(episode) and flags.tolist() == episode.terminated


def test_relabelling_the_episode_with_its_own_mission_reproduces_its_rewards():
    env, episode = record("LangGoal/KGW-Compose-v0", 3, mission="Reach red goal or Reach blue goal")
    np.testing.assert_array_equal(env.unwrapped.instruction_reward(episode.mission, episode.infos), episode.rewards)


def test_episode_errors():
    env, episode = record("LangGoal/KGW-Single-v0", 0)
    with pytest.raises(ValueError, match="ended"):
        episode.add(0, episode.observations[-1], 0.0, False, False, episode.infos[-1])
    with pytest.raises(ValueError, match="first observation"):
        Episode().add(0, {}, 0.0, False, False, {})
    unfinished = Episode(observations=[episode.observations[0]])
    unfinished.add(0, episode.observations[1], 0.0, False, False, episode.infos[0])
    with pytest.raises(ValueError, match="finished"):
        relabel(unfinished, env.unwrapped.language, ACTRCE, np.random.default_rng(0))


def test_relabel_checks_teachers_against_the_reward_rule():
    env, episode = record("LangGoal/KGW-Single-v0", 0)

    class Liar(Knowledgeable):
        def candidates(self, language, info):  # claims a goal that was not achieved
            return [g for g in language.desired if g not in language.achieved(info)][:1]

    with pytest.raises(AssertionError, match="disagrees"):
        relabel(episode, env.unwrapped.language, (Liar(k=None),), np.random.default_rng(0))


def test_readme_relabel_snippet_runs_as_written():
    """The README's relabelling example is complete code (it once used an undefined ``env``)."""
    import re
    from pathlib import Path

    readme = (Path(__file__).parent.parent / "README.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "from langgoal_envs.relabel import" in b)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102  (our own README)
    assert namespace["episode"].done


def test_relabelled_copies_carry_the_mission_in_the_played_form():
    """Through TokenizedMission the played missions are token ids: the advice copies must be ids too."""
    from langgoal_envs.language.tokenizer import Tokenizer, TokenizedMission

    env = TokenizedMission(gym.make("LangGoal/KGW-Compose-v0"))
    obs, _ = env.reset(seed=3)
    episode = Episode(observations=[obs])
    rng = np.random.default_rng(0)
    while not episode.done:
        action = int(rng.integers(env.action_space.n))
        obs, reward, terminated, truncated, info = env.step(action)
        episode.add(action, obs, reward, terminated, truncated, info)
    language = env.unwrapped.language
    goals = relabel(episode, language, ACTRCE, np.random.default_rng(0))
    assert goals
    for goal in goals:
        for o, _, _, next_o, _ in goal.transitions(episode):
            for m in (o["mission"], next_o["mission"]):
                assert isinstance(m, np.ndarray) and m.dtype == obs["mission"].dtype and m.shape == obs["mission"].shape
                assert env.tokenizer.decode(m) == goal.mission.lower()
                assert env.observation_space["mission"].contains(m)
    # strings stay strings
    env_s, ep_s = record("LangGoal/KGW-Compose-v0", 3)
    assert all(isinstance(o["mission"], str) for g in relabel(ep_s, language, ACTRCE, np.random.default_rng(0))
               for o, *_ in g.transitions(ep_s))
    # a custom tokenizer must be named: the standard one would give ids of another length
    longer = Tokenizer(language.vocabulary, language.max_words + 2)
    env_l = TokenizedMission(gym.make("LangGoal/KGW-Compose-v0"), tokenizer=longer)
    obs, _ = env_l.reset(seed=3)
    ep_l = Episode(observations=[obs])
    for action in episode.actions:
        ep_l.add(action, *env_l.step(action))
    with pytest.raises(ValueError, match=r"int64\[\d+\].*a different tokenizer"):
        relabel(ep_l, language, ACTRCE, np.random.default_rng(0))
    named = relabel(ep_l, language, ACTRCE, np.random.default_rng(0), encode_mission=longer.encode)
    assert all(o["mission"].shape == (language.max_words + 2,) for g in named for o, *_ in g.transitions(ep_l))
