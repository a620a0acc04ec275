"""Leaderboard submissions: the file format, building one, and the validator.

A submission is one JSON file (schema: ``leaderboard/submission.schema.json``,
generated from :data:`SCHEMA`)::

    {
      "format": "langgoal-submission",
      "metadata": {"agent": ..., "authors": [...], "code_commit": ..., "training_frames": ...,
                   "advice_budget": ..., "encoder": ..., "training_seeds": [...],
                   "package_versions": {...}, "protocol_version": 1, "date": "YYYY-MM-DD",
                   "privileged": false, "description": "...", "url": "https://...",
                   "agent_specs": ["my_pkg.agents:make"], "episode_secret": "64 hex digits"},
      "results": {ENV_ID: {"max_steps": T, "splits": {SPLIT: {
          "runs": [{"training_seed": s, "summary": {...}, "episodes": [
              {"seed": ..., "instruction": ..., "success": ..., "length": ..., "return": ...}, ...]}],
          "aggregate": {...}}}}},
      "learning_curves": {ENV_ID: [{"training_seed": s, "points": [[frames, success_rate], ...]}]},
      "goal_embeddings": {ENV_ID: [{"training_seed": s, "dim": d, "instructions": n,
                                    "attributes": {"object": {"ratio": r, "p_value": p}, ...},
                                    "synonym_recall_at_1": ..., "synonym_recall_at_5": ..., "synonym_p_value": ...,
                                    "zero_shot_spearman": ..., "zero_shot_p_value": ...}]}
    }

``learning_curves``, ``goal_embeddings`` (``langgoal-analyze embeddings
--attach``; null numbers: not applicable) and ``metadata.agent_specs`` (the specs
``langgoal leaderboard verify`` may run for it) are optional.

Submissions are untrusted. :func:`load` reads only a regular file (a FIFO is
refused, not waited on), bounds its size, refuses duplicate JSON keys and
non-finite numbers; :func:`write` writes whole or not at all (:mod:`.files`); :func:`validate` checks every
field's type and bounds, that every env carries all four splits and every
training seed, that each run's episode list is the protocol's (same seeds,
same instructions, same order), that outcomes are possible (length 1..T),
and recomputes every summary and aggregate from the raw episodes. Every
rejection is a :class:`SubmissionError` whose message starts with the
field's path, e.g. ``results["LangGoal/KGW-Single-v0"].splits["test"].runs[0].episodes[3].seed``.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import math
import re
import reprlib
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from langgoal_envs.evaluation import files, metrics, names
from langgoal_envs import family
from langgoal_envs.evaluation.protocol import PROTOCOL, Protocol, check_secret, env_facts
from langgoal_envs.language.base import SPLIT_NAMES

FORMAT = "langgoal-submission"
#: Largest accepted file (bytes): 10 training seeds of every env fit with room to spare.
MAX_BYTES = 32 * 1024 * 1024
MAX_SEEDS = 100
#: Largest training seed (every common RNG, e.g. numpy's legacy ``seed``, takes 0..2**32 - 1).
MAX_TRAINING_SEED = 2**32 - 1
MAX_CURVE_POINTS = 10_000
EPISODE_KEYS = ("seed", "instruction", "success", "length", "return")
SUMMARY_KEYS = ("episodes", "successes", "success_rate", "success_ci", "mean_length", "csr_area")
AGGREGATE_KEYS = ("runs", "success_iqm", "success_iqm_ci", "csr_area_iqm", "csr_area_iqm_ci", "mean_length")
_COMMIT = re.compile(r"^([0-9a-f]{7,40}|unknown)$")

#: metadata field -> (required, description). The validator's rules follow each line.
METADATA_FIELDS: dict[str, tuple[bool, str]] = {
    "agent": (True, "name shown on the page, 1-64 characters in Unicode NFKC form, visible characters only, "
                    "not confusable with another entry's name"),
    "description": (False, "free text, at most 500 characters, one line, no bidirectional controls"),
    "authors": (True, "list of 1-20 names, each 1-100 characters"),
    "url": (False, "http(s) link to a paper or code, at most 300 characters"),
    "code_commit": (True, "git commit (7-40 lowercase hex digits) or 'unknown'"),
    "training_frames": (True, "env frames used for training (int >= 0)"),
    "advice_budget": (True, "fraction of training frames with teacher advice, 0..1, or null for none"),
    "encoder": (True, "goal encoder (e.g. gru, onehot, sentence), 1-64 characters"),
    "training_seeds": (True, "distinct int training seeds in 0..2**32 - 1, one run each (1-100)"),
    "package_versions": (True, "distribution -> version (at most 50 entries)"),
    "protocol_version": (True, "evaluation protocol version (an int)"),
    "date": (True, "evaluation date, YYYY-MM-DD"),
    "privileged": (True, "true if the agent was run privileged: in the evaluator's process, handed the env (oracles)"),
    "agent_specs": (False, "the agent specs (registered names or module:factory, 1-4) that reproduce these outcomes; "
                           "verify runs only these, reproduce only the registered names among them"),
    "episode_secret": (False, "the run's episode secret (64 lowercase hex digits), stored after the run: the episodes "
                              "were played in an order and with agent seeds derived from it (protocol.Draw), and verify "
                              "replays them so; absent (entries made before it): the public order and agent seeds"),
}
#: An agent spec: a registered name, or ``module:attribute`` of Python identifiers.
AGENT_SPEC = re.compile(r"^(?:[a-z0-9][a-z0-9._-]{0,63}|[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*"
                        r":[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)$")
MAX_AGENT_SPECS = 4


class SubmissionError(ValueError):
    """A rejected submission; ``field`` is the path of the offending field."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


