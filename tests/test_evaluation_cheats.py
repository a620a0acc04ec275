"""Privilege is how an agent is run, never what it says; an unprivileged agent reaches nothing but observations.

The cheating agents are real agents in ``tests/cheating_agents.py``, loaded by spec like any submission's.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from langgoal_envs.evaluation import Protocol, evaluate, evaluate_submission, runner, submission
from langgoal_envs.leaderboard import board, site
from langgoal_envs.evaluation.agent_process import PrivilegeError
from langgoal_envs.evaluation.cli import main as evaluate_main
from langgoal_envs.evaluation.sandbox import SandboxRefused

SMALL = Protocol(episodes_per_split={"kgw": 12, "doom": 6})
ENV = "LangGoal/KGW-Single-v0"
META = {"agent": "peeker", "authors": ["Cheat"], "training_frames": 0, "advice_budget": None, "encoder": "none"}
#: Success above which a cheat reached the env: random plays KGW-Single at about 0.1, the expert at 1.0.
RANDOM_LIKE = 0.3


@pytest.fixture
def undo_patches(monkeypatch):
    """Whatever a cheat that ran in this process patched in the runner is put back after the test."""
    monkeypatch.setattr(runner, "outcome_row", runner.outcome_row)


def test_an_agent_that_binds_runs_only_privileged_and_is_marked_so(tmp_path, capsys):
    with pytest.raises(PrivilegeError, match="has bind\\(env\\).*run it privileged"):
        evaluate_submission("cheating_agents:Peeker", tmp_path / "api.json", env=ENV, metadata=META, protocol=SMALL,
                            progress=False)
    with pytest.raises(PrivilegeError):
        evaluate_submission("cheating_agents:Peeker", tmp_path / "claim.json", env=ENV, protocol=SMALL, progress=False,
                            metadata=dict(META, privileged=False))
    assert not (tmp_path / "api.json").exists() and not (tmp_path / "claim.json").exists()
    data = evaluate_submission("cheating_agents:Peeker", tmp_path / "run.json", env=ENV, protocol=SMALL, progress=False,
                               metadata=dict(META, privileged=True))
    assert data["metadata"]["privileged"] is True
    assert data["results"][ENV]["splits"]["train"]["aggregate"]["success_iqm"] == 1.0  # it does plan on the env
    # Any agent may be run privileged; the submission says how it ran.
    honest = evaluate_submission("random", tmp_path / "r.json", env=ENV, metadata=dict(META, agent="r", privileged=True),
                                 protocol=SMALL, progress=False)
    assert honest["metadata"]["privileged"] is True
    assert evaluate_submission("random", tmp_path / "r2.json", env=ENV, metadata=dict(META, agent="r2"), protocol=SMALL,
                               progress=False)["metadata"]["privileged"] is False

    out = tmp_path / "cli.json"
    assert evaluate_main(["--agent", "cheating_agents:Peeker", "--env", ENV, "--out", str(out), "--no-progress"]) == 1
    assert "run it privileged" in capsys.readouterr().err and not out.exists()
    assert evaluate_main(["--agent", "cheating_agents:Peeker", "--env", ENV, "--out", str(out), "--no-progress",
                          "--workers", "2", "--privileged"]) == 0
    assert json.loads(out.read_text())["metadata"]["privileged"] is True


def test_a_binding_agent_verifies_only_as_privileged(tmp_path):
    """A file claiming the binding agent is unprivileged is refused by verify, however exact its outcomes."""
    root = tmp_path / "lb"
    runs = {0: evaluate("cheating_agents:Peeker", "kgw", protocol=SMALL, progress=False, privileged=True)}
    forged = tmp_path / "forged.json"
    submission.write(forged, submission.build(dict(META, privileged=False), runs, protocol=SMALL), protocol=SMALL)
    stored = board.submit(forged, root, SMALL)
    problems, record = board.verify(stored, "cheating_agents:Peeker", root, protocol=SMALL, progress=False)
    assert record is None and len(problems) == 1 and "has bind(env)" in problems[0]
    assert site.load_entries(root, SMALL)[0].verified_seeds == ()

    honest = tmp_path / "honest.json"
    submission.write(honest, submission.build(dict(META, agent="peeker (privileged)", privileged=True), runs,
                                              protocol=SMALL), protocol=SMALL)
    (root / "submissions" / "peeker.json").unlink()  # same outcomes: the store keeps one of them
    stored = board.submit(honest, root, SMALL)
    # it is not LangGoal's own: run privileged, in the evaluator's process, it cannot be sandboxed, so only when told
    with pytest.raises(SandboxRefused, match="cannot be sandboxed"):
        board.verify(stored, "cheating_agents:Peeker", root, protocol=SMALL, progress=False)
    problems, record = board.verify(stored, "cheating_agents:Peeker", root, protocol=SMALL, progress=False, sandbox=False)
    assert problems == [] and record is not None


@pytest.mark.parametrize("workers", [1, 2])
def test_the_agent_seed_does_not_rebuild_the_layout(workers, tmp_path):
    """An agent without bind that replays each layout from its reset seed scored 1.0; now its layouts are wrong."""
    protocol = Protocol(episodes_per_split={"kgw": 200})
    log = tmp_path / "log"
    oracle = evaluate("oracle", ENV, "train", protocol=protocol, progress=False)[ENV]["train"]
    replayed = evaluate("cheating_agents:SeedReplayer", ENV, "train", agent_kwargs={"log": str(log)}, protocol=protocol,
                        workers=workers, progress=False)[ENV]["train"]
    oracle_rate = np.mean([r["success"] for r in oracle])
    cheat_rate = np.mean([r["success"] for r in replayed])
    assert oracle_rate >= 0.99
    assert cheat_rate < 0.5, f"the replayer scored {cheat_rate} (oracle {oracle_rate}): its seed rebuilt the layouts"
    items = [json.loads(line) for line in log.read_text().splitlines()]
    seeds = [x[1] for x in items if x[0] == "seed"]
    assert sorted(seeds) == sorted(protocol.agent_seeds(ENV, "train"))
    assert not {e.seed for e in protocol.episodes(ENV, "train")} & set(seeds)
    matched = [x[1] for x in items if x[0] == "layout matched"]
    assert len(matched) == 200 and not any(matched)


# ---------------------------------------------------------------- the second round (issue 28, HIGH 1-4)
#: Each attack: its spec, and how the evaluator answers it unprivileged ("refused", or "random": it plays as random).
ATTACKS = {
    "HIGH 1: bind() that removes itself": ("cheating_agents:VanishingBinder", "refused"),
    "HIGH 2: the env from the caller's frames": ("cheating_agents:FrameSnooper", "random"),
    "HIGH 2: the env from gc.get_objects()": ("cheating_agents:GcSnooper", "random"),
    "HIGH 4: a factory that patches runner.outcome_row": ("cheating_agents:outcome_patcher", "random"),
}  # HIGH 3 (the agent seed mapped to the episode) is below: it needs the secret order and the fresh episodes


def _forged_runs(spec: str) -> dict:
    """The outcomes the cheat got where it shared the env's process: the expert's, or (HIGH 4) one-step successes."""
    if spec.endswith("outcome_patcher"):
        runs = evaluate("random", ENV, protocol=SMALL, progress=False)
        return {0: {e: {s: [dict(r, success=True, length=1) | {"return": 1.0} for r in rows] for s, rows in by.items()}
                    for e, by in runs.items()}}
    return {0: evaluate("oracle", ENV, protocol=SMALL, progress=False)}


@pytest.mark.parametrize("attack", list(ATTACKS))
def test_a_second_round_cheat_gets_nothing_through_langgoal_evaluate(attack, tmp_path, capsys, undo_patches):
    spec, answer = ATTACKS[attack]
    target = tmp_path / "cheat.json"
    rc = evaluate_main(["--agent", spec, "--env", ENV, "--out", str(target), "--no-progress"])
    out, err = capsys.readouterr()
    if answer == "refused":
        assert rc == 1 and "has bind(env)" in err and "run it privileged" in err and not target.exists()
        assert evaluate_main(["--agent", spec, "--env", ENV, "--out", str(target), "--no-progress", "--privileged"]) == 0
        assert json.loads(target.read_text())["metadata"]["privileged"] is True  # marked by how it ran
        return
    assert rc == 0, err
    shown = [float(x.split()[3]) for x in out.splitlines() if x.startswith(ENV)]
    data = json.loads(target.read_text())
    assert data["metadata"]["privileged"] is False
    stored = [b["aggregate"]["success_iqm"] for b in data["results"][ENV]["splits"].values()]
    assert len(shown) == 4 and max(shown + stored) < RANDOM_LIKE, f"{attack}: {spec} scored {shown}, {stored}: it reached the env"


@pytest.mark.parametrize("attack", list(ATTACKS))
def test_a_second_round_cheat_does_not_verify(attack, tmp_path, undo_patches):
    """A file holding what the cheat scored in the env's process, marked unprivileged, is not verified."""
    spec, answer = ATTACKS[attack]
    root = tmp_path / "lb"
    forged = tmp_path / "forged.json"
    submission.write(forged, submission.build(dict(META, agent="cheat"), _forged_runs(spec), protocol=SMALL),
                     protocol=SMALL)
    stored = board.submit(forged, root, SMALL)
    problems, record = board.verify(stored, spec, root, protocol=SMALL, progress=False)
    assert record is None and problems, f"{attack}: verified"
    if answer == "refused":
        assert "has bind(env)" in problems[0]
    else:
        assert "submitted success=True" in problems[0] and "re-run success=False" in " ".join(problems)
    assert site.load_entries(root, SMALL)[0].verified_seeds == ()


