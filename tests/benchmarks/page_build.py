"""How long a page build takes: cold, after adding one entry, and unchanged (a benchmark script, not a test).

    python tests/benchmarks/page_build.py [--entry STEM] [--board leaderboard]

Copies the board's submissions and records, all but one entry (``--entry``, a file stem of
``submissions/``), to a temporary board, with an empty picture cache of its own
(``LANGGOAL_CACHE_DIR``, :mod:`langgoal_envs.leaderboard.picture_cache`), then times
``langgoal leaderboard build --root TMP`` three times, each in a new process as a user runs it:

1. cold: every picture drawn;
2. after ``langgoal leaderboard submit`` of the left-out entry (not timed): the pictures of its
   envs drawn, the others copied from the cache;
3. unchanged: no picture drawn.

It prints each time with the load average before it and the number of CPUs: the machine's
other work is part of every number.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _build(root: Path, env: dict[str, str]) -> float:
    load = os.getloadavg()[0]
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "langgoal_envs.cli", "leaderboard", "build", "--root", str(root)],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    took = time.perf_counter() - start
    print(f"  {took:6.1f} s   (load average before it {load:.2f})", flush=True)
    return took


def main(argv: list[str] | None = None) -> int:
    """Run the three builds; returns 0."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--board", type=Path, default=REPO / "leaderboard", help="board to copy (default: %(default)s)")
    p.add_argument("--entry", default="actrce-dqn-gru-kgw-single-v0-advice-0-1",
                   help="the entry left out, then added (default: %(default)s)")
    args = p.parse_args(argv)
    source = args.board / "submissions" / f"{args.entry}.json"
    if not source.is_file():
        p.error(f"--entry {args.entry!r}: no {source}")
    with tempfile.TemporaryDirectory(prefix="langgoal-page-bench-") as tmp:
        root, cache = Path(tmp) / "board", Path(tmp) / "cache"
        for folder in ("submissions", "verified"):
            shutil.copytree(args.board / folder, root / folder,
                            ignore=lambda _, names: [n for n in names if n == f"{args.entry}.json"])
        env = dict(os.environ, LANGGOAL_CACHE_DIR=str(cache))
        print(f"{os.cpu_count()} CPUs; board {args.board} without {args.entry}: "
              f"{len(list((root / 'submissions').glob('*.json')))} entries")
        print("cold build (empty picture cache):")
        _build(root, env)
        subprocess.run([sys.executable, "-m", "langgoal_envs.cli", "leaderboard", "submit", str(source), "--root", str(root)],
                       check=True, env=env, stdout=subprocess.DEVNULL)
        print(f"rebuild after submitting {args.entry}:")
        _build(root, env)
        print("rebuild, nothing changed:")
        _build(root, env)
        print(f"pictures cached: {len(list((cache / 'pictures').glob('*.png')))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
