"""Submissions, the validator (on the real protocol), the store (submit / verify / reproduce) and the page."""

from __future__ import annotations

import copy
import hashlib
import json
import shutil
import unicodedata
from pathlib import Path

import pytest

from langgoal_envs.evaluation import Protocol, evaluate, names, submission, suite
from langgoal_envs.leaderboard import board, picture_cache, plots, records, site
from langgoal_envs.leaderboard.fresh import fresh_per_split
from langgoal_envs.evaluation.names import confusable as names_confusable
from langgoal_envs.evaluation.submission import SubmissionError
from langgoal_envs.leaderboard.cli import main as board_main

REPO = Path(__file__).resolve().parents[1]
SMALL = Protocol(episodes_per_split={"kgw": 12, "doom": 6})
META = {"agent": "random", "authors": ["Tester"], "training_frames": 0, "advice_budget": None, "encoder": "none"}
ENV = "LangGoal/KGW-Single-v0"
#: The board's signing key in these tests (a verifier's key would come from a CI secret).
TEST_KEY = "test-only key: signs the records these tests write"


@pytest.fixture(autouse=True, scope="module")
def signing_key():
    """Every test here verifies and builds with one key, as a maintainer's CI does (no key: tests/test_records.py)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(records.KEY_ENV, TEST_KEY)
        mp.delenv(records.KEY_FILE_ENV, raising=False)
        yield records.Key.from_text(TEST_KEY, "test")


@pytest.fixture(scope="module")
def official():
    """A random-agent submission on the real protocol v1 (all KGW envs, all splits, 1,000 episodes each)."""
    return submission.build(META, {0: evaluate("random", "kgw", progress=False)})


def test_real_protocol_submission_validates(official):
    submission.validate(official)
    assert len(official["results"]) == 3
    raw = json.dumps(official).encode()
    assert len(raw) < submission.MAX_BYTES
    submission.validate(submission.loads(raw))


def _set(path):
    def apply(d):
        *head, last = path
        for k in head:
            d = d[k]
        return d, last

    return apply


def _episodes(d):
    return d["results"][ENV]["splits"]["test"]["runs"][0]["episodes"]


def _mutate_episode(field, value):
    def f(d):
        _episodes(d)[3][field] = value

    return f


def _flip_success(d):
    _episodes(d)[5]["success"] = not _episodes(d)[5]["success"]


def _swap(d):
    e = _episodes(d)
    e[0], e[1] = e[1], e[0]


def _duplicate(d):
    e = _episodes(d)
    e[1] = dict(e[0])


def _drop_split(d):
    del d["results"][ENV]["splits"]["test"]


def _dup_run(d):
    runs = d["results"][ENV]["splits"]["test"]["runs"]
    runs.append(copy.deepcopy(runs[0]))


def _short(d):
    del _episodes(d)[-1]


def _unknown_env(d):
    d["results"]["LangGoal/Nope-v0"] = d["results"][ENV]


CASES = [
    (lambda d: d["metadata"].update(protocol_version=2), "metadata.protocol_version"),
    (_mutate_episode("seed", 12345), "episodes[3].seed"),
    (_mutate_episode("instruction", "Reach blue goal and more"), "episodes[3].instruction"),
    (_swap, "episodes[0].seed"),
    (_duplicate, "duplicate episode"),
    (_short, "has 999 episodes"),
    (_drop_split, "splits: missing ['test']"),
    (_flip_success, "summary.successes"),
    (lambda d: d["results"][ENV]["splits"]["test"]["runs"][0]["summary"].update(success_rate=0.99), "summary.success_rate"),
    (lambda d: d["results"][ENV]["splits"]["test"]["runs"][0]["summary"].update(csr_area=0.5), "summary.csr_area"),
    (lambda d: d["results"][ENV]["splits"]["train"]["aggregate"].update(success_iqm=0.9), "aggregate.success_iqm"),
    (_dup_run, "duplicate run for training seed 0"),
    (_mutate_episode("length", 0), "episodes[3].length"),
    (_mutate_episode("length", 26), "episodes[3].length"),
    (_mutate_episode("success", 1), "episodes[3].success"),
    (lambda d: d["metadata"].update(url="javascript:alert(1)"), "metadata.url"),
    (lambda d: d["metadata"].update(url='https://x.org/"><script>'), "metadata.url"),
    (lambda d: d["metadata"].update(agent="x" * 65), "metadata.agent"),
    (lambda d: d["metadata"].update(agent="a\nb"), "metadata.agent"),
    (lambda d: d["metadata"].update(training_seeds=[0, 1]), "no run for training seeds [1]"),
    (lambda d: d["metadata"].update(training_frames=-1), "metadata.training_frames"),
    (lambda d: d["metadata"].update(advice_budget=2), "metadata.advice_budget"),
    (lambda d: d["metadata"].update(date="yesterday"), "metadata.date"),
    (lambda d: d["metadata"].update(code_commit="<b>"), "metadata.code_commit"),
    (lambda d: d["metadata"].update(shoe_size=9), "unknown fields ['shoe_size']"),
    (lambda d: d["metadata"].pop("authors"), "metadata: missing ['authors']"),
    (lambda d: d.update(extra=1), "unknown fields ['extra']"),
    (lambda d: d.update(format="other"), "format"),
    (_unknown_env, "results['LangGoal/Nope-v0']"),
    (lambda d: d["results"][ENV].update(max_steps=30), "max_steps"),
    (lambda d: d.update(learning_curves={ENV: [{"training_seed": 0, "points": [[10, 0.1], [5, 0.2]]}]}), "do not increase"),
    (lambda d: d.update(learning_curves={ENV: [{"training_seed": 0, "points": [[10, 1.5]]}]}), "outside 0..1"),
]


@pytest.mark.parametrize("mutate, field", CASES, ids=[c[1] for c in CASES])
def test_validator_rejects_naming_the_field(official, mutate, field):
    bad = copy.deepcopy(official)
    mutate(bad)
    with pytest.raises(SubmissionError) as err:
        submission.validate(bad)
    assert field in str(err.value)


def test_loader_rejects_bad_json():
    with pytest.raises(SubmissionError, match="duplicate key 'agent'"):
        submission.loads(b'{"metadata": {"agent": "a", "agent": "b"}}')
    with pytest.raises(SubmissionError, match="NaN is not allowed"):
        submission.loads(b'{"x": NaN}')
    with pytest.raises(SubmissionError, match="not valid JSON"):
        submission.loads(b"{")
    with pytest.raises(SubmissionError, match="must be a JSON object"):
        submission.loads(b"[1]")
    with pytest.raises(SubmissionError, match="limit"):
        submission.loads(b" " * (submission.MAX_BYTES + 1))


def test_wrong_protocol_size_is_rejected():
    small = submission.build(META, {0: evaluate("random", ENV, progress=False, protocol=SMALL)}, protocol=SMALL)
    with pytest.raises(SubmissionError, match="has 12 episodes; protocol v1 lists 1000"):
        submission.validate(small)


def _small(name, agent="random", seeds=(0,)):
    meta = dict(META, agent=name, privileged=agent == "oracle")
    return submission.build(meta, {s: evaluate(agent, "kgw", progress=False, protocol=SMALL, training_seed=s) for s in seeds},
                            protocol=SMALL)


def test_submit_never_overwrites(tmp_path):
    root = tmp_path / "lb"
    first = tmp_path / "a.json"
    submission.write(first, _small("uniform"), protocol=SMALL)
    stored = board.submit(first, root, SMALL)
    assert stored == root / "submissions" / "uniform.json" and stored.read_bytes() == first.read_bytes()
    with pytest.raises(board.BoardError, match="already exists"):
        board.submit(first, root, SMALL)
    renamed = tmp_path / "b.json"
    submission.write(renamed, _small("Uniform (again)"), protocol=SMALL)
    with pytest.raises(board.BoardError, match="duplicate entry"):
        board.submit(renamed, root, SMALL)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(dict(_small("broken"), format="nope")))
    with pytest.raises(SubmissionError, match="format"):
        board.submit(bad, root, SMALL)
    assert sorted(p.name for p in (root / "submissions").iterdir()) == ["uniform.json"]
    with pytest.raises(FileExistsError):
        submission.write(first, _small("uniform"), protocol=SMALL)


def test_verify_marks_only_matching_outcomes(tmp_path, signing_key):
    root = tmp_path / "lb"
    good = tmp_path / "good.json"
    submission.write(good, _small("planner", "oracle", seeds=(0, 1)), protocol=SMALL)
    stored = board.submit(good, root, SMALL)
    problems, record = board.verify(good, "oracle", root, protocol=SMALL, training_seeds=[0], progress=False)
    assert problems == [] and json.loads(record.read_text())["training_seeds"] == [0]
    assert site.load_entries(root, SMALL)[0].verified_seeds == (0,)
    board.verify(stored, "oracle", root, protocol=SMALL, training_seeds=[1], progress=False)
    assert site.load_entries(root, SMALL)[0].verified_seeds == (0, 1)

    # A self-consistent file (aggregates recomputed) whose outcomes the agent does not produce.
    runs = {0: evaluate("random", "kgw", progress=False, protocol=SMALL)}
    runs[0][ENV]["train"][2]["success"] = not runs[0][ENV]["train"][2]["success"]
    liar = tmp_path / "liar.json"
    submission.write(liar, submission.build(dict(META, agent="liar"), runs, protocol=SMALL), protocol=SMALL)
    board.submit(liar, root, SMALL)
    problems, record = board.verify(liar, "random", root, protocol=SMALL, progress=False)
    assert record is None and len(problems) == 1 and "episode 2" in problems[0]
    assert not (root / "verified" / "liar.json").exists()

    # A stale record (the entry changed since) no longer counts, even signed.
    rec = root / "verified" / "planner.json"
    rec.write_text(json.dumps(records.sign(dict(json.loads(rec.read_text()), sha256="0" * 64), signing_key)))
    assert site.load_entries(root, SMALL)[0].verified_seeds == ()
    with pytest.raises(ValueError, match="training seeds \\[7\\]"):
        board.verify(good, "oracle", root, protocol=SMALL, training_seeds=[7], progress=False)


def test_cli_submit_verify_build(tmp_path, capsys, official, signing_key):
    root = tmp_path / "lb"
    f = tmp_path / "uniform.json"
    submission.write(f, dict(official, metadata=dict(official["metadata"], agent="uniform")))
    assert board_main(["submit", str(f), "--root", str(root)]) == 0
    assert f"run `langgoal leaderboard build --root {root}`" in capsys.readouterr().out  # the hint builds this board
    assert board_main(["submit", str(f), "--root", str(root)]) == 1
    assert "already exists" in capsys.readouterr().err
    assert board_main(["verify", str(root / "submissions" / "uniform.json"), "--agent", "random", "--root", str(root),
                       "--workers", "1", "--no-progress"]) == 0
    assert f"verified: every episode matches; record {root / 'verified' / 'uniform.json'} (signed with key {signing_key.id})" \
        in capsys.readouterr().out
    assert board_main(["verify", str(f), "--agent", "oracle", "--root", str(root), "--workers", "1", "--no-progress"]) == 1
    assert "NOT verified" in capsys.readouterr().err
    assert board_main(["build", "--root", str(root)]) == 0
    page = (root / "index.html").read_text()
    assert 'id="board-kgw-compose-v0-test-syn"' in page and "&#10003;" in page
    assert json.loads((root / "submission.schema.json").read_text()) == submission.SCHEMA
    assert {p.name for p in (root / "assets").glob("*.png")} >= {"csr-kgw-single-v0.png", "csr-kgw-compose-v0.png"}


def test_page_escapes_everything(tmp_path):
    root = tmp_path / "lb"
    hostile = '<img src=x onerror=alert(1)><script>alert(2)</script>'
    data = _small(hostile, "oracle")
    data["metadata"].update(description='"><b>bold</b>', authors=["<i>me</i>"], url="https://example.org/a?b=1&c=2")
    submission.validate(data, SMALL)
    submission.write(root / "submissions" / "x.json", data, protocol=SMALL)
    page = site.build(root, SMALL).read_text()
    assert "<script>alert" not in page and "<img src=x" not in page and "<b>bold" not in page and "<i>me" not in page
    assert "&lt;img src=x onerror=alert(1)&gt;&lt;script&gt;alert(2)&lt;/script&gt;" in page
    assert 'href="https://example.org/a?b=1&amp;c=2" rel="nofollow noopener noreferrer"' in page
    assert "script-src" not in page and "default-src 'none'" in page  # CSP: no script may run
    assert site._safe_url("javascript:alert(1)") is None and site._safe_url("data:text/html,x") is None
    assert site._label("$x^2$") == r"\$x^2\$"


def test_build_rejects_a_bad_stored_file(tmp_path):
    root = tmp_path / "lb"
    (root / "submissions").mkdir(parents=True)
    (root / "submissions" / "evil.json").write_text('{"format": "langgoal-submission"}')
    with pytest.raises(SubmissionError, match="evil.json"):
        site.build(root, SMALL)


def test_reproduce_is_idempotent(tmp_path, signing_key):
    logs = []
    index = board.reproduce(tmp_path / "lb", protocol=SMALL, workers=1, progress=False, log=logs.append)
    assert index.exists() and any("random: submitted" in x for x in logs)
    entries = site.load_entries(tmp_path / "lb", SMALL)
    assert {e.name: e.verified_seeds for e in entries} == {"oracle": (0,), "random": (0,)}
    logs.clear()
    for record in (tmp_path / "lb" / "verified").glob("*.json"):  # verified (and signed) on another day
        records.write(record, records.sign(dict(records.read(record), date="2020-01-02"), signing_key))
    before = {p.relative_to(tmp_path): p.read_bytes() for p in (tmp_path / "lb").rglob("*") if p.is_file()}
    assert b"2020-01-02" in before[Path("lb/verified/random.json")]
    board.reproduce(tmp_path / "lb", protocol=SMALL, workers=1, progress=False, log=logs.append)
    assert any("already holds these outcomes: verified" in x for x in logs)
    # nothing changed, so nothing is rewritten: not the records (their dates), not the page
    after = {p.relative_to(tmp_path): p.read_bytes() for p in (tmp_path / "lb").rglob("*") if p.is_file()}
    assert after == before


def test_reproduce_says_its_plan_and_shows_every_run_on_one_overall_bar(tmp_path, capsys):
    """The main job names what runs (entry, training seed, env) and how much is left in all."""
    logs = []
    board.reproduce(tmp_path / "lb", protocol=SMALL, workers=1, progress=True, log=logs.append)
    per_suite = sum(SMALL.n_episodes(e) for e in suite("kgw")) * 4
    fresh = fresh_per_split(SMALL, suite("kgw")) * len(suite("kgw")) * 4
    # random and oracle, each submitted and so verified by a second run and its fresh episodes: four runs of the suite
    assert logs[0] == f"reproduce on kgw: 2 reference agents (random, oracle), then 0 trained entries re-verified: {2 * per_suite:,} episodes in all"
    err = capsys.readouterr().err
    final = err.replace("\r", "\n").split("\n")
    overall = [line for line in final if line.startswith("reproduce kgw: all")]
    total = 4 * per_suite + 2 * fresh
    assert overall and f"{total}/{total}" in overall[-1]  # the total grew by each verification run
    assert "evaluate random" in err and "verify random, training seed 0" in err and "KGW-Single-v0" in err
    assert "verify random, training seed 0, fresh episodes" in err


def test_committed_board_is_valid_and_current(tmp_path, monkeypatch):
    """The committed leaderboard: valid on protocol v1, its page what the main job builds from its files, random reproduced.

    The committed page is the main job's (``langgoal leaderboard reproduce``, run without a signing key): the
    entries it re-runs (the references and the KGW entries with a registered agent) are "verified here", every
    other record is unsigned and so counts for nothing.
    """
    monkeypatch.delenv(records.KEY_ENV)
    committed = REPO / "leaderboard"
    names = {p.stem for p in (committed / "submissions").glob("*.json")}
    assert {"random", "oracle"} <= names
    copy_root = tmp_path / "lb"
    shutil.copytree(committed / "submissions", copy_root / "submissions")
    shutil.copytree(committed / "verified", copy_root / "verified")
    plan, skipped = board.reverify_plan(committed, "kgw")
    assert skipped == [] and len(plan) == 6
    here = {}
    for name in ["random", "oracle", *(item.stored.stem for item in plan)]:
        rec = records.read(committed / "verified" / f"{name}.json")
        assert rec["sha256"] == hashlib.sha256((committed / "submissions" / f"{name}.json").read_bytes()).hexdigest()
        here[name] = board.Verification(tuple(rec["training_seeds"]), rec["claims"])
    rebuilt = site.build(copy_root, verified_here=here).read_text()
    assert rebuilt == (committed / "index.html").read_text(), "leaderboard/index.html is stale: run `langgoal leaderboard reproduce`"
    entries = {e.name: e for e in site.load_entries(committed, key=None)}
    assert not any(e.verified for e in entries.values())  # no key, no run here: nothing counts
    fresh = evaluate("random", list(entries["random"].data["results"]), progress=False)
    assert board.compare(entries["random"].data, {0: fresh}) == []


# ------------------------------------------------------------------ a failed build keeps the page
def _page_state(root):
    """Every file of the built page, by path relative to the board, with its bytes."""
    files = [root / "index.html", root / "submission.schema.json", *sorted((root / "assets").iterdir())]
    return {str(p.relative_to(root)): p.read_bytes() for p in files}


def test_lone_surrogates_are_refused(official):
    for field in ("agent", "description", "encoder"):
        bad = copy.deepcopy(official)
        bad["metadata"][field] = "x\ud800y"
        with pytest.raises(SubmissionError, match=f"metadata.{field}: .*surrogate.*UTF-8"):
            submission.validate(bad)
    bad = copy.deepcopy(official)
    bad["metadata"]["authors"] = ["ok", "\udfff"]
    with pytest.raises(SubmissionError, match=r"metadata.authors\[1\]"):
        submission.validate(bad)


def test_build_with_a_surrogate_entry_leaves_the_previous_page_whole(tmp_path):
    """A stored file holding a lone surrogate (valid JSON: ``\\ud800``) stops the build before it touches the page."""
    root = tmp_path / "lb"
    submission.write(root / "submissions" / "random.json", _small("random"), protocol=SMALL)
    site.build(root, SMALL)
    before = _page_state(root)
    assert len(before["index.html"]) > 1000
    forged = _small("forged", "oracle")
    forged["metadata"]["description"] = "bad \ud800 text"
    (root / "submissions" / "forged.json").write_text(json.dumps(forged), encoding="ascii")
    with pytest.raises(SubmissionError, match="forged.json: metadata.description"):
        site.build(root, SMALL)
    assert _page_state(root) == before


def test_build_that_fails_midway_leaves_the_previous_page_whole(tmp_path, monkeypatch):
    """A failure while the pictures are drawn (a full disk, say) changes nothing on the page and leaves no litter."""
    import matplotlib.figure

    root = tmp_path / "lb"
    submission.write(root / "submissions" / "random.json", _small("random"), protocol=SMALL)
    site.build(root, SMALL)
    before = _page_state(root)
    submission.write(root / "submissions" / "oracle.json", _small("oracle", "oracle"), protocol=SMALL)
    real, calls = matplotlib.figure.Figure.savefig, []

    def savefig_until_the_disk_fills(self, *args, **kwargs):
        calls.append(args[0])
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig_until_the_disk_fills)
    with pytest.raises(OSError, match="No space left"):
        site.build(root, SMALL, pictures=picture_cache.PictureCache(None))  # drawn, not copied from a cache
    assert _page_state(root) == before
    assert sorted(p.name for p in root.iterdir()) == ["assets", "index.html", "submission.schema.json", "submissions"]
    monkeypatch.undo()
    site.build(root, SMALL)
    assert 'data-entry="oracle"' in (root / "index.html").read_text()


# ------------------------------------------------------------------ numbers and nesting
@pytest.mark.parametrize("version", [1.0, True, "1", None])
def test_protocol_version_must_be_the_int(official, version):
    bad = copy.deepcopy(official)
    bad["metadata"]["protocol_version"] = version
    with pytest.raises(SubmissionError, match="metadata.protocol_version: must be an integer"):
        submission.validate(bad)


@pytest.mark.parametrize("seed", [2**63, 2**32, -1, 1.0, True])
def test_training_seeds_are_ints_in_the_documented_range(official, seed):
    bad = copy.deepcopy(official)
    bad["metadata"]["training_seeds"] = [seed]
    for block in bad["results"].values():
        for split in block["splits"].values():
            split["runs"][0]["training_seed"] = seed
    with pytest.raises(SubmissionError, match=r"metadata.training_seeds\[0\]: .*(integer|outside 0\.\.4294967295)"):
        submission.validate(bad)
    assert submission.MAX_TRAINING_SEED == 2**32 - 1
    assert submission.SCHEMA["properties"]["metadata"]["properties"]["training_seeds"]["items"]["maximum"] == 2**32 - 1


def test_huge_numbers_and_deep_nesting_are_submission_errors(official):
    """Python's own limits (4,300-digit int strings, the recursion limit) surface as SubmissionError, never bare."""
    huge = "1" + "0" * 5000
    with pytest.raises(SubmissionError, match="<json>: .*digits"):
        submission.loads(f'{{"metadata": {{"training_frames": {huge}}}}}'.encode())
    with pytest.raises(SubmissionError, match="<json>: .*nested too deeply"):
        submission.loads(b"[" * 100_000 + b"]" * 100_000)
    with pytest.raises(SubmissionError, match="<json>: .*nested too deeply"):
        submission.loads(b'{"a":' * 100_000 + b"1" + b"}" * 100_000)
    # The same through the Python API, on objects never read from JSON.
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    for field, value, expected in (("training_frames", 10**5000, "5001 digits"), ("training_frames", deep, "must be an integer"),
                                   ("advice_budget", -(10**5000), "must be a finite number"), ("advice_budget", deep, "finite number"),
                                   ("agent", deep, "must be a string")):
        bad = copy.deepcopy(dict(official, results={}))  # results are checked after the metadata
        bad["metadata"][field] = value
        with pytest.raises(SubmissionError, match=f"metadata.{field}: .*{expected}"):
            submission.validate(bad)
    bad = copy.deepcopy(official)
    _episodes(bad)[3]["length"] = 10**5000
    with pytest.raises(SubmissionError, match=r"episodes\[3\].length: an integer of 5001 digits is outside 1..25"):
        submission.validate(bad)
    bad = copy.deepcopy(official)
    bad["results"][ENV]["splits"]["test"]["aggregate"]["success_iqm_ci"] = deep
    with pytest.raises(SubmissionError, match="aggregate.success_iqm_ci: is"):
        submission.validate(bad)


