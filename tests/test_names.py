"""Agent names: UTS #39 skeletons from Unicode's shipped data, look-alikes refused through the real `submit`
against the shipped board's names (as the page shows them, shortened), and the suite view's gathering."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import unicodedata
from pathlib import Path

import pytest

from langgoal_envs.evaluation import Protocol, evaluate, names, submission
from langgoal_envs.leaderboard import board, display, site

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "leaderboard" / "submissions"
DATA = REPO / "langgoal_envs" / "data" / "unicode"
META = {"authors": ["Someone else"], "training_frames": 0, "advice_budget": None, "encoder": "none", "privileged": False}
SINGLE, LAVA, COMPOSE = "LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0", "LangGoal/KGW-Compose-v0"


# ------------------------------------------------------------------ the data and the skeleton
def test_shipped_confusables_is_unicodes_file():
    raw = (DATA / "confusables.txt").read_bytes()
    assert hashlib.sha256(raw).hexdigest() == names.CONFUSABLES_SHA256
    assert f"# Version: {names.CONFUSABLES_VERSION}\n".encode() in raw[:400]
    table = names.confusables()
    assert len(table) == int(raw.rstrip().rsplit(b"# total: ", 1)[1]) == 6565  # every mapping line read
    licence = (DATA / "LICENSE").read_text(encoding="utf-8")
    assert "UNICODE LICENSE V3" in licence and names.CONFUSABLES_SHA256 in licence
    # installed with the package: pyproject's package data names both files
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    patterns = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["langgoal_envs"]
    shipped = {str(p.relative_to(REPO / "langgoal_envs")) for pat in patterns for p in (REPO / "langgoal_envs").glob(pat)}
    assert {"data/unicode/confusables.txt", "data/unicode/LICENSE"} <= shipped


def test_shipped_scripts_is_unicodes_file():
    raw = (DATA / "Scripts.txt").read_bytes()
    assert hashlib.sha256(raw).hexdigest() == names.SCRIPTS_SHA256
    assert raw.startswith(f"# Scripts-{names.SCRIPTS_VERSION}.txt".encode())
    assert names.SCRIPTS_SHA256 in (DATA / "LICENSE").read_text(encoding="utf-8")
    assert [names.script(c) for c in "aЖΩ中あア한ㄅ1-\u0301\U000e0000"] == [
        "Latin", "Cyrillic", "Greek", "Han", "Hiragana", "Katakana", "Hangul", "Bopomofo", "Common", "Common",
        "Inherited", "Unknown"]
    tomllib = pytest.importorskip("tomllib")
    patterns = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["langgoal_envs"]
    assert "data/unicode/Scripts.txt" in patterns


@pytest.mark.parametrize("name, word", [
    ("\u0410CTRCE-PPO", "\u0410CTRCE"),  # Cyrillic A, ahead of a real ACTRCE-PPO: no entry to be confusable with yet
    ("PP\u039f (gru)", "PP\u039f"),  # Greek Omicron
    ("DQ\ua4e0", "DQ\ua4e0"),  # Lisu
    ("\u0391lpha\u0434", "\u0391lpha\u0434"),  # three scripts
])
def test_a_word_mixing_scripts_is_refused_whatever_the_board_holds(name, word):
    assert unicodedata.normalize("NFKC", name) == name and names.text_problem(name) is None
    problem = names.name_problem(name)
    assert problem is not None and problem.startswith("mixes the scripts") and repr(word) in problem


@pytest.mark.parametrize("name, reads", [("\u0410\u0421\u0415 DQN", "ace"), ("DQN (\u0440\u0440\u043e)", "ppo"),
                                         ("\u0391\u0399 agent", "al")])
def test_a_whole_word_of_another_script_that_reads_as_latin_beside_latin_words_is_refused(name, reads):
    problem = names.name_problem(name)
    assert problem is not None and f"reads as the Latin {reads!r}" in problem


@pytest.mark.parametrize("name", ["\u0410\u0433\u0435\u043d\u0442 \u0421\u043c\u0438\u0442",  # Russian
                                  "\u0394\u03ad\u03bb\u03c4\u03b1 DQN",  # a Greek word that reads as none
                                  "DQN \u30a8\u30fc\u30b8\u30a7\u30f3\u30c8 \u5f37\u5316",  # Japanese
                                  "DQN\u4e2d\u6587", "DQN \ud55c\uad6d\uc5b4", "Caf\u00e9-DQN", "T\u029c\u1d07 DQN",
                                  "ACTRCE-DQN (gru, KGW-Single-v0)"])
def test_names_in_one_script_per_word_pass_the_script_rule(name):
    assert names.name_problem(name) is None


def test_every_shipped_entry_name_passes_the_name_rules():
    for path in sorted(SHIPPED.glob("*.json")):
        agent = json.loads(path.read_text(encoding="utf-8"))["metadata"]["agent"]
        assert names.name_problem(agent) is None, (path.name, agent)


def test_skeleton_is_uts39():
    """NFD, each character to its prototype from confusables.txt, NFD: case and marks are kept, as UTS #39 says."""
    assert names.skeleton("\ua4d3Q\ua4e0") == "DQN"  # Lisu DA, NA
    assert names.skeleton("\u13aaCTRCE") == "ACTRCE"  # Cherokee A
    assert names.skeleton("rand\u2c9fm") == "randorn"  # Coptic o; m -> rn is the data's own
    assert names.skeleton("GA-A\u01b7C") == "GA-A3C" and names.skeleton("orac\u01c0e") == "oracle"
    assert names.skeleton("\u00f8") == "o\u0338" and names.skeleton("\u0111") == "d\u0335"  # overlays, not letters
    assert names.skeleton("\u0271") == "rn\u0326"
    assert names.skeleton("\u00e9") == "e\u0301"  # NFD first: the accent stays a mark
    assert names.skeleton("A") != names.skeleton("a") and names.skeleton("0") == "O" and names.skeleton("I") == "l"
    assert names.skeleton("\u0280") == "\u0280"  # small capital R: not in the data (the key folds it)


