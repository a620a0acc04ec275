"""The static leaderboard page, built from the submission files.

``build(root)`` reads ``root/submissions/*.json`` (each re-validated: a bad
file stops the build with its name and the validator's message) and the
verification records ``root/verified/*.json``, and writes

* ``root/index.html``, one page, in this order:

  - the protocol's description;
  - per suite with two or more envs on the board (KGW, Doom), the **suite view**
    (:mod:`.suite_agents`): one row per agent, entries trained per env gathered under
    the agent's name, its MT and ZSL success IQM on each env (``missing`` where it has
    no entry), the mean over the envs it covers and how many it covers; below it,
    collapsed, the per-split IQM over training seeds x envs of the entries that cover
    every env (stratified-bootstrap intervals);
  - per env, the **summary table** first: one row per entry, MT / ZSL / MT+syn /
    ZSL+syn success IQM with their 95% intervals, the ZSL gap (MT - ZSL), sample
    efficiency (frames to reach success 0.5 and 0.75 on the learning curve,
    :mod:`.curves`), training frames (rounded, :mod:`.display`; the range of the
    seeds' counts where their curves end apart, :func:`.curves.seed_frames`), encoder,
    advice budget (a percentage of frames); then the **learned agents** (:func:`learned`:
    trained for more than 0 frames and not privileged, as submitted, so not random play
    nor the oracle planner) ranked alike, MT and ZSL, and under them what the ACTRCE
    paper reports for the env (:mod:`.paper`, the numbers in
    ``langgoal_envs/data/paper_results.json``), each row marked as reported in the paper
    and not run here, with where in the paper it is; then the pictures (learning curves,
    sample efficiency, success per instruction as a heat map, :mod:`.breakdown`); then,
    collapsed under ``<details>``, the four per-split tables (CSR area, mean
    length, seeds, date) and the CSR curves. Details stay on the same page rather
    than on per-env pages: one file is what ``build`` checks and swaps in whole,
    and ``<details>`` opens without any script;
  - goal embeddings, the definition of every column (once, ``#columns``; each
    column heading carries its definition as a tooltip too), the submissions
    (links, and commits linked where the entry names a repository on a known forge);

* ``root/assets/style.css``, ``root/assets/*.png`` (:mod:`.plots`, matplotlib Agg), each picture
  drawn only when its inputs or the drawing code changed since it was last drawn and copied
  from the picture cache otherwise (:mod:`.picture_cache`, outside the board), so adding an
  entry redraws the pictures of its envs only;
* ``root/submission.schema.json`` (the format's JSON Schema),

all rendered into a temporary folder first and moved into place only when
complete, under the board's lock (:mod:`.lock`): a failed build leaves the
previous page whole.

Inside an env's section names do not repeat that env: "ACTRCE-DQN (gru,
KGW-Single-v0)" reads "ACTRCE-DQN (gru)" there (:func:`.display.section_name`),
with the full name as its tooltip and in ``data-agent``. A learning curve of a
pre-trained run is shifted by its pre-training frames (:func:`.curves.pretraining`
reads them from the description: the format has no field for them).

Submissions are untrusted: every string goes through :func:`html.escape`,
links are emitted only for ``http``/``https`` URLs (with
``rel="nofollow noopener noreferrer"``), file names of pictures come from env
ids and not from submissions, agent names in pictures are drawn as plain
text (no mathtext), and the page carries a Content-Security-Policy that
allows no script at all (it needs none) and no inline style (the key of each
row is an inline SVG whose colour is an attribute, not a style).

Verified means one of two things, and the mark says which (:func:`_mark`):
"here", the run that built the page reproduced the outcomes (``reproduce``
passes what it verified), or "signed", a verification record whose signature
checks under the board's key (:mod:`.records`); a record that is unsigned,
signed with another key or altered counts for nothing, and its row says why.
Only outcomes are verified: training frames, encoder and advice are shown in
italics, as claimed, unless the verification checked them against the agent's
own training record (:func:`.board.check_claims`); a learning curve is always a
claim.

Ranking: entries verified for every training seed first, then the rest in a
group of their own, clearly labelled (a forged file that adds up must not
outrank a reproduced one); within a group, MT success IQM (the split's own
success IQM in a per-split table), then CSR-area IQM (faster successes first),
then agent name.
"""

from __future__ import annotations

import hashlib
import html
import json
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from langgoal_envs.evaluation import metrics, submission
from langgoal_envs.leaderboard import breakdown, curves, display, paper, plots, records
from langgoal_envs.leaderboard.lock import board_lock
from langgoal_envs.evaluation.names import slug  # noqa: F401  (entries and env sections are named by it)
from langgoal_envs.leaderboard.picture_cache import PictureCache
from langgoal_envs import family
from langgoal_envs.env_registry import FAMILIES as FAMILY_FACTS
from langgoal_envs.evaluation.protocol import FAMILIES, PROTOCOL, Protocol, env_facts
from langgoal_envs.leaderboard.suite_agents import SuiteAgent, suite_agents
from langgoal_envs.language.base import SPLIT_NAMES

SPLIT_TITLES = {
    "train": "train (multitask, MT)",
    "test": "test (zero-shot, ZSL)",
    "train-syn": "train-syn (MT + synonyms)",
    "test-syn": "test-syn (ZSL + synonyms)",
}
#: Short column headings of the splits in the summary tables.
SPLIT_HEADS = {"train": "MT", "test": "ZSL", "train-syn": "MT + syn", "test-syn": "ZSL + syn"}
CSP = "default-src 'none'; img-src 'self'; style-src 'self'; base-uri 'none'; form-action 'none'"
#: Fewest episodes per instruction and training seed for a per-instruction heat map (fewer: noise, so none is drawn).
MIN_HEATMAP_EPISODES = 5

