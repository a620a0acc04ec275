"""Lock-step worker threads with a spin-then-block hand-off, for stepping engines in parallel.

A Doom step is a round trip to an engine process that lasts about half a
millisecond. Handing each step to a ``ThreadPoolExecutor`` costs two thread
wake-ups (queue -> worker, future -> caller), and on a virtual machine with
idle cores a wake-up can cost as much as the step itself: measured on the
2-core reference machine, two engines stepped through a pool gave 1.35-1.5x
one engine, through the spinning hand-off below 1.9-2.3x
(``python -m langgoal_envs.doom.bench``).

So a :class:`LockstepPool` keeps one thread per group of items; a thread
that has no work first polls for ``spin_s`` seconds (``os.sched_yield``
between polls, which also releases the GIL and yields the core to a
runnable engine), and only then blocks on an event. The caller does the
same while it waits for the results. With ``spin_s=0`` it is a plain
blocking pool: the right choice when there are more threads than cores.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any


class _Worker(threading.Thread):
    def __init__(self, pool: "LockstepPool", name: str) -> None:
        super().__init__(name=name, daemon=True)
        self.pool = pool
        self.job: tuple[Callable[..., Any], list[tuple]] | None = None
        self.results: list[Any] = []
        self.error: BaseException | None = None
        self.posted = 0  # jobs handed to this worker
        self.finished = 0  # jobs it completed
        self.sleeping = False
        self.wake = threading.Event()

    def run(self) -> None:
        seen = 0
        while True:
            if not self.pool._wait_until(lambda: self.posted != seen, self):
                continue
            seen = self.posted
            if self.job is None:  # shutdown
                return
            fn, rows = self.job
            try:
                self.results = [fn(*row) for row in rows]
            except BaseException as error:  # re-raised in the caller
                self.error = error
            self.finished = seen
            if self.pool._caller_sleeping:
                self.pool._caller_wake.set()


class LockstepPool:
    """Run ``fn`` over a list of argument rows: row group 0 in the caller's thread, the others in ``threads`` workers.

    Rows are split into ``threads + 1`` contiguous groups; results come back
    in row order. An exception in any row is raised in the caller (after
    every group has finished). :meth:`close` stops the threads; idempotent.
    """

    def __init__(self, threads: int, spin_s: float = 0.002, name: str = "langgoal-lockstep") -> None:
        if not isinstance(threads, int) or threads < 0:
            raise ValueError(f"threads={threads!r}; it must be an int >= 0")
        if not spin_s >= 0:
            raise ValueError(f"spin_s={spin_s!r}; it must be >= 0 seconds")
        self.spin_s = float(spin_s)
        self._caller_sleeping = False
        self._caller_wake = threading.Event()
        self._workers = [_Worker(self, f"{name}-{k}") for k in range(threads)]
        for w in self._workers:
            w.start()
        self._closed = False

    def _wait_until(self, ready: Callable[[], bool], worker: _Worker | None) -> bool:
        """Spin (yielding) for ``spin_s``, then block until ``ready()``; False on a spurious wake."""
        if ready():
            return True
        deadline = time.perf_counter() + self.spin_s
        while time.perf_counter() < deadline:
            os.sched_yield()
            if ready():
                return True
        # Block. Announce it first, then look again, so a post between the two is never missed.
        event = worker.wake if worker is not None else self._caller_wake
        if worker is not None:
            worker.sleeping = True
        else:
            self._caller_sleeping = True
        try:
            if not ready():
                event.wait(1.0)  # the poster sets the event; the timeout only bounds a lost race
        finally:
            if worker is not None:
                worker.sleeping = False
            else:
                self._caller_sleeping = False
            event.clear()
        return ready()

    def map(self, fn: Callable[..., Any], rows: Sequence[tuple]) -> list[Any]:
        """``[fn(*row) for row in rows]``, the row groups in parallel."""
        if self._closed:
            raise RuntimeError("the lock-step pool is closed")
        groups = self._split(list(rows))
        for worker in self._workers:  # a job left running by an interrupted call finishes first
            self._join(worker)
        busy = []
        for worker, group in zip(self._workers, groups[1:]):
            if not group:
                continue
            worker.job, worker.error = (fn, group), None
            worker.posted += 1
            if worker.sleeping:
                worker.wake.set()
            busy.append(worker)
        error: BaseException | None = None
        try:
            mine = [fn(*row) for row in groups[0]]
        except BaseException as e:
            mine, error = [], e
        for worker in busy:
            self._join(worker)
            error = error or worker.error
        if error is not None:
            raise error
        out = mine
        for worker in busy:
            out.extend(worker.results)
        return out

    def _join(self, worker: _Worker) -> None:
        """Wait (spin, then block) until ``worker`` has finished every job posted to it."""
        while not self._wait_until(lambda: worker.finished == worker.posted, None):
            pass

    def _split(self, rows: list[tuple]) -> list[list[tuple]]:
        n = len(self._workers) + 1
        size, extra = divmod(len(rows), n)
        groups, start = [], 0
        for k in range(n):
            end = start + size + (1 if k < extra else 0)
            groups.append(rows[start:end])
            start = end
        return groups

    def close(self) -> None:
        """Stop the worker threads (waits for them); safe to call again."""
        if self._closed:
            return
        self._closed = True
        for worker in self._workers:
            worker.job = None
            worker.posted += 1
            worker.wake.set()
        for worker in self._workers:
            worker.join(timeout=5.0)
