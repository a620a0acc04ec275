"""End of a run: score trained agents with the evaluation protocol and write a leaderboard submission.

:func:`submit_runs` takes one run folder per training seed (same env, algo
and encoder), evaluates each final ``agent.pt`` on every split of the
protocol (``langgoal_envs.evaluation``) and writes one submission file with
the runs' learning curves (MT evaluation success against frames).

Splits a one-hot agent cannot read (held-out or synonym instructions) are
not guessed at: such an agent raises
:class:`~langgoal_baselines.encoders.UnseenInstructionError`, and
:func:`submit_runs` then reports those splits as unsupported in
``final_eval.json`` and writes no submission (the protocol needs every split).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from langgoal_baselines.agent import QAgent, load_agent
from langgoal_baselines.encoders import UnseenInstructionError
from langgoal_baselines.plots import curve_points

AGENT_NAMES = {"actrce": "ACTRCE-DQN", "actrce-minus": "ACTRCE-minus DQN", "pessimistic": "Pessimistic-DQN", "dqn": "DQN",
               "a3c": "GA-A3C", "actrce-seen": "ACTRCE-seen DQN"}
#: Algorithms that take no advice (their submissions have no advice budget).
NO_ADVICE = ("dqn", "a3c")
#: Config fields that are not the agent's settings: what the run is, its length, its logging, evaluation and
#: checkpoint schedule and how it ran (A3C's worker count is in the description), or settings the
#: name and description state in their own words (advice budget, frame size, pre-training).
NOT_SETTINGS = ("env_id", "algo", "encoder", "total_frames", "seed", "eval_every", "eval_episodes", "log_every",
                "checkpoint_every", "threads", "init_from", "learn", "workers", "advice_fraction", "frame")
#: Changed settings that also go into the entry's name, so that these variants of an agent never share one.
#: (``stored_copies`` differs from its default only as ``advice``; the words are short, as names have 64 characters.)
IN_NAME = {"train_every": "update every {}", "optimizer": "{}", "stored_copies": "no played copy"}


class RunAgents:
    """Agent factory for the protocol: ``training_seed`` -> that seed's trained agent (picklable)."""

    def __init__(self, paths: dict[int, str]) -> None:
        self.paths = dict(paths)

    def __call__(self, training_seed: int) -> QAgent:
        return load_agent(self.paths[int(training_seed)])


def learning_curve(run_dir: Path) -> list[tuple[int, float]]:
    """``[(frames, MT success), ...]`` from a run's ``eval.csv``."""
    return sorted(dict(curve_points(run_dir)[0]).items())  # one point per frame count (the latest)


def changed_settings(config: dict[str, Any]) -> dict[str, Any]:
    """The run's settings that differ from what ``langgoal-train`` uses on its env when no flag is given.

    DQN's defaults are the env family's preset (:func:`~langgoal_baselines.dqn.config_for`; on ViZDoom the
    target sync derived from the run's own ``train_every`` counts as a default), A3C's its ``Config``.
    Fields in :data:`NOT_SETTINGS` and fields an older run's ``config.json`` lacks are left out.
    """
    from dataclasses import asdict

    from langgoal_baselines import a3c, dqn

    env_id, algo = config["env_id"], config["algo"]
    if algo == "a3c":
        defaults = asdict(a3c.Config(env_id=env_id))
    else:
        defaults = asdict(dqn.config_for(env_id, algo=algo))
        # the target sync follows the schedule: the one the run's own train_every gives is its default
        every = config.get("train_every", defaults["train_every"])
        defaults["target_sync_frames"] = dqn.config_for(env_id, algo=algo, train_every=every).target_sync_frames
    return {k: v for k, v in config.items() if k in defaults and k not in NOT_SETTINGS and v != defaults[k]}


def settings_flags(changed: dict[str, Any]) -> str:
    """``changed`` settings as the ``langgoal-train`` flags that give them: ``--train-every 16, --optimizer sgd``."""
    return ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in changed.items())


def pretraining(config: dict[str, Any]) -> dict[str, Any] | None:
    """``{"algo", "frames"}`` of the agent a run started from (``init_from``), or None for a run from scratch."""
    if not config.get("init_from"):
        return None
    from langgoal_baselines.checkpoints import load_checkpoint

    meta = load_checkpoint(config["init_from"])["metadata"]
    return {"algo": meta["algo"], "frames": int(meta["frames"])}


#: Who the shipped entries are by; a run submitted under another ``name`` should name its own authors.
OUR_AUTHORS = ("LangGoal baselines",)


def check_entry_label(name: str | None, authors: Sequence[str] | None) -> None:
    """Refuse, before any training or evaluation, an entry name or author list the leaderboard would refuse.

    Raises:
        ValueError: naming the bad value and the rule (1-64 characters, the page's name rules; 1-20 authors
            of 1-100 visible characters).
    """
    from langgoal_envs.evaluation import names

    if name is not None:
        problem = (f"has {len(name)} characters; allowed 1-64" if not 1 <= len(name) <= 64 else names.name_problem(name))
        if problem:
            raise ValueError(f"--name {name!r} {problem}")
    if authors is not None:
        if not 1 <= len(authors) <= 20:
            raise ValueError(f"--authors names {len(authors)} authors; allowed 1-20")
        for a in authors:
            problem = f"has {len(a)} characters; allowed 1-100" if not 1 <= len(a) <= 100 else names.text_problem(a)
            if problem:
                raise ValueError(f"--authors {a!r} {problem}")


