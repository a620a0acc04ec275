"""Tokenizer and TokenizedMission: fixed-length ids, <pad>/<unk>, clear errors, SB3 and shared memory."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import langgoal_envs  # noqa: F401
from langgoal_envs.kgw.language import kgw_language
from langgoal_envs.language.tokenizer import PAD, UNK, TokenizedMission, Tokenizer

COMPOSE = "LangGoal/KGW-Compose-v0"


def test_fixed_length_ids_with_padding():
    language = kgw_language("compose")
    tok = Tokenizer.for_language(language)
    assert tok.length == language.max_words == 8  # "Get to red goal and Reach blue goal" (train-syn)
    assert tok.tokens[:2] == (PAD, UNK) and tok.vocab_size == len(language.vocabulary) + 2
    for text in language.instructions("train") + language.instructions("test"):
        ids = tok.encode(text)
        assert ids.shape == (tok.length,) and ids.dtype == np.int64
        n = len(text.split())
        assert (ids[:n] >= 2).all() and (ids[n:] == 0).all()
        assert tok.decode(ids) == text.lower()
    # case and spacing do not matter; distinct instructions get distinct ids
    np.testing.assert_array_equal(tok.encode("reach  RED goal"), tok.encode("Reach red goal"))
    codes = {tok.encode(t).tobytes() for t in language.goal_space}
    assert len(codes) == len(language.goal_space)


def test_unknown_words_error_by_default_or_map_to_unk():
    tok = Tokenizer(["reach", "red", "goal"], length=4)
    with pytest.raises(ValueError, match="'crimson'"):
        tok.encode("Reach crimson goal")
    unk = Tokenizer(["reach", "red", "goal"], length=4, on_unknown="unk")
    assert unk.encode("Reach crimson goal").tolist() == [2, 1, 4, 0]
    assert unk.decode(unk.encode("Reach crimson goal")) == "reach <unk> goal"


def test_too_long_missions_are_an_error():
    tok = Tokenizer(["a"], length=2)
    with pytest.raises(ValueError, match="3 words"):
        tok.encode("a a a")


def test_bad_tokenizer_arguments():
    with pytest.raises(ValueError, match="on_unknown"):
        Tokenizer(["a"], 2, on_unknown="drop")
    with pytest.raises(ValueError, match="length"):
        Tokenizer(["a"], 0)
    with pytest.raises(ValueError, match="reserved"):
        Tokenizer(["<unk>"], 2)
    with pytest.raises(ValueError, match=r"length=True \(bool\)"):
        Tokenizer(["a"], True)


@pytest.mark.parametrize("bad", [5, None, b"a", ["a"]])
def test_encode_refuses_what_is_not_text(bad):
    with pytest.raises(ValueError, match=rf"mission .* \({type(bad).__name__}\) is not a str"):
        Tokenizer(["a"], 2).encode(bad)


def test_tokenized_mission_wrapper():
    env = TokenizedMission(gym.make(COMPOSE, instructions="train-syn"))
    space = env.observation_space["mission"]
    assert isinstance(space, gym.spaces.MultiDiscrete)
    obs, _ = env.reset(seed=0, options={"mission": "Reach crimson goal"})
    assert env.observation_space.contains(obs)
    assert obs["mission"].tolist()[:3] == [env.tokenizer.ids["reach"], 1, env.tokenizer.ids["goal"]]  # synonym -> <unk>
    obs2, *_ = env.step(4)
    obs2["mission"][0] = 99  # the wrapper hands out copies
    assert env.step(4)[0]["mission"][0] == env.tokenizer.ids["reach"]
    strict = TokenizedMission(gym.make(COMPOSE), on_unknown="error")
    with pytest.raises(ValueError, match="crimson"):
        strict.reset(options={"mission": "Reach crimson goal"})


def test_async_shared_memory_with_the_wrapper():
    kwargs = dict(num_envs=2, wrappers=[TokenizedMission])
    envs = gym.make_vec(COMPOSE, vectorization_mode="async", vector_kwargs={"shared_memory": True}, **kwargs)
    sync = gym.make_vec(COMPOSE, vectorization_mode="sync", **kwargs)
    a, _ = envs.reset(seed=3)
    b, _ = sync.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(60):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
        actions = rng.integers(0, 5, 2)
        a, *_ = envs.step(actions)
        b, *_ = sync.step(actions)
    envs.close()
    sync.close()


def test_async_shared_memory_with_string_missions():
    """The plain Text mission stays current in shared memory (see language.mission_space)."""
    envs = gym.make_vec(COMPOSE, num_envs=2, vectorization_mode="async", vector_kwargs={"shared_memory": True})
    sync = gym.make_vec(COMPOSE, num_envs=2, vectorization_mode="sync")
    a, _ = envs.reset(seed=1)
    b, _ = sync.reset(seed=1)
    assert isinstance(a["mission"], tuple) and a["mission"] == b["mission"]
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(80):
        actions = rng.integers(0, 5, 2)
        a, *_ = envs.step(actions)
        b, *_ = sync.step(actions)
        assert a["mission"] == b["mission"]
        seen.add(a["mission"])
    assert len(seen) > 1  # missions changed across autoresets and were followed
    envs.close()
    sync.close()


def test_stable_baselines3_learns_on_the_tokenized_env():
    import stable_baselines3 as sb3  # in the [test] extra
    env = TokenizedMission(gym.make(COMPOSE))
    model = sb3.PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=256)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))
    dqn = sb3.DQN("MultiInputPolicy", env, learning_starts=32, buffer_size=500, seed=0, device="cpu", verbose=0)
    dqn.learn(total_timesteps=128)


def test_a_huge_mission_is_refused_in_a_short_message():
    tokenizer = Tokenizer.for_language(kgw_language("single"))
    for bad in ("reach " * 2_000_000, "Reach " + "x" * 10_000_000):
        with pytest.raises(ValueError, match=f"{len(bad)} characters") as err:
            tokenizer.encode(bad)
        assert len(str(err.value)) < 600
