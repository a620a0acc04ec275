"""Teachers (appendix D): properties over random KrazyGrid episodes (hypothesis)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import langgoal_envs  # noqa: F401
from langgoal_envs.teachers import (
    ACTRCE,
    ACTRCE_MINUS,
    PESSIMISTIC,
    Advice,
    Discouraging,
    Knowledgeable,
    Optimistic,
    Pessimistic,
    advise,
    teacher_group,
)

ENVS = {env_id: gym.make(env_id, instructions="goal_space") for env_id in
        ("LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0", "LangGoal/KGW-Compose-v0")}
ALL = {"knowledgeable": Knowledgeable(k=None), "discouraging": Discouraging(k=None),
       "optimistic": Optimistic(k=None), "pessimistic": Pessimistic(k=None)}


def play(env_id: str, seed: int, actions: list[int]) -> list[dict]:
    """Step infos of one whole episode (actions cycled until it ends)."""
    env = ENVS[env_id]
    env.reset(seed=seed)
    infos, t = [], 0
    while True:
        _, _, terminated, truncated, info = env.step(actions[t % len(actions)] % env.action_space.n)
        infos.append(info)
        t += 1
        if terminated or truncated:
            return infos


episodes = st.tuples(
    st.sampled_from(sorted(ENVS)),
    st.integers(0, 2**31 - 1),
    st.lists(st.integers(0, 4), min_size=1, max_size=60),
)


@settings(max_examples=150, deadline=None)
@given(episodes)
def test_teacher_properties(episode):
    env_id, seed, actions = episode
    infos = play(env_id, seed, actions)
    env = ENVS[env_id].unwrapped
    language = env.language
    rng = np.random.default_rng(seed)
    advice = {name: teacher.advise(language, infos[-1], rng) for name, teacher in ALL.items()}

    # knowledgeable: each advice earns exactly one reward 1, at the step it became true
    for a in advice["knowledgeable"]:
        assert a.reward == 1.0
        rewards = env.instruction_reward(a.instruction, infos)
        assert rewards.sum() == 1
        first = next(t for t, info in enumerate(infos) if language.satisfied(a.instruction, info))
        assert rewards[first] == 1
    # ... and it names everything the grammar says was achieved (advice pool only)
    achieved = {g for g in language.advice_pool if env.instruction_reward(g, infos).sum() == 1}
    assert {a.instruction for a in advice["knowledgeable"]} == achieved
    # discouraging: desired, unachieved, reward 0 throughout
    for a in advice["discouraging"]:
        assert a.reward == 0.0 and a.instruction in language.desired
        assert not env.instruction_reward(a.instruction, infos).any()
    assert {a.instruction for a in advice["discouraging"]} == {g for g in language.advice_pool if g in language.desired} - achieved
    # optimistic always desired, pessimistic never; together they are the knowledgeable advice
    assert all(a.instruction in language.desired and a.reward == 1 for a in advice["optimistic"])
    assert all(a.instruction not in language.desired and a.reward == 1 for a in advice["pessimistic"])
    assert {a.instruction for a in advice["optimistic"] + advice["pessimistic"]} == achieved
    # the episode's own reward agrees with the teachers
    assert infos[-1]["success"] == (env.instruction_reward(infos[-1]["mission"], infos).sum() == 1)


def test_knowledgeable_describes_lava_and_avoid():
    """Reaching lava in single-goal: 'Reach c lava' and 'Avoid any goal' (the episode ended goal-free)."""
    language = ENVS["LangGoal/KGW-Single-v0"].unwrapped.language
    info = {"achieved_mask": 1 << 3, "ended": True}  # red lava
    said = {a.instruction for a in Knowledgeable(k=None).advise(language, info, np.random.default_rng(0))}
    assert said == {"Reach red lava", "Avoid any goal"}
    assert [a.instruction for a in Optimistic(k=None).advise(language, info, np.random.default_rng(0))] == []
    assert {a.instruction for a in Discouraging(k=None).advise(language, info, np.random.default_rng(0))} == {
        "Reach red goal", "Reach blue goal", "Reach green goal"}


def test_k_limits_advice_and_sampling_uses_the_rng():
    language = ENVS["LangGoal/KGW-Compose-v0"].unwrapped.language
    info = {"achieved_mask": 0b000011, "ended": True}  # red and blue goal
    everything = Knowledgeable(k=None).advise(language, info, np.random.default_rng(0))
    assert len(everything) > 3
    picks = {Knowledgeable(k=1).advise(language, info, np.random.default_rng(s))[0] for s in range(40)}
    assert len(picks) > 1 and picks <= set(everything)
    assert len(Knowledgeable(k=3).advise(language, info, np.random.default_rng(0))) == 3
    a = Knowledgeable(k=2).advise(language, info, np.random.default_rng(7))
    assert a == Knowledgeable(k=2).advise(language, info, np.random.default_rng(7))  # reproducible
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="k="):
            Knowledgeable(k=bad)
    for bad in (True, np.True_):  # True is 1 to Python: refused, not taken as k = 1
        with pytest.raises(ValueError, match=r"k=(True|np\.True_) \(bool\); it must be an int >= 1 \(or None: all"):
            Knowledgeable(k=bad)


def test_groups():
    assert [type(t) for t in ACTRCE] == [Knowledgeable, Discouraging]
    assert [type(t) for t in ACTRCE_MINUS] == [Optimistic, Discouraging]
    assert [type(t) for t in PESSIMISTIC] == [Pessimistic]
    assert teacher_group("actrce") == ACTRCE and teacher_group("actrce-minus") == ACTRCE_MINUS
    with pytest.raises(ValueError, match="actrce"):
        teacher_group("nice")
    language = ENVS["LangGoal/KGW-Single-v0"].unwrapped.language
    info = {"achieved_mask": 1, "ended": True}  # red goal
    out = advise(ACTRCE, language, info, np.random.default_rng(0))
    assert out[0] in (Advice("Reach red goal", 1.0), Advice("Avoid any lava", 1.0))
    assert out[1].reward == 0.0 and out[1].instruction in ("Reach blue goal", "Reach green goal")
    assert len(out) == 2


def test_teachers_never_speak_held_out_instructions():
    language = ENVS["LangGoal/KGW-Compose-v0"].unwrapped.language
    held_out = set(language.instructions("test"))
    for mask in range(64):
        info = {"achieved_mask": mask, "ended": True}
        for teacher in ALL.values():
            assert not {a.instruction for a in teacher.advise(language, info, np.random.default_rng(0))} & held_out


@pytest.mark.parametrize("family", ["kgw", "doom"])
@pytest.mark.parametrize("info, says", [
    ({}, r"info=\{\} lacks \["),
    ({"ended": True, "objects": ()}, r"lacks \['(achieved_mask|reached)'\]"),
    ([1, 2], r"info=\[1, 2\] \(list\) is not a step info"),
])
def test_teachers_name_an_info_without_what_they_read(family, info, says):
    # Every teacher group, positive and negative advice: a ValueError naming the keys, not a KeyError from a rule.
    if family == "doom":
        pytest.importorskip("vizdoom")
        from langgoal_envs.doom.language import doom_language as make_language
    else:
        from langgoal_envs.kgw.language import kgw_language as make_language
    language = make_language("single")
    for group in (ACTRCE, ACTRCE_MINUS, PESSIMISTIC):
        with pytest.raises(ValueError, match=says):
            advise(group, language, info, np.random.default_rng(0))
