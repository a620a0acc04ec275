"""n-step returns for the recurrent Doom net (``DQNConfig.n_step``; not in the paper, which uses one-step targets)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from langgoal_baselines.config import DQNConfig
from langgoal_baselines.dqn import loss_for, n_step_targets, recurrent_dqn_loss
from langgoal_baselines.buffer import ReplayBuffer
from langgoal_baselines.encoders import InstructionTable, make_encoder
from langgoal_baselines.networks import DoomNet, KGWSingleNet
from langgoal_envs.kgw.language import kgw_language


def brute_force(reward, done, boundary, next_q, gamma, n):
    """The targets by their definition, one step at a time: the reference ``n_step_targets`` must equal."""
    steps, batch = reward.shape
    y = np.zeros((steps, batch))
    for b in range(batch):
        for t in range(steps):
            total, k = 0.0, 0
            while True:
                j = t + k
                if k == n:  # n rewards summed: bootstrap from the state after step t + n - 1
                    total += gamma**n * next_q[j - 1, b]
                    break
                if j >= steps or (k > 0 and boundary[j, b] and not done[j, b]):  # cut: the last state reached
                    total += gamma**k * next_q[j - 1, b]
                    break
                total += gamma**k * reward[j, b]
                if done[j, b] or (k == 0 and boundary[j, b]):  # terminal; or t's own episode is truncated at t
                    break
                k += 1
            y[t, b] = total
    return y


def as_t(*arrays):
    return [torch.as_tensor(np.asarray(a, dtype=np.float32)) for a in arrays]


def test_a_hand_worked_sequence():
    # steps 0-2 one episode, terminal at 2 (reward 1); steps 3-4 the next, cut by the sequence's end
    reward, done, boundary = [[0], [0], [1], [0], [0]], [[0], [0], [1], [0], [0]], [[0], [0], [1], [0], [0]]
    next_q = [[10], [20], [30], [40], [50]]
    y = n_step_targets(*as_t(reward, done, boundary, next_q), gamma=0.5, n=3)
    # y0 = 0 + .5*0 + .25*1 (terminal: no bootstrap); y1 = .5*1; y2 = 1; y3 = 0 + .5*0 + .25*50; y4 = .5*50
    assert y[:, 0].tolist() == [0.25, 0.5, 1.0, 12.5, 25.0]
    # a truncated episode (boundary at step 2 without a terminal): step 0 bootstraps from the state step 2 starts in
    y = n_step_targets(*as_t(reward, [[0]] * 5, boundary, next_q), gamma=0.5, n=3)
    assert y[0, 0] == 0 + 0.5 * 0 + 0.25 * 20 and y[1, 0] == 0 + 0.5 * 20


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_the_targets_equal_their_definition_on_random_sequences(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        steps, batch = 9, 4
        reward = rng.normal(size=(steps, batch)).round(2)
        boundary = rng.random((steps, batch)) < 0.25
        done = boundary & (rng.random((steps, batch)) < 0.6)  # a terminal step ends its episode: a boundary follows
        next_q = rng.normal(size=(steps, batch)).round(2)
        got = n_step_targets(*as_t(reward, done, boundary, next_q), gamma=0.9, n=n).numpy()
        want = brute_force(reward, done, boundary, next_q, 0.9, n)
        valid = ~(boundary & ~done)  # a truncated step's own target is masked by the loss
        np.testing.assert_allclose(got[valid], want[valid], rtol=1e-5, atol=1e-5)
        if n == 1:  # the one-step target, as the loss writes it for n_step=1
            one = reward + 0.9 * (1 - done) * (1 - boundary) * next_q
            np.testing.assert_allclose(got, one, rtol=1e-5, atol=1e-5)


def doom_batch(seed: int = 0):
    table = InstructionTable(kgw_language("single"), ["Reach red goal", "Reach blue lava"])
    torch.manual_seed(seed)
    net, target = (DoomNet(make_encoder("gru", table, 256), 3, height=60, width=108) for _ in range(2))
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(200, {"image": ((60, 108, 3), np.uint8)})
    for mission, steps in [(0, 7), (1, 5), (0, 9), (1, 6)]:
        frames = rng.integers(0, 255, (steps + 1, 60, 108, 3), dtype=np.uint8)
        rewards = np.zeros(steps, np.float32)
        rewards[-1] = 1.0
        buf.add_episode({"image": frames}, rng.integers(0, 3, steps), rewards, np.eye(steps, dtype=bool)[-1], mission)
    return net, target, buf.sample_sequences(4, 8, rng)


def test_the_loss_trains_with_n_steps_and_n_1_is_the_one_step_loss():
    net, target, batch = doom_batch()
    one, _ = recurrent_dqn_loss(net, target, batch, 0.99)
    assert torch.equal(one, recurrent_dqn_loss(net, target, batch, 0.99, n_step=1)[0])
    three, _ = recurrent_dqn_loss(net, target, batch, 0.99, n_step=3)
    assert torch.isfinite(three) and not torch.equal(one, three)  # rewards three steps ahead now reach the targets
    three.backward()
    assert net.lstm.weight_hh.grad.abs().sum() > 0
    assert loss_for(net, 3).keywords == {"n_step": 3} and loss_for(net) is recurrent_dqn_loss


def test_n_step_is_refused_where_it_cannot_apply():
    with pytest.raises(ValueError, match=r"n_step=3 on LangGoal/KGW-Single-v0: n-step returns need the recurrent Doom"):
        DQNConfig.for_env("LangGoal/KGW-Single-v0", n_step=3)
    with pytest.raises(ValueError, match=r"n_step=32 with sequence_length=32: n must be shorter than the sequence"):
        DQNConfig.for_env("LangGoal/Doom-Easy-v0", n_step=32)
    with pytest.raises(ValueError, match=r"n_step=0"):
        DQNConfig.for_env("LangGoal/Doom-Easy-v0", n_step=0)
    assert DQNConfig.for_env("LangGoal/Doom-Easy-v0", n_step=3).n_step == 3
    assert DQNConfig.for_env("LangGoal/KGW-Single-v0").n_step == 1  # the paper's one-step targets by default
    table = InstructionTable(kgw_language("single"), ["Reach red goal"])
    with pytest.raises(ValueError, match=r"n_step=2: n-step returns need the recurrent Doom net's sequences; KGWSingleNet"):
        loss_for(KGWSingleNet(make_encoder("gru", table, 128), 4), 2)


def test_an_n_step_run_says_so_in_its_entry_name_and_an_old_config_reads_as_one_step():
    from dataclasses import asdict

    from langgoal_baselines.submit import planned_entry_name

    name = planned_entry_name(DQNConfig.for_env("LangGoal/Doom-Easy-v0", n_step=3, frame="60x108"))
    assert "3-step returns" in name, name
    assert "step returns" not in planned_entry_name(DQNConfig.for_env("LangGoal/Doom-Easy-v0", frame="60x108"))
    saved = {k: v for k, v in asdict(DQNConfig.for_env("LangGoal/Doom-Easy-v0")).items() if k != "n_step"}
    assert DQNConfig.from_saved(saved).n_step == 1  # a run from before the field: the one-step targets it trained with
