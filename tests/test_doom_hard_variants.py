"""Issue 27's Doom-Hard variants: what the agent saw (``info["seen"]``), the seen-only discouraging teacher
(``actrce-seen``), the group without negative advice (``knowledgeable``) and the advice-only replay mix
(``stored_copies="advice"``).

Doom episodes here are a few hundred frames of random play; the DQN runs are tiny KGW-Single runs
without learning (their buffers are what is checked), as in ``test_baselines.py``.
"""

from __future__ import annotations

import importlib.util
import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import langgoal_envs  # noqa: F401
from langgoal_baselines import cli, dqn
from langgoal_baselines.buffer import unpacked
from langgoal_baselines.checkpoints import load_checkpoint, save_checkpoint
from langgoal_baselines.dqn import Config, train
from langgoal_baselines.algorithms import ALGORITHMS, algo_choices
from langgoal_baselines.submit import changed_settings, settings_flags
from langgoal_envs.relabel import Episode, relabel
from langgoal_envs.teachers import (ACTRCE, ACTRCE_SEEN, KNOWLEDGEABLE, Discouraging, Knowledgeable, SeenDiscouraging,
                                    teacher_group)

HARD = "LangGoal/Doom-Hard-v0"
SINGLE = "LangGoal/KGW-Single-v0"
needs_vizdoom = pytest.mark.skipif(importlib.util.find_spec("vizdoom") is None, reason="vizdoom not installed")
NO_LEARNING = dict(total_frames=1_000, learning_starts=10**9, buffer_size=20_000, eval_every=10**9, eval_episodes=16,
                   log_every=1_000, checkpoint_every=10**9, batch_size=32, threads=1)


# ------------------------------------------------------------------ what the agent saw
def test_in_view_is_the_16_9_field_of_view_against_the_sprite_s_width():
    from langgoal_envs.doom.view import in_view

    east = (100.0, 100.0, 0.0)
    # ahead; behind; at depth 50 a sprite of half-width 6.7 shows up to a lateral offset of 4/3 * 50 + 6.7 = 73.4
    objects = [(300.0, 100.0, 6.7), (0.0, 100.0, 6.7), (150.0, 170.0, 6.7), (150.0, 30.0, 6.7), (150.0, 176.0, 6.7)]
    assert in_view(east, objects) == [0, 2, 3]
    assert in_view((100.0, 100.0, 180.0), objects) == [1]  # facing west
    assert in_view((100.0, 100.0, 90.0), [(100.0, 300.0, 6.7), (300.0, 100.0, 6.7)]) == [0]  # north: +y
    assert in_view(east, [(150.0, 176.0, 20.0)]) == [0]  # a wider sprite shows further out


@needs_vizdoom
def test_seen_is_what_the_labels_buffer_shows():
    """``info["seen"]`` against the engine's own account of each object's pixels, over ~300 random frames.

    The env's engine is swapped for one with the labels buffer on (same room, same actions, same frames).
    Every object the labels show is in ``seen`` from that step on; ``seen`` may hold an object another one
    hid (the geometry ignores objects in front), rarely: the episode sets agree in most episodes.
    """
    from langgoal_envs.doom.game import DoomEngine
    from langgoal_envs.doom.objects import OBJECTS

    env = gym.make(HARD).unwrapped
    env._engine.close()
    env._engine = DoomEngine(env.room_side, env._mode_w, env._mode_h, labels=True)
    rng = np.random.default_rng(0)
    equal = episodes = 12
    try:
        for e in range(episodes):
            _, info = env.reset(seed=100 + e)
            names = [OBJECTS[c].engine_name for c in env.room.objects]
            labelled: set[int] = set()
            done = False
            while True:
                labelled |= {names.index(lab.object_name) for lab in env.engine.game.get_state().labels}
                assert labelled <= set(info["seen"]), (labelled, info)
                assert len(set(info["seen"])) == len(info["seen"])  # each object once, in the order first seen
                if done:
                    break
                _, _, terminated, truncated, info = env.step(int(rng.integers(3)))
                done = terminated or truncated
            equal -= labelled != set(info["seen"])
    finally:
        env.close()
    assert equal >= episodes - 2


@needs_vizdoom
def test_the_batched_env_carries_seen_like_the_single_env():
    vec = gym.make_vec(HARD, num_envs=2, vectorization_mode="vector_entry_point")
    single = gym.make(HARD)
    try:
        _, infos = vec.reset(seed=5)
        _, info = single.reset(seed=6)  # sub-env 1 of a reset with seed 5
        assert infos["seen"][1] == info["seen"] and infos["_seen"].all()
        for a in (0, 0, 2, 1):
            _, _, _, _, infos = vec.step(np.array([a, a]))
            _, _, _, _, info = single.step(a)
        assert infos["seen"][1] == info["seen"]
    finally:
        vec.close()
        single.close()