#: Every column of the page's tables: (heading, definition). The definitions block and the headings' tooltips read it.
COLUMNS: dict[str, tuple[str, str]] = {
    "rank": ("#", "Rank within the entry's group (verified entries, then the others, in brackets)."),
    "agent": ("Agent", "The submitted agent name, linked to the entry's URL if it gives one (inside an env's section "
                       "without that env; the full name and the authors are its tooltip), and 'privileged' for an "
                       "agent that takes the env (bind) or reads more than the observation. The line before it is "
                       "the entry's colour and line style in the env's pictures."),
    "mark": ("Verified", "\u2713 here: every training seed's outcomes reproduced by the run that built this page "
                         "(langgoal leaderboard reproduce); \u2713 signed: by langgoal leaderboard verify, in a record "
                         "signed with the board's key and checked by this build; \u2713 k/n: k of n seeds; \u2014: not "
                         "verified (no record, or one that is unsigned, signed with another key or altered). Only "
                         "outcomes are verified: frames, encoder and advice in italics are as the submission claims "
                         "them, the others were checked against the agent's own training record; learning curves are "
                         "always claims."),
    "train": ("MT", "Multitask success on the train split (training instructions, new layouts): the IQM over training "
                    "seeds of each seed's success rate, with its 95% interval below it (two or more seeds: "
                    "stratified-bootstrap interval of the IQM, rliable; one seed: Wilson interval over its episodes)."),
    "test": ("ZSL", "Zero-shot success on the test split (held-out instructions; KGW-Single-v0 holds none out, its "
                    "test split is held-out layouts of the same instructions): IQM and 95% interval as for MT."),
    "train-syn": ("MT + syn", "Success on train-syn: training instructions with a word replaced by a synonym."),
    "test-syn": ("ZSL + syn", "Success on test-syn: held-out instructions with a word replaced by a synonym."),
    "gap": ("ZSL gap", "MT success IQM minus ZSL success IQM: how much success is lost on held-out instructions "
                       "(negative: ZSL scored higher)."),
    "reach": ("Frames to {level}", "Sample efficiency (BabyAI): training frames until the submitted learning curve "
                                     "(MT success during training) first reaches success {level}, pre-training "
                                     "included; mean over training seeds. 'not reached' when a seed never did (the "
                                     "ones that did are named below it); 'no curve' when the entry has none. Always "
                                     "in italics: a learning curve is a claim no checkpoint can confirm."),
    "frames": ("Frames", "Training frames (env frames used for training, pre-training included), rounded: "
                         "900k = about 900,000; a range (500k\u2013650k) where the training seeds trained for different "
                         "counts (each seed's count read where its learning curve ends; the submission's one number "
                         "is the fewest); the exact counts are the tooltip. In italics: as the submission claims "
                         "it, not checked against the agent's own training record."),
    "encoder": ("Encoder", "The goal (instruction) encoder: gru, onehot, pretrained (a frozen sentence encoder), none. "
                           "In italics: as the submission claims it, not checked."),
    "advice": ("Advice", "Advice budget: the share of training frames during which the teacher gave hindsight "
                         "advice (100% = throughout training, 1% = the first 1% of frames); none = no advice "
                         "(e.g. DQN, and agents that are not trained). In italics: as the submission claims it, not "
                         "checked (the shipped ACTRCE-DQN checkpoints do not record their budget)."),
    "csr": ("CSR area", "Area under the cumulative success rate curve (appendix F): the mean of CSR(x) for x = 1..T, "
                        "the success rate discounted by how long successes took (IQM over training seeds)."),
    "length": ("Mean length", "Mean episode length over every episode (steps)."),
    "seeds": ("Seeds", "Training seeds (independent training runs) the entry reports."),
    "date": ("Date", "Submission date."),
    "covers": ("Envs", "How many of the suite's envs the agent has an entry on."),
    "mean": ("Mean {split}", "Mean of the agent's {split} success IQM over the envs it covers (a missing env counts "
                             "neither as 0 nor at all)."),
}

STYLE = """\
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 1.5rem auto; max-width: 76rem; padding: 0 1rem; color: #1d1d1f; line-height: 1.35; }
h1 { margin-bottom: .2rem; }
h2 { margin-top: 2.2rem; border-bottom: 1px solid #ddd; padding-bottom: .3rem; }
p, dd, li { overflow-wrap: anywhere; }
p.protocol { max-width: 62rem; line-height: 1.45; font-size: .92rem; }
nav { display: flex; flex-wrap: wrap; gap: .2rem 1rem; }
.scroll { overflow-x: auto; max-width: 100%; }
table.board { border-collapse: collapse; margin: .6rem 0 .4rem; width: 100%; font-size: .9rem; }
table.board caption { text-align: left; font-weight: 600; padding: .3rem 0; }
table.board th, table.board td { border-bottom: 1px solid #e5e5e5; padding: .3rem .45rem; text-align: right; vertical-align: top; }
table.board th { font-size: .82rem; }
table.board th.agent, table.board td.agent { text-align: left; min-width: 12rem; }
table.board thead th.env { text-align: center; border-bottom: 1px solid #bbb; }
table.board td.agent { position: sticky; left: 0; background: #fff; z-index: 1; }
table.board tbody tr:nth-child(odd) td.agent { background: #fafafa; }
@media (max-width: 40rem) { body { padding: 0 .6rem; } table.board th.agent, table.board td.agent { min-width: 8.5rem; } }
table.board tbody tr:nth-child(odd) { background: #fafafa; }
table.board tr.group th { text-align: left; font-weight: 600; font-size: .85rem; padding-top: .6rem; background: #eef6f0; }
table.board tbody.group-unverified tr.group th { background: #fdf1e1; color: #7a4b00; }
table.board tbody.group-unverified td.rank::before { content: "("; }
table.board tbody.group-unverified td.rank::after { content: ")"; }
.ci, .seedsnote { display: block; color: #666; font-size: .74rem; }
.ci { white-space: nowrap; }
td.missing, td.none { color: #999; }
td.missing { font-style: italic; }
.authors { color: #666; font-size: .78rem; }
.badge { background: #fde7c8; border-radius: .3rem; font-size: .72rem; padding: 0 .3rem; margin-left: .3rem; }
svg.key { vertical-align: middle; margin-right: .35rem; }
td.interval, td.date, td.frames, td.split { white-space: nowrap; }
td.reach { min-width: 5.5rem; }
table.entries td { text-align: left; }
.verified { color: #1a7f37; font-weight: 600; white-space: nowrap; }
.verified .how { font-size: .74rem; font-weight: 400; }
td.claimed { font-style: italic; color: #555; }
.unverified { color: #999; }
p.legend, p.note { font-size: .8rem; color: #555; margin: .2rem 0 .8rem; }
.figures { display: grid; grid-template-columns: repeat(auto-fit, minmax(min(100%, 30rem), 1fr)); gap: .8rem 1.2rem; align-items: start; }
figure { margin: .6rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: .8rem; color: #444; }
figure.wide { grid-column: 1 / -1; }
figure.heatmap { min-width: 0; }  /* in a box of its own that scrolls (.scroll): shown at full size */
figure.heatmap img { max-width: none; }
table.board tbody.group-paper tr.group th { background: #eef0f6; color: #333; font-weight: 400; }
table.board tr.paper td, table.board tr.paper td.agent { color: #444; background: #f7f8fb; }
.badge.paper { background: #dfe3ee; }
.quote { font-size: .78rem; font-style: italic; color: #555; max-width: 26rem; }
.point { display: block; white-space: nowrap; }
.reported { color: #555; font-size: .8rem; }
details { margin: .6rem 0; }
details > summary { cursor: pointer; color: #0b5cad; font-size: .9rem; }
td.packages { min-width: 8rem; font-size: .78rem; }
td.packages summary { font-size: .8rem; }
dl.columns { display: grid; grid-template-columns: minmax(7rem, max-content) 1fr; gap: .3rem 1rem; font-size: .88rem; }
dl.columns dt { font-weight: 600; }
dl.columns dd { margin: 0; }
footer { margin-top: 3rem; color: #777; font-size: .85rem; }
"""


