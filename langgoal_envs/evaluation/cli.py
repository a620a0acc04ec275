"""``langgoal evaluate``: score an agent on the protocol's episodes and write a submission.

::

    langgoal evaluate --agent oracle --env kgw --split all --out oracle.json
    langgoal evaluate --agent my_pkg.agents:make --agent-arg checkpoint=run0.pt --env LangGoal/KGW-Compose-v0 --split test

``--env`` takes an env id, a suite (``kgw``, ``doom``, ``all``) or a comma
list; ``--split`` ``all``, one split or a comma list. A table of results is
printed; ``--out`` (needs ``--split all``) writes a leaderboard submission,
with the metadata from the flags below (``--training-seed`` repeated gives
one run per seed, each from a fresh agent built with that seed).
``--ray`` plays the episodes as Ray tasks on a local Ray, ``--ray ADDRESS`` on
that cluster (needs the ``ray`` extra); the outcomes are the local run's.
Every run plays the episodes in an order, and with agent seeds, derived from a
new secret the agent never sees (``--out`` stores it in the submission, so
``verify`` replays the same episodes); ``--episode-secret`` replays a run's.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from langgoal_envs.language.base import SPLIT_NAMES


def parse_agent_args(items: list[str]) -> dict[str, Any]:
    """``["k=v", ...]`` -> kwargs; each value parsed as JSON when it is JSON, else kept as a string."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"--agent-arg {item!r}; expected KEY=VALUE with KEY a Python identifier")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


RAY_HELP = ("play the episodes as Ray tasks: on a Ray started here without ADDRESS, else on the cluster at ADDRESS "
            "(auto, HOST:6379, ray://HOST:10001); needs the ray extra; excludes --workers")


