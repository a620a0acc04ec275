"""Doom rooms with the engine: rules, motion, HUD, bad input, process handling, teachers, batched env."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager

import gymnasium as gym
import numpy as np
import pytest

import langgoal_envs
from langgoal_envs.doom.env import ACTION_NAMES, DoomRoomEnv
from langgoal_envs.doom.expert import DoomExpert
from langgoal_envs.doom.game import DoomEngineError
from langgoal_envs.doom.hud import PAD, thumbnails
from langgoal_envs.doom.language import PHRASES
from langgoal_envs.doom.objects import OBJECT_NAMES, OBJECTS
from langgoal_envs.relabel import Episode, relabel
from langgoal_envs.teachers import ACTRCE

DOOM_IDS = tuple(langgoal_envs.DOOM_ENVS)


@contextmanager
def deadline(seconds: int):
    """Fail instead of hanging."""
    def boom(*_):
        raise TimeoutError(f"no answer within {seconds}s")
    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


class GoTo(DoomExpert):
    """The expert, sent to a chosen object instead of the target."""

    def __init__(self, index: int) -> None:
        super().__init__()
        self.index = index

    def _pick_goal(self, pos, heading):
        return self.index


def walk(env, agent, limit: int = 60):
    """Run ``agent`` until the episode ends; the last step's results."""
    agent.bind(env).reset()
    obs = None
    for _ in range(limit):
        obs, reward, terminated, truncated, info = env.step(agent.act(obs))
        if terminated or truncated:
            return obs, reward, terminated, truncated, info
    raise AssertionError("episode did not end")


@pytest.fixture(scope="module")
def easy():
    env = gym.make("LangGoal/Doom-Easy-v0")
    yield env
    env.close()


@pytest.fixture(scope="module")
def compose():
    env = gym.make("LangGoal/Doom-Compose-v0")
    yield env
    env.close()


def test_registration_and_api(easy):
    assert set(DOOM_IDS) == {f"LangGoal/Doom-{n}-v0" for n in ("Easy", "Medium", "Hard", "Hard7", "Compose")}
    core = easy.unwrapped
    assert core.action_names == ACTION_NAMES == ("turn_left", "turn_right", "forward")
    assert easy.observation_space["image"].shape == (168, 300, 3)
    assert core.max_steps == 30 and gym.make("LangGoal/Doom-Compose-v0").unwrapped.max_steps == 60
    obs, info = easy.reset(seed=0)
    assert set(info) >= {"success", "objects", "reached", "seen", "step", "mission"} and info["reached"] == ()
    assert obs["mission"] in core.missions and len(info["objects"]) == 5


@pytest.mark.parametrize("env_id", DOOM_IDS)
def test_exactly_one_valid_target_in_every_room(env_id):
    env = gym.make(env_id)
    language = env.unwrapped.language
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        present = language.present(info)
        room = env.unwrapped.room
        assert len(set(info["objects"])) == len(info["objects"]) == env.unwrapped.n_objects
        for part, target in zip(language.parts(obs["mission"]), room.targets):
            assert [i for i in range(len(present)) if PHRASES[part].describes(i, present)] == [target]
    env.close()


def test_reward_only_for_the_correct_object(easy):
    core = easy.unwrapped
    for seed in range(4):
        easy.reset(seed=seed)
        target = core.room.targets[0]
        wrong = (target + 2) % 5
        _, reward, terminated, truncated, info = walk(easy, GoTo(wrong))
        assert terminated and not truncated and reward == 0.0 and not info["success"] and info["reached"] == (wrong,)
        easy.reset(seed=seed)
        _, reward, terminated, _, info = walk(easy, GoTo(target))
        assert terminated and reward == 1.0 and info["success"] and info["reached"] == (target,)
        with pytest.raises(RuntimeError, match="reset"):
            easy.unwrapped.step(0)


