"""Learning curves on the page: where a pre-trained run starts, and sample efficiency.

A submission's ``learning_curves`` hold, per env and training seed, ``[frames, success rate]``
points (the baselines report MT success, measured during training). Two readings of them:

* **Pre-training offset.** The format has no field for pre-training. A run started from
  another agent's weights counts those frames in ``training_frames`` (the baselines do,
  ``--init-from``) while its curve starts at 0; its description then says so in the words
  ``langgoal_baselines.submit`` writes: ``"started from 500,000 frames of pessimistic
  pre-training"``. :func:`pretraining` reads exactly that phrase (nothing looser), and the
  page shifts such a curve right by those frames, so it starts where its row's frame count
  says it does. A claim of more pre-training than ``training_frames`` is refused
  (:class:`ValueError`), and the page then says it did not shift that curve.
* **Sample efficiency**, as BabyAI reports it (Chevalier-Boisvert et al. 2019: the number of
  samples an agent needs to reach a given success rate): :func:`frames_to_reach` is the
  frame count of the first curve point at or above a success level, offset included; its
  resolution is the curve's spacing (every 25-50k frames for the baselines), and no
  smoothing is applied. The levels are absolute success rates, :data:`LEVELS` (0.5 and
  0.75), not fractions of each agent's own final success: a fraction of its own plateau is
  reached at once by an agent that never learns, so it would not compare agents. 0.75 is
  what the best KGW baselines reach, 0.5 what a partly successful one does.
  :func:`reach_by_seed` gives it per training seed; ``None`` means not reached.
* **Frames per seed.** ``training_frames`` is one number, the fewest of the seeds' (as
  ``langgoal_baselines.submit`` writes it); seeds that trained longer say so only where
  their curves end. :func:`seed_frames` gives each seed's count: its curve's last point
  (pre-training included), or ``training_frames`` where that is more or there is no curve.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

#: Absolute success rates whose first crossing on the learning curve is reported (BabyAI-style sample efficiency).
LEVELS: tuple[float, ...] = (0.5, 0.75)

_PRETRAINING = re.compile(r"started from ([0-9]{1,3}(?:,[0-9]{3})+|[0-9]+) frames of ([^,;()]{1,40}?) pre-training")


@dataclass(frozen=True)
class PreTraining:
    """Frames a run was pre-trained for before its learning curve starts, and by what."""

    frames: int
    algo: str


def pretraining(metadata: Mapping[str, Any]) -> PreTraining | None:
    """The pre-training a submission's description declares (see the module docstring), or None.

    Raises:
        ValueError: the description declares more pre-training frames than ``training_frames``
            (which counts them), or declares it twice with different counts.
    """
    found = {(int(n.replace(",", "")), algo.strip()) for n, algo in _PRETRAINING.findall(metadata.get("description", ""))}
    if not found:
        return None
    if len(found) > 1:
        raise ValueError(f"the description declares pre-training {len(found)} ways: {sorted(found)}")
    (frames, algo), = found
    total = metadata["training_frames"]
    if frames > total:
        raise ValueError(f"the description declares {frames:,} frames of pre-training, more than its "
                         f"training_frames {total:,} (which count them)")
    return PreTraining(frames, algo)


@dataclass(frozen=True)
class Shifted:
    """An entry's learning curves of one env as drawn: frames shifted by pre-training."""

    runs: list[tuple[int, list[int], list[float]]]  # (training seed, frames, success), seeds in order
    pretraining: PreTraining | None
    problem: str | None  # why a declared pre-training was not applied


def shifted(data: Mapping[str, Any], env_id: str) -> Shifted | None:
    """``data``'s learning curves of ``env_id`` shifted right by its declared pre-training; None without curves."""
    items = data.get("learning_curves", {}).get(env_id)
    if not items:
        return None
    try:
        pre, problem = pretraining(data["metadata"]), None
    except ValueError as err:
        pre, problem = None, str(err)
    shift = pre.frames if pre else 0
    runs = [(int(c["training_seed"]), [int(f) + shift for f, _ in c["points"]], [float(v) for _, v in c["points"]])
            for c in sorted(items, key=lambda c: c["training_seed"])]
    return Shifted(runs, pre, problem)


def frames_to_reach(points: Sequence[Sequence[float]], level: float, offset: int = 0) -> int | None:
    """Frames (``offset`` added) at the first point whose success is at least ``level``; None if none is.

    Raises:
        ValueError: ``level`` is not in (0, 1] or ``offset`` is negative.
    """
    if not 0 < level <= 1:
        raise ValueError(f"level={level!r}; it must be a success rate in (0, 1]")
    if offset < 0:
        raise ValueError(f"offset={offset!r}; pre-training frames cannot be negative")
    for frames, success in points:
        if success >= level:
            return int(frames) + offset
    return None


def reach_by_seed(curves: Shifted, level: float) -> dict[int, int | None]:
    """``{training seed: frames to reach level}`` over an entry's (shifted) curves of one env."""
    return {seed: frames_to_reach(list(zip(x, y)), level) for seed, x, y in curves.runs}


def seed_frames(data: Mapping[str, Any], env_id: str) -> dict[int, int]:
    """``{training seed: frames it trained for}`` on ``env_id``, as its learning curve shows (see the module docstring).

    A curve that declares an impossible pre-training (:func:`pretraining` raises) is read unshifted.
    """
    meta = data["metadata"]
    least = int(meta["training_frames"])
    drawn = shifted(data, env_id)
    ends = {seed: x[-1] for seed, x, _ in drawn.runs if x} if drawn else {}
    return {int(seed): max(least, ends.get(int(seed), least)) for seed in meta["training_seeds"]}
