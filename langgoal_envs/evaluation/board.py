"""The leaderboard's store: submit, verify, reproduce (the logic behind ``langgoal leaderboard``).

Layout under the root (``leaderboard/`` in the repository)::

    submissions/<entry>.json   one submission each, stored byte for byte as submitted
    verified/<entry>.json      verification record: the submission's SHA-256 and the
                               training seeds whose outcomes a re-run reproduced
    index.html, assets/        the page (site.build)

An entry's file is named by the slug of its agent name (:func:`.names.slug`:
readable in any script, unique). Nothing is ever overwritten: submitting a
second entry with the same name, a name confusable with an entry's
(:func:`.names.confusable`: the same up to case, spacing, punctuation,
accents or look-alike letters, e.g. a Cyrillic ``оracle``), or the same
outcomes under another name, is refused with the existing file named. A
verification record only counts while its SHA-256 matches the stored file.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from langgoal_envs.evaluation import names, submission
from langgoal_envs.evaluation.agent_process import PrivilegeError
from langgoal_envs.evaluation.fresh import fresh_check, fresh_per_split
from langgoal_envs.evaluation.lock import board_lock
from langgoal_envs.evaluation.names import slug
from langgoal_envs.evaluation.protocol import PROTOCOL, Draw, Protocol, suite
from langgoal_envs.evaluation.runner import run_protocol
from langgoal_envs.evaluation.sandbox import sandbox_for
from langgoal_envs.language.base import SPLIT_NAMES

#: Reference agents of ``reproduce``: spec -> metadata (``privileged`` is how it runs: the registry declares the oracle so).
REFERENCE_AGENTS: dict[str, dict[str, Any]] = {
    "random": {
        "agent": "random",
        "description": "Uniformly random actions (reseeded per episode): the floor.",
        "authors": ["LangGoal maintainers"],
        "training_frames": 0,
        "advice_budget": None,
        "encoder": "none",
    },
    "oracle": {
        "agent": "oracle",
        "description": "Planner with the env's rules: shortest plan that satisfies the mission (KGW), the ceiling.",
        "authors": ["LangGoal maintainers"],
        "training_frames": 0,
        "advice_budget": None,
        "encoder": "none",
    },
}


class BoardError(RuntimeError):
    """A refused leaderboard operation (existing entry, mismatching outcomes, ...)."""


def entry_name(data: Mapping[str, Any]) -> str:
    """The entry (file stem) a submission is stored under."""
    return slug(data["metadata"]["agent"])


def submit(path: str | Path, root: str | Path = "leaderboard", protocol: Protocol = PROTOCOL) -> Path:
    """Validate a submission file and store it; never overwrites. Returns the stored path.

    The board is locked (:func:`.lock.board_lock`) from the checks against the stored
    entries to the write, so concurrent submits are decided one after the other.
    """
    raw = Path(path).read_bytes()
    if len(raw) > submission.MAX_BYTES:
        raise submission.SubmissionError("<file>", f"{len(raw):,} bytes; the limit is {submission.MAX_BYTES:,}")
    data = submission.loads(raw)
    submission.validate(data, protocol)
    with board_lock(root):
        return _store(raw, data, Path(root) / "submissions")


def _store(raw: bytes, data: Mapping[str, Any], store: Path) -> Path:
    """Check a validated submission against the stored entries and write it (the caller holds the lock)."""
    store.mkdir(parents=True, exist_ok=True)
    name = data["metadata"]["agent"]
    target = store / f"{entry_name(data)}.json"
    stored = []
    for other in sorted(store.glob("*.json")):
        try:
            stored.append((other, submission.loads(other.read_bytes())))
        except submission.SubmissionError as err:
            raise BoardError(f"stored entry {other} is unreadable ({err}); fix or remove it first") from None
    for other, old in stored:  # names first: a clash of names says more than one of outcomes
        old_name = old["metadata"]["agent"]
        if old_name != name and names.confusable(name, old_name):
            raise BoardError(f"agent name {name!r} is confusable with the entry {old_name!r} ({other}): they differ only "
                             "in case, spacing, punctuation, accents or look-alike letters; choose a name that reads differently")
        if old_name == name or other == target:
            raise BoardError(f"{other} already exists (agent {old_name!r}); entries are never overwritten: "
                             "give the agent another name, or remove the old entry deliberately")
    digest = submission.results_digest(data)
    for other, old in stored:
        if submission.results_digest(old) == digest:
            raise BoardError(f"duplicate entry: {other} already holds exactly these outcomes")
    with target.open("xb") as fh:  # "x": fail rather than replace, even in a race
        fh.write(raw)
    return target


def _stored_copy(raw: bytes, data: Mapping[str, Any], root: Path) -> Path | None:
    """The stored entry byte-identical to ``raw``: under its slug, or (stored under an older slug) any other name."""
    digest = hashlib.sha256(raw).hexdigest()
    store = root / "submissions"
    first = store / f"{entry_name(data)}.json"
    for path in [first, *sorted(p for p in store.glob("*.json") if p != first)]:
        if path.exists() and hashlib.sha256(path.read_bytes()).hexdigest() == digest:
            return path
    return None


def compare(data: Mapping[str, Any], outcomes: Mapping[int, Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]]]) -> list[str]:
    """Differences between a submission's episodes and re-run outcomes ``{seed: {env: {split: rows}}}``."""
    problems = []
    for env_id, env in data["results"].items():
        for split, block in env["splits"].items():
            for run in block["runs"]:
                s = run["training_seed"]
                if s not in outcomes:
                    continue
                fresh = outcomes[s][env_id][split]
                for i, (a, b) in enumerate(zip(run["episodes"], fresh)):
                    if (a["success"], a["length"]) != (b["success"], b["length"]) or abs(a["return"] - b["return"]) > 1e-9:
                        problems.append(f"{env_id} {split} seed {s} episode {i} (reset seed {a['seed']}): submitted "
                                        f"success={a['success']} length={a['length']} return={a['return']}, re-run "
                                        f"success={b['success']} length={b['length']} return={b['return']}")
    return problems


