"""What the board trusts in its files: signed records, code named by files, claims, full disks, FIFOs, names, links.

Each test is one finding of issue 28 and fails on the code before its fix.
"""

from __future__ import annotations

import hashlib
import html
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from langgoal_envs.evaluation import Protocol, evaluate, files, submission
from langgoal_envs.leaderboard import board, records, site
from langgoal_envs.evaluation.cli import main as evaluate_main
from langgoal_envs.evaluation.submission import SubmissionError
from langgoal_envs.leaderboard.cli import main as board_main

SMALL = Protocol(episodes_per_split={"kgw": 12, "doom": 6})
META = {"authors": ["Tester"], "training_frames": 0, "advice_budget": None, "encoder": "none"}
ENV = "LangGoal/KGW-Single-v0"
COMPOSE = "LangGoal/KGW-Compose-v0"
KEY = "the verifier's key, held outside the repository"
OTHER_KEY = "somebody else's key, not the board's at all"


@pytest.fixture()
def key(monkeypatch):
    """The board's key, set as a maintainer's CI sets it (a secret in the environment)."""
    monkeypatch.setenv(records.KEY_ENV, KEY)
    monkeypatch.delenv(records.KEY_FILE_ENV, raising=False)
    return records.Key.from_text(KEY, "test")


@pytest.fixture()
def no_key(monkeypatch):
    monkeypatch.delenv(records.KEY_ENV, raising=False)
    monkeypatch.delenv(records.KEY_FILE_ENV, raising=False)


def _data(name, agent="random", envs="kgw", seeds=(0,), **meta):
    runs = {s: evaluate(agent, envs, progress=False, protocol=SMALL, training_seed=s) for s in seeds}
    return submission.build(dict(META, agent=name, privileged=agent == "oracle", **meta), runs, protocol=SMALL)


def _all_success(name, envs="kgw"):
    runs = {0: evaluate("random", envs, progress=False, protocol=SMALL)}
    for by_split in runs[0].values():
        for rows in by_split.values():
            for r in rows:
                r.update(success=True, length=1, **{"return": 1.0})
    return submission.build(dict(META, agent=name), runs, protocol=SMALL)


def _group_of(page, entry, env_id=ENV):
    """'verified' or 'unverified': the group of ``entry``'s row in ``env_id``'s summary table."""
    table = page.split(f'id="summary-{site.slug(env_id)}"', 1)[1].split("</table>", 1)[0]
    for body in table.split("<tbody ")[1:]:
        if f'data-entry="{entry}"' in body:
            return body.split('"', 2)[1].removeprefix("group-")
    raise AssertionError(f"{entry} not in the table")


# ------------------------------------------------------------------ HIGH 5: records cannot be forged
def test_a_hand_written_record_does_not_verify_a_forged_file(tmp_path, key):
    """An all-success file with a record holding its SHA-256 ranked first among the verified; now it is not verified,
    whether the record is unsigned, signed with another key or altered after signing. Only a record signed with the
    board's key counts."""
    root = tmp_path / "lb"
    submission.write(root / "submissions" / "oracle.json", _data("oracle", "oracle"), protocol=SMALL)
    assert board.verify(root / "submissions" / "oracle.json", "oracle", root, protocol=SMALL, progress=False)[0] == []
    forged = tmp_path / "forged.json"
    submission.write(forged, _all_success("Forged"), protocol=SMALL)
    stored = board.submit(forged, root, SMALL)
    digest = hashlib.sha256(stored.read_bytes()).hexdigest()
    record = root / "verified" / "forged.json"
    honest = records.make("forged.json", digest, [0], "random", {}, "2026-01-01", {}, None)
    forgeries = {
        "unsigned": {"submission": "forged.json", "sha256": digest, "training_seeds": [0], "agent": "random",  # the old form
                     "date": "2026-01-01", "package_versions": {}},
        "other key": records.make("forged.json", digest, [0], "random", {}, "2026-01-01", {},
                                  records.Key.from_text(OTHER_KEY, "test")),
        "bad signature": dict(records.sign(dict(honest, training_seeds=[1]), key), training_seeds=[0]),
    }
    for state, forgery in forgeries.items():
        record.write_text(json.dumps(forgery))
        entries = {e.name: e for e in site.load_entries(root, SMALL)}
        assert entries["oracle"].verified and entries["oracle"].verified_by == "signed"
        assert not entries["forged"].verified and entries["forged"].reason == records.REASONS[state], state
        page = site.build(root, SMALL).read_text()
        assert _group_of(page, "forged") == "unverified" and _group_of(page, "oracle") == "verified", state
        assert f'title="{html.escape(f"not verified: {records.REASONS[state]}")}"' in page
    record.write_text(json.dumps({"sha256": digest, "training_seeds": [0]}))  # not even the old form: named, not read
    with pytest.raises(records.RecordError, match="missing fields"):
        site.build(root, SMALL)
    # the same record signed with the board's key counts: the key, not the file, is what is trusted
    records.write(record, records.sign(honest, key))
    assert {e.name: e.verified_by for e in site.load_entries(root, SMALL)}["forged"] == "signed"


