"""The agent's worker process: an unprivileged agent plays from another process than the env's.

The evaluator (:mod:`.runner`) keeps the env, the episode list and the outcome rows in
its own process and starts a worker (``python -c ...serve(FD)``, kept idle for its next
run); the worker builds the agent from its spec and answers, over a socket, only these
requests:

* ``build``: the spec, the env id, the observation and action spaces, the training seed
  and the user's keyword arguments (what :func:`langgoal_envs.agents.build_agent` offers
  a factory); the reply says whether the agent plays in lockstep, and whether it has
  ``bind`` (an agent that wants the env is refused: it must be run privileged);
* ``reset`` with the episode's agent seed, ``reset_rows`` with a lockstep group's (no
  reply; an error comes back with the next);
* ``act`` with one observation, ``act_batch`` with a stacked batch and its ``starts``;
* ``close``.

So the agent can reach nothing of the evaluator: not the env (``gc.get_objects()`` and its
callers' frames are the worker's own), not the runner (patching ``runner.outcome_row``
changes the worker's copy), not the submission. Requests go to the worker pickled (it is
the untrusted side); replies come back as bounded JSON, never pickles, so a reply cannot
run code in the evaluator, and each action is checked against the action space. An
agent's exception comes back as its message and traceback, raised in the evaluator as
the nearest built-in type (or a LangGoal exception class the evaluator has imported).

The worker is a process, not a sandbox: unsandboxed, code running as the evaluator's user
can still read the evaluator's memory through the operating system (``/proc``, ptrace).
:mod:`.sandbox` wraps the worker in bubblewrap for code that is not ours.
"""

from __future__ import annotations

import builtins
import json
import os
import pickle
import signal
import socket
import struct
import subprocess
import sys
import traceback
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from langgoal_envs.agents import OUR_PACKAGES  # whose exception classes an agent's error may come back as

#: Largest reply the evaluator reads (bytes): a batch of 50 actions is a few hundred; a traceback fits.
MAX_REPLY = 1 << 20
_HEADER = struct.Struct(">Q")
#: Threads of the numeric libraries an agent may use; a worker computes on one (see runner.one_compute_thread).
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class AgentProcessError(RuntimeError):
    """The agent's worker process misbehaved: a malformed reply, or an answer it should not give."""


class AgentProcessDied(AgentProcessError):
    """The agent's worker process ended (killed, crashed, or out of memory) while the evaluator waited."""


class AgentTimeout(AgentProcessError):
    """The agent did not answer within the sandbox's time limit; its worker was killed."""


class PrivilegeError(ValueError):
    """An agent with ``bind(env)`` run unprivileged: it is never handed the env there."""


# ------------------------------------------------------------------ framing
def _send(sock: socket.socket, payload: bytes) -> None:
    sock.sendall(_HEADER.pack(len(payload)) + payload)


def _recv_exact(sock: socket.socket, n: int) -> bytes | None:
    buf = bytearray(n)
    view, got = memoryview(buf), 0
    while got < n:
        k = sock.recv_into(view[got:])
        if k == 0:
            return None
        got += k
    return bytes(buf)


def _recv(sock: socket.socket, limit: int | None = None) -> bytes | None:
    """One frame, or None at end of stream; a frame over ``limit`` bytes is an AgentProcessError."""
    head = _recv_exact(sock, _HEADER.size)
    if head is None:
        return None
    (n,) = _HEADER.unpack(head)
    if limit is not None and n > limit:
        raise AgentProcessError(f"the agent's worker sent a reply of {n:,} bytes; the limit is {limit:,}")
    return _recv_exact(sock, n)


