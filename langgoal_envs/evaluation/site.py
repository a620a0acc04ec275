"""The static leaderboard page, built from the submission files.

``build(root)`` reads ``root/submissions/*.json`` (each re-validated: a bad
file stops the build with its name and the validator's message) and the
verification records ``root/verified/*.json``, and writes

* ``root/index.html``: the protocol's description, then per env one ranked
  table per split (success rate IQM over training seeds with its interval,
  CSR area, mean length, seeds, training frames, advice, encoder, verified
  mark), the CSR curves and learning curves as pictures;
* ``root/assets/style.css``, ``root/assets/*.png`` (matplotlib, Agg);
* ``root/submission.schema.json`` (the format's JSON Schema),

all rendered into a temporary folder first and moved into place only when
complete, under the board's lock (:mod:`.lock`): a failed build leaves the
previous page whole.

Submissions are untrusted: every string goes through :func:`html.escape`,
links are emitted only for ``http``/``https`` URLs (with
``rel="nofollow noopener noreferrer"``), file names of pictures come from env
ids and not from submissions, agent names in pictures are drawn as plain
text (no mathtext), and the page carries a Content-Security-Policy that
allows no script at all (it needs none).

Ranking: entries verified for every training seed first, then the rest in a
group of their own, clearly labelled (a forged file that adds up must not
outrank a reproduced one); within a group, success-rate IQM, then CSR-area
IQM (faster successes first), then agent name.
"""

from __future__ import annotations

import hashlib
import html
import json
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np

from langgoal_envs.evaluation import metrics, submission
from langgoal_envs.evaluation.lock import board_lock
from langgoal_envs.evaluation.names import slug  # noqa: F401  (entries and env sections are named by it)
from langgoal_envs.evaluation.protocol import PROTOCOL, FAMILIES, Protocol
from langgoal_envs.language.base import SPLIT_NAMES

SPLIT_TITLES = {
    "train": "train (multitask, MT)",
    "test": "test (zero-shot, ZSL)",
    "train-syn": "train-syn (MT + synonyms)",
    "test-syn": "test-syn (ZSL + synonyms)",
}
CSP = "default-src 'none'; img-src 'self'; style-src 'self'; base-uri 'none'; form-action 'none'"

STYLE = """\
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2rem auto; max-width: 72rem; padding: 0 1rem; color: #1d1d1f; }
h1 { margin-bottom: .2rem; }
h2 { margin-top: 2.5rem; border-bottom: 1px solid #ddd; padding-bottom: .3rem; }
p.protocol { max-width: 60rem; line-height: 1.45; }
nav a { margin-right: 1rem; }
table.board { border-collapse: collapse; margin: 1rem 0 1.5rem; width: 100%; font-size: .92rem; }
table.board caption { text-align: left; font-weight: 600; padding: .3rem 0; }
table.board th, table.board td { border-bottom: 1px solid #e5e5e5; padding: .3rem .5rem; text-align: right; vertical-align: top; }
table.board th.agent, table.board td.agent { text-align: left; }
table.board tbody tr:nth-child(odd) { background: #fafafa; }
table.board tr.group th { text-align: left; font-weight: 600; font-size: .85rem; padding-top: .6rem; background: #eef6f0; }
table.board tbody.group-unverified tr.group th { background: #fdf1e1; color: #7a4b00; }
table.board tbody.group-unverified td.rank::before { content: "("; }
table.board tbody.group-unverified td.rank::after { content: ")"; }
.authors { color: #666; font-size: .82rem; }
.badge { background: #fde7c8; border-radius: .3rem; font-size: .75rem; padding: 0 .3rem; margin-left: .3rem; }
td.interval, td.date, td.frames { white-space: nowrap; }
table.entries td { text-align: left; }
.verified { color: #1a7f37; font-weight: 600; }
.unverified { color: #999; }
figure { margin: 1rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
footer { margin-top: 3rem; color: #777; font-size: .85rem; }
"""


