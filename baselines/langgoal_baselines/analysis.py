"""``langgoal-analyze embeddings``: what a goal encoder learned (paper section 4.2.2 and its appendix).

The paper compares the goal embeddings of GRU, pre-trained and one-hot
encoders with correlation-distance matrices and t-SNE maps, and reports its
findings qualitatively (block structure for GRU and the pre-trained encoder,
almost none for one-hot). This module draws the same pictures and adds
numbers, each with a permutation-test p-value.

What is analysed
    The goal embedding of every instruction of the env's goal space
    (``env.unwrapped.language.goal_space``: 8 for KGW-Single, 38 for
    KGW-Compose with its compositions; for the Doom rooms the 70 single-target
    instructions, as in the paper), taken from an agent's
    ``goal_embedding(instructions) -> ndarray (n, d)``: the vector its encoder
    hands the gating/attention layer (the baselines' ``QAgent`` gives
    ``GoalEncoding.summary``: the GRU's last hidden state, both directions of
    KGW-Compose's BiLSTM, the one-hot row, or the pre-trained projection).

The numbers (``analyze`` returns them; the command writes them as JSON)
    * ``distance``: 1 - Pearson correlation between embeddings, divided by its
      largest entry (the paper's matrix); rows grouped by object type, then
      colour, then size.
    * ``attributes``: for each attribute (object type, colour, size; plus the
      connective for compositions), the mean distance between instructions
      that share it over the mean between those that do not (< 1: the encoder
      groups by it). Pairs where either instruction names no value are left
      out; a composition names the set of its parts' values and two
      instructions share the attribute when the sets meet. p-value: a
      one-sided Mantel permutation test (instructions relabelled at random).
    * ``synonyms``: each synonym instruction (``train-syn`` and ``test-syn``)
      ranks the canonical instructions by distance from it; recall@1 and @5
      of its own canonical form. p-value: the canonical labels permuted.
      Not applicable to one-hot encoders (they have no vector for a synonym).
    * ``zero_shot``: across held-out instructions (``test`` minus ``train``),
      the Spearman correlation between the distance to the nearest training
      instruction and the agent's success on it (a negative value: the
      farther from training, the worse). Success comes from a submission's
      per-episode results for the training seed, or from playing the
      protocol's ``test`` episodes. p-value: two-sided, successes permuted
      (exact, over every ordering, when there are no more orderings than
      draws; the share of orderings at least as extreme). Not applicable with fewer than 3 held-out
      instructions (KGW-Single holds none out).

Every sampled p-value is ``(1 + #{null statistic at least as extreme}) / (1 + draws)``,
seeded, so the JSON is reproducible.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Attributes scored, in the order rows are grouped by.
ATTRIBUTES = ("object", "colour", "size")
#: Marker colours of the colour words (anything else, or none, is grey).
COLOUR_RGB = {"red": "#d62728", "blue": "#1f77b4", "green": "#2ca02c", "yellow": "#e6b400"}
MARKERS = "osD^vP*X<>hp"
SIZE_POINTS = {"short": 30, "smallest": 20, "tall": 110, "largest": 150}


@dataclass(frozen=True)
class Config:
    """Analysis settings (the command's flags)."""

    permutations: int = 10_000  # draws of each permutation test
    seed: int = 0  # seeds the permutation tests and t-SNE
    perplexity: float | None = None  # t-SNE perplexity; None: min(30, (n - 1) / 3)


# ---------------------------------------------------------------- attributes


def instruction_attributes(language: Any, instruction: str) -> dict[str, frozenset[str]]:
    """The attribute values an instruction names: ``object``, ``colour``, ``size`` (and ``connective``).

    Empty sets for attributes it does not name. KGW singletons name an object
    (goal/lava) and perhaps a colour ("Avoid any lava" names none); Doom
    singletons are read from the grammar's phrase (superlatives count as
    size words); a composition names the union of its parts' values.
    """
    text = language.canonical(instruction)
    for connective in (" and ", " or "):
        if connective in text:
            values = [_singleton_attributes(p) for p in text.split(connective)]
            out = {a: frozenset().union(*(v[a] for v in values)) for a in ATTRIBUTES}
            out["connective"] = frozenset({connective.strip()})
            return out
    return _singleton_attributes(text)


def _singleton_attributes(text: str) -> dict[str, frozenset[str]]:
    """Attributes of one canonical single-target instruction (a composition's part need not be an instruction)."""
    if text.startswith("Go to"):
        from langgoal_envs.doom.language import PHRASES

        phrase = PHRASES[text]
        size = phrase.size or phrase.superlative
        return {"object": frozenset({phrase.kind or "object"}), "colour": frozenset({phrase.colour} - {None}),
                "size": frozenset({size} - {None}), "connective": frozenset()}
    from langgoal_envs.kgw.rules import COLOURS

    words = text.split()
    return {"object": frozenset({words[-1]}), "colour": frozenset(w for w in words if w in COLOURS),
            "size": frozenset(), "connective": frozenset()}


def analysed_instructions(env_id: str, language: Any) -> list[str]:
    """The instructions analysed: KGW's whole goal space; the Doom rooms' single-target instructions (the paper's 70).

    As the paper's analysis of the family does (:attr:`langgoal_envs.env_registry.Family.analyses_compositions`).
    """
    from langgoal_envs.env_registry import family_of

    if family_of(env_id).analyses_compositions:
        return list(language.goal_space)
    return [t for t in language.goal_space if " and " not in t]


def _label(values: frozenset[str]) -> str:
    return "+".join(sorted(values)) or "-"


def grouped_order(attributes: Sequence[Mapping[str, frozenset[str]]]) -> list[int]:
    """Row order grouped by object type, then colour, then size (stable within a group)."""
    return sorted(range(len(attributes)), key=lambda i: tuple(_label(attributes[i][a]) for a in (*ATTRIBUTES, "connective")))


# ---------------------------------------------------------------- numbers


def correlation_distance(embeddings: np.ndarray) -> np.ndarray:
    """``1 - Pearson correlation`` between rows (a constant row is at distance 1 from every other)."""
    x = np.asarray(embeddings, dtype=np.float64)
    if x.ndim != 2 or len(x) < 2:
        raise ValueError(f"embeddings must be (n >= 2, d), got shape {x.shape}")
    x = x - x.mean(axis=1, keepdims=True)
    norm = np.linalg.norm(x, axis=1, keepdims=True)
    x = np.divide(x, norm, out=np.zeros_like(x), where=norm > 0)
    d = 1.0 - x @ x.T
    np.fill_diagonal(d, 0.0)
    return np.clip(d, 0.0, 2.0)


def normalised(distance: np.ndarray) -> np.ndarray:
    """The paper's matrix: distances divided by the largest entry."""
    top = float(distance.max())
    return distance / top if top > 0 else distance


def _p_value(null: np.ndarray, observed: float, extreme: str) -> float:
    hits = np.sum(null <= observed + 1e-12) if extreme == "low" else np.sum(np.abs(null) >= abs(observed) - 1e-12)
    return float((1 + hits) / (1 + len(null)))


def attribute_structure(distance: np.ndarray, values: Sequence[frozenset[str]], rng: np.random.Generator,
                        permutations: int) -> dict[str, Any]:
    """Mean distance of pairs sharing an attribute over pairs not sharing it, with a Mantel p-value (one-sided, low).

    ``values[i]``: the attribute's values named by instruction ``i`` (empty: not named, its pairs left out).
    """
    n = len(values)
    named = np.array([bool(v) for v in values])
    share = np.array([[bool(values[i] & values[j]) for j in range(n)] for i in range(n)])
    upper = np.triu(np.ones((n, n), dtype=bool), 1) & named[:, None] & named[None, :]
    same, other = upper & share, upper & ~share
    if not same.any() or not other.any():
        return {"applicable": False, "reason": "no pair shares the attribute, or every pair does",
                "pairs_sharing": int(same.sum()), "pairs_not_sharing": int(other.sum())}

    def ratio(d: np.ndarray) -> float:
        return float(d[same].mean() / d[other].mean())

    observed = ratio(distance)
    null = np.empty(permutations)
    for k in range(permutations):
        perm = rng.permutation(n)
        null[k] = ratio(distance[np.ix_(perm, perm)])
    return {"applicable": True, "ratio": observed, "p_value": _p_value(null, observed, "low"),
            "pairs_sharing": int(same.sum()), "pairs_not_sharing": int(other.sum())}


def synonym_recall(canonical: np.ndarray, synonyms: np.ndarray, targets: Sequence[int], rng: np.random.Generator,
                   permutations: int, ks: Sequence[int] = (1, 5)) -> dict[str, Any]:
    """Recall@k of each synonym's canonical form among the canonical embeddings (by correlation distance).

    ``targets[i]``: the row of ``canonical`` that synonym ``i`` rewords. p-values: the canonical rows relabelled.
    """
    d = correlation_distance(np.concatenate([synonyms, canonical]))[: len(synonyms), len(synonyms):]
    order = np.argsort(d, axis=1, kind="stable")
    targets = np.asarray(targets)

    def recall(labels: np.ndarray) -> dict[int, float]:
        ranks = np.argmax(labels[order] == targets[:, None], axis=1) + 1
        return {k: float(np.mean(ranks <= k)) for k in ks}

    identity = np.arange(len(canonical))
    observed = recall(identity)
    ranks = np.argmax(order == targets[:, None], axis=1) + 1
    null = {k: np.empty(permutations) for k in ks}
    for j in range(permutations):
        r = recall(rng.permutation(identity))
        for k in ks:
            null[k][j] = r[k]
    out: dict[str, Any] = {"applicable": True, "synonyms": len(synonyms), "mean_rank": float(ranks.mean())}
    for k in ks:
        out[f"recall@{k}"] = observed[k]
        out[f"recall@{k}_p_value"] = float((1 + np.sum(null[k] >= observed[k] - 1e-12)) / (1 + permutations))
    return out


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (average ranks for ties); NaN when either side is constant."""
    from scipy.stats import rankdata

    rx, ry = rankdata(x), rankdata(y)
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def zero_shot_predictivity(nearest: Sequence[float], success: Sequence[float], rng: np.random.Generator,
                           permutations: int) -> dict[str, Any]:
    """Spearman correlation of (distance to the nearest training instruction, success), two-sided permutation p."""
    n = len(nearest)
    if n < 3:
        return {"applicable": False, "reason": f"{n} held-out instruction(s); at least 3 are needed", "held_out": n}
    rho = spearman(nearest, success)
    if math.isnan(rho):
        return {"applicable": False, "reason": "success (or distance) is the same for every held-out instruction",
                "held_out": n, "success": list(map(float, success))}
    success = np.asarray(success, dtype=float)
    if math.factorial(n) <= permutations:  # exact: every ordering once
        draws = [np.array(p) for p in itertools.permutations(range(n))]
    else:
        draws = [rng.permutation(n) for _ in range(permutations)]
    null = np.nan_to_num(np.array([spearman(nearest, success[p]) for p in draws]))
    exact = math.factorial(n) <= permutations
    # exact: the enumeration holds the observed order itself, so p is the plain share
    p = float(np.mean(np.abs(null) >= abs(rho) - 1e-12)) if exact else _p_value(null, rho, "both")
    return {"applicable": True, "held_out": n, "spearman": rho, "p_value": p, "exact": exact}


# ---------------------------------------------------------------- the analysis


def goal_embeddings(agent: Any, instructions: Sequence[str]) -> np.ndarray:
    """``agent.goal_embedding(instructions)`` as a float64 ``(n, d)`` array, or a clear error."""
    method = getattr(agent, "goal_embedding", None)
    if not callable(method):
        raise TypeError(f"{type(agent).__name__} has no goal_embedding(instructions) method; "
                        "an analysed agent must expose its goal encoder's vectors (see langgoal_baselines.analysis)")
    out = np.asarray(method(list(instructions)), dtype=np.float64)
    if out.shape[:1] != (len(instructions),) or out.ndim != 2:
        raise ValueError(f"goal_embedding returned shape {out.shape} for {len(instructions)} instructions; want (n, d)")
    return out


def per_instruction_success(rows: Sequence[Mapping[str, Any]], language: Any) -> dict[str, float]:
    """Success rate per canonical instruction of protocol episode rows."""
    hits: dict[str, list[bool]] = {}
    for row in rows:
        hits.setdefault(language.canonical(row["instruction"]), []).append(bool(row["success"]))
    return {k: float(np.mean(v)) for k, v in hits.items()}


def submission_rows(path: str | Path, env_id: str, split: str, training_seed: int) -> list[dict[str, Any]]:
    """The per-episode rows of a leaderboard submission for one env, split and training seed (validated first)."""
    from langgoal_envs.evaluation import submission

    data = submission.load(path)
    submission.validate(data)
    try:
        runs = data["results"][env_id]["splits"][split]["runs"]
    except KeyError:
        raise ValueError(f"{path}: no {split!r} results for {env_id}") from None
    for run in runs:
        if run["training_seed"] == training_seed:
            return run["episodes"]
    raise ValueError(f"{path}: no run of training seed {training_seed}; it has {[r['training_seed'] for r in runs]}")


def analyze(agent: Any, env_id: str, config: Config = Config(), success: Mapping[str, float] | None = None) -> dict[str, Any]:
    """Every number of the module docstring for ``agent`` on ``env_id``'s goal space (JSON-ready).

    ``success``: success rate per canonical held-out instruction (for ``zero_shot``); None leaves it out.
    """
    import gymnasium as gym

    env = gym.make(env_id)
    language = env.unwrapped.language
    env.close()
    rng = np.random.default_rng(config.seed)
    instructions = analysed_instructions(env_id, language)
    attrs = [instruction_attributes(language, t) for t in instructions]
    order = grouped_order(attrs)
    instructions, attrs = [instructions[i] for i in order], [attrs[i] for i in order]
    emb = goal_embeddings(agent, instructions)
    dist = correlation_distance(emb)

    result: dict[str, Any] = {
        "env_id": env_id, "config": asdict(config), "dim": int(emb.shape[1]), "instructions": instructions,
        "attributes_of": [{a: sorted(v) for a, v in at.items()} for at in attrs],
        "distance": normalised(dist).round(6).tolist(), "attributes": {},
    }
    for name in (*ATTRIBUTES, "connective"):
        values = [a[name] for a in attrs]
        if any(values):
            result["attributes"][name] = attribute_structure(dist, values, rng, config.permutations)

    index = {t: i for i, t in enumerate(instructions)}
    syn = [s for split in ("train-syn", "test-syn") for s in language.instructions(split)]
    syn = [s for s in dict.fromkeys(syn) if language.canonical(s) in index and s != language.canonical(s)]
    try:
        syn_emb = goal_embeddings(agent, syn) if syn else None
    except ValueError as err:  # the one-hot encoder refuses what it never trained on
        result["synonyms"] = {"applicable": False, "reason": f"{type(err).__name__}: {err}"}
    else:
        result["synonyms"] = (synonym_recall(emb, syn_emb, [index[language.canonical(s)] for s in syn], rng,
                                             config.permutations)
                              if syn_emb is not None else {"applicable": False, "reason": "no synonym instructions"})

    train = {language.canonical(t) for t in language.instructions("train")}
    held = [t for t in dict.fromkeys(language.canonical(t) for t in language.instructions("test")) if t not in train]
    if success is None:
        result["zero_shot"] = {"applicable": False, "reason": "no per-instruction results given", "held_out": len(held)}
    else:
        train_rows = [index[t] for t in train if t in index]
        held = [t for t in held if t in index and t in success]
        nearest = [float(dist[index[t], train_rows].min()) for t in held]
        result["zero_shot"] = zero_shot_predictivity(nearest, [success[t] for t in held], rng, config.permutations)
        result["zero_shot"]["per_instruction"] = [
            {"instruction": t, "nearest_train_distance": d, "success": success[t]} for t, d in zip(held, nearest)]
    result["_embeddings"] = emb  # for the pictures; dropped from the JSON
    return result


# ---------------------------------------------------------------- pictures


def plot_matrix(result: Mapping[str, Any], path: Path, title: str) -> None:
    """The normalised correlation-distance matrix as a heat map, rows grouped (PNG and SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = np.asarray(result["distance"])
    n = len(d)
    size = min(4 + 0.16 * n, 16)
    fig, ax = plt.subplots(figsize=(size + 1.5, size))
    im = ax.imshow(d, cmap="viridis", vmin=0, vmax=1)
    labels = [t.removeprefix("Go to the ") for t in result["instructions"]]
    ax.set_xticks(range(n), labels, rotation=90, fontsize=max(4, 9 - n // 12))
    ax.set_yticks(range(n), labels, fontsize=max(4, 9 - n // 12))
    ax.set_title(title)
    fig.colorbar(im, ax=ax, fraction=0.046, label="correlation distance / max")
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(path.with_suffix(f".{ext}"), dpi=100)
    plt.close(fig)


def plot_tsne(result: Mapping[str, Any], embeddings: np.ndarray, path: Path, title: str, config: Config) -> None:
    """t-SNE map (scikit-learn, correlation metric, seeded): shape = object, colour = colour, size = size word."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE

    n = len(embeddings)
    perplexity = config.perplexity if config.perplexity is not None else min(30.0, max(1.0, (n - 1) / 3))
    xy = TSNE(n_components=2, perplexity=perplexity, metric="correlation", init="random",
              random_state=config.seed).fit_transform(embeddings)
    attrs = result["attributes_of"]
    objects = sorted({"+".join(a["object"]) or "-" for a in attrs})
    fig, ax = plt.subplots(figsize=(8, 6.5))
    for (x, y), a, text in zip(xy, attrs, result["instructions"]):
        obj = "+".join(a["object"]) or "-"
        colour = COLOUR_RGB.get(a["colour"][0], "#888888") if len(a["colour"]) == 1 else "#888888"
        size = SIZE_POINTS.get(a["size"][0], 60) if len(a["size"]) == 1 else 60
        ax.scatter(x, y, s=size, c=colour, marker=MARKERS[objects.index(obj) % len(MARKERS)], edgecolors="black",
                   linewidths=0.5)
        if n <= 40:
            ax.annotate(text.removeprefix("Go to the "), (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
    for k, obj in enumerate(objects):
        ax.scatter([], [], marker=MARKERS[k % len(MARKERS)], c="white", edgecolors="black", label=obj)
    ax.legend(title="object", fontsize=7, loc="best")
    ax.set_title(f"{title}\nt-SNE (perplexity {perplexity:g}); colour = colour word, size = size word")
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(path.with_suffix(f".{ext}"), dpi=100)
    plt.close(fig)


def write_report(result: dict[str, Any], out: Path, config: Config, title: str) -> Path:
    """Write ``embeddings.json``, ``distance.png/svg`` and ``tsne.png/svg`` into ``out``; returns the JSON's path."""
    out.mkdir(parents=True, exist_ok=True)
    emb = result.pop("_embeddings")
    plot_matrix(result, out / "distance", title)
    plot_tsne(result, emb, out / "tsne", title, config)
    path = out / "embeddings.json"
    path.write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")
    return path


# ---------------------------------------------------------------- the submission block


def submission_block(result: Mapping[str, Any], training_seed: int) -> dict[str, Any]:
    """The numbers of one analysis as a submission's ``goal_embeddings`` item (null: not applicable)."""
    syn, zs = result["synonyms"], result["zero_shot"]
    return {
        "training_seed": int(training_seed), "dim": int(result["dim"]), "instructions": len(result["instructions"]),
        "attributes": {a: {"ratio": round(v["ratio"], 6), "p_value": round(v["p_value"], 6)}
                       for a, v in result["attributes"].items() if v.get("applicable")},
        "synonym_recall_at_1": round(syn["recall@1"], 6) if syn.get("applicable") else None,
        "synonym_recall_at_5": round(syn["recall@5"], 6) if syn.get("applicable") else None,
        "synonym_p_value": round(syn["recall@1_p_value"], 6) if syn.get("applicable") else None,
        "zero_shot_spearman": round(zs["spearman"], 6) if zs.get("applicable") else None,
        "zero_shot_p_value": round(zs["p_value"], 6) if zs.get("applicable") else None,
    }


def attach(path: str | Path, env_id: str, block: Mapping[str, Any]) -> None:
    """Add ``block`` to the submission file ``path`` (validated before and after; written atomically).

    For a file before ``langgoal leaderboard submit``: a stored entry is never
    rewritten. An analysis of the same env and training seed already in the
    file is refused, not replaced.
    """
    import os

    from langgoal_envs.evaluation import submission

    path = Path(path)
    data = submission.load(path)
    submission.validate(data)
    items = data.setdefault("goal_embeddings", {}).setdefault(env_id, [])
    if any(item["training_seed"] == block["training_seed"] for item in items):
        raise ValueError(f"{path} already holds a goal-embedding analysis of {env_id}, training seed "
                         f"{block['training_seed']}; it is not replaced")
    items.append(dict(block))
    items.sort(key=lambda item: item["training_seed"])
    submission.validate(data)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


# ---------------------------------------------------------------- command line


def load_analysed_agent(spec: str, env_id: str, training_seed: int) -> Any:
    """An agent from a ``.pt`` file or run folder (:func:`~langgoal_baselines.agent.load_agent`) or a protocol spec."""
    path = Path(spec)
    if path.suffix == ".pt" or path.is_dir():
        from langgoal_baselines.agent import load_agent

        return load_agent(path / "agent.pt" if path.is_dir() else path)
    import gymnasium as gym

    from langgoal_envs.agents import make_agent

    env = gym.make(env_id)
    try:
        return make_agent(spec, env, env_id=env_id, training_seed=training_seed)
    finally:
        env.close()


def main(argv: Sequence[str] | None = None) -> int:
    """``langgoal-analyze embeddings --agent SPEC --env ID --out DIR [...]``, ``... activity`` or ``... behaviour --agent SPEC --env ID``."""
    parser = argparse.ArgumentParser(prog="langgoal-analyze", description="What an agent's goal encoder learned; whether its net is alive; what it does.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("embeddings", help="correlation-distance matrix, t-SNE map and their numbers",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--agent", required=True, help="a .pt agent, a run folder, or a spec (actrce-dqn, module:factory)")
    p.add_argument("--env", required=True, help="a LangGoal env id, e.g. LangGoal/KGW-Single-v0")
    p.add_argument("--out", required=True, type=Path, help="folder for embeddings.json and the pictures")
    p.add_argument("--training-seed", type=int, default=0, help="which seed's agent and results (default 0)")
    p.add_argument("--submission", type=Path, help="per-episode results for zero_shot (default: play the test split)")
    p.add_argument("--no-zero-shot", action="store_true", help="skip zero_shot (no episodes played)")
    p.add_argument("--attach", type=Path, metavar="SUBMISSION",
                   help="add the numbers to this (not yet submitted) submission file's goal_embeddings block")
    p.add_argument("--permutations", type=int, default=Config.permutations, help="draws per permutation test")
    p.add_argument("--seed", type=int, default=Config.seed, help="seed of the permutation tests and t-SNE")
    p.add_argument("--perplexity", type=float, help="t-SNE perplexity (default min(30, (n-1)/3))")
    a = sub.add_parser("activity", help="dead units and whether the frames change the action scores",
                       description="Is the net alive: active units per layer and the action scores' spread "
                                   "across the env's first frames (langgoal_baselines.activity).")
    a.add_argument("--agent", required=True, help="a .pt agent or checkpoint, a run folder, or a spec (actrce-dqn, module:factory)")
    a.add_argument("--env", required=True, help="a LangGoal env id, e.g. LangGoal/Doom-Easy-v0")
    a.add_argument("--training-seed", type=int, default=0, help="which seed's agent (a spec; default 0)")
    a.add_argument("--frames", type=int, default=20, help="reset frames (seeds 0..N-1) to look at (default 20)")
    a.add_argument("--out", help="also write the numbers to this JSON file")
    b = sub.add_parser("behaviour", help="actions by name, successes, lengths, objects reached over train episodes",
                       description="What an agent does, counted over train episodes (langgoal_baselines.behaviour).")
    b.add_argument("--agent", required=True, help="a .pt agent or checkpoint, a run folder, or a spec (actrce-dqn, module:factory)")
    b.add_argument("--env", required=True, help="a LangGoal env id, e.g. LangGoal/Doom-Compose-v0")
    b.add_argument("--training-seed", type=int, default=0, help="which seed's agent (a spec; default 0)")
    b.add_argument("--episodes", type=int, default=40, help="train episodes to play (default 40)")
    b.add_argument("--seed", type=int, default=1000, help="reset seed of the first episode (default 1000)")
    b.add_argument("--out", help="also write the counts to this JSON file (never overwritten)")
    args = parser.parse_args(list(argv) if argv is not None else None)

    import langgoal_envs

    if args.env not in langgoal_envs.env_ids():
        parser.error(f"unknown env {args.env!r}; choose one of: {', '.join(langgoal_envs.env_ids())}")
    if args.command == "activity" and args.frames < 2:
        parser.error(f"--frames {args.frames}: it must be >= 2 (a spread needs two frames)")
    if args.command == "behaviour" and args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: it must be >= 1")
    if args.command == "behaviour" and args.out and Path(args.out).exists():
        parser.error(f"--out {args.out} exists; behaviour never overwrites it")
    if args.command == "embeddings" and args.permutations < 1:
        parser.error(f"--permutations {args.permutations}: it must be >= 1")
    from langgoal_baselines.checkpoints import CheckpointError

    try:
        agent = load_analysed_agent(args.agent, args.env, args.training_seed)
    except CheckpointError as e:  # a missing, damaged or refused .pt: one line naming it, no traceback
        print(f"langgoal-analyze: error: {e}", file=sys.stderr)
        return 2
    if args.command == "activity":
        from langgoal_baselines import activity

        return activity.run(agent, args.env, args.frames, args.out)
    if args.command == "behaviour":
        from langgoal_baselines import behaviour

        return behaviour.run(agent, args.env, args.episodes, args.seed, args.out)
    config = Config(args.permutations, args.seed, args.perplexity)
    import gymnasium as gym

    language = gym.make(args.env).unwrapped.language
    success = None
    if not args.no_zero_shot:
        if args.submission is not None:
            rows = submission_rows(args.submission, args.env, "test", args.training_seed)
        else:
            from langgoal_envs.evaluation.runner import evaluate

            print(f"playing the protocol's test episodes of {args.env} for zero_shot", file=sys.stderr, flush=True)
            rows = evaluate(agent, args.env, "test", training_seed=args.training_seed)[args.env]["test"]
        success = per_instruction_success(rows, language)
    result = analyze(agent, args.env, config, success)
    name = getattr(agent, "name", args.agent)
    path = write_report(result, args.out, config, f"{name} on {args.env.split('/')[-1]}")
    summary = {a: round(v["ratio"], 3) for a, v in result["attributes"].items() if v.get("applicable")}
    print(f"wrote {path} (+ distance.png/svg, tsne.png/svg); same/different distance ratios: {summary}", flush=True)
    if args.attach is not None:
        attach(args.attach, args.env, submission_block(result, args.training_seed))
        print(f"added the numbers to {args.attach} (goal_embeddings)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
