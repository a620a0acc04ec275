"""KrazyGrid World follows the paper's rules (appendix A, section 4.1), one test each.

Also holds small helpers (read a layout from an observation, plan a path)
that the other KGW tests import.
"""

from __future__ import annotations

import re
from collections import deque

import gymnasium as gym
import numpy as np
import pytest

import langgoal_envs  # noqa: F401  (registers the envs)
from langgoal_envs.kgw import rules
from langgoal_envs.kgw.language import KGW_SYNONYMS, kgw_language
from langgoal_envs.language.base import SPLIT_NAMES, synonym_variants, words

SINGLE, SIX_LAVA, COMPOSE = "LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0", "LangGoal/KGW-Compose-v0"
RED, BLUE, GREEN = range(3)

# ------------------------------------------------------------------ appendix A, verbatim
PAPER_SINGLE_G = (
    "Reach red goal, Reach blue goal, Reach green goal, Reach red lava, Reach blue lava, "
    "Reach green lava, Avoid any lava, Avoid any goal"
)
PAPER_SINGLE_GD = "Reach red goal, Reach blue goal, Reach green goal"
PAPER_COMPOSE_GD = (
    "Reach red goal, Reach blue goal, Reach green goal, Reach red goal and Reach blue goal, "
    "Reach blue goal and Reach red goal, Reach red goal or Reach blue goal, Reach blue goal or Reach red goal, "
    "Reach red goal and Reach green goal, Reach green goal and Reach red goal, Reach red goal or Reach green goal, "
    "Reach green goal or Reach red goal, Reach blue goal and Reach green goal, Reach green goal and Reach blue goal, "
    "Reach blue goal or Reach green goal, Reach green goal or Reach blue goal, Reach red goal and Avoid any lava, "
    "Avoid any lava and Reach red goal, Reach blue goal and Avoid any lava, Avoid any lava and Reach blue goal, "
    "Reach green goal and Avoid any lava, Avoid any lava and Reach green goal"
)
PAPER_COMPOSE_MORE = (
    "Reach red lava or Reach blue lava, Reach blue lava or Reach red lava, Reach red lava or Reach green lava, "
    "Reach green lava or Reach red lava, Reach blue lava or Reach green lava, Reach green lava or Reach blue lava, "
    "Reach red lava, Reach red lava and Avoid any goal, Avoid any goal and Reach red lava, Reach blue lava, "
    "Reach blue lava and Avoid any goal, Avoid any goal and Reach blue lava, Reach green lava, "
    "Reach green lava and Avoid any goal, Avoid any goal and Reach green lava, Avoid any lava and Avoid any goal, "
    "Avoid any goal and Avoid any lava"
)


def _paper(text: str) -> set[str]:
    return {t.strip() for t in text.split(",")}


# ------------------------------------------------------------------------------ helpers
def layout(obs: dict) -> tuple[np.ndarray, np.ndarray, int]:
    """(function[81], colour[81] (-1 on normal tiles), agent cell) decoded from an observation."""
    image = obs["image"].reshape(rules.N_CELLS, len(rules.CHANNELS))
    function = image[:, :3].argmax(1)
    colour = np.where(function != rules.NORMAL, image[:, 3:6].argmax(1), -1)
    return function, colour, int(image[:, rules.AGENT_CHANNEL].argmax())


def cell_of(obs: dict, function: int, colour: int) -> int:
    """The cell of the first tile with that function and colour."""
    f, c, _ = layout(obs)
    return int(np.flatnonzero((f == function) & (c == colour))[0])


