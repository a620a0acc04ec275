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


def learning_curve(run_dirs: Sequence[str | Path], out: str | Path, title: str = "", labels: Sequence[str] | None = None) -> Path:
    """Plot MT evaluation success (solid) and recent training success (faint) against frames for each run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    for k, run in enumerate(run_dirs):
        run = Path(run)
        label = labels[k] if labels else run.name
        ev = [r for r in read_csv(run / "eval.csv") if r.get("split", "train") == "train"]
        pr = read_csv(run / "progress.csv")
        line = None
        if ev:
            (line,) = ax.plot([int(r["frame"]) for r in ev], [float(r["success"]) for r in ev], marker="o", ms=3, label=f"{label} (MT eval)")
        if pr:
            ax.plot([int(r["frame"]) for r in pr], [float(r["train_success"]) for r in pr], alpha=0.35, lw=1,
                    color=None if line is None else line.get_color(), label=f"{label} (training episodes)")
    ax.set_xlabel("frames")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(title or "learning curve")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out)
    plt.close(fig)
    return out