def test_lookalike_key_goes_beyond_uts39_where_the_docstring_says():
    for look, plain in (("\u1d0f\u0280\u1d00\u1d04\u029f\u1d07", "oracle"),  # small capitals
                        ("rand\u00f8m", "random"), ("ran\u0111om", "random"), ("rando\u0271", "random"),  # stroke, hook
                        ("0RACLE", "oracle"), ("r\u00e4ndom", "random"), ("vvalker", "walker")):
        assert names.lookalike_key(look) == names.lookalike_key(plain), (ascii(look), names.lookalike_key(look))


DISTINCT = [("random", "random walk"), ("oracle", "oracle (doom)"), ("DQN (gru, KGW-Single-v0)", "DQN (lstm, KGW-Single-v0)"),
            ("ACTRCE-DQN (gru, KGW-Single-v0)", "ACTRCE-minus DQN (gru, KGW-Single-v0)"), ("advice 0.1", "advice 0.01"),
            ("oracle", "\u043e\u0440\u0430\u043a\u0443\u043b"), ("\u5f3a\u5316\u5b66\u4e60\u4ee3\u7406", "\u6df1\u5ea6\u5f3a\u5316\u5b66\u4e60\u4ee3\u7406"),
            ("GA-A3C", "GA-A2C"), ("DQN", "DON"), ("Pessimistic-DQN", "Optimistic-DQN")]


@pytest.mark.parametrize("a, b", DISTINCT, ids=[ascii(f"{a}|{b}") for a, b in DISTINCT])
def test_names_that_read_differently_are_not_confusable(a, b):
    assert not names.confusable(a, b) and display.clash(a, [SINGLE], b, [SINGLE]) is None


def test_shipped_names_never_clash_where_the_page_shows_them_together():
    """Every pair of committed entries, compared as `submit` compares them (both orders): no false positive."""
    entries = [json.loads(p.read_text(encoding="utf-8")) for p in sorted(SHIPPED.glob("*.json"))]
    assert len(entries) >= 20
    for a in entries:
        for b in entries:
            if a is not b:
                where = display.clash(a["metadata"]["agent"], a["results"], b["metadata"]["agent"], b["results"])
                assert where is None, (a["metadata"]["agent"], b["metadata"]["agent"], where)


