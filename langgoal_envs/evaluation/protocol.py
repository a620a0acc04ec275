"""Evaluation protocol: which episodes every agent is scored on.

Protocol version 1 fixes, for every env and split (``train``, ``test``,
``train-syn``, ``test-syn``: MT, ZSL, MT+syn, ZSL+syn), an ordered list of
episodes ``(reset seed, instruction)``; every agent meets exactly these.

Derivation (documented so anyone can re-derive it without this code):

* ``n`` episodes per split: 1,000 for KrazyGrid, 500 for Doom.
* ``key = "langgoal/protocol-v{version}/{env_id}/{split}/splits-v{split data version}"``;
  ``h(tag, i, j)`` = the first 8 bytes (big endian) of
  ``sha256(f"{key}/{tag}/{i}/{j}")``.
* Instructions are balanced: episode ``i`` (before shuffling) gets
  ``instructions[i % k]`` where ``instructions`` is the split as listed in
  its JSON file and ``k`` its length; the ``n`` pairs are then ordered by
  ``h("order", i, 0)``.
* The reset seed of (shuffled) episode ``i`` is ``h("seed", i, j) mod 2**31``
  for the smallest ``j >= 0`` not already taken by an earlier episode of the
  list, so seeds are distinct within a split.
* The agent's seed of episode ``i`` (what its ``reset(seed=...)`` gets) is
  ``h("agent", i, 0) mod 2**31``: drawn apart from the reset seed, so an
  agent cannot rebuild the episode's layout from it. (Agents used to get the
  reset seed itself; an agent without ``bind`` could then replay each layout
  in an env of its own.)
* An episode is ``agent.reset(seed=agent_seed)``, then
  ``env.reset(seed=seed, options={"mission": instruction})`` followed by
  ``agent.act`` until ``terminated or truncated``. Its outcome is the last
  step's ``info["success"]``, the number of steps, and the sum of rewards.

Those are the public derivation. A run draws more from a per-run *secret* (a
:class:`Draw`: 32 random bytes as 64 hex digits, kept from the agent and stored
in the submission after the run, ``metadata.episode_secret``), with
``skey = f"{key}/secret/{secret}"``:

* the episodes are *played* in the order of ``h_s("play", i, 0)`` (``h_s`` is
  ``h`` under ``skey``); the outcomes are still listed in the protocol's order;
* episode ``i``'s agent seed is ``h_s("agent", i, 0) mod 2**31``.

So an agent cannot tell which episode it plays from its agent seed or by
counting. A submission without a secret was played with the public order and
agent seeds, and verifies so. *Fresh* episodes (what ``verify`` plays besides
the replay, from a secret of its own) are ``m`` per split derived as the
protocol's are, under ``fkey = f"{key}/fresh/{secret}"``: balanced
instructions ordered by ``h_f("order", i, 0)``, reset seeds ``h_f("seed", i, j)
mod 2**31`` distinct and none a reset seed of the protocol's list, agent seeds
``h_f("agent", i, 0) mod 2**31``, played in that order.

Only ``hashlib`` is involved, so the lists never depend on the numpy version.
KGW-Single's ``test`` split lists the same instructions as ``train`` by
design (see its split JSON); its episodes still differ, because the split
name is part of the key: it measures held-out layouts.
"""

from __future__ import annotations

import hashlib
import re
import secrets
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache, lru_cache
from types import MappingProxyType
from typing import NamedTuple

import gymnasium as gym

import langgoal_envs
from langgoal_envs import env_registry, family
from langgoal_envs.language.base import SPLIT_NAMES

#: The protocol version this package implements.
PROTOCOL_VERSION = 1
#: Name of every env family (:data:`langgoal_envs.env_registry.FAMILIES` holds them; :func:`langgoal_envs.family`
#: tells an id's).
FAMILIES: tuple[str, ...] = tuple(env_registry.FAMILIES)
#: Suites: each family's registered ids, and all of them.
SUITES: tuple[str, ...] = (*FAMILIES, "all")
#: Episodes per split of the official protocol, per family.
OFFICIAL_EPISODES_PER_SPLIT: Mapping[str, int] = MappingProxyType({"kgw": 1000, "doom": 500})


