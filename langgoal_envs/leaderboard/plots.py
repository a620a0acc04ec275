"""The leaderboard page's pictures (matplotlib, Agg): CSR curves, learning curves, sample efficiency, heat maps.

Every picture of an env section draws that env's entries in the summary table's order with
one :class:`Style` each (:func:`styles`): the Okabe-Ito palette, which stays distinct under
the common colour-vision deficiencies, and past eight lines the same colours again with
another line style. An entry's style is its own, not its rank's: its name picks its colour,
so it keeps it from build to build while entries come and go. The page shows each row's
style as a key next to its name. Legends sit outside the axes, so no curve is hidden under
one. Labels are plain text (:func:`label`: no mathtext from a submitted ``$``).

The heat maps' text is :data:`TEXT_PT` (11.8 px at :data:`DPI`) and the page shows them at
full size (in a box of their own that scrolls where one is wider than the page); one whose
instructions would make it wider than :data:`PAGE_PX` turns them into rows instead
(Doom's 70 instructions), so it fits.

The functions take plain numbers, not submissions: :mod:`.site` reads the submissions, and
:mod:`.picture_cache` reuses a picture drawn before from the same arguments and this code.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Okabe & Ito (2008), yellow last: it is the faintest on white.
OKABE_ITO: tuple[str, ...] = ("#E69F00", "#56B4E9", "#009E73", "#0072B2", "#D55E00", "#CC79A7", "#000000", "#F0E442")
#: Line styles by round through the palette: matplotlib's name and the SVG ``stroke-dasharray`` of the page's key.
LINE_STYLES: tuple[tuple[str, str], ...] = (("-", ""), ("--", "6 3"), (":", "1.5 2.5"), ("-.", "6 2 1.5 2"))
#: The heat maps' colour map: sequential and colour-blind safe (perceptually uniform, readable in grey).
HEAT_CMAP = "cividis"
DPI = 100
#: Text size of the heat maps, in points: 8.5 pt is 11.8 px at DPI 100 (the page's floor for text is 11 px).
TEXT_PT = 8.5
#: The widest picture the page's column shows without scaling it down (76rem less its padding, at 16 px per rem).
PAGE_PX = 1180


@dataclass(frozen=True)
class Style:
    """How one entry is drawn: colour and line style (and the page key's dash pattern)."""

    colour: str
    linestyle: str
    dasharray: str


def styles(names: Sequence[str]) -> dict[str, Style]:
    """A distinct style per name, each name's own from build to build.

    A name prefers the palette colour its SHA-256 picks (not its rank, which moves whenever an
    entry joins). Names are served in the order given, each taking the first free (colour, line
    style) from its preferred colour on, solid lines first: up to 32 names get distinct styles,
    and a name keeps its style when names after it join. The page gives an env's entries oldest
    first, so a new entry never takes an older one's colour.
    """
    combos = len(OKABE_ITO) * len(LINE_STYLES)
    taken: set[tuple[int, int]] = set()
    out: dict[str, Style] = {}
    for name in names:
        prefer = int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "big") % len(OKABE_ITO)
        slots = [(k // len(OKABE_ITO), (prefer + k) % len(OKABE_ITO)) for k in range(combos)]
        free = [slot for slot in slots if slot not in taken]
        dash, colour = free[0] if free else slots[len(out) % combos]  # past 32 names, styles repeat
        taken.add((dash, colour))
        out[name] = Style(OKABE_ITO[colour], *LINE_STYLES[dash])
    return out


def label(text: str) -> str:
    """Text for a picture, drawn as written (matplotlib would parse ``$...$`` as math)."""
    return text.replace("$", r"\$")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def frames_tick(x: float, _pos: object = None) -> str:
    """An axis tick in frames: 0, 250k, 1.5M."""
    if x == 0:
        return "0"
    return f"{x / 1e6:g}M" if abs(x) >= 1e6 else f"{x / 1e3:g}k"


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    _pyplot().close(fig)


def csr_figure(path: Path, env_id: str, series: Sequence[tuple[Style, str, Mapping[str, np.ndarray]]], max_steps: int) -> None:
    """CSR(x) per split, one line per entry (``series``: style, name, {split: curve of length T + 1})."""
    plt = _pyplot()
    splits = list(series[0][2])
    fig, axes = plt.subplots(1, len(splits), figsize=(3.2 * len(splits), 3.0), sharey=True, layout="constrained")
    for ax, split in zip(np.atleast_1d(axes), splits):
        for style, name, curves in series:
            ax.step(np.arange(max_steps + 1), curves[split], where="post", color=style.colour, linestyle=style.linestyle,
                    label=label(name))
        ax.set_title(split, fontsize=9)
        ax.set_xlabel("episode length x", fontsize=8)
        ax.set_xlim(0, max_steps)
        ax.set_ylim(0, 1.02)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("CSR(x)", fontsize=8)
    handles, names = np.atleast_1d(axes)[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncols=min(len(series), 3), fontsize=7, frameon=False)
    fig.suptitle(f"{env_id.split('/')[-1]}: cumulative success rate (mean over training seeds)", fontsize=9)
    _save(fig, path)


def learning_figure(path: Path, env_id: str, series: Sequence[tuple[Style, str, Sequence[tuple[int, np.ndarray, np.ndarray]]]],
                    levels: Sequence[float], offsets: Mapping[str, int]) -> None:
    """Success during training, one line per training seed (``series``: style, name, [(seed, frames, success)]).

    Frames are already offset by pre-training; ``offsets`` (name -> frames) marks where such a
    run's own training began. Dotted lines: the sample-efficiency ``levels``.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.3), layout="constrained")
    for style, name, runs in series:
        for j, (_, x, y) in enumerate(runs):
            ax.plot(x, y, color=style.colour, linestyle=style.linestyle, alpha=0.9, linewidth=1.3,
                    label=label(name) if j == 0 else None)
        if offsets.get(name):
            ax.axvline(offsets[name], color=style.colour, linestyle=style.linestyle, linewidth=0.8, alpha=0.6)
    for level in levels:
        ax.axhline(level, color="#666666", linestyle=":", linewidth=0.8)
    ax.set_xlabel("training frames (pre-training included)", fontsize=8)
    ax.set_ylabel("MT success rate", fontsize=8)
    ax.xaxis.set_major_formatter(frames_tick)
    ax.set_ylim(0, 1.02)
    ax.set_xlim(left=0)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    ax.set_title(f"{env_id.split('/')[-1]}: learning curves (a line per training seed)", fontsize=9, loc="left")
    _save(fig, path)


def efficiency_figure(path: Path, env_id: str, rows: Sequence[tuple[Style, str, Mapping[float, Mapping[int, int | None]]]],
                      x_max: int) -> None:
    """Frames to reach each success level, one marker per training seed; seeds that never did sit at "not reached"."""
    plt = _pyplot()
    levels = sorted({lv for _, _, by_level in rows for lv in by_level})
    markers = ("o", "^", "s", "D")
    never = x_max * 1.12
    fig, ax = plt.subplots(figsize=(6.4, 0.9 + 0.32 * len(rows)), layout="constrained")
    for i, (style, _, by_level) in enumerate(rows):
        for k, level in enumerate(levels):
            y = i + (k - (len(levels) - 1) / 2) * 0.28
            for frames in by_level.get(level, {}).values():
                reached = frames is not None
                ax.plot(frames if reached else never, y, marker=markers[k % len(markers)], linestyle="none", markersize=6,
                        color=style.colour, markerfacecolor=style.colour if reached else "white", markeredgewidth=1.2)
    for k, level in enumerate(levels):
        ax.plot([], [], marker=markers[k % len(markers)], linestyle="none", color="#444444", label=f"success {level:g}")
    ax.plot([], [], marker="o", linestyle="none", color="#444444", markerfacecolor="white", label="not reached")
    ax.axvline(x_max * 1.04, color="#999999", linewidth=0.8)
    ax.set_yticks(range(len(rows)), [label(name) for _, name, _ in rows], fontsize=7)
    ax.set_ylim(len(rows) - 0.5, -0.5)
    from matplotlib.ticker import MaxNLocator

    ticks = [t for t in MaxNLocator(6).tick_values(0, x_max) if 0 <= t <= x_max]
    ax.set_xticks([*ticks, never], [frames_tick(t) for t in ticks] + ["not\nreached"], fontsize=7)
    ax.set_xlim(0, x_max * 1.2)
    ax.set_xlabel("training frames to reach the success level (pre-training included)", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    ax.set_title(f"{env_id.split('/')[-1]}: frames to reach a success level", fontsize=9, loc="left")
    _save(fig, path)


def heatmap_figure(path: Path, env_id: str, names: Sequence[str], columns: Mapping[str, Sequence[str]],
                   values: Mapping[str, np.ndarray]) -> None:
    """Success per instruction (:func:`heatmap`), saved to ``path``."""
    _save(heatmap(env_id, names, columns, values), path)


def _text_inches(chars: int) -> float:
    """About how long a line of ``chars`` characters of :data:`TEXT_PT` text is, in inches."""
    return chars * TEXT_PT / 72 * 0.58


def heatmap(env_id: str, names: Sequence[str], columns: Mapping[str, Sequence[str]], values: Mapping[str, np.ndarray]):
    """The heat map of success per instruction and entry, as a matplotlib figure (:func:`heatmap_figure` saves it).

    ``columns["train"]`` and ``["test"]`` are the canonical instructions; ``values[split]`` is
    ``(entries, instructions of its base split)``, NaN where there were no episodes. Four panels:
    ``train`` and ``test`` (the instructions as written), ``train-syn`` and ``test-syn`` (their
    synonym phrasings). Instructions run across, one column each, unless that makes the
    picture wider than :data:`PAGE_PX`: then they run down, one row each, and the entries across.
    """
    plt = _pyplot()
    counts = [max(len(columns["train"]), 1), max(len(columns["test"]), 1)]
    annotated = sum(counts) <= 24  # numbers in the cells where they fit (and stay quick to draw)
    line = 0.17  # a cell along the tick labels: one line of text
    cell = 0.45 if annotated else line  # room for "100" as well
    longest_name = _text_inches(max(len(n) for n in names)) + 0.15
    longest_text = _text_inches(max(len(c) for cs in columns.values() for c in cs)) + 0.15
    colourbar = 1.0
    width_across = longest_name + cell * sum(counts) + colourbar + 0.3
    down = width_across * DPI > PAGE_PX
    if down:  # rows: train | train-syn above test | test-syn, an instruction each; columns: entries
        panels = (("train", "train-syn"), ("test", "test-syn"))
        width = longest_text + 2 * max(cell, 0.26) * len(names) + colourbar + 0.4
        height = 0.9 + max(line, 0.26 if annotated else line) * sum(counts) + longest_name + 0.4
        ratios = {"height_ratios": counts}
    else:  # rows: train | test above train-syn | test-syn, an entry each; columns: instructions
        panels = (("train", "test"), ("train-syn", "test-syn"))
        width = width_across
        height = 0.9 + 2 * 0.26 * len(names) + 0.5 + min(longest_text, 3.6)
        ratios = {"width_ratios": counts}
    fig, axes = plt.subplots(2, 2, figsize=(width, height), sharex="col", sharey="row", layout="constrained", **ratios)
    cmap = plt.get_cmap(HEAT_CMAP).with_extremes(bad="#dddddd")
    image = None
    for r, row in enumerate(panels):
        for c, split in enumerate(row):
            ax = axes[r][c]
            base = ("train", "test")[r if down else c]
            instructions = [label(t) for t in columns[base]]
            data = values[split].T if down else values[split]
            image = ax.imshow(data, cmap=cmap, vmin=0, vmax=1, aspect="auto", interpolation="nearest")
            if annotated:
                for (i, j), v in np.ndenumerate(data):
                    if not np.isnan(v):
                        ax.text(j, i, f"{v * 100:.0f}", ha="center", va="center", fontsize=TEXT_PT,
                                color="black" if v > 0.55 else "white")
            ax.set_title(split, fontsize=TEXT_PT + 1)
            entries = [label(n) for n in names]
            rows, cols = (instructions, entries) if down else (entries, instructions)
            ax.set_yticks(range(len(rows)), rows, fontsize=TEXT_PT)
            ax.set_xticks(range(len(cols)), cols, rotation=90, fontsize=TEXT_PT)
            ax.tick_params(length=2)
    bar = fig.colorbar(image, ax=axes, shrink=0.6 if not down else 0.3)
    bar.set_label("success rate", fontsize=TEXT_PT)
    bar.ax.tick_params(labelsize=TEXT_PT)
    fig.suptitle(f"{env_id.split('/')[-1]}: success per instruction (%)", fontsize=TEXT_PT + 1.5)
    return fig


def favicon(path: Path) -> None:
    """The page's icon: a small green square."""
    plt = _pyplot()
    fig = plt.figure(figsize=(0.32, 0.32), dpi=100)
    fig.patch.set_facecolor("#1a7f37")
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
