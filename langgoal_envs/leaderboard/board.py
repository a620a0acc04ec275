"""The leaderboard's store: submit, verify, reproduce (the logic behind ``langgoal leaderboard``).

Layout under the root (``leaderboard/`` in the repository)::

    submissions/<entry>.json   one submission each, stored byte for byte as submitted
    verified/<entry>.json      verification record (:mod:`.records`): the submission's SHA-256, the
                               training seeds whose outcomes a re-run reproduced, which claims were
                               checked, and a signature under the verifier's key
    index.html, assets/        the page (site.build)

An entry's file is named by the slug of its agent name (:func:`langgoal_envs.evaluation.names.slug`:
readable in any script, unique). Nothing is ever overwritten: submitting a
second entry with the same name, a name confusable with an entry's
(:func:`.display.clash`: the same up to case, spacing, punctuation,
accents or look-alike letters, e.g. a Cyrillic ``оracle``, wherever the page
shows both, shortened as it shows them), a reference
agent's name (``random``, ``oracle``, with or without a qualifier in brackets:
only ``reproduce`` stores those), or the same outcomes under another name, is
refused with the existing file named. Every file is written atomically
(:mod:`langgoal_envs.evaluation.files`): a full disk leaves no truncated entry or empty record.

A verification record only counts while its SHA-256 matches the stored file
and its signature checks under the board's key (:mod:`.records`); the page
also counts what the run that built it verified (``reproduce``: "verified here").

What runs: ``verify`` runs the spec a person gives it (one of the submission's
declared ``agent_specs`` when it declares any). ``reproduce`` runs the reference
agents and, for entries verified before, a *registered* agent name that the
submission declares (or, for entries from before the field, that its record
names): never a ``module:factory`` read from a file, so a record naming
``sys:exit`` is skipped and said so. Either runs an unprivileged agent in a worker process of
its own (:mod:`langgoal_envs.evaluation.agent_process`), one that is not ours under bubblewrap (:mod:`langgoal_envs.evaluation.sandbox`); ``verify``
(and so each re-verification of ``reproduce``) replays an entry in the order of its ``episode_secret``,
then plays fresh episodes (:mod:`.fresh`).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from langgoal_envs.env_registry import DEFAULT_FAMILY
from langgoal_envs.evaluation import files, names, submission
from langgoal_envs.evaluation.agent_process import PrivilegeError
from langgoal_envs.evaluation.names import slug
from langgoal_envs.evaluation.protocol import PROTOCOL, Draw, Protocol, suite
from langgoal_envs.evaluation.runner import run_protocol
from langgoal_envs.evaluation.sandbox import sandbox_for
from langgoal_envs.language.base import SPLIT_NAMES
from langgoal_envs.leaderboard import display, records
from langgoal_envs.leaderboard.fresh import fresh_check, fresh_per_split, paired_runs
from langgoal_envs.leaderboard.lock import board_lock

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
        "description": "Planner with the env's rules: shortest plan that satisfies the mission, the ceiling.",
        "authors": ["LangGoal maintainers"],
        "training_frames": 0,
        "advice_budget": None,
        "encoder": "none",
    },
}
#: A name's qualifier in brackets at its end ("random (doom)" -> "random"), dropped before the reserved-name check.
_QUALIFIER = re.compile(r"^(.*?)\s*\([^()]*\)\s*$")


class BoardError(RuntimeError):
    """A refused leaderboard operation (existing entry, mismatching outcomes, ...)."""


@dataclass(frozen=True)
class Verification:
    """What one verification run established: the training seeds reproduced and the state of each claim."""

    seeds: tuple[int, ...]
    claims: Mapping[str, str]


def entry_name(data: Mapping[str, Any]) -> str:
    """The entry (file stem) a submission is stored under."""
    return slug(data["metadata"]["agent"])


def reserved_name(name: str) -> str | None:
    """The reference agent whose name ``name`` would pass for (with or without a bracketed qualifier), or None."""
    match = _QUALIFIER.match(name)
    heads = {name, match.group(1)} if match else {name}
    for spec in REFERENCE_AGENTS:
        if any(head and (head == spec or names.confusable(head, spec)) for head in heads):
            return spec
    return None


def submit(path: str | Path, root: str | Path = "leaderboard", protocol: Protocol = PROTOCOL) -> Path:
    """Validate a submission file and store it; never overwrites. Returns the stored path.

    The board is locked (:func:`.lock.board_lock`) from the checks against the stored
    entries to the write, so concurrent submits are decided one after the other.
    """
    raw = submission.read_file(path)
    data = submission.loads(raw)
    submission.validate(data, protocol)
    with board_lock(root):
        return _store(raw, data, Path(root) / "submissions")


def _store(raw: bytes, data: Mapping[str, Any], store: Path, *, reference: bool = False) -> Path:
    """Check a validated submission against the stored entries and write it (the caller holds the lock).

    Only ``reference=True`` (``reproduce``) may store a name that reads as a reference agent's.
    """
    store.mkdir(parents=True, exist_ok=True)
    name = data["metadata"]["agent"]
    target = store / f"{entry_name(data)}.json"
    stored = []
    for other in sorted(store.glob("*.json")):
        try:
            stored.append((other, submission.load(other)))
        except submission.SubmissionError as err:
            raise BoardError(f"a stored entry is unreadable: {err}; fix or remove that file first") from None
    for other, old in stored:  # names first: a clash of names says more than one of outcomes
        old_name = old["metadata"]["agent"]
        where = None if old_name == name else display.clash(name, data["results"], old_name, old["results"])
        if where:
            raise BoardError(f"agent name {name!r} is confusable with the entry {old_name!r} ({other}): {where}; names "
                             "that differ only in case, spacing, punctuation, accents, look-alike letters or what the "
                             "page leaves out there read as one; choose a name that reads differently")
        if old_name == name or other == target:
            raise BoardError(f"{other} already exists (agent {old_name!r}); entries are never overwritten: "
                             "give the agent another name, or remove the old entry deliberately")
    taken = reserved_name(name)
    if taken and not reference:  # after the entries: a clash with a stored entry names its file
        raise BoardError(f"agent name {name!r} is reserved: it reads as the reference agent {taken!r}, whose entries "
                         "only `langgoal leaderboard reproduce` stores; choose another name")
    digest = submission.results_digest(data)
    for other, old in stored:
        if submission.results_digest(old) == digest:
            raise BoardError(f"duplicate entry: {other} already holds exactly these outcomes")
    try:
        return files.atomic_write(target, raw, replace=False)  # fails rather than replace, even in a race
    except FileExistsError:
        raise BoardError(f"{target} already exists; entries are never overwritten") from None


def _stored_copy(raw: bytes, data: Mapping[str, Any], root: Path) -> Path | None:
    """The stored entry byte-identical to ``raw``: under its slug, or (stored under an older slug) any other name."""
    digest = hashlib.sha256(raw).hexdigest()
    store = root / "submissions"
    first = store / f"{entry_name(data)}.json"
    for path in [first, *sorted(p for p in store.glob("*.json") if p != first)]:
        if path.exists() and hashlib.sha256(submission.read_file(path)).hexdigest() == digest:
            return path
    return None


def compare(data: Mapping[str, Any], outcomes: Mapping[int, Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]]]) -> list[str]:
    """Differences between a submission's episodes and re-run outcomes ``{seed: {env: {split: rows}}}``."""
    problems = []
    for env_id, split, run, rerun in paired_runs(data, outcomes):
        for i, (a, b) in enumerate(zip(run["episodes"], rerun)):
            if (a["success"], a["length"]) != (b["success"], b["length"]) or abs(a["return"] - b["return"]) > 1e-9:
                problems.append(f"{env_id} {split} seed {run['training_seed']} episode {i} (reset seed {a['seed']}): "
                                f"submitted success={a['success']} length={a['length']} return={a['return']}, re-run "
                                f"success={b['success']} length={b['length']} return={b['return']}")
    return problems