@dataclass
class Entry:
    """One submission on the board, with what verified it.

    ``verified_by`` is ``"here"`` (the run that built the page reproduced it), ``"signed"`` (a record
    whose signature checks under the board's key, :mod:`.records`), both joined by ``" and "``, or
    ``""``; ``claims`` the state of each claim outcomes cannot show (:data:`.records.CLAIMS`);
    ``reason`` why a record present does not count.
    """

    name: str
    data: dict[str, Any]
    sha256: str
    verified_seeds: tuple[int, ...]
    verified_by: str = ""
    claims: Mapping[str, str] = field(default_factory=lambda: dict.fromkeys(records.CLAIMS, "claimed"))
    reason: str = ""

    @property
    def verified(self) -> bool:
        """Whether ``verify`` reproduced every training seed's outcomes (only then it ranks with the verified)."""
        return set(self.data["metadata"]["training_seeds"]) <= set(self.verified_seeds)

    def checked(self, claim: str) -> bool:
        """Whether the page may show ``claim`` as checked: the entry is verified and the claim was checked."""
        return self.verified and self.claims.get(claim) == "checked"


def load_entries(root: Path, protocol: Protocol = PROTOCOL, *, key: records.Key | None | str = "environment",
                 verified_here: Mapping[str, Any] | None = None) -> list[Entry]:
    """Every submission under ``root/submissions`` (validated) with its verified training seeds.

    A record counts when its signature checks under ``key`` (:func:`.records.status`; by default
    the environment's key, :func:`.records.load_key`; None: no key, so no record counts);
    ``verified_here`` maps entries the calling run verified itself to their
    :class:`.board.Verification` (``seeds``, ``claims``). A damaged record stops the
    build with its name and what to do (:class:`.records.RecordError`).
    """
    root = Path(root)
    if isinstance(key, str):
        if key != "environment":
            raise ValueError(f"key={key!r}; give a records.Key, None, or 'environment'")
        key = records.load_key(root)
    entries = []
    for path in sorted((root / "submissions").glob("*.json")):
        raw = submission.read_file(path)
        try:
            data = submission.loads(raw)
            submission.validate(data, protocol)
        except submission.SubmissionError as err:
            raise submission.SubmissionError(f"{path.name}: {err.field}", str(err).split(": ", 1)[-1]) from None
        digest = hashlib.sha256(raw).hexdigest()
        entries.append(_verification(Entry(path.stem, data, digest, ()), root / "verified" / path.name, key,
                                     (verified_here or {}).get(path.stem)))
    return entries


def _verification(entry: Entry, record_path: Path, key: records.Key | None, here: Any) -> Entry:
    """``entry`` with the seeds, claims and label its signed record and this run's verification give it."""
    signed: tuple[int, ...] = ()
    claims = dict.fromkeys(records.CLAIMS, "claimed")
    reason = ""
    if record_path.exists():
        rec = records.read(record_path)
        state = records.status(rec, key, entry.sha256)
        if state == "signed":
            signed, claims = tuple(rec["training_seeds"]), dict(rec["claims"])
        else:
            reason = records.REASONS[state]
    mine = tuple(here.seeds) if here is not None else ()
    if here is not None:
        claims, reason = dict(here.claims), ""  # this run's own check is the freshest
    by = " and ".join(label for label, seeds in (("here", mine), ("signed", signed)) if seeds)
    return Entry(entry.name, entry.data, entry.sha256, tuple(sorted(set(mine) | set(signed))), by, claims, reason)


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


_safe_url = display.safe_url
_label = plots.label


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
    "verified": "Verified: every training seed's outcomes reproduced, by the run that built this page (here) or in a "
                "verification record signed with the board's key (signed)",
    "unverified": "Not verified: outcomes (of some or all training seeds) neither reproduced by the run that built this "
                  "page nor in a record whose signature it could check, so unchecked; ranked apart, below every verified entry",
}


def _grouped_body(ranked: Sequence[Any], columns: int, row: Callable[[int, Any], str]) -> str:
    """Table bodies, one per non-empty group (verified, then not), ranks counted within each group.

    ``ranked`` holds entries or suite agents (anything with ``verified``). An unverified entry
    never outranks a verified one: its numbers may be anything the validator cannot refute
    (an all-success file with recomputed aggregates passes it).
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


def _th(key: str, css: str = "", **fmt: Any) -> str:
    """A column heading with its definition (:data:`COLUMNS`) as the tooltip."""
    head, definition = COLUMNS[key]
    cls = f' class="{css}"' if css else ""
    return f'<th{cls} scope="col" title="{_e(definition.format(**fmt))}">{_e(head.format(**fmt))}</th>'


def _interval(block: dict[str, Any]) -> tuple[float, float, str]:
    """A split's 95% interval and what it is: the IQM's bootstrap interval (2+ seeds) or one seed's Wilson interval."""
    agg = block["aggregate"]
    if agg["runs"] >= 2:
        lo, hi = agg["success_iqm_ci"]
        return lo, hi, f"95% stratified-bootstrap interval of the IQM over {agg['runs']} training seeds (rliable)"
    lo, hi = block["runs"][0]["summary"]["success_ci"]
    return lo, hi, "95% Wilson interval over the episodes (one training seed)"


#: What each way of being verified means, as the mark's tooltip says it.
VERIFIED_BY = {
    "here": "outcomes reproduced by the run that built this page (langgoal leaderboard reproduce)",
    "signed": "a verification record signed with the board's key says langgoal leaderboard verify reproduced the outcomes",
    "here and signed": "outcomes reproduced by the run that built this page, and by a verification in a signed record",
}


def _mark(entry: Entry) -> str:
    """✓ here / ✓ signed (every seed), ✓ k/n seeds, or — with why its record does not count."""
    seeds = entry.data["metadata"]["training_seeds"]
    by = entry.verified_by
    if entry.verified:
        return (f'<span class="verified" data-verified="{_e(by)}" title="{_e(VERIFIED_BY[by])}">&#10003; '
                f'<span class="how">{_e(by)}</span></span>')
    if entry.verified_seeds:
        return (f'<span class="verified" data-verified="{_e(by)}" title="{_e(VERIFIED_BY[by])}">&#10003; '
                f'{len(set(seeds) & set(entry.verified_seeds))}/{len(seeds)} seeds</span>')
    why = f"not verified: {entry.reason}" if entry.reason else "not verified: no verification record"
    return f'<span class="unverified" title="{_e(why)}">&mdash;</span>'


def _claimed(entry: Entry, claim: str, title: str) -> tuple[str, str]:
    """The CSS class and tooltip of a cell showing ``claim``: as checked, or marked as the submitter's claim."""
    if entry.checked(claim):
        return "", f"{title} (checked against the agent's own training record)"
    return " claimed", f"{title} (as the submission claims it; not checked)"


def _key(style: plots.Style | None) -> str:
    """The row's line in the pictures, drawn inline (SVG attributes: the CSP allows no inline style)."""
    if style is None:
        return ""
    dash = f' stroke-dasharray="{style.dasharray}"' if style.dasharray else ""
    return (f'<svg class="key" width="26" height="10" aria-hidden="true"><line x1="1" y1="5" x2="25" y2="5" '
            f'stroke="{style.colour}" stroke-width="3"{dash}/></svg>')