# ---------------------------------------------------------------------- reading
def read_file(path: str | Path) -> bytes:
    """The bytes of a submission file: a regular file (a FIFO or device is refused at once) of at most :data:`MAX_BYTES`."""
    try:
        return files.read_regular(path, MAX_BYTES)
    except files.NotAFileError as err:
        raise SubmissionError("<file>", str(err)) from None


def load(path: str | Path) -> dict[str, Any]:
    """Read a submission file (bounded, strict JSON); not yet validated. Errors name the file."""
    try:
        return loads(read_file(path))
    except SubmissionError as err:
        if err.field == "<file>":
            raise
        raise SubmissionError(f"{path}: {err.field}", str(err).split(": ", 1)[-1]) from None


def loads(raw: bytes | str) -> dict[str, Any]:
    """Parse submission JSON: size bound, no duplicate keys, no NaN/Infinity, an object at the top."""
    if len(raw) > MAX_BYTES:
        raise SubmissionError("<file>", f"{len(raw):,} bytes; the limit is {MAX_BYTES:,}")

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in items:
            if k in out:
                raise SubmissionError("<json>", f"duplicate key {_show(k)}")
            out[k] = v
        return out

    def constant(name: str) -> Any:
        raise SubmissionError("<json>", f"{name} is not allowed (numbers must be finite)")

    try:
        data = json.loads(raw, object_pairs_hook=pairs, parse_constant=constant)
    except SubmissionError:  # from the hooks above (a ValueError too, so caught before the others)
        raise
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise SubmissionError("<json>", f"not valid JSON: {err}") from None
    except RecursionError:
        raise SubmissionError("<json>", "nested too deeply to read (Python's recursion limit); a submission nests "
                                        "about 8 levels") from None
    except ValueError:  # Python refuses int strings over sys.get_int_max_str_digits() (4,300) digits
        raise SubmissionError("<json>", f"a number has more digits than Python reads ({sys.get_int_max_str_digits():,}); "
                                        "no field needs more than 20 digits") from None
    if not isinstance(data, dict):
        raise SubmissionError("<root>", f"must be a JSON object, got {type(data).__name__}")
    return data


# -------------------------------------------------------------------- building
def package_versions() -> dict[str, str]:
    """Versions of the distributions that can change outcomes (those installed)."""
    names = ["langgoal-envs", "gymnasium", "numpy", "vizdoom", "torch", "rliable"]
    names += sorted(d.metadata["Name"] for d in importlib_metadata.distributions()
                    if (d.metadata["Name"] or "").lower().startswith("langgoal") and d.metadata["Name"] not in names)
    out = {}
    for n in names:
        try:
            out[n] = importlib_metadata.version(n)
        except importlib_metadata.PackageNotFoundError:
            pass
    return out


