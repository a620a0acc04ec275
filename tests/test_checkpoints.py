"""Untrusted and damaged checkpoints (issue 13, items 1 and 11; issue 28): no code runs on load, every bad file gets a clear error.

Every path by which the baselines read a ``.pt`` file is covered: ``load_agent``
(evaluation, shipped agents, submissions), ``--init-from`` and ``--resume``.
The attack files are real: written by ``torch.save`` (objects whose
``__reduce__`` names numpy's or torch's own rebuilders, as a crafted pickle
would) or by rewriting its zip.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import zipfile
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


# ---------------------------------------------------------------- issue 28: allow-listed rebuilders, sizes

AGENT_META = {"env_id": SINGLE, "encoder": "gru", "algo": "dqn"}
_reconstruct = np.array(0).__reduce__()[0]  # numpy's array rebuilder, as np.ndarray pickles name it


class Reduce:
    """Pickles as ``reduce`` says (``(callable, args[, state])``): a pickle naming only allow-listed rebuilders."""

    def __init__(self, *reduce) -> None:
        self.reduce = reduce

    def __reduce__(self):
        return self.reduce


def saved(path: Path, **extra) -> Path:
    """A file with the keys of an agent file and ``extra``, written by torch.save."""
    torch.save({"metadata": dict(AGENT_META), "instructions": [], "model": {}, **extra}, path)
    return path


def object_pointer_array(flags: int) -> Reduce:
    """The issue's file: a V8 dtype whose state carries an object subarray, then an array of 8 raw bytes."""
    obj = Reduce(np.dtype, ("O", False, True))
    v8 = Reduce(np.dtype, ("V8", False, True), (3, "|", (obj, (1,)), None, None, 8, 1, flags))
    return Reduce(_reconstruct, (np.ndarray, (0,), b"b"), (1, (1,), v8, False, b"\x41" * 8))


def test_a_numpy_dtype_holding_an_object_pointer_is_refused_unread(tmp_path):
    # flags 0: the old loader returned the array and reading it dereferenced 0x4141414141414141 (SIGSEGV)
    path = saved(tmp_path / "pointer.pt", buffer=object_pointer_array(flags=0))
    with pytest.raises(CheckpointError, match=rf"cannot load '{path}': it holds a numpy dtype 'V8', not a plain "
                                              r"numeric or bool one .*Do not load it"):
        load_checkpoint(path)
    # a numeric code whose state claims object items (flags 63: refcounted, as an object dtype's)
    f8 = Reduce(np.dtype, ("f8", False, True), (3, "<", None, None, None, 8, 1, 63))
    path = saved(tmp_path / "state.pt", x=Reduce(_reconstruct, (np.ndarray, (0,), b"b"), (1, (1,), f8, False, b"A" * 8)))
    with pytest.raises(CheckpointError, match=rf"'{path}': it sets a numpy f8 dtype's state to .*not a plain dtype's"):
        load_checkpoint(path)
    # flags 1 (refcounted): the old loader itself died freeing the array; load_agent and the activity command here
    path = saved(tmp_path / "crash.pt", buffer=object_pointer_array(flags=1))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run([sys.executable, "-m", "langgoal_baselines.analysis", "activity", "--agent", str(path),
                           "--env", SINGLE], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])  # not -11 (SIGSEGV)
    assert done.stderr.startswith(f"langgoal-analyze: error: cannot load '{path}': it holds a numpy dtype 'V8'")
    assert "Traceback" not in done.stderr
    with pytest.raises(CheckpointError, match="numpy dtype 'V8'"):
        load_agent(path)


@pytest.mark.parametrize("attack", ["huge _reconstruct", "short bytes", "ndarray call", "scalar bytes", "string dtype"])
def test_numpy_arrays_are_bounded_by_their_bytes(tmp_path, attack):
    f4 = np.dtype("f4")
    payload, why = {
        "huge _reconstruct": (Reduce(_reconstruct, (np.ndarray, (2**40,), b"b")), r"calls numpy\.(_)?core\.multiarray\._reconstruct"),
        "short bytes": (Reduce(_reconstruct, (np.ndarray, (0,), b"b"), (1, (2**20,), f4, False, b"1234")),
                        r"builds a numpy f4 array of shape \(1048576,\) \(4,194,304 bytes\) from 4 bytes"),
        "ndarray call": (Reduce(np.ndarray, ((4,), f4, b"1234" * 4, 0, (-10**6,))), "calls numpy.ndarray"),
        "scalar bytes": (Reduce(np.float32(0).__reduce__()[0], (f4, b"12")), "f4 scalar of 2 bytes, not 4"),
        "string dtype": (np.array(["a"]), "numpy dtype 'U1'"),
    }[attack]
    path = saved(tmp_path / "x.pt", x=payload)
    with pytest.raises(CheckpointError, match=rf"cannot load '{path}': (it|its pickle) .*{why}"):
        load_checkpoint(path)


