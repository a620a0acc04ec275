"""The algorithm registry and the torch-free configuration layer (langgoal_baselines.algorithms, .config).

The toy algorithm (tests/toy_algorithm.py: its own file) is registered here with one line and then
trained, resumed, submitted and verified through the CLI and the submission code, which know nothing
of it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import asdict, fields
from pathlib import Path

import pytest

from langgoal_baselines import algorithms, cli
from langgoal_baselines.algorithms import ALGORITHMS, Algorithm, register, resolve, unregister
from langgoal_baselines.config import A3CConfig, DOOM_FRAME, DQNConfig, parse_frame
from langgoal_baselines.submit import saved_config

SINGLE = "LangGoal/KGW-Single-v0"
EASY = "LangGoal/Doom-Easy-v0"
RESULTS = Path(__file__).resolve().parents[1] / "baselines" / "results"
#: The entry names the submissions gave each --algo before learner and teachers were split.
OLD_NAMES = {"actrce": "ACTRCE-DQN", "actrce-minus": "ACTRCE-minus DQN", "pessimistic": "Pessimistic-DQN", "dqn": "DQN",
             "a3c": "GA-A3C", "actrce-seen": "ACTRCE-seen DQN"}


@pytest.mark.parametrize("argv", [["--help"], ["--algo", "a3c", "--help"], ["--algo", "dqn", "--teachers", "actrce", "-h"]])
def test_the_help_imports_no_torch(argv):
    """Building the flags and printing them reads the Configs only: no torch (its import was 2.6-3 s of --help)."""
    code = ("import sys\n"
            "from langgoal_baselines import cli\n"
            "cli.parser('actrce'); cli.parser('a3c')\n"
            "built = 'torch' in sys.modules\n"
            "try:\n"
            f"    cli.main({argv!r})\n"
            "except SystemExit as e:\n"
            "    assert e.code == 0, e.code\n"
            "print('torch built', built, 'torch helped', 'torch' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "--learning-rate" in done.stdout and "torch built False torch helped False" in done.stdout


def test_old_algo_strings_are_learner_and_teachers():
    dqn, a3c = ALGORITHMS["dqn"], ALGORITHMS["a3c"]
    assert resolve("actrce") == (dqn, "actrce") and resolve("actrce-seen") == (dqn, "actrce-seen")
    assert resolve("dqn") == (dqn, "none") and resolve("a3c") == (a3c, "none")
    assert resolve("dqn", "pessimistic") == (dqn, "pessimistic") and resolve("actrce", "actrce") == (dqn, "actrce")
    assert {label: ALGORITHMS[resolve(label)[0].name].display_name(resolve(label)[1]) for label in OLD_NAMES} == OLD_NAMES
    assert all(resolve(label)[0].label(resolve(label)[1]) == label for label in OLD_NAMES)
    for args, says in ((("ppo",), "algo='ppo'; choose one of ('dqn', 'a3c', 'actrce'"),
                       (("actrce", "pessimistic"), "algo='actrce' already names its teachers ('actrce')"),
                       (("a3c", "actrce"), "algo='a3c' learns from no advice"),
                       (("dqn", "nobody"), "teachers='nobody'; choose one of ('none', 'actrce'")):
        with pytest.raises(ValueError, match=says.replace("(", r"\(").replace(")", r"\)")):
            resolve(*args)


def test_the_cli_splits_learner_from_teachers_and_names_contradictions(tmp_path, capsys):
    split = cli.run_config(cli.parser("dqn").parse_args(["--algo", "dqn", "--teachers", "actrce", "--env", EASY]))
    assert split == cli.run_config(cli.parser("actrce").parse_args(["--algo", "actrce", "--env", EASY]))
    assert (split.algo, split.teachers, split.label, split.frame, split.buffer_size) == ("dqn", "actrce", "actrce", DOOM_FRAME,
                                                                                         10_000)
    assert cli.run_config(cli.parser("dqn").parse_args(["--algo", "dqn"])).teachers == "none"
    assert cli.main(["--algo", "a3c", "--teachers", "actrce", "--run-dir", str(tmp_path / "x")]) == 2
    assert "algo='a3c' learns from no advice" in capsys.readouterr().err and not (tmp_path / "x").exists()


def test_every_committed_run_folder_s_config_reads_as_it_did():
    """Old config.json files (``"algo": "actrce"``, no teachers, no frame on KGW) load to their learner and
    teachers, keep their label and entry name, and round-trip in the new form."""
    paths = sorted(RESULTS.glob("*/*/config.json"))
    assert len(paths) >= 40
    for path in paths:
        raw = json.loads(path.read_text())
        cfg = saved_config(raw)
        if "teachers" in raw:  # a config.json written in the new form (learner and teachers apart) reads as written
            assert all(getattr(cfg, k) == v for k, v in raw.items()), path
            assert type(cfg).from_saved(json.loads(json.dumps(asdict(cfg)))) == cfg, path
            continue
        assert cfg.label == raw["algo"] and (cfg.algo == "a3c") == (raw["algo"] == "a3c"), path
        assert ALGORITHMS[cfg.algo].display_name(cfg.teachers) == OLD_NAMES[raw["algo"]], path
        assert cfg.frame == raw.get("frame", ""), path  # a config from before the frame setting: the full frame
        assert all(getattr(cfg, k) == v for k, v in raw.items() if k not in ("algo", "frame")), path
        assert type(cfg).from_saved(json.loads(json.dumps(asdict(cfg)))) == cfg, path


def test_the_frame_setting_has_one_form_and_one_default():
    for given, shape in (("84x150", (84, 150)), ("84X150", (84, 150)), ([84, 150], (84, 150)), ((60, 108), (60, 108)),
                         ("", None), (None, None), ([], None)):
        assert parse_frame(given) == shape, given
    for bad in ("84", [84], [0, 5], [True, 3], "axb", 84, [84.0, 150]):
        with pytest.raises(ValueError, match="write HxW"):
            parse_frame(bad)
    assert DQNConfig(frame=[60, 108]).frame == "60x108" and DQNConfig(frame=(60, 108)).frame_shape == (60, 108)
    # not given: the env family's size, the same way for every algorithm
    assert DQNConfig(env_id=EASY).frame == A3CConfig(env_id=EASY).frame == DOOM_FRAME
    assert DQNConfig(env_id=SINGLE).frame == A3CConfig(env_id=SINGLE).frame == ""
    assert DQNConfig.from_saved({"env_id": EASY, "algo": "actrce"}).frame == ""  # an old file predating the setting


def test_every_flag_is_described_once_beside_its_field():
    """The help text lives on the Config field; the parser shows it with the default and the presets' values."""
    for cls, algo in ((DQNConfig, "actrce"), (A3CConfig, "a3c")):
        shown = " ".join(cli.parser(algo).format_help().split())
        for f in fields(cls):
            if f.metadata["cli"]:
                assert f.metadata["help"], f.name
                assert " ".join(f.metadata["help"].split()) in shown, f.name
    assert "(default 16; doom-easy 4)" in " ".join(cli.parser("actrce").format_help().split())


