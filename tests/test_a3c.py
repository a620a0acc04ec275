"""GA-A3C (langgoal_baselines.a3c): the loss, the actor-critic nets, Hogwild training with checkpoint and resume,
and the trained agent evaluated and submitted through the protocol like the DQN agents.

Training here runs a few thousand frames with two real worker processes: it proves the machinery, not the
learning (the learning check and speed figures are in baselines/README, from the bench and langgoal-train).
"""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import langgoal_envs  # noqa: F401
from langgoal_baselines import a3c
from langgoal_baselines.agent import build_network, load_agent
from langgoal_baselines.checkpoints import load_checkpoint
from langgoal_baselines.cli import algo_of, parser
from langgoal_baselines.config import parse_frame
from langgoal_baselines.networks import DoomNet, PolicyValue

SINGLE = "LangGoal/KGW-Single-v0"
COMPOSE = "LangGoal/KGW-Compose-v0"
EASY = "LangGoal/Doom-Easy-v0"
TINY = dict(workers=2, optimizer="adam", eval_every=10**9, eval_episodes=16, log_every=500, checkpoint_every=1_000)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def reference_loss(logits, values, actions, rewards, bootstrap, cfg):
    """The loss exactly as DeepRL-Grounding's a3c_train.py writes it, step by step (value weight 0.5 * 0.5 there)."""
    log_probs = torch.log_softmax(logits, 1)
    probs = torch.softmax(logits, 1)
    R = torch.tensor(float(bootstrap))
    vals = list(values) + [torch.tensor(float(bootstrap))]
    policy_loss, value_loss, gae = 0.0, 0.0, torch.tensor(0.0)
    for i in reversed(range(len(rewards))):
        R = cfg.gamma * R + rewards[i]
        advantage = R - vals[i]
        value_loss = value_loss + 0.5 * advantage.pow(2)
        delta = rewards[i] + cfg.gamma * vals[i + 1].detach() - vals[i].detach()
        gae = gae * cfg.gamma * cfg.gae_tau + delta
        entropy = -(log_probs[i] * probs[i]).sum()
        policy_loss = policy_loss - log_probs[i, actions[i]] * gae - cfg.entropy_coef * entropy
    return policy_loss + 0.5 * value_loss


@pytest.mark.parametrize("tau", [1.0, 0.9])
def test_loss_is_chaplot_et_al_s_with_its_value_weight(tau):
    gen = torch.Generator().manual_seed(0)
    logits = torch.randn(7, 3, generator=gen, requires_grad=True)
    values = torch.randn(7, generator=gen, requires_grad=True)
    actions = torch.tensor([0, 2, 1, 1, 0, 2, 2])
    rewards = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    # their code's effective value weight is 0.25 on the summed squared error
    cfg = a3c.Config(value_coef=0.25, gae_tau=tau, workers=1)
    loss, stats = a3c.a3c_loss(PolicyValue(logits, values), actions, rewards, 0.37, cfg)
    expected = reference_loss(logits, values, actions, rewards, 0.37, cfg)
    assert torch.allclose(loss, expected, atol=1e-5)
    grads = torch.autograd.grad(loss, (logits, values))
    want = torch.autograd.grad(expected, (logits, values))
    assert all(torch.allclose(a, b, atol=1e-5) for a, b in zip(grads, want))
    # the default weight (0.5) doubles the value term only
    loss_half, _ = a3c.a3c_loss(PolicyValue(logits, values), actions, rewards, 0.37, a3c.Config(gae_tau=tau, workers=1))
    assert torch.allclose(loss_half - loss, torch.tensor(0.25 * stats["value_loss"]), atol=1e-4)