# ------------------------------------------------------------------ the seen-only teacher
def _random_episodes(n: int, seed: int = 0) -> list[Episode]:
    env = gym.make(HARD)
    rng = np.random.default_rng(seed)
    out = []
    try:
        for e in range(n):
            obs, _ = env.reset(seed=seed * 1000 + e)
            episode = Episode(observations=[obs])
            while not episode.done:
                a = int(rng.integers(3))
                obs, reward, terminated, truncated, info = env.step(a)
                episode.add(a, obs, reward, terminated, truncated, info)
            out.append(episode)
    finally:
        env.close()
    return out


@needs_vizdoom
def test_seen_only_advice_names_only_seen_unreached_objects_and_all_of_them():
    from langgoal_envs.doom.language import PHRASES, doom_language

    language = doom_language("single")
    episodes = _random_episodes(10)
    assert sum(len(e) for e in episodes) >= 150
    pruned = 0
    for e in episodes:
        final = e.infos[-1]
        present = language.present(final)
        seen, reached = set(final["seen"]), set(final["reached"])

        def about(g: str) -> set[int]:
            return {j for j in range(len(present)) if PHRASES[g].describes(j, present)}

        everything = Discouraging(k=None).candidates(language, final)
        kept = SeenDiscouraging(k=None).candidates(language, final)
        # exactly the plain teacher's candidates whose every described object was seen and not reached
        assert kept == [g for g in everything if about(g) <= seen - reached]
        pruned += len(everything) - len(kept)
        for draw in range(20):  # the two-stage draw: only ever about a seen, unreached object; reward 0 throughout
            for advice in SeenDiscouraging().advise(language, final, np.random.default_rng(draw)):
                assert advice.reward == 0.0 and about(advice.instruction)
                assert about(advice.instruction) <= seen - reached
        for goal in relabel(e, language, ACTRCE_SEEN, np.random.default_rng(1)):  # the env's reward rule agrees
            assert goal.rewards.sum() == goal.advice.reward
    assert pruned > 0  # random play leaves objects unseen, so the variant differs from the paper's teacher


def test_seen_only_advice_on_hand_made_infos():
    from langgoal_envs.doom.language import doom_language

    language = doom_language("single")
    room = ("RedTorch", "TallGreenColumn", "YellowCard", "BlueSkull", "GreenArmor")
    final = {"objects": room, "reached": (0,), "seen": (0, 1, 2, 3, 4)}
    assert language.unachieved(final, seen_only=True) == language.unachieved(final)  # all seen: the paper's teacher
    assert language.unachieved({**final, "seen": (0,)}, seen_only=True) == []  # only the reached object seen
    only_card = language.unachieved({**final, "seen": (0, 2)}, seen_only=True)
    assert "Go to the yellow keycard" in only_card and "Go to the keycard" in only_card
    assert "Go to the pillar" not in only_card and "Go to the smallest object" not in only_card  # the skull key, unseen
    with pytest.raises(ValueError, match=r"seen_only needs info\['seen'\]"):
        language.unachieved({"objects": room, "reached": ()}, seen_only=True)


def test_seen_only_teacher_refuses_a_family_that_does_not_record_what_was_seen():
    env = gym.make(SINGLE)
    env.reset(seed=0)
    _, _, _, _, info = env.step(0)
    with pytest.raises(ValueError, match="do not record what the agent saw"):
        SeenDiscouraging().advise(env.unwrapped.language, info, np.random.default_rng(0))
    env.close()


def test_the_actrce_seen_group_is_named_and_trained_like_the_others():
    assert [type(t) for t in teacher_group("actrce-seen")] == [Knowledgeable, SeenDiscouraging]
    assert "actrce-seen" in algo_choices()  # the group's run label, as --algo
    every = dqn.advice_teachers(Config(algo="actrce-seen", discouraging_k=0))
    assert [type(t) for t in every] == [Knowledgeable, SeenDiscouraging] and every[1].k is None
    assert ALGORITHMS["dqn"].display_name("actrce-seen") == "ACTRCE-seen DQN"
    cfg = cli.run_config(cli.parser("actrce-seen").parse_args(["--env", HARD, "--algo", "actrce-seen"]))
    assert (cfg.algo, cfg.teachers, cfg.label) == ("dqn", "actrce-seen", "actrce-seen")
    assert cfg.buffer_size == 20_000  # the hard preset, as for actrce
    split = cli.run_config(cli.parser("dqn").parse_args(["--env", HARD, "--algo", "dqn", "--teachers", "actrce-seen"]))
    assert split == cfg



