"""What the ACTRCE paper reports, per env: the numbers the page shows beside ours, never run here.

The paper: Chan, Wu, Kiros, Fidler and Ba, "ACTRCE: Augmenting Experience via Teacher's Advice
For Multi-Goal Reinforcement Learning", arXiv:1902.04546 (2019). Its numbers are kept in one
place, ``langgoal_envs/data/paper_results.json`` (shipped with the package), read here by the
page (:mod:`.site`) and by the test that holds ``baselines/README.md``'s comparison to them.

Per env (our id): the paper's setting in words, and one :class:`Reported` row per agent it
reports there, with MT (our ``train`` split: training instructions) and ZSL (``test``: held-out
instructions) as a list of :class:`Point` each, a mean, a standard deviation over its 2 seeds
where a table gives one, and the frames where it names them. A row comes from a table (its
number as the paper numbers it, and its LaTeX label, e.g. table 1, ``vizdoom_results``) or from
the text (section and the quoted words, for the KGW rooms and Doom-Easy, for which the paper
gives only learning curves and words; a number read from the words is marked approximate when
the words say "around"). An env missing from the file is one the paper has no result for
(Doom-Medium, a mode it does not have).

:func:`load` reads and checks the file: every field, type and range, with an error naming the
bad one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

#: The data file, shipped with the package.
DATA = Path(__file__).resolve().parents[1] / "data" / "paper_results.json"
FORMAT = "langgoal-paper-results/1"
#: The paper's MT and ZSL, as our splits.
SPLITS = ("train", "test")
ENCODERS = ("gru", "inferlite", "onehot")


class PaperDataError(ValueError):
    """The paper's data file is malformed; the message names the field."""


@dataclass(frozen=True)
class Point:
    """One number the paper reports: ``mean`` (a success rate), ``sd`` over seeds, at ``frames`` (None: not given)."""

    mean: float
    sd: float | None
    frames: int | None
    approximate: bool = False


@dataclass(frozen=True)
class Reported:
    """One agent the paper reports on an env, with where: ``source`` (table or section) and its splits' points."""

    agent: str
    encoder: str
    advice_budget: float | None
    source: Mapping[str, Any]
    splits: Mapping[str, tuple[Point, ...]]

    def cited(self) -> str:
        """Where in the paper, in words: ``table 1 (vizdoom_results), Single (7 objects)`` or ``section 4.3.1``."""
        s = self.source
        if "table" in s:
            return f"table {s['table']} ({s['label']})" + (f", {s['column']}" if s.get("column") else "")
        return f"{'appendix' if s['section'][0].isalpha() else 'section'} {s['section']} ({s['title']})"


@dataclass(frozen=True)
class EnvReport:
    """The paper's results on one of our envs."""

    env_id: str
    setting: str
    results: tuple[Reported, ...]


@dataclass(frozen=True)
class Paper:
    """The paper's bibliographic facts, what its numbers are, and its results by env id."""

    title: str
    authors: tuple[str, ...]
    year: int
    arxiv: str
    url: str
    statistic: str
    envs: Mapping[str, EnvReport]

    def citation(self) -> str:
        """Authors (year), "title", arXiv id."""
        return f"{', '.join(self.authors)} ({self.year}), \u201c{self.title}\u201d, arXiv:{self.arxiv}"


def _need(obj: Any, where: str, keys: tuple[str, ...], optional: tuple[str, ...] = ()) -> Mapping[str, Any]:
    if not isinstance(obj, dict):
        raise PaperDataError(f"{where}: must be an object; got {type(obj).__name__}")
    missing = [k for k in keys if k not in obj]
    extra = sorted(set(obj) - set(keys) - set(optional))
    problems = ([f"missing {missing}"] if missing else []) + ([f"unknown {extra}"] if extra else [])
    if problems:
        raise PaperDataError(f"{where}: {'; '.join(problems)} (allowed: {list(keys) + list(optional)})")
    return obj


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise PaperDataError(f"{where}: must be a non-empty string; got {value!r}")
    return value


def _rate(value: Any, where: str, allow_none: bool = False) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not 0 <= value <= 1:
        raise PaperDataError(f"{where}: must be a number in 0..1{' or null' if allow_none else ''}; got {value!r}")
    return float(value)