def test_instruction_reward_matches_the_env(easy):
    easy.reset(seed=5)
    core = easy.unwrapped
    agent = DoomExpert().bind(easy)
    agent.reset()
    infos, rewards = [], []
    while True:
        _, r, te, tr, info = easy.step(agent.act(None))
        infos.append(info)
        rewards.append(r)
        if te or tr:
            break
    np.testing.assert_array_equal(core.instruction_reward(info["mission"], infos), rewards)


def test_motion_turns_are_exact_and_forward_builds_up_speed(easy):
    core = easy.unwrapped
    easy.reset(seed=0)
    x, y, a = core.agent_pose
    assert (x, y, a) == (128.0, 192.0, 0.0)
    per_action = 640 * 360 / 65536 * core.tics  # 17.578125 degrees
    easy.step(0)
    assert core.agent_pose[2] == pytest.approx(per_action, abs=0.01)
    easy.step(0)
    assert core.agent_pose[2] == pytest.approx(2 * per_action, abs=0.01)
    easy.step(1)
    easy.step(1)
    assert core.agent_pose[2] == pytest.approx(0.0, abs=0.01) and core.agent_pose[:2] == (x, y)  # no drift at rest
    steps = []
    for _ in range(3):
        before = core.agent_pose
        easy.step(2)
        after = core.agent_pose
        steps.append(math.dist(before[:2], after[:2]))
        assert after[1] == pytest.approx(before[1], abs=1e-3)  # straight east
    assert steps[0] == pytest.approx(10.3, abs=0.3) and steps[0] < steps[1] < steps[2]  # momentum
    before = core.agent_pose
    easy.step(0)
    assert core.agent_pose[0] > before[0] + 10  # a turn right after walking still drifts


def test_objects_stand_exactly_where_the_room_says():
    from langgoal_envs.doom.game import DoomEngine
    from langgoal_envs.doom.rooms import sample_room

    engine = DoomEngine(470, 320, 180, labels=True)
    try:
        for seed in range(5):
            room = sample_room(np.random.default_rng(seed), ("Go to the torch",), "hard", 7, 470)
            engine.start([(c, x, y) for c, (x, y) in zip(room.objects, room.positions)], room.agent)
            found = {(o.name, round(o.position_x, 3), round(o.position_y, 3))
                     for o in engine.game.get_state().objects if o.name != "DoomPlayer"}
            assert found == {(OBJECTS[c].engine_name, float(x), float(y)) for c, (x, y) in zip(room.objects, room.positions)}
    finally:
        engine.close()


def test_the_agent_faces_the_requested_angle_in_hard_mode():
    env = gym.make("LangGoal/Doom-Hard-v0")
    for seed in range(5):
        env.reset(seed=seed)
        room, pose = env.unwrapped.room, env.unwrapped.agent_pose
        assert pose[:2] == room.agent[:2]
        assert (pose[2] - room.agent[2] + 180) % 360 - 180 == pytest.approx(0, abs=0.01)
    env.close()


def test_hud_shows_thumbnails_of_reached_objects(compose):
    core = compose.unwrapped
    hud = core.hud
    size, top = hud.size, 168 - hud.height
    thumbs = thumbnails(size)
    agent = DoomExpert().bind(compose)
    for seed in range(10):  # the first episode the expert completes
        obs, info = compose.reset(seed=seed)
        assert not obs["image"][top:, : hud.width].any()  # the empty black rectangle
        agent.reset()
        seen = 0
        for _ in range(core.max_steps):
            obs, reward, terminated, truncated, info = compose.step(agent.act(obs))
            for slot, i in enumerate(info["reached"]):
                x = PAD + slot * (size + PAD)
                cls = OBJECT_NAMES.index(info["objects"][i])
                np.testing.assert_array_equal(obs["image"][top + PAD : top + PAD + size, x : x + size], thumbs[cls])
            if len(info["reached"]) == 1:
                x = PAD + size + PAD
                assert not obs["image"][top + PAD : top + PAD + size, x : x + size].any()  # second slot still empty
            seen = max(seen, len(info["reached"]))
            if terminated or truncated:
                break
        if info["success"]:
            break
    assert seen == 2 and terminated and reward == 1.0 and info["success"]
    assert all(thumbs[c].any() for c in range(len(OBJECT_NAMES)))  # every class has a real picture