def _agent_cell(meta: dict[str, Any], shown: str, style: plots.Style | None = None, authors: bool = True) -> str:
    """Name (linked when the entry has an http(s) URL; the full name as tooltip), privileged badge, authors."""
    url = _safe_url(meta.get("url"))
    tip = (meta["agent"] if shown != meta["agent"] else "") + ("" if authors else f" \u2014 by {', '.join(meta['authors'])}")
    title = f' title="{_e(tip.strip())}"' if tip.strip() else ""
    name = (f'<a href="{_e(url)}" rel="nofollow noopener noreferrer"{title}>{_e(shown)}</a>' if url
            else f"<span{title}>{_e(shown)}</span>")
    out = _key(style) + name
    if meta["privileged"]:
        out += '<span class="badge" title="takes the env (bind) or reads more than the observation, as an oracle does">privileged</span>'
    if authors:
        out += f'<div class="authors">{_e(", ".join(meta["authors"]))}</div>'
    return out


def _shown(entry: Entry, env_id: str) -> str:
    """The entry's name inside ``env_id``'s section: without that env (or its family)."""
    return display.section_name(entry.data["metadata"]["agent"], env_id)


def _frames_cell(entry: Entry, env_id: str) -> str:
    """Training frames: one count, or the range of the seeds' counts where their learning curves differ (:mod:`.curves`)."""
    n = entry.data["metadata"]["training_frames"]
    per_seed = curves.seed_frames(entry.data, env_id)
    title = f"{n:,} training frames"
    if len({n, *per_seed.values()}) > 1:  # the claim is shown too: a curve that runs past it is not hidden
        title = (f"training frames by seed: {'; '.join(f'seed {s}: {f:,}' for s, f in sorted(per_seed.items()))} "
                 f"(training_frames, {n:,}, is the fewest; a seed's own count is where its learning curve ends)")
    css, title = _claimed(entry, "training_frames", title)
    return (f'<td class="frames{css}" data-value="{n}" title="{_e(title)}">'
            f"{_e(display.frames_span([n, *per_seed.values()]))}</td>")


def _advice_cell(entry: Entry) -> str:
    budget = entry.data["metadata"]["advice_budget"]
    text = display.advice(budget)
    css, title = _claimed(entry, "advice_budget", "no teacher advice" if budget is None
                          else f"teacher advice in the first {text} of training frames")
    return f'<td class="advice{css}" data-value="{_e(budget)}" title="{_e(title)}">{_e(text)}</td>'


def _encoder_cell(entry: Entry) -> str:
    encoder = entry.data["metadata"]["encoder"]
    css, title = _claimed(entry, "encoder", f"goal encoder {encoder}")
    return f'<td class="encoder{css}" title="{_e(title)}">{_e(encoder)}</td>'


def _row(rank: int, entry: Entry, env_id: str, split: str) -> str:
    meta = entry.data["metadata"]
    block = entry.data["results"][env_id]["splits"][split]
    agg = block["aggregate"]
    lo, hi, ci_title = _interval(block)
    return (
        f'<tr data-agent="{_e(meta["agent"])}" data-entry="{_e(entry.name)}">'
        f'<td class="rank">{rank}</td><td class="agent">{_agent_cell(meta, _shown(entry, env_id))}</td><td class="mark">{_mark(entry)}</td>'
        f'<td class="success" data-value="{agg["success_iqm"]!r}">{_fmt(agg["success_iqm"])}</td>'
        f'<td class="interval" data-low="{lo!r}" data-high="{hi!r}" title="{_e(ci_title)}">[{_fmt(lo)}, {_fmt(hi)}]</td>'
        f'<td class="csr" data-value="{agg["csr_area_iqm"]!r}">{_fmt(agg["csr_area_iqm"])}</td>'
        f'<td class="length" data-value="{agg["mean_length"]!r}">{_fmt(agg["mean_length"], 2)}</td>'
        f'<td class="seeds">{len(meta["training_seeds"])}</td>{_frames_cell(entry, env_id)}'
        f'{_advice_cell(entry)}{_encoder_cell(entry)}<td class="date">{_e(meta["date"])}</td></tr>'
    )


def _table(entries: Sequence[Entry], env_id: str, split: str) -> str:
    """One split's detail table (collapsed under the summary)."""
    body = _grouped_body(_ranked(entries, env_id, split), 12, lambda rank, e: _row(rank, e, env_id, split))
    heads = "".join(_th(k, "agent" if k == "agent" else "") for k in ("rank", "agent", "mark"))
    return (
        f'<div class="scroll"><table class="board" id="board-{slug(env_id)}-{split}" data-env="{_e(env_id)}" data-split="{split}">'
        f"<caption>{_e(SPLIT_TITLES[split])}</caption>"
        f'<thead><tr>{heads}<th scope="col" title="{_e(COLUMNS[split][1])}">Success (IQM)</th>'
        f'<th scope="col">95% interval</th>{_th("csr")}{_th("length")}{_th("seeds")}{_th("frames")}'
        f"{_th('advice')}{_th('encoder')}{_th('date')}</tr></thead>{body}</table></div>"
    )


def _reach_cell(entry: Entry, env_id: str, level: float) -> str:
    """Frames to reach ``level`` on the entry's learning curves, pre-training included (:mod:`.curves`)."""
    drawn = curves.shifted(entry.data, env_id)
    if drawn is None:
        return f'<td class="reach none" data-level="{level:g}" title="the entry submitted no learning curve">no curve</td>'
    by_seed = curves.reach_by_seed(drawn, level)
    css, title = _claimed(entry, "learning_curves", "; ".join(f"seed {s}: {'not reached' if f is None else f'{f:,}'}"
                                                             for s, f in sorted(by_seed.items())))
    reached = [f for f in by_seed.values() if f is not None]
    if len(reached) == len(by_seed):
        mean = round(sum(reached) / len(reached))
        return (f'<td class="reach{css}" data-level="{level:g}" data-value="{mean}" title="{_e(title)}">'
                f"{display.frames(mean)}</td>")
    note = (f'<span class="seedsnote">{len(reached)} of {len(by_seed)} seeds did: '
            f'{", ".join(display.frames(f) for f in sorted(reached))}</span>' if reached else "")
    return f'<td class="reach none{css}" data-level="{level:g}" title="{_e(title)}">not reached{note}</td>'


def _split_cell(block: dict[str, Any], split: str) -> str:
    """A split's success IQM with its 95% interval under it."""
    lo, hi, title = _interval(block)
    value = block["aggregate"]["success_iqm"]
    return (f'<td class="split" data-split="{split}" data-value="{value!r}" data-low="{lo!r}" data-high="{hi!r}" '
            f'title="{_e(title)}">{_fmt(value)}<span class="ci">{_fmt(lo, 2)}&ndash;{_fmt(hi, 2)}</span></td>')


def _gap_cell(splits: dict[str, Any]) -> str:
    gap = splits["train"]["aggregate"]["success_iqm"] - splits["test"]["aggregate"]["success_iqm"]
    return f'<td class="gap" data-value="{gap!r}">{gap:+.3f}</td>'