def test_verify_signs_with_the_key_and_a_build_without_it_counts_nothing(tmp_path, monkeypatch, key):
    root = tmp_path / "lb"
    submission.write(root / "submissions" / "uniform.json", _data("uniform"), protocol=SMALL)
    _, path = board.verify(root / "submissions" / "uniform.json", "random", root, protocol=SMALL, progress=False)
    rec = json.loads(path.read_text())
    assert rec["signature"]["key_id"] == key.id and records.status(rec, key) == "signed"
    assert KEY not in path.read_text()
    page = site.build(root, SMALL).read_text()
    assert "&#10003; <span class=\"how\">signed</span>" in page and f"checked with key {key.id}" in page
    monkeypatch.delenv(records.KEY_ENV)
    page = site.build(root, SMALL).read_text()
    assert _group_of(page, "uniform") == "unverified" and "this build had no key, so no signed record counts" in page
    # an unsigned verification keeps the key holder's signed record as it is
    before = path.read_bytes()
    assert board.verify(root / "submissions" / "uniform.json", "random", root, protocol=SMALL, progress=False)[0] == []
    assert path.read_bytes() == before


def test_the_key_comes_from_outside_the_board(tmp_path, monkeypatch, no_key):
    board_dir = tmp_path / "lb"
    board_dir.mkdir()
    assert records.load_key(board_dir) is None
    monkeypatch.setenv(records.KEY_ENV, "short")
    with pytest.raises(records.SigningKeyError, match="has 5 characters; use at least 32"):
        records.load_key(board_dir)
    monkeypatch.delenv(records.KEY_ENV)
    inside = board_dir / "key.txt"
    inside.write_text(KEY + "\n")
    monkeypatch.setenv(records.KEY_FILE_ENV, str(inside))
    with pytest.raises(records.SigningKeyError, match="lies inside the board folder"):
        records.load_key(board_dir)
    outside = tmp_path / "secret" / "board.key"
    outside.parent.mkdir()
    outside.write_text(KEY + "\n")
    monkeypatch.setenv(records.KEY_FILE_ENV, str(outside))
    assert records.load_key(board_dir) == records.Key.from_text(KEY, "test")  # the file's text, newline stripped
    monkeypatch.setenv(records.KEY_ENV, KEY)
    with pytest.raises(records.SigningKeyError, match="both"):
        records.load_key(board_dir)


# ------------------------------------------------------------------ HIGH 6: no file names code that runs
def test_reproduce_runs_no_code_a_record_names(tmp_path, no_key):
    """A record naming "sys:exit" made reproduce import and call it (exit 0, no page); now it is skipped and said so."""
    root = tmp_path / "lb"
    # seed 1: outcomes of its own (seed 0's are the reference entry's, which reproduce stores)
    submission.write(root / "submissions" / "uniform.json", _data("uniform", envs=COMPOSE, seeds=(1,)), protocol=SMALL)
    digest = hashlib.sha256((root / "submissions" / "uniform.json").read_bytes()).hexdigest()
    (root / "verified").mkdir()
    (root / "verified" / "uniform.json").write_text(json.dumps(
        {"submission": "uniform.json", "sha256": digest, "training_seeds": [1], "agent": "sys:exit", "date": "2026-01-01",
         "package_versions": {}}))
    logs = []
    index = board.reproduce(root, env=COMPOSE, protocol=SMALL, workers=1, progress=False, log=logs.append)
    assert index.exists()
    assert any(line.startswith("uniform.json: not re-verified: its record names 'sys:exit', not a registered agent")
               for line in logs), logs
    assert logs[0].endswith("then 0 trained entries re-verified: 96 episodes in all")
    # the reference runs count as verified here; the entry with the bad record does not
    page = index.read_text()
    assert 'data-verified="here"' in page and _group_of(page, "uniform", COMPOSE) == "unverified"