def test_frame_shape_is_configurable():
    from langgoal_envs.doom.game import RESOLUTIONS
    from langgoal_envs.doom.screen import screen_mode

    modes = tuple(RESOLUTIONS)
    assert screen_mode(168, 300, modes) == screen_mode(84, 84, modes) == (400, 225)  # the original's mode
    assert screen_mode(300, 500, modes) == (640, 360)  # the smallest 16:9 mode that covers the frame
    env = DoomRoomEnv(frame_shape=(84, 84))
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (84, 84, 3) and env.observation_space.contains(obs)
    env.close()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"mode": "nightmare"}, "mode"),
        ({"n_objects": 1}, "n_objects"),
        ({"room_side": 100}, "room_side"),
        ({"tics": 0}, "tics"),
        ({"max_steps": 0}, "max_steps"),
        ({"max_steps": True}, r"max_steps=True \(bool\)"),  # True is 1 to Python: refused, not taken as T = 1
        ({"n_objects": 5.0}, r"n_objects=5.0 \(float\)"),
        ({"tics": np.True_}, "tics"),
        ({"frame_shape": (8, 8)}, "frame_shape"),
        ({"frame_shape": 84}, "frame_shape"),
        ({"frame_shape": ("a", "b")}, r"frame_shape=\('a', 'b'\); height and width must be ints"),
        ({"hud": "no"}, r"hud='no' \(str\); it must be True, False or None"),  # a truthy string switched it on
        ({"hud": 1}, r"hud=1 \(int\)"),
        ({"variant": "triple"}, "variant"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"engine_timeout": 0}, "timeout_s"),
        ({"engine_timeout": True}, "timeout_s"),
        ({"engine_timeout": float("inf")}, "timeout_s"),
        ({"instructions": "validation"}, "split"),
        ({"instructions": ["Go to the purple torch"]}, "purple"),
    ],
)
def test_bad_arguments_are_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DoomRoomEnv(**kwargs)


@pytest.mark.parametrize("num_envs", [True, 0, 2.0])
def test_batched_env_refuses_a_bad_num_envs(num_envs):
    with pytest.raises(ValueError, match=rf"num_envs={num_envs!r}"):
        gym.make_vec("LangGoal/Doom-Easy-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")