# ----------------------------------------------------------------- claims outcomes cannot show
def _facts_source(spec: Any) -> Callable[[str, int], Mapping[str, Any]] | None:
    """``(env_id, training_seed) -> training facts`` of a spec whose agent is ours, or None.

    Ours: a reference agent, or a registered agent name of this project (:func:`.agents.is_ours`)
    whose factory has a ``training_facts`` attribute (the shipped baselines read their checkpoint's
    metadata). Neither a ``module:factory`` spec nor a name another package registers is imported
    here: that would run submitted code in the board's process, outside the sandbox.
    """
    if not isinstance(spec, str):
        return None
    if spec in REFERENCE_AGENTS:
        meta = REFERENCE_AGENTS[spec]
        return lambda env_id, seed: {"training_frames": meta["training_frames"], "encoder": meta["encoder"],
                                     "advice": meta["advice_budget"]}
    from langgoal_envs import agents

    if spec not in agents.registered_agents() or not agents.is_ours(spec):
        return None
    return getattr(agents.resolve_factory(spec), "training_facts", None)


def check_claims(data: Mapping[str, Any], spec: Any) -> tuple[list[str], dict[str, str]]:
    """Problems with, and the state of, each claim of :data:`.records.CLAIMS` against the agent's training facts.

    A claim is ``"checked"`` when the facts of every training seed agree with it, ``"claimed"`` when
    there are no facts to check it against (an outside agent; a learning curve's success values,
    which no checkpoint holds; an advice budget a checkpoint does not record). A claim the facts
    contradict is a problem: frames are the fewest of the seeds' (as ``langgoal_baselines.submit``
    writes them), and a curve cannot run past its seed's training.
    """
    claims = {c: "claimed" for c in records.CLAIMS}
    source = _facts_source(spec)
    if source is None:
        return [], claims
    meta = data["metadata"]
    seeds = meta["training_seeds"]
    facts = {(env_id, s): dict(source(env_id, s)) for env_id in data["results"] for s in seeds}
    problems = []
    frames = {k: f["training_frames"] for k, f in facts.items()}
    fewest = min(frames.values())
    if meta["training_frames"] != fewest:
        each = ", ".join(f"seed {s}: {min(n for (_, t), n in frames.items() if t == s):,}" for s in sorted(seeds))
        problems.append(f"metadata.training_frames: the submission claims {meta['training_frames']:,}; the agent "
                        f"{spec!r} was trained for {fewest:,} (the fewest of its training seeds: {each})")
    else:
        claims["training_frames"] = "checked"
    encoders = sorted({str(f["encoder"]) for f in facts.values()})
    if encoders != [meta["encoder"]]:
        problems.append(f"metadata.encoder: the submission claims {meta['encoder']!r}; the agent {spec!r} uses "
                        f"{' / '.join(map(repr, encoders))}")
    else:
        claims["encoder"] = "checked"
    advice = [f["advice"] for f in facts.values()]
    claimed = meta["advice_budget"]
    said = f"metadata.advice_budget: the submission claims {json.dumps(claimed)}"
    if all(a is None for a in advice):
        if claimed is None:
            claims["advice_budget"] = "checked"
        else:
            problems.append(f"{said}; the agent {spec!r} was trained without advice (null)")
    elif any(a is None for a in advice) or claimed is None:
        problems.append(f"{said}; the training seeds of the agent {spec!r} say {json.dumps(advice)} (true: advice, "
                        "its budget not recorded; null: none)")
    elif all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in advice):
        if all(math.isclose(a, claimed, abs_tol=1e-9) for a in advice):
            claims["advice_budget"] = "checked"
        else:
            problems.append(f"{said}; the agent {spec!r} was trained with {sorted(set(advice))}")
    for env_id, curves in data.get("learning_curves", {}).items():
        for curve in curves:
            known = frames.get((env_id, curve["training_seed"]))
            last = curve["points"][-1][0]
            if known is not None and last > known:
                problems.append(f"learning_curves[{env_id!r}] training seed {curve['training_seed']}: the curve runs "
                                f"to {last:,} frames; the agent was trained for {known:,}")
    return problems, claims