def path(obs: dict, target: int) -> list[int] | None:
    """Shortest actions from the agent to ``target`` crossing normal tiles only, or None."""
    function, _, start = layout(obs)
    prev: dict[int, tuple[int, int] | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell == target:
            actions = []
            while prev[cell] is not None:
                cell, action = prev[cell]
                actions.append(action)
            return actions[::-1]
        for action in (rules.UP, rules.DOWN, rules.LEFT, rules.RIGHT):
            nxt = int(rules.NEXT[cell, action])
            if nxt not in prev and (nxt == target or function[nxt] == rules.NORMAL):
                prev[nxt] = (cell, action)
                queue.append(nxt)
    return None


def layout_with_paths(env, targets, mission, seed=0):
    """Reset from ``seed`` on until every target can be walked to in order without touching other tiles."""
    for s in range(seed, seed + 1000):
        obs, info = env.reset(seed=s, options={"mission": mission})
        ok, pos = True, layout(obs)[2]
        for f, c in targets:
            tgt = cell_of(obs, f, c)
            # plan from the current position: pretend the agent stands on `pos`
            fake = {"image": obs["image"].copy()}
            flat = fake["image"].reshape(rules.N_CELLS, -1)
            flat[:, rules.AGENT_CHANNEL] = 0
            flat[pos, rules.AGENT_CHANNEL] = 1
            if path(fake, tgt) is None:
                ok = False
                break
            pos = tgt
        if ok:
            return obs, info
    raise AssertionError(f"no layout with clean paths to {targets}")


def run_to(env, obs, function, colour):
    """Step along a clean path to a tile; returns the list of step results."""
    actions = path(obs, cell_of(obs, function, colour))
    out = []
    for a in actions:
        out.append(env.step(a))
    return out


# ------------------------------------------------------------------------------- tests
def test_grid_is_9x9_with_7_channels():
    for env_id in (SINGLE, SIX_LAVA, COMPOSE):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        assert env.observation_space["image"].shape == (9, 9, 7)
        assert obs["image"].shape == (9, 9, 7)


@pytest.mark.parametrize("env_id,n_lava", [(SINGLE, 3), (SIX_LAVA, 6), (COMPOSE, 3)])
def test_three_goals_of_distinct_colours_and_n_lavas_each_colour(env_id, n_lava):
    env = gym.make(env_id)
    for seed in range(200):
        obs, _ = env.reset(seed=seed)
        function, colour, agent = layout(obs)
        assert sorted(colour[function == rules.GOAL]) == [RED, BLUE, GREEN]
        lava = colour[function == rules.LAVA]
        assert len(lava) == n_lava
        assert set(lava) == {RED, BLUE, GREEN}
        assert function[agent] == rules.NORMAL  # the agent starts on a free cell


def test_layouts_are_random_per_reset():
    env = gym.make(SINGLE)
    env.reset(seed=0)
    seen = {env.reset()[0]["image"].tobytes() for _ in range(50)}
    assert len(seen) == 50
    # the colours of lavas beyond the first three are random too
    env6 = gym.make(SIX_LAVA)
    counts = set()
    for seed in range(60):
        function, colour, _ = layout(env6.reset(seed=seed)[0])
        counts.add(tuple(np.bincount(colour[function == rules.LAVA], minlength=3)))
    assert len(counts) > 3


def test_observation_encoding_function_colour_agent_planes():
    env = gym.make(COMPOSE)
    obs, _ = env.reset(seed=3)
    image = obs["image"].reshape(81, 7)
    assert image.dtype == np.uint8 and set(np.unique(image)) <= {0, 1}
    assert (image[:, 0:3].sum(1) == 1).all()  # one function per cell
    normal = image[:, 0] == 1
    assert (image[normal, 3:6].sum(1) == 0).all()  # normal tiles have no colour
    assert (image[~normal, 3:6].sum(1) == 1).all()  # goals and lavas exactly one
    assert image[:, 6].sum() == 1  # one agent
    start = int(image[:, 6].argmax())
    obs2, *_ = env.step(rules.UP if start >= 9 else rules.DOWN)
    moved = int(obs2["image"].reshape(81, 7)[:, 6].argmax())
    assert moved != start and obs2["image"].reshape(81, 7)[:, 6].sum() == 1
    # tile planes never change: only the agent plane does
    np.testing.assert_array_equal(obs2["image"][..., :6], obs["image"][..., :6])
    assert list(rules.CHANNELS) == ["normal", "goal", "lava", "red", "blue", "green", "agent"]


def test_actions_and_names():
    single, compose = gym.make(SINGLE), gym.make(COMPOSE)
    assert single.action_space.n == 4 and compose.action_space.n == 5
    assert single.unwrapped.action_names == ("up", "down", "left", "right")
    assert compose.unwrapped.action_names == ("up", "down", "left", "right", "flag")
    assert (rules.NEXT[40] == [31, 49, 39, 41, 40]).all()  # from the centre: up, down, left, right, flag


def test_border_bump_stays_put():
    env = gym.make(SINGLE)
    for seed in range(100):
        obs, _ = env.reset(seed=seed)
        function, _, agent = layout(obs)
        if agent < 9:  # top row: "up" bumps the border
            obs2, reward, terminated, truncated, info = env.step(rules.UP)
            assert layout(obs2)[2] == agent and not terminated and info["step"] == 1
            return
    pytest.fail("no top-row start in 100 seeds")


def _idle_layout(env, mission):
    """A layout where the agent can stand still by bumping into the top border."""
    for seed in range(2000):
        obs, _ = env.reset(seed=seed, options={"mission": mission})
        function, _, agent = layout(obs)
        column = [agent - 9 * k for k in range(agent // 9 + 1)]
        if all(function[c] == rules.NORMAL for c in column):
            return obs, agent // 9
    raise AssertionError("no layout with a free column above the agent")


@pytest.mark.parametrize("env_id,limit", [(SINGLE, 25), (SIX_LAVA, 25), (COMPOSE, 50)])
def test_truncated_after_T_steps(env_id, limit):
    env = gym.make(env_id)
    assert env.unwrapped.max_steps == limit
    _idle_layout(env, "Reach red goal")
    for t in range(1, limit + 1):
        _, reward, terminated, truncated, info = env.step(rules.UP)  # walk up, then bump the border
        assert not terminated and reward == 0
        assert truncated == (t == limit) and info["step"] == t
    with pytest.raises(RuntimeError, match="reset"):
        env.step(rules.UP)
    # the limit is configurable, validated
    assert gym.make(env_id, max_steps=7).unwrapped.max_steps == 7
    with pytest.raises(ValueError, match="max_steps"):
        gym.make(env_id, max_steps=0)


@pytest.mark.parametrize("function", [rules.GOAL, rules.LAVA])
@pytest.mark.parametrize("colour", [RED, BLUE, GREEN])
def test_single_ends_on_any_goal_or_lava(function, colour):
    env = gym.make(SINGLE)
    obs, _ = layout_with_paths(env, [(function, colour)], "Reach red goal")
    steps = run_to(env, obs, function, colour)
    for _, _, terminated, truncated, _ in steps[:-1]:
        assert not terminated and not truncated
    _, reward, terminated, truncated, info = steps[-1]
    assert terminated and not truncated and info["ended"]
    name = f"{rules.COLOURS[colour]} {rules.FUNCTIONS[function]}"
    assert info["achieved"] == (name,)
    assert reward == float(function == rules.GOAL and colour == RED) == float(info["success"])


def test_compose_ends_on_lava():
    env = gym.make(COMPOSE)
    obs, _ = layout_with_paths(env, [(rules.LAVA, GREEN)], "Reach red goal")
    _, reward, terminated, truncated, info = run_to(env, obs, rules.LAVA, GREEN)[-1]
    assert terminated and not truncated and reward == 0 and info["achieved"] == ("green lava",)


def test_compose_ends_on_two_different_goals():
    env = gym.make(COMPOSE)
    mission = "Reach blue goal and Reach red goal"
    obs, _ = layout_with_paths(env, [(rules.GOAL, RED), (rules.GOAL, BLUE)], mission)
    steps = run_to(env, obs, rules.GOAL, RED)
    obs, reward, terminated, _, info = steps[-1]
    assert not terminated and reward == 0 and info["achieved"] == ("red goal",) and not info["success"]
    # stepping off and back onto the same goal does not count twice
    function, _, here = layout(obs)
    for a in (rules.UP, rules.DOWN, rules.LEFT, rules.RIGHT):
        nxt = int(rules.NEXT[here, a])
        if nxt != here and function[nxt] == rules.NORMAL:
            back = {rules.UP: rules.DOWN, rules.DOWN: rules.UP, rules.LEFT: rules.RIGHT, rules.RIGHT: rules.LEFT}[a]
            env.step(a)
            obs, _, terminated, _, _ = env.step(back)
            assert not terminated
            break
    steps = run_to(env, obs, rules.GOAL, BLUE)
    _, reward, terminated, truncated, info = steps[-1]
    assert terminated and not truncated and reward == 1 and info["success"]
    assert info["achieved"] == ("red goal", "blue goal")


def test_compose_successful_flag_ends_the_episode():
    env = gym.make(COMPOSE)
    obs, _ = layout_with_paths(env, [(rules.GOAL, GREEN)], "Reach green goal")
    _, reward, terminated, _, info = run_to(env, obs, rules.GOAL, GREEN)[-1]
    assert reward == 1 and info["success"] and not terminated  # reached, but the episode goes on
    _, reward, terminated, truncated, info = env.step(rules.FLAG)
    assert terminated and not truncated and reward == 0 and info["success"]  # the reward came once, earlier


def test_flag_with_unaccomplished_mission_changes_only_the_step_counter():
    env = gym.make(COMPOSE)
    obs, info = env.reset(seed=2, options={"mission": "Reach red goal and Reach blue goal"})
    for t in range(1, 6):
        obs2, reward, terminated, truncated, info2 = env.step(rules.FLAG)
        assert not terminated and not truncated and reward == 0
        np.testing.assert_array_equal(obs2["image"], obs["image"])
        np.testing.assert_array_equal(obs2["history"], obs["history"])
        assert obs2["mission"] == obs["mission"]
        assert info2["step"] == t
        assert {k: v for k, v in info2.items() if k != "step"} == {k: v for k, v in info.items() if k != "step"}


def test_history_vector_records_what_was_reached():
    env = gym.make(COMPOSE)
    assert rules.EVENT_NAMES == ("red goal", "blue goal", "green goal", "red lava", "blue lava", "green lava")
    obs, _ = layout_with_paths(env, [(rules.GOAL, BLUE), (rules.LAVA, RED)], "Reach blue goal")
    assert obs["history"].tolist() == [0] * 6 and obs["history"].dtype == np.int8
    steps = run_to(env, obs, rules.GOAL, BLUE)
    assert all(s[0]["history"].tolist() == [0] * 6 for s in steps[:-1])
    obs = steps[-1][0]
    assert obs["history"].tolist() == [0, 1, 0, 0, 0, 0]
    obs, _, terminated, _, info = run_to(env, obs, rules.LAVA, RED)[-1]
    assert obs["history"].tolist() == [0, 1, 0, 1, 0, 0] and terminated
    assert "history" not in gym.make(SINGLE).observation_space.spaces


def test_goal_spaces_are_appendix_a_lists():
    single, compose = kgw_language("single"), kgw_language("compose")
    assert len(single.goal_space) == 8 and set(single.goal_space) == _paper(PAPER_SINGLE_G)
    assert len(single.desired) == 3 and single.desired == _paper(PAPER_SINGLE_GD)
    assert len(_paper(PAPER_COMPOSE_GD)) == 21 and len(_paper(PAPER_COMPOSE_MORE)) == 17
    assert compose.desired == _paper(PAPER_COMPOSE_GD)
    assert len(compose.goal_space) == 38
    assert set(compose.goal_space) == _paper(PAPER_COMPOSE_GD) | _paper(PAPER_COMPOSE_MORE)


def _code(*events: str, ended: bool = False) -> dict:
    mask = sum(1 << rules.EVENT_NAMES.index(e) for e in events)
    return {"achieved_mask": mask, "ended": ended}


def test_and_or_semantics():
    language = kgw_language("compose")
    red, blue = "Reach red goal", "Reach blue goal"
    for ended in (False, True):
        assert not language.satisfied(f"{red} and {blue}", _code("red goal", ended=ended))
        assert language.satisfied(f"{red} and {blue}", _code("red goal", "blue goal", ended=ended))
        assert language.satisfied(f"{red} or {blue}", _code("blue goal", ended=ended))
        assert language.satisfied(f"{red} or {blue}", _code("red goal", ended=ended))
        assert not language.satisfied(f"{red} or {blue}", _code("green goal", ended=ended))
    # every composition is exactly its connective over its parts (the 8 singletons), for every code
    singletons = kgw_language("single")
    for instruction in language.goal_space:
        for op in (" and ", " or "):
            if op in instruction:
                a, b = instruction.split(op)
                for mask in range(64):
                    for ended in (False, True):
                        info = {"achieved_mask": mask, "ended": ended}
                        parts = (singletons.satisfied(a, info), singletons.satisfied(b, info))
                        assert language.satisfied(instruction, info) == (all(parts) if op == " and " else any(parts))


def test_or_is_rewarded_when_either_part_is_reached_in_the_env():
    env = gym.make(COMPOSE)
    obs, _ = layout_with_paths(env, [(rules.GOAL, BLUE)], "Reach red goal or Reach blue goal")
    steps = run_to(env, obs, rules.GOAL, BLUE)
    assert [s[1] for s in steps] == [0.0] * (len(steps) - 1) + [1.0]
    assert steps[-1][4]["success"]


def test_avoid_is_judged_when_the_episode_ends():
    """Documented choice: "Avoid any X" holds at the episode's end if no X was entered."""
    single = gym.make(SINGLE)
    # reaching a goal ends the episode without lava: "Avoid any lava" is rewarded at that final step
    obs, _ = layout_with_paths(single, [(rules.GOAL, RED)], "Avoid any lava")
    steps = run_to(single, obs, rules.GOAL, RED)
    assert [s[1] for s in steps] == [0.0] * (len(steps) - 1) + [1.0]
    # entering lava: never
    obs, _ = layout_with_paths(single, [(rules.LAVA, RED)], "Avoid any lava")
    assert sum(s[1] for s in run_to(single, obs, rules.LAVA, RED)) == 0
    # running out of time without touching anything satisfies both avoid goals, at the last step only
    for mission in ("Avoid any lava", "Avoid any goal"):
        _idle_layout(single, mission)
        rewards = [single.step(rules.UP)[1] for _ in range(25)]
        assert rewards == [0.0] * 24 + [1.0]
    # compose: "Reach c goal and Avoid any lava" needs the flag (or another end) after the goal
    compose = gym.make(COMPOSE)
    obs, _ = layout_with_paths(compose, [(rules.GOAL, GREEN)], "Reach green goal and Avoid any lava")
    steps = run_to(compose, obs, rules.GOAL, GREEN)
    assert sum(s[1] for s in steps) == 0 and not steps[-1][4]["success"]
    _, reward, terminated, _, info = compose.step(rules.FLAG)
    assert reward == 1 and terminated and info["success"]


def test_reward_is_at_most_one_per_episode_and_matches_instruction_reward():
    env = gym.make(COMPOSE, instructions="goal_space")
    actions = np.random.default_rng(0).integers(5, size=3000)
    env.reset(seed=0)
    infos, rewards = [], []
    for a in actions:
        _, reward, terminated, truncated, info = env.step(int(a))
        infos.append(info)
        rewards.append(reward)
        if terminated or truncated:
            assert sum(rewards) <= 1
            np.testing.assert_array_equal(env.unwrapped.instruction_reward(info["mission"], infos), rewards)
            assert (sum(rewards) == 1) == info["success"]
            infos, rewards = [], []
            env.reset()


@pytest.mark.parametrize("variant", ["single", "compose"])
def test_splits(variant):
    language = kgw_language(variant)
    data = language.split_data
    assert isinstance(data.version, int) and data.version >= 1 and data.description
    assert language.split_version == data.version
    train, test = set(language.instructions("train")), set(language.instructions("test"))
    assert set(data.splits) == set(SPLIT_NAMES)
    assert train <= language.desired and test <= language.desired
    if variant == "compose":
        assert train.isdisjoint(test) and len(test) >= 1
        assert train | test == language.desired
        assert not test & set(language.advice_pool)  # teachers never speak held-out instructions
    else:
        assert train == test == language.desired  # documented: 3 singletons, evaluated on held-out layouts
    train_words = {w for t in train for w in words(t)}
    assert {w for t in test for w in words(t)} <= train_words
    # syn splits: every instruction with exactly one word replaced by a synonym from the table
    for base, syn in (("train", "train-syn"), ("test", "test-syn")):
        expected = [v for t in language.instructions(base) for v in synonym_variants(t, KGW_SYNONYMS)]
        assert list(language.instructions(syn)) == expected
        for t in language.instructions(syn):
            assert language.canonical(t) in set(language.instructions(base))
            changed = [w for w in words(t) if w not in train_words]
            assert 1 <= len(changed) <= 2  # one word or a two-word phrase ("get to")


def test_instructions_argument_picks_the_split():
    env = gym.make(COMPOSE, instructions="test")
    missions = {env.reset(seed=s)[0]["mission"] for s in range(100)}
    assert missions == set(kgw_language("compose").instructions("test"))
    env = gym.make(COMPOSE, instructions=["Reach red lava"])
    assert env.reset(seed=0)[0]["mission"] == "Reach red lava"
    with pytest.raises(ValueError, match="Fly to the moon"):
        gym.make(COMPOSE, instructions=["Fly to the moon"])
    with pytest.raises(ValueError, match="split"):
        gym.make(COMPOSE, instructions="validation")
    with pytest.raises(ValueError, match="n_lava"):
        gym.make(SINGLE, n_lava=2)
    with pytest.raises(ValueError, match="mission"):
        env.reset(options={"missions": "Reach red goal"})


def test_info_carries_success_and_achievements():
    env = gym.make(SINGLE)
    _, info = env.reset(seed=0)
    assert {"success", "achieved_mask", "achieved", "ended", "step", "mission"} <= set(info)
    assert info["success"] is False and info["achieved"] == () and info["step"] == 0


@pytest.mark.parametrize("make", [
    lambda **kw: gym.make(SINGLE, **kw),
    lambda **kw: gym.make_vec(SINGLE, num_envs=2, vectorization_mode="vector_entry_point", **kw),
])
def test_bad_arguments_are_refused_by_name(make):
    for kwargs, name in (
        ({"tile_size": 0}, "tile_size=0"), ({"tile_size": -3}, "tile_size=-3"), ({"tile_size": 2.5}, "tile_size=2.5"),
        ({"tile_size": True}, "tile_size=True"), ({"max_steps": True}, "max_steps=True"),
        ({"tile_size": 20000}, "tile_size=20000 (int); it must be an int from 1 to 256"),  # 97 GB frames before
        ({"max_steps": 7.0}, "max_steps=7.0"), ({"n_lava": True}, "n_lava=True"), ({"n_lava": np.True_}, f"n_lava={np.True_!r}"),
    ):
        with pytest.raises(ValueError, match=re.escape(name)):
            make(**kwargs)
    env = make(tile_size=1, render_mode="rgb_array", max_steps=np.int64(3))  # the smallest tile still draws
    env.reset(seed=0)
    frames = env.render()
    assert (frames if isinstance(frames, np.ndarray) else frames[0]).shape == (9, 9, 3)


def test_num_envs_must_be_a_positive_int():
    for bad in (True, False, 0, -1, 2.0, "2", None):
        with pytest.raises(ValueError, match=re.escape(f"num_envs={bad!r}")):
            gym.make_vec(SINGLE, num_envs=bad, vectorization_mode="vector_entry_point")
    assert gym.make_vec(SINGLE, num_envs=np.int64(2), vectorization_mode="vector_entry_point").num_envs == 2