def _summary_row(rank: int, entry: Entry, env_id: str, style: plots.Style) -> str:
    meta = entry.data["metadata"]
    splits = entry.data["results"][env_id]["splits"]
    return (
        f'<tr data-agent="{_e(meta["agent"])}" data-entry="{_e(entry.name)}"><td class="rank">{rank}</td>'
        f'<td class="agent">{_agent_cell(meta, _shown(entry, env_id), style, authors=False)}</td><td class="mark">{_mark(entry)}</td>'
        + "".join(_split_cell(splits[split], split) for split in SPLIT_NAMES)
        + _gap_cell(splits)
        + "".join(_reach_cell(entry, env_id, level) for level in curves.LEVELS)
        + f'{_frames_cell(entry, env_id)}{_encoder_cell(entry)}{_advice_cell(entry)}</tr>'
    )


def _summary_table(ranked: Sequence[Entry], env_id: str, style: dict[str, plots.Style]) -> str:
    """The env's summary: one row per entry, every split side by side (ranked by MT success)."""
    heads = (_th("rank") + _th("agent", "agent") + _th("mark") + "".join(_th(s) for s in SPLIT_NAMES) + _th("gap")
             + "".join(_th("reach", level=f"{lv:g}") for lv in curves.LEVELS) + _th("frames") + _th("encoder") + _th("advice"))
    columns = 3 + len(SPLIT_NAMES) + 1 + len(curves.LEVELS) + 3
    body = _grouped_body(ranked, columns, lambda rank, e: _summary_row(rank, e, env_id, style[e.name]))
    return (f'<div class="scroll"><table class="board summary" id="summary-{slug(env_id)}" data-env="{_e(env_id)}">'
            f"<thead><tr>{heads}</tr></thead>{body}</table></div>")


def learned(entry: Entry) -> bool:
    """Whether the page counts ``entry`` as a learned agent: trained (``training_frames`` > 0) and not privileged.

    Both as submitted: an agent that is not trained (random, a hand-written planner such as the
    oracle) submits 0 frames, and a privileged one reads more than the observation.
    """
    meta = entry.data["metadata"]
    return meta["training_frames"] > 0 and not meta["privileged"]


#: The MT and ZSL splits, the ones the paper reports.
PAPER_SPLITS = ("train", "test")


def _learned_legend() -> str:
    """Under each env's table of learned agents: what is in it, and that the paper's rows were not run here."""
    source = paper.load()
    return ("Learned agents: the entries trained for more than 0 frames and not privileged, as submitted (so neither "
            "random play nor a hand-written planner such as the oracle), ranked as in the summary. Below them, the "
            "numbers the ACTRCE paper reports for this env, <strong>reported in the paper, not run here</strong>: its "
            "tables give the mean &plusmn; standard deviation over 2 seeds of a success rate over 100 episodes, its "
            "text a training success read off its learning curves; ours are IQMs over training seeds on this board's "
            f'episodes. The paper: <a href="{_e(source.url)}" rel="nofollow noopener noreferrer">arXiv:{_e(source.arxiv)}</a>.')


def _decimals(x: float) -> int:
    """Digits after the point in the shortest form of ``x`` (0.065 -> 3, 0.4 -> 1)."""
    text = repr(float(x))
    return len(text.split(".", 1)[1].rstrip("0")) if "." in text and "e" not in text else 0


def _paper_point(point: paper.Point) -> str:
    """A number as the paper writes it, the frames under it where it names them.

    Mean and deviation to the same digits (0.10 and 0.01, 0.4 and 0.2), and "about" where its words
    say "around".
    """
    digits = max(_decimals(point.mean), _decimals(point.sd) if point.sd is not None else 0, 1)
    value = ("\u2248\u202f" if point.approximate else "") + f"{point.mean:.{digits}f}" + (
        f" &plusmn; {point.sd:.{digits}f}" if point.sd is not None else "")
    at = f'<span class="ci">at {display.frames(point.frames)} frames</span>' if point.frames else ""
    return f'<span class="point">{value}{at}</span>'


def _paper_row(row: paper.Reported) -> str:
    """One agent the paper reports: its numbers and where in the paper they are, marked as not run here."""
    cells = []
    for split in PAPER_SPLITS:
        points = row.splits[split]
        if points:
            cells.append(f'<td class="split paper" data-split="{split}" data-value="{points[-1].mean!r}">'
                         + "".join(_paper_point(p) for p in points) + "</td>")
        else:
            cells.append(f'<td class="none" data-split="{split}" title="the paper gives no number for this">&mdash;</td>')
    frames = sorted({p.frames for pts in row.splits.values() for p in pts if p.frames})
    frames_text = ", ".join(display.frames(f) for f in frames) if frames else "not given"
    quote = f'<div class="quote">&ldquo;{_e(row.source["quote"])}&rdquo;</div>' if "quote" in row.source else ""
    return (f'<tr class="paper" data-paper-agent="{_e(row.agent)}"><td class="rank"></td>'
            f'<td class="agent"><span>{_e(row.agent)}</span><span class="badge paper">paper</span>'
            f'<div class="authors">{_e(row.cited())}</div>{quote}</td>'
            '<td class="mark"><span class="reported" title="reported in the paper, not run here">reported</span></td>'
            f'{"".join(cells)}<td class="none">&mdash;</td><td class="frames">{frames_text}</td>'
            f'<td class="encoder">{_e(row.encoder)}</td><td class="advice">{_e(display.advice(row.advice_budget))}</td></tr>')


def _learned_table(ranked: Sequence[Entry], env_id: str, style: dict[str, plots.Style]) -> str:
    """Learned agents only (:func:`learned`), ranked as in the summary, and below them what the paper reports here."""
    mine = [e for e in ranked if learned(e)]
    heads = (_th("rank") + _th("agent", "agent") + _th("mark") + "".join(_th(s) for s in PAPER_SPLITS) + _th("gap")
             + _th("frames") + _th("encoder") + _th("advice"))
    columns = 3 + len(PAPER_SPLITS) + 1 + 3

    def row(rank: int, entry: Entry) -> str:
        meta = entry.data["metadata"]
        splits = entry.data["results"][env_id]["splits"]
        return (f'<tr data-agent="{_e(meta["agent"])}" data-entry="{_e(entry.name)}"><td class="rank">{rank}</td>'
                f'<td class="agent">{_agent_cell(meta, _shown(entry, env_id), style[entry.name], authors=False)}</td>'
                f'<td class="mark">{_mark(entry)}</td>' + "".join(_split_cell(splits[s], s) for s in PAPER_SPLITS)
                + f"{_gap_cell(splits)}{_frames_cell(entry, env_id)}{_encoder_cell(entry)}{_advice_cell(entry)}</tr>")

    body = (_grouped_body(mine, columns, row) if mine else
            f'<tbody class="group-none"><tr><td colspan="{columns}" class="none">No learned agent has an entry on '
            f"{_e(env_id)} yet.</td></tr></tbody>")
    source = paper.load()
    report = source.envs.get(env_id)
    label = (f"Reported in the paper, not run here: {report.setting}. {source.statistic}" if report
             else "The paper reports no result for this env.")
    rows = "".join(_paper_row(r) for r in report.results) if report else ""
    body += (f'<tbody class="group-paper"><tr class="group"><th colspan="{columns}" scope="rowgroup">{_e(label)}</th></tr>'
             f"{rows}</tbody>")
    return (f'<div class="scroll"><table class="board learned" id="learned-{slug(env_id)}" data-env="{_e(env_id)}">'
            f"<caption>Learned agents (trained, not privileged) next to the ACTRCE paper</caption>"
            f"<thead><tr>{heads}</tr></thead>{body}</table></div>")