@pytest.mark.parametrize("env_id", [SINGLE, COMPOSE])
def test_kgw_nets_take_actor_and_critic_heads(env_id):
    q_net, _ = build_network(env_id, "gru")
    net, table = build_network(env_id, "gru", head="actor-critic")
    assert {k for k in q_net.state_dict() if not k.startswith("head.")} == {k for k in net.state_dict() if not k.startswith("head.")}
    envs = gym.make_vec(env_id, num_envs=5, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    envs.close()
    out = net(torch.as_tensor(obs["image"]), net.encoder(torch.as_tensor(table.ids(list(obs["mission"])))),
              torch.as_tensor(obs["history"]) if "history" in obs else None)
    assert isinstance(out, PolicyValue) and out.logits.shape == (5, 5 if env_id == COMPOSE else 4) and out.value.shape == (5,)
    # near-uniform first policy (actor init std 0.01, as their code)
    assert torch.softmax(out.logits, 1).max() < 0.5
    with pytest.raises(ValueError, match="head='dueling'; choose one of"):
        build_network(env_id, "gru", head="dueling")
    with pytest.raises(ValueError, match="applies to the ViZDoom nets only"):
        build_network(env_id, "gru", frame=(4, 4))


def test_doom_actor_critic_net_unrolls_as_it_steps_and_reads_the_step():
    """The batched unroll a worker learns from gives what the step-by-step acting gave (same weights)."""
    from langgoal_envs.doom.language import doom_language

    from langgoal_baselines.encoders import InstructionTable, make_encoder

    table = InstructionTable(doom_language("single"))
    torch.manual_seed(0)
    net = DoomNet(make_encoder("gru", table, 256), 3, head="actor-critic", frame=(84, 150), max_steps=30).eval()
    assert net.fc.in_features == 64 * 3 * 7  # convs on 84x150
    images = torch.randint(0, 255, (6, 1, 168, 300, 3), dtype=torch.uint8)
    mission = table.strings[0]
    goal = net.encoder(torch.as_tensor(table.ids([mission] * 4)))
    one = net.encoder(torch.as_tensor(table.ids([mission])))
    with torch.no_grad():
        state, steps, states = None, [], []
        for t in range(4):  # one step at a time, carrying the state, as a worker acts
            out, state = net(images[t], one, state)
            steps.append(out)
            states.append(state)
        # a rollout that starts mid-episode unrolls from the state it was handed
        mid = net.unroll(images[2:4], net.encoder(torch.as_tensor(table.ids([mission] * 2))), torch.zeros(2, 1, dtype=torch.bool),
                         states[1])
        assert torch.allclose(mid.logits[:, 0], torch.cat([s.logits for s in steps[2:]]), atol=1e-5)
        assert int(state[2]) == 4
        seq = net.unroll(images[:4], goal, torch.zeros(4, 1, dtype=torch.bool))
        assert torch.allclose(seq.logits[:, 0], torch.cat([s.logits for s in steps]), atol=1e-5)
        assert torch.allclose(seq.value[:, 0], torch.cat([s.value for s in steps]), atol=1e-5)
        reset = net.reset_state(state, torch.tensor([True]))
        assert all(float(s.abs().sum()) == 0 for s in reset)
        late = (state[0], state[1], torch.tensor([30]))
        with pytest.raises(ValueError, match="reached step 31, past the 30 steps"):
            net(images[0], one, late)
    with pytest.raises(ValueError, match=r"frame=\(200, 150\); it must be \(H, W\) with 0 < H <= 168"):
        DoomNet(make_encoder("gru", table, 256), 3, frame=(200, 150))


def test_bad_config_names_the_value():
    for kwargs, message in ((dict(optimizer="rmsprop"), "optimizer='rmsprop'; choose one of"),
                            (dict(workers=0), "workers=0; it must be a positive int"),
                            (dict(frame="84"), "frame='84'; write HxW"),
                            (dict(gamma=1.5), r"gamma=1.5; it must be in \[0, 1\]"),
                            (dict(algo="dqn"), "algo='dqn' is a run of 'dqn'; A3CConfig is 'a3c''s"),
                            (dict(teachers="actrce"), "algo='a3c' learns from no advice")):
        with pytest.raises(ValueError, match=message):
            a3c.Config(**kwargs)
    assert parse_frame("84x150") == (84, 150) and parse_frame("") is None


def test_cli_takes_a3c_flags_and_resume_finds_the_run_s_algo(tmp_path):
    args = parser("a3c").parse_args(["--algo", "a3c", "--workers", "3", "--optimizer", "sgd", "--frame", "84x150",
                                     "--value-coef", "0.25"])
    assert (args.workers, args.optimizer, args.frame, args.value_coef) == (3, "sgd", "84x150", 0.25)
    with pytest.raises(SystemExit):
        parser("a3c").parse_args(["--optimizer", "rmsprop"])
    (tmp_path / "config.json").write_text(json.dumps({"algo": "a3c"}))
    assert algo_of(["--run-dir", str(tmp_path), "--resume"]) == "a3c"
    assert algo_of(["--run-dir", str(tmp_path)]) == "actrce" and algo_of(["--algo", "dqn"]) == "dqn"


@pytest.fixture(scope="module")
def a3c_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("a3c") / "run"
    first = a3c.train(a3c.Config(env_id=SINGLE, total_frames=2_000, **TINY), run, progress=False)
    saved = load_checkpoint(run / "checkpoint.pt", required=("config", "counters", "model", "optimizer"))
    # the command line of a resume may leave settings at their defaults: the run's own are used (seed 0 here)
    resumed = a3c.train(a3c.Config(env_id=SINGLE, total_frames=3_000, seed=7, **TINY), run, resume=True, progress=False)
    return run, first, saved, resumed


def test_hogwild_workers_train_the_shared_net_then_resume(a3c_run):
    run, first, saved, resumed = a3c_run
    assert first["frames"] >= 2_000 and first["updates"] > 0 and first["episodes"] > 0 and first["workers"] == 2
    assert saved["counters"]["frame"] == first["frames"] and saved["counters"]["updates"] == first["updates"]
    # Adam's shared state was stepped by the workers, once per update (Hogwild may lose an increment, never add one)
    steps = [float(e["step"]) for e in saved["optimizer"].values()]
    assert all(0.5 * first["updates"] < s <= first["updates"] for s in steps), (steps[:3], first["updates"])
    assert saved["metadata"]["net"] == {"head": "actor-critic"}
    assert load_checkpoint(run / "agent.pt")["metadata"]["seed"] == 0 and json.loads((run / "config.json").read_text())["seed"] == 0
    # the resumed segment's updates reached the shared weights, and the final agent holds them
    agent = torch.load(run / "agent.pt", weights_only=True)
    final = torch.load(run / "checkpoint.pt", weights_only=True)
    assert all(torch.equal(agent["model"][k], v) for k, v in final["model"].items())
    assert not torch.equal(agent["model"]["head.actor.weight"], saved["model"]["head.actor.weight"])
    rows = _rows(run / "progress.csv")
    frames = [int(r["frame"]) for r in rows]
    assert frames == sorted(set(frames)), "progress rows duplicated or out of order after the resume"
    assert any(f <= first["frames"] for f in frames) and frames[-1] >= 3_000
    assert all(r["workers"] == "2" for r in rows) and float(rows[-1]["entropy"]) > 0
    after = [r for r in rows if int(r["frame"]) > first["frames"]]
    assert after and int(after[0]["updates"]) > first["updates"], "the resumed run restarted its counters"
    assert resumed["frames"] >= 3_000 and resumed["updates"] > first["updates"]
    ev = _rows(run / "eval.csv")
    assert int(ev[0]["frame"]) == 0 and int(ev[-1]["frame"]) == resumed["frames"]
    assert any(p.name.startswith("events.") for p in (run / "tb").iterdir())


def test_trained_agent_evaluates_and_submits_through_the_protocol(a3c_run, tmp_path):
    from langgoal_envs.evaluation import Protocol, evaluate
    from langgoal_envs.evaluation.submission import load, validate

    from langgoal_baselines.submit import RunAgents, submit_runs

    run, _, _, resumed = a3c_run
    agent = load_agent(run / "agent.pt")
    assert agent.metadata["algo"] == "a3c" and agent.name == "a3c-gru"
    env = gym.make(SINGLE)
    obs, _ = env.reset(seed=1)
    assert env.action_space.contains(agent.act(obs))
    small = Protocol(episodes_per_split={"kgw": 12, "doom": 4})
    rows = evaluate(RunAgents({0: str(run / "agent.pt")}), [SINGLE], "train", training_seed=0, protocol=small,
                    progress=False)[SINGLE]["train"]
    assert len(rows) == 12 and all(set(r) >= {"success", "length"} for r in rows)
    report = submit_runs([run], tmp_path / "sub.json", protocol=small)
    data = load(report["path"])
    validate(data, small)
    meta = data["metadata"]
    assert meta["agent"] == "GA-A3C (gru, KGW-Single-v0, adam)" and meta["advice_budget"] is None
    assert meta["training_frames"] == resumed["frames"] and "2 workers" in meta["description"]


def test_a_resume_of_a_missing_a3c_run_creates_nothing(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        a3c.train(a3c.Config(**TINY), tmp_path / "absent", resume=True, progress=False)
    assert not (tmp_path / "absent").exists()


def test_the_default_sgd_run_keeps_no_optimizer_state_and_resumes(tmp_path):
    """SGD (their code, the default) has no state to share or checkpoint; a resumed run goes on updating."""
    run = tmp_path / "sgd"
    small = dict(env_id=SINGLE, workers=1, eval_every=10**9, eval_episodes=4, log_every=200, checkpoint_every=300)
    first = a3c.train(a3c.Config(total_frames=600, **small), run, progress=False)
    saved = load_checkpoint(run / "checkpoint.pt", required=("config", "counters", "model", "optimizer"))
    assert saved["config"]["optimizer"] == "sgd" and saved["optimizer"] == {}
    resumed = a3c.train(a3c.Config(total_frames=900, **small), run, resume=True, progress=False)
    assert resumed["frames"] >= 900 and resumed["updates"] > first["updates"]
    final = torch.load(run / "checkpoint.pt", weights_only=True)["model"]
    assert any(not torch.equal(final[k], v) for k, v in saved["model"].items())
    (run / "checkpoint.pt").unlink()  # lost with its machine: the light copy goes on
    light = a3c.train(a3c.Config(total_frames=1200, **small), run, resume=True, progress=False)
    assert light["frames"] >= 1200 and light["updates"] > resumed["updates"]
    segments = load_checkpoint(run / "checkpoint.pt", required=("counters",))["counters"]["segments"]
    assert [s["light"] for s in segments] == [False, True]


@pytest.mark.skipif(importlib.util.find_spec("vizdoom") is None, reason="vizdoom not installed")
def test_doom_easy_smoke_on_shrunk_frames(tmp_path):
    """A few hundred Doom-Easy frames on 84x150 frames; the agent then plays the protocol's full 168x300 frames."""
    run = tmp_path / "doom"
    summary = a3c.train(a3c.Config(env_id=EASY, total_frames=200, workers=2, frame="84x150", eval_every=10**9,
                                   eval_episodes=2, log_every=100, checkpoint_every=10**9), run, progress=False)
    assert summary["frames"] >= 200 and summary["updates"] > 0
    agent = load_agent(run / "agent.pt")
    assert agent.net.frame == (84, 150) and agent.metadata["net"] == {"head": "actor-critic", "frame": [84, 150]}
    env = gym.make(EASY)
    try:
        obs, _ = env.reset(seed=0)
        assert obs["image"].shape == (168, 300, 3)
        agent.reset(seed=0)
        for _ in range(3):
            obs, *_ = env.step(agent.act(obs))
        assert int(agent._state[2]) == 3  # the time embedding's step travels with the agent's state
    finally:
        env.close()
    assert np.isfinite(json.loads((run / "summary.json").read_text())["fps"])


def test_a3c_entry_point_is_registered_and_names_what_is_shipped():
    from importlib.metadata import entry_points

    from langgoal_baselines.agent import a3c as a3c_entry
    from langgoal_baselines.agent import shipped_checkpoint

    assert "a3c" in {ep.name for ep in entry_points(group="langgoal.agents")}
    shipped = shipped_checkpoint(SINGLE, "a3c", seed=1)  # the two-seed KGW-Single entry's second agent
    agent = a3c_entry(SINGLE, training_seed=1)
    assert (agent.metadata["algo"], agent.metadata["seed"], agent.net.head.__class__.__name__) == ("a3c", 1, "ActorCritic")
    assert shipped.exists()
    # an env without an A3C checkpoint: the error names the files that are shipped
    with pytest.raises(FileNotFoundError, match=r"no shipped a3c/gru checkpoint for 'LangGoal/KGW-Compose-v0'.*shipped: \["):
        a3c_entry("LangGoal/KGW-Compose-v0")


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
def test_an_update_on_a_rewarded_rollout_makes_its_actions_likelier_in_the_shared_net(optimizer):
    """The worker's update path: loss on the local copy, gradient onto the shared parameters, shared Adam state."""
    import copy

    cfg = a3c.Config(optimizer=optimizer, workers=1)
    torch.manual_seed(0)
    shared_net, table = build_network(SINGLE, "gru", head="actor-critic")
    shared_net.share_memory()
    opt_state = a3c.shared_optimizer_state(cfg, shared_net)
    params = {n: p.data for n, p in shared_net.named_parameters()}
    # a worker's view: its own copy, and a net whose parameters are the shared tensors
    local = copy.deepcopy(shared_net)
    model = copy.deepcopy(shared_net)
    for name, p in model.named_parameters():
        p.data = params[name]
    opt = a3c.make_optimizer(cfg, model, opt_state)
    env = gym.make(SINGLE)
    obs, _ = env.reset(seed=3)
    image = torch.as_tensor(obs["image"])
    ids = torch.as_tensor(table.ids([obs["mission"]]))
    rollout = a3c.Rollout(ids, None, [image] * 3, [], [2, 2, 2], [0.0, 0.0, 1.0], 0.0)

    def p_action() -> float:
        with torch.no_grad():
            return float(torch.softmax(shared_net(image[None], shared_net.encoder(ids)).logits, 1)[0, 2])

    before, weights = p_action(), shared_net.head.actor.weight.clone()
    for _ in range(20):
        local.load_state_dict(model.state_dict())
        a3c.learn(local, model, opt, rollout, cfg)
    assert p_action() > before + 0.005, (before, p_action())  # rewarded actions become likelier
    assert not torch.equal(shared_net.head.actor.weight, weights)  # the update landed in the shared storage
    if optimizer == "adam":
        assert all(float(e["step"]) == 20 for e in opt_state.values()) and float(opt_state["head.actor.weight"]["exp_avg_sq"].sum()) > 0
    else:
        assert opt_state == {}