class ProtocolEpisode(NamedTuple):
    """One episode of the protocol: the reset seed and the mission."""

    seed: int
    instruction: str


#: Bytes of a run's episode secret (written as twice as many lowercase hex digits).
SECRET_BYTES = 32
_SECRET = re.compile(rf"^[0-9a-f]{{{2 * SECRET_BYTES}}}$")


def new_secret() -> str:
    """A fresh episode secret: :data:`SECRET_BYTES` random bytes from the OS, as lowercase hex."""
    return secrets.token_hex(SECRET_BYTES)


def check_secret(secret: object) -> str:
    """``secret`` if it is an episode secret (64 lowercase hex digits); a ValueError naming it otherwise."""
    if not isinstance(secret, str) or not _SECRET.match(secret):
        shown = repr(secret) if len(repr(secret)) <= 80 else repr(secret)[:77] + "..."
        raise ValueError(f"episode secret {shown} is not {2 * SECRET_BYTES} lowercase hex digits")
    return secret


@dataclass(frozen=True)
class Draw:
    """Which episodes a run plays of each split, in what order, with which agent seeds (see the module docstring).

    ``Draw()`` is the public derivation: the protocol's episodes in the listed order (what a
    submission without a secret was played with). ``Draw(secret)`` plays the protocol's episodes in
    an order and with agent seeds derived from the secret; ``Draw(secret, fresh=m)`` plays ``m``
    fresh episodes per split instead, none of them the protocol's. :meth:`new` draws a secret.
    """

    secret: str | None = None
    fresh: int = 0

    def __post_init__(self) -> None:
        if self.secret is not None:
            check_secret(self.secret)
        if isinstance(self.fresh, bool) or not isinstance(self.fresh, int) or self.fresh < 0:
            raise ValueError(f"fresh={self.fresh!r}; it must be an int >= 0 (episodes per split; 0: the protocol's own)")
        if self.fresh and self.secret is None:
            raise ValueError("fresh episodes need a secret (Draw.new(fresh=...)); public ones would be known in advance")

    @classmethod
    def new(cls, fresh: int = 0) -> Draw:
        """A draw from a new secret (:func:`new_secret`)."""
        return cls(new_secret(), fresh)


#: The public derivation.
PUBLIC = Draw()


class Schedule(NamedTuple):
    """What a run plays of one split, in play order: each episode, its agent seed, and its place in the outcome list."""

    episodes: tuple[ProtocolEpisode, ...]
    agent_seeds: tuple[int, ...]
    places: tuple[int, ...]


