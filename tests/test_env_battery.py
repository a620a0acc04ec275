"""Every registered LangGoal env through one battery (as Minigrid tests its envs).

The battery only uses the contract every family shares (DESIGN.md): a
``Dict`` observation with ``"mission"``, ``reset(seed=, options={"mission":})``,
``info["success"]``, ``env.unwrapped.language`` / ``missions`` /
``max_steps``, ``render_modes`` ``["human", "rgb_array"]``. New families pass
it by registering under ``LangGoal/``.
"""

from __future__ import annotations

import copy
import json
import os
import pickle
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec, load_env_creator
from gymnasium.utils.env_checker import check_env

import langgoal_envs

ENV_IDS = langgoal_envs.env_ids()
ROLLOUT = 120  # steps per determinism / pickling rollout: several episodes in KGW


def test_every_family_is_registered():
    assert {"LangGoal/KGW-Single-v0", "LangGoal/KGW-Single-6Lava-v0", "LangGoal/KGW-Compose-v0"} <= set(ENV_IDS)


def _rollout(env: gym.Env, seed: int, steps: int, action_seed: int = 0) -> list:
    """(obs, reward, terminated, truncated, success) of a seeded random-action run, resets included."""
    actions = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, info["success"])]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(int(actions.integers(env.action_space.n)))
        out.append((obs, reward, terminated, truncated, info["success"]))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs, info["success"]))
    return out


