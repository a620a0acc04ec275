"""Metrics: Wilson intervals, the CSR curve of appendix F and its area, IQM with bootstrap intervals."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st

from langgoal_envs.evaluation import metrics


@pytest.mark.parametrize(
    "k, n, low, high",
    # Reference values of the 95% Wilson score interval (Newcombe 1998, table I; Agresti & Coull 1998).
    [(0, 10, 0.0, 0.2775), (5, 10, 0.2366, 0.7634), (10, 10, 0.7225, 1.0), (81, 263, 0.2553, 0.3662)],
)
def test_wilson_reference_values(k, n, low, high):
    lo, hi = metrics.wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)


def test_wilson_errors():
    with pytest.raises(ValueError, match="n=0"):
        metrics.wilson_interval(0, 0)
    with pytest.raises(ValueError, match="successes=11"):
        metrics.wilson_interval(11, 10)


def test_csr_curve_by_hand():
    # 4 episodes, T=5: successes at lengths 2 and 4, a failure at 1, a failure at 5.
    s, ln = [True, False, True, False], [2, 1, 4, 5]
    curve = metrics.csr_curve(s, ln, 5)
    assert curve.tolist() == [0, 0, 0.25, 0.25, 0.5, 0.5]
    assert metrics.csr_area(s, ln, 5) == pytest.approx(np.mean(curve[1:]))
    assert metrics.csr_area(s, ln, 5) == pytest.approx((5 - 2 + 1 + 5 - 4 + 1) / (4 * 5))
    summary = metrics.summarize(s, ln, 5)
    assert summary["success_rate"] == 0.5 and summary["mean_length"] == 3.0 and summary["successes"] == 2
    with pytest.raises(ValueError, match="1..5"):
        metrics.csr_curve([True], [6], 5)
    with pytest.raises(ValueError, match="1..5"):
        metrics.csr_curve([True], [0], 5)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.integers(1, 30)), min_size=1, max_size=60))
def test_csr_properties(episodes):
    s, ln = zip(*episodes)
    curve = metrics.csr_curve(s, ln, 30)
    assert np.all(np.diff(curve) >= 0) and curve[0] == 0
    assert curve[-1] == pytest.approx(np.mean(s))
    area = metrics.csr_area(s, ln, 30)
    assert area == pytest.approx(np.mean(curve[1:]))
    assert 0 <= area <= np.mean(s) + 1e-12


def test_iqm_and_bootstrap():
    rng = np.random.default_rng(3)
    scores = rng.random((7, 3))
    point, lo, hi = metrics.iqm_interval(scores)
    assert point == pytest.approx(scipy.stats.trim_mean(scores, 0.25, axis=None))
    assert lo <= point <= hi and hi - lo > 0
    assert metrics.iqm_interval(scores) == (point, lo, hi)  # reproducible: the validator recomputes it
    from rliable import library as rly
    from rliable import metrics as rm

    np.random.seed(0)  # rliable resamples with the global RNG
    _, ci = rly.get_interval_estimates({"a": scores}, lambda x: np.array([rm.aggregate_iqm(x)]), reps=2000)
    assert (lo, hi) == pytest.approx(tuple(ci["a"][:, 0]))
    state = np.random.get_state()[1].copy()
    metrics.iqm_interval(scores)
    assert np.array_equal(np.random.get_state()[1], state)  # the caller's global RNG is left alone
    assert metrics.iqm_interval(np.array([[0.4]])) == (0.4, 0.4, 0.4)
    with pytest.raises(ValueError, match="shape"):
        metrics.iqm_interval(np.zeros((0, 2)))


def _rliable_interval(scores: np.ndarray) -> tuple[float, float]:
    """The interval as rliable computes it (2,000 calls through scipy and arch): the reference."""
    import warnings

    from rliable import library as rly
    from rliable import metrics as rm

    np.random.seed(metrics.BOOTSTRAP_SEED)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        _, ci = rly.get_interval_estimates({"a": scores}, lambda x: np.array([rm.aggregate_iqm(x)]),
                                           reps=metrics.BOOTSTRAP_REPS, confidence_interval_size=metrics.CONFIDENCE,
                                           random_state=np.random.RandomState(metrics.BOOTSTRAP_SEED))
    return float(ci["a"][0, 0]), float(ci["a"][1, 0])


@pytest.mark.parametrize("shape", [(2, 1), (3, 1), (2, 3), (5, 4), (7, 3), (10, 1), (16, 2)])
def test_iqm_and_bootstrap_are_rliables_to_the_bit(shape):
    """The IQM and the one-pass bootstrap give rliable's numbers exactly (the stored aggregates were computed by rliable).

    Success rates come in steps of 1/episodes, so ties (which a partition orders) are tested too.
    """
    from rliable import metrics as rm

    rng = np.random.default_rng(sum(shape))
    for scores in (rng.random(shape), np.round(rng.random(shape) * 8) / 8):
        point, lo, hi = metrics.iqm_interval(scores.copy())
        assert (lo, hi) == _rliable_interval(scores)
        assert point == float(rm.aggregate_iqm(scores))


def test_aggregate_runs():
    runs = [metrics.summarize([True, False], [3, 5], 10), metrics.summarize([True, True], [2, 2], 10)]
    agg = metrics.aggregate_runs(runs)
    assert agg["runs"] == 2 and agg["success_iqm"] == pytest.approx(0.75)
    assert agg["mean_length"] == pytest.approx(3.0)