@needs_vizdoom
def test_the_knowledgeable_group_is_actrce_without_its_negative_advice():
    """Same episodes, same draws: ``knowledgeable`` relabels with exactly ACTRCE's reward-1 copies, and no other."""
    from langgoal_envs.doom.language import doom_language

    language = doom_language("single")
    positives = 0
    for e in _random_episodes(10, seed=1):
        mine = relabel(e, language, KNOWLEDGEABLE, np.random.default_rng(7))
        theirs = relabel(e, language, ACTRCE, np.random.default_rng(7))  # the knowledgeable teacher draws first
        assert [g.advice for g in mine] == [g.advice for g in theirs if g.advice.reward == 1.0]
        assert all(g.advice.reward == 1.0 and g.rewards.sum() == 1.0 for g in mine)
        assert bool(mine) == bool(e.infos[-1]["reached"])  # advice exactly when an object was reached
        positives += len(mine)
    assert positives > 0


def test_the_knowledgeable_group_is_named_and_trained_like_the_others():
    assert [type(t) for t in teacher_group("knowledgeable")] == [Knowledgeable]
    assert "knowledgeable" in algo_choices()
    assert [type(t) for t in dqn.advice_teachers(Config(algo="knowledgeable"))] == [Knowledgeable]
    assert ALGORITHMS["dqn"].display_name("knowledgeable") == "Knowledgeable-DQN"
    cfg = cli.run_config(cli.parser("knowledgeable").parse_args(["--env", HARD, "--algo", "knowledgeable"]))
    assert (cfg.algo, cfg.teachers, cfg.label, cfg.buffer_size) == ("dqn", "knowledgeable", "knowledgeable", 20_000)

# ------------------------------------------------------------------ advice-only replay
def _episodes(buf: dict) -> list[slice]:
    starts = list(np.flatnonzero(buf["start"][: buf["size"]])) + [buf["size"]]
    return [slice(a, b) for a, b in zip(starts[:-1], starts[1:])]


def _stored(run) -> tuple[dict, list[str]]:
    state = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False)
    buf = unpacked(state["buffer"])
    assert buf["added"] == buf["size"], "the test needs a buffer that never wrapped"
    return buf, state["instructions"]


def test_advice_only_stores_the_advice_copies_and_no_played_copy(tmp_path):
    """Same seed, no learning: the advice-only buffer is the default buffer without each episode's first copy."""
    both = train(Config(env_id=SINGLE, algo="actrce", **NO_LEARNING), tmp_path / "all", progress=False)
    advice = train(Config(env_id=SINGLE, algo="actrce", stored_copies="advice", **NO_LEARNING), tmp_path / "advice",
                   progress=False)
    assert advice["episodes"] == both["episodes"] and advice["advice_episodes"] == both["advice_episodes"] > 0
    full, strings = _stored(tmp_path / "all")
    kept, kept_strings = _stored(tmp_path / "advice")
    assert kept_strings == strings
    copies = _episodes(full)
    per_episode = 1 + both["advice_episodes"] // both["episodes"]
    assert per_episode == 3 and len(copies) == per_episode * both["episodes"]  # played + knowledgeable + discouraging
    advice_copies = [s for i, s in enumerate(copies) if i % per_episode]
    assert len(_episodes(kept)) == len(advice_copies) == both["advice_episodes"]
    rows = np.concatenate([np.arange(s.start, s.stop) for s in advice_copies])
    assert kept["size"] == len(rows)
    for key in ("action", "reward", "terminated", "mission", "start"):
        assert np.array_equal(kept[key][: kept["size"]], full[key][rows]), key
    assert np.array_equal(kept["obs"]["image"][: kept["size"]], full["obs"]["image"][rows])