def test_cli_submit_reports_a_deep_file_cleanly(tmp_path, capsys):
    f = tmp_path / "deep.json"
    f.write_bytes(b"[" * 100_000 + b"]" * 100_000)
    assert board_main(["submit", str(f), "--root", str(tmp_path / "lb")]) == 1
    assert "nested too deeply" in capsys.readouterr().err


# ------------------------------------------------------------------ unverified entries rank apart
def test_forged_results_do_not_outrank_verified_ones(tmp_path):
    """A self-consistent all-success file (aggregates recomputed) ranks below the verified oracle, in its own group."""
    root = tmp_path / "lb"
    board.reproduce(root, protocol=SMALL, workers=1, progress=False, log=lambda _: None)
    runs = {0: evaluate("random", "kgw", progress=False, protocol=SMALL)}
    for by_split in runs[0].values():
        for rows in by_split.values():
            for r in rows:
                r.update(success=True, length=1, **{"return": 1.0})
    forged = tmp_path / "forged.json"
    submission.write(forged, submission.build(dict(META, agent="Forged"), runs, protocol=SMALL), protocol=SMALL)
    board.submit(forged, root, SMALL)
    page = site.build(root, SMALL).read_text()
    for env_id in runs[0]:
        for split in ("train", "test", "train-syn", "test-syn"):
            table = page.split(f'id="board-{site.slug(env_id)}-{split}"', 1)[1].split("</table>", 1)[0]
            verified, unverified = table.split('<tbody class="group-unverified">', 1)
            assert '<tbody class="group-verified">' in verified
            assert 'data-entry="oracle"' in verified and 'data-entry="random"' in verified and "forged" not in verified
            assert 'data-entry="forged"' in unverified and "Not verified" in unverified
            assert verified.index('data-entry="oracle"') < verified.index('data-entry="random"')
            assert '<td class="rank">1</td>' in unverified  # ranked within its own group
    for split in ("train", "test"):  # the suite tables too
        table = page.split(f'id="suite-kgw-{split}"', 1)[1].split("</table>", 1)[0]
        verified, unverified = table.split('<tbody class="group-unverified">', 1)
        assert 'data-agent="oracle"' in verified and 'data-agent="Forged"' in unverified
    # With every entry verified there is one group and no "Not verified" label.
    (root / "submissions" / "forged.json").unlink()
    assert "Not verified" not in site.build(root, SMALL).read_text()


