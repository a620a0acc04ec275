"""The ACTRCE paper's reported numbers (langgoal_envs/data/paper_results.json): their shape, the paper, the README.

The paper is Chan et al. 2019, "ACTRCE: Augmenting Experience via Teacher's Advice For Multi-Goal
Reinforcement Learning", arXiv:1902.04546. Its LaTeX source is not in the repository: set
``LANGGOAL_PAPER_TEX`` to a copy of it (arXiv's "TeX source") and the test below reads every
number of the data file from the paper's own tables, every quote from its text, every table
number and section number from its order; without it that test is skipped, and the others
hold the file's shape and the README's use of it.
"""

from __future__ import annotations

import copy
import json
import os
import re
from pathlib import Path

import pytest

from langgoal_envs.leaderboard import paper
from langgoal_envs.evaluation.protocol import suite

REPO = Path(__file__).resolve().parents[1]
TEX_ENV = "LANGGOAL_PAPER_TEX"


def test_the_data_file_has_its_shape():
    data = paper.load()
    assert data.arxiv == "1902.04546" and data.title.startswith("ACTRCE: Augmenting Experience via Teacher")
    assert set(data.envs) <= set(suite("all")) and "LangGoal/Doom-Medium-v0" not in data.envs  # a mode it does not have
    assert set(data.envs) == set(suite("all")) - {"LangGoal/Doom-Medium-v0"}
    for report in data.envs.values():
        for row in report.results:
            assert set(row.splits) == set(paper.SPLITS)
            if "table" in row.source:
                assert row.source["table"] in (1, 3, 5) and any(row.splits.values())
            else:  # words: a number read from them is in them
                for point in (p for pts in row.splits.values() for p in pts):
                    assert f"{point.mean * 100:.0f}%" in row.source["quote"]
    hard = {r.agent: r for r in data.envs["LangGoal/Doom-Hard-v0"].results}["ACTRCE (GRU)"]
    assert [(p.mean, p.sd, p.frames) for p in hard.splits["train"]] == [(0.69, 0.04, 8_000_000), (0.83, 0.02, 16_000_000)]
    assert hard.cited() == "table 3 (vizdoom_results_5obj_single)"


@pytest.mark.parametrize("change, message", [
    (lambda d: d["envs"]["LangGoal/Doom-Hard-v0"]["results"][0]["train"][0].update(mean=1.5),
     r"envs\['LangGoal/Doom-Hard-v0'\]\.results\[0\]\.train\[0\]\.mean: must be a number in 0\.\.1; got 1\.5"),
    (lambda d: d["envs"].update({"LangGoal/Doom-Nowhere-v0": d["envs"]["LangGoal/Doom-Hard-v0"]}),
     r"envs\['LangGoal/Doom-Nowhere-v0'\]: not a LangGoal env; known: LangGoal/KGW-Single-v0"),
    (lambda d: d["envs"]["LangGoal/Doom-Hard7-v0"]["results"][0].update(encoder="bert"),
     r"results\[0\]\.encoder: 'bert'; allowed: gru, inferlite, onehot"),
    (lambda d: d["envs"]["LangGoal/Doom-Hard7-v0"]["results"][0]["train"][0].update(seeds=2),
     r"train\[0\]: unknown \['seeds'\] \(allowed: \['mean', 'sd', 'frames', 'approximate'\]\)"),
    (lambda d: d["envs"]["LangGoal/Doom-Hard7-v0"]["results"][0].update(train=[], test=[]),
     r"results\[0\]: a row from a table must give at least one number"),
    (lambda d: d["envs"]["LangGoal/KGW-Single-v0"]["results"][0]["source"].pop("quote"),
     r"results\[0\]\.source: missing \['quote'\]"),
])
def test_a_malformed_data_file_is_refused_naming_the_field(change, message):
    data = json.loads(paper.DATA.read_text(encoding="utf-8"))
    paper.parse(copy.deepcopy(data))  # the shipped file parses
    change(data)
    with pytest.raises(paper.PaperDataError, match=message):
        paper.parse(data)


