"""Evaluation speed of the shipped reference agents (pytest-benchmark). Run ``pytest tests/benchmarks --benchmark-enable``.

``act`` (the mission encoded once per episode) is timed next to the same agent
encoding the mission on every step (``act_batch`` on a batch of one), the
reference, on the same protocol episodes. With benchmarks disabled each body
runs once and checks that both play the same episodes.
"""

from __future__ import annotations

import gymnasium as gym
import pytest

pytest.importorskip("langgoal_baselines")

from langgoal_baselines.agent import actrce_dqn, batch_of_one  # noqa: E402
from langgoal_envs.evaluation.protocol import PROTOCOL, env_facts  # noqa: E402
from langgoal_envs.evaluation.runner import run_episode  # noqa: E402

COMPOSE = "LangGoal/KGW-Compose-v0"


class EncodeEveryStep:
    """The reference: the same agent, its mission encoded afresh on every step."""

    def __init__(self, agent) -> None:
        self.agent = agent

    def reset(self, seed: int | None = None) -> None:
        self.agent.reset(seed=seed)

    def act(self, obs) -> int:
        return int(self.agent.act_batch(batch_of_one(obs))[0])


def play(agent, env, episodes) -> list[tuple[bool, int]]:
    rows = [run_episode(agent, env, ep, env_facts(COMPOSE).max_steps) for ep in episodes]
    return [(r["success"], r["length"]) for r in rows]


@pytest.mark.parametrize("mode", ["act", "encode-every-step"])
def test_compose_agent_protocol_episodes(benchmark, mode):
    env = gym.make(COMPOSE)
    agent = actrce_dqn(COMPOSE)
    episodes = PROTOCOL.episodes(COMPOSE, "train")[:20]
    player = agent if mode == "act" else EncodeEveryStep(agent)
    rows = benchmark(play, player, env, episodes)
    benchmark.extra_info["env_steps_per_round"] = sum(length for _, length in rows)
    assert rows == play(EncodeEveryStep(actrce_dqn(COMPOSE)), env, episodes)


def test_training_speed_bench_prints_each_loop(capsys):
    from langgoal_baselines.bench import main

    assert main(["--env", COMPOSE, "--frames", "1600", "--teacher-k", "0"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("teacher k 0")
    rates = {name: float(rest.split()[0].replace(",", "")) for name, rest in (line.split(":", 1) for line in out if ":" in line)}
    assert set(rates) >= {"batched env alone (random actions)", "loop without learning", "full ACTRCE-DQN training loop",
                          "one gradient step alone, batch 64"}, out
    assert all(rate > 0 for rate in rates.values())
    assert " ms (" in out[-1] and out[-1].endswith("% of the matmul peak)")


def test_a3c_speed_bench_prints_each_loop(capsys):
    from langgoal_baselines.bench import main

    assert main(["--algo", "a3c", "--env", "LangGoal/KGW-Single-v0", "--frames", "600", "--workers", "2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("LangGoal/KGW-Single-v0, A3C, 600 frames, 2 workers")
    rates = {name: float(rest.split()[0].replace(",", "")) for name, rest in (line.split(":", 1) for line in out if ":" in line)}
    assert set(rates) >= {"env alone, one per worker (random actions)", "loop without learning", "full A3C training loop",
                          "one update alone, rollout of 20"}, out
    assert all(rate > 0 for rate in rates.values()) and " ms (" in out[-1] and out[-1].endswith("% of the matmul peak)")
