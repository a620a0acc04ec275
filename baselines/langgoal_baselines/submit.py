"""End of a run: score trained agents with the evaluation protocol and write a leaderboard submission.

:func:`submit_runs` takes one run folder per training seed (same env, algorithm,
teachers and encoder), evaluates each final ``agent.pt`` on every split of the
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

#: Config fields that are not the agent's settings but are compared between the seeds of one submission.
SAME_ACROSS_SEEDS = ("env_id", "algo", "teachers", "encoder", "advice_fraction", "frame")


def saved_config(config: dict[str, Any]) -> Any:
    """The Config of a run folder's ``config.json`` contents, through the registry (older forms too)."""
    from langgoal_baselines import algorithms

    algorithm, _ = algorithms.resolve(config["algo"], config.get("teachers"))
    return algorithm.config_class().from_saved(config)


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

    The defaults are the algorithm's Config for the env's preset (``TrainConfig.env_defaults``: on ViZDoom the
    DQN target sync derived from the run's own ``train_every`` counts as a default). Fields that are not the
    agent's settings (``hp(setting=False)``: what the run is, its length, schedules, how it ran; the advice
    budget and frame size, which name and description state in their own words) and fields an older run's
    ``config.json`` lacks are left out.
    """
    cls = type(saved_config(config))
    defaults, settings = cls.env_defaults(config), set(cls.settings())
    return {k: v for k, v in config.items() if k in settings and v != defaults[k]}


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


def entry_name_problem(name: str) -> str | None:
    """What the leaderboard refuses in an entry name (1-64 characters, the page's name rules), or None."""
    from langgoal_envs.evaluation import names

    return f"has {len(name)} characters; allowed 1-64" if not 1 <= len(name) <= 64 else names.name_problem(name)


def check_entry_label(name: str | None, authors: Sequence[str] | None) -> None:
    """Refuse, before any training or evaluation, an entry name or author list the leaderboard would refuse.

    Raises:
        ValueError: naming the bad value and the rule (1-64 characters, the page's name rules; 1-20 authors
            of 1-100 visible characters).
    """
    from langgoal_envs.evaluation import names

    if name is not None:
        problem = entry_name_problem(name)
        if problem:
            raise ValueError(f"--name {name!r} {problem}")
    if authors is not None:
        if not 1 <= len(authors) <= 20:
            raise ValueError(f"--authors names {len(authors)} authors; allowed 1-20")
        for a in authors:
            problem = f"has {len(a)} characters; allowed 1-100" if not 1 <= len(a) <= 100 else names.text_problem(a)
            if problem:
                raise ValueError(f"--authors {a!r} {problem}")


def planned_entry_name(cfg: Any) -> str:
    """The entry name a run of ``cfg`` is submitted under when no ``--name`` is given (what :func:`entry_metadata` makes)."""
    from dataclasses import asdict

    config = json.loads(json.dumps(asdict(cfg)))  # as config.json holds it, which the submission reads
    return entry_metadata(saved_config(config), changed_settings(config), pretraining(config), [0], [cfg.seed])["agent"]


def one_agent(configs: Sequence[dict[str, Any]]) -> tuple[Any, dict[str, Any]]:
    """The first run's Config and :func:`changed_settings`, after checking that every run trained the same agent.

    Raises:
        ValueError: naming what the runs differ in (env, label, encoder, advice budget, frame size, settings).
    """
    cfgs = [saved_config(c) for c in configs]
    changed = changed_settings(configs[0])
    for cfg, raw in zip(cfgs[1:], configs[1:]):
        for key in SAME_ACROSS_SEEDS:
            mine, first = getattr(cfg, key, None), getattr(cfgs[0], key, None)
            if mine != first:
                raise ValueError(f"runs differ in {key}: {first!r} vs {mine!r}; one submission holds one agent")
        other = changed_settings(raw)
        if other != changed:
            raise ValueError(f"runs differ in their settings: {settings_flags(changed) or 'defaults'} vs "
                             f"{settings_flags(other) or 'defaults'}; one submission holds one agent")
    return cfgs[0], changed


def entry_metadata(cfg: Any, changed: dict[str, Any], pre: dict[str, Any] | None, counts: Sequence[int],
                   seeds: Sequence[int], name: str | None = None, authors: Sequence[str] | None = None) -> dict[str, Any]:
    """The submission's metadata: name, description, authors, training frames, advice budget, encoder.

    The name is the algorithm's display name (the registry's, for its teachers) with the encoder and
    the env, plus every part that makes it another agent: an advice budget under 1, the changed
    settings a Config field names (``hp(in_name=...)``), the frame size, pre-training; so entries
    never collide. ``counts``: each seed's frames (the entry claims the fewest); ``pre``: :func:`pretraining`.
    """
    from langgoal_baselines import algorithms

    algorithm = algorithms.ALGORITHMS[cfg.algo]
    frames = min(counts)  # the shortest seed's: an entry never claims frames a seed lacks
    # seeds stopped at different frames say so, so the longer seeds' outcomes are not read as the shortest's
    trained = (f"{frames:,} frames" if len(set(counts)) == 1 else
               f"{' / '.join(f'{n:,}' for n in counts)} frames (training seeds {' / '.join(map(str, seeds))})")
    budget = None if cfg.teachers == algorithms.NO_TEACHERS else float(cfg.advice_fraction)
    partial = f", advice {budget:g}" if budget is not None and budget < 1.0 else ""
    for key, words in type(cfg).in_name().items():
        if key in changed:
            partial += ", " + words.format(changed[key])
    if cfg.frame:
        partial += f", {cfg.frame} frames"  # the agent's own frame size is part of what it is
    if pre:
        partial += f", after {pre['algo']}"  # pre-training (the description says more)
    pre_frames = pre["frames"] if pre else 0
    return {
        "agent": name or f"{algorithm.display_name(cfg.teachers)} ({cfg.encoder}, {cfg.env_id.split('/')[-1]}{partial})",
        "description": f"langgoal_baselines {cfg.label}/{cfg.encoder}, {trained}, langgoal-train defaults"
                       + (f" but {settings_flags(changed)}" if changed else "")
                       + (f", {cfg.workers} workers" if hasattr(cfg, "workers") else "")
                       + (f", frames shrunk to {cfg.frame} in the agent" if cfg.frame else "")
                       + (f", advice in the first {budget:.0%} of frames" if budget is not None else "")
                       + (f", started from {pre_frames:,} frames of {pre['algo']} pre-training (counted in training_frames)"
                          if pre else ""),
        "authors": list(authors or OUR_AUTHORS),
        "training_frames": int(frames) + pre_frames,
        "advice_budget": budget,
        "encoder": cfg.encoder,
    }


def shared_pretraining(configs: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The pre-training of the runs of one submission (:func:`pretraining`), or None; runs that differ are refused.

    Like the runs' frames, the frames are the shortest seed's.
    """
    pre = [pretraining(c) for c in configs]
    if any((p or {}).get("algo") != (pre[0] or {}).get("algo") for p in pre[1:]):
        raise ValueError(f"runs differ in pre-training: {pre}; one submission holds one agent")
    return {"algo": pre[0]["algo"], "frames": min(p["frames"] for p in pre)} if pre[0] else None


def split_summary(data: dict[str, Any], env_id: str) -> dict[str, Any]:
    """Per split of a submission's ``env_id``: each training seed's success rate and their IQM (``final_eval.json``)."""
    return {
        split: {"success_rate": {r["training_seed"]: r["summary"]["success_rate"] for r in block["runs"]},
                "success_iqm": block["aggregate"]["success_iqm"]}
        for split, block in data["results"][env_id]["splits"].items()
    }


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
    cfg, changed = one_agent(configs)
    seeds = [int(c["seed"]) for c in configs]
    counts = [int(json.loads((r / "summary.json").read_text())["frames"]) for r in runs]
    meta = entry_metadata(cfg, changed, shared_pretraining(configs), counts, seeds, name, authors)
    env_id = cfg.env_id
    out = Path(out) if out else runs[0] / f"submission-{env_id.split('/')[-1]}-{cfg.label}-{cfg.encoder}.json"
    if overwrite and out.exists():
        out.unlink()
    curves = {env_id: {s: learning_curve(r) for s, r in zip(seeds, runs)}}
    factory = RunAgents({s: str(r / "agent.pt") for s, r in zip(seeds, runs)})
    try:
        data = evaluate_submission(factory, out, metadata=meta, training_seeds=seeds, env=[env_id],
                                   learning_curves=curves, workers=workers, progress=progress, protocol=protocol)
    except UnseenInstructionError as e:
        report = mt_only_report(factory, env_id, seeds, str(e), protocol, workers, progress)
        (runs[0] / "final_eval.json").write_text(json.dumps(report, indent=1))
        return report
    report = {"path": str(out), "summary": split_summary(data, env_id)}
    (runs[0] / "final_eval.json").write_text(json.dumps(report, indent=1, default=str))
    return report


def mt_only_report(factory: RunAgents, env_id: str, seeds: Sequence[int], unsupported: str, protocol: Any, workers: int,
                   progress: bool) -> dict[str, Any]:
    """For agents that cannot read every split: no guessing, the MT split's score and the rest named unsupported."""
    from langgoal_envs.evaluation import evaluate

    mt = {s: evaluate(factory, [env_id], "train", training_seed=s, protocol=protocol, workers=workers,
                      progress=progress)[env_id]["train"]
          for s in seeds}
    return {
        "path": None,
        "unsupported": unsupported,
        "summary": {"train": {"success_rate": {s: sum(r["success"] for r in rows) / len(rows) for s, rows in mt.items()}}},
    }


def submit_run(run_dir: str | Path, progress: bool = False, name: str | None = None,
               authors: Sequence[str] | None = None) -> dict[str, Any]:
    """The submission of a single run (one training seed); ``progress`` shows the protocol's episodes as they finish."""
    return submit_runs([run_dir], overwrite=True, progress=progress, name=name, authors=authors)
