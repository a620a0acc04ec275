"""Protocol v1: the real episode lists, derived as documented."""

from __future__ import annotations

import hashlib
from collections import Counter

import pytest

import langgoal_envs
from langgoal_envs.evaluation.protocol import (
    PROTOCOL,
    PUBLIC,
    Draw,
    Protocol,
    ProtocolEpisode,
    env_facts,
    family,
    new_secret,
    split_list,
    suite,
)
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


# ---------------------------------------------------------------- a run's secret, and fresh episodes
SECRET = "0123456789abcdef" * 4


def _h(key, tag, i, j):
    return int.from_bytes(hashlib.sha256(f"{key}/{tag}/{i}/{j}".encode()).digest()[:8], "big")


def test_a_secret_order_and_its_agent_seeds_follow_the_documented_recipe():
    env_id, split = "LangGoal/KGW-Single-v0", "test"
    facts = env_facts(env_id)
    key = f"langgoal/protocol-v1/{env_id}/{split}/splits-v{facts.split_version}/secret/{SECRET}"
    order = sorted(range(1000), key=lambda i: _h(key, "play", i, 0))
    schedule = PROTOCOL.schedule(env_id, split, Draw(SECRET))
    episodes = PROTOCOL.episodes(env_id, split)
    assert list(schedule.places) == order
    assert list(schedule.episodes) == [episodes[i] for i in order]
    assert list(schedule.agent_seeds) == [_h(key, "agent", i, 0) % 2**31 for i in order]
    # nothing of it is public: not the order, not the agent seeds, which are no reset seed either
    assert order != list(range(1000))
    assert not set(schedule.agent_seeds) & (set(PROTOCOL.agent_seeds(env_id, split)) | {e.seed for e in episodes})
    assert PROTOCOL.schedule(env_id, split, Draw(SECRET)) == schedule
    assert PROTOCOL.schedule(env_id, split, Draw("f" * 64)).places != schedule.places
    # the public derivation is the listed order with the public agent seeds (entries made before secrets)
    public = PROTOCOL.schedule(env_id, split)
    assert public.episodes == episodes and public.agent_seeds == PROTOCOL.agent_seeds(env_id, split)
    assert public.places == tuple(range(1000)) and Draw() == PUBLIC


def test_fresh_episodes_are_balanced_and_none_of_the_protocol_s():
    env_id, split = "LangGoal/KGW-Compose-v0", "train"
    facts = env_facts(env_id)
    fresh = PROTOCOL.schedule(env_id, split, Draw(SECRET, fresh=300))
    key = f"langgoal/protocol-v1/{env_id}/{split}/splits-v{facts.split_version}/fresh/{SECRET}"
    assert len(fresh.episodes) == 300 and fresh.places == tuple(range(300))
    assert list(fresh.agent_seeds) == [_h(key, "agent", i, 0) % 2**31 for i in range(300)]
    seeds = [e.seed for e in fresh.episodes]
    assert len(set(seeds)) == 300 and not set(seeds) & {e.seed for e in PROTOCOL.episodes(env_id, split)}
    counts = Counter(e.instruction for e in fresh.episodes)
    assert set(counts) <= set(facts.splits[split]) and max(counts.values()) - min(counts.values()) <= 1
    assert fresh.episodes[0].seed in {_h(key, "seed", 0, j) % 2**31 for j in range(3)}
    assert PROTOCOL.played(env_id, Draw(SECRET, fresh=300)) == 300 and PROTOCOL.played(env_id, Draw(SECRET)) == 1000


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"secret": "0" * 63}, "is not 64 lowercase hex digits"),
    ({"secret": "A" * 64}, "is not 64 lowercase hex digits"),
    ({"secret": 7}, "episode secret 7 is not"),
    ({"secret": SECRET, "fresh": -1}, "fresh=-1; it must be an int >= 0"),
    ({"secret": SECRET, "fresh": True}, "fresh=True"),
    ({"fresh": 5}, "fresh episodes need a secret"),
])
def test_a_bad_draw_is_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Draw(**kwargs)


def test_new_secrets_are_new():
    drawn = {new_secret() for _ in range(20)}
    assert len(drawn) == 20 and all(len(s) == 64 for s in drawn)
    assert Draw.new(fresh=3).fresh == 3 and Draw.new().secret != Draw.new().secret