@dataclass
class Entry:
    """One submission on the board."""

    name: str
    data: dict[str, Any]
    sha256: str
    verified_seeds: tuple[int, ...]

    @property
    def verified(self) -> bool:
        """Whether ``verify`` reproduced every training seed's outcomes (only then it ranks with the verified)."""
        return set(self.data["metadata"]["training_seeds"]) <= set(self.verified_seeds)


def load_entries(root: Path, protocol: Protocol = PROTOCOL) -> list[Entry]:
    """Every submission under ``root/submissions`` (validated) with its verified training seeds."""
    entries = []
    for path in sorted((root / "submissions").glob("*.json")):
        raw = path.read_bytes()
        try:
            data = submission.loads(raw)
            submission.validate(data, protocol)
        except submission.SubmissionError as err:
            raise submission.SubmissionError(f"{path.name}: {err.field}", str(err).split(": ", 1)[-1]) from None
        digest = hashlib.sha256(raw).hexdigest()
        record = root / "verified" / path.name
        seeds: tuple[int, ...] = ()
        if record.exists():
            rec = json.loads(record.read_text(encoding="utf-8"))
            if rec.get("sha256") == digest:
                seeds = tuple(sorted(int(s) for s in rec.get("training_seeds", [])))
        entries.append(Entry(path.stem, data, digest, seeds))
    return entries


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _safe_url(url: str | None) -> str | None:
    if not url:
        return None
    parsed = urlparse(url)
    return url if parsed.scheme in ("http", "https") and parsed.netloc else None


def _fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


def _env_order(entries: Sequence[Entry]) -> list[str]:
    """Envs on the board: registered order (KGW, then Doom), then anything else by name."""
    from langgoal_envs.evaluation.protocol import suite

    envs = {e for entry in entries for e in entry.data["results"]}
    known = [e for e in suite("all") if e in envs]
    return known + sorted(envs - set(known))


def _ranked(entries: Sequence[Entry], env_id: str, split: str) -> list[Entry]:
    """Entries of ``env_id`` in rank order: the verified first, then the rest, each by success, CSR area, name."""
    have = [e for e in entries if env_id in e.data["results"]]

    def key(e: Entry):
        agg = e.data["results"][env_id]["splits"][split]["aggregate"]
        return (not e.verified, -agg["success_iqm"], -agg["csr_area_iqm"], e.data["metadata"]["agent"].lower())

    return sorted(have, key=key)


#: The two groups of every table, in rank order, and their labels on the page.
GROUPS = {
    "verified": "Verified: every training seed's outcomes reproduced by langgoal leaderboard verify",
    "unverified": "Not verified: outcomes (of some or all training seeds) not reproduced by langgoal leaderboard verify, "
                  "so unchecked; ranked apart, below every verified entry",
}


def _grouped_body(ranked: Sequence[Entry], columns: int, row: Callable[[int, Entry], str]) -> str:
    """Table bodies, one per non-empty group (verified, then not), ranks counted within each group.

    An unverified entry never outranks a verified one: its numbers may be anything the
    validator cannot refute (an all-success file with recomputed aggregates passes it).
    """
    groups = {g: [e for e in ranked if e.verified == (g == "verified")] for g in GROUPS}
    labelled = bool(groups["unverified"])  # a board whose every entry is verified needs no labels
    out = []
    for group, members in groups.items():
        if not members:
            continue
        label = (f'<tr class="group"><th colspan="{columns}" scope="rowgroup">{_e(GROUPS[group])}</th></tr>'
                 if labelled else "")
        out.append(f'<tbody class="group-{group}">{label}' + "".join(row(i + 1, e) for i, e in enumerate(members)) + "</tbody>")
    return "".join(out)