def test_the_readme_compares_with_the_data_files_numbers():
    """baselines/README.md's comparison quotes the paper's numbers from the data file, and cites the paper by name."""
    readme = (REPO / "baselines" / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Reproduction next to the paper", 1)[1].split("\n## ", 1)[0]
    assert "arXiv:1902.04546" in section and "langgoal_envs/data/paper_results.json" in section
    assert ".tex" not in readme  # the paper by title, arXiv id and table, not by a file of ours
    known = {(p.mean, p.sd) for r in paper.load().envs.values() for row in r.results for pts in row.splits.values() for p in pts}
    quoted = [(float(m), float(s)) for m, s in re.findall(r"(\d\.\d+) ± (\d\.\d+)", section)]
    assert len(quoted) >= 14
    assert [q for q in quoted if q not in known] == []


# ---------------------------------------------------------------- the paper itself, where its source is given
def _plain(tex: str) -> str:
    """The text as read: the method's macro spelled out, math marks and escapes dropped, spaces collapsed."""
    text = tex.replace("\\ourmethod{}", "ACTRCE").replace("$^-$", "\u207b").replace("$^{-}$", "\u207b")
    text = text.replace("\\%", "%").replace("$", "")
    return re.sub(r"\s+", " ", text)


def _cell(cell: str) -> tuple[float, float | None] | None:
    """A table cell's number: ``(mean, sd)``, ``(value, None)``, or None for '-'."""
    c = re.sub(r"\\(?:bf|textbf)\b", "", cell).replace("$", "").replace("{", "").replace("}", "").strip()
    if c in ("-", ""):
        return None
    mean, _, sd = (part.strip() for part in c.partition("\\pm"))
    return float(mean), float(sd) if sd else None


def _table(tex: str, label: str) -> tuple[dict[str, list[str]], list[str]]:
    """``{row name: cells}`` of the table labelled ``label``, and its lines (for its headings)."""
    start = tex.index(f"\\label{{tab:{label}}}")
    body = tex[tex.rindex("\\begin{table", 0, start):tex.index("\\end{table", start)]
    rows = {}
    for line in body.split("\\\\"):
        cells = [c.strip() for c in line.split("&")]
        if len(cells) < 3:
            continue
        cells[0] = re.sub(r"\\(?:midrule|hline|toprule)", "", cells[0]).strip()
        if not cells[0] or re.fullmatch(r"\\multirow\{\d\}\{\*\}", cells[0]):  # a group's first column
            cells = cells[1:]
        name = re.sub(r"\s+", " ", cells[0].replace("\\ourmethod{}", "ACTRCE").replace("{[}1{]}", "[1]")).strip()
        rows[name] = cells[1:]
    return rows, body.splitlines()


def _frames(text: str) -> int | None:
    text = text.strip()
    return None if text == "N/A" else int(float(text.rstrip("M")) * 1_000_000)


def _numbers(tex: str, source: dict) -> dict[str, list[tuple[float, float | None, int | None]]]:
    """The row's MT and ZSL points as the table gives them, by the table's layout."""
    rows, lines = _table(tex, source["label"])
    cells = [_cell(c) for c in rows[source["row"]]]
    if source["label"] == "vizdoom_results":  # Single (7 objects): MT, ZSL; Composition (5 objects): MT, ZSL
        offset = {"Single (7 objects)": 0, "Composition (5 objects)": 2}[source["column"]]
        return {"train": [(*cells[offset], None)] if cells[offset] else [],
                "test": [(*cells[offset + 1], None)] if cells[offset + 1] else []}
    if source["label"] == "vizdoom_anneal":  # MT, ZSL
        return {s: [(*cells[i], None)] if cells[i] else [] for i, s in enumerate(("train", "test"))}
    if source["label"] == "vizdoom_results_5obj_single":  # MT at four frame counts, ZSL at three
        heading = next(line for line in lines if "of frames" in line)
        frames = [_frames(c) for c in heading.split("\\\\")[0].split("&")[1:]]
        widths = [int(n) for n in re.findall(r"\\multicolumn\{(\d)\}", next(line for line in lines if "textbf{MT}" in line))]
        assert widths == [4, 3] and len(frames) == len(cells) == 7
        return {"train": [(*c, f) for c, f in zip(cells[:4], frames[:4]) if c],
                "test": [(*c, f) for c, f in zip(cells[4:], frames[4:]) if c]}
    raise AssertionError(f"no layout for table {source['label']}")


def _section_numbers(tex: str) -> dict[str, str]:
    """Each (sub)(sub)section's title -> its number as LaTeX numbers it (appendix sections lettered)."""
    numbers, counters, lettered = {}, [0, 0, 0], False
    body = tex[tex.index("\\begin{document}"):]  # the preamble's \titlespacing\section is no section
    for m in re.finditer(r"\\appendix|\\(section|subsection|subsubsection)(\*?)\{(.*)\}", body):
        if m.group(0) == "\\appendix":
            lettered, counters = True, [0, 0, 0]
            continue
        if m.group(2):
            continue
        depth = ("section", "subsection", "subsubsection").index(m.group(1))
        counters[depth] += 1
        counters[depth + 1:] = [0] * (2 - depth)
        head = chr(ord("A") + counters[0] - 1) if lettered else str(counters[0])
        numbers[_plain(m.group(3)).strip()] = ".".join([head, *map(str, counters[1:depth + 1])])
    return numbers


def test_the_numbers_are_the_papers():
    path = os.environ.get(TEX_ENV)
    if not path or not Path(path).is_file():
        pytest.skip(f"set {TEX_ENV} to the paper's LaTeX source (arXiv:1902.04546) to check the numbers against it")
    tex = Path(path).read_text(encoding="utf-8")
    tables = re.findall(r"\\begin\{table\*?\}.*?\\label\{tab:([^}]*)\}", tex, flags=re.S)
    sections = _section_numbers(tex)
    plain = _plain(tex)
    checked = 0
    for report in paper.load().envs.values():
        for row in report.results:
            got = {s: [(p.mean, p.sd, p.frames) for p in row.splits[s]] for s in paper.SPLITS}
            if "table" in row.source:
                assert tables.index(row.source["label"]) + 1 == row.source["table"], row.source
                assert got == _numbers(tex, row.source), (report.env_id, row.agent)
                checked += sum(map(len, got.values()))
            else:
                assert row.source["quote"] in plain, row.source["quote"]
                assert sections[row.source["title"]] == row.source["section"], row.source
    assert checked == 42
