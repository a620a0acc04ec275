"""Run agents on the protocol's episodes (Python API behind ``langgoal evaluate``).

:func:`evaluate` plays an agent on every episode of the chosen envs and
splits and returns the raw outcomes; :func:`evaluate_submission` does that
for each training seed and writes a leaderboard submission file.

Every episode starts from its own reset seed, so episodes are independent:
a suite is cut into chunks of :data:`CHUNK` episodes that run on a pool of
``workers`` processes (spawned, so torch/vizdoom state is never forked) and
the outcomes are identical to a single-process run for any agent that is a
function of its observations (and of the agent seed given to ``reset``).

An unprivileged agent never shares a process with the env: the evaluator plays
the env and sends the agent, in a worker process of its own
(:mod:`.agent_process`), only observations and the agent seed, and reads back
actions. A privileged agent is one run so (``privileged=True``, or a factory
the registry declares privileged: the built-in oracle,
:data:`langgoal_envs.agents.PRIVILEGED`): it is built in the evaluator's
process and handed the env (``bind``); :func:`run_protocol` reports which it
was, from how it ran, never from the agent. The agent must be a spec string or
a picklable factory or object (it is sent to its worker), and each process
computes on one thread (OpenMP, MKL, OpenBLAS and torch set to 1), so
``workers`` is the number of cores an evaluation uses (an agent's worker and
its evaluator take turns).

An agent with ``act_batch`` (see :mod:`langgoal_envs.agents`) plays KGW episodes
side by side: the episodes of a split are cut into lockstep groups of
:data:`LOCKSTEP`, aligned on the episode index, each group played as one
batch of exactly that many rows with episode ``i`` always in row
``i % LOCKSTEP`` (rows without an episode repeat a played one and are ignored).
A batched net's rows then see the same batch shape and position however the
split is chunked or spread over workers, so the outcomes stay those of a
single-process run. It is the protocol's one batched schedule, not an option:
a verification plays the agent the way its submission was played.

``workers`` may also be a backend that runs the same chunks elsewhere: an
object with a ``chunk`` size (episodes per work unit) and ``map_chunks``,
such as :class:`langgoal_envs.evaluation.ray_backend.RayCluster` (Ray tasks
on a cluster, ``langgoal evaluate --ray``). It plays every chunk with
:func:`play_chunk`, so the outcomes are the local run's, episode for episode.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import operator
import os
import sys
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, runtime_checkable
from typing import Protocol as TypingProtocol

import gymnasium as gym
import numpy as np

from langgoal_envs.agents import as_action, declared_privileged, make_agent, plays_lockstep, reset_agent
from langgoal_envs.env_registry import family_of
from langgoal_envs.evaluation.agent_process import AgentProcess
from langgoal_envs.evaluation.protocol import (
    PROTOCOL,
    PUBLIC,
    Draw,
    Protocol,
    ProtocolEpisode,
    env_facts,
    split_list,
    suite,
)
from langgoal_envs.evaluation.sandbox import Sandbox

#: Episodes per work unit of a parallel evaluation.
CHUNK = 100
#: Episodes a batched agent (``act_batch``) plays side by side on a KGW env (a lockstep group). A batch-1
#: Q-net step was 1.2 ms of which 80% conv calls' overhead; 50 rows cost little more than one.
LOCKSTEP = 50
#: Outcomes: ``{env_id: {split: [episode row, ...]}}``; a row is
#: ``{"seed", "instruction", "success", "length", "return"}``.
Outcomes = dict[str, dict[str, list[dict[str, Any]]]]
AgentSpec = "str | Callable[..., Any]"
#: What :func:`play_chunk` returns: ``(env_id, split, start, rows)``.
ChunkResult = tuple[str, str, int, list[dict[str, Any]]]


@dataclass(frozen=True)
class AgentHost:
    """Where a run's agent plays: privileged in the evaluator's process (handed the env), else in a worker
    process, sandboxed when ``sandbox`` is set (:mod:`.sandbox`)."""

    privileged: bool = False
    sandbox: Sandbox | None = None

    def __post_init__(self) -> None:
        if self.privileged and self.sandbox is not None:
            raise ValueError("a privileged agent runs in the evaluator's process, handed the env: it cannot be sandboxed")

    def start(self) -> AgentProcess:
        """A new worker process for an unprivileged agent."""
        return self.sandbox.start() if self.sandbox is not None else AgentProcess()


class ChunkCall(NamedTuple):
    """One work unit's arguments to :func:`play_chunk` (``play_chunk(*call)``)."""

    agent: Any
    agent_kwargs: Mapping[str, Any] | None
    training_seed: int | None
    env_id: str
    split: str
    start: int
    stop: int
    protocol: Protocol
    draw: Draw
    host: AgentHost


