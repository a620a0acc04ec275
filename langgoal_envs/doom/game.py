"""One ViZDoom engine process for a language room: start, place objects, act, close.

The engine is a separate process talking to Python through shared memory.
:class:`DoomEngine` owns one and guarantees:

* every file it needs (the generated map, ``_vizdoom.ini``) lives in a private
  temporary directory, never in the working directory;
* the engine process is killed by the kernel if its Python process dies
  (``setpriv --pdeathsig``), and what a killed process left behind (temp
  dir, shared memory) is swept by the next engine started (:func:`sweep_stale`);
* :meth:`DoomEngine.close` is idempotent and frees the engine process, its
  shared memory and the temporary directory, at once even when the engine is
  stopped (``SIGSTOP``) or hung; it also runs when the object is
  garbage-collected or the interpreter exits;
* an engine that died or stopped answering raises :class:`DoomEngineError`
  with a clear message instead of hanging or segfaulting later: every call
  into the engine runs under a deadline (``timeout_s``, 60 s by default, far
  above the under-a-millisecond a step takes). A watchdog thread per engine
  kills the engine process (SIGKILL, which also ends a SIGSTOPped one) when
  a call outlives it; the blocked ViZDoom call then returns with an error,
  raised as :class:`DoomEngineError` naming the deadline. Reads that do not
  reach the engine (the agent's pose, velocity) first check that the engine
  process is alive, so a dead engine never answers with stale values. The
  engine's pid is learnt once, when it starts: a ``/tmp`` cleaner that
  removes the pid file later does not blind the watchdog.

Placement uses console commands (``+sv_cheats 1``): ``warp X Y`` moves the
player and ``summon Class`` spawns an object ``16 + 2 * radius`` units in
front of it. Right after ``new_episode()`` the player faces 90 degrees, so each
object at ``(x, y)`` is summoned from ``(x, y - d)``; the agent is then warped
to its start and turned to its facing with the ``TURN_LEFT_RIGHT_DELTA``
button, all within the first tic. Pickups are spawned as their non-vanishing
copies (:attr:`~langgoal_envs.doom.objects.DoomObject.engine_name`) unless
``vanishing_pickups=True`` (the engine's own classes, used to measure what
vanishing does: :mod:`langgoal_envs.doom.fidelity`).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
import signal
import tempfile
import threading
import time
import weakref
from collections.abc import Sequence

import numpy as np

from langgoal_envs.extras import missing_extra

try:
    import vizdoom as vzd
except ImportError as _error:  # the optional extra
    raise missing_extra("doom", "the Doom envs (ViZDoom)", _error) from _error

from langgoal_envs.doom.objects import OBJECTS, PLAYER_RADIUS
from langgoal_envs.doom.wad import MAP_NAME, write_room_wad

#: Buttons, in this order: MOVE_FORWARD (binary), TURN_LEFT_RIGHT_DELTA
#: (value v turns the player by -v degrees per tic, history-free).
BUTTONS = (vzd.Button.MOVE_FORWARD, vzd.Button.TURN_LEFT_RIGHT_DELTA)
VARIABLES = (vzd.GameVariable.POSITION_X, vzd.GameVariable.POSITION_Y, vzd.GameVariable.ANGLE)
#: Doom's player physics per tic (measured, tested): v <- FRICTION * v + THRUST * heading while walking.
FRICTION = 0.90625
THRUST = 0.78125
#: Episodes start after this many tics, as in the original (its ``set_episode_start_time(10)``);
#: the engine ignores input for the first 7 tics of an episode anyway.
EPISODE_START_TIME = 10
#: Default deadline (seconds) of one call into the engine: generous, a step takes under a millisecond.
DEFAULT_TIMEOUT_S = 60.0
PID_FILE = "engine.pid"
SPAWN_ANGLE = 90.0
_ENGINE_ERRORS = (
    vzd.ViZDoomUnexpectedExitException,
    vzd.ViZDoomIsNotRunningException,
    vzd.ViZDoomErrorException,
    vzd.MessageQueueException,
    vzd.SharedMemoryException,
)

#: Screen modes the engine renders natively: (width, height) -> enum.
RESOLUTIONS: dict[tuple[int, int], "vzd.ScreenResolution"] = {}
for _name in dir(vzd.ScreenResolution):
    if _name.startswith("RES_"):
        _w, _h = (int(v) for v in _name[4:].split("X"))
        RESOLUTIONS[(_w, _h)] = getattr(vzd.ScreenResolution, _name)


class DoomEngineError(RuntimeError):
    """The ViZDoom engine process died, stopped answering, was closed, or failed to start."""


def check_timeout(timeout_s: object) -> float:
    """``timeout_s`` as a float, or a ``ValueError`` naming it (a positive, finite number of seconds)."""
    ok = isinstance(timeout_s, (int, float, np.integer, np.floating)) and not isinstance(timeout_s, (bool, np.bool_))
    if not ok or not math.isfinite(timeout_s) or timeout_s <= 0:
        raise ValueError(f"timeout_s={timeout_s!r}; give the engine's deadline per call as a positive number of seconds")
    return float(timeout_s)


_CWD_LOCK = threading.Lock()


@contextlib.contextmanager
def _inside(directory: str):
    """Run with ``directory`` as working directory: the engine writes ``_vizdoom/`` into the working directory."""
    with _CWD_LOCK:
        here = os.getcwd()
        os.chdir(directory)
        try:
            yield
        finally:
            os.chdir(here)


TMP_PREFIX = "langgoal-doom-"
OWNER_FILE = "owner"
SHM_DIR = "/dev/shm"
#: ViZDoom's shared-memory names: one of these prefixes + the instance id (``ViZDoomController.h``).
SHM_PREFIXES = ("ViZDoomSM", "ViZDoomMQCtr", "ViZDoomMQDoom")
#: An instance id as ViZDoom makes them: 10 ASCII letters and digits (``generateInstanceId``).
INSTANCE_ID = re.compile(r"[A-Za-z0-9]{10}")


def _write_owner(directory: str, instance_id: str) -> None:
    """Record which process owns the engine of ``directory`` and its shared-memory instance id."""
    with open(os.path.join(directory, OWNER_FILE), "w", encoding="ascii") as f:
        f.write(f"{os.getpid()} {instance_id}\n")


def sweep_stale() -> list[str]:
    """Remove what engines of dead processes left behind; the removed temp dirs.

    A process killed outright (SIGKILL, a crash) cannot run ``close()``: its
    engine dies with it (see :func:`_launcher`) but its temp dir and its 3
    shared-memory entries stay. Every new engine removes those of engines
    whose owner process no longer exists: only directories of this user that
    this module created (identified by their owner file), and of their shared
    memory only the entries named exactly after the recorded instance id and
    mapped by no live process. An owner file is only a claim (anyone can write
    one in ``/tmp``); it never costs a live engine, ours or another
    program's, its shared memory.
    """
    removed = []
    root = tempfile.gettempdir()
    try:
        names = os.listdir(root)
    except OSError:
        return removed
    stale: list[tuple[str, str]] = []
    for name in names:
        directory = os.path.join(root, name)
        if not name.startswith(TMP_PREFIX):
            continue
        try:
            if os.stat(directory).st_uid != os.getuid():
                continue  # another user's: not ours to judge
            with open(os.path.join(directory, OWNER_FILE), encoding="ascii") as f:
                pid_text, instance_id = f.read().split()
            pid = int(pid_text)
        except (OSError, ValueError):
            continue  # starting up right now, or not ours
        if pid == os.getpid() or os.path.exists(f"/proc/{pid}"):
            continue
        stale.append((directory, instance_id))
    entries = [os.path.join(SHM_DIR, prefix + instance_id) for _, instance_id in stale
               if INSTANCE_ID.fullmatch(instance_id) for prefix in SHM_PREFIXES]
    entries = [e for e in entries if os.path.exists(e)]
    in_use = _mapped(entries) if entries else set()
    for entry in entries:
        if entry not in in_use:
            with contextlib.suppress(OSError):
                os.remove(entry)
    for directory, _ in stale:
        shutil.rmtree(directory, ignore_errors=True)
        removed.append(directory)
    return removed


def _mapped(paths: Sequence[str]) -> set[str]:
    """Those of ``paths`` that some live process has mapped (what ViZDoom does with its shared memory).

    Reads every readable ``/proc/PID/maps``; processes of other users are
    unreadable, but their entries in ``/dev/shm`` (a sticky directory) are not
    ours to remove anyway.
    """
    wanted, found = set(paths), set()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps", encoding="utf-8", errors="replace") as f:
                for line in f:
                    path = line.rstrip("\n").partition("/")[2]
                    if path and "/" + path in wanted:
                        found.add("/" + path)
        except OSError:
            continue
    return found


def _launcher(directory: str, engine: str) -> str | None:
    """A launcher script that records the engine's pid and starts it with a parent-death signal.

    ViZDoom's engine outlives a Python process that is killed (SIGKILL,
    SIGTERM, a crash) and keeps its shared memory. Started through
    ``setpriv --pdeathsig KILL`` (util-linux; skipped where it is missing),
    the kernel kills the engine as soon as the thread that launched it, and
    so its Python process, dies. The script writes its pid (which ``exec``
    keeps) to :data:`PID_FILE`: the watchdog and the liveness check need it.
    ``None`` if the engine binary is not where ViZDoom says.
    """
    if not os.path.isfile(engine):
        return None
    setpriv = shutil.which("setpriv")
    reaper = f'"{setpriv}" --pdeathsig KILL -- ' if setpriv else ""
    path = os.path.join(directory, "vizdoom-engine")
    with open(path, "w", encoding="utf-8") as f:
        f.write(f'#!/bin/sh\necho $$ > "{os.path.join(directory, PID_FILE)}"\nexec {reaper}"{engine}" "$@"\n')
    os.chmod(path, 0o700)
    return path


class _Watchdog:
    """Kills the engine process when a call into it outlives its deadline.

    Shared by the engine and its watchdog thread, which holds no reference to
    the engine itself (so the engine can still be garbage-collected). A call
    sets ``busy`` to (deadline on :meth:`clock`, what it does) and clears it when
    done; the thread looks every ``timeout_s / 10`` seconds (at most 1 s).

    Deadlines run on an awake clock: a look that comes :data:`SUSPENDED_S` or more
    late means this process was suspended (``SIGSTOP``, Ctrl-Z, a host's pause),
    and the engine, a child in its process group, with it; that time is not counted.
    A training run stopped for an hour and continued was killed here before.
    """

    #: A look this much later than its interval means the process was away, not the engine late.
    SUSPENDED_S = 5.0

    def __init__(self, tmpdir: str, timeout_s: float) -> None:
        self.tmpdir, self.timeout_s = tmpdir, timeout_s
        self.busy: tuple[float, str] | None = None
        self.away_s = 0.0  # suspended time not counted by clock(); written by the watchdog thread only
        self.expired: str | None = None  # what the engine was doing when it was killed for being late
        self._pid: int | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="langgoal-doom-watchdog", daemon=True)
        self._thread.start()

    def pid(self) -> int | None:
        """The engine's pid, ``None`` while unknown.

        Read from the launcher's pid file the first time it is there, then kept:
        a ``/tmp`` cleaner may remove the file while the engine runs.
        """
        if self._pid is None:
            try:
                with open(os.path.join(self.tmpdir, PID_FILE), encoding="ascii") as f:
                    self._pid = int(f.read().strip())
            except (OSError, ValueError):
                return None
        return self._pid

    def _state(self) -> str | None:
        """The engine process's state letter (``/proc/PID/stat``), ``None`` if it is not our live engine.

        Not ours: gone, a zombie, or a process that is not this process's child
        (its pid reused after the engine was reaped).
        """
        pid = self.pid()
        try:
            with open(f"/proc/{pid}/stat", encoding="ascii") as f:
                state, ppid = f.read().rpartition(")")[2].split()[:2]
        except (OSError, ValueError):
            return None
        return None if state in ("Z", "X") or int(ppid) != os.getpid() else state

    def alive(self) -> bool:
        """Whether the engine process runs (``True`` when its pid is unknown: nothing to check)."""
        return self.pid() is None or self._state() is not None

    def kill(self) -> None:
        """SIGKILL the engine process if it is still ours and alive (this also ends a stopped one)."""
        if self.pid() is not None and self._state() is not None:
            with contextlib.suppress(OSError):
                os.kill(self._pid, signal.SIGKILL)

    def clock(self) -> float:
        """Seconds on the awake clock: ``time.monotonic()`` less the time this process was suspended."""
        return time.monotonic() - self.away_s

    def _run(self) -> None:
        interval = min(1.0, self.timeout_s / 10)
        last = time.monotonic()
        while not self._stop.wait(interval):
            now = time.monotonic()
            late = now - last - interval
            last = now
            if late >= self.SUSPENDED_S:
                self.away_s += late
            busy = self.busy
            if busy is not None and self.clock() > busy[0] and self.pid() is not None:
                self.expired = busy[1]
                self.kill()
                self.busy = None

    def stop(self) -> None:
        self._stop.set()


def _close(game: "vzd.DoomGame", tmpdir: str, watchdog: _Watchdog) -> None:
    """End the engine for good: kill its process, then let ViZDoom free its shared memory.

    ViZDoom's ``close()`` asks the engine to quit and then waits for its process
    to exit while holding the GIL: a stopped or hung engine would never let it
    return, and no Python thread (the watchdog) could run meanwhile, at
    interpreter exit too. Killed first, the engine has exited by then. Nothing
    is lost: it has nothing to save, and its files live in ``tmpdir``.
    """
    watchdog.kill()
    try:
        game.close()
    finally:
        watchdog.busy = None
        watchdog.stop()
        shutil.rmtree(tmpdir, ignore_errors=True)


class DoomEngine:
    """A headless ViZDoom process rendering a square room of ``side`` units at ``width x height``.

    ``labels=True`` also enables the labels buffer and the objects' info (used
    once to crop object thumbnails for the HUD, and by tests to check
    placement; they slow rendering, so the envs' engines leave them off).
    ``timeout_s``: the deadline of each call into the engine (module doc).
    ``vanishing_pickups``: spawn the engine's own pickup classes, which vanish
    when touched, instead of their copies that stay.
    """

    def __init__(self, side: int, width: int, height: int, labels: bool = False,
                 timeout_s: float = DEFAULT_TIMEOUT_S, vanishing_pickups: bool = False) -> None:
        if (width, height) not in RESOLUTIONS:
            raise ValueError(f"{width}x{height} is not a ViZDoom screen mode; choose one of {sorted(RESOLUTIONS)}")
        check_timeout(timeout_s)
        self.side, self.width, self.height = side, width, height
        self.timeout_s = float(timeout_s)
        self._class_names = [o.name if vanishing_pickups else o.engine_name for o in OBJECTS]
        sweep_stale()
        self.tmpdir = tempfile.mkdtemp(prefix=TMP_PREFIX)
        with _inside(self.tmpdir):
            game = vzd.DoomGame()
        self._game = game
        self._watchdog = _Watchdog(self.tmpdir, self.timeout_s)
        self._finalizer = weakref.finalize(self, _close, game, self.tmpdir, self._watchdog)
        try:
            wad = write_room_wad(os.path.join(self.tmpdir, "room.wad"), side)
            engine = game.get_vizdoom_path() or os.path.join(os.path.dirname(vzd.__file__), "vizdoom")
            launcher = _launcher(self.tmpdir, engine)
            if launcher is not None:
                game.set_vizdoom_path(launcher)
            game.set_doom_config_path(os.path.join(self.tmpdir, "_vizdoom.ini"))
            game.set_doom_scenario_path(str(wad))
            game.set_doom_map(MAP_NAME.lower())
            game.set_screen_resolution(RESOLUTIONS[(width, height)])
            game.set_screen_format(vzd.ScreenFormat.RGB24)
            game.set_labels_buffer_enabled(labels)
            game.set_objects_info_enabled(labels)
            for setter in ("hud", "crosshair", "weapon", "decals", "particles", "messages", "screen_flashes", "corpses"):
                getattr(game, f"set_render_{setter}")(False)
            game.set_window_visible(False)
            game.set_sound_enabled(False)
            game.set_available_buttons(list(BUTTONS))
            game.set_available_game_variables(list(VARIABLES))
            game.set_episode_start_time(EPISODE_START_TIME)
            game.set_episode_timeout(0)
            game.set_mode(vzd.Mode.PLAYER)
            game.add_game_args("+sv_cheats 1")
            with _inside(self.tmpdir), self._deadline("starting"):
                game.init()
            self._watchdog.pid()  # learnt now, while the launcher's pid file surely exists
            _write_owner(self.tmpdir, game.get_instance_id())
        except Exception as error:
            late = self._watchdog.expired
            self.close()
            if late is not None:
                raise DoomEngineError(f"the ViZDoom engine did not start within timeout_s={self.timeout_s:g} s "
                                      "and was killed") from error
            raise DoomEngineError(f"the ViZDoom engine failed to start: {error}") from error

    # ------------------------------------------------------------------ state
    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run (or the object was finalised)."""
        return not self._finalizer.alive

    @property
    def game(self) -> "vzd.DoomGame":
        """The underlying ``DoomGame``; raises once closed."""
        if self.closed:
            raise DoomEngineError("the Doom engine is closed; create a new env (close() ends it for good)")
        return self._game

    @contextlib.contextmanager
    def _deadline(self, doing: str):
        """Run a call into the engine under the watchdog's deadline."""
        self._watchdog.busy = (self._watchdog.clock() + self.timeout_s, doing)
        try:
            yield
        finally:
            self._watchdog.busy = None

    def _failed(self, error: BaseException, doing: str) -> DoomEngineError:
        late = self._watchdog.expired
        self.close()
        if late is not None:
            return DoomEngineError(
                f"the ViZDoom engine did not answer within timeout_s={self.timeout_s:g} s while {late} "
                "(stopped or hung) and was killed; the env is unusable, create a new one"
            )
        return DoomEngineError(
            f"the ViZDoom engine process stopped while {doing} ({type(error).__name__}: {error}); "
            "the env is unusable, create a new one"
        )

    def _check_alive(self, doing: str) -> "vzd.DoomGame":
        """The game, after checking that its engine process still runs (reads that do not reach it)."""
        game = self.game
        if not self._watchdog.alive():
            raise self._failed(RuntimeError("the engine process is gone"), doing)
        return game

    # ------------------------------------------------------------ episodes
    def start(self, objects: Sequence[tuple[int, float, float]], agent: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """New episode with ``objects`` (class index, x, y) and the agent at (x, y, angle degrees).

        Returns the first frame and the agent's (x, y, angle).
        """
        game = self.game
        try:
            with self._deadline("starting an episode"):
                game.new_episode()
                for index, x, y in objects:
                    obj = OBJECTS[index]
                    offset = PLAYER_RADIUS + 2 * obj.radius
                    game.send_game_command(f"warp {int(round(x))} {int(round(y - offset))}")
                    game.send_game_command(f"summon {self._class_names[index]}")
                ax, ay, angle = agent
                game.send_game_command(f"warp {int(round(ax))} {int(round(ay))}")
                # One tic turning from the spawn angle: v turns by -v degrees.
                turn = (angle - SPAWN_ANGLE + 180.0) % 360.0 - 180.0
                game.make_action([0, -turn], 1)
                state = game.get_state()
            return state.screen_buffer, state.game_variables
        except _ENGINE_ERRORS as error:
            raise self._failed(error, "starting an episode") from error

    def act(self, buttons: list[float], tics: int) -> tuple[np.ndarray, np.ndarray]:
        """Hold ``buttons`` for ``tics`` tics; the new frame (H, W, 3 uint8) and (x, y, angle)."""
        try:
            with self._deadline("stepping"):
                self._game.make_action(buttons, tics)
                state = self._game.get_state()
            return state.screen_buffer, state.game_variables
        except _ENGINE_ERRORS as error:
            raise self._failed(error, "stepping") from error
        except AttributeError as error:  # get_state() is None: the episode ended inside the engine
            raise self._failed(error, "stepping") from error

    def pose(self) -> tuple[float, float, float]:
        """The agent's (x, y, angle degrees)."""
        try:
            g = self._check_alive("reading the agent's pose")
            return (
                g.get_game_variable(vzd.GameVariable.POSITION_X),
                g.get_game_variable(vzd.GameVariable.POSITION_Y),
                g.get_game_variable(vzd.GameVariable.ANGLE),
            )
        except _ENGINE_ERRORS as error:
            raise self._failed(error, "reading the agent's pose") from error

    def velocity(self) -> tuple[float, float]:
        """The agent's (vx, vy) in map units per tic."""
        try:
            g = self._check_alive("reading the agent's velocity")
            return g.get_game_variable(vzd.GameVariable.VELOCITY_X), g.get_game_variable(vzd.GameVariable.VELOCITY_Y)
        except _ENGINE_ERRORS as error:
            raise self._failed(error, "reading the agent's velocity") from error

    def close(self) -> None:
        """Stop the engine process and free its shared memory and temp files; safe to call again."""
        self._finalizer()
