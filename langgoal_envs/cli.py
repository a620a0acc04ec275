"""The ``langgoal`` command: ``play``, ``evaluate``, ``leaderboard``, ``bench``.

Each sub-command lives in its own module and is imported only when used, so
``langgoal play`` never loads the evaluation stack and vice versa.
"""

from __future__ import annotations

import importlib
import sys

#: sub-command -> (module with ``main(argv)``, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "play": ("langgoal_envs.play", "play an env with the keyboard and see the teachers' advice"),
    "evaluate": ("langgoal_envs.evaluation.cli", "score an agent on the protocol's episodes"),
    "leaderboard": ("langgoal_envs.leaderboard.cli", "submit, verify and build the leaderboard"),
    "bench": ("langgoal_envs.bench", "print env steps/s next to reference loops"),
}


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``langgoal COMMAND ...``."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: langgoal COMMAND [ARGS]\n\ncommands:")
        for name, (_, text) in COMMANDS.items():
            print(f"  {name:<12} {text}")
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"langgoal: unknown command {name!r}; choose one of {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