def test_verify_runs_only_a_declared_spec(tmp_path, no_key):
    root = tmp_path / "lb"
    stored = root / "submissions" / "uniform.json"
    submission.write(stored, _data("uniform", envs=ENV, agent_specs=["random"]), protocol=SMALL)
    with pytest.raises(ValueError, match=r"declares the agent specs \['random'\]; verify it with one of them \(got 'oracle'\)"):
        board.verify(stored, "oracle", root, protocol=SMALL, progress=False)
    data = submission.load(stored)
    for bad in (["sys:exit()"], ["a b"], [], ["random", "random"], "random"):
        with pytest.raises(SubmissionError, match="metadata.agent_specs"):
            submission.validate(dict(data, metadata=dict(data["metadata"], agent_specs=bad)), SMALL)


# ------------------------------------------------------------------ MEDIUM: only outcomes are verified
def test_claims_are_checked_against_the_agents_own_checkpoint(tmp_path, key):
    """The shipped actrce-dqn (seed 1) claiming 5 training frames, a one-hot encoder and no advice verified, and the
    page showed those claims as verified; now verify refuses them, and honest claims show which were checked."""
    root = tmp_path / "lb"
    runs = {1: evaluate("actrce-dqn", ENV, progress=False, protocol=SMALL, training_seed=1)}
    forged = submission.build(dict(META, agent="Fast learner", training_frames=5, encoder="onehot", advice_budget=None),
                              runs, learning_curves={ENV: {1: [(1, 1.0)]}}, protocol=SMALL)
    submission.write(root / "submissions" / "fast-learner.json", forged, protocol=SMALL)
    problems, record = board.verify(root / "submissions" / "fast-learner.json", "actrce-dqn", root, protocol=SMALL,
                                    progress=False)
    assert record is None and [p.split(":", 1)[0] for p in problems] == \
        ["metadata.training_frames", "metadata.encoder", "metadata.advice_budget"]
    assert "claims 5; the agent 'actrce-dqn' was trained for 1,000,002" in problems[0]
    (root / "submissions" / "fast-learner.json").unlink()

    honest = submission.build(dict(META, agent="ACTRCE-DQN (seed 1)", training_frames=1_000_002, encoder="gru",
                                   advice_budget=1.0), runs, learning_curves={ENV: {1: [(1, 1.0)]}}, protocol=SMALL)
    submission.write(root / "submissions" / "actrce.json", honest, protocol=SMALL)
    problems, record = board.verify(root / "submissions" / "actrce.json", "actrce-dqn", root, protocol=SMALL, progress=False)
    assert problems == [] and json.loads(record.read_text())["claims"] == {
        "training_frames": "checked", "encoder": "checked", "advice_budget": "claimed", "learning_curves": "claimed"}
    page = site.build(root, SMALL).read_text()
    row = page.split('id="summary-kgw-single-v0"', 1)[1].split('data-entry="actrce"', 1)[1].split("</tr>", 1)[0]
    assert '<td class="frames" data-value="1000002"' in row and '<td class="encoder" title="goal encoder gru (checked' in row
    assert '<td class="advice claimed"' in row and row.count('<td class="reach claimed"') == 2

    # an outside agent (module:factory) has no training record here: every claim stays a claim, though it verifies
    outside = submission.build(dict(META, agent="Outsider", training_frames=7), {0: evaluate("random", ENV, progress=False,
                                                                                              protocol=SMALL)}, protocol=SMALL)
    submission.write(root / "submissions" / "outsider.json", outside, protocol=SMALL)
    assert board.verify(root / "submissions" / "outsider.json", "langgoal_envs.agents:RandomAgent", root, protocol=SMALL,
                        progress=False)[0] == []
    page = site.build(root, SMALL).read_text()
    row = page.split('id="summary-kgw-single-v0"', 1)[1].split('data-entry="outsider"', 1)[1].split("</tr>", 1)[0]
    assert '<td class="frames claimed" data-value="7"' in row and '<td class="encoder claimed"' in row


