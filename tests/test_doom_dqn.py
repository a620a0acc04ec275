"""ACTRCE-DQN and DQN on ViZDoom: appendix E's settings as the Doom preset, shrunk frames, a real short run.

The run here plays a few hundred Doom-Easy frames with learning on (``learning_starts`` lowered): it
proves the machinery (preset, sequential minibatches, checkpoint/resume, the agent's frame shrink
surviving ``load_agent``), not the learning.
"""

from __future__ import annotations

import importlib.util
import json
import re

import numpy as np
import pytest
import torch

import langgoal_envs  # noqa: F401
from langgoal_baselines import cli, dqn
from langgoal_baselines.agent import load_agent
from langgoal_baselines.config import DOOM_FRAME
from langgoal_baselines.buffer import unpacked
from langgoal_baselines.checkpoints import load_checkpoint
from langgoal_envs.evaluation.protocol import Protocol
from langgoal_envs.evaluation.runner import run_protocol

EASY = "LangGoal/Doom-Easy-v0"
HARD = "LangGoal/Doom-Hard-v0"
needs_vizdoom = pytest.mark.skipif(importlib.util.find_spec("vizdoom") is None, reason="vizdoom not installed")


@pytest.mark.parametrize(("env_id", "buffer_size", "train_every"), [(EASY, 10_000, 4), ("LangGoal/Doom-Compose-v0", 10_000, 4),
                                                                     (HARD, 20_000, 16), ("LangGoal/Doom-Hard7-v0", 20_000, 16)])
def test_doom_preset_is_appendix_e_s(env_id, buffer_size, train_every):
    cfg = dqn.Config.for_env(env_id)
    assert (cfg.buffer_size, cfg.train_every) == (buffer_size, train_every)
    assert (cfg.learning_rate, cfg.gamma, cfg.eps_start, cfg.eps_end, cfg.eps_frames) == (1e-4, 0.99, 1.0, 0.01, 10_000)
    assert (cfg.learning_starts, cfg.num_envs, cfg.batch_size, cfg.sequence_length) == (1_000, 16, 1, 32)
    assert cfg.target_sync_frames == 500 * train_every  # 500 updates


@pytest.mark.parametrize("algo", ["actrce", "a3c"])
def test_doom_agents_shrink_frames_to_the_measured_size_unless_told(algo):
    def cfg(*flags):
        return cli.run_config(cli.parser(algo).parse_args(["--algo", algo, *flags]))

    assert DOOM_FRAME == "84x150" and cfg("--env", EASY).frame == DOOM_FRAME and cfg("--env", HARD).frame == DOOM_FRAME
    assert cfg("--env", EASY, "--frame", "").frame == ""  # the full frame, asked for
    assert cfg("--env", EASY, "--frame", "60x108").frame == "60x108"
    assert cfg("--env", "LangGoal/KGW-Single-v0").frame == ""  # a grid is not shrunk


def test_kgw_keeps_the_config_defaults():
    assert dqn.Config.for_env("LangGoal/KGW-Single-v0") == dqn.Config(env_id="LangGoal/KGW-Single-v0")


def test_explicit_values_override_the_preset():
    cfg = dqn.Config.for_env(EASY, train_every=16, learning_rate=3e-4, buffer_size=5_000)
    assert (cfg.train_every, cfg.learning_rate, cfg.buffer_size) == (16, 3e-4, 5_000)
    assert cfg.target_sync_frames == 500 * 16  # still 500 updates, at the overridden schedule
    assert dqn.Config.for_env(EASY, target_sync_frames=777).target_sync_frames == 777
    args = cli.parser("actrce").parse_args(["--env", HARD, "--gamma", "0.9", "--frame", "60x108", "--train-every", "4"])
    cfg = cli.run_config(args)
    assert (cfg.gamma, cfg.frame, cfg.train_every, cfg.buffer_size, cfg.learning_rate) == (0.9, "60x108", 4, 20_000, 1e-4)