# ------------------------------------------------------------------ names that impersonate
BAD_NAMES = [  # name, what the error says (literally)
    ("\u202eelcaro", "bidirectional control U+202E RIGHT-TO-LEFT OVERRIDE"),
    ("oracle\u2066", "bidirectional control U+2066"),
    ("\u200b\u200b", "invisible character U+200B ZERO WIDTH SPACE"),
    ("ora\u200dcle", "invisible character U+200D ZERO WIDTH JOINER"),
    ("oracle\u3164", "invisible character U+3164 HANGUL FILLER"),
    ("oracle\ufe0f", "invisible character U+FE0F VARIATION SELECTOR-16"),
    ("or\u00adacle", "invisible character U+00AD SOFT HYPHEN"),
    ("\ue000", "private-use character U+E000"),
    ("a\u2028b", "U+2028 LINE SEPARATOR"),
    ("a\x85b", "control characters (U+0085"),
    ("ｏｒａｃｌｅ", "not in Unicode NFKC form (compatibility characters such as fullwidth letters or ligatures); write 'oracle'"),
    ("ﬁnder", "write 'finder'"),
    (" oracle", "leading, trailing or repeated spaces; write 'oracle'"),
    ("my  agent", "write 'my agent'"),
    ("   ", "leading, trailing or repeated spaces"),
    ("--!", "has no letter or digit"),
]