@runtime_checkable
class ChunkBackend(TypingProtocol):
    """Where the chunks of a parallel evaluation run, other than local processes (``workers=`` of :func:`run_protocol`)."""

    #: Episodes per work unit.
    chunk: int

    def map_chunks(self, calls: Sequence[ChunkCall]) -> Iterator[ChunkResult]:
        """Run :func:`play_chunk` on every call; yield each result as it finishes (any order)."""
        ...

    def package_versions(self) -> dict[str, str]:
        """Distributions the backend adds to a submission's ``package_versions`` (the metadata naming it)."""
        ...


def backend_package_versions(workers: "int | None | ChunkBackend") -> dict[str, str]:
    """A submission's ``package_versions`` for an evaluation run with ``workers``: the backend's added."""
    from langgoal_envs.evaluation import submission

    extra = workers.package_versions() if isinstance(workers, ChunkBackend) else {}
    return {**submission.package_versions(), **extra}


@dataclass(frozen=True)
class ProtocolRun:
    """What :func:`run_protocol` returns: the outcomes (in the protocol's order), whether the agent was run
    privileged (handed the env), and the draw it played (its secret, to store in a submission)."""

    outcomes: Outcomes
    privileged: bool
    draw: Draw = PUBLIC


def run_episode(agent: Any, env: gym.Env, episode: ProtocolEpisode, max_steps: int,
                agent_seed: int | None = None) -> dict[str, Any]:
    """Play one protocol episode; the row stored in submissions.

    ``agent_seed`` goes to the agent's ``reset(seed=...)`` (the protocol's agent
    seed of the episode; ``None``: not reseeded). The env's reset seed is never
    handed to the agent.
    """
    reset_agent(agent, agent_seed)
    obs, info = env.reset(seed=episode.seed, options={"mission": episode.instruction})
    length, total = 0, 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(as_action(agent.act(obs)))
        length += 1
        total += float(reward)
        if terminated or truncated:
            break
        if length > max_steps:
            raise RuntimeError(f"episode {episode} ran past the env's step limit {max_steps} without ending")
    return outcome_row(episode, bool(info["success"]), length, total)


def outcome_row(episode: ProtocolEpisode, success: bool, length: int, total: float) -> dict[str, Any]:
    """One played episode as submissions store it."""
    return {"seed": episode.seed, "instruction": episode.instruction, "success": success, "length": length, "return": total}


#: Thread-count settings of the numeric libraries an agent may use (OpenMP, MKL, OpenBLAS).
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _one_thread_per_worker() -> None:
    """Pool initializer: each worker computes on one thread, so ``workers`` is the number of cores used.

    Libraries such as torch default to one thread per core in every process; two workers
    on two cores then oversubscribe the machine, and a batch-1 Q-net ran 7-30x slower
    than in one process (measured on the 2-core reference machine).
    """
    for var in THREAD_VARS:
        os.environ[var] = "1"
    torch = sys.modules.get("torch")  # imported while unpickling the agent spec, if at all
    if torch is not None:
        torch.set_num_threads(1)


