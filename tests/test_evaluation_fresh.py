"""The fresh-episode check of ``verify`` (langgoal_envs/leaderboard/fresh.py): its statistic and its verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest

from langgoal_envs.evaluation import Protocol
from langgoal_envs.leaderboard.fresh import FRESH_Z, fresh_check, fresh_per_split, mantel_haenszel_z


def test_the_statistic_by_hand():
    # one stratum: 8/10 submitted, 2/10 fresh; N = 20, K = 10: E = 5, V = 10*10*10*10 / (400*19)
    assert mantel_haenszel_z([(8, 10, 2, 10)]) == pytest.approx(3 / math.sqrt(10_000 / 7600))
    assert mantel_haenszel_z([(2, 10, 8, 10)]) < 0  # fresh better: negative, never a failure
    assert mantel_haenszel_z([(10, 10, 5, 5), (0, 10, 0, 5)]) == 0  # all successes or all failures: no evidence
    # strata add their excesses and variances
    one, two = (30, 50, 10, 20), (5, 50, 1, 20)
    e = sum(m * (s + f) / (n + m) - f for s, n, f, m in (one, two))
    v = sum(n * m * (s + f) * (n + m - s - f) / ((n + m) ** 2 * (n + m - 1)) for s, n, f, m in (one, two))
    assert mantel_haenszel_z([one, two]) == pytest.approx(e / math.sqrt(v))
    with pytest.raises(ValueError, match="both sides need episodes"):
        mantel_haenszel_z([(1, 1, 0, 0)])


def test_an_honest_agent_rarely_fails_and_a_knowing_one_always_does():
    """Simulated: equal success chances give z near a standard normal; 1.0 submitted against 0.1 fresh fails."""
    rng = np.random.default_rng(0)
    honest = [mantel_haenszel_z([(int(rng.binomial(1000, p)), 1000, int(rng.binomial(100, p)), 100) for p in (0.2, 0.5, 0.9)])
              for _ in range(2000)]
    assert abs(np.mean(honest)) < 0.1 and 0.85 < np.std(honest) < 1.15
    assert max(honest) < FRESH_Z
    knowing = [mantel_haenszel_z([(12, 12, int(rng.binomial(2, 0.1)), 2) for _ in range(4)]) for _ in range(200)]
    assert min(knowing) > FRESH_Z


def _data(successes):
    """A submission-shaped dict: one env, splits -> per training seed success lists."""
    return {"results": {"E": {"splits": {sp: {"runs": [{"training_seed": s, "episodes": [{"success": x} for x in xs]}
                                                       for s, xs in by_seed.items()]}
                                         for sp, by_seed in successes.items()}}}}


def test_the_check_pools_every_env_split_and_seed_it_has():
    data = _data({"train": {0: [True] * 10, 1: [True] * 9 + [False]}, "test": {0: [False] * 10, 1: [True] * 10}})
    fresh = {0: {"E": {"train": [{"success": False}] * 8, "test": [{"success": False}] * 8}}}
    check = fresh_check(data, fresh)  # seed 1 has no fresh episodes: not compared; z = sqrt(9 + 8) here
    assert check.submitted == (10, 20) and check.fresh == (0, 16)
    assert check.z == pytest.approx(mantel_haenszel_z([(10, 10, 0, 8), (0, 10, 0, 8)])) and check.z > FRESH_Z
    assert not check.passed and "worse than chance allows" in check.describe()
    assert "success 0/16 (0.000) against 10/20 (0.500) submitted" in check.describe()
    assert fresh_check(data, {1: {"E": {"train": [{"success": True}] * 4, "test": [{"success": True}] * 4}}}).passed
    with pytest.raises(ValueError, match="no fresh outcomes"):
        fresh_check(data, {7: {}})


def test_fresh_episodes_per_split():
    assert fresh_per_split(Protocol(), ["LangGoal/KGW-Single-v0"]) == 100
    assert fresh_per_split(Protocol(), ["LangGoal/KGW-Single-v0", "LangGoal/Doom-Easy-v0"]) == 50
    assert fresh_per_split(Protocol(episodes_per_split={"kgw": 3}), ["LangGoal/KGW-Single-v0"]) == 1
