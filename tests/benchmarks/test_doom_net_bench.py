"""Doom learner speed (pytest-benchmark): one Double-DQN step of the recurrent Doom net, and its levers.

Run ``pytest tests/benchmarks/test_doom_net_bench.py --benchmark-enable`` and compare within the group:

* ``unroll``: the fused unroll (``DoomNet.unroll``: ``torch.lstm`` between episode starts) against the
  reference, one ``LSTMCell`` call per frame; both train on the same 32-frame sequence with two episode
  starts, one thread.
* ``shrink``: acting's frame shrink to the default 84x150, block sums against area pooling (equal outputs).
* ``convs``: the conv stack's training step plus a target forward on 32 frames, float32 against bfloat16
  autocast (float32 weights and optimizer), the lever issue 15 asked to measure.

With benchmarks disabled each body runs once and checks its outputs (the fused and reference unrolls
agree; the bfloat16 forward stays close to float32). No timing is asserted.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

pytest.importorskip("langgoal_baselines")

from langgoal_baselines.dqn import Config, build_learner, recurrent_dqn_loss  # noqa: E402
from langgoal_baselines.networks import DoomNet  # noqa: E402

FRAME = (60, 108)


def cell_by_cell_unroll(net: DoomNet, images, goal, starts, state=None):
    """The reference unroll of a Q-head ``DoomNet``: one LSTM cell call per frame."""
    steps, batch = images.shape[:2]
    feats = net.features(images.flatten(0, 1), goal).view(steps, batch, -1)
    state = net.initial_state(batch) if state is None else state
    out = []
    for t in range(steps):
        y, state = net._step(feats[t], net.reset_state(state, starts[t]))
        out.append(y)
    return torch.stack(out)


@pytest.fixture(scope="module")
def learner():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    net, target, _, optimizer = build_learner(Config.for_env("LangGoal/Doom-Easy-v0", frame="x".join(map(str, FRAME))))
    rng = np.random.default_rng(0)
    steps = 32
    start = np.zeros((steps, 1), bool)
    start[0] = start[12] = True
    batch = {"mission": rng.integers(0, 4, (steps, 1)), "obs": {"image": rng.integers(0, 256, (steps, 1, *FRAME, 3), dtype=np.uint8)},
             "start": start, "action": rng.integers(0, 3, (steps, 1)), "reward": np.zeros((steps, 1), np.float32),
             "terminated": np.zeros((steps, 1), bool)}
    return net, target, optimizer, batch


@pytest.mark.benchmark(group="unroll")
@pytest.mark.parametrize("unroll", ["fused", "cell-by-cell"])
def test_dqn_step(benchmark, learner, unroll, monkeypatch):
    net, target, optimizer, batch = learner
    if unroll == "cell-by-cell":
        monkeypatch.setattr(DoomNet, "unroll", cell_by_cell_unroll)

    def step() -> float:
        loss, _ = recurrent_dqn_loss(net, target, batch, 0.99)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        return float(loss)

    assert np.isfinite(benchmark(step))
    with torch.no_grad():
        images = torch.as_tensor(batch["obs"]["image"])
        goal = net.encoder(torch.as_tensor(batch["mission"]).reshape(-1))
        starts = torch.as_tensor(batch["start"])
        assert torch.allclose(DoomNet.unroll(net, images, goal, starts), cell_by_cell_unroll(net, images, goal, starts), atol=1e-5)


@pytest.mark.benchmark(group="convs")
@pytest.mark.parametrize("dtype", ["float32", "bfloat16"])
def test_conv_stack_step(benchmark, dtype):
    torch.set_num_threads(1)
    torch.manual_seed(0)
    convs = nn.Sequential(nn.Conv2d(3, 128, 8, 4), nn.ReLU(), nn.Conv2d(128, 64, 4, 2), nn.ReLU(), nn.Conv2d(64, 64, 4, 2), nn.ReLU())
    optimizer = torch.optim.Adam(convs.parameters(), fused=True)
    x = torch.rand(32, 3, *FRAME)
    low = dtype == "bfloat16"

    def forward() -> torch.Tensor:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=low):
            return convs(x).float()

    def step() -> torch.Tensor:
        loss = forward().sum()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        with torch.no_grad():
            return forward()  # the target net's pass

    out = benchmark.pedantic(step, rounds=3, iterations=1) if low else benchmark(step)
    with torch.no_grad():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=False):
            reference = convs(x)
    assert out.shape == reference.shape and torch.allclose(out, reference, rtol=0.05, atol=0.05)


@pytest.mark.benchmark(group="shrink")
@pytest.mark.parametrize("how", ["blocks", "pooled"])
def test_shrink_to_the_default_frame(benchmark, how):
    """Acting's frame shrink, 16 full frames (168x300) to the default 84x150: strided block sums against area pooling."""
    import torch.nn.functional as F

    from langgoal_baselines.networks import shrink_by_blocks

    torch.set_num_threads(1)
    torch.manual_seed(0)
    frames = torch.randint(0, 256, (16, 168, 300, 3), dtype=torch.uint8)

    def pooled() -> torch.Tensor:
        x = F.interpolate(frames.permute(0, 3, 1, 2).float(), size=(84, 150), mode="area")
        return x.round_().to(torch.uint8).permute(0, 2, 3, 1)

    out = benchmark(lambda: shrink_by_blocks(frames, 2, 2)) if how == "blocks" else benchmark(pooled)
    assert torch.equal(out.contiguous(), pooled().contiguous())