def test_shown_names_are_the_pages_shortening():
    shown = display.shown_names("DQN (gru, KGW-Single-v0, kgw)", [SINGLE])
    assert shown == {"submissions": ("DQN (gru, KGW-Single-v0, kgw)",), SINGLE: ("DQN (gru)",),
                     "suite:kgw": ("DQN (gru)", "DQN (gru, KGW-Single-v0, kgw)")}
    # a suite view drops every registered env of its family, on the board or not
    assert display.suite_name("X (gru, KGW-Single-6Lava-v0)", "kgw") == "X (gru)"
    assert display.section_name("X (gru, KGW-Single-6Lava-v0)", SINGLE) == "X (gru, KGW-Single-6Lava-v0)"
    # one agent of the suite view by design; but a name that reads as that agent's row by itself clashes there
    assert display.clash("X (gru, KGW-Single-v0)", [SINGLE], "X (gru, KGW-Compose-v0)", [COMPOSE]) is None
    assert display.clash("X (gru)", [COMPOSE], "X (gru, KGW-Single-v0)", [SINGLE]) == \
        "in the kgw suite view they read 'X (gru)' and 'X (gru)'"
    assert display.clash("X (gru, KGW-Single-v0, seed 2)", [SINGLE], "X (gru, KGW-Single-v0)", [SINGLE]) is None


# ------------------------------------------------------------------ the real submit, against the shipped names
def _from_shipped(name: str, source: str, seed: int = 7) -> dict:
    """A valid protocol-v1 submission named ``name`` on ``source``'s envs: that committed entry's first run, relabelled
    as training seed ``seed`` (so no stored entry holds exactly these outcomes)."""
    data = json.loads((SHIPPED / f"{source}.json").read_text(encoding="utf-8"))
    runs = {seed: {env: {split: block["runs"][0]["episodes"] for split, block in res["splits"].items()}
                   for env, res in data["results"].items()}}
    return submission.build(dict(META, agent=name), runs)