@contextlib.contextmanager
def one_compute_thread() -> Iterator[Callable[[], None]]:
    """The serial evaluation computes on one thread, as every worker does; the caller's settings come back after.

    torch in the main process defaults to a thread per core: on a busy 2-core machine a batch-1 Q-net
    then ran 57x slower than on one thread (888.6 s against 15.7 s for 1,000 KGW-Single episodes, measured
    side by side under three training runs). Yields the limiter, to call again once the agent is built
    (building it may import torch).
    """
    saved_env = {var: os.environ.get(var) for var in THREAD_VARS}
    saved_threads: list[int] = []

    def limit() -> None:
        torch = sys.modules.get("torch")
        if torch is not None and not saved_threads:
            saved_threads.append(torch.get_num_threads())
        _one_thread_per_worker()

    limit()
    try:
        yield limit
    finally:
        for var, value in saved_env.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value
        if saved_threads:
            sys.modules["torch"].set_num_threads(saved_threads[0])


def _play_split(bot: Any, env: gym.Env, env_id: str, split: str, protocol: Protocol, draw: Draw = PUBLIC,
                start: int = 0, stop: int | None = None, bar: Any = None,
                side_envs: list[gym.Env] | None = None) -> list[dict[str, Any]]:
    """Episodes ``start:stop`` of one split in ``draw``'s play order, each with its agent seed; in lockstep groups
    for a batched agent on KGW. Rows in play order.

    ``side_envs`` holds the lockstep group's envs (made on first use, kept for the next split; the caller closes them).
    """
    steps = env_facts(env_id).max_steps
    episodes, seeds, _ = protocol.schedule(env_id, split, draw)
    stop = len(episodes) if stop is None else min(stop, len(episodes))
    rows = []
    if plays_lockstep(bot) and not family_of(env_id).engine_process:
        # Doom stays per episode: a group would hold LOCKSTEP engine instances, and its step is the engine's cost.
        side_envs = [] if side_envs is None else side_envs
        while len(side_envs) < LOCKSTEP:
            side_envs.append(gym.make(env_id))
        for group in range(start // LOCKSTEP, -(-stop // LOCKSTEP)):
            first, last = max(start, group * LOCKSTEP), min(stop, (group + 1) * LOCKSTEP)
            rows.extend(play_lockstep(bot, side_envs, episodes[first:last], first % LOCKSTEP, steps, seeds[first:last]))
            if bar is not None:
                bar.update(last - first)
        return rows
    for ep, agent_seed in zip(episodes[start:stop], seeds[start:stop]):
        rows.append(run_episode(bot, env, ep, steps, agent_seed))
        if bar is not None:
            bar.update(1)
    return rows


def stack_observations(observations: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Observations as one batch, as a Gymnasium vector env gives them: arrays stacked, ``mission`` a list of strings."""
    return {k: ([o[k] for o in observations] if k == "mission" else np.stack([np.asarray(o[k]) for o in observations]))
            for k in observations[0]}


def play_lockstep(agent: Any, envs: Sequence[gym.Env], episodes: Sequence[ProtocolEpisode], row: int,
                  max_steps: int, agent_seeds: Sequence[int] | None = None) -> list[dict[str, Any]]:
    """Play ``episodes`` side by side with ``agent.act_batch``, episode ``j`` in row ``row + j`` of a ``len(envs)``-row batch.

    Every call has ``len(envs)`` rows: rows without an episode, and those of episodes that
    have ended, repeat an observation already played and their actions are ignored, so
    each episode's rows sit at one position of one batch shape from its first step to its
    last. ``starts`` marks the first step. The agent's ``reset_rows`` gets each row's agent
    seed (``agent_seeds[j]`` for episode ``j``, None for the other rows) if it has one; else
    its ``reset()`` is called once, unseeded (its rows must not depend on one another).
    Returns the episodes' rows, as :func:`run_episode` does.
    """
    width = len(envs)
    if row < 0 or row + len(episodes) > width:
        raise ValueError(f"{len(episodes)} episodes from row {row} do not fit a lockstep batch of {width}")
    if not episodes:
        return []
    if agent_seeds is not None and len(agent_seeds) != len(episodes):
        raise ValueError(f"{len(agent_seeds)} agent seeds for {len(episodes)} episodes")
    if callable(getattr(agent, "reset_rows", None)):
        row_seeds: list[int | None] = [None] * width
        for j, seed in enumerate(agent_seeds if agent_seeds is not None else [None] * len(episodes)):
            row_seeds[row + j] = None if seed is None else int(seed)
        agent.reset_rows(row_seeds)
    else:
        reset_agent(agent, None)
    rows = list(range(row, row + len(episodes)))
    obs: list[Any] = [None] * width
    for r, ep in zip(rows, episodes):
        obs[r], _ = envs[r].reset(seed=ep.seed, options={"mission": ep.instruction})
    for r in range(width):
        if obs[r] is None:
            obs[r] = obs[rows[0]]
    length, total, success = [0] * width, [0.0] * width, [False] * width
    playing = set(rows)
    starts = np.ones(width, dtype=bool)
    while playing:
        actions = agent.act_batch(stack_observations(obs), starts=starts)
        if not hasattr(actions, "__len__") or len(actions) != width:
            got = f"{len(actions)} actions" if hasattr(actions, "__len__") else f"a {type(actions).__name__}"
            raise ValueError(f"act_batch returned {got} for a batch of {width} observations; it must return one action per row")
        starts = np.zeros(width, dtype=bool)
        for r in sorted(playing):
            obs[r], reward, terminated, truncated, info = envs[r].step(as_action(actions[r]))
            length[r] += 1
            total[r] += float(reward)
            if terminated or truncated:
                success[r] = bool(info["success"])
                playing.discard(r)
            elif length[r] > max_steps:
                raise RuntimeError(f"episode {episodes[r - row]} ran past the env's step limit {max_steps} without ending")
    return [outcome_row(ep, success[r], length[r], total[r]) for r, ep in zip(rows, episodes)]


#: Idle agent workers a process keeps for its next run or chunk (each waits on its socket, holding its imports).
KEPT_WORKERS = 2


class _IdleWorkers:
    """This process's idle agent workers, by where they would run (host, working folder, ``sys.path``,
    environment): the next run or chunk with the same takes one, so Python starts and torch is imported
    once per process, not once per run (a verification is two runs per training seed). Agents are built
    afresh in it for every env; at most :data:`KEPT_WORKERS` are kept, the least recently used ended."""

    def __init__(self) -> None:
        self.idle: OrderedDict[tuple, AgentProcess] = OrderedDict()
        atexit.register(self.close)

    @staticmethod
    def _key(host: AgentHost) -> tuple:
        return host, os.getcwd(), tuple(sys.path), frozenset(os.environ.items())

    def take(self, host: AgentHost) -> AgentProcess | None:
        """An idle live worker for ``host`` here, or None."""
        process = self.idle.pop(self._key(host), None)
        if process is not None and not process.alive:
            process.close()
            return None
        return process

    def give(self, host: AgentHost, process: AgentProcess, ok: bool) -> None:
        """Keep ``process`` for the next run (``ok``), or end it (after an error its state is unknown)."""
        if not ok or not process.alive:
            process.close()
            return
        key = self._key(host)
        if key in self.idle:  # one of the same kind is kept already
            self.idle.pop(key).close()
        self.idle[key] = process
        while len(self.idle) > KEPT_WORKERS:
            self.idle.popitem(last=False)[1].close()

    def close(self) -> None:
        """End every idle worker."""
        while self.idle:
            self.idle.popitem()[1].close()


_IDLE = _IdleWorkers()


class AgentMaker:
    """Builds a run's agent for each env: in this process for a privileged run (bound to the env), else in a worker.

    One worker serves every env of the run (a fresh agent for each); :meth:`release` hands it back.
    """

    def __init__(self, host: AgentHost) -> None:
        self.host, self.process = host, None

    def make(self, agent: Any, env: gym.Env, *, env_id: str, training_seed: int | None,
             agent_kwargs: Mapping[str, Any] | None) -> Any:
        """The agent for ``env``: bound to it (privileged) or a :class:`~.agent_process.RemoteAgent`."""
        if self.host.privileged:
            return make_agent(agent, env, env_id=env_id, training_seed=training_seed, agent_kwargs=agent_kwargs)
        if self.process is None or not self.process.alive:
            if self.process is not None:
                self.process.close()
            self.process = _IDLE.take(self.host) or self.host.start()
        return self.process.build(agent, env_id=env_id, observation_space=env.observation_space,
                                  action_space=env.action_space, training_seed=training_seed, agent_kwargs=agent_kwargs)

    def release(self, ok: bool) -> None:
        """Hand the worker back for the next run (``ok``: the run ended well), or end it."""
        if self.process is not None:
            _IDLE.give(self.host, self.process, ok)
            self.process = None


def play_chunk(agent: Any, agent_kwargs: Mapping[str, Any] | None, training_seed: int | None, env_id: str, split: str,
               start: int, stop: int, protocol: Protocol, draw: Draw, host: AgentHost) -> ChunkResult:
    """A parallel evaluation's work unit: build env and agent, play episodes ``start:stop`` of one split.

    ``start:stop`` are positions in ``draw``'s play order. Every backend (local processes, Ray tasks)
    runs this; an unprivileged agent plays from this process's agent worker (kept for the next chunk).
    Returns ``(env_id, split, start, rows)``, the rows in play order.
    """
    import langgoal_envs  # noqa: F401  (registers the envs in a spawned worker)

    env = gym.make(env_id)
    side_envs: list[gym.Env] = []
    maker, ok = AgentMaker(host), False
    try:
        bot = maker.make(agent, env, env_id=env_id, training_seed=training_seed, agent_kwargs=agent_kwargs)
        rows = _play_split(bot, env, env_id, split, protocol, draw, start, stop, side_envs=side_envs)
        ok = True
    finally:
        maker.release(ok)
        for e in [env, *side_envs]:
            e.close()
    return env_id, split, start, rows


def load_check(agent: Any, agent_kwargs: Mapping[str, Any] | None, training_seed: int | None, env_id: str,
               host: AgentHost) -> None:
    """Build ``env_id`` and the agent for it, play nothing.

    A backend runs this once before the chunks, so an agent that fails to load fails
    with its own error at once, not after every chunk was queued.
    """
    import langgoal_envs  # noqa: F401  (registers the envs in a fresh worker)

    env = gym.make(env_id)
    maker, ok = AgentMaker(host), False
    try:
        maker.make(agent, env, env_id=env_id, training_seed=training_seed, agent_kwargs=agent_kwargs)
        ok = True
    finally:
        maker.release(ok)
        env.close()


def _local_chunks(calls: Sequence[ChunkCall], workers: int) -> Iterator[ChunkResult]:
    """:func:`play_chunk` on ``workers`` spawned local processes, one compute thread each; results as they finish."""
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(calls)), mp_context=ctx,
                             initializer=_one_thread_per_worker) as pool:
        futures = [pool.submit(play_chunk, *call) for call in calls]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        except BaseException:
            # The first error (a broken agent fails in every chunk) ends the run: leaving the pool
            # waits for its work, so the chunks not started yet are cancelled, not each run to fail.
            for fut in futures:
                fut.cancel()
            raise


def evaluate(
    agent: "str | Callable[..., Any]",
    env: str | Sequence[str] = "kgw",
    splits: str | Sequence[str] = "all",
    *,
    training_seed: int | None = None,
    agent_kwargs: Mapping[str, Any] | None = None,
    protocol: Protocol = PROTOCOL,
    workers: "int | None | ChunkBackend" = 1,
    progress: bool = True,
    privileged: bool | None = None,
    draw: Draw = PUBLIC,
) -> Outcomes:
    """Play ``agent`` on the protocol's episodes of ``env`` (id, suite or list) and ``splits``; the outcomes.

    The same as ``run_protocol(...).outcomes`` (see :func:`run_protocol`).
    """
    return run_protocol(agent, env, splits, training_seed=training_seed, agent_kwargs=agent_kwargs, protocol=protocol,
                        workers=workers, progress=progress, privileged=privileged, draw=draw).outcomes


#: What a run's plays return before they are put in order: ``{(env_id, split, start): rows}``, rows in play order.
Pieces = dict[tuple[str, str, int], list[dict[str, Any]]]


def choose_workers(workers: "int | None | ChunkBackend", env_ids: Sequence[str]) -> tuple[int, ChunkBackend | None]:
    """The worker choice of :func:`run_protocol`: ``(local worker processes, chunk backend or None)``.

    ``None`` picks: 1 when no env holds an engine process (KGW), else every CPU; a :class:`ChunkBackend` runs the chunks
    itself (the count is then unused). Anything else must be an int >= 1.
    """
    backend: ChunkBackend | None = None
    if workers is None:
        # KGW episodes take microseconds: spawning workers costs more than it saves (measured).
        workers = 1 if not any(family_of(e).engine_process for e in env_ids) else os.cpu_count() or 1
    elif isinstance(workers, ChunkBackend):
        backend = workers
    else:
        try:
            if isinstance(workers, bool):
                raise TypeError
            workers = operator.index(workers)
        except TypeError:
            raise TypeError(f"workers={workers!r}; it must be an int >= 1, None to choose, or a chunk backend "
                            "(an object with chunk and map_chunks, such as ray_backend.RayCluster)") from None
    if backend is None and workers < 1:
        raise ValueError(f"workers={workers!r}; it must be >= 1 (or None to choose)")
    return workers, backend


def plan_chunks(env_ids: Sequence[str], split_names: Sequence[str], protocol: Protocol, draw: Draw,
                size: int) -> list[tuple[str, str, int, int]]:
    """The episodes of a run cut into work units ``(env_id, split, start, stop)`` of at most ``size`` episodes.

    ``start:stop`` are positions in ``draw``'s play order; every split of every env is covered once, in order.
    """
    played = {e: protocol.played(e, draw) for e in env_ids}  # once per env, not per chunk
    return [(e, s, i, min(i + size, played[e])) for e in env_ids for s in split_names for i in range(0, played[e], size)]


class Progress:
    """A run's progress: a tqdm bar counting episodes, and ``overall``, a larger job's bar, advanced with it.

    ``enabled=False`` hides this run's bar; ``overall`` (``langgoal leaderboard reproduce``'s bar) still moves.
    """

    def __init__(self, total: int, title: str, enabled: bool = True, overall: Any = None) -> None:
        from tqdm.auto import tqdm

        self.overall = overall
        self.bar = tqdm(total=total, desc=title, unit="ep", disable=not enabled, dynamic_ncols=True,
                        leave=overall is None, position=None if overall is None else 1)

    def update(self, n: int = 1) -> None:
        """``n`` more episodes played, on this bar and the larger job's."""
        self.bar.update(n)
        if self.overall is not None:
            self.overall.update(n)

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        """Say where the run is (the env, and the split for a chunk) after the count."""
        self.bar.set_postfix_str(text, refresh=refresh)

    def close(self) -> None:
        """Close this run's bar (the larger job's stays open)."""
        self.bar.close()


