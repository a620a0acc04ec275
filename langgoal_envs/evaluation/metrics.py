"""Metrics of the protocol: per split (one training seed) and across training seeds.

Per split, from the per-episode outcomes of one agent:

* success rate with its 95% **Wilson** score interval (well behaved at 0 and 1,
  where the normal approximation collapses);
* mean episode length over all episodes;
* the cumulative success rate curve of the paper's appendix F,
  ``CSR(x) = #{successful episodes with length <= x} / #episodes`` for
  ``x = 0..T``, and its **area**, defined here as the mean of ``CSR(x)`` over
  ``x = 1..T`` (so it lies in [0, 1], equals the success rate discounted by
  how long successes took, and is 1 only if every episode succeeded in one
  step). Closed form: ``mean_i success_i * (T - length_i + 1) / T``.

Across training seeds (runs), following Agarwal et al. 2021 as ``rliable`` computes it:
the interquartile mean (IQM, 25% trimmed mean) with a 95% percentile
stratified-bootstrap interval (strata = tasks, here envs; 2,000 replications,
the global numpy RNG seeded with 0 for the call, so the numbers are reproducible and the validator can
recompute them). Both are computed here with rliable's own draws and arithmetic, to the bit
(the tests compare them with rliable's), in one pass over the replications instead of 2,000
calls through scipy and arch. With a single run the interval is that run's value twice
(no bootstrap is possible); the page then shows the Wilson interval instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from statistics import NormalDist

import numpy as np

BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n``."""
    if n <= 0:
        raise ValueError(f"n={n!r}; the Wilson interval needs at least one trial")
    if not 0 <= successes <= n:
        raise ValueError(f"successes={successes!r} must lie in 0..n={n}")
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def csr_curve(successes: Sequence[bool], lengths: Sequence[int], max_steps: int) -> np.ndarray:
    """``CSR(x)`` for ``x = 0..max_steps`` (appendix F); shape ``(max_steps + 1,)``."""
    s = np.asarray(successes, dtype=bool)
    ln = np.asarray(lengths, dtype=np.int64)
    if s.shape != ln.shape or s.ndim != 1 or len(s) == 0:
        raise ValueError("successes and lengths must be equal-length, non-empty 1-D sequences")
    if ln.min() < 1 or ln.max() > max_steps:
        raise ValueError(f"episode lengths must lie in 1..{max_steps}; got {int(ln.min())}..{int(ln.max())}")
    counts = np.bincount(ln[s], minlength=max_steps + 1)
    return np.cumsum(counts) / len(s)


def csr_area(successes: Sequence[bool], lengths: Sequence[int], max_steps: int) -> float:
    """Area under the CSR curve: the mean of ``CSR(x)`` over ``x = 1..max_steps``."""
    s = np.asarray(successes, dtype=bool)
    ln = np.asarray(lengths, dtype=np.int64)
    csr_curve(s, ln, max_steps)  # validates
    return float(np.sum(max_steps - ln[s] + 1) / (len(s) * max_steps))


def summarize(successes: Sequence[bool], lengths: Sequence[int], max_steps: int) -> dict[str, float | int]:
    """The per-split summary stored in a submission (and recomputed by the validator)."""
    s = [bool(x) for x in successes]
    k, n = sum(s), len(s)
    low, high = wilson_interval(k, n)
    return {
        "episodes": n,
        "successes": k,
        "success_rate": k / n,
        "success_ci": [low, high],
        "mean_length": float(np.mean(lengths)),
        "csr_area": csr_area(s, lengths, max_steps),
    }


def _iqms(rows: np.ndarray) -> np.ndarray:
    """The IQM of each row of a ``(k, n)`` array, computed as rliable's ``aggregate_iqm`` does.

    That is scipy's ``trim_mean(x, 0.25)``: partition, drop ``int(0.25 n)`` values from each end,
    mean the rest; row by row, the same partition and the same sums, so the same bits (tested
    against rliable). Done here, neither rliable nor scipy.stats (3 s to import) is loaded to
    validate a submission.
    """
    n = rows.shape[1]
    cut = int(0.25 * n)
    parted = np.partition(rows, (cut, n - cut - 1), axis=1)
    return np.mean(parted[:, cut:n - cut], axis=1)


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all entries of a ``(runs, tasks)`` score matrix (rliable's ``aggregate_iqm``)."""
    return float(_iqms(np.asarray(scores, dtype=np.float64).reshape(1, -1))[0])


def iqm_interval(scores: np.ndarray, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED) -> tuple[float, float, float]:
    """``(IQM, low, high)`` of a ``(runs, tasks)`` matrix, 95% stratified-bootstrap interval (rliable)."""
    x = np.asarray(scores, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 1 or x.shape[1] < 1:
        raise ValueError(f"scores must be a non-empty (runs, tasks) matrix; got shape {x.shape}")
    point = iqm(x)
    if x.shape[0] == 1:
        return point, point, point
    key = (x.shape, x.tobytes(), reps, seed)
    if key not in _INTERVALS:  # the validator and the page recompute the same intervals many times
        if len(_INTERVALS) >= 10_000:
            _INTERVALS.clear()
        _INTERVALS[key] = _bootstrap(x, reps, seed)
    return (point, *_INTERVALS[key])


_INTERVALS: dict[tuple, tuple[float, float]] = {}


def _bootstrap(x: np.ndarray, reps: int, seed: int) -> tuple[float, float]:
    """rliable's 95% percentile stratified-bootstrap interval of the IQM of ``x``, computed in one pass.

    The same numbers as ``rliable.library.get_interval_estimates`` with ``StratifiedBootstrap``
    (checked against it in the tests): the same resampling indices from the global RNG seeded with
    ``seed`` (its ``np.random.choice(runs, (runs, tasks))`` per replication is ``randint(0, runs,
    ...)``, and one call for every replication draws the same stream as 2,000 calls), the same IQM
    per replication (:func:`_iqms`), the same percentiles (arch's ``conf_int``). Only the IQMs of the replications
    are taken together (one partition and one mean over a ``(reps, n)`` array) instead of 2,000
    calls through scipy and arch, which cost about a second per interval: the validator and the
    page recompute every interval of every submission.
    """
    runs, tasks = x.shape
    # rliable 1.2's StratifiedBootstrap draws its indices from the global numpy RNG: seed that, then put it back.
    saved = np.random.get_state()
    try:
        np.random.seed(seed)
        rows = np.random.randint(0, runs, size=(reps, runs, tasks))
    finally:
        np.random.set_state(saved)
    samples = x[rows, np.arange(tasks)[None, None, :]].reshape(reps, runs * tasks)  # strata = tasks (columns)
    iqms = _iqms(samples)
    alpha = (1.0 - CONFIDENCE) / 2
    low, high = np.percentile(iqms, [100 * alpha, 100 * (1.0 - alpha)])
    return float(low), float(high)


def aggregate_runs(summaries: Sequence[dict]) -> dict[str, object]:
    """Across-seed aggregate of one env/split from its per-run summaries."""
    rates = np.array([[r["success_rate"]] for r in summaries])
    areas = np.array([[r["csr_area"]] for r in summaries])
    s_iqm, s_low, s_high = iqm_interval(rates)
    a_iqm, a_low, a_high = iqm_interval(areas)
    return {
        "runs": len(summaries),
        "success_iqm": s_iqm,
        "success_iqm_ci": [s_low, s_high],
        "csr_area_iqm": a_iqm,
        "csr_area_iqm_ci": [a_low, a_high],
        "mean_length": float(np.mean([r["mean_length"] for r in summaries])),
    }