def _row(rank: int, entry: Entry, env_id: str, split: str) -> str:
    meta = entry.data["metadata"]
    block = entry.data["results"][env_id]["splits"][split]
    agg = block["aggregate"]
    n_runs = agg["runs"]
    if n_runs >= 2:
        lo, hi = agg["success_iqm_ci"]
        ci_title = f"95% stratified-bootstrap interval of the IQM over {n_runs} training seeds (rliable)"
    else:
        lo, hi = block["runs"][0]["summary"]["success_ci"]
        ci_title = "95% Wilson interval over the episodes (one training seed)"
    name = _e(meta["agent"])
    url = _safe_url(meta.get("url"))
    agent = f'<a href="{_e(url)}" rel="nofollow noopener noreferrer">{name}</a>' if url else name
    if meta["privileged"]:
        agent += '<span class="badge" title="takes the env (bind) or reads more than the observation, as an oracle does">privileged</span>'
    agent += f'<div class="authors">{_e(", ".join(meta["authors"]))}</div>'
    seeds = meta["training_seeds"]
    if entry.verified_seeds and set(seeds) <= set(entry.verified_seeds):
        verified = '<span class="verified" title="outcomes reproduced by langgoal leaderboard verify">&#10003;</span>'
    elif entry.verified_seeds:
        verified = f'<span class="verified">&#10003; {len(set(seeds) & set(entry.verified_seeds))}/{len(seeds)} seeds</span>'
    else:
        verified = '<span class="unverified">&mdash;</span>'
    advice = "none" if meta["advice_budget"] is None else f"{meta['advice_budget']:g}"
    return (
        f'<tr data-agent="{name}" data-entry="{_e(entry.name)}">'
        f'<td class="rank">{rank}</td><td class="agent">{agent}</td><td class="mark">{verified}</td>'
        f'<td class="success" data-value="{agg["success_iqm"]!r}">{_fmt(agg["success_iqm"])}</td>'
        f'<td class="interval" data-low="{lo!r}" data-high="{hi!r}" title="{_e(ci_title)}">[{_fmt(lo)}, {_fmt(hi)}]</td>'
        f'<td class="csr" data-value="{agg["csr_area_iqm"]!r}">{_fmt(agg["csr_area_iqm"])}</td>'
        f'<td class="length" data-value="{agg["mean_length"]!r}">{_fmt(agg["mean_length"], 2)}</td>'
        f'<td class="seeds">{len(seeds)}</td><td class="frames">{meta["training_frames"]:,}</td>'
        f'<td class="advice">{_e(advice)}</td><td class="encoder">{_e(meta["encoder"])}</td><td class="date">{_e(meta["date"])}</td></tr>'
    )


def _table(entries: Sequence[Entry], env_id: str, split: str) -> str:
    body = _grouped_body(_ranked(entries, env_id, split), 12, lambda rank, e: _row(rank, e, env_id, split))
    return (
        f'<table class="board" id="board-{slug(env_id)}-{split}" data-env="{_e(env_id)}" data-split="{split}">'
        f"<caption>{_e(SPLIT_TITLES[split])}</caption>"
        '<thead><tr><th>#</th><th class="agent">Agent</th><th>Verified</th><th>Success (IQM)</th>'
        "<th>95% interval</th><th>CSR area</th><th>Mean length</th><th>Seeds</th><th>Training frames</th>"
        f"<th>Advice</th><th>Encoder</th><th>Date</th></tr></thead>{body}</table>"
    )


def _suite_table(entries: Sequence[Entry], fam: str, env_ids: Sequence[str], split: str) -> str:
    """IQM over (training seeds x envs) of agents that cover every env of the family, stratified by env."""
    rows = []
    for entry in entries:
        res = entry.data["results"]
        if not all(e in res for e in env_ids):
            continue
        # (runs, tasks): runs in training-seed order; every env carries every seed (validated).
        scores = np.array([[run["summary"]["success_rate"] for run in res[e]["splits"][split]["runs"]] for e in env_ids]).T
        point, lo, hi = metrics.iqm_interval(scores)
        rows.append((point, entry, lo, hi, scores.shape[0]))
    rows.sort(key=lambda r: (not r[1].verified, -r[0], r[1].data["metadata"]["agent"].lower()))
    by_entry = {id(r[1]): r for r in rows}

    def row(rank: int, e: Entry) -> str:
        p, _, lo, hi, n = by_entry[id(e)]
        return (f'<tr data-agent="{_e(e.data["metadata"]["agent"])}" data-entry="{_e(e.name)}"><td class="rank">{rank}</td>'
                f'<td class="agent">{_e(e.data["metadata"]["agent"])}</td>'
                f'<td class="success" data-value="{p!r}">{_fmt(p)}</td>'
                f'<td class="interval">{f"[{_fmt(lo)}, {_fmt(hi)}]" if n >= 2 else "&mdash; (one seed)"}</td>'
                f'<td class="seeds">{n}</td></tr>')

    body = _grouped_body([r[1] for r in rows], 5, row)
    return (
        f'<table class="board suite" id="suite-{fam}-{split}" data-split="{split}"><caption>{_e(SPLIT_TITLES[split])}</caption>'
        '<thead><tr><th>#</th><th class="agent">Agent</th><th>Success (IQM over seeds &times; envs)</th>'
        f"<th>95% stratified-bootstrap interval</th><th>Seeds</th></tr></thead>{body}</table>"
    )