def _write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / f"{hashlib.sha256(data['metadata']['agent'].encode()).hexdigest()[:12]}.json"
    path.write_text(json.dumps(data, ensure_ascii=False), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def shipped_board(tmp_path_factory):
    """A copy of the committed board's submissions."""
    root = tmp_path_factory.mktemp("shipped") / "lb"
    shutil.copytree(SHIPPED, root / "submissions")
    return root


#: The issue's look-alikes: (impostor, the committed entry whose outcomes it carries, the start of the name of the
#: first stored entry, in file order, that it reads as somewhere on the page).
IMPOSTORS = [
    ("\ua4d3Q\ua4e0 (gru, KGW-Single-v0)", "dqn-gru-kgw-single-v0", "DQN (gru, KGW-"),  # Lisu
    ("\u13aaCTRCE-DQN (gru)", "actrce-dqn-gru-kgw-single-v0", "ACTRCE-DQN (gru, KGW-"),  # Cherokee, shortened
    ("rand\u2c9fm", "random", "random"),  # Coptic o
    ("\ua4f3racle", "random", "oracle"),  # Lisu O
    ("\u1d0f\u0280\u1d00\u1d04\u029f\u1d07", "random", "oracle"),  # small capitals
    ("GA-A\u01b7C (gru, KGW-Single-v0)", "ga-a3c-gru-kgw-single-v0", "GA-A3C (gru, KGW-Single-v0)"),  # ezh for 3
    ("orac\u01c0e", "random", "oracle"),  # dental click for l
    ("rand\u00f8m", "random", "random"),  # near look-alikes: stroke, stroke, hook
    ("ran\u0111om", "random", "random"),
    ("rando\u0271", "random", "random"),
    # the same once the page shortens them: three rows reading "DQN (gru)" in KGW-Single-v0's section
    ("DQN (gru)", "dqn-gru-kgw-single-v0", "DQN (gru, KGW-"),
    ("DQN (gru, KGW-Single-v0, kgw)", "dqn-gru-kgw-single-v0", "DQN (gru, KGW-Single-v0)"),
    # on 6Lava alone it reads "DQN (gru)" in the KGW suite view, as the committed DQN agent does
    ("DQN (gru)", "actrce-dqn-gru-kgw-single-6lava-v0", "DQN (gru, KGW-"),
]


@pytest.mark.parametrize("impostor, source, reads_as", IMPOSTORS, ids=[ascii(n) + f"-{s}" for n, s, _ in IMPOSTORS])
def test_lookalikes_of_shipped_names_are_refused_by_submit(shipped_board, tmp_path, impostor, source, reads_as):
    assert unicodedata.normalize("NFKC", impostor) == impostor  # so the name rules pass it: only confusability refuses
    before = sorted(p.name for p in (shipped_board / "submissions").iterdir())
    # a word mixing scripts is refused by the name rules (submission.build would refuse to write it), before any
    # entry is compared: written by hand here, as a hostile file would be
    mixed = names.script_problem(impostor) is not None
    data = _from_shipped("placeholder" if mixed else impostor, source)
    data["metadata"]["agent"] = impostor
    path = _write(tmp_path, data)
    why = "mixes the scripts" if mixed else f"is confusable with the entry '{re.escape(reads_as)}"
    with pytest.raises(submission.SubmissionError if mixed else board.BoardError, match=why):
        board.submit(path, shipped_board)
    assert sorted(p.name for p in (shipped_board / "submissions").iterdir()) == before


def test_names_that_read_differently_are_accepted_beside_the_shipped_ones(tmp_path):
    root = tmp_path / "lb"
    shutil.copytree(SHIPPED, root / "submissions")
    fresh = [("DQN (gru, KGW-Single-6Lava-v0)", "actrce-dqn-gru-kgw-single-6lava-v0"),  # joins the DQN suite agent
             ("ACTRCE-DQN (gru, KGW-Single-v0, advice 0.5)", "actrce-dqn-gru-kgw-single-v0"),
             ("random walk", "random"), ("\u043e\u0440\u0430\u043a\u0443\u043b", "random"),  # Russian "oracle"
             ("S\u00f8ren's agent", "random"), ("GA-A3C (gru, KGW-Compose-v0)", "dqn-gru-kgw-compose-v0")]
    for seed, (name, source) in enumerate(fresh, start=11):
        stored = board.submit(_write(tmp_path, _from_shipped(name, source, seed)), root)
        assert json.loads(stored.read_text(encoding="utf-8"))["metadata"]["agent"] == name


# ------------------------------------------------------------------ the suite view keeps verified rows verified
SMALL = Protocol(episodes_per_split={"kgw": 6, "doom": 6})


def test_a_strangers_unverified_entry_stands_apart_from_a_verified_agent(tmp_path, monkeypatch):
    from langgoal_envs.leaderboard import records

    # the board's key, as a maintainer's CI holds it: without one a record counts for nothing (records.py)
    monkeypatch.setenv(records.KEY_ENV, "the verifier's key, held outside the repository")
    monkeypatch.delenv(records.KEY_FILE_ENV, raising=False)
    root = tmp_path / "lb"
    paths = {}
    for name, env in (("GA-A3C (gru, KGW-Single-v0)", SINGLE), ("GA-A3C (gru, KGW-Compose-v0)", COMPOSE)):
        data = submission.build(dict(META, agent=name), {0: evaluate("random", [env], progress=False, protocol=SMALL)},
                                protocol=SMALL)
        paths[name] = board.submit(_write(tmp_path, data), root, SMALL)  # not confusable: an agent of two envs
    assert board.verify(paths["GA-A3C (gru, KGW-Single-v0)"], "random", root, protocol=SMALL, progress=False)[0] == []

    page = site.build(root, SMALL).read_text(encoding="utf-8")
    table = page.split('id="suite-kgw-summary"', 1)[1].split("</table>", 1)[0]
    verified, unverified = table.split('<tbody class="group-unverified">', 1)
    row = verified.split('data-agent="GA-A3C (gru)"', 1)[1].split("</tr>", 1)[0]
    assert 'class="verified"' in row and ">1 of 2<" in row and f'data-env="{COMPOSE}" data-split="train"' in row
    assert f'title="no entry of this agent on {COMPOSE}">missing' in row  # the stranger's numbers are not in it
    assert 'data-agent="GA-A3C (gru, KGW-Compose-v0)"' in unverified  # apart, under its full name
    assert "GA-A3C" not in unverified.replace("GA-A3C (gru, KGW-Compose-v0)", "")
