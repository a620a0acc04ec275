"""The Doom grammar, splits, room composition rules and teachers (appendix B); no engine needed."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from langgoal_envs.doom.language import (
    DOOM_SYNONYMS, PHRASES, SINGLETONS, TEST_INSTRUCTIONS, TRAIN_INSTRUCTIONS, build_splits, compositions,
    doom_language, split_composition,
)
from langgoal_envs.doom.objects import OBJECT_NAMES, OBJECTS, SIZE_GAP
from langgoal_envs.doom.rooms import choose_objects, place, superlative_targets
from langgoal_envs.language.base import synonym_variants, words
from langgoal_envs.teachers import ACTRCE, Discouraging, Knowledgeable, advise

SINGLE, COMPOSE = doom_language("single"), doom_language("compose")


def names(phrase_text: str) -> set[str]:
    return {OBJECTS[i].name for i in PHRASES[phrase_text].targets}


# ------------------------------------------------------------------ grammar
def test_seventy_singletons_by_category():
    texts = [t for t, _ in SINGLETONS]
    assert len(texts) == len(set(texts)) == 70
    kinds = {"type": 0, "colour+type": 0, "colour object": 0, "size": 0, "colour+size": 0, "superlative": 0}
    for _, p in SINGLETONS:
        if p.superlative:
            kinds["superlative"] += 1
        elif p.colour and p.size:
            kinds["colour+size"] += 1
        elif p.size:
            kinds["size"] += 1
        elif p.colour and p.kind:
            kinds["colour+type"] += 1
        elif p.colour:
            kinds["colour object"] += 1
        else:
            kinds["type"] += 1
    assert kinds == {"type": 5, "colour+type": 13, "colour object": 4, "size": 6, "colour+size": 32, "superlative": 10}
    assert all(t.startswith("Go to the ") for t in texts)


def test_attribute_semantics():
    assert names("Go to the tall torch") == {"RedTorch", "GreenTorch", "BlueTorch"}
    assert names("Go to the short torch") == {"ShortRedTorch", "ShortGreenTorch", "ShortBlueTorch"}
    assert names("Go to the red armor") == {"BlueArmor"}  # Freedoom draws it red
    assert "BlueArmor" in names("Go to the red object") and "BlueArmor" not in names("Go to the blue object")
    assert names("Go to the tall object") == {"RedTorch", "GreenTorch", "BlueTorch", "TallRedColumn", "TallGreenColumn"}
    assert names("Go to the green short pillar") == names("Go to the short green pillar") == {"ShortGreenColumn"}
    assert "Go to the yellow torch" not in PHRASES and "Go to the short yellow object" not in PHRASES  # empty targets


def test_superlatives_need_the_size_gap():
    objects = [OBJECTS[OBJECT_NAMES.index(n)] for n in ("TallRedColumn", "TallGreenColumn", "RedCard")]
    largest, smallest = PHRASES["Go to the largest object"], PHRASES["Go to the smallest object"]
    assert objects[0].area - objects[1].area <= SIZE_GAP
    assert not largest.describes(0, objects)  # 2667 vs 2632: not clearly the largest
    assert smallest.describes(2, objects)
    red = PHRASES["Go to the largest red object"]
    assert red.describes(0, objects)  # the green column is another colour
    assert not red.describes(2, objects)


# ------------------------------------------------------------------- splits
def test_singleton_splits():
    train, test = SINGLE.instructions("train"), SINGLE.instructions("test")
    assert len(train) == 55 and len(test) == 15 and not set(train) & set(test)
    assert set(test) == set(TEST_INSTRUCTIONS) and set(train) | set(test) == set(SINGLE.goal_space)
    assert SINGLE.desired == frozenset(train)
    assert set(SINGLE.advice_pool) == set(train)


def test_vocabulary_is_the_train_split_and_covers_test():
    train_words = {w for t in SINGLE.instructions("train") for w in words(t)}
    assert set(SINGLE.vocabulary) == train_words
    assert {w for t in SINGLE.instructions("test") for w in words(t)} <= train_words  # zero-shot: seen words only
    assert set(COMPOSE.vocabulary) == train_words | {"and"}


@pytest.mark.parametrize("language", [SINGLE, COMPOSE], ids=["single", "compose"])
def test_synonym_splits_replace_exactly_one_word(language):
    for syn, base in (("train-syn", "train"), ("test-syn", "test")):
        originals = set(language.instructions(base))
        for text in language.instructions(syn):
            canonical = language.canonical(text)
            assert canonical in originals and text != canonical
            assert text in synonym_variants(canonical, DOOM_SYNONYMS)
    if language is SINGLE:
        assert len(language.instructions("train-syn")) == 451 and len(language.instructions("test-syn")) == 133
        assert "Reach the red torch" in language.instructions("train-syn")
        assert "Go to the cranium key" in language.instructions("train-syn")


def test_composition_rule_and_counts():
    train, test = COMPOSE.instructions("train"), COMPOSE.instructions("test")
    assert (len(train), len(test)) == (1716, 1170)
    allowed = set(compositions(TRAIN_INSTRUCTIONS + TEST_INSTRUCTIONS, TRAIN_INSTRUCTIONS + TEST_INSTRUCTIONS))
    assert set(train) | set(test) == allowed and not set(train) & set(test)
    for c in train + test:
        a, b = split_composition(c)
        pa, pb = PHRASES[a], PHRASES[b]
        assert not pa.superlative and not pb.superlative and not pa.targets & pb.targets
        assert len(OBJECTS) - len(pa.targets | pb.targets) >= 3
        assert f"{b} and {a}" in allowed  # both orders
        if c in train:
            assert a in TRAIN_INSTRUCTIONS and b in TRAIN_INSTRUCTIONS
        else:
            assert a in TEST_INSTRUCTIONS or b in TEST_INSTRUCTIONS
    assert "Go to the torch and Go to the pillar" in train
    assert "Go to the blue object and Go to the torch" not in allowed  # ambiguous: a blue torch is both
    assert COMPOSE.desired == frozenset(train)
    assert not set(COMPOSE.advice_pool) & (set(test) | set(TEST_INSTRUCTIONS))


@pytest.mark.parametrize("variant", ["single", "compose"])
def test_split_files_match_the_grammar(variant):
    path = resources.files("langgoal_envs") / "data" / "splits" / f"doom-{variant}.json"
    assert json.loads(path.read_text(encoding="utf-8")) == build_splits(variant)


def test_unknown_instruction_is_a_clear_error():
    with pytest.raises(ValueError, match="Go to the purple torch"):
        SINGLE.canonical("Go to the purple torch")
    with pytest.raises(ValueError, match="variant"):
        doom_language("triple")


# -------------------------------------------------------------- satisfaction
def info(objects, reached):
    return {"objects": tuple(objects), "reached": tuple(reached)}


def test_satisfied_singletons_and_compositions():
    room = ("RedTorch", "TallGreenColumn", "YellowCard", "BlueSkull", "GreenArmor")
    assert SINGLE.satisfied("Go to the red torch", info(room, [0]))
    assert SINGLE.satisfied("Reach the red torch", info(room, [0]))  # synonyms read as their canonical form
    assert not SINGLE.satisfied("Go to the red torch", info(room, [1]))
    assert not SINGLE.satisfied("Go to the red torch", info(room, []))
    both = "Go to the torch and Go to the keycard"
    assert COMPOSE.satisfied(both, info(room, [2, 0])) and not COMPOSE.satisfied(both, info(room, [0]))
    assert not COMPOSE.satisfied(both, info(room, [0, 1]))


# ----------------------------------------------------------------- rooms
@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([5, 7]), st.sampled_from([t for t, _ in SINGLETONS]))
def test_rooms_hold_exactly_one_target(seed, n, mission):
    rng = np.random.default_rng(seed)
    classes, where = choose_objects(rng, (mission,), n)
    present = [OBJECTS[c] for c in classes]
    assert len(set(classes)) == n
    described = [i for i in range(n) if PHRASES[mission].describes(i, present)]
    assert described == where


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(COMPOSE.instructions("train") + COMPOSE.instructions("test")))
def test_composition_rooms_hold_one_target_per_part(seed, mission):
    classes, where = choose_objects(np.random.default_rng(seed), split_composition(mission), 5)
    present = [OBJECTS[c] for c in classes]
    for part, target in zip(split_composition(mission), where):
        assert [i for i in range(5) if PHRASES[part].describes(i, present)] == [target]


def test_every_superlative_has_targets_in_five_and_seven_object_rooms():
    for text, phrase in SINGLETONS:
        if phrase.superlative:
            assert superlative_targets(phrase, 5) and superlative_targets(phrase, 7), text


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(5, 384), (7, 470)]))
def test_hard_placement_keeps_things_apart_and_off_the_walls(seed, config):
    n, side = config
    positions, agent = place(np.random.default_rng(seed), "hard", n, side)
    points = [agent[:2], *positions]
    assert all(32 <= v <= side - 32 for p in points for v in p)
    assert min(np.hypot(p[0] - q[0], p[1] - q[1]) for i, p in enumerate(points) for q in points[:i]) >= 90
    assert 0 <= agent[2] < 360


def test_easy_placement_is_a_row_in_front_of_the_agent():
    positions, agent = place(np.random.default_rng(0), "easy", 5, 384)
    assert agent == (128.0, 192.0, 0.0)
    assert positions == [(256, 64), (256, 128), (256, 192), (256, 256), (256, 320)]


# ----------------------------------------------------------------- teachers
def _room(draw_seed: int, n: int) -> tuple[str, ...]:
    rng = np.random.default_rng(draw_seed)
    return tuple(OBJECT_NAMES[c] for c in rng.choice(len(OBJECTS), size=n, replace=False))


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 2), st.sampled_from(["single", "compose"]))
def test_teacher_advice_agrees_with_the_reward_rule(seed, n_reached, variant):
    language = SINGLE if variant == "single" else COMPOSE
    n_reached = min(n_reached, 1 if variant == "single" else 2)
    objects = _room(seed, 5)
    reached = tuple(int(i) for i in np.random.default_rng(seed + 1).permutation(5)[:n_reached])
    # an episode: nothing reached, then the objects one step at a time
    infos = [info(objects, reached[:k]) for k in range(len(reached) + 1)]
    final = infos[-1]
    present = language.present(final)
    advice = advise([Knowledgeable(k=None), Discouraging(k=None)], language, final, np.random.default_rng(seed))
    train = set(language.instructions("train")) | set(TRAIN_INSTRUCTIONS)
    for a in advice:
        assert a.instruction in train  # never a held-out instruction
        rewards = language.instruction_reward(a.instruction, infos)
        assert rewards.sum() == a.reward  # positive earns exactly 1, negative 0
        parts = language.parts(a.instruction)
        if a.reward == 0:  # B.5: describes an unreached object, never a reached one
            assert not any(PHRASES[p].describes(r, present) for p in parts for r in reached)
            assert all(any(PHRASES[p].describes(j, present) for j in range(5) if j not in reached) for p in parts)
    positives = [a for a in advice if a.reward == 1]
    if not reached:
        assert not positives
    if len(reached) == 2:  # compositions of two different instructions, one per reached object
        assert positives and all(len(language.parts(a.instruction)) == 2 for a in positives)
        for a in positives:
            p, q = language.parts(a.instruction)
            assert p != q
    elif reached:
        assert positives and all(len(language.parts(a.instruction)) == 1 for a in positives)
    # the reached object is always described by some train instruction
    assert bool(positives) == bool(reached)


def test_actrce_group_gives_one_of_each():
    objects = ("RedTorch", "TallGreenColumn", "YellowCard", "BlueSkull", "GreenArmor")
    advice = advise(ACTRCE, SINGLE, info(objects, [0]), np.random.default_rng(0))
    assert [a.reward for a in advice] == [1.0, 0.0]
    assert PHRASES[advice[0].instruction].describes(0, SINGLE.present(info(objects, [0])))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 2))
def test_teacher_kinds_on_the_composition_language(seed, n_reached):
    from langgoal_envs.teachers import Optimistic, Pessimistic

    objects = _room(seed, 5)
    final = info(objects, tuple(range(n_reached)))
    knowledgeable = set(COMPOSE.achieved(final))
    optimistic = {a.instruction for a in Optimistic(k=None).advise(COMPOSE, final, np.random.default_rng(0))}
    pessimistic = {a.instruction for a in Pessimistic(k=None).advise(COMPOSE, final, np.random.default_rng(0))}
    assert optimistic | pessimistic == knowledgeable and not optimistic & pessimistic
    assert optimistic <= COMPOSE.desired and not pessimistic & COMPOSE.desired
    # with two objects reached the positive advice is a train composition (desired); with one, a singleton
    assert (n_reached == 2) == bool(optimistic) or not knowledgeable
    one = Knowledgeable(k=1).advise(COMPOSE, final, np.random.default_rng(seed))
    assert len(one) == min(1, len(knowledgeable))


def _two_stage(language, candidates, final, achieved, rng):
    """Appendix B.5 written out: an object (or ordered pair) first, then an instruction about it."""
    import itertools

    objects = language.present(final)
    reached = list(final["reached"])
    pool = reached if achieved else [j for j in range(len(objects)) if j not in reached]
    m = 2 if language.variant == "compose" and len(reached) >= 2 else 1
    options = []
    for chosen in itertools.permutations(pool, m):
        about = [g for g in candidates if len(language.parts(g)) == m
                 and all(PHRASES[p].describes(o, objects) for p, o in zip(language.parts(g), chosen))]
        if about:
            options.append(about)
    about = options[rng.integers(len(options))]
    return about[rng.integers(len(about))]


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 2), st.sampled_from(["single", "compose"]), st.booleans())
def test_teachers_draw_the_object_first_as_in_appendix_b5(seed, n_reached, variant, achieved):
    language = SINGLE if variant == "single" else COMPOSE
    n_reached = min(n_reached, 1 if variant == "single" else 2)
    if achieved and n_reached == 0:
        n_reached = 1
    final = info(_room(seed, 5), tuple(range(n_reached)))
    candidates = language.achieved(final) if achieved else language.unachieved(final)
    weights = language.advice_weights(candidates, final, achieved)
    assert weights.shape == (len(candidates),) and abs(weights.sum() - 1) < 1e-9 and (weights > 0).all()
    teacher = Knowledgeable() if achieved else Discouraging()
    rng, reference_rng, n = np.random.default_rng(seed), np.random.default_rng(seed + 1), 3000
    drawn = [teacher.advise(language, final, rng)[0].instruction for _ in range(n)]
    reference = [_two_stage(language, candidates, final, achieved, reference_rng) for _ in range(n)]
    for g, w in zip(candidates, weights):
        # the teacher's draws and the written-out two-stage draws both follow the weights (4.5 sigma)
        tolerance = 4.5 * np.sqrt(w * (1 - w) / n) + 1e-9
        assert abs(drawn.count(g) / n - w) <= tolerance
        assert abs(reference.count(g) / n - w) <= tolerance


def test_an_object_few_instructions_describe_is_spoken_of_as_often():
    # unreached: a red torch (many instructions describe it) and a skull key (a few)
    objects = ("RedTorch", "BlueSkull", "GreenArmor", "TallGreenColumn", "YellowCard")
    final = info(objects, [2, 3, 4])
    candidates = SINGLE.unachieved(final)
    weights = dict(zip(candidates, SINGLE.advice_weights(candidates, final, achieved=False)))
    present = SINGLE.present(final)
    mass = {j: sum(w for g, w in weights.items() if PHRASES[g].describes(j, present)) for j in (0, 1)}
    assert mass[0] == pytest.approx(0.5) and mass[1] == pytest.approx(0.5)
    many = [g for g in candidates if PHRASES[g].describes(0, present)]
    few = [g for g in candidates if PHRASES[g].describes(1, present)]
    assert len(many) > len(few)  # so a uniform draw over the candidates would favour the torch