def _suite_table(entries: Sequence[Entry], fam: str, env_ids: Sequence[str], split: str) -> str:
    """IQM over (training seeds x envs) of entries that cover every env of the family, stratified by env."""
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
        meta = e.data["metadata"]
        return (f'<tr data-agent="{_e(meta["agent"])}" data-entry="{_e(e.name)}"><td class="rank">{rank}</td>'
                f'<td class="agent">{_agent_cell(meta, display.suite_name(meta["agent"], fam), authors=False)}</td>'
                f'<td class="success" data-value="{p!r}">{_fmt(p)}</td>'
                f'<td class="interval">{f"[{_fmt(lo)}, {_fmt(hi)}]" if n >= 2 else "&mdash; (one seed)"}</td>'
                f'<td class="seeds">{n}</td></tr>')

    body = _grouped_body([r[1] for r in rows], 5, row)
    return (
        f'<div class="scroll"><table class="board suite" id="suite-{fam}-{split}" data-split="{split}"><caption>{_e(SPLIT_TITLES[split])}</caption>'
        '<thead><tr><th>#</th><th class="agent">Agent</th><th>Success (IQM over seeds &times; envs)</th>'
        f"<th>95% stratified-bootstrap interval</th><th>Seeds</th></tr></thead>{body}</table></div>"
    )


def _suite_summary(entries: Sequence[Entry], fam: str, env_ids: Sequence[str]) -> str:
    """The suite view (:mod:`.suite_agents`): agents across the suite's envs, MT and ZSL on each, means over covered envs."""
    agents = suite_agents(entries, env_ids, fam)
    shown_splits = ("train", "test")

    def row(rank: int, a: SuiteAgent) -> str:
        cells = []
        for env_id in env_ids:
            for split in shown_splits:
                value = a.success(env_id, split)
                if value is None:
                    cells.append(f'<td class="missing" data-env="{_e(env_id)}" data-split="{split}" '
                                 f'title="no entry of this agent on {_e(env_id)}">missing</td>')
                else:
                    cells.append(f'<td class="split" data-env="{_e(env_id)}" data-split="{split}" data-value="{value!r}" '
                                 f'title="{_e(a.entries[env_id].data["metadata"]["agent"])}">{_fmt(value)}</td>')
        names = "; ".join({e.name: e.data["metadata"]["agent"] for e in a.entries.values()}.values())
        first = next(iter(a.entries.values()))
        marks = all(e.verified for e in a.entries.values())
        mark = ('<span class="verified" title="every entry of this agent verified">&#10003;</span>' if marks
                else '<span class="unverified">&mdash;</span>')
        means = "".join(f'<td class="mean" data-split="{s}" data-value="{a.mean(s)!r}">{_fmt(a.mean(s))}</td>' for s in shown_splits)
        return (f'<tr data-agent="{_e(a.name)}" data-entries="{_e(names)}"><td class="rank">{rank}</td>'
                f'<td class="agent">{_agent_cell(dict(first.data["metadata"], agent=names), a.name, authors=False)}</td>'
                f'<td class="mark">{mark}</td><td class="covers" data-value="{len(a.entries)}" '
                f'title="{_e(", ".join(a.entries))}">{len(a.entries)} of {len(env_ids)}</td>{"".join(cells)}{means}</tr>')

    env_heads = "".join(f'<th class="env" colspan="2" scope="colgroup">{_e(e.split("/")[-1])}</th>' for e in env_ids)
    split_heads = "".join(_th(s) for _ in env_ids for s in shown_splits)
    mean_heads = "".join(_th("mean", split=SPLIT_HEADS[s]) for s in shown_splits)
    columns = 4 + 2 * len(env_ids) + len(shown_splits)
    body = _grouped_body(agents, columns, row)
    return (
        f'<div class="scroll"><table class="board suite-summary" id="suite-{fam}-summary">'
        f'<thead><tr><th colspan="4"></th>{env_heads}<th colspan="{len(shown_splits)}" class="env" scope="colgroup">covered envs</th></tr>'
        f'<tr>{_th("rank")}{_th("agent", "agent")}{_th("mark")}{_th("covers")}{split_heads}{mean_heads}</tr></thead>'
        f"{body}</table></div>"
    )


def _entries_table(entries: Sequence[Entry]) -> str:
    rows = []
    for entry in sorted(entries, key=lambda e: e.data["metadata"]["agent"].lower()):
        meta = entry.data["metadata"]
        url = _safe_url(meta.get("url"))
        link = f'<a href="{_e(url)}" rel="nofollow noopener noreferrer">{_e(url)}</a>' if url else ""
        versions = ", ".join(f"{k} {v}" for k, v in meta["package_versions"].items())
        commit = f'<code title="{_e(meta["code_commit"])}">{_e(meta["code_commit"][:12])}</code>'
        commit_link = display.commit_url(meta.get("url"), meta["code_commit"])
        if commit_link:
            commit = f'<a href="{_e(commit_link)}" rel="nofollow noopener noreferrer">{commit}</a>'
        rows.append(
            f'<tr data-entry="{_e(entry.name)}"><td>{_e(meta["agent"])}</td><td>{_e(", ".join(meta["authors"]))}</td>'
            f'<td>{_e(meta.get("description", ""))}</td><td>{link}</td><td class="commit">{commit}</td>'
            f'<td class="packages"><details><summary>{len(meta["package_versions"])} packages</summary>{_e(versions)}</details></td></tr>'
        )
    return (
        '<section id="submissions"><h2>Submissions</h2><p class="note">As submitted: descriptions are the submitters\' '
        "own words (the Advice columns give each budget as a share of training frames). A commit links to its page "
        "when the entry's link is a repository on GitHub, GitLab, Codeberg or Bitbucket.</p>"
        '<div class="scroll"><table class="board entries"><thead><tr><th>Agent</th><th>Authors</th>'
        "<th>Description</th><th>Link</th><th>Commit</th><th>Packages</th></tr></thead><tbody>"
        + "".join(rows) + "</tbody></table></div></section>"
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
        "applicable.</p><div class=\"scroll\"><table class=\"board embeddings\"><thead><tr><th class=\"agent\">Agent</th><th>Env</th>"
        f"<th>Seed</th><th>Instructions &times; dim</th>{heads}<th>Synonyms R@1 / R@5</th><th>Zero-shot &rho;</th>"
        "</tr></thead><tbody>" + "".join(rows) + "</tbody></table></div></section>"
    )