def _play_in_process(agent: Any, env_ids: Sequence[str], split_names: Sequence[str], training_seed: int | None,
                     agent_kwargs: Mapping[str, Any] | None, protocol: Protocol, draw: Draw, host: AgentHost,
                     bar: Progress) -> Pieces:
    """Every split of every env played here, one env and one agent at a time, with one compute thread."""
    pieces: Pieces = {}
    maker, ok = AgentMaker(host), False
    with one_compute_thread() as limit:
        try:
            for env_id in env_ids:
                bar.set_postfix_str(env_id.split("/")[-1])  # shown at once: one env change per env
                e = gym.make(env_id)
                side_envs: list[gym.Env] = []
                try:
                    bot = maker.make(agent, e, env_id=env_id, training_seed=training_seed, agent_kwargs=agent_kwargs)
                    limit()
                    for s in split_names:
                        pieces[(env_id, s, 0)] = _play_split(bot, e, env_id, s, protocol, draw, bar=bar,
                                                             side_envs=side_envs)
                finally:
                    for env_made in [e, *side_envs]:
                        env_made.close()
            ok = True
        finally:
            maker.release(ok)
    return pieces


def _play_chunks(results: Iterator[ChunkResult], bar: Progress) -> Pieces:
    """The chunks' rows as a backend or the local pool hands them back (in any order), counted as they come."""
    pieces: Pieces = {}
    for env_id, s, start, rows in results:
        pieces[(env_id, s, start)] = rows
        bar.set_postfix_str(f"{env_id.split('/')[-1]} {s}", refresh=False)
        bar.update(len(rows))
    return pieces