def _entries_table(entries: Sequence[Entry]) -> str:
    rows = []
    for entry in sorted(entries, key=lambda e: e.data["metadata"]["agent"].lower()):
        meta = entry.data["metadata"]
        url = _safe_url(meta.get("url"))
        link = f'<a href="{_e(url)}" rel="nofollow noopener noreferrer">{_e(url)}</a>' if url else ""
        versions = ", ".join(f"{k} {v}" for k, v in meta["package_versions"].items())
        rows.append(
            f'<tr data-entry="{_e(entry.name)}"><td>{_e(meta["agent"])}</td><td>{_e(", ".join(meta["authors"]))}</td>'
            f'<td>{_e(meta.get("description", ""))}</td><td>{link}</td><td><code>{_e(meta["code_commit"][:12])}</code></td>'
            f"<td>{_e(versions)}</td></tr>"
        )
    return (
        '<section id="submissions"><h2>Submissions</h2><table class="board entries"><thead><tr><th>Agent</th><th>Authors</th>'
        "<th>Description</th><th>Link</th><th>Commit</th><th>Packages</th></tr></thead><tbody>"
        + "".join(rows) + "</tbody></table></section>"
    )


def _embeddings_table(entries: Sequence[Entry]) -> str:
    """Entries' goal-embedding analyses (``goal_embeddings`` blocks), one row per env and training seed."""
    rows = []
    for entry in sorted(entries, key=lambda e: e.data["metadata"]["agent"].lower()):
        for env_id, items in sorted(entry.data.get("goal_embeddings", {}).items()):
            for item in items:
                def cell(v: Any, p: Any = None) -> str:
                    return "&ndash;" if v is None else f"{_fmt(v, 2)}" + ("" if p is None else f" <small>(p {_fmt(p, 3)})</small>")

                attrs = item["attributes"]
                rows.append(
                    f'<tr data-entry="{_e(entry.name)}"><td class="agent">{_e(entry.data["metadata"]["agent"])}</td>'
                    f"<td>{_e(env_id)}</td><td>{item['training_seed']}</td><td>{item['instructions']} &times; {item['dim']}</td>"
                    + "".join(f"<td>{cell(attrs[a]['ratio'], attrs[a]['p_value']) if a in attrs else '&ndash;'}</td>"
                              for a in submission.EMBEDDING_ATTRIBUTES)
                    + f"<td>{cell(item['synonym_recall_at_1'])} / {cell(item['synonym_recall_at_5'], item['synonym_p_value'])}</td>"
                    f"<td>{cell(item['zero_shot_spearman'], item['zero_shot_p_value'])}</td></tr>"
                )
    if not rows:
        return ""
    heads = "".join(f"<th>{a}</th>" for a in submission.EMBEDDING_ATTRIBUTES)
    return (
        '<section id="goal-embeddings"><h2>Goal embeddings</h2><p>From <code>langgoal-analyze embeddings</code>: '
        "for each attribute, the mean correlation distance between goal embeddings of instructions that share it "
        "over those that do not (below 1: the encoder groups instructions by it; p: permutation test); synonym "
        "recall@1 / @5 of the canonical instruction among all; zero-shot: Spearman correlation between a held-out "
        "instruction's distance to the nearest training one and the agent's success on it. &ndash; = not "
        "applicable.</p><table class=\"board embeddings\"><thead><tr><th class=\"agent\">Agent</th><th>Env</th>"
        f"<th>Seed</th><th>Instructions &times; dim</th>{heads}<th>Synonyms R@1 / R@5</th><th>Zero-shot &rho;</th>"
        "</tr></thead><tbody>" + "".join(rows) + "</tbody></table></section>"
    )