def test_bad_values_name_themselves():
    with pytest.raises(ValueError, match="env_id='LangGoal/Nope-v0' is not a registered env"):
        dqn.Config.for_env("LangGoal/Nope-v0")
    with pytest.raises(ValueError, match=r"unknown Config fields \['trian_every'\]"):
        dqn.Config.for_env(EASY, trian_every=4)
    with pytest.raises(ValueError, match="frame='60by108'; write HxW"):
        dqn.Config.for_env(EASY, frame="60by108")
    with pytest.raises(ValueError, match="sequence_length=1; it must be >= 2"):
        dqn.Config.for_env(EASY, sequence_length=1)
    with pytest.raises(ValueError, match="batch_size=0; it must be a positive int"):
        dqn.Config(batch_size=0)


@needs_vizdoom
def test_doom_easy_run_on_shrunk_frames_learns_resumes_and_plays_the_protocol(tmp_path):
    run = tmp_path / "doom"
    common = ["--env", EASY, "--algo", "actrce", "--run-dir", str(run), "--no-progress", "--no-submission"]
    assert cli.main([*common, "--frame", "60x108", "--frames", "200", "--learning-starts", "64", "--eval-episodes", "2",
                     "--log-every", "50", "--num-envs", "4", "--threads", "1"]) == 0
    saved = json.loads((run / "config.json").read_text())
    # the resolved values: the Doom-Easy preset, the flags where given
    assert (saved["learning_rate"], saved["buffer_size"], saved["train_every"], saved["target_sync_frames"]) == (1e-4, 10_000, 4, 2_000)
    assert (saved["batch_size"], saved["sequence_length"], saved["gamma"]) == (1, 32, 0.99)
    assert (saved["learning_starts"], saved["num_envs"], saved["frame"]) == (64, 4, "60x108")
    first = json.loads((run / "summary.json").read_text())
    ckpt = load_checkpoint(run / "checkpoint.pt")
    # learning stepped: one Adam step per 4 frames after frame 64, each on a run of 32 consecutive frames
    assert first["updates"] >= (200 - 64) // 4 - 4 and first["advice_episodes"] > 0
    assert int(ckpt["optimizer"]["state"][0]["step"]) == first["updates"]
    assert ckpt["metadata"]["net"] == {"frame": [60, 108]}
    # frames stored once, at the agent's size, and no next_obs copies (the sequence's next slot is the next frame)
    assert unpacked(ckpt["buffer"])["obs"]["image"].shape[1:] == (60, 108, 3) and ckpt["buffer"]["next_obs"] == {}

    assert cli.main([*common, "--resume", "--frames", "400"]) == 0
    resumed = json.loads((run / "summary.json").read_text())
    assert resumed["frames"] >= 400 and resumed["updates"] >= first["updates"] + (400 - 200) // 4 - 4
    again = load_checkpoint(run / "checkpoint.pt")
    assert again["buffer"]["added"] > ckpt["buffer"]["added"]
    assert json.loads((run / "config.json").read_text())["frame"] == "60x108"  # the run's own config on resume

    agent = load_agent(run / "agent.pt")
    assert agent.net.frame == (60, 108) and agent.metadata["net"] == {"frame": [60, 108]}
    assert all(torch.equal(v, again["model"][k]) for k, v in agent.net.state_dict().items())  # the last weights
    small = Protocol(episodes_per_split={"doom": 2})
    rows = run_protocol(agent, EASY, "train", protocol=small, workers=1, progress=False).outcomes[EASY]["train"]
    assert len(rows) == 2 and all(1 <= r["length"] <= 30 and isinstance(r["success"], bool) for r in rows)
    assert np.isfinite(resumed["fps"])


