"""``langgoal-analyze embeddings``: planted structure is found, random structure is not, the command runs end to end."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("sklearn")

import torch  # noqa: E402

import langgoal_envs  # noqa: E402,F401
from langgoal_baselines import analysis  # noqa: E402
from langgoal_baselines.agent import QAgent, build_network  # noqa: E402

DOOM = "LangGoal/Doom-Easy-v0"


def language_of(env_id: str):
    env = gym.make(env_id)
    try:
        return env.unwrapped.language
    finally:
        env.close()


class PlantedAgent:
    """A goal encoder whose embeddings are known: attribute prototypes summed (``planted``) or i.i.d. noise.

    Synonyms get their canonical form's vector plus a little noise (planted) or a fresh random vector.
    """

    def __init__(self, language, planted: bool, seed: int = 0, dim: int = 64) -> None:
        self.language, self.planted, self.dim = language, planted, dim
        self.rng = np.random.default_rng(seed)
        self.prototypes: dict[tuple[str, str], np.ndarray] = {}
        self.vectors: dict[str, np.ndarray] = {}

    def _prototype(self, attribute: str, value: str) -> np.ndarray:
        key = (attribute, value)
        if key not in self.prototypes:
            self.prototypes[key] = self.rng.normal(size=self.dim)
        return self.prototypes[key]

    def _vector(self, instruction: str) -> np.ndarray:
        canonical = self.language.canonical(instruction)
        if instruction not in self.vectors:
            if not self.planted:
                self.vectors[instruction] = self.rng.normal(size=self.dim)
            elif canonical != instruction:
                self.vectors[instruction] = self._vector(canonical) + 0.05 * self.rng.normal(size=self.dim)
            else:
                attrs = analysis.instruction_attributes(self.language, instruction)
                v = 0.3 * self.rng.normal(size=self.dim)
                for name in analysis.ATTRIBUTES:
                    for value in attrs[name]:
                        v = v + self._prototype(name, value)
                self.vectors[instruction] = v
        return self.vectors[instruction]

    def goal_embedding(self, instructions):
        return np.stack([self._vector(t) for t in instructions])


def test_planted_structure_is_found_and_random_structure_is_not():
    language = language_of(DOOM)
    config = analysis.Config(permutations=500, seed=0)
    held = [t for t in language.instructions("test")]
    planted = analysis.analyze(PlantedAgent(language, planted=True), DOOM, config,
                               success={t: 0.0 for t in held})
    noise = analysis.analyze(PlantedAgent(language, planted=False), DOOM, config)
    assert len(planted["instructions"]) == 70  # the paper's single-target instructions
    for name in ("object", "colour", "size"):
        found, chance = planted["attributes"][name], noise["attributes"][name]
        assert found["ratio"] < 0.8 and found["p_value"] < 0.01, (name, found)
        assert 0.9 < chance["ratio"] < 1.1 and chance["p_value"] > 0.05, (name, chance)
    assert planted["synonyms"]["recall@1"] == 1.0 and planted["synonyms"]["recall@1_p_value"] < 0.01
    assert noise["synonyms"]["recall@1"] < 0.1 and noise["synonyms"]["recall@5_p_value"] > 0.05
    assert planted["synonyms"]["synonyms"] == len(set(language.instructions("train-syn") + language.instructions("test-syn")))
    # constant success over the held-out instructions: no correlation to report
    assert planted["zero_shot"]["applicable"] is False and "same for every" in planted["zero_shot"]["reason"]


def test_distance_matrix_is_normalised_and_grouped_by_object_then_colour_then_size():
    language = language_of(DOOM)
    result = analysis.analyze(PlantedAgent(language, planted=True), DOOM, analysis.Config(permutations=10))
    d = np.asarray(result["distance"])
    assert d.shape == (70, 70) and d.max() == pytest.approx(1.0) and np.allclose(np.diag(d), 0) and np.allclose(d, d.T)
    keys = [(",".join(a["object"]), ",".join(a["colour"]) or "-", ",".join(a["size"]) or "-") for a in result["attributes_of"]]
    assert keys == sorted(keys)
    assert result["instructions"][0] == "Go to the armor"  # 'armor' sorts first, no colour named first


def test_zero_shot_predictivity_on_planted_success():
    rng = np.random.default_rng(0)
    distance = np.linspace(0.1, 0.9, 15)
    monotone = analysis.zero_shot_predictivity(distance, 1.0 - distance, rng, 2000)
    assert monotone["spearman"] == pytest.approx(-1.0) and monotone["p_value"] < 0.01 and not monotone["exact"]
    shuffled = analysis.zero_shot_predictivity(distance, rng.permutation(distance), rng, 2000)
    assert abs(shuffled["spearman"]) < 0.5 and shuffled["p_value"] > 0.05
    exact = analysis.zero_shot_predictivity([0.1, 0.2, 0.3, 0.4], [0.9, 0.8, 0.7, 0.6], rng, 1000)
    assert exact["exact"] and exact["p_value"] == pytest.approx(2 / 24)  # the two perfectly monotone orders of 24
    assert analysis.zero_shot_predictivity([0.1, 0.2], [1, 0], rng, 10)["applicable"] is False


def test_correlation_distance_of_known_vectors():
    x = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.1], [3.0, 2.0, 1.0], [5.0, 5.0, 5.0]])
    d = analysis.correlation_distance(x)
    assert d[0, 1] == pytest.approx(1 - np.corrcoef(x[0], x[1])[0, 1])
    assert d[0, 2] == pytest.approx(2.0)  # perfectly anti-correlated
    assert d[0, 3] == pytest.approx(1.0)  # a constant vector correlates with nothing
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        analysis.correlation_distance(np.ones(3))


def test_one_hot_agent_has_no_synonym_score_and_bad_agents_are_named():
    env_id = "LangGoal/KGW-Single-v0"
    net, table = build_network(env_id, "onehot")
    result = analysis.analyze(QAgent(net, table), env_id, analysis.Config(permutations=50))
    assert result["dim"] > 0 and len(result["instructions"]) == 8
    assert result["synonyms"]["applicable"] is False and "UnseenInstructionError" in result["synonyms"]["reason"]
    with pytest.raises(TypeError, match="has no goal_embedding"):
        analysis.goal_embeddings(object(), ["Reach red goal"])

    class Wrong:
        def goal_embedding(self, instructions):
            return np.zeros(len(instructions))

    with pytest.raises(ValueError, match=r"shape \(2,\) for 2 instructions"):
        analysis.goal_embeddings(Wrong(), ["Reach red goal", "Reach blue goal"])


def test_command_end_to_end_on_a_shipped_checkpoint(tmp_path, capsys):
    submission = "leaderboard/submissions/actrce-dqn-gru-kgw-compose-v0.json"
    out = tmp_path / "analysis"
    code = analysis.main(["embeddings", "--agent", "actrce-dqn", "--env", "LangGoal/KGW-Compose-v0", "--out", str(out),
                          "--submission", submission, "--permutations", "200"])
    assert code == 0 and "wrote" in capsys.readouterr().out
    result = json.loads((out / "embeddings.json").read_text())
    assert len(result["instructions"]) == 38 and set(result["attributes"]) == {"object", "colour", "connective"}
    assert result["zero_shot"]["applicable"] and result["zero_shot"]["held_out"] == 4 and result["zero_shot"]["exact"]
    assert 0 < result["synonyms"]["recall@5"] <= 1
    for name in ("distance", "tsne"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert ET.parse(out / f"{name}.svg").getroot().tag.endswith("svg")
    with pytest.raises(SystemExit):
        analysis.main(["embeddings", "--agent", "actrce-dqn", "--env", "LangGoal/Nope-v0", "--out", str(out)])
    assert "unknown env 'LangGoal/Nope-v0'" in capsys.readouterr().err


def test_attach_adds_a_validated_block_that_the_page_shows(tmp_path):
    import shutil

    from langgoal_envs.evaluation import submission
    from langgoal_envs.leaderboard import site

    entry = tmp_path / "mine.json"
    stored = submission.load("leaderboard/submissions/actrce-dqn-gru-kgw-single-v0.json")
    stored.pop("goal_embeddings", None)  # the stored entry carries its analysis: start from the bare submission
    entry.write_text(json.dumps(stored))
    env_id = "LangGoal/KGW-Single-v0"
    agent = analysis.load_analysed_agent("actrce-dqn", env_id, 0)
    result = analysis.analyze(agent, env_id, analysis.Config(permutations=100))
    block = analysis.submission_block(result, 0)
    assert block["zero_shot_spearman"] is None and block["synonym_recall_at_1"] is not None  # KGW-Single holds none out
    analysis.attach(entry, env_id, block)
    data = submission.load(entry)
    submission.validate(data)
    assert data["goal_embeddings"][env_id] == [block]
    with pytest.raises(ValueError, match="already holds a goal-embedding analysis"):
        analysis.attach(entry, env_id, block)
    for bad, field in [({**block, "training_seed": 7}, "training_seed"),
                       ({**block, "attributes": {"shape": {"ratio": 1.0, "p_value": 0.5}}}, "attributes"),
                       ({**block, "attributes": {"object": {"ratio": 1.0, "p_value": 0.0}}}, "p_value"),
                       ({**block, "zero_shot_spearman": 1.5}, "zero_shot_spearman")]:
        with pytest.raises(submission.SubmissionError, match=field):
            submission.validate({**data, "goal_embeddings": {env_id: [bad]}})
    with pytest.raises(submission.SubmissionError, match="not an env of the results"):
        submission.validate({**data, "goal_embeddings": {"LangGoal/KGW-Compose-v0": [block]}})

    board = tmp_path / "board"
    (board / "submissions").mkdir(parents=True)
    shutil.copy(entry, board / "submissions" / "mine.json")
    page = site.build(board).read_text()
    assert '<section id="goal-embeddings">' in page and "Synonyms R@1 / R@5" in page
    assert f"{block['attributes']['object']['ratio']:.2f}" in page


def test_activity_finds_a_dead_layer_and_a_blind_net():
    """A live net's scores change with the frame; kill one conv layer (its ReLU never passes) and they do not."""
    from langgoal_baselines.activity import activity, report
    from langgoal_baselines.agent import actrce_dqn
    from langgoal_baselines.analysis import main

    agent = actrce_dqn("LangGoal/KGW-Single-v0")
    alive = activity(agent, "LangGoal/KGW-Single-v0", frames=8)
    assert all(layer["active_units"] > 0 for layer in alive["layers"]) and alive["score_spread"] > 0.01
    assert sum(alive["greedy"]) == 8 and len(alive["greedy"]) == 4
    last = [m for m in agent.net.modules() if isinstance(m, torch.nn.Conv2d)][-1]
    with torch.no_grad():
        last.bias.fill_(-1e4)
    dead = activity(agent, "LangGoal/KGW-Single-v0", frames=8)
    by_name = {layer["layer"]: layer for layer in dead["layers"]}
    assert by_name["convs.6"]["active_units"] == 0 and by_name["convs.0"] == alive["layers"][0]
    assert dead["score_spread"] == 0.0 and max(dead["greedy"]) == 8
    assert "convs.6" in report(dead) and "0 / 128" in report(dead)
    with pytest.raises(ValueError, match="frames=1; it must be an int >= 2"):
        activity(agent, "LangGoal/KGW-Single-v0", frames=1)
    with pytest.raises(SystemExit):
        main(["activity", "--agent", "actrce-dqn", "--env", "LangGoal/KGW-Single-v0", "--frames", "1"])


