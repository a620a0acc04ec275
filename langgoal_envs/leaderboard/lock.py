"""The leaderboard's lock: one process at a time checks and stores a submission, writes a record or builds the page.

Without it two ``langgoal leaderboard submit`` runs could both pass the duplicate check
before either stored its file (both kept), or race to the same file name (a bare
``[Errno 17]``). The lock is ``flock`` on the board folder itself (POSIX), so there is
no lock file to commit or clean up, and the kernel drops it when its holder dies.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

#: Seconds to wait for another process's hold on the board before giving up.
WAIT = 600.0


class BoardLockedError(RuntimeError):
    """Another process held the board's lock for longer than the wait."""


@contextmanager
def board_lock(root: str | Path, wait: float = WAIT) -> Iterator[None]:
    """Hold the exclusive lock of the board folder ``root`` (created if missing) for the ``with`` block.

    Not re-entrant: a process that holds it and asks again waits for itself (and fails after ``wait``).
    """
    import fcntl

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    fd = os.open(root, os.O_RDONLY)
    try:
        deadline = time.monotonic() + wait
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise BoardLockedError(f"the leaderboard {root} has been locked by another process for over "
                                           f"{wait:.0f} s (a submit, verify or build still running?); try again later") from None
                time.sleep(0.05)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock
