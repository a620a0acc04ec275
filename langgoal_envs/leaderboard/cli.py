"""``langgoal leaderboard``: submit, verify, build, reproduce.

::

    langgoal leaderboard submit FILE                 # validate, store under leaderboard/submissions/
    langgoal leaderboard verify FILE --agent SPEC    # re-run the agent (and fresh episodes), mark the entry verified if it matches
    langgoal leaderboard build                       # write leaderboard/index.html and its pictures
    langgoal leaderboard review FILE... [--agent SPEC] [--comment report.md]   # a pull request's check
    langgoal leaderboard reproduce [--env kgw]       # random + oracle (+ verified trained agents) on a suite, build

``--root DIR`` (default ``leaderboard``) picks the board's folder. ``verify`` and
``reproduce`` take ``--workers N`` (local processes) or ``--ray [ADDRESS]`` (Ray
tasks, see ``langgoal evaluate``), and run an agent that is not LangGoal's own in a
bubblewrap sandbox (``langgoal_envs/evaluation/sandbox.py``) unless ``--no-sandbox``.
``verify`` signs its record, and ``build`` checks records, with the key in
``LANGGOAL_BOARD_KEY`` or the file ``LANGGOAL_BOARD_KEY_FILE`` names
(:mod:`langgoal_envs.leaderboard.records`); without one, records are written unsigned
and count only on a page whose own run verified them (``reproduce``).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from langgoal_envs.evaluation.cli import add_backend_flags, backend, parse_agent_args
from langgoal_envs.extras import missing_extra

NO_SANDBOX_HELP = ("run an agent that is not LangGoal's own without the bubblewrap sandbox (it then reads and writes "
                   "what you can and reaches the network); needed where bwrap is missing, and for a privileged one")
#: What the ``leaderboard`` extra installs (pictures, intervals): a missing one is named with its install command.
LEADERBOARD_MODULES = frozenset({"matplotlib", "rliable", "pandas", "scipy", "arch"})


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="langgoal leaderboard", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("--root", default="leaderboard", help="leaderboard folder (default: %(default)s)")

    q = sub.add_parser("submit", help="validate a submission and store it (never overwrites)")
    q.add_argument("file")
    common(q)
    q = sub.add_parser("verify", help="re-run an agent on a submission's episodes; mark it verified if all match")
    q.add_argument("file")
    q.add_argument("--agent", required=True, help="registered name, module:factory or path/to/file.py:factory")
    q.add_argument("--agent-arg", action="append", default=[], metavar="KEY=VALUE", help="keyword for the factory (JSON value or string)")
    q.add_argument("--training-seed", type=int, action="append", help="verify only these training seeds (default: all)")
    add_backend_flags(q)
    q.add_argument("--no-progress", action="store_true")
    q.add_argument("--no-sandbox", action="store_true", help=NO_SANDBOX_HELP)
    common(q)
    q = sub.add_parser("build", help="write the static page from the submissions")
    common(q)
    q = sub.add_parser("review", help="what a pull request gets: validate and store, verify (sandboxed), build, "
                                      "write a Markdown report; exit 0 only if every file verified")
    q.add_argument("files", nargs="+", metavar="FILE")
    q.add_argument("--agent", help="spec for every file (default: <root>/agents/<entry>/agent.py:make, else the "
                                   "entry's one registered agent_specs name)")
    q.add_argument("--agent-arg", action="append", default=[], metavar="KEY=VALUE", help="keyword for the factory (JSON value or string)")
    q.add_argument("--comment", metavar="PATH", help="write the Markdown report here too (refuses to overwrite)")
    add_backend_flags(q)
    q.add_argument("--no-progress", action="store_true")
    q.add_argument("--no-sandbox", action="store_true", help=NO_SANDBOX_HELP)
    common(q)
    q = sub.add_parser("reproduce", help="evaluate random and oracle on the KGW suite, submit and verify them, re-verify trained entries, build")
    q.add_argument("--env", default="kgw", help="suite or env ids to reproduce on (default: %(default)s)")
    add_backend_flags(q)
    q.add_argument("--no-progress", action="store_true")
    q.add_argument("--no-sandbox", action="store_true", help=NO_SANDBOX_HELP)
    common(q)
    return p


def _signed(record: Path, root: str) -> str:
    """How the record just written is signed, in words (what a page built without the key makes of it)."""
    from langgoal_envs.leaderboard import records

    key = records.load_key(root)
    state = records.status(records.read(record), key)
    if state == "signed":
        return f"signed with key {key.id}"
    if state == "no key":
        return "kept as a key holder signed it; this run had no key to add to it"
    return (f"unsigned: set {records.KEY_ENV} or {records.KEY_FILE_ENV} to sign it; an unsigned record counts only on a "
            "page built by the run that verified it")


def main(argv: list[str] | None = None) -> int:
    """Run ``langgoal leaderboard ...``; returns the exit status."""
    args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    from langgoal_envs.leaderboard import board, site
    from langgoal_envs.evaluation.submission import SubmissionError

    try:
        if args.command == "submit":
            path = board.submit(args.file, args.root)
            root = "" if args.root == "leaderboard" else f" --root {shlex.quote(args.root)}"
            print(f"stored {path}; run `langgoal leaderboard build{root}` to update the page")
        elif args.command == "verify":
            problems, record = board.verify(args.file, args.agent, args.root, training_seeds=args.training_seed,
                                            agent_kwargs=parse_agent_args(args.agent_arg), workers=backend(args),
                                            progress=not args.no_progress, report=print, sandbox=not args.no_sandbox)
            if problems:
                print(f"NOT verified: {len(problems)} problem(s) (episodes that differ, or claims the agent's training "
                      f"record contradicts); first: {problems[0]}", file=sys.stderr)
                return 1
            if record is None:
                print(f"outcomes match, but {args.file} is not a stored entry of {args.root}; submit it, then verify the stored file")
            else:
                print(f"verified: every episode matches; record {record} ({_signed(record, args.root)})")
        elif args.command == "build":
            print(f"wrote {site.build(args.root)}")
        elif args.command == "review":
            from langgoal_envs.evaluation import files
            from langgoal_envs.leaderboard import review

            if args.comment and os.path.lexists(args.comment):  # said before the run, not after it
                raise ValueError(f"--comment {args.comment} exists; review never overwrites it")
            results, page = review.review(args.files, args.root, agent=args.agent,
                                          agent_kwargs=parse_agent_args(args.agent_arg), workers=backend(args),
                                          progress=not args.no_progress, sandbox=not args.no_sandbox)
            report = review.comment(results, page)
            print(report, end="")
            if args.comment:
                files.atomic_write(args.comment, report.encode(), replace=False)
            return 0 if all(r.verified for r in results) else 1
        elif args.command == "reproduce":
            board.reproduce(args.root, env=args.env, workers=backend(args), progress=not args.no_progress,
                            sandbox=not args.no_sandbox)
    except (SubmissionError, board.BoardError, OSError, ValueError, TypeError, RuntimeError, ImportError) as err:
        if isinstance(err, ModuleNotFoundError) and (err.name or "").split(".")[0] in LEADERBOARD_MODULES:
            err = missing_extra("leaderboard", f"langgoal leaderboard {args.command}", err)
        print(f"langgoal leaderboard {args.command}: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