def verify(
    path: str | Path,
    agent: "str | Callable[..., Any]",
    root: str | Path = "leaderboard",
    *,
    training_seeds: Sequence[int] | None = None,
    agent_kwargs: Mapping[str, Any] | None = None,
    protocol: Protocol = PROTOCOL,
    workers: int | None = 1,
    progress: bool = True,
    overall: Any = None,
    fresh: int | None = None,
    report: Callable[[str], None] | None = None,
    sandbox: bool = True,
) -> tuple[list[str], Path | None]:
    """Re-run ``agent`` on a submission's episodes, then on fresh ones; ``(differences, record path or None)``.

    The replay plays the episodes in the order of the entry's ``episode_secret`` (the public
    order for an entry without one) and must match every outcome. Then ``fresh`` episodes per
    split (default :func:`.fresh.fresh_per_split`), drawn from a new secret, must go as the
    submitted ones did within noise (:mod:`.fresh`: the one-sided Mantel-Haenszel test);
    ``report`` gets that check's line. When both hold and the file is a stored entry (or
    byte-identical to one), the entry's verification record gains these training seeds. The
    agent runs as the entry says it ran: privileged (handed the env) only for an entry marked
    privileged, else in a worker process on observations only, sandboxed (:mod:`.sandbox`) unless
    it is one of ours or ``sandbox=False``; a privileged agent that is not ours is refused unless
    ``sandbox=False`` (:class:`.sandbox.SandboxRefused`), and so is any agent that is not ours where
    bubblewrap is missing (:class:`.sandbox.SandboxUnavailable`). Each seed's bar names the entry
    and the seed; ``overall`` (a larger job's bar) moves with them.
    """
    raw = Path(path).read_bytes()
    data = submission.loads(raw)
    submission.validate(data, protocol)
    seeds = list(data["metadata"]["training_seeds"]) if training_seeds is None else [int(s) for s in training_seeds]
    unknown = sorted(set(seeds) - set(data["metadata"]["training_seeds"]))
    if unknown:
        raise ValueError(f"training seeds {unknown} are not in the submission's {data['metadata']['training_seeds']}")
    envs = list(data["results"])
    name = data["metadata"]["agent"]
    privileged = data["metadata"]["privileged"]  # the agent runs as its entry says it ran
    common = {"agent_kwargs": agent_kwargs, "protocol": protocol, "workers": workers, "progress": progress,
              "overall": overall, "privileged": privileged,
              "sandbox": sandbox_for(agent, agent_kwargs, privileged=privileged, sandboxed=sandbox)}
    replay = Draw(data["metadata"].get("episode_secret"))
    fresh_draw = Draw.new(fresh=fresh_per_split(protocol, envs) if fresh is None else fresh)
    try:
        played = {s: run_protocol(agent, envs, "all", training_seed=s, draw=replay,
                                  label=f"verify {name}, training seed {s}", **common) for s in seeds}
        problems = compare(data, {s: p.outcomes for s, p in played.items()})
        if problems:
            return problems, None
        unseen = {s: run_protocol(agent, envs, "all", training_seed=s, draw=fresh_draw,
                                  label=f"verify {name}, training seed {s}, fresh episodes", **common).outcomes
                  for s in seeds}
    except PrivilegeError as err:
        return [f"the submission says privileged=false, so its agent plays unprivileged, and {err}"], None
    check = fresh_check(data, unseen)
    if report is not None:
        report(check.describe())
    if not check.passed:
        return [check.describe()], None
    if not (Path(root) / "submissions").is_dir():
        return [], None  # no board there: nothing to record
    with board_lock(root):
        return [], _record(raw, data, Path(root), seeds, agent)