def test_allow_listed_torch_callables_cannot_allocate_at_will(tmp_path):
    """weights_only lets a pickle call a storage class or bytearray with any size: a tiny file, 16 GiB asked."""
    path = saved(tmp_path / "storage.pt", x=Reduce(torch.FloatStorage, (2**32,)))
    with pytest.raises(CheckpointError, match=rf"'{path}': its pickle calls torch.FloatStorage with \(4294967296,\)"):
        load_checkpoint(path)
    path = saved(tmp_path / "bytearray.pt", x=Reduce(bytearray, (2**34,)))
    with pytest.raises(CheckpointError, match=rf"'{path}': it names .*\(builtins.bytearray\)"):
        load_checkpoint(path)


def test_a_tensor_has_no_more_elements_than_its_storage(tmp_path):
    """A stride-0 view of one stored element claims 2**40: torch.load returns it, .float() would allocate 4 TiB."""
    path = saved(tmp_path / "view.pt", model={"w": torch.zeros(1, dtype=torch.float16).expand(2**40)})
    assert torch.load(path, weights_only=True)["model"]["w"].numel() == 2**40 and path.stat().st_size < 10_000
    with pytest.raises(CheckpointError, match=rf"'{path}': it rebuilds a tensor of size \(1099511627776,\) "
                                              r"\(1,099,511,627,776 elements\) over a storage of 1\b"):
        load_checkpoint(path)


def test_plain_numpy_arrays_and_scalars_load_exactly(run, tmp_path):
    """What numpy writes for numeric and bool data loads; so does a resume checkpoint with the older unpacked buffer."""
    from langgoal_baselines.buffer import unpack

    arrays = {"f4": np.arange(6, dtype=np.float32).reshape(2, 3), "big-endian": np.arange(3, dtype=">i2"),
              "bool": np.array([True, False]), "fortran": np.asfortranarray(np.ones((2, 3), np.float64)),
              "empty": np.zeros((0, 7, 7, 3), np.uint8), "0-d": np.array(5, np.int64), "complex": np.array([1j], np.complex64)}
    scalars = {"i8": np.int64(-3), "f2": np.float16(0.5), "bool": np.bool_(True)}
    back = load_checkpoint(saved(tmp_path / "numpy.pt", arrays=arrays, scalars=scalars))
    for k, a in arrays.items():  # as numpy's own pickle gives them back (it stores '>i2' in native order)
        expected = pickle.loads(pickle.dumps(a, protocol=2))
        assert back["arrays"][k].dtype == expected.dtype and np.array_equal(back["arrays"][k], a), k
    assert back["scalars"] == scalars and all(type(back["scalars"][k]) is type(v) for k, v in scalars.items())
    # a DQN resume checkpoint whose replay buffer holds plain arrays (before the buffer was zlib-packed)
    data = torch.load(run / "checkpoint.pt", weights_only=False)  # our own file
    buffer = data["buffer"]
    plain = {**buffer, "obs": {k: unpack(v) for k, v in buffer["obs"].items()},
             **{k: unpack(v) for k, v in buffer.items() if isinstance(v, dict) and "zlib" in v}}
    torch.save({**data, "buffer": plain}, tmp_path / "old.pt")
    loaded = load_checkpoint(tmp_path / "old.pt", required=("config", "counters", "model", "buffer"))["buffer"]
    assert loaded["obs"].keys() == plain["obs"].keys() and any(isinstance(v, np.ndarray) for v in loaded.values())
    for k in plain["obs"]:
        assert np.array_equal(loaded["obs"][k], plain["obs"][k])
    for k, v in plain.items():
        if isinstance(v, np.ndarray):
            assert loaded[k].dtype == v.dtype and np.array_equal(loaded[k], v), k