def test_names_must_be_visible_normal_text(official):
    for name, message in BAD_NAMES:
        bad = copy.deepcopy(dict(official, results={}))  # the metadata is checked first
        bad["metadata"]["agent"] = name
        with pytest.raises(SubmissionError) as err:
            submission.validate(bad)
        assert str(err.value).startswith("metadata.agent: ") and message in str(err.value), (ascii(name), str(err.value))


def test_other_shown_text_refuses_bidi_and_invisible_characters(official):
    for field, value, message in (("description", "ok \u202e reversed", "bidirectional control"),
                                  ("description", "two\u2029paragraphs", "PARAGRAPH SEPARATOR"),
                                  ("encoder", "gru\u200b", "invisible"), ("authors", ["A\u2060B"], "invisible")):
        bad = copy.deepcopy(official)
        bad["metadata"][field] = value
        with pytest.raises(SubmissionError, match=f"metadata.{field}.*{message}"):
            submission.validate(bad)
    fine = copy.deepcopy(official)  # free text keeps joiners (emoji, Persian) and any script
    fine["metadata"].update(description="\U0001f469\u200d\U0001f4bb by \u0645\u06cc\u200c\u062e\u0648\u0627\u0647\u0645",
                            agent="强化学习代理 café", authors=["Zoë Ünal", "李雷"])
    submission.validate(fine)


IMPOSTORS = ["\u043eracle", "\u03bfracle", "ORACLE", "Oracle!", "orac1e", "0racle", "oracle.", "òracle", "o r a c l e",
             "r\u0430ndom", "rand0m", "randorn", "R\u0410NDOM", "rändom", "random\u0301"]


@pytest.mark.parametrize("impostor", IMPOSTORS, ids=[ascii(n) for n in IMPOSTORS])
def test_names_confusable_with_an_entry_are_refused(tmp_path, impostor):
    root = tmp_path / "lb"
    for name, agent in (("oracle", "oracle"), ("random", "random")):  # reference entries: reproduce stores them
        submission.write(root / "submissions" / f"{name}.json", _small(name, agent), protocol=SMALL)
    data = _small("someone else", "random", seeds=(1,))
    data["metadata"]["agent"] = unicodedata.normalize("NFKC", impostor)
    f = tmp_path / "impostor.json"
    f.write_text(json.dumps(data, ensure_ascii=False), encoding="utf-8")
    if names.script_problem(data["metadata"]["agent"]):  # a word mixing scripts: refused by the name rules first
        with pytest.raises(submission.SubmissionError, match="mixes the scripts"):
            board.submit(f, root, SMALL)
    else:
        with pytest.raises(board.BoardError, match="is confusable with the entry '(oracle|random)'"):
            board.submit(f, root, SMALL)
    assert sorted(p.name for p in (root / "submissions").iterdir()) == ["oracle.json", "random.json"]