# ----------------------------------------------------------------- verify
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
    ``report`` gets that check's line. When both hold (and every claim the agent's training
    facts can check, :func:`check_claims`) and the file is a stored entry (or byte-identical to
    one), the entry's verification record gains these training seeds, signed with the board's
    key (:func:`.records.load_key`) when one is set. The agent runs as the entry says it ran:
    privileged (handed the env) only for an entry marked privileged, else in a worker process
    on observations only, sandboxed (:mod:`langgoal_envs.evaluation.sandbox`) unless it is one of ours or
    ``sandbox=False``; a privileged agent that is not ours is refused unless ``sandbox=False``
    (:class:`langgoal_envs.evaluation.sandbox.SandboxRefused`), and so is any agent that is not ours where bubblewrap is
    missing (:class:`langgoal_envs.evaluation.sandbox.SandboxUnavailable`). Each seed's bar names the entry and the seed;
    ``overall`` (a larger job's bar) moves with them.
    """
    problems, record, _ = verify_run(path, agent, Path(root), training_seeds=training_seeds, agent_kwargs=agent_kwargs,
                                     protocol=protocol, workers=workers, progress=progress, overall=overall, fresh=fresh,
                                     report=report, sandbox=sandbox)
    return problems, record


def verify_run(path: str | Path, agent: Any, root: Path, *, training_seeds: Sequence[int] | None,
            agent_kwargs: Mapping[str, Any] | None, protocol: Protocol, workers: Any, progress: bool,
            overall: Any, fresh: int | None = None, report: Callable[[str], None] | None = None,
            sandbox: bool = True) -> tuple[list[str], Path | None, Verification | None]:
    """:func:`verify`, also returning what this run established (the :class:`Verification` the page ``reproduce`` builds and ``review`` reports read)."""
    raw = submission.read_file(path)
    data = submission.loads(raw)
    submission.validate(data, protocol)
    meta = data["metadata"]
    declared = meta.get("agent_specs")
    if declared and isinstance(agent, str) and agent not in declared:
        raise ValueError(f"the submission declares the agent specs {declared}; verify it with one of them (got {agent!r})")
    seeds = list(meta["training_seeds"]) if training_seeds is None else [int(s) for s in training_seeds]
    unknown = sorted(set(seeds) - set(meta["training_seeds"]))
    if unknown:
        raise ValueError(f"training seeds {unknown} are not in the submission's {meta['training_seeds']}")
    key = records.load_key(root)  # a bad key setting is said before the run, not after it
    problems, claims = check_claims(data, agent)
    if problems:  # the agent's own facts contradict the file: no run can make it verify
        return problems, None, None
    envs = list(data["results"])
    name = meta["agent"]
    privileged = meta["privileged"]  # the agent runs as its entry says it ran
    common = {"agent_kwargs": agent_kwargs, "protocol": protocol, "workers": workers, "progress": progress,
              "overall": overall, "privileged": privileged,
              "sandbox": sandbox_for(agent, agent_kwargs, privileged=privileged, sandboxed=sandbox)}
    replay = Draw(meta.get("episode_secret"))
    fresh_draw = Draw.new(fresh=fresh_per_split(protocol, envs) if fresh is None else fresh)
    try:
        played = {s: run_protocol(agent, envs, "all", training_seed=s, draw=replay,
                                  label=f"verify {name}, training seed {s}", **common) for s in seeds}
        problems = compare(data, {s: p.outcomes for s, p in played.items()})
        if problems:
            return problems, None, None
        unseen = {s: run_protocol(agent, envs, "all", training_seed=s, draw=fresh_draw,
                                  label=f"verify {name}, training seed {s}, fresh episodes", **common).outcomes
                  for s in seeds}
    except PrivilegeError as err:
        return [f"the submission says privileged=false, so its agent plays unprivileged, and {err}"], None, None
    check = fresh_check(data, unseen)
    if report is not None:
        report(check.describe())
    if not check.passed:
        return [check.describe()], None, None
    done = Verification(tuple(sorted(seeds)), claims)
    if not (root / "submissions").is_dir():
        return [], None, done  # no board there: nothing to record
    with board_lock(root):
        return [], _record(raw, data, root, done, agent, key), done


def _record(raw: bytes, data: Mapping[str, Any], root: Path, done: Verification, agent: Any,
            key: records.Key | None) -> Path | None:
    """Add ``done`` to the verification record of the stored copy of ``raw`` (the caller holds the lock).

    Seeds of an older record are kept only when that record's signature checks under ``key`` (or both
    are unsigned); a record signed by a key holder is kept as it is by a run without the key; a record
    that already says everything is left byte for byte, so re-running the main job on an unchanged
    board leaves the checkout clean.
    """
    stored = _stored_copy(raw, data, root)
    if stored is None:
        return None
    digest = hashlib.sha256(raw).hexdigest()
    record_path = root / "verified" / stored.name
    name = agent if isinstance(agent, str) else getattr(agent, "__qualname__", repr(agent))
    earlier: set[int] = set()
    if record_path.exists():
        old = records.read(record_path)
        state = records.status(old, key, digest)
        if state == "no key":
            return record_path  # signed by a key holder: an unsigned run neither adds to it nor strips their signature
        if state == "signed" or (key is None and state == "unsigned"):
            earlier = set(old["training_seeds"])
            if set(done.seeds) <= earlier and old["agent"] == name and old["claims"] == dict(done.claims):
                return record_path  # nothing new to say
    record = records.make(stored.name, digest, earlier | set(done.seeds), name, done.claims,
                          dt.datetime.now(dt.timezone.utc).date().isoformat(), submission.package_versions(), key)
    return records.write(record_path, record)


# ----------------------------------------------------------------- reproduce
@dataclass(frozen=True)
class Reverification:
    """A trained entry ``reproduce`` re-verifies: the registered spec it runs, the stored file, its episodes."""

    spec: str
    stored: Path
    episodes: int


def reverify_plan(root: str | Path, env: str = "kgw", protocol: Protocol = PROTOCOL) -> tuple[list[Reverification], list[str]]:
    """The trained entries of ``env``'s suite that ``reproduce`` re-verifies, and why the others are skipped.

    An entry is re-verified when it has a verification record and a *registered* agent name to run:
    the first registered one among its declared ``agent_specs``, or, for an entry from before that
    field, the one its record names. A ``module:factory`` read from a file is never run (a person runs
    ``langgoal leaderboard verify --agent`` for those); reference agents have their own runs.
    A damaged record or submission stops the plan, named, before anything runs.
    """
    from langgoal_envs import agents

    root = Path(root)
    registered = agents.registered_agents()
    plan, skipped = [], []
    folder = root / "verified"
    for record_path in sorted(folder.glob("*.json")) if folder.is_dir() else ():
        rec = records.read(record_path)
        stored = root / "submissions" / record_path.name
        if not stored.exists():
            continue
        data = submission.load(stored)
        if not set(data["results"]) <= set(suite(env)):
            continue
        declared = data["metadata"].get("agent_specs")
        named = list(declared) if declared else [rec["agent"]]
        runnable = [s for s in named if s in registered and ":" not in s]
        if not runnable:
            whose = "the submission declares" if declared else "its record names"
            skipped.append(f"{stored.name}: not re-verified: {whose} {', '.join(map(repr, named))}, not a registered "
                           "agent name; reproduce runs only registered agents (verify it with `langgoal leaderboard "
                           "verify --agent SPEC`)")
            continue
        if runnable[0] in REFERENCE_AGENTS:
            continue  # the reference agents' own runs cover their entries
        plan.append(Reverification(runnable[0], stored, _episodes(data, protocol)))
    return plan, skipped


def reproduce(root: str | Path = "leaderboard", *, env: str = "kgw", protocol: Protocol = PROTOCOL,
              workers: int | None = None, progress: bool = True, log: Callable[[str], None] = print,
              sandbox: bool = True) -> Path:
    """Evaluate the reference agents on ``env``, submit (or confirm) and verify them, build the page.

    Entries verified earlier with a registered agent (the shipped baselines) whose envs lie in
    ``env`` are re-verified too (:func:`reverify_plan`), so their rows are re-scored on the
    protocol's episodes; one that is not ours runs sandboxed, as in :func:`verify` (``sandbox``).
    The page counts every entry this run verified as "verified here". A run that fails (a trained
    entry that no longer reproduces, a reference name taken by another file) does not stop the
    others: the page is built, then :class:`BoardError` lists what failed.
    """
    from tqdm.auto import tqdm

    from langgoal_envs.leaderboard import site

    root = Path(root)
    # The plan, said first: the reference agents' runs, then each trained entry's re-verification.
    trained, skipped = reverify_plan(root, env, protocol)
    per_suite = sum(protocol.n_episodes(e) for e in suite(env)) * len(SPLIT_NAMES)
    total = per_suite * len(REFERENCE_AGENTS) + sum(t.episodes for t in trained)
    log(f"reproduce on {env}: {len(REFERENCE_AGENTS)} reference agents ({', '.join(REFERENCE_AGENTS)}), then "
        f"{len(trained)} trained entries re-verified: {total:,} episodes in all")
    for note in skipped:
        log(note)
    here: dict[str, Verification] = {}
    failures: list[str] = []
    overall = tqdm(total=total, desc=f"reproduce {env}: all", unit="ep", disable=not progress, dynamic_ncols=True, position=0)
    try:
        _reproduce(root, env, protocol, workers, progress, log, trained, overall, here, failures, sandbox)
    finally:
        overall.close()
    index = site.build(root, protocol, verified_here=here)
    log(f"page: {index}")
    if failures:
        raise BoardError(f"{len(failures)} of the runs failed (the page {index} shows them unverified): " + "; ".join(failures))
    return index


def _episodes(data: Mapping[str, Any], protocol: Protocol) -> int:
    """Episodes a verification of every training seed of a submission plays: the replay, then the fresh ones."""
    fresh = fresh_per_split(protocol, list(data["results"]))
    return len(data["metadata"]["training_seeds"]) * sum((protocol.n_episodes(e) + fresh) * len(data["results"][e]["splits"])
                                                        for e in data["results"])


def _reproduce(root: Path, env: str, protocol: Protocol, workers: int | None, progress: bool, log: Callable[[str], None],
               trained: Sequence[Reverification], overall: Any, here: dict[str, Verification], failures: list[str],
               sandbox: bool = True) -> None:
    """The runs of :func:`reproduce`, in its plan's order, advancing its ``overall`` bar; fills ``here`` and ``failures``."""
    key = records.load_key(root)
    for spec, meta in REFERENCE_AGENTS.items():
        # One entry per agent and suite: "random" is the KGW suite's, "random (doom)" the Doom suite's.
        meta = dict(meta, agent=spec if env == DEFAULT_FAMILY else f"{spec} ({env})", agent_specs=[spec])
        stored = root / "submissions" / f"{slug(meta['agent'])}.json"  # entry_name of the data built below
        raw = submission.read_file(stored) if stored.exists() else b""
        old = submission.loads(raw) if raw else None
        if old is not None:
            submission.validate(old, protocol)
        # a stored entry is replayed in its own order (the public one for entries without a secret); a new one gets a secret
        draw = Draw(old["metadata"].get("episode_secret")) if old is not None else Draw.new()
        played = run_protocol(spec, env, "all", training_seed=0, protocol=protocol, workers=workers, progress=progress,
                              label=f"evaluate {meta['agent']}", overall=overall, draw=draw)
        meta = dict(meta, privileged=played.privileged, **({"episode_secret": draw.secret} if draw.secret else {}))
        data = submission.build(meta, {0: played.outcomes}, protocol=protocol)
        if old is not None:
            if submission.results_digest(old) != submission.results_digest(data) or set(old["results"]) != set(data["results"]):
                failures.append(f"{stored} holds other outcomes under the reference name {meta['agent']!r}, so {spec} "
                                "could not be stored: remove that file deliberately (reference names are reserved for "
                                "reproduce) and run it again")
                log(f"{spec}: FAILED: {failures[-1]}")
                continue
            if played.privileged and not old["metadata"]["privileged"]:
                failures.append(f"{stored} says privileged=false, but {spec} runs privileged (handed the env)")
                log(f"{spec}: FAILED: {failures[-1]}")
                continue
            # this run has just reproduced the stored outcomes: that is the verification, no second run needed
            problems, claims = check_claims(old, spec)
            if problems:
                failures.append(f"{stored}: {problems[0]}")
                log(f"{spec}: FAILED: {failures[-1]}")
                continue
            done = Verification((0,), claims)
            with board_lock(root):
                record = _record(raw, old, root, done, spec, key)
            here[stored.stem] = done
            log(f"{spec}: {stored} already holds these outcomes: verified ({record})")
            continue
        raw = submission.dumps(data)
        try:
            with board_lock(root):
                stored = _store(raw, data, root / "submissions", reference=True)
        except BoardError as err:  # e.g. another entry holds these outcomes already
            failures.append(f"{spec} could not be stored: {err}")
            log(f"{spec}: FAILED: {failures[-1]}")
            continue
        log(f"{spec}: submitted {stored}")
        overall.total += _episodes(data, protocol)  # a new entry is verified by a second run
        overall.refresh()
        _reverify(Reverification(spec, stored, 0), root, protocol, workers, progress, log, overall, here, failures)
    # Trained entries (e.g. the shipped ACTRCE-DQN checkpoints): re-run each, so the main job scores
    # them on the protocol's episodes again (sandboxed where the agent is not ours).
    for item in trained:
        _reverify(item, root, protocol, workers, progress, log, overall, here, failures, sandbox)


def _reverify(item: Reverification, root: Path, protocol: Protocol, workers: int | None, progress: bool,
              log: Callable[[str], None], overall: Any, here: dict[str, Verification], failures: list[str],
              sandbox: bool = True) -> None:
    """Verify one stored entry with its spec; a success goes into ``here``, a failure into ``failures``."""
    try:
        problems, record, done = verify_run(item.stored, item.spec, root, training_seeds=None, agent_kwargs=None,
                                            protocol=protocol, workers=workers, progress=progress, overall=overall,
                                            report=lambda line: log(f"{item.spec}: {line}"), sandbox=sandbox)
    except (OSError, ValueError, RuntimeError) as err:  # e.g. no shipped checkpoint for a seed the entry claims
        problems, record, done = [f"{type(err).__name__}: {err}"], None, None
    if problems or done is None:
        failures.append(f"{item.stored.name} does not reproduce with agent {item.spec!r}: {problems[0]}")
        log(f"{item.spec}: FAILED: {failures[-1]}")
        return
    here[item.stored.stem] = done
    log(f"{item.spec}: {item.stored.name} verified ({record})")