def git_commit() -> str:
    """``git rev-parse HEAD`` of the working directory, or ``"unknown"``."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True)
        return out.stdout.strip() if _COMMIT.match(out.stdout.strip()) else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def complete_metadata(meta: Mapping[str, Any], training_seeds: Iterable[int], protocol: Protocol = PROTOCOL) -> dict[str, Any]:
    """``meta`` with what a submission fills in itself: the seeds and protocol version, and defaults
    for description, code commit, package versions, date and ``privileged``."""
    meta = dict(meta)
    meta.setdefault("description", "")
    meta.setdefault("code_commit", git_commit())
    meta.setdefault("package_versions", package_versions())
    meta.setdefault("date", dt.datetime.now(dt.timezone.utc).date().isoformat())
    meta.setdefault("privileged", False)
    meta["training_seeds"] = sorted(int(s) for s in training_seeds)
    meta["protocol_version"] = protocol.version
    return meta


def build(
    meta: Mapping[str, Any],
    runs: Mapping[int, Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]]],
    *,
    learning_curves: Mapping[str, Mapping[int, Sequence[tuple[int, float]]]] | None = None,
    protocol: Protocol = PROTOCOL,
) -> dict[str, Any]:
    """A submission from metadata and ``{training_seed: {env_id: {split: [episode rows]}}}``; validated."""
    meta = complete_metadata(meta, runs, protocol)
    seeds = meta["training_seeds"]
    env_ids = list(next(iter(runs.values()))) if runs else []
    results: dict[str, Any] = {}
    for env_id in env_ids:
        steps = env_facts(env_id).max_steps
        splits = {}
        for split in runs[seeds[0]][env_id]:
            entries = []
            for s in seeds:
                rows = [{k: row[k] for k in EPISODE_KEYS} for row in runs[s][env_id][split]]
                entries.append({"training_seed": s, "summary": _summary(rows, steps), "episodes": rows})
            splits[split] = {"runs": entries, "aggregate": metrics.aggregate_runs([r["summary"] for r in entries])}
        results[env_id] = {"max_steps": steps, "splits": splits}
    data: dict[str, Any] = {"format": FORMAT, "metadata": meta, "results": results}
    if learning_curves:
        data["learning_curves"] = {
            env_id: [{"training_seed": int(s), "points": [[int(f), float(v)] for f, v in pts]} for s, pts in sorted(curves.items())]
            for env_id, curves in learning_curves.items()
        }
    validate(data, protocol)
    return data


def dumps(data: Mapping[str, Any]) -> bytes:
    """A submission's bytes as stored (compact JSON, UTF-8); refuses one over :data:`MAX_BYTES`."""
    raw = (json.dumps(data, separators=(",", ":"), ensure_ascii=False) + "\n").encode("utf-8")
    if len(raw) > MAX_BYTES:
        raise SubmissionError("<file>", f"the submission would be {len(raw):,} bytes; the limit is {MAX_BYTES:,}")
    return raw


def write(path: str | Path, data: Mapping[str, Any], *, protocol: Protocol = PROTOCOL, overwrite: bool = False) -> Path:
    """Validate and write a submission (compact JSON), whole or not at all; refuses to replace a file unless ``overwrite``."""
    validate(data, protocol)
    try:
        return files.atomic_write(path, dumps(data), replace=overwrite)
    except FileExistsError:
        raise FileExistsError(f"{path} exists; choose another path or remove it first (nothing is overwritten)") from None


