"""Fresh episodes: does an agent play episodes nobody could know in advance as well as its submitted ones?

``verify`` first replays a submission's episodes in the order of its own secret and checks every
outcome. That shows the agent reproduces the file, not that it played fairly: the submitter ran the
evaluation, so the secret is one the agent may know (hard-coded, say), and with it which episode it
plays, its reset seed and so its layout (the public derivation of an entry without a secret is known
to everyone). So ``verify`` then plays fresh episodes, drawn from a secret of its own
(:class:`~langgoal_envs.evaluation.protocol.Draw` with ``fresh``): reset seeds none of the protocol's, instructions balanced as
the protocol's are, so nobody could have known them. An honest agent plays them as well as the
submitted ones, up to chance; an agent that knew its submitted episodes does not.

The test statistic is the one-sided Mantel-Haenszel (Cochran-Mantel-Haenszel) statistic of the 2x2
tables (submitted / fresh x success / failure), one stratum per env, split and training seed: for
stratum ``i`` with ``s_i`` successes in ``n_i`` submitted episodes and ``f_i`` in ``m_i`` fresh ones,
``N_i = n_i + m_i``, ``K_i = s_i + f_i``,

    E_i = m_i K_i / N_i,    V_i = n_i m_i K_i (N_i - K_i) / (N_i**2 (N_i - 1)),
    z = sum_i (E_i - f_i) / sqrt(sum_i V_i)

(``z = 0`` where every ``V_i`` is 0: all successes or all failures). If the agent's success chance in
each stratum is the same on both kinds of episode, ``z`` is close to a standard normal variable;
``verify`` fails when ``z > FRESH_Z`` (4: a one-sided chance of about 3 in 100,000 for an honest
agent), i.e. when the fresh episodes went worse than chance allows. Balanced instructions make the
binomial variance an upper bound, so the test errs towards passing an honest agent. A fresh score
better than the submitted one is not a failure.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from langgoal_envs.evaluation.protocol import Protocol

#: Fresh episodes per split are this share of the protocol's (100 per KGW split, 50 per Doom split).
FRESH_SHARE = 0.1
#: ``verify`` fails when the Mantel-Haenszel z of fresh against submitted episodes exceeds this.
FRESH_Z = 4.0

#: One stratum: (submitted successes, submitted episodes, fresh successes, fresh episodes).
Stratum = tuple[int, int, int, int]


def fresh_per_split(protocol: Protocol, env_ids: Sequence[str]) -> int:
    """Fresh episodes per split for a verification of ``env_ids``: :data:`FRESH_SHARE` of the smallest split, >= 1."""
    return max(1, math.ceil(FRESH_SHARE * min(protocol.n_episodes(e) for e in env_ids)))


def mantel_haenszel_z(strata: Sequence[Stratum]) -> float:
    """The one-sided statistic of the module docstring: large when the fresh episodes succeed less often."""
    excess, variance = 0.0, 0.0
    for s, n, f, m in strata:
        total, successes = n + m, s + f
        if n < 1 or m < 1:
            raise ValueError(f"stratum {(s, n, f, m)}: both sides need episodes")
        excess += m * successes / total - f
        variance += n * m * successes * (total - successes) / (total**2 * (total - 1))
    return 0.0 if variance == 0 else excess / math.sqrt(variance)


@dataclass(frozen=True)
class FreshCheck:
    """The outcome of the fresh-episode check: the statistic and the pooled success counts."""

    z: float
    submitted: tuple[int, int]  # (successes, episodes)
    fresh: tuple[int, int]
    threshold: float = FRESH_Z

    @property
    def passed(self) -> bool:
        """Whether the fresh episodes went as the submitted ones did, within noise."""
        return self.z <= self.threshold

    def describe(self) -> str:
        """One line: the two success rates, the statistic and the verdict."""
        (s, n), (f, m) = self.submitted, self.fresh
        verdict = ("within noise" if self.passed else
                   "worse than chance allows: the agent does not play unseen episodes as it played the submitted ones")
        return (f"fresh episodes: success {f}/{m} ({f / m:.3f}) against {s}/{n} ({s / n:.3f}) submitted; "
                f"Mantel-Haenszel z = {self.z:.2f} (fails above {self.threshold:g}): {verdict}")


def paired_runs(data: Mapping[str, Any], outcomes: Mapping[int, Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]]]
                ) -> Iterator[tuple[str, str, Mapping[str, Any], Sequence[Mapping[str, Any]]]]:
    """``(env_id, split, submitted run, re-run rows)`` for every run of ``data`` whose training seed ``outcomes`` holds."""
    for env_id, env in data["results"].items():
        for split, block in env["splits"].items():
            for run in block["runs"]:
                if run["training_seed"] in outcomes:
                    yield env_id, split, run, outcomes[run["training_seed"]][env_id][split]


def fresh_check(data: Mapping[str, Any], fresh: Mapping[int, Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]]],
                threshold: float = FRESH_Z) -> FreshCheck:
    """Compare a submission's episodes with fresh outcomes ``{training seed: {env: {split: rows}}}``."""
    strata: list[Stratum] = [(sum(r["success"] for r in run["episodes"]), len(run["episodes"]),
                              sum(r["success"] for r in rows), len(rows))
                             for _env_id, _split, run, rows in paired_runs(data, fresh)]
    if not strata:
        raise ValueError("no fresh outcomes for any training seed of the submission")
    pooled = tuple(sum(x[k] for x in strata) for k in range(4))
    return FreshCheck(mantel_haenszel_z(strata), (pooled[0], pooled[1]), (pooled[2], pooled[3]), threshold)
