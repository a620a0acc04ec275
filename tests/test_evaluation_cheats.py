"""Privilege is what an agent is given, not its name; the seed an agent gets does not rebuild the layout.

The cheating agents are real agents in ``tests/cheating_agents.py``, loaded by spec like any submission's.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from langgoal_envs.evaluation import Protocol, board, evaluate, evaluate_submission, site, submission
from langgoal_envs.evaluation.cli import main as evaluate_main

SMALL = Protocol(episodes_per_split={"kgw": 12, "doom": 6})
ENV = "LangGoal/KGW-Single-v0"
META = {"agent": "peeker", "authors": ["Cheat"], "training_frames": 0, "advice_budget": None, "encoder": "none"}


def test_an_agent_that_binds_is_marked_privileged(tmp_path, capsys):
    data = evaluate_submission("cheating_agents:Peeker", tmp_path / "api.json", env=ENV, metadata=META, protocol=SMALL,
                               progress=False)
    assert data["metadata"]["privileged"] is True
    assert data["results"][ENV]["splits"]["train"]["aggregate"]["success_iqm"] == 1.0  # it does plan on the env
    with pytest.raises(ValueError, match="bind\\(env\\), which makes it privileged; metadata says privileged=False"):
        evaluate_submission("cheating_agents:Peeker", tmp_path / "claim.json", env=ENV, protocol=SMALL, progress=False,
                            metadata=dict(META, privileged=False))
    assert not (tmp_path / "claim.json").exists()
    # An honest agent may still claim privilege (it might read more than observations another way).
    honest = evaluate_submission("random", tmp_path / "r.json", env=ENV, metadata=dict(META, agent="r", privileged=True),
                                 protocol=SMALL, progress=False)
    assert honest["metadata"]["privileged"] is True
    assert evaluate_submission("random", tmp_path / "r2.json", env=ENV, metadata=dict(META, agent="r2"), protocol=SMALL,
                               progress=False)["metadata"]["privileged"] is False

    out = tmp_path / "cli.json"
    assert evaluate_main(["--agent", "cheating_agents:Peeker", "--env", ENV, "--out", str(out), "--no-progress",
                          "--workers", "2"]) == 0
    assert json.loads(out.read_text())["metadata"]["privileged"] is True


def test_a_binding_agent_verifies_only_as_privileged(tmp_path):
    """A file claiming the binding agent is unprivileged is refused by verify, however exact its outcomes."""
    root = tmp_path / "lb"
    runs = {0: evaluate("cheating_agents:Peeker", "kgw", protocol=SMALL, progress=False)}
    forged = tmp_path / "forged.json"
    submission.write(forged, submission.build(dict(META, privileged=False), runs, protocol=SMALL), protocol=SMALL)
    stored = board.submit(forged, root, SMALL)
    problems, record = board.verify(stored, "cheating_agents:Peeker", root, protocol=SMALL, progress=False)
    assert record is None and len(problems) == 1 and "makes it privileged" in problems[0]
    assert site.load_entries(root, SMALL)[0].verified_seeds == ()

    honest = tmp_path / "honest.json"
    submission.write(honest, submission.build(dict(META, agent="peeker (privileged)", privileged=True), runs,
                                              protocol=SMALL), protocol=SMALL)
    (root / "submissions" / "peeker.json").unlink()  # same outcomes: the store keeps one of them
    stored = board.submit(honest, root, SMALL)
    problems, record = board.verify(stored, "cheating_agents:Peeker", root, protocol=SMALL, progress=False)
    assert problems == [] and record is not None


@pytest.mark.parametrize("workers", [1, 2])
def test_the_agent_seed_does_not_rebuild_the_layout(workers):
    """An agent without bind that replays each layout from its reset seed scored 1.0; now its layouts are wrong."""
    from cheating_agents import SeedReplayer

    protocol = Protocol(episodes_per_split={"kgw": 200})
    oracle = evaluate("oracle", ENV, "train", protocol=protocol, progress=False)[ENV]["train"]
    SeedReplayer.seeds, SeedReplayer.layouts_matched = [], []
    replayed = evaluate("cheating_agents:SeedReplayer", ENV, "train", protocol=protocol, workers=workers,
                        progress=False)[ENV]["train"]
    oracle_rate = np.mean([r["success"] for r in oracle])
    cheat_rate = np.mean([r["success"] for r in replayed])
    assert oracle_rate >= 0.99
    assert cheat_rate < 0.5, f"the replayer scored {cheat_rate} (oracle {oracle_rate}): its seed rebuilt the layouts"
    if workers == 1:  # the class-level log lives in this process only
        episodes = protocol.episodes(ENV, "train")
        assert SeedReplayer.seeds == list(protocol.agent_seeds(ENV, "train"))
        assert not {e.seed for e in episodes} & set(SeedReplayer.seeds)
        assert len(SeedReplayer.layouts_matched) == 200 and not any(SeedReplayer.layouts_matched)