def add_backend_flags(p: argparse.ArgumentParser) -> None:
    """``--workers N`` (local processes) and ``--ray [ADDRESS]`` (a Ray cluster), one or the other."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="processes (default: 1 for KGW only, else every CPU)")
    g.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS", help=RAY_HELP)


def backend(args: argparse.Namespace) -> Any:
    """What ``workers=`` of the runner gets from the flags: an int, None, or a Ray cluster (Ray checked now)."""
    if args.ray is None:
        return args.workers
    from langgoal_envs.evaluation.ray_backend import RayCluster, import_ray

    import_ray()  # a missing extra is said before anything runs
    return RayCluster(address=args.ray or None)


def _advice(text: str) -> float | None:
    if text.lower() == "none":
        return None
    return float(text)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="langgoal evaluate", description=__doc__.split("\n\n")[0])
    p.add_argument("--agent", required=True, help="registered name (random, oracle, ...), module:factory (found from the current folder too) "
                   "or path/to/file.py:factory")
    p.add_argument("--agent-arg", action="append", default=[], metavar="KEY=VALUE", help="keyword for the factory (JSON value or string)")
    p.add_argument("--env", default="kgw", help="env id, suite (kgw, doom, all) or comma list (default: %(default)s)")
    p.add_argument("--split", default="all", help=f"all or from {', '.join(SPLIT_NAMES)} (default: %(default)s)")
    p.add_argument("--out", help="write a leaderboard submission here (refuses to overwrite)")
    p.add_argument("--training-seed", type=int, action="append", help="training seed(s); one run each (default: 0)")
    p.add_argument("--episode-secret", metavar="HEX",
                   help="play the episodes in the order of this secret (64 hex digits, a submission's "
                        "metadata.episode_secret) instead of a new one; a secret you choose is one your agent may "
                        "know, which is why verify also plays fresh episodes")
    add_backend_flags(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    g = p.add_argument_group("submission metadata")
    g.add_argument("--name", help="agent name on the page (default: the spec)")
    g.add_argument("--authors", nargs="+", default=["anonymous"])
    g.add_argument("--description", default="")
    g.add_argument("--url", help="http(s) link to the paper or code")
    g.add_argument("--code-commit", help="default: git rev-parse HEAD of the current folder")
    g.add_argument("--training-frames", type=int, default=0)
    g.add_argument("--advice-budget", type=_advice, default=None, help="fraction of frames with advice, or none")
    g.add_argument("--encoder", default="none")
    g.add_argument("--privileged", action="store_true",
                   help="run the agent privileged: in this process, handed the env (bind); the submission is marked "
                        "so (the oracle is privileged anyway; any other agent plays from a process of its own that "
                        "gets only observations)")
    return p


def _metadata(args: argparse.Namespace) -> dict[str, Any]:
    """The submission metadata the flags give (``privileged`` aside: that is known after the run)."""
    from langgoal_envs.evaluation.submission import AGENT_SPEC

    meta: dict[str, Any] = {
        "agent": args.name or args.agent,
        "description": args.description,
        "authors": args.authors,
        "training_frames": args.training_frames,
        "advice_budget": args.advice_budget,
        "encoder": args.encoder,
    }
    if args.url:
        meta["url"] = args.url
    if args.code_commit:
        meta["code_commit"] = args.code_commit
    if AGENT_SPEC.match(args.agent) and not args.agent_arg:
        meta["agent_specs"] = [args.agent]  # what verify may run for it (a spec with --agent-arg needs them too: not one)
    return meta


def main(argv: list[str] | None = None) -> int:
    """Run ``langgoal evaluate``; returns the exit status."""
    args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    from langgoal_envs.evaluation import metrics, submission
    from langgoal_envs.evaluation.protocol import Draw, env_facts, split_list
    from langgoal_envs.evaluation.runner import backend_package_versions, run_protocol

    try:
        splits = split_list(args.split)
        if args.out and splits != SPLIT_NAMES:
            raise ValueError(f"--out writes a submission, which needs every split; use --split all (got {args.split!r})")
        kwargs = parse_agent_args(args.agent_arg)
        seeds = args.training_seed or [0]
        if args.out:  # the metadata flags are checked now, not after the whole evaluation has run
            meta = _metadata(args)
            submission.validate_metadata(submission.complete_metadata(dict(meta, privileged=args.privileged), seeds))
        workers = backend(args)
        draw = Draw.new() if args.episode_secret is None else Draw(args.episode_secret)
        played = {s: run_protocol(args.agent, args.env, splits, training_seed=s, agent_kwargs=kwargs,
                                  workers=workers, progress=not args.no_progress, privileged=args.privileged or None,
                                  draw=draw)
                  for s in seeds}
        runs = {s: p.outcomes for s, p in played.items()}
        print(f"{'env':<30} {'split':<10} {'seed':>4} {'success':>8} {'95% Wilson':>16} {'length':>7} {'CSR area':>8}")
        for s, outcomes in runs.items():
            for env_id, by_split in outcomes.items():
                for split, rows in by_split.items():
                    m = metrics.summarize([r["success"] for r in rows], [r["length"] for r in rows], env_facts(env_id).max_steps)
                    lo, hi = m["success_ci"]
                    print(f"{env_id:<30} {split:<10} {s:>4} {m['success_rate']:8.3f}   [{lo:.3f}, {hi:.3f}] "
                          f"{m['mean_length']:7.2f} {m['csr_area']:8.3f}")
        if args.out:
            meta["privileged"] = any(p.privileged for p in played.values())  # how it ran
            meta["episode_secret"] = draw.secret  # told only now the runs are over
            if args.ray is not None:
                meta["package_versions"] = backend_package_versions(workers)  # names the backend: ray
            data = submission.build(meta, runs)
            print(f"wrote {submission.write(args.out, data)}")
            if data["metadata"]["code_commit"] == "unknown":
                print("note: code_commit is 'unknown': the current folder is not a git checkout (or git is missing); "
                      "pass --code-commit HASH to name the code that trained the agent", file=sys.stderr)
    except (ValueError, TypeError, RuntimeError, OSError, ImportError) as err:
        print(f"langgoal evaluate: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