def deflated(source: Path, path: Path) -> Path:
    """``source``'s zip rewritten with every member DEFLATE-compressed (torch.load reads such a zip)."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as zout:
        for info in zin.infolist():
            zout.writestr(info.filename, zin.read(info))
    return path


def test_a_deflate_bomb_is_refused_before_it_is_inflated(tmp_path):
    source = saved(tmp_path / "zeros.pt", model={"w": torch.zeros(2**22)})  # 16 MiB of float32 zeros
    bomb = deflated(source, tmp_path / "bomb.pt")
    size = bomb.stat().st_size
    assert size < 100_000 and torch.load(bomb, weights_only=True)["model"]["w"].numel() == 2**22  # a real bomb: x > 160
    with pytest.raises(CheckpointError, match=rf"cannot load '{bomb}': its zip members unpack to [\d,]+ bytes, more than "
                                              rf"the file's own {size:,} \('zeros/data/0': .*compressed member is refused"):
        load_checkpoint(bomb)
    with pytest.raises(CheckpointError, match="its zip members unpack"):
        load_agent(bomb)


def test_files_above_the_size_cap_are_refused(run):
    size = (run / "agent.pt").stat().st_size
    with pytest.raises(CheckpointError, match=rf"it is {size:,} bytes, more than the 1,000,000 an agent or checkpoint"):
        load_checkpoint(run / "agent.pt", max_bytes=1_000_000)
    assert load_checkpoint(run / "agent.pt", max_bytes=size)["metadata"]["env_id"] == SINGLE


@pytest.mark.parametrize("metadata", [{}, {"env_id": 5, "encoder": "gru"}, [], {"env_id": "CartPole-v1", "encoder": "gru"}])
def test_agent_files_whose_metadata_cannot_build_an_agent_are_named(tmp_path, metadata):
    path = tmp_path / "meta.pt"
    torch.save({"metadata": metadata, "instructions": [], "model": {}}, path)
    why = "is not a LangGoal env" if isinstance(metadata, dict) and metadata.get("env_id") == "CartPole-v1" else \
        r"lacks what an agent is built from: the strings env_id and encoder"
    with pytest.raises(CheckpointError, match=rf"cannot load '{path}': its metadata.* {why}.*written by langgoal_baselines"):
        load_agent(path)


def test_analyze_names_a_missing_agent_file_without_a_traceback(tmp_path, capsys):
    from langgoal_baselines.analysis import main as analyze

    missing = tmp_path / "missing.pt"
    assert analyze(["activity", "--agent", str(missing), "--env", SINGLE]) == 2
    assert capsys.readouterr().err == (f"langgoal-analyze: error: cannot load '{missing}': no such file. "
                                       "Check the path (a run folder's agent.pt or checkpoint.pt).\n")


def test_resume_keeps_the_run_s_frame_target_and_refuses_any_other_change(run, tmp_path, capsys):
    """``--resume`` without ``--frames`` goes on to the run's own target, not the env preset's; a flag that
    would change another setting is refused by name, before anything is written (the checkpoint's settings
    are what training would use, so such a flag was once silently ignored)."""
    import json
    import shutil

    from langgoal_baselines import cli

    folder = tmp_path / "copy"
    folder.mkdir()
    for name in ("checkpoint.pt", "config.json"):
        shutil.copy2(run / name, folder / name)
    saved = json.loads((folder / "config.json").read_text())
    target, gamma, batch = saved["total_frames"], saved["gamma"], saved["batch_size"]
    assert gamma != 0.5 and batch != 4

    def resumed(*flags: str):
        args = cli.parser("dqn").parse_args(["--run-dir", str(folder), "--resume", *flags])
        cfg = cli.run_config(args)
        return cfg, cli.resumed_config(cfg, args, folder)

    preset, cfg = resumed()
    assert preset.total_frames != target and cfg.total_frames == target  # the preset's budget is not the run's
    assert resumed("--frames", "900")[1].total_frames == 900
    same = ("--gamma", str(gamma), "--seed", str(saved["seed"]), "--threads", str(saved["threads"]))
    assert resumed(*same)[1].total_frames == target  # the run's own values: accepted
    with pytest.raises(ValueError, match=rf"only --frames may change.*gamma=0\.5 \(the run's: {gamma}\), "
                                         rf"batch_size=4 \(the run's: {batch}\)"):
        resumed("--gamma", "0.5", "--batch-size", "4")
    with pytest.raises(ValueError, match=r"config.json: the run is 'dqn', not 'actrce'; drop --algo/--teachers"):
        args = cli.parser("actrce").parse_args(["--run-dir", str(folder), "--resume", "--algo", "actrce"])
        cli.resumed_config(cli.run_config(args), args, folder)

    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert cli.main(["--run-dir", str(folder), "--resume", "--gamma", "0.5", "--no-progress", "--no-submission"]) == 2
    assert f"gamma=0.5 (the run's: {gamma})" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # nothing written

    (folder / "config.json").write_text(json.dumps({**saved, "gamma": "abc"}))  # a bad record, named
    with pytest.raises(ValueError, match=r"--resume: .*config\.json: gamma='abc'; it must be in \[0, 1\]"):
        resumed()
    (folder / "config.json").unlink()  # a bare checkpoint: its own config is the record
    assert resumed()[1].total_frames == target
    with pytest.raises(ValueError, match=r"gamma=0\.5"):
        resumed("--gamma", "0.5")