def _columns_section() -> str:
    """Every column's definition, once per page."""
    items = []
    for key, (head, definition) in COLUMNS.items():
        if key == "reach":
            levels = [f"{lv:g}" for lv in curves.LEVELS]
            head = head.format(level=", ".join(levels))
            definition = definition.format(level=" (or ".join(levels) + ")" * (len(levels) - 1))
        elif key == "mean":
            head, definition = "Mean MT, mean ZSL", definition.format(split="MT (ZSL)")
        items.append(f"<dt>{_e(head)}</dt><dd>{_e(definition)}</dd>")
    return ('<section id="columns"><h2>Columns</h2><dl class="columns">' + "".join(items)
            + "<dt>Suite view</dt><dd>Entries trained per env are one agent when their names agree once the suite's "
            "env names are dropped (e.g. ACTRCE-DQN (gru, KGW-Single-v0) and ACTRCE-DQN (gru, KGW-Compose-v0)), and "
            "none of them claims an env another does; a verified agent's row holds only verified entries (an "
            "unverified entry of its name stands apart under its full name). An agent ranks by verification, then by the number of envs it covers, then by mean MT success over them."
            "</dd><dt>Learned agents</dt><dd>Each env's second table: only the entries trained for more than 0 "
            "frames and not privileged, as submitted (random play and the oracle, a planner with the env's rules, are "
            "not learned), then the ACTRCE paper's own numbers for the env, reported in the paper and not run here "
            "(where in the paper is under each name: a table or a section, with its words where it gives only "
            "words).</dd></dl></section>")


def _styles(ranked: Sequence[Entry]) -> dict[str, plots.Style]:
    """One picture style per entry of an env section, its own (:func:`.plots.styles`): served oldest entry first."""
    return plots.styles([e.name for e in sorted(ranked, key=lambda e: (e.data["metadata"]["date"], e.name))])


def _figure(name: str, caption: str, css: str = "") -> str:
    cls = f' class="{css}"' if css else ""
    return f'<figure{cls}><img src="assets/{_e(name)}" alt="{_e(caption)}"><figcaption>{_e(caption)}</figcaption></figure>'


def _learning_figures(ranked: Sequence[Entry], env_id: str, style: dict[str, plots.Style], assets: Path,
                      pictures: PictureCache) -> str:
    """Learning curves (pre-trained runs shifted, :mod:`.curves`) and sample efficiency, when any entry has curves."""
    with_curves = [e for e in ranked if e.data.get("learning_curves", {}).get(env_id)]
    if not with_curves:
        return ""
    series, offsets, notes, rows = [], {}, [], []
    for entry in with_curves:
        shown = _shown(entry, env_id)
        drawn = curves.shifted(entry.data, env_id)
        if drawn.problem:
            notes.append(f"{shown}: not shifted ({drawn.problem})")
        if drawn.pretraining:
            offsets[shown] = drawn.pretraining.frames
            notes.append(f"{shown}: shifted right by its {display.frames(drawn.pretraining.frames)} frames of "
                         f"{drawn.pretraining.algo} pre-training")
        series.append((style[entry.name], shown, [(s, np.array(x), np.array(y)) for s, x, y in drawn.runs]))
        rows.append((style[entry.name], shown, {lv: curves.reach_by_seed(drawn, lv) for lv in curves.LEVELS}))
    slugged = slug(env_id)
    pictures.draw(assets / f"learning-{slugged}.png", plots.learning_figure, env_id, series, curves.LEVELS, offsets)
    x_max = max(int(max(x.max() for _, x, _ in runs)) for _, _, runs in series)
    pictures.draw(assets / f"efficiency-{slugged}.png", plots.efficiency_figure, env_id, rows, max(x_max, 1))
    levels = " and ".join(f"{lv:g}" for lv in curves.LEVELS)
    learning = (f"{env_id}: MT success during training, as each submission reports it (one line per training seed); "
                f"dotted: success {levels}." + (" " + "; ".join(notes) + "." if notes else ""))
    efficiency = (f"{env_id}: sample efficiency, the training frames at which each seed's learning curve first reaches "
                  f"success {levels} (filled: reached; hollow, right: not reached within its training).")
    return _figure(f"learning-{slugged}.png", learning) + _figure(f"efficiency-{slugged}.png", efficiency)


def _heatmap(ranked: Sequence[Entry], env_id: str, protocol: Protocol, assets: Path, pictures: PictureCache) -> str:
    """Success per instruction (:mod:`.breakdown`) as a heat map, or a note saying why there is none."""
    canonical = breakdown.canonical_forms(env_id)
    facts = env_facts(env_id)
    columns = {base: list(dict.fromkeys(canonical(t) for t in facts.splits[base])) for base in ("train", "test")}
    per_seed = protocol.n_episodes(env_id) / max(len(columns["train"]), len(columns["test"]))
    if per_seed < MIN_HEATMAP_EPISODES:
        return (f'<p class="note">No per-instruction heat map for {_e(env_id)}: its splits hold up to '
                f"{max(len(c) for c in columns.values()):,} instructions for {protocol.n_episodes(env_id):,} episodes, "
                f"under {MIN_HEATMAP_EPISODES} episodes per instruction and training seed.</p>")
    values = {}
    for split in SPLIT_NAMES:
        cols = columns[breakdown.BASE_SPLIT[split]]
        grid = np.full((len(ranked), len(cols)), np.nan)
        for i, entry in enumerate(ranked):
            counts = breakdown.per_instruction(entry.data["results"][env_id]["splits"][split], canonical)
            for j, instruction in enumerate(cols):
                s, n = counts.get(instruction, (0, 0))
                if n:
                    grid[i, j] = s / n
        values[split] = grid
    name = f"instructions-{slug(env_id)}.png"
    pictures.draw(assets / name, plots.heatmap_figure, env_id, [_shown(e, env_id) for e in ranked], columns, values)
    return _figure(name, f"{env_id}: success per instruction and entry, in per cent (train and test: the instructions "
                         "as written; train-syn and test-syn: their synonym phrasings, grouped by the instruction they "
                         "rephrase; grey: no episodes).", "wide heatmap scroll")


def _csr_figure(ranked: Sequence[Entry], env_id: str, style: dict[str, plots.Style], assets: Path,
                pictures: PictureCache) -> str:
    steps = ranked[0].data["results"][env_id]["max_steps"]
    series = []
    for entry in ranked:
        res = entry.data["results"][env_id]
        by_split = {split: np.mean([metrics.csr_curve([r["success"] for r in run["episodes"]], [r["length"] for r in run["episodes"]], steps)
                                    for run in res["splits"][split]["runs"]], axis=0) for split in SPLIT_NAMES}
        series.append((style[entry.name], _shown(entry, env_id), by_split))
    name = f"csr-{slug(env_id)}.png"
    pictures.draw(assets / name, plots.csr_figure, env_id, series, steps)
    return _figure(name, f"{env_id}: cumulative success rate CSR(x), the fraction of episodes that succeeded within x "
                         "steps (appendix F), per split.")


