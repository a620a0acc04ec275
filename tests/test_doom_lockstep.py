"""The lock-step pool that steps Doom engines in parallel, and the batched env's thread options."""

from __future__ import annotations

import threading
import time

import gymnasium as gym
import numpy as np
import pytest

from langgoal_envs.doom.lockstep import LockstepPool


@pytest.mark.parametrize("threads", [0, 1, 3])
@pytest.mark.parametrize("spin_s", [0.0, 0.002])
def test_results_come_back_in_row_order(threads, spin_s):
    pool = LockstepPool(threads, spin_s=spin_s)
    for n in (1, 2, 5, 9):
        assert pool.map(lambda a, b: a * 10 + b, [(i, i + 1) for i in range(n)]) == [i * 10 + i + 1 for i in range(n)]
    pool.close()
    pool.close()  # idempotent


def test_rows_really_run_in_parallel_threads():
    pool = LockstepPool(2, spin_s=0.002)
    barrier = threading.Barrier(3, timeout=5)  # only passes if the three groups run at the same time

    def meet(i):
        barrier.wait()
        return threading.current_thread().name

    names = pool.map(meet, [(i,) for i in range(3)])
    assert len(set(names)) == 3 and names[0] == threading.current_thread().name
    pool.close()


def test_a_worker_that_blocked_is_woken_by_the_next_job():
    pool = LockstepPool(1, spin_s=0.0005)
    pool.map(lambda i: i, [(0,), (1,)])
    time.sleep(0.05)  # long past the spin budget: the worker now waits on its event
    assert pool._workers[0].sleeping
    assert pool.map(lambda i: i + 1, [(0,), (1,)]) == [1, 2]
    pool.close()


def test_an_error_in_a_worker_is_raised_in_the_caller_and_the_pool_goes_on():
    pool = LockstepPool(1)

    def fail_on_one(i):
        if i == 1:
            raise KeyError("row one")
        return i

    with pytest.raises(KeyError, match="row one"):
        pool.map(fail_on_one, [(0,), (1,)])
    assert pool.map(fail_on_one, [(0,), (2,)]) == [0, 2]
    pool.close()
    with pytest.raises(RuntimeError, match="closed"):
        pool.map(fail_on_one, [(0,)])


@pytest.mark.parametrize("kwargs, match", [({"threads": -1}, "threads=-1"), ({"spin_s": -1.0}, "spin_s=-1.0")])
def test_bad_pool_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LockstepPool(**{"threads": 1, **kwargs})


def test_batched_env_with_fewer_threads_and_no_spin_matches_the_default():
    """Three sub-envs on one worker thread without polling give the same trajectories as the default layout."""
    actions = np.random.default_rng(3).integers(0, 3, size=(40, 3))
    runs = []
    for kwargs in ({}, {"threads": 1, "spin": False}):
        vec = gym.make_vec("LangGoal/Doom-Easy-v0", num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
        obs, _ = vec.reset(seed=5)
        images, rewards = [obs["image"]], []
        for t in range(40):
            obs, r, _, _, _ = vec.step(actions[t])
            images.append(obs["image"])
            rewards.append(r)
        vec.close()
        runs.append((np.stack(images), np.stack(rewards)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


@pytest.mark.parametrize("kwargs, match", [({"threads": 2}, "threads=2"), ({"threads": -1}, "threads=-1"), ({"spin": "yes"}, "spin='yes'")])
def test_bad_batched_env_thread_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make_vec("LangGoal/Doom-Easy-v0", num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