def in_protocol_order(pieces: Pieces, env_ids: Sequence[str], split_names: Sequence[str], protocol: Protocol,
                      draw: Draw) -> Outcomes:
    """The outcomes of a run: its chunks joined in play order, then put in the protocol's order (fresh ones in theirs)."""
    played: dict[tuple[str, str], list[dict[str, Any]]] = {(e, s): [] for e in env_ids for s in split_names}
    for (env_id, s, _start), rows in sorted(pieces.items()):
        played[(env_id, s)].extend(rows)
    out: Outcomes = {e: {} for e in env_ids}
    for (env_id, s), rows in played.items():  # from play order to the outcome list's (the protocol's) order
        listed: list[Any] = [None] * len(rows)
        for place, row in zip(protocol.schedule(env_id, s, draw).places, rows):
            listed[place] = row
        out[env_id][s] = listed
    return out


def run_protocol(
    agent: "str | Callable[..., Any]",
    env: str | Sequence[str] = "kgw",
    splits: str | Sequence[str] = "all",
    *,
    training_seed: int | None = None,
    agent_kwargs: Mapping[str, Any] | None = None,
    protocol: Protocol = PROTOCOL,
    workers: "int | None | ChunkBackend" = 1,
    progress: bool = True,
    label: str | None = None,
    overall: Any = None,
    privileged: bool | None = None,
    draw: Draw = PUBLIC,
    sandbox: Sandbox | None = None,
) -> ProtocolRun:
    """Play ``agent`` on the protocol's episodes of ``env`` (id, suite or list) and ``splits``.

    ``agent`` is a spec (registered name or ``module:factory``), a factory, or
    a ready agent object (used for every env; pickled per chunk with
    ``workers > 1``). From a spec or factory a fresh agent is built per env
    (and per chunk with ``workers > 1``), with
    ``training_seed`` and ``agent_kwargs`` passed on to the factory (see
    :mod:`langgoal_envs.agents`). ``workers=None`` picks: 1 for KGW-only
    evaluations (process start-up outweighs microsecond episodes), every CPU
    otherwise. ``workers`` may also be a :class:`ChunkBackend` (such as
    :class:`~langgoal_envs.evaluation.ray_backend.RayCluster`) that runs the
    chunks; the outcomes are the same. A tqdm bar
    counts episodes unless ``progress=False``, titled ``label`` (default
    ``evaluate AGENT``) and naming the env it is on; ``overall``, a bar of a
    larger job (``langgoal leaderboard reproduce``), is advanced with it.

    ``privileged=True`` runs the agent in this process and hands it the env
    (``bind``); ``False`` runs it in a worker process on observations only
    (:class:`AgentHost`); ``None`` (the default) is ``True`` only for a factory
    the registry declares privileged (the built-in oracle). An unprivileged
    agent that has ``bind`` is refused (a
    :class:`~.agent_process.PrivilegeError`). The result's ``privileged`` says
    how it ran.

    ``draw`` picks the order the episodes are played in and the agent seeds
    (:class:`~.protocol.Draw`): by default the public derivation, reproducible by
    anyone; ``Draw.new()`` from a secret the agent never sees (what
    :func:`evaluate_submission` and ``langgoal evaluate`` use, storing it in the
    submission), ``Draw.new(fresh=m)`` ``m`` fresh episodes per split. The
    outcomes are listed in the protocol's order (fresh ones in theirs).
    ``sandbox`` runs an unprivileged agent's worker under bubblewrap with those
    limits (what ``verify`` does for an agent that is not ours).

    The steps: :func:`choose_workers`, :func:`plan_chunks`, the episodes played here or
    as chunks with a :class:`Progress` bar, :func:`in_protocol_order`.
    """
    env_ids = suite(env) if isinstance(env, str) else tuple(e for item in env for e in suite(item))
    split_names = split_list(splits)
    host = AgentHost(privileged=declared_privileged(agent) if privileged is None else bool(privileged), sandbox=sandbox)
    workers, backend = choose_workers(workers, env_ids)
    units = plan_chunks(env_ids, split_names, protocol, draw, backend.chunk if backend is not None else CHUNK)
    name = agent if isinstance(agent, str) else getattr(agent, "__name__", "agent")
    bar = Progress(sum(stop - start for _, _, start, stop in units), label or f"evaluate {name}", progress, overall)
    try:
        if backend is None and workers == 1:
            pieces = _play_in_process(agent, env_ids, split_names, training_seed, agent_kwargs, protocol, draw, host,
                                      bar)
        else:
            calls = [ChunkCall(agent, agent_kwargs, training_seed, *u, protocol, draw, host) for u in units]
            pieces = _play_chunks(backend.map_chunks(calls) if backend is not None else _local_chunks(calls, workers),
                                  bar)
    finally:
        bar.close()
    return ProtocolRun(in_protocol_order(pieces, env_ids, split_names, protocol, draw), host.privileged, draw)