def test_another_packages_registered_agent_is_not_imported_to_check_claims(tmp_path, monkeypatch):
    """A name another package registers is not ours: its factory (whose import would run that package's code in the
    board's process, outside the sandbox) is not imported for its training facts, so its claims stay claims."""
    import importlib

    (tmp_path / "outside_pkg.py").write_text(textwrap.dedent("""
        import pathlib
        pathlib.Path(__file__).with_name("imported").write_text("ran in the board's process")

        def make(**kwargs):
            raise AssertionError("not to be built here")

        make.training_facts = lambda env_id, seed: {"training_frames": 7, "encoder": "none", "advice": None}
    """))
    dist = tmp_path / "outside_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: outside-pkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[langgoal.agents]\noutsider = outside_pkg:make\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    from langgoal_envs import agents

    assert agents.registered_agents()["outsider"] == "outside_pkg:make" and not agents.is_ours("outsider")
    problems, claims = board.check_claims(_data("Outsider", envs=ENV, training_frames=7), "outsider")
    assert problems == [] and set(claims.values()) == {"claimed"}
    assert not (tmp_path / "imported").exists() and "outside_pkg" not in sys.modules


# ------------------------------------------------------------------ MEDIUM: a full disk leaves nothing behind
def _limited(code: str, limit: int, cwd: Path) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter whose files may not grow past ``limit`` bytes (a real EFBIG, as a full disk)."""
    prologue = textwrap.dedent(f"""
        import resource, signal
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead of killing us
        from langgoal_envs.evaluation import Protocol
        from langgoal_envs.leaderboard import board
        SMALL = Protocol(episodes_per_split={{"kgw": 12, "doom": 6}})
        resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
    """)
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-c", prologue + textwrap.dedent(code)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_submit_on_a_full_disk_leaves_no_truncated_entry(tmp_path, no_key):
    """A truncated entry used to block every later build and submit; now the failed submit leaves nothing."""
    root = tmp_path / "lb"
    f = tmp_path / "uniform.json"
    submission.write(f, _data("uniform"), protocol=SMALL)
    assert f.stat().st_size > 8192
    done = _limited(f"""
        try:
            board.submit({str(f)!r}, {str(root)!r}, SMALL)
        except OSError as err:
            print(err)
    """, 8192, tmp_path)
    assert done.returncode == 0, done.stderr
    assert f"could not write {root / 'submissions' / 'uniform.json'}: File too large; nothing was written" in done.stdout
    assert list((root / "submissions").iterdir()) == []  # no entry, no temporary file
    assert board.submit(f, root, SMALL) == root / "submissions" / "uniform.json"  # the next submit is not blocked
    site.build(root, SMALL)


def test_verify_on_a_full_disk_leaves_no_empty_record(tmp_path, key):
    """An empty record used to make build fail with a bare JSONDecodeError; now the failed verify writes none."""
    root = tmp_path / "lb"
    stored = root / "submissions" / "uniform.json"
    submission.write(stored, _data("uniform"), protocol=SMALL)
    done = _limited(f"""
        try:
            board.verify({str(stored)!r}, "random", {str(root)!r}, protocol=SMALL, progress=False)
        except OSError as err:
            print(err)
    """, 200, tmp_path)
    assert done.returncode == 0, done.stderr
    assert "could not write" in done.stdout and "nothing was written" in done.stdout
    assert not (root / "verified").exists() or list((root / "verified").iterdir()) == []
    assert "uniform" in site.build(root, SMALL).read_text()


@pytest.mark.parametrize("content, why", [("", "not valid JSON"), ("[1, 2]", "must be a JSON object, got list"),
                                          ("{not json", "not valid JSON"), ('{"sha256": 5}', "missing fields")])
def test_a_damaged_record_is_named_with_what_to_do(tmp_path, no_key, content, why):
    root = tmp_path / "lb"
    submission.write(root / "submissions" / "uniform.json", _data("uniform", envs=ENV), protocol=SMALL)
    (root / "verified").mkdir()
    bad = root / "verified" / "uniform.json"
    bad.write_text(content)
    with pytest.raises(records.RecordError) as err:
        site.build(root, SMALL)
    message = str(err.value)
    assert message.startswith(f"{bad} is not a verification record (") and why in message
    assert message.endswith("delete it, then run `langgoal leaderboard verify` on its entry again to write a new one")
    assert board_main(["build", "--root", str(root)]) == 1  # the command says the same, no traceback


# ------------------------------------------------------------------ MEDIUM: a FIFO is refused, not waited on
def test_submit_refuses_a_fifo_at_once(tmp_path):
    fifo = tmp_path / "entry.json"
    os.mkfifo(fifo)
    done = subprocess.run([sys.executable, "-m", "langgoal_envs.cli", "leaderboard", "submit", str(fifo), "--root",
                           str(tmp_path / "lb")], capture_output=True, text=True, timeout=300)  # the old code waited forever
    assert done.returncode == 1 and f"{fifo} is a FIFO (named pipe), not a regular file" in done.stderr
    with pytest.raises(files.NotAFileError, match="is a folder"):
        files.read_regular(tmp_path, 100)


# ------------------------------------------------------------------ LOW
def test_evaluate_checks_its_metadata_flags_before_it_runs(tmp_path, capsys):
    """A bad --advice-budget or an over-long --name was refused only after the whole evaluation had run."""
    out = tmp_path / "x.json"
    base = ["--agent", "no_such_module:make", "--env", ENV, "--out", str(out), "--no-progress"]
    assert evaluate_main(base + ["--advice-budget", "2"]) == 1
    assert "metadata.advice_budget: 2.0 is outside 0..1" in capsys.readouterr().err  # not "cannot import no_such_module"
    assert evaluate_main(base + ["--name", "x" * 65]) == 1
    assert "metadata.agent: has 65 characters; allowed 1-64" in capsys.readouterr().err
    assert not out.exists()


def test_a_link_names_only_its_host():
    data = _data("uniform", envs=ENV)
    for url in ("https://github.com@evil.example/a/b", "https://user:pw@github.com/a/b"):
        with pytest.raises(SubmissionError, match="metadata.url.*has a user name before its host"):
            submission.validate(dict(data, metadata=dict(data["metadata"], url=url)), SMALL)
    submission.validate(dict(data, metadata=dict(data["metadata"], url="https://github.com/a/b")), SMALL)


def test_reference_names_are_reserved_and_a_squatter_does_not_stop_reproduce(tmp_path, no_key):
    """A squatted `random (LangGoal/KGW-Compose-v0)` with forged outcomes made reproduce abort before the oracle ran."""
    root = tmp_path / "lb"
    squat = tmp_path / "squat.json"
    submission.write(squat, _all_success(f"random ({COMPOSE})", COMPOSE), protocol=SMALL)
    for name in (f"random ({COMPOSE})", "Oracle", "oracle (mine)", "rand0m (doom)"):
        f = tmp_path / "n.json"
        submission.write(f, _all_success(name, COMPOSE), protocol=SMALL, overwrite=True)
        with pytest.raises(board.BoardError, match="is reserved: it reads as the reference agent"):
            board.submit(f, root, SMALL)
    # put there by hand (a pull request can add a file): reproduce does the rest, builds, then says what failed
    target = root / "submissions" / f"{site.slug(f'random ({COMPOSE})')}.json"
    target.write_bytes(squat.read_bytes())
    logs = []
    with pytest.raises(board.BoardError, match=f"{target} holds other outcomes under the reference name"):
        board.reproduce(root, env=COMPOSE, protocol=SMALL, workers=1, progress=False, log=logs.append)
    page = (root / "index.html").read_text()
    assert (root / "verified" / f"{site.slug(f'oracle ({COMPOSE})')}.json").exists()
    assert _group_of(page, site.slug(f"oracle ({COMPOSE})"), COMPOSE) == "verified"
    assert _group_of(page, target.stem, COMPOSE) == "unverified"
