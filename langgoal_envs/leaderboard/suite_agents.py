"""The suite view's agents: entries trained per env, gathered into one agent across a suite's envs.

Trained entries hold one env each ("ACTRCE-DQN (gru, KGW-Single-v0)", "ACTRCE-DQN (gru,
KGW-Compose-v0)", ...), so no single entry covers a suite. An **agent** of the suite view is
the set of entries whose names are equal once the suite's env names (and its family name)
are dropped from their trailing parenthesis (:func:`.display.suite_name`): both entries
above are the agent "ACTRCE-DQN (gru)". Entries stand apart, each an agent of its own under
its full name, where gathering them would mislead:

* an unverified entry beside verified ones of that name: anyone can submit "GA-A3C (gru,
  KGW-Compose-v0)", and gathered it would put its unchecked numbers in the verified agent's
  row and pull the row down to "Not verified". A verified agent's row holds verified entries
  only; unverified entries of one name are gathered only while none of the name is verified;
* entries of one name that overlap on an env (two claims for one env).

An agent **covers** the envs it has an entry on. Its suite score is the mean, over the
envs it covers, of its success IQM on each (per split); a missing env is shown as missing
and counts neither as 0 nor at all. Ranking: agents whose every entry is verified first
(the page's two-group rule), then by the number of envs covered (a mean over fewer envs
is not comparable with one over more), then by mean MT success, then by name.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from langgoal_envs.leaderboard.display import suite_name


class _Entry(Protocol):
    name: str
    data: dict[str, Any]

    @property
    def verified(self) -> bool: ...


@dataclass(frozen=True)
class SuiteAgent:
    """One agent of a suite: its shown name and its entry on each env it covers."""

    name: str
    entries: Mapping[str, Any]  # env id -> entry

    @property
    def verified(self) -> bool:
        """Whether every entry of the agent is verified for every training seed."""
        return all(e.verified for e in self.entries.values())

    def success(self, env_id: str, split: str) -> float | None:
        """Success IQM of the agent's entry on ``env_id`` / ``split``; None where it has no entry."""
        entry = self.entries.get(env_id)
        return None if entry is None else entry.data["results"][env_id]["splits"][split]["aggregate"]["success_iqm"]

    def mean(self, split: str) -> float:
        """Mean of :meth:`success` over the covered envs."""
        values = [self.success(e, split) for e in self.entries]
        return sum(values) / len(values)


def suite_agents(entries: Sequence[_Entry], env_ids: Sequence[str], family: str) -> list[SuiteAgent]:
    """The suite's agents (see the module docstring), ranked."""
    groups: dict[str, list[_Entry]] = {}
    for entry in entries:
        if any(e in entry.data["results"] for e in env_ids):
            groups.setdefault(suite_name(entry.data["metadata"]["agent"], family), []).append(entry)
    agents = []
    for name, members in groups.items():
        verified = [m for m in members if m.verified]  # a verified agent's row holds only what was verified
        gathered, apart = (verified, [m for m in members if not m.verified]) if verified else (members, [])
        envs = [e for m in gathered for e in m.data["results"] if e in env_ids]
        if len(envs) == len(set(envs)):
            agents.append(SuiteAgent(name, {e: m for e in env_ids for m in gathered if e in m.data["results"]}))
        else:  # two entries claim one env: keep them apart
            apart = gathered + apart
        agents.extend(SuiteAgent(m.data["metadata"]["agent"], {e: m for e in env_ids if e in m.data["results"]})
                      for m in apart)
    return sorted(agents, key=lambda a: (not a.verified, -len(a.entries), -a.mean("train"), a.name.lower()))
