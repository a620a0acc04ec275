"""Agent loading (specs, entry points) and the reference agents (random, the KGW oracle)."""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from collections import deque

import gymnasium as gym
import numpy as np
import pytest

import langgoal_envs
from langgoal_envs import agents
from langgoal_envs.evaluation.protocol import PROTOCOL
from langgoal_envs.evaluation.runner import run_episode
from langgoal_envs.kgw import rules
from langgoal_envs.kgw.expert import KGWExpert


def test_builtins_and_entry_points(tmp_path, monkeypatch):
    names = agents.registered_agents()
    assert names["random"] == "langgoal_envs.agents:RandomAgent" and "oracle" in names
    # A real installed distribution on sys.path registering an agent through the entry point group.
    dist = tmp_path / "toy_agents-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-agents\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[langgoal.agents]\ntoy = langgoal_envs.kgw.expert:KGWExpert\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    assert agents.registered_agents()["toy"] == "langgoal_envs.kgw.expert:KGWExpert"
    assert agents.resolve_factory("toy") is KGWExpert


def test_spec_errors():
    with pytest.raises(ValueError, match="unknown agent 'nobody'.*random"):
        agents.resolve_factory("nobody")
    with pytest.raises(ValueError, match="cannot import module 'no_such_mod'"):
        agents.resolve_factory("no_such_mod:make")
    with pytest.raises(ValueError, match="no attribute 'nothing'"):
        agents.resolve_factory("langgoal_envs.agents:nothing")
    with pytest.raises(ValueError, match="not callable"):
        agents.resolve_factory("langgoal_envs.agents:ENTRY_POINT_GROUP")
    env = gym.make("LangGoal/KGW-Single-v0")
    with pytest.raises(TypeError, match="act\\(observation\\)"):
        agents.make_agent(lambda: object(), env, env_id="LangGoal/KGW-Single-v0")


AGENT_FILE = """
import numpy as np
from {helper} import FIRST_ACTION

class Agent:
    def __init__(self, action_space):
        self.action_space = action_space
    def act(self, observation):
        return FIRST_ACTION

def make(action_space):
    return Agent(action_space)
"""


def _write_agent(folder, module, helper):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{helper}.py").write_text("FIRST_ACTION = 0\n")
    (folder / f"{module}.py").write_text(AGENT_FILE.format(helper=helper))


def test_a_module_of_ones_own_is_found_from_its_folder(tmp_path, monkeypatch):
    _write_agent(tmp_path, "lg_cwd_agent", "lg_cwd_helper")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    factory = agents.resolve_factory("lg_cwd_agent:make")
    assert factory.__module__ == "lg_cwd_agent"
    # the folder is searched after Python's own path: a local json.py does not shadow the standard library
    (tmp_path / "json.py").write_text("raise SystemExit('shadowed')\n")
    import json
    assert agents.resolve_factory("json:dumps") is json.dumps


def test_a_file_spec_loads_the_file_and_its_neighbours(tmp_path):
    _write_agent(tmp_path / "sub dir", "lg_file_agent", "lg_file_helper")
    spec = f"{tmp_path / 'sub dir' / 'lg_file_agent.py'}:make"
    factory = agents.resolve_factory(spec)
    env = gym.make("LangGoal/KGW-Single-v0")
    agent = agents.make_agent(spec, env, env_id="LangGoal/KGW-Single-v0")
    assert agent.act(env.reset(seed=0)[0]) == 0
    assert agents.resolve_factory(spec) is factory  # loaded once per process
    with pytest.raises(ValueError, match=r"is not a \.py file \(resolved: .*missing\.py\)"):
        agents.resolve_factory(f"{tmp_path}/missing.py:make")
    (tmp_path / "broken.py").write_text("1/0\n")
    with pytest.raises(ValueError, match=r"loading .*broken\.py failed: ZeroDivisionError"):
        agents.resolve_factory(f"{tmp_path}/broken.py:make")


def test_a_module_found_nowhere_names_both_ways_to_give_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=r"cannot import module 'lg_nowhere'.*from the folder that holds it .*"
                                         r"'path/to/lg_nowhere\.py:factory'"):
        agents.resolve_factory("lg_nowhere:make")