@needs_vizdoom
def test_speed_bench_runs_the_doom_preset_on_shrunk_frames(capsys):
    from langgoal_baselines.bench import main

    assert main(["--env", EASY, "--frame", "60x108", "--frames", "160", "--threads", "1", "--steps", "10"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == (f"{EASY}, 160 frames, torch threads 1, train every 4 frames, batch 1 x 32 consecutive frames, "
                      "frames shrunk to 60x108, teacher k 1")
    rates = {name: float(rest.split()[0].replace(",", "")) for name, rest in (line.split(":", 1) for line in out if ":" in line)}
    assert set(rates) >= {"batched env alone (random actions)", "loop without learning", "full ACTRCE-DQN training loop",
                          "one gradient step alone, batch 1 x 32 consecutive frames"}, out
    # each part's cost per frame: differences of two rates, so not checked for sign here
    assert {"env, per frame played", "acting, per frame played", "learning, per frame played"} <= set(rates), out
    assert all(rate > 0 for name, rate in rates.items() if "per frame" not in name)
    assert " ms (" in out[-1] and out[-1].endswith("% of the matmul peak)")


def test_a_doom_net_shrinks_once_and_takes_shrunk_frames_as_they_are():
    """Training stores frames shrunk (``played_obs``); evaluation hands the net full frames: same outputs, bit for bit."""
    from langgoal_baselines.agent import build_network, played_obs

    torch.manual_seed(0)
    net, table = build_network(EASY, "gru", frame=(60, 108))
    full = torch.randint(0, 256, (3, 168, 300, 3), dtype=torch.uint8)
    small = net.shrink(full)
    assert small.dtype == torch.uint8 and small.shape == (3, 60, 108, 3)
    assert torch.equal(net.shrink(small), small)  # already at the agent's size: untouched
    stored = played_obs(net, {"image": full.numpy(), "mission": ["x"] * 3})["image"]
    assert isinstance(stored, np.ndarray) and np.array_equal(stored, small.numpy())
    # area average, rounded: the mean of each 2x2 block where the shrink is exact
    half, _ = build_network(EASY, "gru", frame=(84, 150))
    blocks = full.double().reshape(3, 84, 2, 150, 2, 3).mean((2, 4))
    assert torch.equal(half.shrink(full), blocks.round().to(torch.uint8))
    goal = net.encoder(torch.zeros(3, dtype=torch.long))
    with torch.no_grad():
        assert torch.equal(net(full, goal)[0], net(small, goal)[0])
    whole, _ = build_network(EASY, "gru")
    assert whole.shrink(full) is full and played_obs(whole, {"image": full}) == {"image": full}


@pytest.mark.parametrize("kh, kw", [(2, 2), (3, 2), (2, 5), (5, 5), (13, 13)])
def test_the_block_shrink_is_the_pooled_shrink_bit_for_bit(kh, kw):
    """Where the sizes divide, shrink adds strided views instead of pooling: the same uint8 frames, bit for bit
    (so shipped agents and verified entries act as before), ties at .5 included (round half to even)."""
    import torch.nn.functional as F

    from langgoal_baselines.networks import shrink_by_blocks

    torch.manual_seed(kh * 100 + kw)
    frames = torch.randint(0, 256, (4, 2, 13 * kh, 7 * kw, 3), dtype=torch.uint8)
    frames[0, 0] = (torch.arange(13 * kh * 7 * kw * 3) % 2).view(13 * kh, 7 * kw, 3).to(torch.uint8)  # ties
    flat = frames.reshape(-1, 13 * kh, 7 * kw, 3)
    pooled = F.interpolate(flat.permute(0, 3, 1, 2).float(), size=(13, 7), mode="area").round_().to(torch.uint8)
    assert torch.equal(shrink_by_blocks(frames, kh, kw), pooled.permute(0, 2, 3, 1).reshape(4, 2, 13, 7, 3))


def test_a_buffer_without_next_observations_serves_sequences_only():
    from langgoal_baselines.buffer import ReplayBuffer

    buf = ReplayBuffer(64, {"image": ((2, 2, 3), np.uint8)}, store_next=False)
    frames = np.arange(11 * 12, dtype=np.uint8).reshape(11, 2, 2, 3)
    buf.add_episode({"image": frames}, np.zeros(10, np.int64), np.zeros(10, np.float32), np.zeros(10, bool), 0)
    seq = buf.sample_sequences(2, 5, np.random.default_rng(0))
    assert "next_obs" not in seq and np.array_equal(seq["obs"]["image"][:, 0], frames[:5])
    with pytest.raises(ValueError, match="stores no next observations"):
        buf.sample(4, np.random.default_rng(0))
    with pytest.raises(ValueError, match="stores no next observations"):
        ReplayBuffer(64, {"image": ((2, 2, 3), np.uint8)}).load_state_dict(buf.state_dict())
    with pytest.raises(ValueError, match="capacity=True; it must be a positive int"):
        ReplayBuffer(True, {})


@pytest.mark.parametrize("head", ["q", "actor-critic"])
def test_the_fused_unroll_equals_stepping_frame_by_frame_across_episode_starts(head):
    """``unroll`` runs the LSTM fused between episode starts; stepping one frame at a time, resetting the state
    where a sequence starts an episode, must give the same outputs (rows start at different frames)."""
    from langgoal_baselines.agent import build_network

    torch.manual_seed(1)
    net, _ = build_network(EASY, "gru", head=head, frame=(60, 108))
    steps, batch = 24, 3
    images = torch.randint(0, 256, (steps, batch, 60, 108, 3), dtype=torch.uint8)
    starts = torch.zeros(steps, batch, dtype=torch.bool)
    starts[0] = True
    starts[5, 0] = starts[9, 2] = starts[9, 1] = starts[20, 0] = True
    ids = torch.arange(steps * batch) % 4  # time-major, one mission per frame
    goal = net.encoder(ids)
    with torch.no_grad():
        fused = net.unroll(images, goal, starts)
        state, outs = None, []
        for t in range(steps):
            state = net.reset_state(state, starts[t])
            out, state = net(images[t], net.encoder(ids.view(steps, batch)[t]), state)
            outs.append(out)
    if head == "q":
        assert torch.allclose(fused, torch.stack(outs), atol=1e-5)
    else:
        assert torch.allclose(fused.logits, torch.stack([o.logits for o in outs]), atol=1e-5)
        assert torch.allclose(fused.value, torch.stack([o.value for o in outs]), atol=1e-5)


@pytest.mark.slow
def test_the_bench_runs_another_checkout_side_by_side_and_prints_each_line_s_speed_up(capsys, tmp_path):
    """``--against DIR``: DIR's own bench runs at the same time; every line both print gets a ratio (here: this
    checkout against itself). A folder that is no checkout is refused, naming it."""
    from pathlib import Path

    from langgoal_baselines.bench import main

    root = Path(__file__).resolve().parents[1]
    assert main(["--env", "LangGoal/KGW-Single-v0", "--frames", "160", "--steps", "2", "--against", str(root)]) == 0
    out = capsys.readouterr().out.splitlines()
    at = out.index(f"side by side with {root} (run at the same time; speed-up of this version, > 1 is faster):")
    names = {line.split(":", 1)[0] for line in out[:at] if ":" in line and line.split(":", 1)[1].split()}
    ratios = {line[2:60].strip(): line[60:] for line in out[at + 1:]}
    assert {"loop without learning", "full ACTRCE-DQN training loop", "one gradient step alone, batch 64"} <= set(ratios)
    assert set(ratios) <= names
    for name, rest in ratios.items():  # "  1.33x  (60.0 against 45.0)": the speed-up of the two numbers it names
        ratio, here, there = re.fullmatch(r"\s*([\d.]+)x  \(([\d,.]+) against ([\d,.]+)( ms)?\)", rest).group(1, 2, 3)
        # both benches at once: any ratio, but the one of the two numbers (printed to 0.1, so within their rounding)
        here, there = float(here.replace(",", "")), float(there.replace(",", ""))
        if rest.endswith(" ms)"):
            here, there = there, here
        low, high = max(here - 0.05, 0) / (there + 0.05), (here + 0.05) / max(there - 0.05, 1e-9)
        assert low - 0.006 <= float(ratio) <= high + 0.006, (name, rest)
    with pytest.raises(SystemExit):
        main(["--against", str(tmp_path)])
    assert f"--against {str(tmp_path)!r}: no baselines/langgoal_baselines/bench.py there" in capsys.readouterr().err