def evaluate_submission(
    agent: "str | Callable[..., Any]",
    out: str | Path,
    *,
    metadata: Mapping[str, Any],
    training_seeds: Sequence[int] = (0,),
    env: str | Sequence[str] = "kgw",
    agent_kwargs: Mapping[str, Any] | None = None,
    learning_curves: Mapping[str, Mapping[int, Sequence[tuple[int, float]]]] | None = None,
    protocol: Protocol = PROTOCOL,
    workers: "int | None | ChunkBackend" = 1,
    progress: bool = True,
    draw: Draw | None = None,
) -> dict[str, Any]:
    """Evaluate one agent per training seed on every split of ``env`` and write a submission to ``out``.

    The factory gets ``training_seed`` (if it declares it), so it can load that
    seed's checkpoint. ``metadata`` holds the fields of
    :data:`langgoal_envs.evaluation.submission.METADATA_FIELDS` except
    ``training_seeds``, ``protocol_version`` and, optionally, ``date``,
    ``package_versions``, ``code_commit`` (filled in when absent).
    ``privileged`` says how the agent runs (see :func:`run_protocol`): ``True``
    in this process, handed the env; ``False`` or absent in a worker process on
    observations only (absent: privileged if the registry declares the factory
    so, as the oracle); the submission records how it ran. ``learning_curves``
    maps env id -> training seed -> ``[(frames, success rate), ...]``. The file
    is validated before it is written; returns the submission dict. Every
    training seed plays the episodes in the order of one new secret (``draw``,
    default ``Draw.new()``: the agent never sees it), stored in the file's
    ``metadata.episode_secret`` so ``verify`` replays the same episodes. With a backend (``workers=RayCluster(...)``) the
    ``package_versions`` name it (``ray``); the rest of the file is the local run's.
    """
    from langgoal_envs.evaluation import submission

    seeds = [int(s) for s in training_seeds]
    if isinstance(workers, ChunkBackend) and "package_versions" not in metadata:
        metadata = {**metadata, "package_versions": backend_package_versions(workers)}  # names the backend
    meta = submission.complete_metadata(metadata, seeds, protocol)
    # bad metadata (a name too long, say) fails now, not after the whole evaluation
    submission.validate_metadata(meta, protocol)
    draw = Draw.new() if draw is None else draw
    if draw.secret is None or draw.fresh:
        raise ValueError(f"a submission plays the protocol's episodes from a secret; got {draw}")
    played = {s: run_protocol(agent, env, "all", training_seed=s, agent_kwargs=agent_kwargs, protocol=protocol,
                              workers=workers, progress=progress, privileged=metadata.get("privileged"), draw=draw)
              for s in seeds}
    meta["privileged"] = any(p.privileged for p in played.values())
    meta["episode_secret"] = draw.secret  # told only now the runs are over
    runs = {s: p.outcomes for s, p in played.items()}
    data = submission.build(meta, runs, learning_curves=learning_curves, protocol=protocol)
    submission.write(out, data, protocol=protocol)
    return data
