"""Learning-curve pictures from run folders (``eval.csv``, ``progress.csv``)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path


def read_csv(path: Path) -> list[dict[str, str]]:
    """Rows of a CSV file (empty when it does not exist)."""
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def curve_points(run_dir: str | Path, max_frames: int | None = None) -> tuple[list[tuple[int, float]], list[tuple[int, float]]]:
    """``(MT evaluation points, recent training-success points)`` of a run, up to ``max_frames`` (all if None)."""
    run = Path(run_dir)
    keep = (lambda f: True) if max_frames is None else (lambda f: f <= max_frames)
    ev = [(int(r["frame"]), float(r["success"])) for r in read_csv(run / "eval.csv") if r.get("split", "train") == "train"]
    pr = [(int(r["frame"]), float(r["train_success"])) for r in read_csv(run / "progress.csv")]
    return [p for p in ev if keep(p[0])], [p for p in pr if keep(p[0])]


def _axes():
    """A figure and axes of the run pictures' size, on the file-only backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(7, 4.2), dpi=110)


def _save(fig, ax, out: str | Path, ylabel: str, title: str) -> Path:
    """Label a frames axis, add grid, title and legend, write ``out`` and close the figure."""
    import matplotlib.pyplot as plt

    ax.set_xlabel("frames")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out)
    plt.close(fig)
    return out


def learning_curve(run_dirs: Sequence[str | Path], out: str | Path, title: str = "", labels: Sequence[str] | None = None,
                   max_frames: int | None = None) -> Path:
    """Plot MT evaluation success (solid) and recent training success (faint) against frames for each run.

    ``max_frames`` cuts every run there, so runs of different lengths compare on one axis.
    """
    fig, ax = _axes()
    for k, run in enumerate(run_dirs):
        run = Path(run)
        label = labels[k] if labels else run.name
        ev, pr = curve_points(run, max_frames)
        line = None
        if ev:
            (line,) = ax.plot(*zip(*ev), marker="o", ms=3, label=f"{label} (MT eval)")
        if pr:
            ax.plot(*zip(*pr), alpha=0.35, lw=1,
                    color=None if line is None else line.get_color(), label=f"{label} (training episodes)")
    ax.set_ylim(-0.02, 1.02)
    return _save(fig, ax, out, "success rate", title or "learning curve")


#: The run logs ``progress_plot`` reads: the training log, and the greedy monitor's (its ``train`` split rows).
LOGS = ("progress.csv", "eval.csv")


def progress_plot(run_dirs: Sequence[str | Path], column: str, out: str | Path, title: str = "",
                  labels: Sequence[str] | None = None, log: str = "progress.csv", ylim: tuple[float, float] | None = None) -> Path:
    """Plot one column of a run log against frames for each run.

    ``log="progress.csv"`` (A3C's ``entropy``, DQN's ``loss``...) or ``"eval.csv"`` (the monitor's
    ``success``, ``mean_length``, ``terminated``: on a single-target Doom room the share of episodes that
    reached an object), whose ``train``-split rows are drawn. Raises ValueError for any other ``log``, and
    naming the columns a run has when one lacks ``column``.
    """
    if log not in LOGS:
        raise ValueError(f"log must be one of {LOGS}, not {log!r}")
    series = []
    for k, run in enumerate(run_dirs):
        rows = read_csv(Path(run) / log)
        if not rows or column not in rows[0]:
            have = sorted(rows[0]) if rows else []
            raise ValueError(f"{run}: {log} has no column {column!r}; its columns: {have}")
        rows = [r for r in rows if r.get("split", "train") == "train"]
        points = [(int(float(r["frame"])), float(r[column])) for r in rows if r[column] not in ("", None)]
        series.append((labels[k] if labels else Path(run).name, points))
    fig, ax = _axes()
    for label, points in series:
        if points:
            ax.plot(*zip(*points), lw=1.2, label=label, marker="o" if log == "eval.csv" else None, ms=3)
    if ylim is not None:
        ax.set_ylim(*ylim)
    return _save(fig, ax, out, column, title or column)
