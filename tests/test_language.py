"""The family-neutral language layer, exercised through the KrazyGrid grammar."""

from __future__ import annotations

import numpy as np
import pytest

from langgoal_envs.kgw.language import KGWLanguage, kgw_language
from langgoal_envs.language.base import SPLIT_NAMES, UnknownInstructionError, normalise, synonym_variants, words


def test_synonym_variants_replace_exactly_one_word_keeping_case():
    table = {"Reach": ("Approach", "Get to"), "red": ("crimson",)}
    assert synonym_variants("Reach red goal", table) == ["Approach red goal", "Get to red goal", "Reach crimson goal"]
    assert synonym_variants("reach red goal", table)[0] == "approach red goal"
    assert synonym_variants("Reach blue goal", {"red": ("crimson",)}) == []
    assert synonym_variants("Reach redder goal", {"red": ("crimson",)}) == []  # whole words only


def test_canonical_accepts_synonyms_and_spacing():
    language = kgw_language("compose")
    assert language.canonical("Get to red goal") == language.canonical("Reach crimson goal") == "Reach red goal"
    assert language.canonical("  Reach   red goal ") == "Reach red goal"
    assert language.canonical("Reach red goal and Evade any lava") == "Reach red goal and Avoid any lava"
    assert language.index("Approach red goal") == language.goal_space.index("Reach red goal")
    assert language.is_desired("Reach teal goal") and not language.is_desired("Reach red lava")


def test_unknown_instruction_error_says_how_to_list_valid_ones():
    language = kgw_language("single")
    with pytest.raises(UnknownInstructionError, match=r"instructions\('all'\)") as err:
        language.canonical("Reach purple goal")
    assert "Reach purple goal" in str(err.value) and isinstance(err.value, ValueError)
    with pytest.raises(UnknownInstructionError, match="str"):
        language.canonical(3)
    # a composition is not a single-goal instruction
    with pytest.raises(UnknownInstructionError):
        language.canonical("Reach red goal and Reach blue goal")


def test_resolve_and_instructions():
    language = kgw_language("compose")
    assert language.resolve("test") == language.instructions("test")
    assert language.resolve(["Reach red goal", "Reach  blue goal"]) == ("Reach red goal", "Reach blue goal")
    with pytest.raises(ValueError, match="empty"):
        language.resolve([])
    with pytest.raises(ValueError, match="not a split"):
        language.resolve("Reach red goal")
    # a set's order follows string hashing, which changes between runs: it would change every seed's missions
    with pytest.raises(ValueError, match=r"\(set\); pass a split name"):
        language.resolve({"Reach red goal", "Reach blue goal"})
    with pytest.raises(ValueError, match="unknown split"):
        language.instructions("dev")
    everything = set(language.instructions("all"))
    assert set(language.goal_space) <= everything
    for split in SPLIT_NAMES:
        assert set(language.instructions(split)) <= everything


def test_vocabulary_and_max_words():
    language = kgw_language("compose")
    assert language.vocabulary == tuple(sorted(language.vocabulary))
    assert "crimson" not in language.vocabulary  # synonyms are unseen words
    assert {"reach", "avoid", "and", "or", "lava", "goal", "any"} <= set(language.vocabulary)
    assert language.max_words == max(len(words(t)) for t in language.instructions("all"))
    assert words("  Reach RED goal") == ["reach", "red", "goal"] and words("  ") == []
    assert normalise(" a  b ") == "a b"


def test_instruction_reward_is_one_at_the_first_satisfied_step():
    language = kgw_language("compose")
    infos = [{"achieved_mask": m, "ended": e} for m, e in [(0, False), (1, False), (1, False), (3, True)]]
    np.testing.assert_array_equal(language.instruction_reward("Reach red goal", infos), [0, 1, 0, 0])
    np.testing.assert_array_equal(language.instruction_reward("Reach red goal and Reach blue goal", infos), [0, 0, 0, 1])
    np.testing.assert_array_equal(language.instruction_reward("Get to red goal", infos), [0, 1, 0, 0])
    assert language.instruction_reward("Reach red lava", infos).dtype == np.float32
    assert not language.instruction_reward("Reach red lava", infos).any()
    # the old name is gone (SB3 took it for GoalEnv's), with an error that names the new one
    assert not hasattr(language, "compute_reward")
    with pytest.raises(AttributeError, match="KGWLanguage.compute_reward was renamed instruction_reward"):
        language.compute_reward("Reach red goal", infos)


@pytest.mark.parametrize("infos, says", [
    ([{}], r"infos\[0\]=\{\} lacks \['achieved_mask', 'ended'\]; a step info of kgw-compose holds"),
    ([{"achieved_mask": 1, "ended": False}, {"ended": True}], r"infos\[1\]=.* lacks \['achieved_mask'\]"),
    ([5], r"infos\[0\]=5 \(int\) is not a step info"),
    ({"achieved_mask": 1, "ended": False}, r"infos=.* \(dict\); pass the episode's step infos"),
    ("Reach red goal", r"\(str\); pass the episode's step infos"),
])
def test_instruction_reward_names_a_bad_info(infos, says):
    with pytest.raises(ValueError, match=says):
        kgw_language("compose").instruction_reward("Reach red goal", infos)


def test_doom_instruction_reward_names_a_bad_info():
    pytest.importorskip("vizdoom")
    from langgoal_envs.doom.language import doom_language

    language = doom_language("single")
    with pytest.raises(ValueError, match=r"infos\[0\]=\{'objects': \(\)\} lacks \['reached'\]"):
        language.instruction_reward(language.goal_space[0], [{"objects": ()}])


def test_unknown_variant():
    with pytest.raises(ValueError, match="variant"):
        KGWLanguage("maze")