def test_slugs_are_readable_and_unique(tmp_path):
    from langgoal_envs.evaluation import names

    assert site.slug("LangGoal/KGW-Single-v0") == "kgw-single-v0"
    assert site.slug("ACTRCE-DQN (gru, KGW-Single-v0, advice 0.01)") == "actrce-dqn-gru-kgw-single-v0-advice-0-01"
    assert site.slug("强化学习代理") == "强化学习代理" and site.slug("Café Agent") == "café-agent"
    assert site.slug("Straße") == "strasse" and site.slug("एजेंट एक") == "एजेंट-एक"  # marks stay inside their word
    long_a, long_b = "A" * 40 + " first variant", "A" * 40 + " second variant"  # the same first 48 characters
    assert site.slug(long_a) == "a" * 40 + "-first-variant" and site.slug(long_a) == site.slug(long_a.lower())
    cut_a, cut_b = site.slug(long_a + " x" * 10), site.slug(long_a + " y" * 10)  # 74 characters: cut, hashed
    assert cut_a != cut_b and len(cut_a) <= 64 and cut_a.startswith("a" * 40 + "-first-variant-")
    assert cut_a[-9] == "-" and int(cut_a[-8:], 16) >= 0  # 8 hex digits of the whole slug's SHA-256
    assert all(c.isalnum() or c == "-" for c in cut_a)
    assert len(site.slug("字" * 64 + "x").encode()) <= 200
    assert not names.confusable(long_a, long_b)

    # Stored side by side: two CJK names (both slugged to "agent" before) and two names sharing 48 characters.
    root = tmp_path / "lb"
    stored = []
    for i, name in enumerate(["强化学习代理", "深度强化学习代理", long_a, long_b]):
        f = tmp_path / f"{i}.json"
        submission.write(f, _small(name, "random", seeds=(i,)), protocol=SMALL)
        stored.append(board.submit(f, root, SMALL).name)
    assert stored == ["强化学习代理.json", "深度强化学习代理.json", f"{site.slug(long_a)}.json", f"{site.slug(long_b)}.json"]
    assert len(set(stored)) == 4
    page = site.build(root, SMALL).read_text(encoding="utf-8")
    assert all(f'data-entry="{Path(s).stem}"' in page for s in stored)


def test_verify_finds_an_entry_stored_under_an_older_slug(tmp_path):
    """Entries stored before slugs changed (cut at 48 characters) keep their files and still verify."""
    root = tmp_path / "lb"
    name = "Random agent with a rather long name, cut at 48 characters"
    data = _small(name)
    old = root / "submissions" / "random-agent-with-a-rather-long-name-cut-at-48-c.json"
    submission.write(old, data, protocol=SMALL)
    assert site.slug(name) != old.stem
    problems, record = board.verify(old, "random", root, protocol=SMALL, progress=False)
    assert problems == [] and record == root / "verified" / old.name
    assert site.load_entries(root, SMALL)[0].verified_seeds == (0,)


def test_committed_entries_keep_their_files():
    """(That no two committed names clash is tests/test_names.py's.)"""
    entries = site.load_entries(REPO / "leaderboard")
    # every committed file is where its slug puts it, but for the two cut at 48 characters by the old slugs
    moved = {e.name for e in entries if site.slug(e.data["metadata"]["agent"]) != e.name}
    assert all(len(m) == 48 for m in moved), moved


# ------------------------------------------------------------------ concurrent submits
RACER = """
import sys, time
from pathlib import Path
from langgoal_envs.leaderboard.cli import main
ready, go, args = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3:]
ready.touch()
while not go.exists():
    time.sleep(0.001)
sys.exit(main(args))
"""


