"""Doom speed benchmarks (pytest-benchmark): env step, raw engine step, reset, batched step.

Run with ``pytest tests/benchmarks/test_doom_bench.py --benchmark-enable``;
``python -m langgoal_envs.doom.bench`` prints env steps/s next to the raw
ViZDoom loop measured in the same run. No timing is asserted.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from langgoal_envs.doom import bench

STEPS = 300


@pytest.fixture(scope="module")
def hard():
    env = gym.make("LangGoal/Doom-Hard-v0")
    env.reset(seed=0)
    yield env
    env.close()


def test_env_steps(benchmark, hard):
    actions = np.random.default_rng(0).integers(0, 3, size=STEPS)
    rate, starts = benchmark(bench.env_loop, hard, actions)
    assert rate > 0 and 0 in starts


def test_raw_engine_steps(benchmark):
    actions = np.random.default_rng(0).integers(0, 3, size=STEPS)
    rate = benchmark(bench.raw_loop, "LangGoal/Doom-Hard-v0", actions, set(range(0, STEPS, 30)))
    assert rate > 0


def test_reset(benchmark, hard):
    assert benchmark(bench.reset_ms, hard, 50) > 0


def test_batched_steps(benchmark):
    assert benchmark(bench.vector_loop, "LangGoal/Doom-Hard-v0", 2, STEPS) > 0


def test_bench_command_prints_the_table(capsys, tmp_path):
    assert bench.main(["--steps", "60", "--rounds", "1", "--envs", "LangGoal/Doom-Easy-v0"]) == 0
    out = capsys.readouterr().out
    assert "env/raw" in out and "LangGoal/Doom-Easy-v0" in out and "load average" in out
    assert bench.main(["--steps", "30", "--rounds", "1", "--envs", "LangGoal/Doom-Easy-v0", "--plot", str(tmp_path / "b.png")]) == 0
    assert (tmp_path / "b.png").stat().st_size > 1000
    with pytest.raises(SystemExit):
        bench.main(["--steps", "5"])