def results_digest(data: Mapping[str, Any]) -> str:
    """SHA-256 of the raw episode outcomes (what ``verify`` and duplicate detection compare)."""
    raw = {e: {s: [(r["training_seed"], r["episodes"]) for r in v["runs"]] for s, v in env["splits"].items()}
           for e, env in data["results"].items()}
    return hashlib.sha256(json.dumps(raw, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _summary(rows: Sequence[Mapping[str, Any]], steps: int) -> dict[str, Any]:
    return metrics.summarize([r["success"] for r in rows], [r["length"] for r in rows], steps)


# ------------------------------------------------------------------ validation
class _ShortRepr(reprlib.Repr):
    """``reprlib`` bounds depth and length; ints too long for ``str`` (4,300 digits) are told by their size."""

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() <= 128:
            return repr(x)
        digits = int(math.log10(abs(x))) + 1  # exact up to float rounding, fixed below
        digits += abs(x) >= 10**digits
        digits -= abs(x) < 10 ** (digits - 1)
        return f"an integer of {digits} digits"


_SHORT = _ShortRepr()
_SHORT.maxlevel, _SHORT.maxstring, _SHORT.maxother, _SHORT.maxlist, _SHORT.maxdict = 3, 60, 60, 5, 5


def _show(v: Any) -> str:
    """A short, safe rendering of an untrusted value for an error message (never raises on depth or size)."""
    return _SHORT.repr(v)


def _keys(obj: Any, path: str, required: Sequence[str], optional: Sequence[str] = ()) -> dict[str, Any]:
    if not isinstance(obj, dict):
        raise SubmissionError(path, f"must be an object, got {type(obj).__name__}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise SubmissionError(path, f"missing {missing}")
    extra = [k for k in obj if k not in required and k not in optional]
    if extra:
        raise SubmissionError(path, f"unknown fields {_show(extra)}; allowed: {list(required) + list(optional)}")
    return obj


def _int(v: Any, path: str, low: int | None = None, high: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise SubmissionError(path, f"must be an integer, got {_show(v)}")
    if (low is not None and v < low) or (high is not None and v > high):
        raise SubmissionError(path, f"{_show(v)} is outside {low}..{high}")
    return v


def _number(v: Any, path: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, int) and v.bit_length() > 1000) \
            or not math.isfinite(v):  # an int past float's range would raise OverflowError in isfinite
        raise SubmissionError(path, f"must be a finite number, got {_show(v)}")
    return float(v)


def _text(v: Any, path: str, low: int, high: int, *, strict: bool = True, name: bool = False) -> str:
    """A string of ``low``..``high`` characters fit to be shown (:mod:`.names`): ``strict`` refuses invisible
    characters too, ``name`` applies the agent-name rules (NFKC, spacing, a letter or digit)."""
    if not isinstance(v, str):
        raise SubmissionError(path, f"must be a string, got {type(v).__name__}")
    if not low <= len(v) <= high:
        raise SubmissionError(path, f"has {len(v)} characters; allowed {low}-{high}")
    problem = names.name_problem(v) if name else names.text_problem(v, strict=strict)
    if problem:
        raise SubmissionError(path, f"{_show(v)} {problem}")
    return v


def _same(stored: Any, recomputed: Any, path: str) -> None:
    """Stored aggregate equals the recomputed one (floats to 1e-9)."""
    if isinstance(recomputed, list):
        if not isinstance(stored, list) or len(stored) != len(recomputed):
            raise SubmissionError(path, f"is {_show(stored)}; recomputed from the episodes it is {recomputed!r}")
        for i, (a, b) in enumerate(zip(stored, recomputed)):
            _same(a, b, f"{path}[{i}]")
        return
    if isinstance(recomputed, int):
        if _int(stored, path) != recomputed:
            raise SubmissionError(path, f"is {_show(stored)}; recomputed from the episodes it is {recomputed}")
        return
    if not math.isclose(_number(stored, path), recomputed, rel_tol=1e-9, abs_tol=1e-9):
        raise SubmissionError(path, f"is {_show(stored)}; recomputed from the episodes it is {recomputed!r}")


def validate_metadata(meta: Any, protocol: Protocol = PROTOCOL) -> None:
    """Check the metadata block (types, bounds, http(s)-only link, protocol version)."""
    req = [k for k, (r, _) in METADATA_FIELDS.items() if r]
    opt = [k for k, (r, _) in METADATA_FIELDS.items() if not r]
    _keys(meta, "metadata", req, opt)
    _text(meta["agent"], "metadata.agent", 1, 64, name=True)
    if "description" in meta:
        _text(meta["description"], "metadata.description", 0, 500, strict=False)
    if not isinstance(meta["authors"], list) or not 1 <= len(meta["authors"]) <= 20:
        raise SubmissionError("metadata.authors", "must be a list of 1-20 names")
    for i, a in enumerate(meta["authors"]):
        _text(a, f"metadata.authors[{i}]", 1, 100)
    if "url" in meta:
        url = _text(meta["url"], "metadata.url", 1, 300, strict=False)
        parsed = urlparse(url)
        if parsed.scheme not in ("http", "https") or not parsed.netloc or any(c in url for c in " \"'<>`\\"):
            raise SubmissionError("metadata.url", f"{_show(url)} is not an http(s) link")
        if "@" in parsed.netloc:  # https://github.com@evil.example/ reads as GitHub and goes to evil.example
            raise SubmissionError("metadata.url", f"{_show(url)} has a user name before its host ({_show(parsed.netloc)}); "
                                                  "a link names only its host, e.g. https://github.com/owner/repo")
    if "agent_specs" in meta:
        specs = meta["agent_specs"]
        if not isinstance(specs, list) or not 1 <= len(specs) <= MAX_AGENT_SPECS or len(set(map(repr, specs))) != len(specs):
            raise SubmissionError("metadata.agent_specs", f"must be a list of 1-{MAX_AGENT_SPECS} distinct agent specs")
        for i, spec in enumerate(specs):
            if not isinstance(spec, str) or len(spec) > 200 or not AGENT_SPEC.match(spec):
                raise SubmissionError(f"metadata.agent_specs[{i}]", f"{_show(spec)} is not an agent spec: a registered "
                                                                    "name (e.g. actrce-dqn) or module:factory, at most 200 characters")
    if not isinstance(meta["code_commit"], str) or not _COMMIT.match(meta["code_commit"]):
        raise SubmissionError("metadata.code_commit", f"{_show(meta['code_commit'])} is not a git commit (7-40 lowercase hex) or 'unknown'")
    _int(meta["training_frames"], "metadata.training_frames", 0, 10**15)
    if meta["advice_budget"] is not None:
        b = _number(meta["advice_budget"], "metadata.advice_budget")
        if not 0 <= b <= 1:
            raise SubmissionError("metadata.advice_budget", f"{b} is outside 0..1 (use null for no advice)")
    _text(meta["encoder"], "metadata.encoder", 1, 64)
    seeds = meta["training_seeds"]
    if not isinstance(seeds, list) or not 1 <= len(seeds) <= MAX_SEEDS:
        raise SubmissionError("metadata.training_seeds", f"must be a list of 1-{MAX_SEEDS} ints")
    for i, s in enumerate(seeds):
        _int(s, f"metadata.training_seeds[{i}]", 0, MAX_TRAINING_SEED)
    if len(set(seeds)) != len(seeds):
        raise SubmissionError("metadata.training_seeds", f"duplicate training seeds in {seeds}")
    pv = meta["package_versions"]
    if not isinstance(pv, dict) or len(pv) > 50:
        raise SubmissionError("metadata.package_versions", "must be an object of at most 50 name -> version strings")
    for k, v in pv.items():
        _text(k, f"metadata.package_versions[{_show(k)}]", 1, 64)
        _text(v, f"metadata.package_versions[{_show(k)}]", 1, 64)
    if _int(meta["protocol_version"], "metadata.protocol_version") != protocol.version:
        raise SubmissionError("metadata.protocol_version", f"is {_show(meta['protocol_version'])}; this leaderboard uses protocol v{protocol.version}")
    date = _text(meta["date"], "metadata.date", 10, 10)
    try:
        dt.date.fromisoformat(date)
    except ValueError:
        raise SubmissionError("metadata.date", f"{date!r} is not a YYYY-MM-DD date") from None
    if not isinstance(meta["privileged"], bool):
        raise SubmissionError("metadata.privileged", "must be true or false")
    if "episode_secret" in meta:
        try:
            check_secret(meta["episode_secret"])
        except ValueError as err:
            raise SubmissionError("metadata.episode_secret", str(err)) from None


def validate(data: Any, protocol: Protocol = PROTOCOL) -> None:
    """Reject anything but a complete, self-consistent submission on ``protocol``'s episodes."""
    _keys(data, "<root>", ("format", "metadata", "results"), ("learning_curves", "goal_embeddings"))
    if data["format"] != FORMAT:
        raise SubmissionError("format", f"is {_show(data['format'])}; expected {FORMAT!r}")
    meta = data["metadata"]
    validate_metadata(meta, protocol)
    seeds = meta["training_seeds"]
    results = data["results"]
    if not isinstance(results, dict) or not results:
        raise SubmissionError("results", "must be an object with at least one env id")
    for env_id, env in results.items():
        where = f"results[{_show(env_id)}]"
        try:
            family(env_id)
            facts = env_facts(env_id)
        except ValueError as err:
            raise SubmissionError(where, str(err)) from None
        _keys(env, where, ("max_steps", "splits"))
        if env["max_steps"] != facts.max_steps:
            raise SubmissionError(f"{where}.max_steps", f"is {_show(env['max_steps'])}; the env's step limit is {facts.max_steps}")
        splits = _keys(env["splits"], f"{where}.splits", SPLIT_NAMES)
        for split in SPLIT_NAMES:
            _validate_split(splits[split], f"{where}.splits[{split!r}]", env_id, split, seeds, facts.max_steps, protocol)
    if "learning_curves" in data:
        _validate_curves(data["learning_curves"], results, seeds)
    if "goal_embeddings" in data:
        _validate_embeddings(data["goal_embeddings"], results, seeds)


def _validate_split(block: Any, where: str, env_id: str, split: str, seeds: list[int], steps: int, protocol: Protocol) -> None:
    _keys(block, where, ("runs", "aggregate"))
    runs = block["runs"]
    if not isinstance(runs, list):
        raise SubmissionError(f"{where}.runs", "must be a list (one run per training seed)")
    expected = protocol.episodes(env_id, split)
    seen: list[int] = []
    for k, run in enumerate(runs):
        rw = f"{where}.runs[{k}]"
        _keys(run, rw, ("training_seed", "summary", "episodes"))
        s = _int(run["training_seed"], f"{rw}.training_seed")
        if s in seen:
            raise SubmissionError(f"{rw}.training_seed", f"duplicate run for training seed {s}")
        if s not in seeds:
            raise SubmissionError(f"{rw}.training_seed", f"{s} is not in metadata.training_seeds {seeds}")
        seen.append(s)
        eps = run["episodes"]
        if not isinstance(eps, list):
            raise SubmissionError(f"{rw}.episodes", "must be a list")
        if len(eps) != len(expected):
            raise SubmissionError(f"{rw}.episodes", f"has {len(eps)} episodes; protocol v{protocol.version} lists {len(expected)}")
        seeds_seen: set[int] = set()
        for i, (row, ep) in enumerate(zip(eps, expected)):
            ew = f"{rw}.episodes[{i}]"
            _keys(row, ew, EPISODE_KEYS)
            if _int(row["seed"], f"{ew}.seed") in seeds_seen:
                raise SubmissionError(f"{ew}.seed", f"duplicate episode: seed {row['seed']} appears twice")
            seeds_seen.add(row["seed"])
            if row["seed"] != ep.seed:
                raise SubmissionError(f"{ew}.seed", f"is {row['seed']}; protocol v{protocol.version} episode {i} has seed {ep.seed}")
            if row["instruction"] != ep.instruction:
                raise SubmissionError(f"{ew}.instruction", f"is {_show(row['instruction'])}; protocol v{protocol.version} episode {i} has {ep.instruction!r}")
            if not isinstance(row["success"], bool):
                raise SubmissionError(f"{ew}.success", "must be true or false")
            _int(row["length"], f"{ew}.length", 1, steps)
            if abs(_number(row["return"], f"{ew}.return")) > 1e6:
                raise SubmissionError(f"{ew}.return", "is implausibly large")
        summary = _keys(run["summary"], f"{rw}.summary", SUMMARY_KEYS)
        recomputed = _summary(eps, steps)
        for key in SUMMARY_KEYS:
            _same(summary[key], recomputed[key], f"{rw}.summary.{key}")
    missing = sorted(set(seeds) - set(seen))
    if missing:
        raise SubmissionError(f"{where}.runs", f"no run for training seeds {missing} (metadata.training_seeds)")
    agg = _keys(block["aggregate"], f"{where}.aggregate", AGGREGATE_KEYS)
    recomputed = metrics.aggregate_runs([r["summary"] for r in runs])
    for key in AGGREGATE_KEYS:
        _same(agg[key], recomputed[key], f"{where}.aggregate.{key}")


def _validate_curves(curves: Any, results: Mapping[str, Any], seeds: list[int]) -> None:
    if not isinstance(curves, dict):
        raise SubmissionError("learning_curves", "must be an object env id -> list of curves")
    for env_id, items in curves.items():
        where = f"learning_curves[{_show(env_id)}]"
        if env_id not in results:
            raise SubmissionError(where, "is not an env of the results")
        if not isinstance(items, list):
            raise SubmissionError(where, "must be a list of {training_seed, points}")
        done: set[int] = set()
        for k, c in enumerate(items):
            cw = f"{where}[{k}]"
            _keys(c, cw, ("training_seed", "points"))
            s = _int(c["training_seed"], f"{cw}.training_seed")
            if s not in seeds or s in done:
                raise SubmissionError(f"{cw}.training_seed", f"{s} is not a training seed or repeats one")
            done.add(s)
            pts = c["points"]
            if not isinstance(pts, list) or not 1 <= len(pts) <= MAX_CURVE_POINTS:
                raise SubmissionError(f"{cw}.points", f"must be a list of 1-{MAX_CURVE_POINTS} [frames, success rate] pairs")
            last = -1
            for i, p in enumerate(pts):
                if not isinstance(p, list) or len(p) != 2:
                    raise SubmissionError(f"{cw}.points[{i}]", "must be [frames, success rate]")
                f = _int(p[0], f"{cw}.points[{i}][0]", 0, 10**15)
                if f <= last:
                    raise SubmissionError(f"{cw}.points[{i}][0]", f"frames {f} do not increase (previous {last})")
                last = f
                v = _number(p[1], f"{cw}.points[{i}][1]")
                if not 0 <= v <= 1:
                    raise SubmissionError(f"{cw}.points[{i}][1]", f"success rate {v} is outside 0..1")


#: Attributes a goal-embedding analysis scores (``langgoal-analyze embeddings``).
EMBEDDING_ATTRIBUTES = ("object", "colour", "size", "connective")
#: Keys of one goal-embedding block, besides ``training_seed`` and ``attributes``: (low, high) or None for a
#: probability; every one may be null (not applicable, e.g. a one-hot encoder has no synonym vectors).
EMBEDDING_NUMBERS: dict[str, tuple[float, float]] = {
    "synonym_recall_at_1": (0, 1), "synonym_recall_at_5": (0, 1), "synonym_p_value": (0, 1),
    "zero_shot_spearman": (-1, 1), "zero_shot_p_value": (0, 1),
}


def _validate_embeddings(blocks: Any, results: Mapping[str, Any], seeds: list[int]) -> None:
    """The optional ``goal_embeddings`` block: per env, per training seed, the analysis's numbers."""
    if not isinstance(blocks, dict):
        raise SubmissionError("goal_embeddings", "must be an object env id -> list of analyses")
    for env_id, items in blocks.items():
        where = f"goal_embeddings[{_show(env_id)}]"
        if env_id not in results:
            raise SubmissionError(where, "is not an env of the results")
        if not isinstance(items, list) or not items:
            raise SubmissionError(where, "must be a non-empty list of analyses, one per training seed")
        done: set[int] = set()
        for k, item in enumerate(items):
            iw = f"{where}[{k}]"
            _keys(item, iw, ("training_seed", "dim", "instructions", "attributes", *EMBEDDING_NUMBERS))
            s = _int(item["training_seed"], f"{iw}.training_seed")
            if s not in seeds or s in done:
                raise SubmissionError(f"{iw}.training_seed", f"{s} is not a training seed or repeats one")
            done.add(s)
            _int(item["dim"], f"{iw}.dim", 1, 1_000_000)
            _int(item["instructions"], f"{iw}.instructions", 2, 100_000)
            attrs = item["attributes"]
            if not isinstance(attrs, dict) or not set(attrs) <= set(EMBEDDING_ATTRIBUTES):
                raise SubmissionError(f"{iw}.attributes", f"must be an object with keys among {EMBEDDING_ATTRIBUTES}")
            for name, a in attrs.items():
                aw = f"{iw}.attributes[{name!r}]"
                _keys(a, aw, ("ratio", "p_value"))
                if not 0 <= _number(a["ratio"], f"{aw}.ratio") <= 1e6:
                    raise SubmissionError(f"{aw}.ratio", "must be a distance ratio >= 0")
                if not 0 < _number(a["p_value"], f"{aw}.p_value") <= 1:
                    raise SubmissionError(f"{aw}.p_value", "must be a probability in (0, 1]")
            for key, (low, high) in EMBEDDING_NUMBERS.items():
                if item[key] is not None and not low <= _number(item[key], f"{iw}.{key}") <= high:
                    raise SubmissionError(f"{iw}.{key}", f"{item[key]} is outside {low}..{high} (null: not applicable)")


#: JSON Schema (draft 2020-12) of the format, for tools; the validator above is the authority.
SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://langgoal.invalid/submission.schema.json",
    "title": "LangGoal leaderboard submission",
    "type": "object",
    "required": ["format", "metadata", "results"],
    "additionalProperties": False,
    "properties": {
        "format": {"const": FORMAT},
        "metadata": {
            "type": "object",
            "required": [k for k, (r, _) in METADATA_FIELDS.items() if r],
            "additionalProperties": False,
            "properties": {
                "agent": {"type": "string", "minLength": 1, "maxLength": 64, "description": METADATA_FIELDS["agent"][1]},
                "description": {"type": "string", "maxLength": 500},
                "authors": {"type": "array", "minItems": 1, "maxItems": 20, "items": {"type": "string", "minLength": 1, "maxLength": 100}},
                "url": {"type": "string", "maxLength": 300, "pattern": "^https?://"},
                "code_commit": {"type": "string", "pattern": _COMMIT.pattern},
                "training_frames": {"type": "integer", "minimum": 0},
                "advice_budget": {"type": ["number", "null"], "minimum": 0, "maximum": 1},
                "encoder": {"type": "string", "minLength": 1, "maxLength": 64},
                "training_seeds": {"type": "array", "minItems": 1, "maxItems": MAX_SEEDS, "uniqueItems": True, "items": {"type": "integer", "minimum": 0, "maximum": MAX_TRAINING_SEED}},
                "package_versions": {"type": "object", "maxProperties": 50, "additionalProperties": {"type": "string", "maxLength": 64}},
                "protocol_version": {"type": "integer", "const": PROTOCOL.version},
                "date": {"type": "string", "format": "date"},
                "privileged": {"type": "boolean"},
                "agent_specs": {"type": "array", "minItems": 1, "maxItems": MAX_AGENT_SPECS, "uniqueItems": True,
                                "items": {"type": "string", "maxLength": 200, "pattern": AGENT_SPEC.pattern},
                                "description": METADATA_FIELDS["agent_specs"][1]},
                "episode_secret": {"type": "string", "pattern": "^[0-9a-f]{64}$",
                                   "description": METADATA_FIELDS["episode_secret"][1]},
            },
        },
        "results": {
            "type": "object",
            "minProperties": 1,
            "propertyNames": {"pattern": "^LangGoal/"},
            "additionalProperties": {
                "type": "object",
                "required": ["max_steps", "splits"],
                "additionalProperties": False,
                "properties": {
                    "max_steps": {"type": "integer", "minimum": 1},
                    "splits": {
                        "type": "object",
                        "required": list(SPLIT_NAMES),
                        "additionalProperties": False,
                        "properties": {s: {"$ref": "#/$defs/split"} for s in SPLIT_NAMES},
                    },
                },
            },
        },
        "goal_embeddings": {
            "description": "optional: langgoal-analyze embeddings numbers per env and training seed",
            "type": "object",
            "additionalProperties": {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/embedding"}},
        },
        "learning_curves": {
            "type": "object",
            "additionalProperties": {
                "type": "array",
                "items": {
                    "type": "object",
                    "required": ["training_seed", "points"],
                    "additionalProperties": False,
                    "properties": {
                        "training_seed": {"type": "integer"},
                        "points": {"type": "array", "maxItems": MAX_CURVE_POINTS,
                                   "items": {"type": "array", "prefixItems": [{"type": "integer", "minimum": 0}, {"type": "number", "minimum": 0, "maximum": 1}], "minItems": 2, "maxItems": 2}},
                    },
                },
            },
        },
    },
    "$defs": {
        "embedding": {
            "type": "object",
            "required": ["training_seed", "dim", "instructions", "attributes", *EMBEDDING_NUMBERS],
            "additionalProperties": False,
            "properties": {
                "training_seed": {"type": "integer"},
                "dim": {"type": "integer", "minimum": 1},
                "instructions": {"type": "integer", "minimum": 2},
                "attributes": {"type": "object", "additionalProperties": False, "properties": {
                    a: {"type": "object", "required": ["ratio", "p_value"], "additionalProperties": False,
                        "properties": {"ratio": {"type": "number", "minimum": 0},
                                       "p_value": {"type": "number", "exclusiveMinimum": 0, "maximum": 1}}}
                    for a in EMBEDDING_ATTRIBUTES}},
                **{k: {"type": ["number", "null"], "minimum": lo, "maximum": hi} for k, (lo, hi) in EMBEDDING_NUMBERS.items()},
            },
        },
        "split": {
            "type": "object",
            "required": ["runs", "aggregate"],
            "additionalProperties": False,
            "properties": {
                "runs": {"type": "array", "items": {
                    "type": "object",
                    "required": ["training_seed", "summary", "episodes"],
                    "additionalProperties": False,
                    "properties": {
                        "training_seed": {"type": "integer"},
                        "summary": {"type": "object", "required": list(SUMMARY_KEYS), "additionalProperties": False},
                        "episodes": {"type": "array", "items": {
                            "type": "object",
                            "required": list(EPISODE_KEYS),
                            "additionalProperties": False,
                            "properties": {
                                "seed": {"type": "integer", "minimum": 0},
                                "instruction": {"type": "string"},
                                "success": {"type": "boolean"},
                                "length": {"type": "integer", "minimum": 1},
                                "return": {"type": "number"},
                            },
                        }},
                    },
                }},
                "aggregate": {"type": "object", "required": list(AGGREGATE_KEYS), "additionalProperties": False},
            },
        }
    },
}