def submit_runs(run_dirs: Sequence[str | Path], out: str | Path | None = None, workers: int = 1, progress: bool = False,
                overwrite: bool = False, protocol: Any = None, name: str | None = None,
                authors: Sequence[str] | None = None) -> dict[str, Any]:
    """Evaluate the runs' final agents with the protocol and write a submission; returns ``{"path", "summary"}``.

    ``protocol`` defaults to the official one (``langgoal_envs.evaluation.PROTOCOL``). ``name`` and
    ``authors`` label the entry (default: the reference agents' name for these settings and
    :data:`OUR_AUTHORS`, which the leaderboard already holds: a run of one's own needs its own name).
    """
    from langgoal_envs.evaluation import PROTOCOL, evaluate_submission

    check_entry_label(name, authors)
    protocol = protocol or PROTOCOL
    runs = [Path(r) for r in run_dirs]
    configs = [json.loads((r / "config.json").read_text()) for r in runs]
    first = configs[0]
    changed = changed_settings(first)
    for cfg in configs[1:]:
        for key in ("env_id", "algo", "encoder", "advice_fraction", "frame"):
            if cfg.get(key) != first.get(key):
                raise ValueError(f"runs differ in {key}: {first.get(key)!r} vs {cfg.get(key)!r}; one submission holds one agent")
        other = changed_settings(cfg)
        if other != changed:
            raise ValueError(f"runs differ in their settings: {settings_flags(changed) or 'defaults'} vs "
                             f"{settings_flags(other) or 'defaults'}; one submission holds one agent")
    pre = [pretraining(c) for c in configs]
    if any((p or {}).get("algo") != (pre[0] or {}).get("algo") for p in pre[1:]):
        raise ValueError(f"runs differ in pre-training: {pre}; one submission holds one agent")
    seeds = [int(c["seed"]) for c in configs]
    summaries = [json.loads((r / "summary.json").read_text()) for r in runs]
    counts = [int(s["frames"]) for s in summaries]
    frames = min(counts)  # the shortest seed's: an entry never claims frames a seed lacks
    # seeds stopped at different frames say so, so the longer seeds' outcomes are not read as the shortest's
    trained = (f"{frames:,} frames" if len(set(counts)) == 1 else
               f"{' / '.join(f'{n:,}' for n in counts)} frames (training seeds {' / '.join(map(str, seeds))})")
    env_id, algo, encoder = first["env_id"], first["algo"], first["encoder"]
    budget = None if algo in NO_ADVICE else float(first["advice_fraction"])
    # One submission per env and agent: the env (and an advice budget under 1, and pre-training)
    # is part of the name, so entries never collide.
    partial = f", advice {budget:g}" if budget is not None and budget < 1.0 else ""
    for key, label in IN_NAME.items():
        if key in changed:
            partial += ", " + label.format(changed[key])
    if first.get("frame"):
        partial += f", {first['frame']} frames"  # the agent's own frame size is part of what it is
    if pre[0]:
        partial += f", after {pre[0]['algo']}"  # pre-training (the description says more)
    name = name or f"{AGENT_NAMES[algo]} ({encoder}, {env_id.split('/')[-1]}{partial})"
    pre_frames = min(p["frames"] for p in pre) if pre[0] else 0  # like the runs' frames: the shortest seed's
    meta = {
        "agent": name,
        "description": f"langgoal_baselines {algo}/{encoder}, {trained}, langgoal-train defaults"
                       + (f" but {settings_flags(changed)}" if changed else "")
                       + (f", {first['workers']} workers" if algo == "a3c" else "")
                       + (f", frames shrunk to {first['frame']} in the agent" if first.get("frame") else "")
                       + (f", advice in the first {budget:.0%} of frames" if budget is not None else "")
                       + (f", started from {pre_frames:,} frames of {pre[0]['algo']} pre-training (counted in training_frames)"
                          if pre[0] else ""),
        "authors": list(authors or OUR_AUTHORS),
        "training_frames": int(frames) + pre_frames,
        "advice_budget": budget,
        "encoder": encoder,
    }
    out = Path(out) if out else runs[0] / f"submission-{env_id.split('/')[-1]}-{algo}-{encoder}.json"
    if overwrite and out.exists():
        out.unlink()
    curves = {env_id: {s: learning_curve(r) for s, r in zip(seeds, runs)}}
    factory = RunAgents({s: str(r / "agent.pt") for s, r in zip(seeds, runs)})
    try:
        data = evaluate_submission(factory, out, metadata=meta, training_seeds=seeds, env=[env_id],
                                   learning_curves=curves, workers=workers, progress=progress, protocol=protocol)
    except UnseenInstructionError as e:
        # no guessing: score what the agent can read (the MT split) and name the rest unsupported
        from langgoal_envs.evaluation import evaluate

        mt = {s: evaluate(factory, [env_id], "train", training_seed=s, protocol=protocol, workers=workers,
                          progress=progress)[env_id]["train"]
              for s in seeds}
        report = {
            "path": None,
            "unsupported": str(e),
            "summary": {"train": {"success_rate": {s: sum(r["success"] for r in rows) / len(rows) for s, rows in mt.items()}}},
        }
        (runs[0] / "final_eval.json").write_text(json.dumps(report, indent=1))
        return report
    summary = {
        split: {"success_rate": {r["training_seed"]: r["summary"]["success_rate"] for r in block["runs"]},
                "success_iqm": block["aggregate"]["success_iqm"]}
        for split, block in data["results"][env_id]["splits"].items()
    }
    report = {"path": str(out), "summary": summary}
    (runs[0] / "final_eval.json").write_text(json.dumps(report, indent=1, default=str))
    return report


def submit_run(run_dir: str | Path, progress: bool = False, name: str | None = None,
               authors: Sequence[str] | None = None) -> dict[str, Any]:
    """The submission of a single run (one training seed); ``progress`` shows the protocol's episodes as they finish."""
    return submit_runs([run_dir], overwrite=True, progress=progress, name=name, authors=authors)