@dataclass(frozen=True)
class Protocol:
    """An evaluation protocol: its version and episodes per split for each family.

    ``Protocol()`` is the official version 1. Smaller ones (tests, quick looks)
    are ``Protocol(episodes_per_split={"kgw": 20, "doom": 10})``; their lists are
    prefixes of nothing in particular, so the validator only accepts a
    submission against the very protocol it was made with.
    """

    version: int = PROTOCOL_VERSION
    episodes_per_split: Mapping[str, int] = field(default_factory=lambda: dict(OFFICIAL_EPISODES_PER_SPLIT))

    def __post_init__(self) -> None:
        if self.version != PROTOCOL_VERSION:
            raise ValueError(f"protocol version {self.version!r} is not implemented; this package implements {PROTOCOL_VERSION}")
        for fam, n in self.episodes_per_split.items():
            if fam not in FAMILIES:
                raise ValueError(f"episodes_per_split has unknown family {fam!r}; families: {tuple(FAMILIES)}")
            if not isinstance(n, int) or isinstance(n, bool) or n < 1:  # True is 1 to Python: refused
                raise ValueError(f"episodes_per_split[{fam!r}]={n!r} ({type(n).__name__}); it must be a positive int")

    @property
    def official(self) -> bool:
        """Whether this is the published protocol (1,000 KGW / 500 Doom episodes per split)."""
        return dict(self.episodes_per_split) == OFFICIAL_EPISODES_PER_SPLIT

    def n_episodes(self, env_id: str) -> int:
        """Episodes per split for ``env_id``'s family."""
        fam = family(env_id)
        if fam not in self.episodes_per_split:
            raise ValueError(f"this protocol has no episode count for family {fam!r}")
        return self.episodes_per_split[fam]

    def episodes(self, env_id: str, split: str) -> tuple[ProtocolEpisode, ...]:
        """The ordered episode list of ``env_id`` / ``split`` (see the module docstring)."""
        facts = env_facts(env_id)
        if split not in SPLIT_NAMES:
            raise ValueError(f"unknown split {split!r}; choose one of {SPLIT_NAMES}")
        return _derive(self.version, env_id, split, facts.split_version, facts.splits[split], self.n_episodes(env_id))

    def agent_seeds(self, env_id: str, split: str) -> tuple[int, ...]:
        """The seed handed to the agent's ``reset(seed=...)`` in each episode of :meth:`episodes` (same order).

        This is the public derivation; a run with a secret hands other seeds (:meth:`schedule`).
        """
        facts = env_facts(env_id)
        if split not in SPLIT_NAMES:
            raise ValueError(f"unknown split {split!r}; choose one of {SPLIT_NAMES}")
        return _derive_agent_seeds(_key(self.version, env_id, split, facts.split_version), self.n_episodes(env_id))

    def played(self, env_id: str, draw: Draw = PUBLIC) -> int:
        """Episodes per split a run with ``draw`` plays on ``env_id``."""
        return draw.fresh or self.n_episodes(env_id)

    def schedule(self, env_id: str, split: str, draw: Draw = PUBLIC) -> Schedule:
        """The episodes a run with ``draw`` plays on ``env_id`` / ``split``, in play order (module docstring).

        ``places[k]`` is the index in the run's outcome list of the ``k``-th episode played: the
        protocol's index (the outcomes keep the protocol's order), or for fresh episodes ``k``.
        """
        episodes, public_seeds = self.episodes(env_id, split), self.agent_seeds(env_id, split)
        if draw.secret is None:
            return Schedule(episodes, public_seeds, tuple(range(len(episodes))))
        facts = env_facts(env_id)
        return _secret_schedule(_key(self.version, env_id, split, facts.split_version), env_id, split,
                                facts.splits[split], episodes, draw)

    def describe(self) -> str:
        """Plain-text description (shown on the leaderboard page)."""
        counts = ", ".join(f"{n:,} per {env_registry.FAMILIES[fam].display_name} split"
                           for fam, n in self.episodes_per_split.items())
        return (
            f"Protocol v{self.version}: every agent plays the same fixed episodes ({counts}) on each env and on "
            "each split: train (multitask, MT), test (zero-shot, ZSL: held-out instructions), train-syn and "
            "test-syn (one word replaced by a synonym). An episode is a reset seed and an instruction, both "
            "derived from the protocol version, the env id and the split with SHA-256; instructions are "
            "balanced within a split; the seed an agent gets for its own randomness is derived apart from the "
            "reset seed, so it does not reveal the layout. Success is the mission being satisfied when the episode ends. Reported: "
            "success rate with a 95% Wilson interval, mean episode length, and the area under the cumulative "
            "success rate curve (appendix F of the ACTRCE paper: CSR(x) = fraction of episodes that succeeded "
            "in at most x steps; area = mean of CSR(x) for x = 1..T, so 1 means every episode succeeded in one "
            "step). Across training seeds: interquartile mean (IQM) with 95% stratified-bootstrap intervals "
            "(rliable)."
        )


#: The official protocol.
PROTOCOL = Protocol()


class EnvFacts(NamedTuple):
    """What the protocol needs to know about an env: its splits and its step limit."""

    splits: Mapping[str, tuple[str, ...]]
    split_version: int
    max_steps: int


@cache
def env_facts(env_id: str) -> EnvFacts:
    """Splits, split version and step limit T of ``env_id`` (read once from a made env)."""
    if env_id not in langgoal_envs.env_ids():
        raise ValueError(f"unknown env id {env_id!r}; registered: {', '.join(langgoal_envs.env_ids())}")
    env = gym.make(env_id)
    try:
        base = env.unwrapped
        language = base.language
        steps = getattr(base, "max_steps", None) or (env.spec.max_episode_steps if env.spec else None)
        if not steps:
            raise ValueError(f"{env_id} exposes no step limit (env.unwrapped.max_steps); the CSR curve needs one")
        splits = {s: tuple(language.instructions(s)) for s in SPLIT_NAMES}
        return EnvFacts(splits=splits, split_version=int(language.split_version), max_steps=int(steps))
    finally:
        env.close()


