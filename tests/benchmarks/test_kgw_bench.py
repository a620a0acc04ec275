"""KrazyGrid speed (pytest-benchmark). Run ``pytest tests/benchmarks --benchmark-enable``.

With benchmarks disabled (the default in pyproject) each body runs once, as a
smoke test of the loops ``langgoal bench kgw`` times.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import langgoal_envs  # noqa: F401
from langgoal_envs.bench import batched_loop, single_loop

IDS = ("LangGoal/KGW-Single-v0", "LangGoal/KGW-Compose-v0")


@pytest.mark.parametrize("env_id", IDS)
def test_single_env_steps(benchmark, env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, env.action_space.n, size=5_000)
    assert benchmark(single_loop, env, actions) == 5_000


@pytest.mark.parametrize("num_envs", [1, 64, 4096])
@pytest.mark.parametrize("env_id", IDS)
def test_batched_env_steps_full_observations(benchmark, env_id, num_envs):
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    steps = max(20_000 // num_envs, 10)
    actions = np.random.default_rng(0).integers(0, envs.single_action_space.n, size=(steps, num_envs))
    benchmark.extra_info["env_steps_per_round"] = actions.size
    assert benchmark(batched_loop, envs, actions) == actions.size


@pytest.mark.parametrize("env_id", IDS)
def test_single_reset(benchmark, env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    obs, info = benchmark(env.reset)
    assert obs["image"].shape == (9, 9, 7)


@pytest.mark.parametrize("env_id", IDS)
def test_batched_reset_4096(benchmark, env_id):
    envs = gym.make_vec(env_id, num_envs=4096, vectorization_mode="vector_entry_point")
    obs, _ = benchmark(envs.reset, seed=0)
    assert obs["image"].shape == (4096, 9, 9, 7)


def test_langgoal_bench_kgw_prints_rates_next_to_the_reference(capsys):
    from langgoal_envs.cli import main

    assert main(["bench", "kgw", "--seconds", "0.06", "--batch", "1,8", "--env", "LangGoal/KGW-Single-v0"]) == 0
    out = capsys.readouterr().out
    rows = out.splitlines()
    assert rows[2].startswith("reference: MiniGrid-LavaGapS7-v0") or rows[2].startswith("reference: FrozenLake-v1")
    assert "1.0x" in rows[2]
    for label in ("single (gym.make)", "batched B=1", "batched B=8", "reset, single", "reset(seed=...), batched B=8"):
        assert any(label in r for r in rows), label
    assert len(rows) == 2 + 1 + 3 + 2


def test_langgoal_bench_dispatch_and_errors(capsys):
    from langgoal_envs import bench

    assert bench.FAMILIES["doom"] == "langgoal_envs.doom.bench:main"
    assert bench.main(["maze"]) == 2 and "unknown family 'maze'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main(["kgw", "--batch", "0"])
    assert "--batch" in capsys.readouterr().err
