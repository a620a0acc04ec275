"""DQN's gradient-step arithmetic (``--precision``) and the speed paths that must not change what is learned.

* ``precision``: a torch-free Config field (float32 by default; configs that predate it read as float32),
  ``bfloat16`` autocasts the step's forward and backward with float32 weights, optimizer and loss, ``auto``
  probes at the start of each run segment, and each segment's choice is recorded in the run's counters.
* The fused conv+ReLU kernels of acting, evaluation and the target net, and acting's reuse of a mission's
  encoding between weight changes: the same values bit for bit, so float32 learning and the shipped agents'
  play are what they were before them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import langgoal_envs  # noqa: F401
from langgoal_baselines import networks, precision
from langgoal_baselines.agent import build_network, load_agent, shipped_checkpoint
from langgoal_baselines.checkpoints import load_checkpoint, save_checkpoint
from langgoal_baselines.config import DQNConfig
from langgoal_baselines.dqn import Config, Learner, train

EASY = "LangGoal/Doom-Easy-v0"
SINGLE = "LangGoal/KGW-Single-v0"
DOOM_LAYOUT = {"image": ((60, 108, 3), np.uint8)}


@pytest.fixture
def unfused(monkeypatch):
    """The conv stacks run module by module (the path before the fused kernels)."""
    monkeypatch.setattr(networks, "FUSED_CONV_RELU", False)


def test_precision_is_a_config_field_old_configs_read_as_float32():
    assert DQNConfig.for_env(EASY).precision == "float32"
    saved = {k: v for k, v in DQNConfig.for_env(EASY, precision="auto").__dict__.items() if k != "precision"}
    assert DQNConfig.from_saved(saved).precision == "float32"  # a config.json written before the field
    assert DQNConfig.from_saved({**saved, "precision": "bfloat16"}).precision == "bfloat16"
    with pytest.raises(ValueError, match=r"precision='half'; choose one of \('auto', 'float32', 'bfloat16'\)"):
        DQNConfig(precision="half")
    with pytest.raises(ValueError, match="precision='auto'; a step runs at one of"):
        precision.autocast("auto")


def _filled_learner(cfg: Config) -> Learner:
    learner = Learner(cfg, None, DOOM_LAYOUT, 3)
    learner.sync()
    rng = np.random.default_rng(0)
    for mission, steps in [(0, 12), (1, 9), (0, 20), (1, 14)]:
        rewards = np.zeros(steps, np.float32)
        rewards[-1] = 1.0
        learner.buffer.add_episode({"image": rng.integers(0, 256, (steps + 1, 60, 108, 3), dtype=np.uint8)},
                                   rng.integers(0, 3, steps), rewards, np.eye(steps, dtype=bool)[-1], mission)
    return learner


def _steps(cfg: Config, n: int) -> tuple[list[float], dict[str, torch.Tensor]]:
    torch.manual_seed(0)
    learner = _filled_learner(cfg)
    losses = [learner.learn()[0] for _ in range(n)]
    return losses, learner.net.state_dict()


def test_float32_learning_is_bit_identical_with_or_without_the_fused_kernels(monkeypatch):
    """The target net's forward runs fused (no autograd); the losses and weights of a few steps are those of the
    modules run one by one (before the fused kernels), bit for bit."""
    cfg = Config.for_env(EASY, frame="60x108", sequence_length=16, threads=1)
    fused = _steps(cfg, 3)
    monkeypatch.setattr(networks, "FUSED_CONV_RELU", False)
    plain = _steps(cfg, 3)
    assert fused[0] == plain[0]
    assert all(torch.equal(fused[1][k], plain[1][k]) for k in plain[1])


def test_bfloat16_steps_keep_float32_weights_optimizer_and_loss():
    cfg = Config.for_env(EASY, frame="60x108", sequence_length=16, threads=1)
    f32, _ = _steps(cfg, 2)
    torch.manual_seed(0)
    learner = _filled_learner(Config.for_env(EASY, frame="60x108", sequence_length=16, threads=1, precision="bfloat16"))
    assert learner.precision == "bfloat16" and learner.probe_ms is None  # asked for: no probe
    bf16 = [learner.learn()[0] for _ in range(2)]
    assert all(np.isfinite(bf16)) and bf16 != f32  # computed in bfloat16 ...
    assert bf16 == pytest.approx(f32, rel=0.05)  # ... the same step, to bfloat16's precision
    assert all(p.dtype == torch.float32 for p in learner.net.parameters())
    state = learner.optimizer.state_dict()["state"]
    assert all(v.dtype == torch.float32 for s in state.values() for k, v in s.items() if k != "step")


def test_auto_probes_both_and_leaves_the_run_s_random_streams_alone():
    cfg = Config.for_env(EASY, frame="60x108", threads=1, precision="auto")
    torch.manual_seed(5)
    learner = Learner(cfg, None, DOOM_LAYOUT, 3)
    after_auto = torch.get_rng_state()
    assert learner.precision in ("float32", "bfloat16") and set(learner.probe_ms) == {"float32", "bfloat16"}
    assert learner.precision == precision.pick(learner.probe_ms)
    assert all(p.grad is None for p in learner.net.parameters())
    torch.manual_seed(5)
    plain = Learner(Config.for_env(EASY, frame="60x108", threads=1), None, DOOM_LAYOUT, 3)
    assert torch.equal(torch.get_rng_state(), after_auto)
    assert all(torch.equal(v, plain.net.state_dict()[k]) for k, v in learner.net.state_dict().items())
    assert precision.pick({"float32": 100.0, "bfloat16": 89.0}) == "bfloat16"
    assert precision.pick({"float32": 100.0, "bfloat16": 95.0}) == "float32"  # within the noise: float32


def test_each_segment_records_its_precision_and_an_old_run_resumes_in_float32(tmp_path):
    tiny = dict(total_frames=600, learning_starts=200, buffer_size=5_000, eval_every=10**9, eval_episodes=2,
                log_every=200, checkpoint_every=10**9, batch_size=16, threads=1)
    train(Config(env_id=SINGLE, algo="actrce", precision="auto", **tiny), tmp_path, progress=False)
    ckpt = load_checkpoint(tmp_path / "checkpoint.pt")
    (first,) = ckpt["counters"]["precision"]
    assert first["frame"] == 0 and first["precision"] in ("float32", "bfloat16") and set(first["probe_ms"]) == {"float32", "bfloat16"}
    assert json.loads((tmp_path / "config.json").read_text())["precision"] == "auto"
    # the same run as a run made before the field: no precision in its config or counters
    del ckpt["config"]["precision"], ckpt["counters"]["precision"]
    save_checkpoint(ckpt, tmp_path / "checkpoint.pt")
    train(Config(env_id=SINGLE, algo="actrce", **{**tiny, "total_frames": 1_000}), tmp_path, resume=True, progress=False)
    again = load_checkpoint(tmp_path / "checkpoint.pt")
    assert again["counters"]["precision"] == [{"frame": ckpt["counters"]["frame"], "precision": "float32"}]
    assert json.loads((tmp_path / "config.json").read_text())["precision"] == "float32"
    assert again["counters"]["updates"] > ckpt["counters"]["updates"]


def test_the_fused_conv_relu_is_the_module_stack_bit_for_bit(monkeypatch):
    torch.manual_seed(0)
    net, _ = build_network(EASY, "gru", frame=(84, 150))
    frames = torch.randint(0, 256, (16, 84, 150, 3), dtype=torch.uint8)
    goal = net.encoder(torch.zeros(16, dtype=torch.long))
    with torch.inference_mode():
        fused = net(frames, goal)[0]
    monkeypatch.setattr(networks, "FUSED_CONV_RELU", False)
    with torch.inference_mode():
        plain = net(frames, goal)[0]
    assert torch.equal(fused, plain)
    with torch.no_grad():
        assert torch.equal(net(frames, goal)[0], plain)


@pytest.mark.parametrize("algo, seed", [("actrce", 0), ("actrce", 1), ("dqn", 0), ("a3c", 0)])
def test_the_shipped_doom_agents_score_frames_as_before_the_fused_kernels(algo, seed, monkeypatch):
    """The shipped Doom agents' outputs on full protocol-size frames (shrunk in the net) are those of the
    module-by-module path, bit for bit, over a few recurrent steps: they act exactly as before."""
    agent = load_agent(shipped_checkpoint(EASY, algo, seed=seed))
    torch.manual_seed(seed)
    frames = torch.randint(0, 256, (4, 3, 168, 300, 3), dtype=torch.uint8)
    goal = agent.encode(["Go to the torch"] * 3)

    def play() -> list[torch.Tensor]:
        outs, state = [], None
        with torch.no_grad():
            for image in frames:
                out, state = agent.net(image, goal, state)
                outs.append(networks.action_scores(out))
        return outs

    fused = play()
    monkeypatch.setattr(networks, "FUSED_CONV_RELU", False)
    assert all(torch.equal(a, b) for a, b in zip(fused, play()))