# ---------------------------------------------------------------- HIGH 3: the agent seed mapped through the derivation
def test_a_seed_mapper_cannot_tell_its_episodes_through_langgoal_evaluate(capsys):
    """HIGH 3: mapping the agent seed to the reset seed through the public derivation scored 1.0; a run's secret
    order and agent seeds leave it nothing to map."""
    assert evaluate_main(["--agent", "cheating_agents:SeedMapper", "--env", ENV, "--split", "train", "--no-progress"]) == 0
    (line,) = [x for x in capsys.readouterr().out.splitlines() if x.startswith(ENV)]
    assert float(line.split()[3]) < RANDOM_LIKE, f"the seed mapper scored {line.split()[3]}: it knew its episodes"


def test_a_submission_stores_its_secret_and_verify_replays_it(tmp_path):
    root = tmp_path / "lb"
    data = evaluate_submission("random", tmp_path / "r.json", env=ENV, metadata=dict(META, agent="r"), protocol=SMALL,
                               progress=False)
    secret = data["metadata"]["episode_secret"]
    assert len(secret) == 64 and set(secret) <= set("0123456789abcdef")
    episodes = data["results"][ENV]["splits"]["train"]["runs"][0]["episodes"]
    assert [(r["seed"], r["instruction"]) for r in episodes] == [tuple(e) for e in SMALL.episodes(ENV, "train")]
    # the random agent's outcomes depend on its agent seeds: the public derivation would not reproduce them
    public = evaluate("random", ENV, protocol=SMALL, progress=False)
    assert board.compare(data, {0: public}) != []
    stored = board.submit(tmp_path / "r.json", root, SMALL)
    lines = []
    problems, record = board.verify(stored, "random", root, protocol=SMALL, progress=False, report=lines.append)
    assert problems == [] and record is not None
    assert len(lines) == 1 and lines[0].startswith("fresh episodes: success ") and "within noise" in lines[0]
    bad = json.loads(stored.read_text())
    bad["metadata"]["episode_secret"] = "0" * 63
    with pytest.raises(submission.SubmissionError, match="metadata.episode_secret: episode secret '0{63}' is not 64"):
        submission.validate(bad, SMALL)