def _record(raw: bytes, data: Mapping[str, Any], root: Path, seeds: Sequence[int], agent: Any) -> Path | None:
    """Add ``seeds`` to the verification record of the stored copy of ``raw`` (the caller holds the lock)."""
    stored = _stored_copy(raw, data, root)
    if stored is None:
        return None
    digest = hashlib.sha256(raw).hexdigest()
    record_path = Path(root) / "verified" / stored.name
    done: set[int] = set()
    name = agent if isinstance(agent, str) else getattr(agent, "__qualname__", repr(agent))
    if record_path.exists():
        old = json.loads(record_path.read_text(encoding="utf-8"))
        if old.get("sha256") == digest:
            done = set(old.get("training_seeds", []))
            if set(seeds) <= done and old.get("agent") == name:
                # nothing new to say: keep the record (and its date) byte for byte, so re-running the
                # main job on an unchanged board leaves the checkout clean
                return record_path
    record = {
        "submission": stored.name,
        "sha256": digest,
        "training_seeds": sorted(done | set(seeds)),
        "agent": name,
        "date": dt.datetime.now(dt.timezone.utc).date().isoformat(),
        "package_versions": submission.package_versions(),
    }
    record_path.parent.mkdir(parents=True, exist_ok=True)
    record_path.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return record_path


def reproduce(root: str | Path = "leaderboard", *, env: str = "kgw", protocol: Protocol = PROTOCOL,
              workers: int | None = None, progress: bool = True, log: Callable[[str], None] = print,
              sandbox: bool = True) -> Path:
    """Evaluate the reference agents on ``env``, submit (or confirm) and verify them, build the page.

    Entries verified earlier with a loadable agent (the shipped baselines) whose envs lie in
    ``env`` are re-verified too, so their rows are re-scored on the protocol's episodes; one
    that is not ours runs sandboxed, as in :func:`verify` (``sandbox``).
    """
    from tqdm.auto import tqdm

    from langgoal_envs.evaluation import site

    root = Path(root)
    # The plan, said first: the reference agents' runs, then each trained entry's re-verification.
    trained = []
    for record_path in sorted((root / "verified").glob("*.json")) if (root / "verified").is_dir() else ():
        spec = json.loads(record_path.read_text(encoding="utf-8")).get("agent")
        stored = root / "submissions" / record_path.name
        if spec in REFERENCE_AGENTS or not stored.exists():
            continue
        data = submission.load(stored)
        if set(data["results"]) <= set(suite(env)):
            trained.append((spec, stored, _episodes(data, protocol)))
    per_suite = sum(protocol.n_episodes(e) for e in suite(env)) * len(SPLIT_NAMES)
    total = per_suite * len(REFERENCE_AGENTS) + sum(n for _, _, n in trained)
    log(f"reproduce on {env}: {len(REFERENCE_AGENTS)} reference agents ({', '.join(REFERENCE_AGENTS)}), then "
        f"{len(trained)} trained entries re-verified: {total:,} episodes in all")
    overall = tqdm(total=total, desc=f"reproduce {env}: all", unit="ep", disable=not progress, dynamic_ncols=True, position=0)
    try:
        _reproduce(root, env, protocol, workers, progress, log, trained, overall, sandbox)
    finally:
        overall.close()
    index = site.build(root, protocol)
    log(f"page: {index}")
    return index