# ------------------------------------------------------------------ a toy algorithm
@pytest.fixture
def toy():
    """The toy algorithm in the registry (its one line), removed after the test."""
    yield register(Algorithm("toy", "Toy Q-learning", "toy_algorithm:ToyConfig", "toy_algorithm:train"))
    unregister("toy")


def test_registering_twice_or_over_a_label_is_refused(toy):
    with pytest.raises(ValueError, match=r"names \['toy'\] are taken"):
        register(toy)
    with pytest.raises(ValueError, match=r"names \['actrce'\] are taken"):
        register(Algorithm("actrce", "X", "toy_algorithm:ToyConfig", "toy_algorithm:train"))
    with pytest.raises(ValueError, match="no algorithm 'ppo' is registered"):
        unregister("ppo")


def test_a_toy_algorithm_trains_resumes_submits_and_verifies_through_the_registry_alone(toy, tmp_path):
    from langgoal_envs.evaluation import Protocol
    from langgoal_envs.leaderboard.board import verify
    from langgoal_envs.evaluation.submission import load, validate

    from langgoal_baselines.agent import load_agent
    from langgoal_baselines.submit import submit_runs

    assert "toy" in algorithms.algo_choices() and "--epsilon" in cli.parser("toy").format_help()
    run = tmp_path / "toy"
    common = ["--run-dir", str(run), "--no-progress", "--no-submission"]
    assert cli.main(["--algo", "toy", "--env", SINGLE, "--frames", "200", "--epsilon", "0.5", "--eval-episodes", "4",
                     "--log-every", "50", "--seed", "3", *common]) == 0
    saved = json.loads((run / "config.json").read_text())
    assert (saved["algo"], saved["teachers"], saved["epsilon"], saved["seed"]) == ("toy", "none", 0.5, 3)
    assert cli.main(["--resume", "--frames", "300", *common]) == 0  # the folder's config.json names the algorithm
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == 300 and summary["updates"] == 300
    agent = load_agent(run / "agent.pt")
    assert agent.metadata["algo"] == "toy" and agent.name == "toy-gru"

    small = Protocol(episodes_per_split={"kgw": 6, "doom": 4})
    report = submit_runs([run], tmp_path / "toy.json", protocol=small)
    data = load(report["path"])
    validate(data, small)
    meta = data["metadata"]
    assert meta["agent"] == "Toy Q-learning (gru, KGW-Single-v0)" and meta["advice_budget"] is None
    assert meta["description"].startswith("langgoal_baselines toy/gru, 300 frames, langgoal-train defaults but --epsilon 0.5")
    problems, _ = verify(report["path"], "langgoal_baselines.agent:load_agent", tmp_path, protocol=small, progress=False,
                         agent_kwargs={"path": str(run / "agent.pt")})
    assert problems == []


def test_a_run_s_progress_log_must_have_what_the_learning_curve_reads(tmp_path):
    from langgoal_baselines.run import Run

    with pytest.raises(ValueError, match=r"lack \['train_success'\]"):
        Run.open(DQNConfig, DQNConfig(), tmp_path / "run", False, ["frame", "wall", "loss"])
    assert not (tmp_path / "run").exists()