def _same(a, b) -> bool:
    """Deep equality of nested tuples / dicts / arrays / scalars."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_without_warnings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


#: Stable-Baselines3's notes on any uint8 Box it guesses to be an image (KGW's 9x9 one-hot planes are not
#: pictures: its own MultiInputPolicy then flattens them, as it should); nothing else may be reported.
SB3_IMAGE_NOTES = ("It seems that your observation space image is an image", "The minimal resolution for an image is")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_stable_baselines3_check_env(env_id, capsys):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from langgoal_envs.language.tokenizer import TokenizedMission

    # SB3 reads no strings: the env as registered fails its checker only for the mission
    env = gym.make(env_id)
    with pytest.raises(AssertionError, match="key=mission"):
        sb3_check_env(env, warn=False)
    env.close()
    # ... and passes it with the mission tokenized
    env = TokenizedMission(gym.make(env_id))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env, warn=True)
    env.close()
    notes = [str(w.message) for w in caught if not str(w.message).startswith(SB3_IMAGE_NOTES)]
    assert not notes
    # nothing takes the env for a GoalEnv (SB3 says so on stdout, then fails on its goal keys)
    assert "GoalEnv" not in capsys.readouterr().out
    assert not hasattr(env.unwrapped, "compute_reward")
    with pytest.raises(AttributeError, match="renamed instruction_reward"):
        env.unwrapped.compute_reward("x", [])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_episodes(env_id):
    first, second = gym.make(env_id), gym.make(env_id)
    a, b = _rollout(first, 7, ROLLOUT), _rollout(second, 7, ROLLOUT)
    assert _same(a, b)
    # a different seed gives a different run (the seed is actually used)
    assert not _same(a, _rollout(second, 8, ROLLOUT))
    first.close()
    second.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.shape[0] > 0 and frame.shape[1] > 0 and frame.std() > 0  # not a blank image
    env.step(0)
    assert env.render().shape == frame.shape
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render_human(env_id, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(env_id, render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    for _ in range(3):
        _, _, terminated, truncated, _ = env.step(0)
        if terminated or truncated:
            env.reset()
    env.close()
    env.close()  # closing twice is harmless


_HEADLESS_CHECK = """
import sys, gymnasium as gym, langgoal_envs, pygame
from gymnasium.utils.env_checker import check_env
check_env(gym.make(sys.argv[1], render_mode="human").unwrapped)  # which closes it
env = gym.make(sys.argv[1], render_mode="human")
env.reset(seed=0)
print("driver", pygame.display.get_driver())
env.close()
"""


@pytest.mark.parametrize("env_id", [next(iter(ids)) for ids, _, _ in langgoal_envs.FAMILIES.values()])
def test_human_rendering_passes_check_env_without_a_display(env_id):
    """With no display and no SDL_VIDEODRIVER (where the other tests set 'dummy'), human mode draws off screen.

    As CartPole and Minigrid do: Gymnasium's checker renders every mode. Only ``langgoal play`` refuses (test_play).
    """
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-c", _HEADLESS_CHECK, env_id], env=env, capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "driver offscreen" in done.stdout


def _play_on(env: gym.Env, actions: np.ndarray) -> list:
    """Everything ``env`` returns for ``actions`` from where it stands, resetting (unseeded) at episode ends."""
    log = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        log.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            log.append(env.reset())
    return log


COPIES = {"pickle": lambda env: pickle.loads(pickle.dumps(env)), "deepcopy": copy.deepcopy}


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_copies_go_on_like_the_original(env_id):
    env = gym.make(env_id)
    # never reset: a copy's first unseeded reset, and the episodes after it, are the original's
    clones = {how: copy_of(env) for how, copy_of in COPIES.items()}
    actions = np.random.default_rng(2).integers(env.action_space.n, size=40)
    original_run = [env.reset(), *_play_on(env, actions)]
    for how, clone in clones.items():
        assert _same([clone.reset(), *_play_on(clone, actions)], original_run), how
        clone.close()

    # mid-episode: a copy goes on exactly as the original itself goes on (observations, the
    # image's agent plane included, rewards, flags, infos), and stepping one leaves the other alone
    env.reset(seed=11)
    env.step(1)
    clones = {how: copy_of(env) for how, copy_of in COPIES.items()}
    actions = np.random.default_rng(5).integers(env.action_space.n, size=ROLLOUT)
    original_run = _play_on(env, actions)
    first = original_run[0][0]["image"]
    assert not all(np.array_equal(first, obs["image"]) for obs, *_ in original_run)  # not a frozen frame
    for how, clone in clones.items():
        assert _same(_play_on(clone, actions), original_run), how
        assert _same(_rollout(clone, 3, 20), _rollout(env, 3, 20)), how  # and seeded resets agree too
        clone.close()
    env.close()

    # ... while envs made apart draw their own first layouts (no fixed default seed)
    first, second = gym.make(env_id), gym.make(env_id)
    assert not _same([first.reset()[0] for _ in range(3)], [second.reset()[0] for _ in range(3)])
    first.close()
    second.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spec_json_round_trip(env_id):
    env = gym.make(env_id)
    text = env.spec.to_json()
    json.loads(text)  # valid JSON
    spec = EnvSpec.from_json(text)
    assert spec == env.spec
    remade = gym.make(spec)
    assert remade.spec.id == env_id
    assert _same(_rollout(remade, 1, 10), _rollout(env, 1, 10))
    env.close()
    remade.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_truncation_at_the_step_limit(env_id):
    env = gym.make(env_id)
    limit = env.unwrapped.max_steps
    actions = np.random.default_rng(0).integers(env.action_space.n, size=100_000)
    env.reset(seed=0)
    length, truncations, i = 0, 0, 0
    while truncations < 2:
        assert i < len(actions), "no random-action episode reached the step limit"
        _, _, terminated, truncated, _ = env.step(int(actions[i]))
        i += 1
        length += 1
        assert not (terminated and truncated)
        assert length <= limit
        assert truncated == (length == limit and not terminated)
        if terminated or truncated:
            truncations += truncated
            length = 0
            env.reset()
    env.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_envs(env_id, mode):
    kwargs = {"shared_memory": True} if mode == "async" else {}
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, vector_kwargs=kwargs)
    single = gym.make(env_id)
    try:  # worker processes must be closed even when an assertion fails
        obs, _ = envs.reset(seed=4)
        single_run = [single.reset(seed=4)[0]]  # sub-env 0 is seeded with the seed itself
        vector_run = [obs]
        actions = np.random.default_rng(0).integers(envs.single_action_space.n, size=(40, 2))
        autoreset = False
        for a in actions:
            obs, reward, terminated, truncated, info = envs.step(a)
            assert envs.observation_space.contains(obs)
            assert reward.shape == terminated.shape == truncated.shape == (2,) and "success" in info
            vector_run.append(obs)
            # NEXT_STEP autoreset: the step after an end resets sub-env 0 instead of stepping it
            single_run.append(single.reset()[0] if autoreset else single.step(int(a[0]))[0])
            autoreset = bool(terminated[0] or truncated[0]) if not autoreset else False
        for v, s in zip(vector_run, single_run):
            assert v["mission"][0] == s["mission"]  # strings too stay current in shared memory
            for key, value in s.items():
                if isinstance(value, np.ndarray):
                    np.testing.assert_array_equal(v[key][0], value)
    finally:
        envs.close()
        single.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_unknown_mission_is_a_clear_error(env_id):
    env = gym.make(env_id)
    with pytest.raises(ValueError, match="Fly to the moon"):
        env.reset(seed=0, options={"mission": "Fly to the moon"})
    # instructions of every split are accepted (a few of each, to stay fast on slow engines)
    language = env.unwrapped.language
    for split in ("train", "test", "train-syn", "test-syn"):
        for mission in language.instructions(split)[:3]:
            obs, _ = env.reset(seed=0, options={"mission": mission})
            assert obs["mission"] == mission
    env.close()


#: Values that are not actions (Discrete(n).contains refuses all but the bools; Python's True == 1, but an
#: agent that passes a bool has a bug the env should reveal).
NOT_INTEGERS = (1.0, np.float64(2.0), True, np.True_, np.array(1.0), "1", "up", None, [1])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_actions_are_checked_alike_in_every_family(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    n = env.action_space.n
    allowed = re.escape(f"allowed: 0..{n - 1} {tuple(env.action_names)}")
    for bad in NOT_INTEGERS:
        with pytest.raises(ValueError, match=f"is not an integer; {allowed}"):
            env.step(bad)
    for bad in (n, -1, np.int64(n)):
        with pytest.raises(ValueError, match=f"out of range; {allowed}"):
            env.step(bad)
    for good in (1, np.int64(1), np.uint8(1), np.array(1, dtype=np.int32)):
        assert env.action_space.contains(good)
        _, _, terminated, truncated, _ = env.step(good)
        if terminated or truncated:
            env.reset()
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_batched_actions_are_checked_alike_in_every_family(env_id):
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    try:
        envs.reset(seed=0)
        n = envs.single_action_space.n
        for bad in (np.array([1.0, 0.0]), np.array([True, False]), [True, 0], [0, np.True_], ["1", "0"], [0, 1, 0]):
            with pytest.raises(ValueError, match="integer"):
                envs.step(bad)
        for bad in ([0, n], np.array([-1, 0])):
            with pytest.raises(ValueError, match=re.escape(f"out of range; allowed: 0..{n - 1}")):
                envs.step(bad)
        envs.step([1, 0])
        envs.step(np.array([1, 0], dtype=np.uint8))
    finally:
        envs.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("mode", [1, True, b"human"])
def test_a_render_mode_that_is_no_string_is_refused_by_name(env_id, mode):
    """Through gymnasium.make (which called ``.endswith`` on it), the constructor and the batched env alike."""
    says = re.escape(f"render_mode={mode!r} ({type(mode).__name__}); choose one of ['human', 'rgb_array'] or None")
    with pytest.raises(ValueError, match=says):
        gym.make(env_id, render_mode=mode)
    with pytest.raises(ValueError, match=says):
        load_env_creator(gym.spec(env_id).entry_point)(render_mode=mode)
    with pytest.raises(ValueError, match=re.escape(f"render_mode={mode!r}")):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", render_mode=mode)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_step_before_reset_is_refused(env_id):
    env = gym.make(env_id).unwrapped  # no OrderEnforcing: the env itself refuses
    with pytest.raises(RuntimeError, match=re.escape("before reset()")):
        env.step(0)
    env.close()
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    try:
        with pytest.raises(RuntimeError, match=re.escape("before reset()")):
            envs.step([0, 0])
        envs.reset(seed=0)
        envs.step([0, 0])
    finally:
        envs.close()


HUGE_MISSION = "Reach " + "x" * 10_000_000


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_huge_mission_is_refused_in_a_short_message(env_id):
    env = gym.make(env_id)
    for bad in (HUGE_MISSION, HUGE_MISSION + " and Reach red goal"):
        with pytest.raises(ValueError, match=f"{len(bad)} characters") as err:
            env.reset(seed=0, options={"mission": bad})
        assert len(str(err.value)) < 600 and "'Reach xxx" in str(err.value)
    with pytest.raises(ValueError, match=f"{len(HUGE_MISSION)} characters") as err:
        gym.make(env_id, instructions=HUGE_MISSION)
    assert len(str(err.value)) < 600
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_instructions_that_are_not_strings_are_refused_by_position(env_id):
    first = gym.make(env_id).unwrapped.language.instructions("train")[0]
    for bad, where in (([first, 3], "instructions[1] is 3 (int)"), ((None,), "instructions[0] is None"),
                       ([first, b"Reach"], "instructions[1] is b'Reach' (bytes)")):
        with pytest.raises(ValueError, match=re.escape(where)):
            gym.make(env_id, instructions=bad)
    for bad in (3, None, {first: 1}):
        with pytest.raises(ValueError, match="instructions="):
            gym.make(env_id, instructions=bad)