def test_batched_env_refuses_a_spin_that_is_not_a_bool():
    with pytest.raises(ValueError, match=r"spin=1 \(int\); it must be True, False or None"):
        gym.make_vec("LangGoal/Doom-Easy-v0", num_envs=1, spin=1, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_of_the_batched_env_goes_on_like_the_original(how):
    import copy
    import pickle

    vec = gym.make_vec("LangGoal/Doom-Easy-v0", num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=5)
    vec.step(np.array([2, 0]))
    twin = pickle.loads(pickle.dumps(vec)) if how == "pickle" else copy.deepcopy(vec)
    try:
        assert twin.spec == vec.spec and twin.num_envs == 2
        for actions in ([2, 2], [1, 2], [2, 2]):
            mine, theirs = vec.step(np.array(actions)), twin.step(np.array(actions))
            np.testing.assert_array_equal(mine[0]["image"], theirs[0]["image"])
            for a, b in zip(mine[1:4], theirs[1:4]):
                np.testing.assert_array_equal(a, b)
            assert list(mine[4]["reached"]) == list(theirs[4]["reached"])
            assert list(mine[4]["seen"]) == list(theirs[4]["seen"])  # rebuilt by replaying the episode
    finally:
        twin.close()
        vec.close()


def test_bad_reset_and_step_input(easy):
    with pytest.raises(ValueError, match="options"):
        easy.reset(seed=0, options={"level": 2})
    easy.reset(seed=0)
    for bad in (3, -1, 0.5, "forward", None):
        with pytest.raises(ValueError, match="action"):
            easy.unwrapped.step(bad)


def _engine_pid(tmpdir: str) -> int:
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    if tmpdir.encode() in f.read():
                        return int(pid)
            except OSError:
                pass
    raise LookupError(tmpdir)


def test_close_is_idempotent_and_frees_everything(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    from langgoal_envs.doom.game import OWNER_FILE, SHM_PREFIXES

    env = gym.make("LangGoal/Doom-Hard-v0")
    env.reset(seed=0)
    env.step(2)
    engine = env.unwrapped.engine
    tmpdir, pid = engine.tmpdir, _engine_pid(engine.tmpdir)
    assert not os.path.commonpath([tmpdir, str(tmp_path)]) == str(tmp_path)
    with open(os.path.join(tmpdir, OWNER_FILE), encoding="ascii") as f:
        instance_id = f.read().split()[1]
    # this engine's shared memory, by its own instance id (other engines on the machine may come and go meanwhile)
    shm = [os.path.join("/dev/shm", prefix + instance_id) for prefix in SHM_PREFIXES]
    assert any(os.path.exists(p) for p in shm)  # it exists while the engine runs
    env.close()
    env.close()
    assert not os.path.exists(tmpdir)
    assert not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z"
    assert not [p for p in shm if os.path.exists(p)]
    assert os.listdir(tmp_path) == []  # nothing written to the working directory
    with pytest.raises(DoomEngineError, match="closed"):
        env.reset(seed=0)


def test_a_crashed_engine_is_a_clear_error_not_a_hang():
    env = gym.make("LangGoal/Doom-Easy-v0")
    env.reset(seed=0)
    os.kill(_engine_pid(env.unwrapped.engine.tmpdir), signal.SIGKILL)
    time.sleep(0.2)
    with deadline(30), pytest.raises(DoomEngineError, match="stopped"):
        for _ in range(5):
            env.step(2)
    env.close()


def test_a_stopped_engine_is_a_clear_error_within_its_deadline():
    env = DoomRoomEnv(mode="easy", engine_timeout=2.0)
    env.reset(seed=0)
    pid = _engine_pid(env.engine.tmpdir)
    os.kill(pid, signal.SIGSTOP)  # the engine stops answering; a blocked call would wait for ever
    try:
        start = time.monotonic()
        with deadline(30), pytest.raises(DoomEngineError, match=r"did not answer within timeout_s=2 s while stepping"):
            env.step(2)
        assert time.monotonic() - start < 10
        assert not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z"  # killed
        with pytest.raises(DoomEngineError, match="closed"):
            env.reset(seed=0)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        env.close()


def test_the_engine_deadline_does_not_count_the_time_the_process_was_suspended(tmp_path):
    """A run suspended (SIGSTOP, Ctrl-Z) mid-call and continued goes on; a late engine is still killed after."""
    from langgoal_envs.doom.game import PID_FILE, _Watchdog

    engine = subprocess.Popen(["sleep", "60"])  # stands in for the engine process the watchdog guards
    (tmp_path / PID_FILE).write_text(str(engine.pid))
    watchdog = _Watchdog(str(tmp_path), timeout_s=2.0)
    try:
        watchdog.busy = (watchdog.clock() + watchdog.timeout_s, "stepping")
        # suspend this whole process for 7 s (past the 2 s deadline); a helper outside it continues it
        subprocess.Popen(["sh", "-c", f"sleep 7; kill -CONT {os.getpid()}"], start_new_session=True)
        os.kill(os.getpid(), signal.SIGSTOP)
        time.sleep(1.0)  # the watchdog has looked since (every 0.2 s)
        assert engine.poll() is None and watchdog.expired is None, "the suspended time was counted against the engine"
        assert watchdog.away_s >= 5.0
        time.sleep(2.5)  # now the call really is late on the awake clock
        assert engine.wait(timeout=5) == -signal.SIGKILL and watchdog.expired == "stepping"
    finally:
        watchdog.stop()
        engine.kill()
        engine.wait()


def test_agent_pose_of_a_killed_engine_is_an_error_not_stale_values():
    env = gym.make("LangGoal/Doom-Easy-v0")
    env.reset(seed=0)
    core = env.unwrapped
    assert core.agent_pose[:2] == core.room.agent[:2]
    os.kill(_engine_pid(core.engine.tmpdir), signal.SIGKILL)
    time.sleep(0.2)
    with pytest.raises(DoomEngineError, match="stopped while reading the agent's pose"):
        core.agent_pose
    env.close()


def test_the_engine_dies_with_its_python_process():
    code = (
        "import gymnasium as gym, langgoal_envs, os, time\n"
        "env = gym.make('LangGoal/Doom-Easy-v0'); env.reset(seed=0)\n"
        "print(env.unwrapped.engine.tmpdir, flush=True); time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        tmpdir = proc.stdout.readline().strip()
        pid = _engine_pid(tmpdir)
    finally:
        proc.kill()
        proc.wait()
    for _ in range(50):
        if not os.path.exists(f"/proc/{pid}"):
            break
        time.sleep(0.1)
    assert not os.path.exists(f"/proc/{pid}")
    # what the killed process left (temp dir, shared memory) goes with the next engine's start
    instance = open(os.path.join(tmpdir, "owner")).read().split()[1]
    assert os.path.isdir(tmpdir) and any(n.endswith(instance) for n in os.listdir("/dev/shm"))
    env = gym.make("LangGoal/Doom-Easy-v0")
    env.close()
    assert not os.path.exists(tmpdir) and not any(n.endswith(instance) for n in os.listdir("/dev/shm"))


def test_without_vizdoom_import_works_and_make_names_the_extra():
    code = (
        "import sys; sys.modules['vizdoom'] = None\n"
        "import gymnasium as gym, langgoal_envs\n"
        "assert 'LangGoal/Doom-Easy-v0' in langgoal_envs.env_ids()\n"
        "try:\n    gym.make('LangGoal/Doom-Easy-v0')\n"
        "except ImportError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    from langgoal_envs.extras import install_command

    assert install_command("doom") in out.stdout  # a checkout is told to install from itself, not PyPI


@pytest.mark.parametrize("env_id", ["LangGoal/Doom-Hard-v0", "LangGoal/Doom-Compose-v0"])
def test_relabelled_episodes_agree_with_the_teachers(env_id):
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    expert = DoomExpert().bind(env)
    given = 0
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        expert.reset()
        episode = Episode(observations=[obs])
        while not episode.done:
            action = expert.act(obs) if seed % 2 else int(rng.integers(3))
            obs, r, te, tr, info = env.step(action)
            episode.add(action, obs, r, te, tr, info)
        goals = relabel(episode, env.unwrapped.language, ACTRCE, rng)  # raises if advice and rewards disagree
        given += len(goals)
        for goal in goals:
            assert goal.rewards.sum() == goal.advice.reward
    assert given > 8
    env.close()


def test_batched_env_matches_single_envs():
    vec = gym.make_vec("LangGoal/Doom-Hard-v0", num_envs=2, vectorization_mode="vector_entry_point")
    singles = [gym.make("LangGoal/Doom-Hard-v0") for _ in range(2)]
    obs, _ = vec.reset(seed=10)
    single_obs = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    actions = np.random.default_rng(1).integers(0, 3, size=(70, 2))
    done = [False, False]
    for t in range(70):
        for i in range(2):
            np.testing.assert_array_equal(obs["image"][i], single_obs[i]["image"])
            assert obs["mission"][i] == single_obs[i]["mission"]
        obs, reward, terminated, truncated, info = vec.step(actions[t])
        for i, env in enumerate(singles):
            if done[i]:
                single_obs[i], _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                single_obs[i], r, te, tr, _ = env.step(int(actions[t, i]))
            assert (reward[i], terminated[i], truncated[i]) == (r, te, tr)
            done[i] = te or tr
    assert set(info) >= {"success", "objects", "reached", "step"}
    with pytest.raises(ValueError, match="action"):
        vec.step(np.array([0, 5]))
    vec.close()
    vec.close()
    for e in singles:
        e.close()


# A scenario with a stopped engine, run in a child process: a hang there is a timeout here, not a stuck suite.
_STOPPED_ENGINE = """
import os, signal, sys
from langgoal_envs.doom.env import DoomRoomEnv
from langgoal_envs.doom.game import PID_FILE, DoomEngineError

def engine_pid(tmpdir):
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            if tmpdir.encode() in open(f"/proc/{pid}/cmdline", "rb").read():
                return int(pid)
        except OSError:
            pass

env = DoomRoomEnv(engine_timeout=2.0)
env.reset(seed=0)
tmpdir = env.engine.tmpdir
pid = engine_pid(tmpdir)
print(tmpdir, flush=True)
if sys.argv[1] == "pid-file-removed":
    os.remove(os.path.join(tmpdir, PID_FILE))  # what a /tmp cleaner does
os.kill(pid, signal.SIGSTOP)
if sys.argv[1] == "pid-file-removed":
    try:
        env.step(2)
    except DoomEngineError as error:
        print(error)
if sys.argv[1] != "exit":
    env.close()
    print("closed:", not os.path.exists(tmpdir), flush=True)
# "exit": the interpreter exits with the env open; its finalizer closes the engine
"""


@pytest.mark.parametrize("scenario, says", [
    ("close", "closed: True"),
    ("exit", ""),
    ("pid-file-removed", "did not answer within timeout_s=2 s while stepping"),
], ids=["close", "exit", "pid-file-removed"])
def test_a_stopped_engine_hangs_neither_close_nor_exit_nor_a_step(scenario, says):
    """close() and interpreter exit kill a SIGSTOPped engine; a step fails at its deadline without the pid file."""
    done = subprocess.run([sys.executable, "-c", _STOPPED_ENGINE, scenario], capture_output=True, text=True, timeout=90,
                          check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    tmpdir = done.stdout.split()[0]
    assert says in done.stdout and (scenario == "exit" or "closed: True" in done.stdout)
    assert not os.path.exists(tmpdir)  # the engine's files went with it, at exit too


def test_the_stale_sweep_spares_the_shared_memory_of_live_engines():
    """A crafted owner file of a dead pid naming (the end of) a live engine's instance id removes nothing of it."""
    from langgoal_envs.doom.game import OWNER_FILE, TMP_PREFIX, sweep_stale

    gone = subprocess.Popen(["true"])
    gone.wait()  # a pid no process holds now
    env = DoomRoomEnv(mode="easy")
    env.reset(seed=0)
    try:
        instance = env.engine.game.get_instance_id()
        prefixes = ("ViZDoomSM", "ViZDoomMQCtr", "ViZDoomMQDoom")  # ViZDoom's names for its 3 shared-memory entries
        entries = [os.path.join("/dev/shm", prefix + instance) for prefix in prefixes]
        assert all(os.path.exists(e) for e in entries)
        crafted = []
        for claim in (instance[-3:], instance):
            directory = tempfile.mkdtemp(prefix=TMP_PREFIX)
            with open(os.path.join(directory, OWNER_FILE), "w") as f:
                f.write(f"{gone.pid} {claim}\n")
            crafted.append(directory)
        removed = sweep_stale()
        assert set(crafted) <= set(removed) and not any(os.path.exists(d) for d in crafted)  # the stale claims go
        assert all(os.path.exists(e) for e in entries)  # the live engine's shared memory stays
        env.step(2)  # and it still plays
    finally:
        env.close()