def _episodes(data: Mapping[str, Any], protocol: Protocol) -> int:
    """Episodes a verification of every training seed of a submission plays: the replay, then the fresh ones."""
    fresh = fresh_per_split(protocol, list(data["results"]))
    return len(data["metadata"]["training_seeds"]) * sum((protocol.n_episodes(e) + fresh) * len(data["results"][e]["splits"])
                                                        for e in data["results"])


def _reproduce(root: Path, env: str, protocol: Protocol, workers: int | None, progress: bool,
               log: Callable[[str], None], trained: list, overall: Any, sandbox: bool = True) -> None:
    """The runs of :func:`reproduce`, in its plan's order, advancing its ``overall`` bar."""
    for spec, meta in REFERENCE_AGENTS.items():
        # One entry per agent and suite: "random" is the KGW suite's, "random (doom)" the Doom suite's.
        meta = dict(meta, agent=spec if env == "kgw" else f"{spec} ({env})")
        stored = root / "submissions" / f"{slug(meta['agent'])}.json"
        raw = stored.read_bytes() if stored.exists() else b""
        old = submission.loads(raw) if raw else None
        # a stored entry is replayed in its own order (the public one for entries without a secret); a new one gets a secret
        draw = Draw(old["metadata"].get("episode_secret")) if old is not None else Draw.new()
        played = run_protocol(spec, env, "all", training_seed=0, protocol=protocol, workers=workers, progress=progress,
                              label=f"evaluate {meta['agent']}", overall=overall, draw=draw)
        meta = dict(meta, privileged=played.privileged, **({"episode_secret": draw.secret} if draw.secret else {}))
        data = submission.build(meta, {0: played.outcomes}, protocol=protocol)
        if old is not None:
            if submission.results_digest(old) != submission.results_digest(data) or set(old["results"]) != set(data["results"]):
                raise BoardError(f"{stored} exists with different outcomes; remove it deliberately to replace it")
            if played.privileged and not old["metadata"]["privileged"]:
                raise BoardError(f"{stored} says privileged=false, but {spec} runs privileged (handed the env)")
            # this run has just reproduced the stored outcomes: that is the verification, no second run needed
            with board_lock(root):
                record = _record(raw, old, root, [0], spec)
            log(f"{spec}: {stored} already holds these outcomes: verified ({record})")
            continue
        tmp = root / f".{stored.name}.tmp"
        submission.write(tmp, data, protocol=protocol, overwrite=True)
        try:
            stored = submit(tmp, root, protocol)
        finally:
            tmp.unlink(missing_ok=True)
        log(f"{spec}: submitted {stored}")
        overall.total += _episodes(submission.load(stored), protocol)  # a new entry is verified by a second run
        overall.refresh()
        problems, record = verify(stored, spec, root, protocol=protocol, workers=workers, progress=progress, overall=overall)
        if problems:
            raise BoardError(f"{spec} did not reproduce its own outcomes: {problems[0]}")
        log(f"{spec}: verified ({record})")
    # Trained entries (e.g. the shipped ACTRCE-DQN checkpoints): re-run each agent recorded by an
    # earlier verification, so the main job scores them on the protocol's episodes again.
    for spec, stored, _ in trained:
        problems, record = verify(stored, spec, root, protocol=protocol, workers=workers, progress=progress, overall=overall,
                                  sandbox=sandbox)
        if problems:
            raise BoardError(f"{stored.name} no longer reproduces with agent {spec!r}: {problems[0]}")
        log(f"{spec}: {stored.name} re-verified ({record})")