def _race(tmp_path, files, root):
    """Run ``langgoal leaderboard submit`` on each file in its own process, all released at once; [(rc, stderr)]."""
    import subprocess
    import sys
    import time

    go = tmp_path / "go"
    procs = []
    for i, f in enumerate(files):
        ready = tmp_path / f"ready-{i}"
        procs.append((ready, subprocess.Popen([sys.executable, "-c", RACER, str(ready), str(go), "submit", str(f), "--root", str(root)],
                                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    deadline = time.monotonic() + 300
    while not all(r.exists() for r, _ in procs):
        assert time.monotonic() < deadline and all(p.poll() is None for _, p in procs), [p.communicate() for _, p in procs]
        time.sleep(0.01)
    go.touch()
    out = []
    for _, p in procs:
        _, err = p.communicate(timeout=600)
        out.append((p.returncode, err))
    return out


def _fillers(official, root, n=3):
    """``n`` stored entries with outcomes of their own: each submit reads them all, which widens the old race."""
    for k in range(n):
        runs = {0: {e: {sp: [dict(r) for r in b["runs"][0]["episodes"]] for sp, b in env["splits"].items()}
                    for e, env in official["results"].items()}}
        runs[0][ENV]["train"][k]["success"] = not runs[0][ENV]["train"][k]["success"]
        submission.write(root / "submissions" / f"filler-{k}.json",
                         submission.build(dict(META, agent=f"filler {k}"), runs))


def test_concurrent_submits_are_decided_one_at_a_time(tmp_path, official):
    """Real processes: the same file four times at once, then the same outcomes under four names at once."""
    root = tmp_path / "lb"
    _fillers(official, root)
    same = tmp_path / "uniform.json"
    submission.write(same, dict(official, metadata=dict(official["metadata"], agent="uniform")))
    (tmp_path / "a").mkdir()
    results = _race(tmp_path / "a", [same] * 4, root)
    assert sorted(rc for rc, _ in results) == [0, 1, 1, 1], results
    for rc, err in results:
        assert rc == 0 or ("already exists" in err and "Errno" not in err), err
    assert sorted(p.name for p in (root / "submissions").iterdir()) == ["filler-0.json", "filler-1.json", "filler-2.json",
                                                                         "uniform.json"]
    renamed = []
    for name in ("Alpha", "Beta", "Gamma", "Delta"):
        f = tmp_path / f"{name}.json"
        submission.write(f, dict(official, metadata=dict(official["metadata"], agent=name)))
        renamed.append(f)
    root = tmp_path / "lb2"
    _fillers(official, root)
    (tmp_path / "b").mkdir()
    results = _race(tmp_path / "b", renamed, root)
    assert sorted(rc for rc, _ in results) == [0, 1, 1, 1], results
    assert all(rc == 0 or "duplicate entry" in err for rc, err in results), results
    assert len(list((root / "submissions").iterdir())) == 3 + 1
    assert sorted(p.name for p in root.iterdir()) == ["submissions"]  # the lock leaves nothing behind


# ------------------------------------------------------------------ the page: summary, suite view, curves, instructions
from langgoal_envs.leaderboard import breakdown, curves, display  # noqa: E402
from langgoal_envs.evaluation.protocol import env_facts  # noqa: E402

PAGE = Protocol(episodes_per_split={"kgw": 15, "doom": 6})  # 5 episodes per KGW-Single instruction: its heat map is drawn


def test_frames_and_advice_read_as_people_write_them():
    assert [display.frames(n) for n in (0, 999, 1000, 12_345, 900_001, 999_600, 1_000_001, 2_000_003, 9_960_000, 2_500_000_000)] == \
        ["0", "999", "1k", "12k", "900k", "1.0M", "1.0M", "2.0M", "10M", "2.5B"]
    assert [display.advice(b) for b in (None, 1.0, 0.1, 0.01, 0.005, 0.0)] == ["none", "100%", "10%", "1%", "0.5%", "0%"]
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match=f"frames={bad!r}; it must be an int >= 0"):
            display.frames(bad)
    for bad in (2, -0.1, float("nan"), True):
        with pytest.raises(ValueError, match=f"advice budget {bad!r}; it must be None or a fraction"):
            display.advice(bad)


def test_short_names_drop_only_what_the_section_says():
    words = ["LangGoal/KGW-Single-v0", "KGW-Single-v0", "kgw"]
    assert display.short_name("ACTRCE-DQN (gru, KGW-Single-v0, advice 0.01)", words) == "ACTRCE-DQN (gru, advice 0.01)"
    assert display.short_name("ACTRCE-DQN (gru, KGW-Single-v0)", words) == "ACTRCE-DQN (gru)"
    assert display.short_name("X (KGW-Single-v0)", words) == "X"
    assert display.short_name("X (gru, KGW-Single-6Lava-v0)", words) == "X (gru, KGW-Single-6Lava-v0)"  # another env stays
    assert display.short_name("KGW-Single-v0 agent", words) == "KGW-Single-v0 agent"  # only a trailing parenthesis
    assert display.short_name("(KGW-Single-v0)", words) == "(KGW-Single-v0)"  # never an empty name
    assert display.short_name("random (doom)", ["Doom-Easy-v0", "doom"]) == "random"


def test_commits_link_only_into_a_repository_url():
    c = "0123abc"
    assert display.commit_url("https://github.com/me/agent/tree/main/x", c) == "https://github.com/me/agent/commit/0123abc"
    assert display.commit_url("https://gitlab.com/me/agent.git", c) == "https://gitlab.com/me/agent/-/commit/0123abc"
    for url in ("https://example.org/me/agent", "https://github.com/me", "javascript:alert(1)", None):
        assert display.commit_url(url, c) is None, url
    assert display.commit_url("https://github.com/me/agent", "unknown") is None


def test_pretraining_shifts_the_learning_curve_and_counts_in_sample_efficiency():
    """The committed "after pessimistic" entry: its curve starts at 0 frames, its row counts 900k (500k of pre-training)."""
    data = json.loads((REPO / "leaderboard/submissions/actrce-minus-dqn-gru-kgw-single-v0-after-pessimi.json").read_text())
    assert data["learning_curves"][ENV][0]["points"][0][0] == 0
    drawn = curves.shifted(data, ENV)
    assert drawn.pretraining == curves.PreTraining(500_000, "pessimistic") and drawn.problem is None
    assert [x[0] for _, x, _ in drawn.runs] == [500_000, 500_000]
    assert drawn.runs[0][1][-1] == 500_000 + data["learning_curves"][ENV][0]["points"][-1][0] <= data["metadata"]["training_frames"]
    first = next(f for f, v in data["learning_curves"][ENV][0]["points"] if v >= 0.5)
    assert curves.reach_by_seed(drawn, 0.5)[0] == first + 500_000
    assert curves.shifted(dict(data, learning_curves={}), ENV) is None
    meta = dict(data["metadata"], description="started from 2,000,000 frames of pessimistic pre-training")
    with pytest.raises(ValueError, match="2,000,000 frames of pre-training, more than its training_frames 900,000"):
        curves.pretraining(meta)
    assert curves.shifted(dict(data, metadata=meta), ENV).problem.startswith("the description declares 2,000,000")
    assert curves.pretraining(dict(meta, description="trained from scratch")) is None


def test_frames_to_reach_is_the_first_point_at_the_level():
    pts = [(0, 0.1), (100, 0.5), (200, 0.4), (300, 0.9)]
    assert [curves.frames_to_reach(pts, lv) for lv in (0.05, 0.5, 0.75, 0.95)] == [0, 100, 300, None]
    assert curves.frames_to_reach(pts, 0.5, offset=1000) == 1100
    with pytest.raises(ValueError, match="level=0"):
        curves.frames_to_reach(pts, 0)


def test_per_instruction_groups_synonyms_by_canonical_instruction():
    data = submission.build(META, {s: evaluate("random", [ENV, "LangGoal/KGW-Compose-v0"], progress=False, protocol=PAGE,
                                               training_seed=s) for s in (0, 1)}, protocol=PAGE)
    for env_id in data["results"]:
        canonical = breakdown.canonical_forms(env_id)
        for split in ("train", "test", "train-syn", "test-syn"):
            block = data["results"][env_id]["splits"][split]
            counts = breakdown.per_instruction(block, canonical)
            base = {canonical(t) for t in env_facts(env_id).splits[breakdown.BASE_SPLIT[split]]}
            assert set(counts) <= base  # synonym phrasings fall on their canonical instruction
            if split in ("train", "test"):  # balanced: every instruction while episodes last
                assert len(counts) == min(len(base), PAGE.n_episodes(env_id))
            assert sum(n for _, n in counts.values()) == 2 * PAGE.n_episodes(env_id)
            assert sum(s for s, _ in counts.values()) == sum(r["summary"]["successes"] for r in block["runs"])
    raw = breakdown.per_instruction(data["results"][ENV]["splits"]["train-syn"])  # as written: the synonyms apart
    assert len(raw) > len(breakdown.per_instruction(data["results"][ENV]["splits"]["train-syn"], breakdown.canonical_forms(ENV)))


@pytest.fixture(scope="module")
def page_board(tmp_path_factory):
    """A board like the real one: reference agents on every KGW env, one agent trained per env, a pre-trained run."""
    root = tmp_path_factory.mktemp("page") / "lb"
    curve = [(0, 0.0), (500, 0.6), (1000, 0.9)]

    def put(name, envs, agent="random", seeds=(0,), learning=None, **meta):
        runs = {s: evaluate(agent, envs, progress=False, protocol=PAGE, training_seed=s) for s in seeds}
        data = submission.build(dict(META, agent=name, privileged=agent == "oracle", **meta), runs, protocol=PAGE,
                                learning_curves={e: {s: learning for s in seeds} for e in envs} if learning else None)
        submission.write(root / "submissions" / f"{site.slug(name)}.json", data, protocol=PAGE)

    put("random", "kgw")
    put("oracle", "kgw", agent="oracle")
    put("Agent X (gru, KGW-Single-v0)", [ENV], seeds=(0, 1), learning=curve, training_frames=900_001, advice_budget=1.0,
        encoder="gru", description="langgoal_baselines actrce/gru, started from 200 frames of pessimistic pre-training")
    put("Agent X (gru, KGW-Compose-v0)", ["LangGoal/KGW-Compose-v0"], learning=curve, training_frames=2_000_003,
        advice_budget=0.01, url="https://github.com/me/agent", code_commit="0123abcd")
    for name in ("random", "oracle"):
        assert board.verify(root / "submissions" / f"{name}.json", name, root, protocol=PAGE, progress=False)[0] == []
    site.build(root, PAGE)
    return root


def _section(page, anchor):
    return page.split(f'<section id="{anchor}"', 1)[1].split("</section>", 1)[0]


def test_env_sections_open_with_a_summary_in_reading_form(page_board):
    page = (page_board / "index.html").read_text()
    for env_id in ("LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0", "LangGoal/KGW-Compose-v0"):
        section = _section(page, site.slug(env_id))
        assert section.index("<table") == section.index(f'<table class="board summary" id="summary-{site.slug(env_id)}"')
        assert section.index("<details") > section.index("</table>")  # the split tables come after, collapsed
        for split in ("train", "test", "train-syn", "test-syn"):
            assert section.index(f'id="board-{site.slug(env_id)}-{split}"') > section.index("<details")
    single = _section(page, "kgw-single-v0")
    entries = {e.name: e for e in site.load_entries(page_board, PAGE)}
    x = entries[site.slug("Agent X (gru, KGW-Single-v0)")].data
    row = single.split('data-entry="agent-x-gru-kgw-single-v0"', 1)[1].split("</tr>", 1)[0]
    assert '<span title="Agent X (gru, KGW-Single-v0) \u2014 by Tester">Agent X (gru)</span>' in row  # env dropped, full name kept
    # an unverified entry's claims read as claims (italics, and the tooltip says so)
    assert ('<td class="frames claimed" data-value="900001" title="900,001 training frames (as the submission claims '
            'it; not checked)">900k</td>') in row
    assert 'title="teacher advice in the first 100% of training frames (as the submission claims it; not checked)">100%</td>' in row
    agg = {s: x["results"][ENV]["splits"][s]["aggregate"] for s in ("train", "test")}
    assert f'<td class="gap" data-value="{agg["train"]["success_iqm"] - agg["test"]["success_iqm"]!r}">' in row
    # pre-training of 200 frames: the curve's 0.6 at 500 frames reaches 0.5 at 700, its 0.9 at 1000 reaches 0.75 at 1200
    assert '<td class="reach claimed" data-level="0.5" data-value="700"' in row
    assert '<td class="reach claimed" data-level="0.75" data-value="1200"' in row
    assert 'data-level="0.5" title="the entry submitted no learning curve">no curve</td>' in single  # random and oracle
    compose = _section(page, "kgw-compose-v0")
    assert ">2.0M</td>" in compose and ">1%</td>" in compose and "Agent X (gru)<" in compose
    assert "No per-instruction heat map for LangGoal/KGW-Compose-v0" in compose  # 15 episodes for 17 instructions
    assets = {p.name for p in (page_board / "assets").glob("*.png")}
    assert {"instructions-kgw-single-v0.png", "learning-kgw-single-v0.png", "efficiency-kgw-single-v0.png"} <= assets
    assert "instructions-kgw-compose-v0.png" not in assets
    assert "shifted right by its 200 frames of pessimistic pre-training" in single
    # a commit links only where the entry names a repository
    subs = _section(page, "submissions")
    assert '<a href="https://github.com/me/agent/commit/0123abcd" rel="nofollow noopener noreferrer">' in subs
    assert subs.count("/commit/") == 1
    # every column heading has its definition, and the definitions block holds them all
    columns = _section(page, "columns")
    for head, _ in site.COLUMNS.values():
        assert f"<dt>{head.split(' {')[0]}" in columns
    assert " style=" not in page and "<script" not in page  # nothing the CSP would have to block


def test_suite_view_gathers_agents_trained_per_env(page_board):
    page = (page_board / "index.html").read_text()
    table = page.split('id="suite-kgw-summary"', 1)[1].split("</table>", 1)[0]
    rows = {r.split('"', 1)[0]: r for r in table.split('data-agent="')[1:]}
    assert set(rows) == {"oracle", "random", "Agent X (gru)"}
    x = rows["Agent X (gru)"]
    assert 'class="covers" data-value="2"' in x and ">2 of 3<" in x
    assert x.count(">missing</td>") == 2 and 'data-env="LangGoal/KGW-Single-6Lava-v0" data-split="train"' in x
    entries = {e.name: e for e in site.load_entries(page_board, PAGE)}
    values = [entries[site.slug(f"Agent X (gru, {e})")].data["results"][f"LangGoal/{e}"]["splits"]["train"]["aggregate"]["success_iqm"]
              for e in ("KGW-Single-v0", "KGW-Compose-v0")]
    assert f'class="mean" data-split="train" data-value="{sum(values) / 2!r}"' in x  # over covered envs only, no 0
    # verified oracle and random first; the unverified agent apart, below them
    verified, unverified = table.split('<tbody class="group-unverified">', 1)
    assert 'data-agent="oracle"' in verified and 'data-agent="random"' in verified and "Agent X" in unverified


def test_suite_agents_do_not_merge_two_claims_for_one_env(page_board):
    entries = site.load_entries(page_board, PAGE)
    clash = copy.deepcopy(next(e for e in entries if e.name == "random"))
    clash.name, clash.data["metadata"]["agent"] = "random-single", "random (KGW-Single-v0)"
    clash.data["results"] = {ENV: clash.data["results"][ENV]}
    from langgoal_envs.leaderboard.suite_agents import suite_agents

    agents = {a.name: a for a in suite_agents([*entries, clash], site._env_order(entries), "kgw")}
    assert {"random", "random (KGW-Single-v0)"} <= set(agents)  # apart, under their full names
    assert list(agents["random"].entries) == ["LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0", "LangGoal/KGW-Compose-v0"]


# ------------------------------------------------------------------ the page: learned agents, the paper, pictures


def test_learned_agents_are_trained_and_not_privileged(page_board):
    """Each env's second table holds learned agents only, then the paper's rows, marked as not run here."""
    entries = {e.name: e for e in site.load_entries(page_board, PAGE)}
    assert [n for n, e in sorted(entries.items()) if site.learned(e)] == ["agent-x-gru-kgw-compose-v0", "agent-x-gru-kgw-single-v0"]
    trained_oracle = copy.deepcopy(entries["oracle"])
    trained_oracle.data["metadata"]["training_frames"] = 10  # trained, but it reads the env: not a learned agent
    assert not site.learned(trained_oracle)
    page = (page_board / "index.html").read_text()
    single = _section(page, "kgw-single-v0")
    learned = single.split('<table class="board learned" id="learned-kgw-single-v0"', 1)[1].split("</table>", 1)[0]
    ours, reported = learned.split('<tbody class="group-paper">', 1)
    assert 'data-entry="agent-x-gru-kgw-single-v0"' in ours and 'data-entry="oracle"' not in ours
    assert 'data-entry="random"' not in ours
    assert single.index('id="summary-kgw-single-v0"') < single.index('id="learned-kgw-single-v0"')  # the summary first
    assert "Reported in the paper, not run here: KGW, 3 lavas, single goals." in reported
    assert '<tr class="paper" data-paper-agent="ACTRCE (GRU)">' in reported and "section 4.3.1" in reported
    assert '<span class="point">\u2248\u202f0.8</span>' in reported  # "around 80%": approximate
    assert "failed to learn at all" in reported and 'class="reported"' in reported


def test_paper_numbers_stand_on_envs_without_learned_agents(tmp_path):
    """Doom-Hard holds only the references here: the table says so, and shows the paper's numbers at their frames."""
    root = tmp_path / "lb"
    data = submission.build(dict(META, agent="random (doom)"), {0: evaluate("random", "LangGoal/Doom-Hard-v0",
                                                                            progress=False, protocol=PAGE)}, protocol=PAGE)
    submission.write(root / "submissions" / "random-doom.json", data, protocol=PAGE)
    page = site.build(root, PAGE, pictures=picture_cache.PictureCache(tmp_path / "cache")).read_text()
    table = page.split('id="learned-doom-hard-v0"', 1)[1].split("</table>", 1)[0]
    assert "No learned agent has an entry on LangGoal/Doom-Hard-v0 yet." in table
    row = table.split('data-paper-agent="ACTRCE (GRU)"', 1)[1].split("</tr>", 1)[0]
    assert ('<span class="point">0.69 &plusmn; 0.04<span class="ci">at 8.0M frames</span></span>'
            '<span class="point">0.83 &plusmn; 0.02<span class="ci">at 16M frames</span></span>') in row
    assert "table 3 (vizdoom_results_5obj_single)" in row and ">8.0M, 16M</td>" in row
    assert "arXiv:1902.04546" in page


def test_frames_of_seeds_read_as_one_figure_or_a_range():
    """The Doom-Easy ACTRCE-DQN entry: its seeds trained 1,500,003 and 1,500,001 frames, one figure on the page;
    had seed 1 stopped at 500,002 (as it once did) the row would say 500k-1.5M."""
    stem = "actrce-dqn-gru-doom-easy-v0-update-every-16-60x108-frames"
    raw = (REPO / "leaderboard" / "submissions" / f"{stem}.json").read_bytes()
    data = json.loads(raw)
    env_id = "LangGoal/Doom-Easy-v0"
    assert curves.seed_frames(data, env_id) == {0: 1_500_003, 1: 1_500_001}
    cell = site._frames_cell(site.Entry(stem, data, hashlib.sha256(raw).hexdigest(), ()), env_id)
    assert ">1.5M</td>" in cell and "seed 0: 1,500,003; seed 1: 1,500,001" in cell and 'data-value="1500001"' in cell
    assert display.frames_span([900_001, 900_400]) == "900k" and display.frames_span([900_001, 1_000_002]) == "900k\u20131.0M"
    # seed 1 cut short: its curve ends at 500,002 and the entry claims the fewest frames
    cut = [dict(c, points=[p for p in c["points"] if p[0] <= 500_002]) if c["training_seed"] == 1 else c
           for c in data["learning_curves"][env_id]]
    apart = dict(data, metadata=dict(data["metadata"], training_frames=500_002), learning_curves={env_id: cut})
    assert curves.seed_frames(apart, env_id) == {0: 1_500_003, 1: 500_002}
    cell = site._frames_cell(site.Entry(stem, apart, "0" * 64, ()), env_id)
    assert ">500k\u20131.5M</td>" in cell and "seed 0: 1,500,003; seed 1: 500,002" in cell and 'data-value="500002"' in cell
    no_curves = dict(apart, learning_curves={})
    assert curves.seed_frames(no_curves, env_id) == {0: 500_002, 1: 500_002}  # without curves, the one number
    # curves that run past the claimed frames (the fewest of the seeds') show the claim as well: nothing hidden
    claims_less = dict(data, metadata=dict(data["metadata"], training_frames=5))
    assert ">5–1.5M</td>" in site._frames_cell(site.Entry(stem, claims_less, "0" * 64, ()), env_id)


def test_the_doom_oracle_is_not_described_as_kgws():
    assert "KGW" not in board.REFERENCE_AGENTS["oracle"]["description"]
    for stem in ("oracle-doom", "random-doom"):
        meta = json.loads((REPO / "leaderboard" / "submissions" / f"{stem}.json").read_text())["metadata"]
        assert "KGW" not in meta["description"], stem


def test_an_entrys_style_is_its_own():
    """Styles follow names, not ranks: a name keeps its style when others join, and up to 32 names stay apart."""
    names = [f"entry-{i}" for i in range(12)]
    first = plots.styles(names)
    assert len(set(first.values())) == 12 and all(s.linestyle == "-" for s in list(first.values())[:8])
    grown = plots.styles([*names, "newcomer", "another"])
    assert {n: grown[n] for n in names} == first
    assert plots.styles(names) == first  # the same on every build
    many = plots.styles([f"n{i}" for i in range(32)])
    assert len(set(many.values())) == 32
    lone = {n: plots.styles([n])[n].colour for n in names}
    assert len(set(lone.values())) > 1  # a name's own colour, not the first colour for the first row


def _text_px(fig) -> list[float]:
    """Heights in pixels of every piece of text a figure draws."""
    from matplotlib.text import Text

    return [t.get_fontsize() * plots.DPI / 72 for t in fig.findobj(Text) if t.get_text().strip() and t.get_visible()]


@pytest.mark.parametrize("train, test, entries", [(55, 15, 5), (3, 3, 13), (17, 4, 4)])
def test_heat_map_text_is_readable_and_fits_the_page(train, test, entries):
    """Doom's 70 instructions, KGW-Single's 13 entries, KGW-Compose's 21 instructions: text >= 11 px, width <= the page's."""
    import numpy as np

    columns = {"train": [f"Go to the smallest green object {i}" for i in range(train)],
               "test": [f"Go to the tall red pillar {i}" for i in range(test)]}
    names = [f"ACTRCE-DQN (gru, update every 16, 60x108 frames) {i}" for i in range(entries)]
    rng = np.random.default_rng(0)
    values = {s: rng.random((entries, len(columns[s.split("-")[0]]))) for s in ("train", "test", "train-syn", "test-syn")}
    fig = plots.heatmap("LangGoal/Doom-Easy-v0", names, columns, values)
    try:
        assert min(_text_px(fig)) >= 11
        assert fig.get_figwidth() * plots.DPI <= plots.PAGE_PX
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    assert "figure.heatmap img { max-width: none; }" in site.STYLE  # shown at full size, never shrunk


def test_a_rebuild_draws_only_the_pictures_whose_inputs_changed(tmp_path):
    root, cache = tmp_path / "lb", picture_cache.PictureCache(tmp_path / "cache")
    for name, agent in (("random", "random"), ("oracle", "oracle")):
        data = submission.build(dict(META, agent=name, privileged=agent == "oracle"),
                                {0: evaluate(agent, [ENV, "LangGoal/KGW-Compose-v0"], progress=False, protocol=PAGE)},
                                protocol=PAGE)
        submission.write(root / "submissions" / f"{name}.json", data, protocol=PAGE)
    site.build(root, PAGE, pictures=cache)
    pictures = {p.name: p.read_bytes() for p in (root / "assets").glob("*.png")}
    assert sorted(cache.drawn) == sorted(pictures) and cache.reused == []
    cache.drawn, cache.reused = [], []
    site.build(root, PAGE, pictures=cache)  # nothing changed: nothing drawn, the same files
    assert cache.drawn == [] and sorted(cache.reused) == sorted(pictures)
    assert {p.name: p.read_bytes() for p in (root / "assets").glob("*.png")} == pictures
    # an entry on KGW-Single only: its pictures are drawn again, KGW-Compose's are not
    runs = {s: evaluate("random", ENV, progress=False, protocol=PAGE, training_seed=s) for s in (0, 1)}
    data = submission.build(dict(META, agent="new (gru)", training_frames=1000, encoder="gru"), runs, protocol=PAGE,
                            learning_curves={ENV: {s: [(0, 0.0), (1000, 0.5)] for s in runs}})
    submission.write(root / "submissions" / "new-gru.json", data, protocol=PAGE)
    cache.drawn, cache.reused = [], []
    site.build(root, PAGE, pictures=cache)
    assert sorted(cache.drawn) == ["csr-kgw-single-v0.png", "efficiency-kgw-single-v0.png", "instructions-kgw-single-v0.png",
                                   "learning-kgw-single-v0.png"]
    assert "csr-kgw-compose-v0.png" in cache.reused and "favicon.png" in cache.reused
    # the drawing code is part of the key: another version of it draws again
    key = cache.key(plots.favicon, ())
    try:
        picture_cache.code_version.cache_clear()
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(picture_cache, "code_version", lambda module: "another version")
            assert cache.key(plots.favicon, ()) != key
    finally:
        picture_cache.code_version.cache_clear()
    assert cache.key(plots.favicon, ()) == key
    with pytest.MonkeyPatch.context() as mp:  # where the cache lives: the user's, or none when the variable is empty
        mp.setenv(picture_cache.CACHE_ENV, str(tmp_path / "elsewhere"))
        assert picture_cache.default_folder() == tmp_path / "elsewhere" / "pictures"
        mp.setenv(picture_cache.CACHE_ENV, "")
        assert picture_cache.default_folder() is None and picture_cache.PictureCache.default().folder is None
    with pytest.raises(TypeError, match="cannot hash a object"):
        picture_cache.digest(object())
    assert picture_cache.digest([1, "1"]) != picture_cache.digest(["1", 1]) and picture_cache.digest(1.0) != picture_cache.digest(1)