def _point(obj: Any, where: str) -> Point:
    p = _need(obj, where, ("mean", "sd", "frames"), ("approximate",))
    frames = p["frames"]
    if frames is not None and (isinstance(frames, bool) or not isinstance(frames, int) or frames <= 0):
        raise PaperDataError(f"{where}.frames: must be a positive int or null; got {frames!r}")
    approximate = p.get("approximate", False)
    if not isinstance(approximate, bool):
        raise PaperDataError(f"{where}.approximate: must be true or false; got {approximate!r}")
    return Point(_rate(p["mean"], f"{where}.mean"), _rate(p["sd"], f"{where}.sd", allow_none=True), frames, approximate)


def _source(obj: Any, where: str) -> Mapping[str, Any]:
    if isinstance(obj, dict) and "table" in obj:
        s = _need(obj, where, ("table", "label", "row"), ("column",))
        if isinstance(s["table"], bool) or not isinstance(s["table"], int) or s["table"] < 1:
            raise PaperDataError(f"{where}.table: must be the table's number (an int >= 1); got {s['table']!r}")
        for k in ("label", "row", *(("column",) if "column" in s else ())):
            _text(s[k], f"{where}.{k}")
        return dict(s)
    s = _need(obj, where, ("section", "title", "quote"))
    for k in ("section", "title", "quote"):
        _text(s[k], f"{where}.{k}")
    return dict(s)


def _reported(obj: Any, where: str) -> Reported:
    r = _need(obj, where, ("agent", "encoder", "advice_budget", "source", *SPLITS))
    if r["encoder"] not in ENCODERS:
        raise PaperDataError(f"{where}.encoder: {r['encoder']!r}; allowed: {', '.join(ENCODERS)}")
    splits = {}
    for split in SPLITS:
        if not isinstance(r[split], list):
            raise PaperDataError(f"{where}.{split}: must be a list of points; got {type(r[split]).__name__}")
        splits[split] = tuple(_point(p, f"{where}.{split}[{i}]") for i, p in enumerate(r[split]))
    source = _source(r["source"], f"{where}.source")
    if "table" in source and not any(splits.values()):
        raise PaperDataError(f"{where}: a row from a table must give at least one number")
    return Reported(_text(r["agent"], f"{where}.agent"), r["encoder"],
                    _rate(r["advice_budget"], f"{where}.advice_budget", allow_none=True), source, splits)


def parse(data: Any) -> Paper:
    """The :class:`Paper` a decoded data file describes.

    Raises:
        PaperDataError: a field is missing, unknown, of the wrong type or out of range (named in the message),
            or an env id is not a registered LangGoal env.
    """
    from langgoal_envs.evaluation.protocol import suite

    top = _need(data, "<root>", ("format", "paper", "statistic", "envs"))
    if top["format"] != FORMAT:
        raise PaperDataError(f"format: {top['format']!r}; expected {FORMAT!r}")
    paper = _need(top["paper"], "paper", ("title", "authors", "year", "arxiv", "url"))
    authors = paper["authors"]
    if not isinstance(authors, list) or not authors:
        raise PaperDataError(f"paper.authors: must be a non-empty list of names; got {authors!r}")
    if isinstance(paper["year"], bool) or not isinstance(paper["year"], int):
        raise PaperDataError(f"paper.year: must be an int; got {paper['year']!r}")
    if not isinstance(top["envs"], dict):
        raise PaperDataError("envs: must be an object of env ids")
    known = suite("all")
    envs = {}
    for env_id, block in top["envs"].items():
        if env_id not in known:
            raise PaperDataError(f"envs[{env_id!r}]: not a LangGoal env; known: {', '.join(known)}")
        b = _need(block, f"envs[{env_id!r}]", ("setting", "results"))
        if not isinstance(b["results"], list) or not b["results"]:
            raise PaperDataError(f"envs[{env_id!r}].results: must be a non-empty list")
        envs[env_id] = EnvReport(env_id, _text(b["setting"], f"envs[{env_id!r}].setting"),
                                 tuple(_reported(r, f"envs[{env_id!r}].results[{i}]") for i, r in enumerate(b["results"])))
    return Paper(_text(paper["title"], "paper.title"), tuple(_text(a, f"paper.authors[{i}]") for i, a in enumerate(authors)),
                 paper["year"], _text(paper["arxiv"], "paper.arxiv"), _text(paper["url"], "paper.url"),
                 _text(top["statistic"], "statistic"), envs)


@cache
def load(path: Path = DATA) -> Paper:
    """The paper's results from its data file (:data:`DATA`), checked by :func:`parse`."""
    return parse(json.loads(Path(path).read_text(encoding="utf-8")))
