"""Evaluation on a Ray cluster (``langgoal evaluate --ray [ADDRESS]``): the protocol's chunks as Ray tasks.

:class:`RayCluster` is a chunk backend of :func:`langgoal_envs.evaluation.runner.run_protocol`
(pass it as ``workers=``). Each chunk of episodes is one Ray Core task that runs
:func:`~langgoal_envs.evaluation.runner.play_chunk`, the work unit of the local
``--workers`` pool, on one CPU with one compute thread; the runner orders the rows
by (env, split, episode), so the outcomes are the local run's, episode for episode.

* A task whose worker process dies (killed, out of memory, its node lost), or
  whose agent's worker process does (:class:`~.agent_process.AgentProcessDied`),
  is run again, up to ``max_retries`` times; its episodes are replayed from their
  seeds, so the result does not change.
* The agent is built once in a first task before the chunks are queued: one that
  fails to load fails at once with its own exception (the one its factory raised,
  not a Ray wrapper), and so does any chunk's error later, cancelling the rest.
* Tasks are spread over the nodes (Ray's ``SPREAD`` strategy), not packed onto the
  driver's node first.
* Progress counts the episodes of every finished chunk, wherever it ran.

``address=None`` starts Ray on this machine (``ray.init()``, every CPU); an
address (``auto``, ``HOST:6379``, ``ray://HOST:10001``) joins that cluster, whose
nodes must have this package and the agent's code installed. An already
connected Ray (``ray.init`` called before) is used as it is. Ray stays up until
the process exits, so several evaluations (one per training seed) share it.

This is the only module of the evaluation that imports Ray, lazily: without the
``ray`` extra it says how to install it.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from langgoal_envs.evaluation import runner
from langgoal_envs.extras import missing_extra

#: Episodes per Ray task. 25, 50 and 100 were within noise of each other (actrce-dqn on KGW-Single,
#: 2 CPUs, examples/ray_speed.py --chunks 25,50,100); 50 keeps the agent's per-task build small
#: against its episodes and gives the KGW suite 240 tasks to balance over a cluster's CPUs.
RAY_CHUNK = 50
#: Times a task whose worker died is run again.
MAX_RETRIES = 3


def import_ray() -> Any:
    """The ``ray`` module; without the ``ray`` extra, an ImportError naming its install command."""
    try:
        import ray
    except ImportError as err:
        raise missing_extra("ray", "distributed evaluation and training (--ray)", err) from err
    return ray


def _play(*call: Any) -> runner.ChunkResult:
    """Task body: one chunk on one compute thread."""
    runner._one_thread_per_worker()
    return runner.play_chunk(*call)


def _load(*args: Any) -> None:
    """Task body: build the agent once (fail fast)."""
    runner._one_thread_per_worker()
    return runner.load_check(*args)


@dataclass(frozen=True)
class RayCluster:
    """Run an evaluation's chunks as Ray tasks (a ``workers=`` backend of :func:`~runner.run_protocol`).

    Args:
        address: the cluster to join (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``); ``None`` or ``""``:
            start Ray on this machine. Ignored when this process is already connected.
        chunk: episodes per task.
        max_retries: times a task is rerun after its worker died.
    """

    address: str | None = None
    chunk: int = RAY_CHUNK
    max_retries: int = MAX_RETRIES

    def __post_init__(self) -> None:
        if self.address is not None and not isinstance(self.address, str):
            raise TypeError(f"address={self.address!r}; it must be a string such as 'auto' or 'HOST:6379', or None")
        if isinstance(self.chunk, bool) or not isinstance(self.chunk, int) or self.chunk < 1:
            raise ValueError(f"chunk={self.chunk!r}; it must be a positive int (episodes per task)")
        if isinstance(self.max_retries, bool) or not isinstance(self.max_retries, int) or self.max_retries < 0:
            raise ValueError(f"max_retries={self.max_retries!r}; it must be an int >= 0")

    def connect(self) -> Any:
        """Start or join Ray unless this process is connected already; the ``ray`` module."""
        ray = import_ray()
        if not ray.is_initialized():
            ray.init(address=self.address or None)
        return ray

    def package_versions(self) -> dict[str, str]:
        """What a submission's ``package_versions`` adds for this backend: Ray's version."""
        return {"ray": import_ray().__version__}

    def map_chunks(self, calls: Sequence[runner.ChunkCall]) -> Iterator[runner.ChunkResult]:
        """Run every chunk as a task (one CPU each); yield each result as it arrives.

        The agent is loaded once in a first task, so a broken agent raises before anything
        else is queued; the first error cancels the tasks still queued or running.
        """
        if not calls:
            return
        ray = self.connect()
        from langgoal_envs.evaluation.agent_process import AgentProcessDied

        # SPREAD: chunks go round the nodes; by default Ray fills the driver's node first. A dead agent
        # worker is a dead process like the task's own: retried (an agent's own error is not).
        options = dict(num_cpus=1, max_retries=self.max_retries, retry_exceptions=[AgentProcessDied],
                       scheduling_strategy="SPREAD")
        play, load = ray.remote(**options)(_play), ray.remote(**options)(_load)
        first = calls[0]
        agent_ref = ray.put(first.agent)  # shipped once, not once per task
        self._get(ray, load.remote(agent_ref, first.agent_kwargs, first.training_seed, first.env_id, first.host),
                  f"loading the agent for {first.env_id}")
        protocol_ref = ray.put(first.protocol)
        pending = {play.remote(agent_ref, *call[1:7], protocol_ref, *call[8:]): call for call in calls}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    call = pending.pop(ref)
                    yield self._get(ray, ref, f"episodes {call.start}:{call.stop} of {call.env_id} {call.split}")
        finally:
            for ref in pending:  # after an error (or an abandoned run) nothing goes on playing
                ray.cancel(ref)

    def _get(self, ray: Any, ref: Any, what: str) -> Any:
        """``ray.get(ref)``, raising the task's own exception, or a RuntimeError once its retries are spent."""
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as err:
            cause = err.cause
            if isinstance(cause, Exception):
                cause.add_note(f"(raised in a Ray task, {what}; its traceback there:)\n{err}")
                raise cause from None
            raise
        except ray.exceptions.RayError as err:  # the worker or its node died on every try
            raise RuntimeError(f"Ray could not finish {what} in {1 + self.max_retries} tries: {err}") from err
