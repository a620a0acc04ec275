"""Untrusted and damaged checkpoints (issue 13, items 1 and 11): no code runs on load, every bad file gets a clear error.

Every path by which the baselines read a ``.pt`` file is covered: ``load_agent``
(evaluation, shipped agents, submissions), ``--init-from`` and ``--resume``.
"""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import langgoal_envs  # noqa: F401
from langgoal_baselines.agent import load_agent, q_values, shipped_checkpoint
from langgoal_baselines.checkpoints import CheckpointError, load_checkpoint
from langgoal_baselines.cli import main as train_cli
from langgoal_baselines.dqn import Config, train

SINGLE = "LangGoal/KGW-Single-v0"
TINY = dict(total_frames=400, learning_starts=100, buffer_size=5_000, eval_every=10**9, eval_episodes=16,
            log_every=200, checkpoint_every=10**9, batch_size=16)


class WritesAFile:
    """Unpickling this runs ``exec``: it writes ``target`` (what a crafted checkpoint could do with any code)."""

    def __init__(self, target: Path) -> None:
        self.target = str(target)

    def __reduce__(self):
        return exec, (f"open({self.target!r}, 'w').write('pwned')",)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A tiny real run: its agent.pt and checkpoint.pt are genuine files to damage or imitate."""
    folder = tmp_path_factory.mktemp("ckpt") / "run"
    train(Config(env_id=SINGLE, algo="dqn", **TINY), folder, progress=False)
    return folder


def crafted(run: Path, folder: Path, name: str) -> tuple[Path, Path]:
    """A copy of the run's checkpoint with the payload in its metadata; returns (file, the payload's target)."""
    target = folder / f"{name}-pwned.txt"
    data = torch.load(run / "checkpoint.pt", weights_only=False)  # our own file, written just now
    data["metadata"] = {**data["metadata"], "note": WritesAFile(target)}
    path = folder / f"{name}.pt"
    torch.save(data, path)
    return path, target


def test_crafted_checkpoint_runs_no_code_on_any_load_path(run, tmp_path):
    # load_agent (evaluation, entry points, submissions)
    path, target = crafted(run, tmp_path, "agent")
    with pytest.raises(CheckpointError, match=rf"cannot load '{path}'.*builtins\.exec.*Do not load it"):
        load_agent(path)
    assert not target.exists(), "unpickling the agent file ran its code"
    # --init-from
    path, target = crafted(run, tmp_path, "init")
    with pytest.raises(CheckpointError, match=rf"cannot load '{path}'.*builtins\.exec"):
        train(Config(env_id=SINGLE, algo="dqn", init_from=str(path), **TINY), tmp_path / "from-init", progress=False)
    assert not target.exists(), "--init-from ran the file's code"
    # --resume
    resumed = tmp_path / "resumed"
    resumed.mkdir()
    path, target = crafted(run, resumed, "checkpoint")
    assert path == resumed / "checkpoint.pt"
    with pytest.raises(CheckpointError, match=rf"cannot load '{path}'.*builtins\.exec"):
        train(Config(env_id=SINGLE, algo="dqn", **TINY), resumed, resume=True, progress=False)
    assert not target.exists(), "--resume ran the checkpoint's code"


def damage(source: Path, path: Path, how: str) -> Path:
    data = source.read_bytes()
    path.write_bytes({"empty": b"", "truncated": data[: len(data) // 2],
                      "random": np.random.default_rng(0).bytes(len(data))}[how])
    return path


@pytest.mark.parametrize("how", ["empty", "truncated", "random"])
def test_damaged_files_name_the_file_and_what_to_do(run, tmp_path, how, capsys):
    path = damage(run / "agent.pt", tmp_path / f"{how}.pt", how)
    with pytest.raises(CheckpointError, match=rf"cannot load '{path}': .*For --resume, start from an intact copy"):
        load_agent(path)
    with pytest.raises(CheckpointError, match=rf"cannot load '{path}'"):
        train(Config(env_id=SINGLE, algo="dqn", init_from=str(path), **TINY), tmp_path / "init", progress=False)
    resumed = tmp_path / "resumed"
    resumed.mkdir()
    damage(run / "checkpoint.pt", resumed / "checkpoint.pt", how)
    # the training command reports it in one line, without a traceback
    argv = ["--env", SINGLE, "--run-dir", str(resumed), "--resume", "--no-progress", "--no-submission"]
    assert train_cli(argv) == 2
    err = capsys.readouterr().err
    first, error = err.splitlines()[0], err.splitlines()[1]  # the run folder named, then the error in one line
    assert first == f"langgoal-train: resuming the run in {resumed}"
    assert error.startswith(f"langgoal-train: error: cannot load '{resumed / 'checkpoint.pt'}'") and "Traceback" not in err


def test_resume_of_a_missing_run_folder_creates_nothing(tmp_path, capsys):
    missing = tmp_path / "no-such-run"
    with pytest.raises(FileNotFoundError, match=rf"no checkpoint at {missing / 'checkpoint.pt'} \(no folder {missing}\)"):
        train(Config(env_id=SINGLE, **TINY), missing, resume=True, progress=False)
    assert not missing.exists()
    assert train_cli(["--run-dir", str(missing), "--resume", "--no-progress", "--no-submission"]) == 2
    assert "no checkpoint at" in capsys.readouterr().err and not missing.exists()


def test_files_that_are_not_agents_are_refused(tmp_path):
    torch.save([1, 2, 3], tmp_path / "list.pt")
    with pytest.raises(CheckpointError, match="holds a list"):
        load_checkpoint(tmp_path / "list.pt")
    torch.save({"model": {}}, tmp_path / "partial.pt")
    with pytest.raises(CheckpointError, match=r"lacks \['metadata', 'instructions'\]"):
        load_agent(tmp_path / "partial.pt")
    with pytest.raises(CheckpointError, match="no such file"):
        load_agent(tmp_path / "absent.pt")


def test_resume_checkpoints_with_numpy_state_load_safely(run, tmp_path):
    """The replay buffer (packed arrays) and RNG state come back exactly through the safe loader."""
    safe = load_checkpoint(run / "checkpoint.pt")
    trusted = torch.load(run / "checkpoint.pt", weights_only=False)
    assert safe["buffer"] == trusted["buffer"]
    assert isinstance(safe["buffer"]["obs"]["image"]["zlib"], bytes)
    assert safe["rng"] == trusted["rng"] and torch.equal(safe["torch_rng"], trusted["torch_rng"])
    # and a resume from it goes on
    summary = train(Config(env_id=SINGLE, algo="dqn", **{**TINY, "total_frames": 600}), run, resume=True, progress=False)
    assert summary["frames"] >= 600


def test_shipped_checkpoints_load_unchanged_and_act_alike():
    """The shipped files were not rewritten: the safe loader gives the same weights, hence the same actions."""
    folder = shipped_checkpoint(SINGLE, "actrce").parent
    shipped = sorted(folder.glob("*.pt"))
    assert len(shipped) >= 10
    for path in shipped:
        safe, trusted = load_checkpoint(path), torch.load(path, weights_only=False)  # the repository's own files
        assert safe["metadata"] == trusted["metadata"] and safe["instructions"] == trusted["instructions"]
        assert all(torch.equal(safe["model"][k], v) for k, v in trusted["model"].items())
    for path in (shipped_checkpoint(SINGLE, "actrce"), shipped_checkpoint("LangGoal/KGW-Compose-v0", "dqn", seed=1)):
        agent = load_agent(path)
        env_id = agent.metadata["env_id"]
        envs = gym.make_vec(env_id, num_envs=64, vectorization_mode="vector_entry_point")
        obs, _ = envs.reset(seed=5)
        envs.close()
        from langgoal_baselines.agent import build_network, float_weights

        data = torch.load(path, weights_only=False)
        reference, table = build_network(env_id, data["metadata"]["encoder"], data["instructions"])
        reference.load_state_dict(float_weights(data["model"]))
        with torch.no_grad():
            assert torch.equal(q_values(agent.net, agent.table, obs), q_values(reference.eval(), table, obs))
        assert np.array_equal(agent.act_batch(obs), q_values(reference, table, obs).argmax(1).numpy())


def test_writes_are_atomic(run, tmp_path):
    from langgoal_baselines.checkpoints import save_checkpoint

    path = tmp_path / "a.pt"
    save_checkpoint({"metadata": {}, "instructions": [], "model": {}}, path)
    assert load_checkpoint(path)["metadata"] == {} and not list(tmp_path.glob("*.tmp"))
    assert os.path.getsize(path) > 0