def test_activity_command_writes_its_numbers(tmp_path, capsys):
    from langgoal_baselines.analysis import main

    out = tmp_path / "activity.json"
    assert main(["activity", "--agent", "actrce-dqn", "--env", "LangGoal/KGW-Single-v0", "--frames", "4", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["frames"] == 4 and data["layers"][0]["layer"] == "convs.0"
    assert "action scores' spread across frames" in capsys.readouterr().out


def test_behaviour_counts_what_the_agent_did(tmp_path, capsys):
    """langgoal-analyze behaviour: the counts add up to the episodes played, and a second run never overwrites."""
    from langgoal_baselines.analysis import main
    from langgoal_baselines.behaviour import behaviour

    from langgoal_envs.agents import RandomAgent

    env = gym.make("LangGoal/KGW-Single-v0")
    result = behaviour(RandomAgent(env.action_space), "LangGoal/KGW-Single-v0", episodes=6, seed=3)
    assert set(result["action_share"]) == {"up", "down", "left", "right"}
    assert abs(sum(result["action_share"].values()) - 1) < 1e-9
    assert sum(result["action_counts"].values()) == round(result["mean_length"] * 6)
    assert result["objects_reached"] is None  # a KGW info has no "reached"
    assert result["target"] is None  # nor a room with a target in view or not
    assert result["turn_reversals"] is None  # nor turns
    assert result["action_gap"] is None  # a random agent has no scores

    class Scored:  # always the same scores: the gap is theirs
        last_scores = np.array([[0.5, 0.3, 0.1, 0.0]])

        def act(self, obs):
            return 0

    scored = behaviour(Scored(), "LangGoal/KGW-Single-v0", episodes=2, seed=3)
    assert scored["action_gap"] == pytest.approx(0.2) and scored["relative_gap"] == pytest.approx(0.4)
    out = tmp_path / "behaviour.json"
    assert main(["behaviour", "--agent", "actrce-dqn", "--env", "LangGoal/KGW-Single-v0", "--episodes", "5",
                 "--out", str(out)]) == 0
    shipped = json.loads(out.read_text())
    assert shipped["episodes"] == 5 and "actions: up " in capsys.readouterr().out
    assert shipped["action_gap"] >= 0  # the shipped Q-agent keeps its scores
    for argv, says in ((["--out", str(out)], "exists; behaviour never overwrites it"), (["--episodes", "0"], "must be >= 1")):
        with pytest.raises(SystemExit):
            main(["behaviour", "--agent", "actrce-dqn", "--env", "LangGoal/KGW-Single-v0", *argv])
        assert says in capsys.readouterr().err


def test_behaviour_splits_a_single_target_doom_room_by_where_the_target_was(monkeypatch):
    """Doom-Hard: episodes by target in view at the start / brought into view / never seen, their successes counted."""
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    from langgoal_baselines.behaviour import behaviour, report

    class Turner:  # turns left on every step: never reaches an object, sweeps the room with its view
        def act(self, obs):
            return 0

    class Walker:  # forward on every step
        def act(self, obs):
            return 2

    class Ditherer:  # left, right, left, ... from each episode's start
        def reset(self):
            self.last = 1

        def act(self, obs):
            self.last = 1 - self.last
            return self.last

    env, episodes, seed = "LangGoal/Doom-Hard-v0", 8, 40
    check = gym.make(env, instructions="train")
    try:  # the independent count: the reset's own info, with the behaviour's reset seeds
        at_start = 0
        for k in range(episodes):
            seen = check.reset(seed=seed + k)[1]["seen"]
            at_start += check.unwrapped.room.targets[0] in seen
    finally:
        check.close()
    turned = behaviour(Turner(), env, episodes=episodes, seed=seed)
    t = turned["target"]
    assert t["in_view"] == at_start and t["in_view"] + t["found"] + t["never_seen"] == episodes
    assert turned["success"] == 0 and t["in_view_success"] == t["found_success"] == t["never_seen_success"] == 0
    assert t["in_view_wrong"] == t["found_wrong"] == t["never_seen_wrong"] == 0  # it never reaches an object
    assert t["found"] > 0  # turning brings an out-of-view target into view
    walking = behaviour(Walker(), env, episodes=episodes, seed=seed)
    walked = walking["target"]
    assert walked["in_view"] == at_start  # the split is the room's, not the agent's
    groups = ("in_view", "found", "never_seen")
    assert sum(walked[g + "_success"] for g in groups) == round(walking["success"] * episodes)
    assert sum(walked[g + "_wrong"] for g in groups) + round(walking["success"] * episodes) == sum(
        n * int(c) for c, n in walking["objects_reached"].items())  # one object ends a Hard episode
    assert "the target in view at the start: " in report(turned)
    assert turned["turn_reversals"] == walking["turn_reversals"] == 0
    dithered = behaviour(Ditherer(), env, episodes=2, seed=seed)
    assert dithered["mean_length"] == 30 and dithered["turn_reversals"] == 29 / 30  # all but each episode's first step
    assert "turn reversals 97% of steps" in report(dithered)
