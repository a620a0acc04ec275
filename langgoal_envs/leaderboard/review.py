"""``langgoal leaderboard review``: what a hosted board runs on a pull request, and anyone can run locally.

For each submission file it is given (a new file, or one the pull request stored under
``<root>/submissions/``): validate it and store it if it is new (:func:`.board.submit`), pick its
agent, verify it (the replay in its secret order, the fresh episodes, the claims; sandboxed unless
the agent is ours, :mod:`langgoal_envs.evaluation.sandbox`), then build the page once, with the entries this run verified
shown "verified here", and write a Markdown report meant as the pull request's comment.

The agent of an entry, first that applies:

1. the spec given (``--agent``), for every file;
2. ``<root>/agents/<entry>/agent.py:make``, the code a pull request ships beside its file;
3. the one registered agent name among the entry's ``metadata.agent_specs``.

A file-path spec is never read from a submission: only the pull request's own folder under
``<root>/agents/`` or a person's ``--agent`` names code that runs. Without the board's key
(``LANGGOAL_BOARD_KEY``: a pull request from a fork never gets it) the records stay unsigned,
so the page built here counts them only because this run verified them; the maintainers' job on
the default branch, which holds the key, signs them (leaderboard/README.md).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from langgoal_envs import agents
from langgoal_envs.evaluation import submission
from langgoal_envs.leaderboard import board, site
from langgoal_envs.evaluation.protocol import PROTOCOL, Protocol

#: The factory a pull request's own agent folder must define.
AGENT_FILE = "agent.py"
AGENT_FACTORY = "make"


@dataclass
class Reviewed:
    """The outcome of one file's review."""

    file: str
    entry: str | None = None
    agent: str | None = None
    verified: bool = False
    problems: list[str] = field(default_factory=list)
    fresh: str | None = None


def agent_for(data: Mapping[str, Any], root: Path, given: str | None) -> str:
    """The spec an entry is verified with (module docstring); a ``ValueError`` when there is none."""
    if given:
        return given
    entry = board.entry_name(data)
    own = root / "agents" / entry / AGENT_FILE
    if own.is_file():
        return f"{own}:{AGENT_FACTORY}"
    registered = agents.registered_agents()
    named = [s for s in data["metadata"].get("agent_specs") or [] if s in registered]
    if len(named) == 1:
        return named[0]
    raise ValueError(f"entry {entry!r}: no agent to verify it with: give --agent, ship {own} defining "
                     f"{AGENT_FACTORY}(...), or declare one registered agent name in metadata.agent_specs "
                     f"(declared: {data['metadata'].get('agent_specs')}; registered: {sorted(registered)})")


def review(files: Sequence[str | Path], root: str | Path = "leaderboard", *, agent: str | None = None,
           agent_kwargs: Mapping[str, Any] | None = None, protocol: Protocol = PROTOCOL, workers: Any = 1,
           progress: bool = True, sandbox: bool = True, log: Callable[[str], None] = print) -> tuple[list[Reviewed], Path | None]:
    """Review ``files`` on the board at ``root``; ``(one Reviewed per file, the page built or None)``."""
    root = Path(root)
    if not files:
        raise ValueError("review needs at least one submission file")
    out: list[Reviewed] = []
    here: dict[str, Any] = {}
    for file in files:
        item = Reviewed(str(file))
        out.append(item)
        try:
            data = submission.loads(submission.read_file(file))
            submission.validate(data, protocol)
            item.entry = board.entry_name(data)
            stored = root / "submissions" / f"{item.entry}.json"
            if Path(file).resolve() != stored.resolve():
                stored = board.submit(file, root, protocol)
                log(f"review: stored {stored}")
            item.agent = agent_for(data, root, agent)
            log(f"review: verifying {item.entry} with {item.agent}")
            problems, _, done = board.verify_run(stored, item.agent, root, training_seeds=None, agent_kwargs=agent_kwargs,
                                                 protocol=protocol, workers=workers, progress=progress, overall=None,
                                                 report=lambda line: setattr(item, "fresh", line), sandbox=sandbox)
            item.problems = list(problems)
            item.verified = not problems and done is not None
            if item.verified:
                here[item.entry] = done
        except (submission.SubmissionError, board.BoardError, ValueError, TypeError, OSError, RuntimeError) as err:
            item.problems = [f"{type(err).__name__}: {err}" if not isinstance(err, ValueError) else str(err)]
        log(f"review: {item.entry or item.file}: {'verified' if item.verified else 'NOT verified: ' + item.problems[0]}")
    page = site.build(root, protocol, verified_here=here) if (root / "submissions").is_dir() else None
    return out, page


def comment(results: Sequence[Reviewed], page: Path | None) -> str:
    """The Markdown report of a review (a pull request's comment)."""
    ok = all(r.verified for r in results)
    lines = [f"## LangGoal leaderboard review: {'every entry verified' if ok else 'NOT verified'}", "",
             "| file | entry | agent | result |", "| --- | --- | --- | --- |"]
    for r in results:
        result = "verified" + (f" ({r.fresh})" if r.fresh else "") if r.verified else f"**not verified**: {r.problems[0]}"
        if len(r.problems) > 1:
            result += f" (and {len(r.problems) - 1} more)"
        lines.append(f"| `{_cell(r.file)}` | {_cell(r.entry or '-')} | `{_cell(r.agent or '-')}` | {_cell(result)} |")
    lines.append("")
    lines.append(f"Page built: `{page}`." if page else "No page built (no board folder).")
    lines.append("Records written without the board's key are unsigned: the maintainers' run on the default branch signs them.")
    return "\n".join(lines) + "\n"


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell (no pipes, no line breaks, no HTML), at most 300 characters."""
    text = " ".join(str(text).split()).replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;").replace("`", "'")
    return text if len(text) <= 300 else text[:297] + "..."
