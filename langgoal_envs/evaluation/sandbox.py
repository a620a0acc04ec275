"""The sandbox of agent code that is not ours: bubblewrap around the agent's worker process, with resource limits.

``langgoal leaderboard verify`` and ``reproduce`` run an agent that is not one of this project's
(:func:`langgoal_envs.agents.is_ours`) in its worker process (:mod:`.agent_process`) under Debian's
bubblewrap (``bwrap``, ``apt-get install bubblewrap``):

* every namespace of its own (``--unshare-all``): no network but its own loopback, no view of the
  evaluator's or any other process, its own IPC and host name; ``--cap-drop ALL``, ``--new-session``
  (no terminal to inject into) and ``--die-with-parent``;
* a file system of read-only binds of what Python and the agent need (the system's ``/usr`` and
  libraries, a few files of ``/etc``, the interpreter and virtual environment, every ``sys.path``
  folder, the working folder, the folder of a ``path/to/file.py:factory`` spec's file, and the
  paths the agent's keyword arguments name), its own ``/dev``, ``/proc`` and an empty tmpfs
  ``/tmp`` as home; nothing else of the machine (home folders, keys) is there, and nothing it
  writes outlives it;
* an environment of its own (``PATH``, ``PYTHONPATH``, ``HOME=/tmp``, locale, one compute thread):
  none of the evaluator's variables (tokens, keys) is passed on;
* resource limits the worker sets on itself before any agent code runs (``resource.setrlimit``,
  soft and hard, and without capabilities it cannot raise them): CPU seconds, address space,
  the size of any file it writes, no core dumps; and a wall-clock limit on every answer, after
  which the evaluator kills it.

Not bounded: the number of processes (``RLIMIT_NPROC`` counts every process of the user on the
machine, so it cannot be set for one sandbox) and the total size of ``/tmp`` (bubblewrap 0.8 has
no ``--size``; each file is bounded). Where ``bwrap`` is missing or cannot make namespaces, verify
refuses to run the agent (:class:`SandboxUnavailable`) unless told ``--no-sandbox``.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from langgoal_envs.evaluation.agent_process import THREAD_VARS, AgentProcess

#: Files of /etc a Python process may read (the loader's cache, users, time zone, certificates).
ETC = ("ld.so.cache", "ld.so.conf", "ld.so.conf.d", "alternatives", "localtime", "passwd", "group",
       "nsswitch.conf", "ssl", "ca-certificates")
#: System folders bound read-only.
SYSTEM = ("/usr", "/bin", "/sbin", "/lib", "/lib32", "/lib64", "/libx32")
#: Variables of the evaluator's environment the sandbox keeps (everything else is dropped).
KEPT_VARS = ("LANG", "LC_ALL", "LC_CTYPE", "TZ", "SDL_VIDEODRIVER", "SDL_AUDIODRIVER", "HF_HUB_OFFLINE",
             "PYGAME_HIDE_SUPPORT_PROMPT")


class SandboxUnavailable(RuntimeError):
    """``bwrap`` is missing or cannot make namespaces here."""


class SandboxRefused(RuntimeError):
    """A run the sandbox cannot hold: a privileged agent that is not ours (it would share the evaluator's process)."""


@dataclass(frozen=True)
class Sandbox:
    """Limits of a sandboxed agent worker (see the module docstring); :meth:`start` starts one.

    ``cpu_seconds``: CPU time of the worker over its life (it serves the runs of its process with the
    same sandbox: a verification's replay and fresh runs);
    ``memory_bytes``: its address space; ``file_bytes``: any file it writes; ``reply_timeout`` /
    ``build_timeout``: wall seconds for an answer / for building the agent; ``paths``: files or
    folders it reads besides code (a checkpoint), bound read-only.
    """

    cpu_seconds: int = 3600
    memory_bytes: int = 4 << 30
    file_bytes: int = 256 << 20
    reply_timeout: float = 300.0
    build_timeout: float = 600.0
    paths: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("cpu_seconds", "memory_bytes", "file_bytes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}={value!r}; it must be a positive int")
        for name in ("reply_timeout", "build_timeout"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ValueError(f"{name}={value!r}; it must be a positive number of seconds")

    def limits(self) -> dict[str, int]:
        """The resource limits the worker sets on itself: ``resource`` name -> value."""
        return {"RLIMIT_CPU": self.cpu_seconds, "RLIMIT_AS": self.memory_bytes, "RLIMIT_FSIZE": self.file_bytes,
                "RLIMIT_CORE": 0}

    def start(self) -> AgentProcess:
        """A sandboxed worker (bubblewrap checked first)."""
        require_bwrap()
        note = (f"sandboxed: killed past {self.cpu_seconds:,} CPU seconds or {self.memory_bytes / 2**30:g} GiB of "
                f"address space; files up to {self.file_bytes / 2**20:g} MiB")
        return AgentProcess(wrap=bwrap_command(self.paths), env=environment(), reply_timeout=self.reply_timeout,
                            build_timeout=self.build_timeout, limits=self.limits(), note=note)


def environment() -> dict[str, str]:
    """The sandboxed worker's environment: what Python needs, none of the evaluator's other variables."""
    env = {k: os.environ[k] for k in KEPT_VARS if k in os.environ}
    paths = [p or os.getcwd() for p in sys.path]
    env.update(PATH="/usr/local/bin:/usr/bin:/bin", HOME="/tmp", TMPDIR="/tmp", PYTHONDONTWRITEBYTECODE="1",
               PYTHONPATH=os.pathsep.join(dict.fromkeys(paths)))
    env.update({var: "1" for var in THREAD_VARS})
    return env


def read_only_paths(paths: Sequence[str] = ()) -> list[str]:
    """Every path bound read-only, parents before children, none inside another: system, interpreter, code, data."""
    wanted = [*SYSTEM, *(f"/etc/{name}" for name in ETC), sys.prefix, sys.base_prefix, sys.exec_prefix,
              str(Path(os.path.realpath(sys.executable)).parent.parent), os.getcwd(),
              *(p or os.getcwd() for p in sys.path), *paths]
    found = sorted({os.path.realpath(p) for p in wanted if os.path.exists(p)}, key=lambda p: (p.count("/"), p))
    kept: list[str] = []
    for p in found:
        if not any(p == k or p.startswith(k.rstrip("/") + "/") for k in kept):
            kept.append(p)
    return kept


def bwrap_command(paths: Sequence[str] = ()) -> list[str]:
    """The ``bwrap`` command line a sandboxed worker runs under (its own command follows)."""
    cmd = [shutil.which("bwrap") or "bwrap", "--unshare-all", "--die-with-parent", "--new-session", "--cap-drop", "ALL",
           "--hostname", "sandbox", "--dev", "/dev", "--proc", "/proc", "--tmpfs", "/tmp"]
    for p in read_only_paths(paths):
        cmd += ["--ro-bind", p, p]
    # symlinks of the system folders (/lib -> usr/lib on merged-/usr systems) resolve to bound paths
    for p in SYSTEM:
        if os.path.islink(p) and os.path.realpath(p) != p:
            cmd += ["--symlink", os.readlink(p), p]
    return [*cmd, "--chdir", os.getcwd()]


@functools.cache
def _bwrap_works() -> str | None:
    """None if ``bwrap`` runs a command in fresh namespaces here, else why not (checked once per process)."""
    exe = shutil.which("bwrap")
    if exe is None:
        return "bwrap is not installed"
    try:
        done = subprocess.run([exe, "--unshare-all", "--die-with-parent", "--ro-bind", "/", "/", "true"],
                              capture_output=True, text=True, timeout=60, check=False)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f"bwrap did not run: {err}"
    return None if done.returncode == 0 else f"bwrap cannot make namespaces here: {done.stderr.strip()[:300]}"


def require_bwrap() -> None:
    """Raise :class:`SandboxUnavailable`, saying what to do, unless bubblewrap works here."""
    problem = _bwrap_works()
    if problem is not None:
        raise SandboxUnavailable(
            f"{problem}; verify and reproduce run an agent that is not LangGoal's own only in a bubblewrap sandbox: "
            "install it (apt-get install bubblewrap), or pass --no-sandbox (sandbox=False) to run the agent's code "
            "unsandboxed, with your files, your network and your user's rights")


def sandbox_for(agent: Any, agent_kwargs: Mapping[str, Any] | None, *, privileged: bool,
                sandboxed: bool = True) -> Sandbox | None:
    """The sandbox verify and reproduce run ``agent`` in: None for one of ours or with ``sandboxed=False``.

    A privileged agent that is not ours is refused (:class:`SandboxRefused`): it runs in the
    evaluator's process, handed the env, where no sandbox can hold it. Bubblewrap is checked now.
    """
    from langgoal_envs.agents import is_ours, spec_file

    if not sandboxed or is_ours(agent):
        return None
    name = agent if isinstance(agent, str) else getattr(agent, "__qualname__", type(agent).__name__)
    if privileged:
        raise SandboxRefused(
            f"agent {name!r} is not one of LangGoal's and its entry is privileged: a privileged agent runs in the "
            "evaluator's process, handed the env, so it cannot be sandboxed; verify it with --no-sandbox "
            "(sandbox=False) only if you trust its code")
    require_bwrap()
    file = spec_file(agent)  # a path/to/file.py:factory spec: its folder (the file and its own imports)
    return Sandbox(paths=named_paths(agent_kwargs) + ((str(file.parent),) if file else ()))


def named_paths(agent_kwargs: Mapping[str, Any] | None) -> tuple[str, ...]:
    """Existing files or folders named by the agent's string keyword arguments (a checkpoint, say)."""
    out = []
    for value in (agent_kwargs or {}).values():
        if isinstance(value, str) and value and len(value) < 4096 and os.path.exists(value):
            out.append(os.path.abspath(value))
    return tuple(out)