def test_langgoal_evaluate_takes_an_agent_from_the_current_folder(tmp_path):
    # As the issue found it: `langgoal evaluate --agent myagent:MyAgent` from the folder holding myagent.py.
    # -P: the current folder is not put on the path, as for the `langgoal` console script.
    _write_agent(tmp_path, "lg_cli_agent", "lg_cli_helper")
    done = subprocess.run([sys.executable, "-P", "-m", "langgoal_envs.cli", "evaluate", "--agent", "lg_cli_agent:make",
                           "--env", "LangGoal/KGW-Single-v0", "--split", "test", "--no-progress"],
                          cwd=tmp_path, env={**os.environ, "SDL_VIDEODRIVER": "dummy"}, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert re.search(r"LangGoal/KGW-Single-v0 +test +0 +0\.\d{3}", done.stdout), done.stdout


def test_factory_gets_only_what_it_declares():
    env = gym.make("LangGoal/KGW-Compose-v0")
    seen = {}

    class Probe:
        def __init__(self, action_space, training_seed, scale=1):
            seen.update(action_space=action_space, training_seed=training_seed, scale=scale)

        def act(self, obs):
            return 0

    agents.make_agent(Probe, env, env_id="LangGoal/KGW-Compose-v0", training_seed=4, agent_kwargs={"scale": 3})
    assert seen == {"action_space": env.action_space, "training_seed": 4, "scale": 3}

    def anything(**kwargs):
        seen["all"] = sorted(kwargs)
        return Probe(kwargs["action_space"], kwargs["training_seed"])

    agents.make_agent(anything, env, env_id="LangGoal/KGW-Compose-v0")
    assert seen["all"] == ["action_space", "env_id", "observation_space", "training_seed"]


def test_random_agent_reproducible():
    space = gym.spaces.Discrete(5)
    a, b = agents.RandomAgent(space), agents.RandomAgent(gym.spaces.Discrete(5))
    a.reset(seed=7)
    b.reset(seed=7)
    xs, ys = [a.act(None) for _ in range(20)], [b.act(None) for _ in range(20)]
    assert xs == ys and all(isinstance(x, int) and 0 <= x < 5 for x in xs) and len(set(xs)) > 1


def _shortest_to_goal(image: np.ndarray, colour: int) -> int | None:
    """Independent check for single-goal KGW: BFS through normal cells to the goal of ``colour``."""
    fn = image[..., :3].argmax(-1)
    col = image[..., 3:6].argmax(-1)
    start = tuple(np.argwhere(image[..., rules.AGENT_CHANNEL] == 1)[0])
    dist, todo = {start: 0}, deque([start])
    while todo:
        r, c = todo.popleft()
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            q = (min(max(r + dr, 0), 8), min(max(c + dc, 0), 8))
            if q in dist:
                continue
            if fn[q] == rules.GOAL and col[q] == colour:
                return dist[(r, c)] + 1
            if fn[q] == rules.NORMAL:
                dist[q] = dist[(r, c)] + 1
                todo.append(q)
    return None


@pytest.mark.parametrize("env_id", ["LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0"])
def test_oracle_is_optimal_on_single(env_id):
    env = gym.make(env_id)
    bot = agents.make_agent("oracle", env, env_id=env_id)
    language = env.unwrapped.language
    for ep in PROTOCOL.episodes(env_id, "train") + PROTOCOL.episodes(env_id, "test-syn"):
        obs, _ = env.reset(seed=ep.seed, options={"mission": ep.instruction})
        best = _shortest_to_goal(obs["image"], rules.COLOURS.index(language.canonical(ep.instruction).split()[1]))
        row = run_episode(bot, env, ep, 25)
        if best is None or best > 25:
            assert not row["success"]
        else:
            assert row["success"] and row["length"] == best, (ep, row, best)


@pytest.mark.parametrize("env_id", list(langgoal_envs.KGW_ENVS))
def test_oracle_solves_desired_missions(env_id):
    env = gym.make(env_id)
    bot = agents.make_agent("oracle", env, env_id=env_id)
    for split in ("train", "test-syn"):
        rows = [run_episode(bot, env, ep, env.unwrapped.max_steps) for ep in PROTOCOL.episodes(env_id, split)]
        rate = np.mean([r["success"] for r in rows])
        assert rate >= 0.99, (env_id, split, rate)  # the rest: layouts where the goal is walled in


@pytest.mark.parametrize("variant_env", ["LangGoal/KGW-Single-v0", "LangGoal/KGW-Compose-v0"])
def test_oracle_on_undesired_goals_too(variant_env):
    env = gym.make(variant_env)
    bot = agents.make_agent("oracle", env, env_id=variant_env)
    language = env.unwrapped.language
    undesired = [g for g in language.goal_space if not language.is_desired(g)]
    ok = n = 0
    for i, g in enumerate(undesired):
        for seed in range(20):
            row = run_episode(bot, env, type(PROTOCOL.episodes(variant_env, "train")[0])(1000 * i + seed, g), env.unwrapped.max_steps)
            ok += row["success"]
            n += 1
    assert ok / n >= 0.97


def test_oracle_dispatch():
    assert isinstance(agents.oracle("LangGoal/KGW-Compose-v0"), KGWExpert)
    try:
        importlib.import_module("langgoal_envs.doom.expert")
    except ImportError:
        with pytest.raises(RuntimeError, match="langgoal_envs.doom.expert"):
            agents.oracle("LangGoal/Doom-Easy-v0")
    else:
        bot = agents.oracle("LangGoal/Doom-Easy-v0")
        assert callable(bot.act) and callable(bot.bind)
        # End to end through the runner (bind, reset, act) on a few protocol episodes.
        from langgoal_envs.evaluation import Protocol, evaluate

        rows = evaluate("oracle", "LangGoal/Doom-Easy-v0", "train", protocol=Protocol(episodes_per_split={"doom": 8}),
                        progress=False)["LangGoal/Doom-Easy-v0"]["train"]
        assert np.mean([r["success"] for r in rows]) >= 0.75
    with pytest.raises(ValueError, match="not a LangGoal env"):
        agents.oracle("CartPole-v1")