def _label(text: str) -> str:
    """Agent names in pictures: plain text (matplotlib would parse ``$...$`` as math)."""
    return text.replace("$", r"\$")


def _colours(entries: Sequence[Entry]) -> dict[str, str]:
    """One colour per entry, the same in every picture."""
    return {e.name: f"C{i % 10}" for i, e in enumerate(sorted(entries, key=lambda e: e.name))}


def _plots(entries: Sequence[Entry], env_id: str, assets: Path) -> list[tuple[str, str]]:
    """Write this env's CSR (and learning-curve) pictures; returns ``[(file name, caption)]``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = []
    colour = _colours(entries)
    ranked = _ranked(entries, env_id, "train")
    fig, axes = plt.subplots(1, len(SPLIT_NAMES), figsize=(4 * len(SPLIT_NAMES), 3.3), sharey=True, constrained_layout=True)
    steps = None
    for ax, split in zip(axes, SPLIT_NAMES):
        for entry in ranked:
            res = entry.data["results"][env_id]
            steps = res["max_steps"]
            curves = [metrics.csr_curve([r["success"] for r in run["episodes"]], [r["length"] for r in run["episodes"]], steps)
                      for run in res["splits"][split]["runs"]]
            ax.step(np.arange(steps + 1), np.mean(curves, axis=0), where="post", color=colour[entry.name],
                    label=_label(entry.data["metadata"]["agent"]))
        ax.set_title(split)
        ax.set_xlabel("episode length x")
        ax.set_xlim(0, steps)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("CSR(x)")
    axes[-1].legend(loc="lower right", fontsize=7)
    fig.suptitle(f"{env_id}: cumulative success rate (mean over training seeds)", fontsize=10)
    name = f"csr-{slug(env_id)}.png"
    fig.savefig(assets / name, dpi=90, metadata={"Software": None})
    plt.close(fig)
    out.append((name, f"{env_id}: cumulative success rate CSR(x), the fraction of episodes that succeeded within x steps (appendix F), per split."))

    with_curves = [e for e in ranked if env_id in e.data.get("learning_curves", {})]
    if with_curves:
        fig, ax = plt.subplots(figsize=(6.5, 3.6), constrained_layout=True)
        for entry in with_curves:
            for j, curve in enumerate(entry.data["learning_curves"][env_id]):
                pts = np.array(curve["points"], dtype=float)
                ax.plot(pts[:, 0], pts[:, 1], color=colour[entry.name], alpha=0.8,
                        label=_label(entry.data["metadata"]["agent"]) if j == 0 else None)
        ax.set_xlabel("training frames")
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title(f"{env_id}: learning curves (one line per training seed)", fontsize=10)
        name = f"learning-{slug(env_id)}.png"
        fig.savefig(assets / name, dpi=90, metadata={"Software": None})
        plt.close(fig)
        out.append((name, f"{env_id}: success rate during training, as reported by each submission."))
    return out


def _favicon(assets: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(0.32, 0.32), dpi=100)
    fig.patch.set_facecolor("#1a7f37")
    fig.savefig(assets / "favicon.png", metadata={"Software": None})
    plt.close(fig)


def build(root: str | Path = "leaderboard", protocol: Protocol = PROTOCOL) -> Path:
    """Write the static site under ``root``; returns the path of ``index.html``.

    The page is built whole in a temporary folder inside ``root`` and only then moved
    into place (file by file, each an atomic rename; the index last, stale pictures removed
    after it), so a build that fails, on a bad submission or a full disk, leaves the
    previous page as it was.
    """
    root = Path(root)
    with board_lock(root):  # no submit stores a file halfway through the reading
        entries = load_entries(root, protocol)
        with tempfile.TemporaryDirectory(prefix=".build-", dir=root) as tmp:
            staged = Path(tmp)
            _render(entries, staged, protocol)
            _swap_in(staged, root)
    return root / "index.html"


def _swap_in(staged: Path, root: Path) -> None:
    """Move a complete staged page into ``root``: pictures and style, schema, index, then drop stale pictures."""
    assets = root / "assets"
    assets.mkdir(exist_ok=True)
    fresh = {p.name for p in (staged / "assets").iterdir()}
    for name in sorted(fresh):
        os.replace(staged / "assets" / name, assets / name)
    os.replace(staged / "submission.schema.json", root / "submission.schema.json")
    os.replace(staged / "index.html", root / "index.html")
    for old in assets.glob("*.png"):
        if old.name not in fresh:
            old.unlink()  # pictures of envs no longer on the board


def _render(entries: Sequence[Entry], out: Path, protocol: Protocol) -> None:
    """Write the whole page (index, assets, schema) into the empty folder ``out``."""
    assets = out / "assets"
    assets.mkdir()
    (assets / "style.css").write_text(STYLE, encoding="utf-8")
    _favicon(assets)
    (out / "submission.schema.json").write_text(json.dumps(submission.SCHEMA, indent=2) + "\n", encoding="utf-8")

    envs = _env_order(entries)
    sections = []
    for env_id in envs:
        first = next(e for e in entries if env_id in e.data["results"])
        steps = first.data["results"][env_id]["max_steps"]
        tables = "".join(_table(entries, env_id, s) for s in SPLIT_NAMES)
        figures = "".join(
            f'<figure><img src="assets/{_e(n)}" alt="{_e(c)}"><figcaption>{_e(c)}</figcaption></figure>'
            for n, c in _plots(entries, env_id, assets)
        )
        sections.append(
            f'<section id="{slug(env_id)}"><h2>{_e(env_id)}</h2>'
            f"<p>{protocol.n_episodes(env_id):,} episodes per split, step limit T = {steps}.</p>{tables}{figures}</section>"
        )
    from langgoal_envs.evaluation.protocol import family

    summaries = []
    for fam in FAMILIES:
        fam_envs = [e for e in envs if family(e) == fam]
        if len(fam_envs) >= 2:
            tables = "".join(_suite_table(entries, fam, fam_envs, s) for s in SPLIT_NAMES)
            summaries.append(f'<section id="suite-{fam}"><h2>{fam.upper() if fam == "kgw" else fam.capitalize()} suite</h2>'
                             f"<p>Agents evaluated on all of {_e(', '.join(fam_envs))}.</p>{tables}</section>")
    nav = "".join(f'<a href="#{slug(e)}">{_e(e)}</a>' for e in envs) + '<a href="#submissions">Submissions</a>'
    body = ("".join(summaries + sections) + _embeddings_table(entries) + _entries_table(entries)
            if entries else "<p>No submissions yet.</p>")
    page = (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        f'<meta http-equiv="Content-Security-Policy" content="{CSP}">'
        '<meta name="referrer" content="no-referrer">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        "<title>LangGoal leaderboard</title>"
        '<link rel="icon" href="assets/favicon.png" type="image/png">'
        '<link rel="stylesheet" href="assets/style.css"></head><body>'
        "<header><h1>LangGoal leaderboard</h1>"
        f'<p class="protocol">{_e(protocol.describe())}</p>'
        "<p>Intervals: with two or more training seeds, the 95% stratified-bootstrap interval of the IQM; with one, "
        "the 95% Wilson interval over its episodes. &#10003; = outcomes reproduced by <code>langgoal leaderboard "
        "verify</code>; entries not verified for every training seed are ranked apart, below the verified ones "
        "(the validator checks that a file adds up, not that an agent produced it). <em>privileged</em> = the agent "
        "takes the env (<code>bind</code>) or reads more than the observation (the reference oracle plans with the "
        f"env's rules). {len(entries)} submission(s).</p>"
        f"<nav>{nav}</nav></header>{body}"
        '<footer>Built by <code>langgoal leaderboard build</code> from <code>leaderboard/submissions/</code>; '
        "format: <code>submission.schema.json</code>.</footer></body></html>\n"
    )
    (out / "index.html").write_text(page, encoding="utf-8")
