"""Release metadata stays consistent: package versions, the changelog, each env's version history."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import gymnasium as gym
import pytest

import langgoal_envs

ROOT = Path(__file__).resolve().parents[1]


def _pyproject_version(path: Path) -> str:
    return tomllib.loads(path.read_text())["project"]["version"]


def test_package_versions_match_pyproject_and_changelog():
    import langgoal_baselines

    changelog = (ROOT / "CHANGELOG.md").read_text()
    for module, pyproject in ((langgoal_envs, ROOT / "pyproject.toml"),
                              (langgoal_baselines, ROOT / "baselines" / "pyproject.toml")):
        assert module.__version__ == _pyproject_version(pyproject), f"{module.__name__} vs {pyproject}"
        assert re.search(rf"^## {re.escape(module.__version__)}\b", changelog, re.M), \
            f"CHANGELOG.md has no section for {module.__name__} {module.__version__}"


@pytest.mark.parametrize("env_id", langgoal_envs.env_ids())
def test_every_env_docstring_keeps_its_version_history(env_id):
    version = re.fullmatch(r"LangGoal/.+-(v\d+)", env_id).group(1)
    env_class = gym.spec(env_id).entry_point
    module, name = env_class.split(":")
    doc = getattr(__import__(module, fromlist=[name]), name).__doc__
    history = doc.split("## Version History", 1)
    assert len(history) == 2, f"{name} has no '## Version History' section"
    assert re.search(rf"^\s*- {version}:", history[1], re.M), f"{name}'s history does not describe {version} ({env_id})"
    assert version in (ROOT / "CHANGELOG.md").read_text()


def test_ci_runs_the_release_check():
    # The wheels are built, twine-checked and installed outside the repo only by .ci/wheels.
    assert re.search(r"^bash \.ci/wheels$", (ROOT / ".ci" / "run").read_text(), re.M)
