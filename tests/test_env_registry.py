"""One place decides an env id's family (langgoal_envs.family), and the env layers never import the evaluation."""

from __future__ import annotations

import ast
from pathlib import Path

import gymnasium as gym
import pytest

import langgoal_envs

PACKAGE = Path(langgoal_envs.__file__).parent


@pytest.mark.parametrize("env_id", langgoal_envs.env_ids())
def test_every_registered_env_has_the_family_that_holds_it(env_id):
    fam = langgoal_envs.family(env_id)
    assert env_id in langgoal_envs.FAMILIES[fam][0]


def test_an_id_registered_elsewhere_with_a_langgoal_env_has_its_family():
    gym.register("MyRoom-v0", entry_point="langgoal_envs.doom.env:DoomRoomEnv", kwargs={"mode": "hard"})
    try:
        assert langgoal_envs.family("MyRoom-v0") == "doom"
    finally:
        del gym.registry["MyRoom-v0"]
    with pytest.raises(ValueError, match=r"'CartPole-v1' is not a LangGoal env \(its entry point is .*cartpole"):
        langgoal_envs.family("CartPole-v1")
    with pytest.raises(ValueError, match=r"'LangGoal/KGW-Nothing-v0' is not a LangGoal env \(it is not registered\); "
                                         r"known: LangGoal/KGW-Single-v0"):
        langgoal_envs.family("LangGoal/KGW-Nothing-v0")
    with pytest.raises(ValueError, match=r"5 is not a LangGoal env"):
        langgoal_envs.family(5)


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_the_env_layers_import_nothing_of_the_evaluation():
    # The evaluation (protocol, runner, leaderboard) sits above the envs, teachers and agents: nothing imports upward.
    lower = [*PACKAGE.glob("kgw/*.py"), *PACKAGE.glob("doom/*.py"), *PACKAGE.glob("language/*.py"),
             *(PACKAGE / f for f in ("__init__.py", "agents.py", "teachers.py", "relabel.py", "play.py", "window.py",
                                     "extras.py"))]
    upward = {str(p.relative_to(PACKAGE)): sorted(m for m in _imports(p) if m.startswith("langgoal_envs.evaluation"))
              for p in lower}
    assert {p: m for p, m in upward.items() if m} == {}
