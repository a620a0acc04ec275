"""Protocol v1: the real episode lists, derived as documented."""

from __future__ import annotations

import hashlib
from collections import Counter

import pytest

import langgoal_envs
from langgoal_envs.evaluation.protocol import PROTOCOL, Protocol, ProtocolEpisode, env_facts, family, split_list, suite
from langgoal_envs.language.base import SPLIT_NAMES

KGW = tuple(langgoal_envs.KGW_ENVS)


@pytest.mark.parametrize("env_id", KGW)
def test_official_kgw_lists(env_id):
    facts = env_facts(env_id)
    for split in SPLIT_NAMES:
        eps = PROTOCOL.episodes(env_id, split)
        assert len(eps) == 1000
        seeds = [e.seed for e in eps]
        assert len(set(seeds)) == 1000 and all(0 <= s < 2**31 for s in seeds)
        counts = Counter(e.instruction for e in eps)
        assert set(counts) == set(facts.splits[split])  # every instruction of the split, nothing else
        assert max(counts.values()) - min(counts.values()) <= 1  # balanced
        assert PROTOCOL.episodes(env_id, split) == Protocol().episodes(env_id, split)


def _by_the_docstring(version, env_id, split, split_version, instructions, n):
    """Re-derive a list from the module docstring's recipe, with hashlib only."""
    key = f"langgoal/protocol-v{version}/{env_id}/{split}/splits-v{split_version}"

    def h(tag, i, j):
        return int.from_bytes(hashlib.sha256(f"{key}/{tag}/{i}/{j}".encode()).digest()[:8], "big")

    pairs = sorted(range(n), key=lambda i: h("order", i, 0))
    missions = [instructions[i % len(instructions)] for i in pairs]
    seeds, taken = [], set()
    for i in range(n):
        j = 0
        while h("seed", i, j) % 2**31 in taken:
            j += 1
        taken.add(h("seed", i, j) % 2**31)
        seeds.append(h("seed", i, j) % 2**31)
    agent_seeds = [h("agent", i, 0) % 2**31 for i in range(n)]
    return list(zip(seeds, missions)), agent_seeds


def test_derivation_matches_the_documented_recipe():
    env_id, split = "LangGoal/KGW-Compose-v0", "train-syn"
    facts = env_facts(env_id)
    expected, agent_seeds = _by_the_docstring(1, env_id, split, facts.split_version, facts.splits[split], 1000)
    assert [tuple(e) for e in PROTOCOL.episodes(env_id, split)] == expected
    assert list(PROTOCOL.agent_seeds(env_id, split)) == agent_seeds


def test_agent_seeds_are_not_reset_seeds():
    """What the agent is handed says nothing about the layout: no agent seed is a reset seed of the env's lists."""
    for env_id in KGW:
        resets = {e.seed for split in SPLIT_NAMES for e in PROTOCOL.episodes(env_id, split)}
        for split in SPLIT_NAMES:
            agent_seeds = PROTOCOL.agent_seeds(env_id, split)
            assert len(agent_seeds) == 1000 and all(0 <= s < 2**31 for s in agent_seeds)
            assert not resets & set(agent_seeds)
    assert PROTOCOL.agent_seeds("LangGoal/KGW-Single-v0", "train")[:2] == (2040442012, 1755159385)  # pinned, like the episodes
    with pytest.raises(ValueError, match="unknown split"):
        PROTOCOL.agent_seeds("LangGoal/KGW-Single-v0", "valid")


def test_v1_is_pinned():
    # Changing these changes every agent's score: bump PROTOCOL_VERSION instead.
    assert PROTOCOL.episodes("LangGoal/KGW-Single-v0", "train")[:3] == (
        ProtocolEpisode(1498570850, "Reach red goal"),
        ProtocolEpisode(1341146890, "Reach blue goal"),
        ProtocolEpisode(1031250492, "Reach red goal"),
    )
    assert PROTOCOL.episodes("LangGoal/KGW-Compose-v0", "test-syn")[0] == ProtocolEpisode(656436544, "Get to red goal and Avoid any lava")


def test_single_test_split_has_its_own_layouts():
    train = PROTOCOL.episodes("LangGoal/KGW-Single-v0", "train")
    test = PROTOCOL.episodes("LangGoal/KGW-Single-v0", "test")
    assert {e.instruction for e in train} == {e.instruction for e in test}
    assert not {e.seed for e in train} & {e.seed for e in test}


def test_doom_envs_get_500():
    for env_id in suite("doom"):
        assert family(env_id) == "doom" and PROTOCOL.n_episodes(env_id) == 500


def test_suites_and_errors():
    assert suite("kgw") == KGW
    assert suite("all") == KGW + suite("doom")
    assert suite("LangGoal/KGW-Compose-v0,LangGoal/KGW-Single-v0") == ("LangGoal/KGW-Compose-v0", "LangGoal/KGW-Single-v0")
    with pytest.raises(ValueError, match="'nope'.*suite"):
        suite("nope")
    assert split_list("all") == SPLIT_NAMES and split_list("test,train") == ("test", "train")
    with pytest.raises(ValueError, match="'dev'"):
        split_list("dev")
    with pytest.raises(ValueError, match="version 2"):
        Protocol(version=2)
    with pytest.raises(ValueError, match="positive"):
        Protocol(episodes_per_split={"kgw": 0})
    with pytest.raises(ValueError, match=r"episodes_per_split\['kgw'\]=True \(bool\); it must be a positive int"):
        Protocol(episodes_per_split={"kgw": True})
    with pytest.raises(ValueError, match="not a LangGoal env"):
        family("CartPole-v1")
    with pytest.raises(ValueError, match="unknown split"):
        PROTOCOL.episodes("LangGoal/KGW-Single-v0", "valid")
    assert PROTOCOL.official and not Protocol(episodes_per_split={"kgw": 5, "doom": 5}).official


def test_small_protocol_is_its_own_list():
    small = Protocol(episodes_per_split={"kgw": 10, "doom": 5})
    eps = small.episodes("LangGoal/KGW-Single-v0", "train")
    assert len(eps) == 10 and len({e.seed for e in eps}) == 10
