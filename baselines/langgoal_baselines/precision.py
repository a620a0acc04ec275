"""The arithmetic of a gradient step: float32, or bfloat16 autocast where this machine computes it natively.

``precision`` (a DQN Config field, :data:`~langgoal_baselines.config.PRECISIONS`):

* ``float32``: the step as it always was (the default; runs whose config predates the field read as float32).
* ``bfloat16``: the forward and backward passes of the step under ``torch.autocast("cpu", torch.bfloat16)``
  (convs, matmuls and the LSTM in bfloat16); the weights, the gradients they receive, Adam's state and the
  loss stay float32 (the loss functions take their Q-values back to float32 before the Huber loss). Acting
  and evaluation stay float32.
* ``auto``: :func:`probe` times the run's own forward and backward pass both ways at the start of each run
  segment (so a run resumed on another machine may change) and takes bfloat16 only where it was faster by
  :data:`MARGIN`. Machines differ: one with AVX-512 BF16 ran a 2048x2048 matmul at 328 GFLOP/s in bfloat16
  against 117 in float32 (issue 26); on one with AVX2 only (an AMD EPYC without ``avx512*`` flags) the
  Doom net's convs ran ~21x slower in bfloat16 (baselines/README.md), where auto keeps float32.

The probe draws its inputs from its own generator, so a run's torch RNG stream is the same whatever it picks.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import torch

#: bfloat16 must take at most this share of float32's time for ``auto`` to pick it (timing noise must not flip it).
MARGIN = 0.9
DTYPES = {"float32": None, "bfloat16": torch.bfloat16}


def autocast(precision: str) -> contextlib.AbstractContextManager:
    """The context of a step's forward pass at ``precision`` (``float32``: none, nothing changes)."""
    if precision not in DTYPES:
        raise ValueError(f"precision={precision!r}; a step runs at one of {tuple(DTYPES)} ('auto' is resolved first)")
    dtype = DTYPES[precision]
    return contextlib.nullcontext() if dtype is None else torch.autocast("cpu", dtype=dtype)


def probe(work: Callable[[], None], repeats: int = 2) -> dict[str, float]:
    """Milliseconds of ``work()`` (a forward and backward pass) in float32 and under bfloat16 autocast: the best of
    ``repeats`` after one warm-up each. bfloat16 stops after its warm-up where that alone took 3x float32's best
    (an emulated bfloat16 is 10-20x slower: no need to wait for it twice)."""
    out = {}
    for name in DTYPES:
        times = []
        for k in range(repeats + 1):
            start = time.perf_counter()
            with autocast(name):
                work()
            times.append((time.perf_counter() - start) * 1e3)
            if name == "bfloat16" and k == 0 and times[0] > 3 * out["float32"]:
                break
        out[name] = min(times[1:] or times)
    return out


def resolve(requested: str, work: Callable[[], None]) -> tuple[str, dict[str, float] | None]:
    """``(precision, probe timings)``: ``requested`` itself where it is float32 or bfloat16 (no probe: None), else
    (``auto``) bfloat16 where :func:`probe` of ``work`` timed it at most :data:`MARGIN` of float32, else float32."""
    if requested in DTYPES:
        return requested, None
    if requested != "auto":
        raise ValueError(f"precision={requested!r}; choose one of ('auto', {', '.join(map(repr, DTYPES))})")
    ms = probe(work)
    return pick(ms), ms


def pick(ms: dict[str, float]) -> str:
    """What ``auto`` takes from :func:`probe`'s timings: bfloat16 where it took at most :data:`MARGIN` of float32's."""
    return "bfloat16" if ms["bfloat16"] <= MARGIN * ms["float32"] else "float32"