# ------------------------------------------------------------------ evaluator side
def _worker_env(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """The worker's environment: the caller's, its ``sys.path`` as ``PYTHONPATH`` (agent modules import as
    here), one compute thread, and ``extra`` on top."""
    env = dict(os.environ)
    paths = [p or os.getcwd() for p in sys.path]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    for var in THREAD_VARS:
        env[var] = "1"
    env.update(extra or {})
    return env


class AgentProcess:
    """The evaluator's handle on one worker process; :meth:`build` makes an agent there (a :class:`RemoteAgent`).

    ``wrap`` prefixes the worker's command line (a sandbox); ``env`` replaces its environment
    (default :func:`_worker_env`); ``reply_timeout`` (seconds, None: no limit) bounds every wait for
    an answer, ``build_timeout`` the wait for a build (imports, checkpoint loading); ``limits``
    (``resource`` name -> value) are set by the worker on itself before any agent code runs;
    ``note`` is added to the message when the worker dies (its limits, say).
    """

    def __init__(self, *, wrap: Sequence[str] = (), env: Mapping[str, str] | None = None,
                 reply_timeout: float | None = None, build_timeout: float | None = None,
                 limits: Mapping[str, int] | None = None, note: str = "") -> None:
        parent, child = socket.socketpair()
        self.reply_timeout, self.build_timeout, self.note, self.wrapped = reply_timeout, build_timeout, note, bool(wrap)
        bounds = {str(k): int(v) for k, v in (limits or {}).items()}
        code = f"from langgoal_envs.evaluation.agent_process import serve; serve({child.fileno()}, {bounds!r})"
        try:
            self.proc = subprocess.Popen([*wrap, sys.executable, "-c", code], pass_fds=(child.fileno(),),
                                         env=dict(env) if env is not None else _worker_env(), stdin=subprocess.DEVNULL,
                                         stdout=2)  # agent prints go to stderr, not the tables
        except BaseException:
            parent.close()
            raise
        finally:
            child.close()
        self.sock = parent
        self.sock.settimeout(reply_timeout)

    @property
    def alive(self) -> bool:
        """Whether the worker is still running."""
        return self.proc.poll() is None

    def build(self, spec: Any, *, env_id: str, observation_space: gym.Space, action_space: gym.Space,
              training_seed: int | None = None, agent_kwargs: Mapping[str, Any] | None = None) -> RemoteAgent:
        """Build the agent in the worker (replacing the one it held); refuses one that has ``bind``."""
        reply = self._call(("build", {"spec": spec, "env_id": env_id, "observation_space": observation_space,
                                      "action_space": action_space, "training_seed": training_seed,
                                      "agent_kwargs": dict(agent_kwargs or {})}),
                           timeout=self.build_timeout, what=f"building the agent for {env_id}")
        if reply.get("binds") is True:
            name = spec if isinstance(spec, str) else getattr(spec, "__qualname__", type(spec).__name__)
            raise PrivilegeError(
                f"agent {name!r} has bind(env): it wants the env, which an unprivileged agent never gets (it "
                "plays from its own process and sees only observations); run it privileged (langgoal evaluate "
                "--privileged, privileged=True), which marks its submission privileged")
        if not isinstance(reply.get("lockstep"), bool):
            raise AgentProcessError(f"the agent's worker answered the build with {_short(reply)}")
        return RemoteAgent(self, action_space, reply["lockstep"], reply.get("reset_rows") is True)

    def send(self, request: tuple) -> None:
        """Send a request that has no reply (``reset``)."""
        try:
            _send(self.sock, pickle.dumps(request, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError as err:
            self._died(err, "sending a request")

    def _call(self, request: tuple, *, timeout: float | None = None, what: str = "") -> dict[str, Any]:
        self.send(request)
        if timeout is not None:
            self.sock.settimeout(timeout)
        try:
            raw = _recv(self.sock, MAX_REPLY)
        except TimeoutError:
            self.kill()
            limit = timeout if timeout is not None else self.reply_timeout
            raise AgentTimeout(f"the agent gave no answer in {limit:g} s ({what or request[0]}); its worker was killed") from None
        except OSError as err:
            self._died(err, what or request[0])
        finally:
            if timeout is not None:
                self.sock.settimeout(self.reply_timeout)
        if raw is None:
            self._died(None, what or request[0])
        try:
            reply = json.loads(raw)
        except (ValueError, RecursionError):
            raise AgentProcessError(f"the agent's worker sent a reply that is not JSON: {raw[:80]!r}") from None
        if not isinstance(reply, dict):
            raise AgentProcessError(f"the agent's worker sent {_short(reply)}; replies are objects")
        if "error" in reply:
            raise _rebuilt_error(reply["error"])
        return reply

    def _died(self, err: BaseException | None, what: str) -> None:
        try:
            code = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.kill()
            code = self.proc.returncode
        if code is not None and self.wrapped and code > 128:  # a wrapper (bwrap) exits 128 + the signal its child died of
            code = 128 - code
        try:
            how = f"killed by signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit status {code}"
        except ValueError:
            how = f"exit status {code}"
        note = f"; {self.note}" if self.note else ""
        raise AgentProcessDied(f"the agent's worker process (pid {self.proc.pid}) ended ({how}) while {what}{note}") from err

    def kill(self) -> None:
        """End the worker now."""
        if self.alive:
            self.proc.kill()
        self.proc.wait()
        self.sock.close()

    def close(self) -> None:
        """Ask the worker to exit; kill it if it does not within a few seconds."""
        if self.alive:
            try:
                _send(self.sock, pickle.dumps(("close",)))
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self.kill()

    def __enter__(self) -> AgentProcess:  # noqa: PYI034 (not subclassed)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RemoteAgent:
    """An agent in a worker process, as the runner plays it: ``reset``, ``act``, ``act_batch``, ``lockstep``."""

    def __init__(self, process: AgentProcess, action_space: gym.Space, lockstep: bool, rows: bool = False) -> None:
        self.process, self.action_space, self.lockstep = process, action_space, lockstep
        if rows:  # the agent takes each lockstep row's agent seed
            self.reset_rows = self._reset_rows

    def reset(self, seed: int | None = None) -> None:
        """Start an episode (``seed``: its agent seed, or None)."""
        self.process.send(("reset", None if seed is None else int(seed)))

    def _reset_rows(self, seeds: Sequence[int | None]) -> None:
        self.process.send(("reset_rows", [None if s is None else int(s) for s in seeds]))

    def act(self, observation: Mapping[str, Any]) -> Any:
        """The agent's action for one observation, checked against the action space."""
        reply = self.process._call(("act", observation))
        return checked_action(reply.get("action"), self.action_space)

    def act_batch(self, observations: Mapping[str, Any], starts: Any = None) -> list[Any]:
        """One action per row of a stacked batch (the runner names a wrong count)."""
        reply = self.process._call(("act_batch", observations, None if starts is None else np.asarray(starts, dtype=bool)))
        actions = reply.get("actions")
        if not isinstance(actions, list):
            raise ValueError(f"act_batch returned {_short(actions)}; it must return one action per row")
        return [checked_action(a, self.action_space) for a in actions]


def checked_action(value: Any, space: gym.Space) -> Any:
    """An action from a worker's reply as the env takes it; a ValueError naming it unless the space holds it."""
    if isinstance(space, gym.spaces.Discrete):
        if isinstance(value, bool) or not isinstance(value, int) or not space.start <= value < space.start + space.n:
            raise ValueError(f"the agent's action {_short(value)} is not in the action space {space} (an int "
                             f"{space.start}..{space.start + space.n - 1})")
        return value
    try:
        action = np.asarray(value, dtype=space.dtype)
    except (TypeError, ValueError):
        action = None
    if action is None or not space.contains(action):
        raise ValueError(f"the agent's action {_short(value)} is not in the action space {space}")
    return action


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _rebuilt_error(info: Any) -> BaseException:
    """The agent's exception as raised here: the first type of its MRO that is built in, or a LangGoal class
    already imported in this process (nothing is imported on a worker's word); its traceback as a note."""
    if not isinstance(info, dict):
        return AgentProcessError(f"the agent's worker sent a malformed error: {_short(info)}")
    message = str(info.get("message", ""))[:10_000]
    cls: type[BaseException] = RuntimeError
    for name in info.get("types", []) if isinstance(info.get("types"), list) else []:
        module, _, qualname = str(name).rpartition(".")
        found = None
        if module == "builtins":
            found = getattr(builtins, qualname, None)
        elif module.split(".")[0] in OUR_PACKAGES and module in sys.modules:
            found = getattr(sys.modules[module], qualname, None)
        if isinstance(found, type) and issubclass(found, Exception) and not issubclass(found, UnicodeError):
            cls = found  # (a UnicodeError's str needs its five arguments: it is told as a RuntimeError)
            break
    err = cls.__new__(cls)
    BaseException.__init__(err, message)
    err.add_note(f"(raised by the agent in its worker process; its traceback there:)\n{str(info.get('traceback', ''))[:20_000]}")
    return err


# ------------------------------------------------------------------ worker side
def _plain(action: Any) -> Any:
    """An action as JSON holds it (numpy scalars and arrays become numbers and lists)."""
    if isinstance(action, np.generic):
        return action.item()
    if isinstance(action, np.ndarray):
        return action.tolist()
    return action


def _error(err: BaseException) -> dict[str, Any]:
    types = [f"{c.__module__}.{c.__qualname__}" for c in type(err).__mro__ if issubclass(c, BaseException)]
    return {"error": {"types": types, "message": str(err),
                      "traceback": "".join(traceback.format_exception(type(err), err, err.__traceback__))}}


def _die_with_parent() -> None:
    """Linux: the kernel kills this worker when the evaluator's thread that started it ends."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _limit(limits: Mapping[str, int]) -> None:
    """Set each ``resource`` limit (soft; the hard one a little above, so CPU time ends in SIGXCPU, then SIGKILL)."""
    import resource

    for name, value in limits.items():
        hard = value + 5 if name == "RLIMIT_CPU" else value
        resource.setrlimit(getattr(resource, name), (value, hard))


def serve(fd: int, limits: Mapping[str, int] | None = None) -> None:
    """The worker's loop: answer the evaluator's requests on socket ``fd`` until ``close`` or end of stream.

    ``limits`` are set first, before anything of the agent's is imported.
    """
    _die_with_parent()
    _limit(limits or {})
    sock = socket.socket(fileno=fd)
    import langgoal_envs  # noqa: F401  (registers the envs: a factory may make one of its own)
    from langgoal_envs.agents import binds, build_agent, plays_lockstep, reset_agent

    agent: Any = None
    pending: dict[str, Any] | None = None  # an error of a request without reply (reset), told with the next reply
    while True:
        raw = _recv(sock)
        if raw is None:
            return
        request = pickle.loads(raw)
        kind = request[0]
        if kind == "close":
            return
        reply: dict[str, Any]
        try:
            if kind == "build":
                agent, pending = None, None
                agent = build_agent(**request[1])
                torch = sys.modules.get("torch")
                if torch is not None:
                    torch.set_num_threads(1)
                reply = {"lockstep": plays_lockstep(agent), "binds": binds(agent),
                         "reset_rows": callable(getattr(agent, "reset_rows", None))}
            elif pending is not None:
                reply, pending = pending, None
            elif agent is None:
                reply = {"error": {"types": ["builtins.RuntimeError"], "message": f"{kind} before the agent was built"}}
            elif kind == "reset":
                reset_agent(agent, request[1])
                continue
            elif kind == "reset_rows":
                agent.reset_rows(request[1])
                continue
            elif kind == "act":
                reply = {"action": _plain(agent.act(request[1]))}
            elif kind == "act_batch":
                actions = agent.act_batch(request[1], starts=request[2])
                reply = {"actions": [_plain(a) for a in actions] if hasattr(actions, "__iter__") else _plain(actions)}
            else:
                reply = {"error": {"types": ["builtins.RuntimeError"], "message": f"unknown request {kind!r}"}}
        except Exception as err:  # noqa: BLE001  (the agent's own error: told to the evaluator, the worker goes on)
            if kind in ("reset", "reset_rows"):
                pending = _error(err)
                continue
            reply = _error(err)
        try:
            payload = json.dumps(reply, allow_nan=False).encode()
        except (TypeError, ValueError) as err:
            payload = json.dumps(_error(TypeError(f"the agent's {kind} returned something that is not an action "
                                                  f"(a number or a list of numbers): {err}"))).encode()
        _send(sock, payload)
