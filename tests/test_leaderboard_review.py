"""``langgoal leaderboard review``: a pull request's check (validate, store, verify sandboxed, build, report)."""

from __future__ import annotations

import json

import pytest

from langgoal_envs.evaluation import Protocol, evaluate, submission
from langgoal_envs.leaderboard import board, review
from langgoal_envs.leaderboard.cli import main as board_main

ENV = "LangGoal/KGW-Single-v0"
SMALL = Protocol(episodes_per_split={"kgw": 12, "doom": 6})
META = {"agent": "Newcomer", "authors": ["Someone"], "training_frames": 0, "advice_budget": None, "encoder": "none"}
RANDOM_AGENT = "from langgoal_envs.agents import RandomAgent\n\ndef make(action_space):\n    return RandomAgent(action_space)\n"
FIXED_AGENT = "class Agent:\n    def act(self, observation):\n        return 0\n\ndef make():\n    return Agent()\n"


def _new_file(tmp_path, name="Newcomer"):
    """A new submission of random play, as a pull request would add it."""
    f = tmp_path / f"{name}.json"
    runs = {0: evaluate("random", ENV, protocol=SMALL, progress=False)}
    submission.write(f, submission.build(dict(META, agent=name), runs, protocol=SMALL), protocol=SMALL)
    return f


def _ship_agent(root, entry, code):
    folder = root / "agents" / entry
    folder.mkdir(parents=True)
    (folder / "agent.py").write_text(code)


def test_a_pull_requests_own_agent_verifies_its_entry_and_the_page_counts_it(tmp_path):
    root = tmp_path / "lb"
    f = _new_file(tmp_path)
    _ship_agent(root, "newcomer", RANDOM_AGENT)
    results, page = review.review([f], root, protocol=SMALL, progress=False, log=lambda line: None)
    assert [r.verified for r in results] == [True], results[0].problems
    assert results[0].agent == f"{root / 'agents' / 'newcomer' / 'agent.py'}:make"  # sandboxed: not ours
    assert (root / "submissions" / "newcomer.json").is_file() and (root / "verified" / "newcomer.json").is_file()
    assert "Newcomer" in page.read_text()
    text = review.comment(results, page)
    assert text.startswith("## LangGoal leaderboard review: every entry verified") and "fresh" in text
    # a second review of the stored file verifies it again, without storing anything twice
    again, _ = review.review([root / "submissions" / "newcomer.json"], root, protocol=SMALL, progress=False,
                             log=lambda line: None)
    assert again[0].verified


def test_an_agent_that_does_not_play_as_submitted_is_reported_not_verified(tmp_path):
    root = tmp_path / "lb"
    f = _new_file(tmp_path)
    _ship_agent(root, "newcomer", FIXED_AGENT)
    results, page = review.review([f], root, protocol=SMALL, progress=False, log=lambda line: None)
    assert not results[0].verified and "submitted success=" in results[0].problems[0] and "re-run" in results[0].problems[0]
    assert not (root / "verified" / "newcomer.json").exists()
    assert "**not verified**" in review.comment(results, page)


def test_an_entry_without_an_agent_names_the_ways_to_give_one(tmp_path):
    root = tmp_path / "lb"
    results, _ = review.review([_new_file(tmp_path)], root, protocol=SMALL, progress=False, log=lambda line: None)
    assert not results[0].verified
    assert "no agent to verify it with: give --agent, ship" in results[0].problems[0]
    assert "agents/newcomer/agent.py" in results[0].problems[0]
    # a file that is not a submission is reported too, and the other files still get reviewed
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    results, _ = review.review([bad, _new_file(tmp_path, "Other")], tmp_path / "lb2", protocol=SMALL, progress=False,
                               agent="random", log=lambda line: None)
    assert [r.verified for r in results] == [False, True] and results[0].entry is None, results[1].problems


def test_the_report_cannot_be_made_to_break_its_table():
    hostile = review.Reviewed("a|b\n<script>`x`.json", entry="e|f", agent="m:f", problems=["x | y\n<img src=x>"])
    text = review.comment([hostile], None)
    row = [line for line in text.splitlines() if line.startswith("| `a")][0]
    assert row.count(" | ") == 3 and "<script>" not in text and "<img" not in text


def test_cli_review_refuses_an_existing_report_before_it_runs(tmp_path, capsys):
    report = tmp_path / "report.md"
    report.write_text("kept")
    assert board_main(["review", str(tmp_path / "none.json"), "--root", str(tmp_path / "lb"), "--comment", str(report)]) == 1
    assert "exists; review never overwrites it" in capsys.readouterr().err and report.read_text() == "kept"
    # a missing file: exit 1, the report says so, and it is written
    report.unlink()
    assert board_main(["review", str(tmp_path / "none.json"), "--root", str(tmp_path / "lb"), "--comment", str(report),
                       "--no-progress"]) == 1
    assert "**not verified**" in report.read_text() and "none.json" in report.read_text()


def test_the_hosted_workflow_runs_the_review_command():
    yaml = pytest.importorskip("yaml")
    from pathlib import Path

    flow = yaml.safe_load((Path(__file__).parents[1] / ".github" / "workflows" / "leaderboard.yml").read_text())
    runs = {name: " ".join(step.get("run", "") for step in job["steps"]) for name, job in flow["jobs"].items()}
    assert all("langgoal leaderboard review" in text for text in runs.values()), runs
    assert "LANGGOAL_BOARD_KEY" not in json.dumps(flow["jobs"]["review"])  # a pull request's code never gets the key
    assert "secrets.LANGGOAL_BOARD_KEY" in json.dumps(flow["jobs"]["sign"])