def test_advice_only_is_a_flag_named_in_the_entry_and_refused_where_nothing_would_be_stored(tmp_path, capsys):
    args = cli.parser("actrce").parse_args(["--env", HARD, "--stored-copies", "advice"])
    assert cli.run_config(args).stored_copies == "advice"
    assert cli.run_config(cli.parser("actrce").parse_args(["--env", HARD])).stored_copies == "all"
    with pytest.raises(SystemExit):
        cli.parser("actrce").parse_args(["--stored-copies", "played"])
    assert "invalid choice: 'played'" in capsys.readouterr().err
    assert cli.main(["--algo", "dqn", "--stored-copies", "advice", "--run-dir", str(tmp_path / "x")]) == 2
    assert "stored_copies='advice' with algo='dqn'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="advice_fraction=0.1"):
        Config(stored_copies="advice", advice_fraction=0.1)
    with pytest.raises(ValueError, match=r"stored_copies='some'; choose one of \('all', 'advice'\)"):
        Config(stored_copies="some")
    from dataclasses import asdict

    changed = changed_settings(asdict(dqn.Config.for_env(HARD, algo="actrce", stored_copies="advice", frame="60x108")))
    assert changed == {"stored_copies": "advice"} and settings_flags(changed) == "--stored-copies advice"
    words = Config.in_name()["stored_copies"]
    assert words.format("advice") == "no played copy"
    # the entry name as submit_runs writes it fits the submission format's 64 characters
    assert len(f"{ALGORITHMS['dqn'].display_name('actrce')} (gru, Doom-Hard7-v0, {words}, 60x108 frames)") <= 64
    assert changed_settings(asdict(dqn.Config.for_env(HARD, algo="actrce", stored_copies="all"))) == {}


def test_a_run_from_before_the_option_loads_and_resumes(tmp_path):
    """A config.json and checkpoint without ``stored_copies`` (every run before it) resume as they ran: all copies."""
    run = tmp_path / "old"
    common = ["--env", SINGLE, "--algo", "actrce", "--run-dir", str(run), "--no-progress", "--no-submission",
              "--learning-starts", "500", "--eval-episodes", "16", "--eval-every", "1000000", "--threads", "1"]
    assert cli.main([*common, "--frames", "600"]) == 0
    for name in ("checkpoint.pt", "light.pt"):
        state = load_checkpoint(run / name)
        del state["config"]["stored_copies"]
        save_checkpoint(state, run / name)
    saved = json.loads((run / "config.json").read_text())
    del saved["stored_copies"]
    (run / "config.json").write_text(json.dumps(saved, indent=1))
    assert Config.from_saved(saved).stored_copies == "all"
    before = load_checkpoint(run / "checkpoint.pt")["counters"]["episodes"]
    assert cli.main(["--run-dir", str(run), "--resume", "--frames", "1200", "--no-progress", "--no-submission"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] >= 1200 and summary["episodes"] > before
    assert json.loads((run / "config.json").read_text())["stored_copies"] == "all"
    buf, _ = _stored(run)
    assert len(_episodes(buf)) == summary["episodes"] + summary["advice_episodes"]  # the played copies are still stored


@needs_vizdoom
def test_the_advice_survey_counts_what_each_group_says_of_unseen_objects():
    from langgoal_envs.doom.advice_survey import survey

    out = survey(HARD, episodes=6, seed=3, labels=True)
    plain, seen = out["groups"]["actrce"], out["groups"]["actrce-seen"]
    assert plain["negative_per_episode"] == 1.0  # a 5-object room always leaves an unreached object to name
    assert seen["negative_naming_unseen"] in (0.0, None) and seen["negative_per_episode"] <= 1.0
    assert plain["positive_per_episode"] == seen["positive_per_episode"] == out["reached_share"]  # the same teacher
    assert 0.0 <= plain["negative_only_unseen"] <= plain["negative_naming_unseen"] <= 1.0
    with pytest.raises(ValueError, match="not a Doom room"):
        survey(SINGLE, episodes=1)


@needs_vizdoom
def test_without_negative_advice_reaching_an_object_pays_in_more_of_the_stored_copies():
    """A reached object ends the played copy (reward 1 only at the target), one knowledgeable copy (1) and, under
    ACTRCE, one discouraging copy (0): the rewarded share is (wins + n) / 2n without negative advice, / 3n with it."""
    from langgoal_envs.doom.advice_survey import survey

    out = survey(HARD, episodes=8, seed=3, groups=("actrce", "knowledgeable"))
    plain, alone = out["groups"]["actrce"], out["groups"]["knowledgeable"]
    assert out["reached_share"] > 0 and alone["negative_per_episode"] == 0.0
    assert alone["positive_per_episode"] == plain["positive_per_episode"] == out["reached_share"]
    assert 0.5 <= alone["reached_copies_rewarded"] <= 1.0
    assert alone["reached_copies_rewarded"] == pytest.approx(1.5 * plain["reached_copies_rewarded"], abs=1e-3)