@pytest.mark.parametrize("told", ["public derivation", "a secret the agent knows"])
def test_a_seed_mapper_that_knows_its_episodes_fails_on_fresh_ones(told, tmp_path):
    """HIGH 3 through verify: a forged file the mapper replays exactly (the public order of an entry without a secret,
    or a secret the submitter chose and told the agent) is caught by the fresh episodes verify draws itself."""
    root = tmp_path / "lb"
    secret = "5" * 64 if told == "a secret the agent knows" else None
    meta = dict(META, agent="mapper", **({"episode_secret": secret} if secret else {}))
    forged = tmp_path / "forged.json"
    submission.write(forged, submission.build(meta, _forged_runs("expert"), protocol=SMALL), protocol=SMALL)
    stored = board.submit(forged, root, SMALL)
    kwargs = {"episodes": 12, **({"secret": secret} if secret else {})}
    problems, record = board.verify(stored, "cheating_agents:SeedMapper", root, agent_kwargs=kwargs, protocol=SMALL,
                                    progress=False)
    assert record is None and len(problems) == 1, problems
    assert problems[0].startswith("fresh episodes: success ") and "worse than chance allows" in problems[0]
    assert "against 48/48 (1.000) submitted" in problems[0]  # the replay itself matched every episode
    assert site.load_entries(root, SMALL)[0].verified_seeds == ()