def suite(name: str) -> tuple[str, ...]:
    """Env ids of a suite (``kgw``, ``doom``, ``all``), one env id, or a comma-separated list of them."""
    registered = langgoal_envs.env_ids()
    if name in env_registry.FAMILIES:
        return tuple(env_registry.family_ids(name))
    if name == "all":
        return tuple(e for fam in FAMILIES for e in suite(fam))
    out: list[str] = []
    for item in (p.strip() for p in name.split(",")):
        if item not in registered:
            raise ValueError(f"--env {item!r} is neither a suite {SUITES} nor a registered env id ({', '.join(registered)})")
        if item not in out:
            out.append(item)
    return tuple(out)


def split_list(splits: str | Sequence[str]) -> tuple[str, ...]:
    """``"all"``, one split name, a comma-separated string or a list of them, validated."""
    items = [s.strip() for s in splits.split(",")] if isinstance(splits, str) else list(splits)
    if items == ["all"]:
        return SPLIT_NAMES
    for s in items:
        if s not in SPLIT_NAMES:
            raise ValueError(f"unknown split {s!r}; choose 'all' or from {SPLIT_NAMES}")
    return tuple(dict.fromkeys(items))


def _h(key: str, tag: str, i: int, j: int) -> int:
    return int.from_bytes(hashlib.sha256(f"{key}/{tag}/{i}/{j}".encode()).digest()[:8], "big")


@cache
def _derive(version: int, env_id: str, split: str, split_version: int, instructions: tuple[str, ...], n: int) -> tuple[ProtocolEpisode, ...]:
    return _derive_from(_key(version, env_id, split, split_version), split, env_id, instructions, n)


def _derive_from(key: str, split: str, env_id: str, instructions: tuple[str, ...], n: int,
                 exclude: frozenset[int] = frozenset()) -> tuple[ProtocolEpisode, ...]:
    """``n`` episodes under ``key``: balanced instructions in hashed order, distinct reset seeds not in ``exclude``."""
    if not instructions:
        raise ValueError(f"split {split!r} of {env_id} holds no instructions")
    order = sorted(range(n), key=lambda i: _h(key, "order", i, 0))
    balanced = [instructions[i % len(instructions)] for i in order]
    seeds: list[int] = []
    taken: set[int] = set(exclude)
    for i in range(n):
        j = 0
        while (s := _h(key, "seed", i, j) % 2**31) in taken:
            j += 1
        taken.add(s)
        seeds.append(s)
    return tuple(ProtocolEpisode(s, m) for s, m in zip(seeds, balanced))


@lru_cache(maxsize=256)  # a run asks once per split and chunk; each verification draws a new secret
def _secret_schedule(key: str, env_id: str, split: str, instructions: tuple[str, ...],
                     episodes: tuple[ProtocolEpisode, ...], draw: Draw) -> Schedule:
    if draw.fresh:
        fkey = f"{key}/fresh/{draw.secret}"
        fresh = _derive_from(fkey, split, env_id, instructions, draw.fresh, frozenset(e.seed for e in episodes))
        return Schedule(fresh, _agent_seeds_under(fkey, draw.fresh), tuple(range(draw.fresh)))
    skey = f"{key}/secret/{draw.secret}"
    order = tuple(sorted(range(len(episodes)), key=lambda i: _h(skey, "play", i, 0)))
    seeds = _agent_seeds_under(skey, len(episodes))
    return Schedule(tuple(episodes[i] for i in order), tuple(seeds[i] for i in order), order)


def _agent_seeds_under(key: str, n: int) -> tuple[int, ...]:
    return tuple(_h(key, "agent", i, 0) % 2**31 for i in range(n))


@cache
def _derive_agent_seeds(key: str, n: int) -> tuple[int, ...]:
    return _agent_seeds_under(key, n)


def _key(version: int, env_id: str, split: str, split_version: int) -> str:
    return f"langgoal/protocol-v{version}/{env_id}/{split}/splits-v{split_version}"