def _env_section(entries: Sequence[Entry], env_id: str, protocol: Protocol, assets: Path, pictures: PictureCache) -> str:
    ranked = _ranked(entries, env_id, "train")
    style = _styles(ranked)
    steps = ranked[0].data["results"][env_id]["max_steps"]
    levels = " and ".join(f"{lv:g}" for lv in curves.LEVELS)
    legend = ("Success: IQM over training seeds, 95% interval below it. ZSL gap = MT &minus; ZSL. Frames to "
              f"{levels}: training frames until the learning curve first reaches that success, mean over seeds. "
              'Advice: share of training frames with teacher advice. <a href="#columns">Every column explained</a>.')
    figures = _learning_figures(ranked, env_id, style, assets, pictures) + _heatmap(ranked, env_id, protocol, assets, pictures)
    details = "".join(_table(entries, env_id, s) for s in SPLIT_NAMES) + _csr_figure(ranked, env_id, style, assets, pictures)
    return (
        f'<section id="{slug(env_id)}" class="env" data-env="{_e(env_id)}"><h2>{_e(env_id)}</h2>'
        f"<p>{protocol.n_episodes(env_id):,} episodes per split, step limit T = {steps}. Ranked by MT success "
        "(verified entries first).</p>"
        f'{_summary_table(ranked, env_id, style)}<p class="legend">{legend}</p>'
        f'{_learned_table(ranked, env_id, style)}<p class="legend">{_learned_legend()}</p>'
        f'<div class="figures">{figures}</div>'
        f'<details class="splits"><summary>Per-split tables (CSR area, mean length, seeds, date) and CSR curves</summary>'
        f"{details}</details></section>"
    )


def _suite_section(entries: Sequence[Entry], fam: str, fam_envs: Sequence[str]) -> str:
    title = FAMILY_FACTS[fam].display_name
    tables = "".join(_suite_table(entries, fam, fam_envs, s) for s in SPLIT_NAMES)
    return (
        f'<section id="suite-{fam}" class="suite"><h2>{title} suite</h2>'
        f"<p>Every agent on {_e(', '.join(e.split('/')[-1] for e in fam_envs))}: entries trained per env are gathered "
        "under the agent's name (without the env); MT and ZSL success IQM per env, <em>missing</em> where the agent "
        "has no entry, and the mean over the envs it covers. Ranked by verification, envs covered, mean MT. "
        '<a href="#columns">Columns explained</a>.</p>'
        f"{_suite_summary(entries, fam, fam_envs)}"
        "<details><summary>IQM over training seeds &times; envs per split, for entries that cover every env "
        f"(stratified-bootstrap intervals)</summary>{tables}</details></section>"
    )


def build(root: str | Path = "leaderboard", protocol: Protocol = PROTOCOL, *,
          verified_here: Mapping[str, Any] | None = None, pictures: PictureCache | None = None) -> Path:
    """Write the static site under ``root``; returns the path of ``index.html``.

    Records count when their signature checks under the key of ``LANGGOAL_BOARD_KEY`` /
    ``LANGGOAL_BOARD_KEY_FILE`` (:func:`.records.load_key`); ``verified_here`` names the entries
    the calling run verified itself (``reproduce``), shown as "verified here".
    The page is built whole in a temporary folder inside ``root`` and only then moved
    into place (file by file, each an atomic rename; the index last, stale pictures removed
    after it), so a build that fails, on a bad submission or a full disk, leaves the
    previous page as it was. Pictures go through ``pictures`` (default: the user's cache,
    :meth:`.picture_cache.PictureCache.default`): one drawn before from the same inputs is copied.
    """
    pictures = pictures if pictures is not None else PictureCache.default()
    root = Path(root)
    key = records.load_key(root)
    with board_lock(root):  # no submit stores a file halfway through the reading
        entries = load_entries(root, protocol, key=key, verified_here=verified_here)
        with tempfile.TemporaryDirectory(prefix=".build-", dir=root) as tmp:
            staged = Path(tmp)
            _render(entries, staged, protocol, key, pictures)
            _swap_in(staged, root)
    pictures.prune()
    return root / "index.html"


def _signing_note(key: records.Key | None) -> str:
    """Which key this build checked signatures with, or that it had none (so no signed record counted)."""
    if key is None:
        return "this build had no key, so no signed record counts"
    return f"checked with key {key.id}"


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


def _render(entries: Sequence[Entry], out: Path, protocol: Protocol, key: records.Key | None = None,
            pictures: PictureCache | None = None) -> None:
    """Write the whole page (index, assets, schema) into the empty folder ``out``, pictures through ``pictures``."""
    pictures = pictures if pictures is not None else PictureCache(None)
    assets = out / "assets"
    assets.mkdir()
    (assets / "style.css").write_text(STYLE, encoding="utf-8")
    pictures.draw(assets / "favicon.png", plots.favicon)
    (out / "submission.schema.json").write_text(json.dumps(submission.SCHEMA, indent=2) + "\n", encoding="utf-8")

    envs = _env_order(entries)
    sections = [_env_section(entries, env_id, protocol, assets, pictures) for env_id in envs]
    suites, nav = [], []
    for fam in FAMILIES:
        fam_envs = [e for e in envs if family(e) == fam]
        if len(fam_envs) >= 2:
            suites.append(_suite_section(entries, fam, fam_envs))
            nav.append(f'<a href="#suite-{fam}">{FAMILY_FACTS[fam].display_name} suite</a>')
    nav += [f'<a href="#{slug(e)}">{_e(e.split("/")[-1])}</a>' for e in envs]
    nav += ['<a href="#columns">Columns</a>', '<a href="#submissions">Submissions</a>']
    body = ("".join(suites + sections) + _embeddings_table(entries) + _columns_section() + _entries_table(entries)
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
        '<p class="protocol">Intervals: with two or more training seeds, the 95% stratified-bootstrap interval of the IQM; '
        "with one, the 95% Wilson interval over its episodes. &#10003; here = outcomes reproduced by the run that built "
        "this page; &#10003; signed = reproduced by <code>langgoal leaderboard verify</code>, in a record signed with the "
        f"board's key ({_signing_note(key)}); entries not verified for every training seed are ranked apart, below the verified "
        "ones (the validator checks that a file adds up, not that an agent produced it). Only outcomes are verified: "
        "frames, encoder and advice in <em>italics</em> are as submitted, unchecked. <em>privileged</em> = the "
        "agent takes the env (<code>bind</code>) or reads more than the observation (the reference oracle plans with "
        "the env's rules). Each env's table of learned agents sets the ACTRCE paper's reported numbers beside them "
        f"({_e(paper.load().citation())}): reported in the paper, not run here. {len(entries)} submission(s).</p>"
        f"<nav>{''.join(nav)}</nav></header>{body}"
        '<footer>Built by <code>langgoal leaderboard build</code> from <code>leaderboard/submissions/</code>; '
        "format: <code>submission.schema.json</code>.</footer></body></html>\n"
    )
    (out / "index.html").write_text(page, encoding="utf-8")
