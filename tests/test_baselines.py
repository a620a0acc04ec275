"""Smoke tests of the reference agents (langgoal_baselines): the loop, the relabelling, checkpoint/resume, encoders.

Each training here runs a few thousand frames: it proves the machinery, not
the learning (the reproduction runs are benchmarks, see baselines/README).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import langgoal_envs  # noqa: F401
from langgoal_baselines.agent import QAgent, build_network, load_agent
from langgoal_baselines.buffer import ReplayBuffer, pack, unpacked
from langgoal_baselines.dqn import Config, advice_teachers, epsilon, recurrent_dqn_loss, train
from langgoal_baselines.encoders import InstructionTable, UnseenInstructionError, make_encoder, trained_instructions
from langgoal_baselines.networks import DoomNet, KGWComposeNet
from langgoal_envs.kgw.language import kgw_language

SINGLE = "LangGoal/KGW-Single-v0"
COMPOSE = "LangGoal/KGW-Compose-v0"
TINY = dict(total_frames=3_000, learning_starts=500, buffer_size=20_000, eval_every=10**9, eval_episodes=16,
            log_every=1_000, checkpoint_every=10**9, batch_size=32)


def _read(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def actrce_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("actrce")
    summary = train(Config(env_id=SINGLE, algo="actrce", **TINY), run, progress=False)
    return run, summary


def test_training_loop_writes_logs_checkpoint_and_agent(actrce_run):
    run, summary = actrce_run
    assert summary["frames"] >= 3_000 and summary["updates"] > 0 and summary["episodes"] > 0
    rows = _read(run / "progress.csv")
    assert [int(r["frame"]) for r in rows] == sorted(int(r["frame"]) for r in rows) and len(rows) >= 2
    assert float(rows[-1]["epsilon"]) < 1.0
    ev = _read(run / "eval.csv")
    assert int(ev[0]["frame"]) == 0 and int(ev[-1]["frame"]) == summary["frames"]
    # the share of episodes the env ended (a goal or lava entered) bounds the success share from above
    assert all(float(r["success"]) <= float(r["terminated"]) <= 1.0 for r in ev) and float(ev[0]["terminated"]) > 0
    assert any(p.name.startswith("events.") for p in (run / "tb").iterdir())
    agent = load_agent(run / "agent.pt")
    env = gym.make(SINGLE)
    obs, _ = env.reset(seed=3)
    assert env.action_space.contains(agent.act(obs))


def _final_cell(image: np.ndarray) -> tuple[int, int]:
    """(function, colour) of the tile under the agent in a KGW image (9, 9, 7)."""
    r, c = np.argwhere(image[:, :, 6] == 1)[0]
    cell = image[r, c]
    function = int(np.argmax(cell[:3]))
    colour = int(np.argmax(cell[3:6])) if function else -1
    return function, colour


def _expected_last_reward(mission: str, function: int, colour: int, terminated: bool) -> float:
    """The single-goal reward rule, re-derived from the final observation only (independent of the env's code)."""
    colours = ("red", "blue", "green")
    words = mission.split()
    if words[0] == "Reach":
        wanted = 1 if words[2] == "goal" else 2
        return float(function == wanted and colour == colours.index(words[1]))
    avoided = 2 if words[2] == "lava" else 1
    return float(function != avoided)  # judged at the episode's end (terminal or truncated)


def _episodes(buf: dict) -> list[slice]:
    starts = list(np.flatnonzero(buf["start"])) + [len(buf["start"])]
    return [slice(a, b) for a, b in zip(starts[:-1], starts[1:])]


def test_relabelled_transitions_carry_advice_and_recomputed_rewards(actrce_run):
    run, summary = actrce_run
    state = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False)
    buf, strings = unpacked(state["buffer"]), state["instructions"]
    assert buf["added"] == buf["size"], "the test needs a buffer that never wrapped"
    episodes = _episodes(buf)
    # actrce: the episode under its mission + one knowledgeable + one discouraging advice each
    assert len(episodes) == 3 * summary["episodes"]
    language = kgw_language("single")
    missions = {strings[int(buf["mission"][e.start])] for e in episodes}
    assert missions - set(language.instructions("train")), "no advice beyond the training missions was stored"
    negative = positive = 0
    for e in episodes:
        mission = strings[int(buf["mission"][e.start])]
        rewards = buf["reward"][e]
        function, colour = _final_cell(buf["next_obs"]["image"][e.stop - 1])
        assert rewards[:-1].sum() == 0
        assert rewards[-1] == _expected_last_reward(mission, function, colour, bool(buf["terminated"][e.stop - 1]))
        # the copies of one episode share states and actions, only mission and rewards differ
        negative += rewards.sum() == 0
        positive += rewards.sum() == 1
    assert negative >= summary["episodes"]  # every discouraging advice earns 0
    assert positive >= summary["episodes"]  # every knowledgeable advice earns 1


def test_relabelled_compose_episodes_end_where_a_flag_ends_the_advice(tmp_path):
    """A flag ends an episode only if its mission then holds; the stored advice copies follow that rule.

    Checked from the stored data alone: a flag transition terminates exactly when the
    copy's mission holds with the episode ended, given what the history vector says
    was reached, or when lava / a second goal ended it anyway.
    """
    summary = train(Config(env_id=COMPOSE, algo="actrce", **{**TINY, "total_frames": 1_500, "learning_starts": 10**9}), tmp_path,
                    progress=False)
    state = torch.load(tmp_path / "checkpoint.pt", map_location="cpu", weights_only=False)
    buf, strings = unpacked(state["buffer"]), state["instructions"]
    assert buf["added"] == buf["size"]
    language = kgw_language("compose")
    from langgoal_envs.kgw.rules import ENDED_BIT, FLAG, TERMINATES

    flags = np.flatnonzero(buf["action"][: buf["size"]] == FLAG)
    assert len(flags) > 100  # epsilon is near 1 early on: about a fifth of the actions flag
    shortened = 0
    for i in flags:
        mask = int(np.dot(buf["next_obs"]["history"][i], 1 << np.arange(6)))
        holds = language.table[language.index(strings[int(buf["mission"][i])]), mask | ENDED_BIT]
        assert bool(buf["terminated"][i]) == bool(holds or TERMINATES["compose"][mask])
    for e in _episodes(buf):
        shortened += not buf["terminated"][e.stop - 1] and e.stop - e.start < 50
    assert summary["advice_episodes"] > 0 and shortened > 0  # some copies end where only the played mission's flag ended


def test_dqn_stores_only_its_own_missions(tmp_path):
    summary = train(Config(env_id=SINGLE, algo="dqn", **{**TINY, "total_frames": 1_000}), tmp_path, progress=False)
    state = torch.load(tmp_path / "checkpoint.pt", map_location="cpu", weights_only=False)
    buf = unpacked(state["buffer"])
    episodes = _episodes(buf)
    assert len(episodes) == summary["episodes"] and summary["advice_episodes"] == 0
    train_split = set(kgw_language("single").instructions("train"))
    assert {state["instructions"][int(buf["mission"][e.start])] for e in episodes} <= train_split


def test_advice_budget_stops_relabelling(tmp_path):
    summary = train(Config(env_id=SINGLE, algo="actrce", advice_fraction=0.25, **{**TINY, "total_frames": 2_000}), tmp_path, progress=False)
    assert 0 < summary["advice_episodes"] < 2 * summary["episodes"]


def test_curves_cut_at_max_frames_and_keep_the_latest_point_per_frame(tmp_path):
    from langgoal_baselines.plots import curve_points, learning_curve
    from langgoal_baselines.submit import learning_curve as submission_curve

    (tmp_path / "eval.csv").write_text("frame,wall,split,episodes,success,mean_length\n0,0,train,8,0.1,5\n100,1,train,8,0.2,5\n"
                                       "100,2,train,8,0.3,5\n100,2,test,8,0.9,5\n200,3,train,8,0.4,5\n")
    (tmp_path / "progress.csv").write_text("frame,train_success\n50,0.05\n150,0.15\n250,0.25\n")
    ev, pr = curve_points(tmp_path, max_frames=150)
    assert ev == [(0, 0.1), (100, 0.2), (100, 0.3)] and pr == [(50, 0.05), (150, 0.15)]
    assert submission_curve(tmp_path) == [(0, 0.1), (100, 0.3), (200, 0.4)]
    assert learning_curve([tmp_path], tmp_path / "c.png", max_frames=150).stat().st_size > 0


def test_progress_plot_draws_a_column_and_names_the_columns_it_lacks(tmp_path):
    from langgoal_baselines.plots import progress_plot

    (tmp_path / "progress.csv").write_text("frame,entropy,loss\n50,1.09,\n150,0.7,0.2\n")
    png = progress_plot([tmp_path], "entropy", tmp_path / "e.png", labels=["run"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    progress_plot([tmp_path], "loss", tmp_path / "l.png")  # a blank cell (no update yet) is skipped
    with pytest.raises(ValueError, match=r"no column 'q'; its columns: \['entropy', 'frame', 'loss'\]"):
        progress_plot([tmp_path], "q", tmp_path / "q.png")


def test_progress_plot_reads_the_monitor_log_and_only_its_train_rows(tmp_path, monkeypatch):
    from langgoal_baselines import plots

    (tmp_path / "eval.csv").write_text("frame,wall,split,episodes,success,mean_length,terminated\n"
                                       "0,1,train,240,0.0,30,0.25\n100,2,test,240,0.5,20,0.9\n200,3,train,240,0.3,20,0.5\n")
    drawn = []
    real = plots._axes

    def spy():
        fig, ax = real()
        original = ax.plot
        ax.plot = lambda *a, **k: drawn.append(a) or original(*a, **k)
        return fig, ax

    monkeypatch.setattr(plots, "_axes", spy)
    png = plots.progress_plot([tmp_path], "terminated", tmp_path / "t.png", log="eval.csv", ylim=(0, 1))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert drawn == [((0, 200), (0.25, 0.5))]  # the test split's row is not drawn
    with pytest.raises(ValueError, match=r"log must be one of \('progress.csv', 'eval.csv'\), not 'evals.csv'"):
        plots.progress_plot([tmp_path], "terminated", tmp_path / "t.png", log="evals.csv")


def test_init_from_starts_from_the_pretrained_weights(actrce_run, tmp_path):
    run, _ = actrce_run
    # no gradient step: the run's final weights are the ones it started from
    cfg = Config(env_id=SINGLE, algo="actrce-minus", init_from=str(run / "agent.pt"), **{**TINY, "total_frames": 500, "learning_starts": 10**9})
    train(cfg, tmp_path / "from-pretrained", progress=False)
    before = torch.load(run / "agent.pt", weights_only=False)["model"]
    after = torch.load(tmp_path / "from-pretrained" / "agent.pt", weights_only=False)["model"]
    assert before.keys() == after.keys() and all(torch.equal(before[k], after[k]) for k in before)
    fresh = build_network(SINGLE, "gru")[0].state_dict()
    assert not torch.equal(fresh["head.0.weight"], after["head.0.weight"])
    with pytest.raises(ValueError, match=r"holds a 'gru' goal encoder; this run has encoder='onehot'"):
        train(Config(env_id=SINGLE, encoder="onehot", init_from=str(run / "agent.pt"), **TINY), tmp_path / "bad", progress=False)


def test_resume_after_kill_loses_nothing_before_the_checkpoint(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "langgoal_baselines.cli", "--env", SINGLE, "--algo", "actrce", "--frames", "5000",
           "--run-dir", str(run), "--checkpoint-every", "1500", "--log-every", "500", "--eval-every", "100000000",
           "--eval-episodes", "16", "--learning-starts", "500", "--buffer-size", "20000", "--no-progress", "--no-submission"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ckpt = run / "checkpoint.pt"
    deadline = time.time() + 600  # generous: on a loaded machine the first checkpoint can take minutes
    reached = False
    while time.time() < deadline and proc.poll() is None and not reached:
        if ckpt.exists():
            reached = torch.load(ckpt, map_location="cpu", weights_only=False)["counters"]["frame"] >= 1500
        time.sleep(0.2)
    if not reached and proc.poll() is None:
        proc.kill()
        pytest.fail("no checkpoint at frame 1500 within 600 s")
    assert proc.poll() is None, f"training ended before it could be killed: {proc.stderr.read().decode()[-2000:]}"
    time.sleep(1.0)  # let it run past the checkpoint, so rows after it exist to be dropped
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    saved = torch.load(ckpt, map_location="cpu", weights_only=False)
    at = saved["counters"]["frame"]
    assert at < 5000
    subprocess.run(cmd + ["--resume"], check=True, stdout=subprocess.DEVNULL, timeout=300)
    rows = _read(run / "progress.csv")
    frames = [int(r["frame"]) for r in rows]
    assert frames == sorted(set(frames)), "progress rows duplicated or out of order after the resume"
    assert any(f <= at for f in frames) and frames[-1] >= 5000
    after = [r for r in rows if int(r["frame"]) > at]
    assert int(after[0]["updates"]) > saved["counters"]["updates"], "the resumed run restarted its counters"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] >= 5000 and summary["updates"] > saved["counters"]["updates"]
    assert (run / "curve.png").stat().st_size > 0


def test_a_run_s_initial_weights_follow_its_seed(tmp_path):
    """The nets are built after the seed is set: the same seed starts from the same weights, another seed not."""
    few = {**TINY, "total_frames": 32, "learning_starts": 10**9, "eval_episodes": 2}
    weights = {}
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        train(Config(env_id=SINGLE, algo="dqn", seed=seed, **few), tmp_path / name, progress=False)
        weights[name] = load_agent(tmp_path / name / "agent.pt").net.state_dict()
    assert all(torch.equal(weights["a"][k], weights["b"][k]) for k in weights["a"])
    assert not all(torch.equal(weights["a"][k], weights["c"][k]) for k in weights["a"])


def test_teacher_k_zero_relabels_with_every_achieved_description():
    """teacher_k=0: one advice copy per description of what was achieved (section 3); discouraging keeps its own k."""
    language = kgw_language("compose")
    info = {"achieved_mask": 0b000001, "ended": True}  # reached the red goal only, then the episode ended
    achieved = language.achieved(info)
    assert "Reach red goal" in achieved and len(achieved) >= 5
    rng = np.random.default_rng(0)
    know, disc = advice_teachers(Config(env_id=COMPOSE, algo="actrce", teacher_k=0))
    assert [a.instruction for a in know.advise(language, info, rng)] == achieved
    assert len(disc.advise(language, info, rng)) == 1
    know, disc = advice_teachers(Config(env_id=COMPOSE, algo="actrce", teacher_k=2, discouraging_k=3))
    assert len(know.advise(language, info, rng)) == 2 and len(disc.advise(language, info, rng)) == 3
    assert advice_teachers(Config(algo="dqn", teacher_k=0)) == ()
    with pytest.raises(ValueError, match="teacher_k=-1"):
        Config(teacher_k=-1)
    with pytest.raises(ValueError, match="discouraging_k=-2"):
        Config(discouraging_k=-2)


def test_changed_settings_are_what_the_flags_changed_from_the_env_s_defaults():
    """A submission's name and description say which settings differ from langgoal-train's for that env."""
    from dataclasses import asdict

    from langgoal_baselines import a3c, dqn
    from langgoal_baselines.submit import changed_settings, settings_flags

    kgw = asdict(Config(env_id=SINGLE, total_frames=5, seed=3, eval_every=7, threads=1, checkpoint_every=9))
    assert changed_settings(kgw) == {}  # length, seed and schedules are not the agent's settings
    assert changed_settings({**kgw, "learning_rate": 3e-4, "teacher_k": 0}) == {"learning_rate": 3e-4, "teacher_k": 0}
    easy = "LangGoal/Doom-Easy-v0"
    assert changed_settings(asdict(dqn.Config.for_env(easy, algo="dqn", frame="60x108"))) == {}  # the preset is the default
    # every 16 frames with its own derived target sync (500 updates) changes one setting; an explicit sync is a second
    assert changed_settings(asdict(dqn.Config.for_env(easy, algo="dqn", train_every=16))) == {"train_every": 16}
    both = changed_settings(asdict(dqn.Config.for_env(easy, algo="dqn", train_every=16, target_sync_frames=2_000)))
    assert settings_flags(both) == "--train-every 16, --target-sync-frames 2000"
    # a key an older run's config.json lacks is not a change
    assert changed_settings({k: v for k, v in kgw.items() if k != "discouraging_k"}) == {}
    adam = asdict(a3c.Config(env_id=easy, optimizer="adam", workers=5, frame="60x108"))
    assert changed_settings(adam) == {"optimizer": "adam"}  # the worker count is stated apart, in the description


def test_epsilon_schedule():
    cfg = Config()
    assert epsilon(cfg, 0) == 1.0 and epsilon(cfg, 10_000) == pytest.approx(0.01) and epsilon(cfg, 10**6) == pytest.approx(0.01)
    assert epsilon(cfg, 5_000) == pytest.approx(0.505)


def test_bad_config_names_the_value():
    with pytest.raises(ValueError, match="algo='a3c'"):
        Config(algo="a3c")
    table = InstructionTable(kgw_language("single"))
    with pytest.raises(ValueError, match="'lstm2'"):
        make_encoder("lstm2", table, 16)


def test_onehot_refuses_unseen_instructions():
    net, table = build_network(COMPOSE, "onehot")
    agent = QAgent(net, table)
    env = gym.make(COMPOSE, instructions="test")
    obs, _ = env.reset(seed=0)
    assert obs["mission"] not in trained_instructions(kgw_language("compose"))
    with pytest.raises(UnseenInstructionError, match="cannot represent"):
        agent.act(obs)
    train_obs, _ = gym.make(COMPOSE).reset(seed=0)
    assert 0 <= agent.act(train_obs) < 5
    synonym = {**train_obs, "mission": "Approach red goal"}
    with pytest.raises(UnseenInstructionError):
        agent.act(synonym)


def test_gru_reads_unseen_instructions_and_synonyms():
    net, table = build_network(COMPOSE, "gru")
    agent = QAgent(net, table)
    obs, _ = gym.make(COMPOSE, instructions="test-syn").reset(seed=1)
    assert 0 <= agent.act(obs) < 5
    assert obs["mission"] in table.strings  # added to the table on the fly



def test_act_encodes_the_mission_once_per_episode_with_unchanged_actions():
    from langgoal_baselines.agent import actrce_dqn, batch_of_one, q_values

    agent = actrce_dqn(COMPOSE)
    calls = []
    agent.net.encoder.register_forward_hook(lambda *_: calls.append(1))
    env = gym.make(COMPOSE)
    steps = 0
    for episode in range(2):
        agent.reset(seed=episode)
        obs, _ = env.reset(seed=episode)
        done = False
        while not done:
            with torch.no_grad():
                expected = int(q_values(agent.net, agent.table, batch_of_one(obs)).argmax(1)[0])  # encodes afresh
            assert agent.act(obs) == expected
            obs, _, terminated, truncated, _ = env.step(expected)
            steps, done = steps + 1, terminated or truncated
        # one fresh encoding per q_values call, one cached encoding per episode for act
        assert len(calls) == steps + episode + 1
    # act_batch keeps its encoding while the batch's missions stay the same (a lockstep group's)
    before = len(calls)
    batch = batch_of_one(obs)
    first = agent.act_batch(batch)
    assert np.array_equal(agent.act_batch(batch), first) and len(calls) == before + 1
    agent.act_batch({**batch, "mission": ["Reach red goal"]})
    assert len(calls) == before + 2


def test_pretrained_encoder_loads_offline_and_caches():
    assert os.environ.get("HF_HUB_OFFLINE") == "1"
    table = InstructionTable(kgw_language("single"))
    enc = make_encoder("pretrained", table, 128)
    assert enc.cache.shape == (len(table), 384)
    frozen = [p for p in enc.parameters() if p.requires_grad]
    assert {id(p) for p in frozen} == {id(p) for p in enc.projection.parameters()}, "only the projection learns"
    cache = enc.cache.clone()
    ids = torch.as_tensor(table.ids(["Reach red goal", "Reach crimson goal", "Reach blue lava"]))
    assert len(table) == cache.shape[0] + 1 and torch.equal(enc.cache[: len(cache)], cache)  # new one appended, old kept
    e = enc.cache[ids]
    cos = torch.nn.functional.cosine_similarity
    assert cos(e[0], e[1], dim=0) > cos(e[0], e[2], dim=0), "a synonym should sit closer than another instruction"
    out = enc(ids)
    assert out.summary.shape == (3, 128)


def test_compose_net_attends_over_words():
    net, table = build_network(COMPOSE, "gru")
    assert isinstance(net, KGWComposeNet) and net.encoder.rnn.bidirectional
    env = gym.make_vec(COMPOSE, num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=0)
    ids = torch.as_tensor(table.ids(obs["mission"]))
    goal = net.encoder(ids)
    q = net(torch.as_tensor(obs["image"]), goal, torch.as_tensor(obs["history"]))
    assert q.shape == (4, 5) and torch.isfinite(q).all()
    with pytest.raises(ValueError, match="history"):
        net(torch.as_tensor(obs["image"]), goal)


@pytest.mark.parametrize("env_id", [SINGLE, COMPOSE])
def test_kgw_nets_see_every_cell(env_id):
    """Moving one tile anywhere on the grid changes the Q-values (no cell falls between strides)."""
    torch.manual_seed(0)
    net, table = build_network(env_id, "gru")
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    image = torch.rand(1, 9, 9, 7)
    goal = net.encoder(torch.as_tensor(table.ids([obs["mission"]])))
    history = torch.as_tensor(obs["history"])[None] if "history" in obs else None
    with torch.no_grad():
        q0 = net(image, goal, history)
        unseen = []
        for r in range(9):
            for c in range(9):
                changed = image.clone()
                changed[0, r, c] += 1.0
                if torch.equal(net(changed, goal, history), q0):
                    unseen.append((r, c))
    assert unseen == []


def test_compose_net_q_head_reads_the_history():
    """Each history bit changes the Q-values even where attention cannot carry it (one goal state: weight 1)."""
    torch.manual_seed(0)
    net, table = build_network(COMPOSE, "onehot")
    obs, _ = gym.make(COMPOSE).reset(seed=0)
    goal = net.encoder(torch.as_tensor(table.ids([obs["mission"]])))
    assert goal.states.shape[1] == 1
    image = torch.as_tensor(obs["image"])[None]
    with torch.no_grad():
        q0 = net(image, goal, torch.zeros(1, 6))
        for bit in range(6):
            assert not torch.allclose(net(image, goal, torch.eye(6)[bit : bit + 1]), q0), bit


def test_doom_net_sequential_minibatch_loss_trains():
    table = InstructionTable(kgw_language("single"), ["Reach red goal", "Reach blue lava"])
    net, target = (DoomNet(make_encoder("gru", table, 256), 3, height=60, width=108) for _ in range(2))
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(200, {"image": ((60, 108, 3), np.uint8)})
    for mission, steps in [(0, 7), (1, 5), (0, 9), (1, 6)]:
        frames = rng.integers(0, 255, (steps + 1, 60, 108, 3), dtype=np.uint8)
        rewards = np.zeros(steps, np.float32)
        rewards[-1] = mission
        buf.add_episode({"image": frames}, rng.integers(0, 3, steps), rewards, np.eye(steps, dtype=bool)[-1], mission)
    batch = buf.sample_sequences(4, 8, rng)
    assert batch["obs"]["image"].shape == (8, 4, 60, 108, 3) and batch["start"][0].all()
    q, state = net(torch.as_tensor(batch["obs"]["image"][0]), net.encoder(torch.as_tensor(batch["mission"][0])))
    assert q.shape == (4, 3) and state[0].shape == (4, 256)
    loss, _ = recurrent_dqn_loss(net, target, batch, 0.99)
    loss.backward()
    assert torch.isfinite(loss) and net.lstm.weight_hh.grad.abs().sum() > 0


def test_the_buffer_checkpoints_packed_and_restores_exactly():
    """``state_dict`` packs each array (zlib); ``load_state_dict`` restores it bit for bit, and also takes the plain
    arrays older checkpoints hold; a packed array whose bytes do not fit its shape is refused by name."""
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(50, {"image": ((9, 9, 7), np.uint8), "history": ((6,), np.int8)})
    for steps in (7, 12, 9):
        obs = {"image": rng.integers(0, 4, (steps + 1, 9, 9, 7), dtype=np.uint8), "history": rng.integers(0, 2, (steps + 1, 6), dtype=np.int8)}
        buf.add_episode(obs, rng.integers(0, 4, steps), rng.random(steps).astype(np.float32), rng.random(steps) < 0.2, int(steps))
    state = buf.state_dict()
    assert isinstance(state["obs"]["image"]["zlib"], bytes) and len(state["obs"]["image"]["zlib"]) < buf.obs["image"][:28].nbytes
    plain = unpacked(state)
    for again in (state, plain):  # packed, and the plain arrays of an older checkpoint
        copy = ReplayBuffer(50, {"image": ((9, 9, 7), np.uint8), "history": ((6,), np.int8)})
        copy.load_state_dict(again)
        for name in ("action", "reward", "terminated", "mission", "start"):
            assert np.array_equal(getattr(copy, name), getattr(buf, name))
        for part in ("obs", "next_obs"):
            assert all(np.array_equal(getattr(copy, part)[k], getattr(buf, part)[k]) for k in buf.obs)
        assert (copy.pos, copy.size, copy.added) == (buf.pos, buf.size, buf.added)
    bad = {**state, "reward": {**pack(buf.reward[:28]), "shape": [29]}}
    with pytest.raises(ValueError, match=r"holds 112 bytes, not the 116 of float32 \(29,\)"):
        ReplayBuffer(50, {"image": ((9, 9, 7), np.uint8), "history": ((6,), np.int8)}).load_state_dict(bad)


def test_a_packed_buffer_array_cannot_inflate_past_its_claim():
    """A resume checkpoint's zlib-packed arrays are bombs waiting to go off unless inflating is bounded by the claim."""
    import zlib

    from langgoal_baselines.buffer import unpack

    bomb = zlib.compress(bytes(64 << 20), 9)  # 64 MiB of zeros in ~65 KB
    with pytest.raises(ValueError, match="holds more bytes, not the 400 of uint8"):
        unpack({"zlib": bomb, "dtype": "|u1", "shape": [400]})
    with pytest.raises(ValueError, match="more than zlib can pack"):
        unpack({"zlib": zlib.compress(b"x"), "dtype": "<f4", "shape": [2**30]})
    with pytest.raises(ValueError, match="plain numeric dtype"):
        unpack({"zlib": zlib.compress(bytes(8)), "dtype": "|O", "shape": [1]})
    assert unpack({"zlib": bomb, "dtype": "|u1", "shape": [64 << 20]}).sum() == 0  # a true claim still loads


def test_entry_points_load_the_shipped_agents():
    from importlib.metadata import entry_points

    from langgoal_envs.agents import make_agent
    from langgoal_envs.evaluation import Protocol, evaluate

    names = {ep.name for ep in entry_points(group="langgoal.agents")}
    assert {"actrce-dqn", "dqn"} <= names
    env = gym.make(SINGLE)
    agent = make_agent("actrce-dqn", env, env_id=SINGLE)
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(agent.act(obs))
    # the shipped agent is trained: it beats random actions on the same protocol episodes
    small = Protocol(episodes_per_split={"kgw": 60, "doom": 10})
    rate = {}
    for name in ("actrce-dqn", "random"):
        rows = evaluate(name, [SINGLE], "train", protocol=small, progress=False)[SINGLE]["train"]
        rate[name] = np.mean([r["success"] for r in rows])
    assert rate["actrce-dqn"] > rate["random"] + 0.1, rate
    with pytest.raises(FileNotFoundError, match="shipped"):
        from langgoal_baselines.agent import shipped_checkpoint

        shipped_checkpoint(SINGLE, "actrce", "pretrained")


class OneByOne:
    """An agent's ``act`` and ``reset`` without its ``act_batch``: the protocol plays it one episode at a time."""

    def __init__(self, agent):
        self.agent = agent

    def reset(self, seed=None):
        self.agent.reset(seed)

    def act(self, obs):
        return self.agent.act(obs)


def test_the_shipped_agents_play_lockstep_groups_as_they_play_single_episodes():
    """The protocol plays a greedy net in lockstep batches; its outcomes are those of one episode at a time."""
    from langgoal_envs.evaluation import Protocol, evaluate
    from langgoal_envs.agents import plays_lockstep

    from langgoal_baselines.agent import actrce_dqn, dqn

    small = Protocol(episodes_per_split={"kgw": 60, "doom": 10})
    for factory, env_id in ((actrce_dqn, SINGLE), (dqn, "LangGoal/KGW-Compose-v0")):
        agent = factory(env_id)
        assert plays_lockstep(agent)
        batched = evaluate(factory, env_id, "train,test", protocol=small, progress=False)
        one_by_one = evaluate(OneByOne(agent), env_id, "train,test", protocol=small, progress=False)
        assert batched == one_by_one
    explorer = actrce_dqn(SINGLE)
    explorer.epsilon = 0.1  # its exploration needs the per-episode agent seeds
    assert not plays_lockstep(explorer)


def test_shipped_agents_are_per_training_seed():
    """The protocol passes each training seed to the factory: a two-seed entry gets each seed's own agent."""
    from langgoal_baselines.agent import actrce_dqn

    first, second = actrce_dqn(SINGLE), actrce_dqn(SINGLE, training_seed=1)
    assert (first.metadata["seed"], second.metadata["seed"]) == (0, 1)
    assert any(not torch.equal(a, b) for a, b in zip(first.net.state_dict().values(), second.net.state_dict().values()))
    with pytest.raises(FileNotFoundError, match="training seed 7"):
        actrce_dqn(SINGLE, training_seed=7)


def test_ship_stores_half_precision_that_acts_alike(actrce_run, tmp_path):
    from langgoal_baselines.agent import q_values, ship

    run, _ = actrce_run
    path = ship(run, tmp_path, half=True)
    assert path.stat().st_size < (run / "agent.pt").stat().st_size * 0.7
    full, half = load_agent(run / "agent.pt"), load_agent(path)
    envs = gym.make_vec(SINGLE, num_envs=8, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    with torch.no_grad():
        assert torch.allclose(q_values(full.net, full.table, obs), q_values(half.net, half.table, obs), atol=2e-2)


def test_runs_end_in_valid_submissions_and_onehot_reports_unsupported_splits(actrce_run, tmp_path):
    from langgoal_envs.evaluation import Protocol
    from langgoal_envs.evaluation.submission import load, validate

    from langgoal_baselines.submit import submit_runs

    small = Protocol(episodes_per_split={"kgw": 12, "doom": 10})
    run, summary = actrce_run
    report = submit_runs([run], tmp_path / "sub.json", protocol=small)
    data = load(report["path"])
    validate(data, small)
    assert data["metadata"]["training_frames"] == summary["frames"] and data["metadata"]["advice_budget"] == 1.0
    assert set(report["summary"]) == {"train", "test", "train-syn", "test-syn"}
    assert data["metadata"]["agent"] == "ACTRCE-DQN (gru, KGW-Single-v0)"
    # the description names every setting the run changed (TINY's), not "defaults" alone
    assert "langgoal-train defaults but --buffer-size 20000, --batch-size 32, --learning-starts 500," in data["metadata"]["description"]
    # seeds trained with different settings are different agents: one submission refuses them
    other = tmp_path / "other"
    other.mkdir()
    for name in ("config.json", "summary.json", "eval.csv", "agent.pt"):
        (other / name).write_bytes((run / name).read_bytes())
    config = json.loads((run / "config.json").read_text())
    (other / "config.json").write_text(json.dumps({**config, "seed": 1, "train_every": 4}))
    with pytest.raises(ValueError, match="differ in their settings: --buffer-size 20000.* vs .*--train-every 4"):
        submit_runs([run, other], tmp_path / "mixed.json", protocol=small)
    # seeds stopped at different frames: training_frames is the shortest's and the description gives each seed's
    (other / "config.json").write_text(json.dumps({**config, "seed": 1}))
    (other / "summary.json").write_text(json.dumps({**summary, "frames": summary["frames"] + 1000}))
    meta = load(submit_runs([run, other], tmp_path / "two.json", protocol=small)["path"])["metadata"]
    assert meta["training_frames"] == summary["frames"] and meta["training_seeds"] == [0, 1]
    assert f"actrce/gru, {summary['frames']:,} / {summary['frames'] + 1000:,} frames (training seeds 0 / 1)," in meta["description"]
    (other / "config.json").write_text(json.dumps({**config, "seed": 1, "train_every": 4}))
    # and the update schedule is part of the entry's name, so the two never share one
    assert load(submit_runs([other], tmp_path / "every4.json", protocol=small)["path"])["metadata"]["agent"] == \
        "ACTRCE-DQN (gru, KGW-Single-v0, update every 4)"
    # a partial advice budget is its own entry: it must not collide with the full-budget one
    partial = tmp_path / "partial"
    train(Config(env_id=SINGLE, algo="actrce", advice_fraction=0.5, **{**TINY, "total_frames": 600}), partial, progress=False)
    report = submit_runs([partial], tmp_path / "partial.json", protocol=small)
    meta = load(report["path"])["metadata"]
    assert (meta["agent"], meta["advice_budget"]) == ("ACTRCE-DQN (gru, KGW-Single-v0, advice 0.5)", 0.5)
    # so is a run started from pre-trained weights, whose frames count in its budget
    pre = tmp_path / "pre"
    train(Config(env_id=SINGLE, algo="actrce-minus", init_from=str(run / "agent.pt"), **{**TINY, "total_frames": 600}), pre, progress=False)
    meta = load(submit_runs([pre], tmp_path / "pre.json", protocol=small)["path"])["metadata"]
    assert meta["agent"] == "ACTRCE-minus DQN (gru, KGW-Single-v0, after actrce)"
    assert meta["training_frames"] == json.loads((pre / "summary.json").read_text())["frames"] + summary["frames"]
    onehot = tmp_path / "onehot"
    train(Config(env_id=SINGLE, algo="actrce", encoder="onehot", **{**TINY, "total_frames": 600}), onehot, progress=False)
    report = submit_runs([onehot], protocol=small)
    assert report["path"] is None and "cannot represent" in report["unsupported"]
    assert 0.0 <= report["summary"]["train"]["success_rate"][0] <= 1.0


def test_the_monitor_shows_its_progress_when_asked(capsys):
    """langgoal-train's MT evaluations show a bar (the run would otherwise sit silent through them)."""
    from langgoal_baselines.evaluate import evaluate_split

    net, table = build_network(SINGLE, "gru")
    quiet = evaluate_split(QAgent(net, table), SINGLE, "train", episodes=4, num_envs=2)
    assert capsys.readouterr().err == ""
    shown = evaluate_split(QAgent(net, table), SINGLE, "train", episodes=4, num_envs=2, progress="MT evaluation at frame 0")
    err = capsys.readouterr().err
    assert "MT evaluation at frame 0" in err and "0/4 [" in err and shown == quiet


def test_monitor_tells_the_agent_where_each_episode_starts():
    """The batched env autoresets without a reset() call: a recurrent agent must hear where episodes begin."""
    from langgoal_baselines.evaluate import EVAL_SEED, evaluate_split

    calls: list[tuple[np.ndarray, np.ndarray]] = []

    class Recording(QAgent):
        def act_batch(self, obs, starts=None):
            actions = super().act_batch(obs, starts)
            calls.append((np.array(starts), actions))
            return actions

    net, table = build_network(SINGLE, "gru")
    evaluate_split(Recording(net, table), SINGLE, "train", episodes=8, num_envs=2)
    envs = gym.make_vec(SINGLE, num_envs=2, vectorization_mode="vector_entry_point", instructions="train")
    envs.reset(seed=EVAL_SEED)
    done = []
    for _, actions in calls:  # the same actions on the same env: where did its episodes end?
        _, _, term, trunc, _ = envs.step(actions)
        done.append(term | trunc)
    envs.close()
    assert calls[0][0].all() and not calls[1][0].any()
    for c in range(2, len(calls)):  # the observation after an autoreset step begins an episode
        assert np.array_equal(calls[c][0], done[c - 2]), c
    assert sum(int(s.sum()) for s, _ in calls) >= 8


def test_a_light_checkpoint_resumes_a_run_whose_full_checkpoint_is_lost(tmp_path):
    """light.pt: float16 weights and counters, no buffer/target/optimizer; --resume from it refills before learning."""
    from langgoal_baselines.checkpoints import load_checkpoint

    cfg = Config(env_id=SINGLE, algo="actrce", **{**TINY, "total_frames": 1_500, "checkpoint_every": 1_500, "log_every": 100})
    train(cfg, tmp_path, progress=False)
    full, light = tmp_path / "checkpoint.pt", tmp_path / "light.pt"
    state = load_checkpoint(light, required=("config", "counters", "model"))
    assert state["light"] is True and not {"buffer", "optimizer", "target"} & set(state)
    assert all(v.dtype == torch.float16 for v in state["model"].values() if v.is_floating_point())
    assert light.stat().st_size * 5 < full.stat().st_size
    saved = torch.load(full, map_location="cpu", weights_only=False)
    weights = saved["model"]
    assert all(torch.equal(state["model"][k].float(), weights[k].half().float()) for k in weights)
    full.unlink()  # the machine with the buffer is gone

    summary = train(Config(env_id=SINGLE, algo="actrce", **{**TINY, "total_frames": 3_000}), tmp_path, resume=True, progress=False)
    at, updates = saved["counters"]["frame"], saved["counters"]["updates"]
    after = torch.load(full, map_location="cpu", weights_only=False)
    assert after["counters"]["segments"] == [{"frame": at, "light": True}]
    rows = [r for r in _read(tmp_path / "progress.csv") if int(r["frame"]) > at]
    refilling = [r for r in rows if int(r["frame"]) < at + cfg.learning_starts]
    assert refilling and all(int(r["updates"]) == updates for r in refilling), "learned before the buffer refilled"
    assert summary["frames"] >= 3_000 and summary["updates"] > updates
    before = [r for r in _read(tmp_path / "progress.csv") if int(r["frame"]) <= at]
    assert int(rows[0]["buffer"]) < int(before[-1]["buffer"])  # it started empty


def test_train_refuses_to_overwrite_a_run_or_write_into_a_file(tmp_path):
    """Without --resume a folder that holds a run is refused before anything is written; so is a file as --run-dir."""
    few = {**TINY, "total_frames": 32, "learning_starts": 10**9, "eval_episodes": 2}
    train(Config(env_id=SINGLE, algo="dqn", **few), tmp_path / "run", progress=False)
    before = (tmp_path / "run" / "progress.csv").read_bytes()
    with pytest.raises(FileExistsError, match="already holds a run.*--resume"):
        train(Config(env_id=SINGLE, algo="dqn", **few), tmp_path / "run", progress=False)
    assert (tmp_path / "run" / "progress.csv").read_bytes() == before
    (tmp_path / "file").write_text("x")
    with pytest.raises(FileExistsError, match="is a file"):
        train(Config(env_id=SINGLE, algo="dqn", **few), tmp_path / "file", progress=False)


@pytest.mark.parametrize("argv, says", [
    (["--frames", "-1"], "total_frames=-1"),
    (["--frame", "8x"], "8x"),
])
def test_langgoal_train_names_a_bad_value_without_a_traceback(tmp_path, argv, says):
    cmd = [sys.executable, "-m", "langgoal_baselines.cli", "--env", SINGLE, "--run-dir", str(tmp_path / "r"), *argv]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and says in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "r").exists()


def test_resume_names_a_damaged_config_json(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    (run / "config.json").write_text("{not json")
    cmd = [sys.executable, "-m", "langgoal_baselines.cli", "--run-dir", str(run), "--resume"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and str(run / "config.json") in done.stderr and "Traceback" not in done.stderr


def test_one_s_own_run_is_submitted_under_its_own_name_and_a_bad_one_is_refused_before_training(actrce_run, tmp_path):
    """--name / --authors label the entry (the default is the shipped entry's name, which the board already holds)."""
    from langgoal_envs.evaluation import Protocol
    from langgoal_envs.evaluation.submission import load, validate

    from langgoal_baselines.submit import submit_runs

    small = Protocol(episodes_per_split={"kgw": 12, "doom": 10})
    run, _ = actrce_run
    data = load(submit_runs([run], tmp_path / "mine.json", protocol=small, name="My ACTRCE (gru)", authors=["A. Person"])["path"])
    validate(data, small)
    assert data["metadata"]["agent"] == "My ACTRCE (gru)" and data["metadata"]["authors"] == ["A. Person"]
    for argv, says in ((["--name", "x" * 65], "allowed 1-64"), (["--name", " padded"], "leading, trailing"),
                       (["--authors", ","], "allowed 1-100")):
        cmd = [sys.executable, "-m", "langgoal_baselines.cli", "--env", SINGLE, "--run-dir", str(tmp_path / "r"), *argv]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and says in done.stderr and "Traceback" not in done.stderr, done.stderr
        assert not (tmp_path / "r").exists()


def test_a_generated_entry_name_the_board_refuses_is_said_before_training(tmp_path, capsys):
    """Flags that make the generated entry name longer than 64 characters are refused before any frame is played."""
    from langgoal_baselines import cli
    from langgoal_baselines.submit import planned_entry_name

    argv = ["--env", "LangGoal/KGW-Single-6Lava-v0", "--algo", "actrce-minus", "--advice-fraction", "0.01",
            "--train-every", "3", "--frames", "100", "--run-dir", str(tmp_path / "r")]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert ("entry would be named 'ACTRCE-minus DQN (gru, KGW-Single-6Lava-v0, advice 0.01, update every 3)', which has "
            "72 characters; allowed 1-64; give it a --name") in err
    assert not (tmp_path / "r").exists()
    # the planned name is the one a submission of such a run carries (a short one, from a finished run)
    assert planned_entry_name(cli.run_config(cli.parser("dqn").parse_args(["--env", SINGLE]))) == "DQN (gru, KGW-Single-v0)"


def _random_episode(envs, layout, rng: np.random.Generator, seed: int):
    """One uniformly random episode of a one-env batched env, recorded: ``(arrays, episode)``."""
    from langgoal_baselines.dqn import EpisodeRecorder

    recorder = EpisodeRecorder(1, tuple(layout))
    obs, _ = envs.reset(seed=seed)
    recorder.start(0, obs)
    ended, autoreset = [], np.zeros(1, dtype=bool)
    while not ended:
        actions = rng.integers(0, int(envs.single_action_space.n), 1)
        obs, reward, term, trunc, info = envs.step(actions)
        ended = recorder.record(actions, obs, reward, term, trunc, info, autoreset)
    return recorder.episode(0)


def test_timeouts_terminal_ends_every_copy_of_a_timed_out_episode_and_nothing_else():
    """``timeouts="terminal"``: each stored copy of an episode cut by the step limit ends on a terminal step; an
    episode the env ended itself is stored as it is; the default stores the flags the env gave."""
    from langgoal_envs.relabel import AdviceBudget

    from langgoal_baselines.dqn import Teachers, obs_layout, relabel_and_store

    envs = gym.make_vec(SINGLE, num_envs=1, vectorization_mode="vector_entry_point", max_steps=3)
    layout = obs_layout(envs.single_observation_space)
    rng = np.random.default_rng(0)
    table = InstructionTable(kgw_language("single"))
    teachers = Teachers(advice_teachers(Config(algo="actrce")), envs.unwrapped.language, np.random.default_rng(1),
                        AdviceBudget(1.0, 10))
    seen = set()
    for seed in range(40):
        arrays, episode = _random_episode(envs, layout, rng, seed)
        advice = teachers.advice(episode, frame=0)
        timed_out = bool(episode.truncated[-1])
        seen.add(timed_out)
        for timeouts in ("bootstrap", "terminal"):
            buffer = ReplayBuffer(1_000, layout)
            relabel_and_store(buffer, table, arrays, episode, advice, "all", timeouts)
            stored = unpacked(buffer.state_dict())
            starts = list(np.flatnonzero(stored["start"][: len(buffer)])) + [len(buffer)]
            wanted = [np.asarray(episode.terminated)] + [np.asarray(goal.terminated) for goal in advice]
            for (a, b), flags in zip(zip(starts, starts[1:]), wanted):
                got = stored["terminated"][a:b]
                if timeouts == "terminal" and timed_out and b - a == len(episode):
                    assert got[-1] and np.array_equal(got[:-1], flags[:-1]), (seed, got, flags)
                else:
                    assert np.array_equal(got, flags), (seed, timeouts, got, flags)
    assert seen == {True, False}, "the seeds gave no episode of one kind: the test checks nothing there"
    envs.close()


def test_relabel_and_store_writes_the_played_copy_then_one_copy_per_advice():
    """ACTRCE's step on one real episode: the played copy under its mission, each advice copy under the advice with
    the env's rewards for it; ``stored_copies="advice"`` leaves the played copy out."""
    from langgoal_envs.relabel import AdviceBudget

    from langgoal_baselines.dqn import Teachers, obs_layout, relabel_and_store

    envs = gym.make_vec(SINGLE, num_envs=1, vectorization_mode="vector_entry_point")
    layout = obs_layout(envs.single_observation_space)
    arrays, episode = _random_episode(envs, layout, np.random.default_rng(0), seed=5)
    teachers = Teachers(advice_teachers(Config(algo="actrce")), envs.unwrapped.language, np.random.default_rng(1),
                        AdviceBudget(1.0, 10))
    advice = teachers.advice(episode, frame=0)
    assert len(advice) == 2  # knowledgeable + discouraging, one piece each
    table = InstructionTable(kgw_language("single"))
    for copies, first in (("all", 1), ("advice", 0)):
        buffer = ReplayBuffer(1_000, layout)
        assert relabel_and_store(buffer, table, arrays, episode, advice, copies) == 2
        stored = unpacked(buffer.state_dict())
        starts = list(np.flatnonzero(stored["start"][: len(buffer)]))
        assert len(starts) == first + 2
        missions = [table.strings[stored["mission"][s]] for s in starts]
        assert missions == [episode.mission] * first + [goal.mission for goal in advice]
        for s, goal in zip(starts[first:], advice):
            assert np.array_equal(stored["reward"][s: s + len(goal)], goal.rewards)
    envs.close()


def test_a_shipped_agent_and_its_committed_logs_make_a_light_checkpoint_that_resumes(tmp_path):
    """run.light_from_agent: both checkpoints lost, the agent and logs kept: --resume goes on from the agent's frame."""
    import json

    from langgoal_baselines.checkpoints import load_checkpoint
    from langgoal_baselines.run import light_from_agent

    cfg = Config(env_id=SINGLE, algo="actrce", **{**TINY, "total_frames": 1_500, "log_every": 100})
    first = train(cfg, tmp_path, progress=False)
    shipped = load_checkpoint(tmp_path / "agent.pt", required=("model",))
    for name in ("checkpoint.pt", "light.pt"):
        (tmp_path / name).unlink()  # the machine is gone; agent.pt shipped, the logs were committed
    logs = tmp_path / "logs"
    logs.mkdir()
    for name in ("config.json", "progress.csv", "eval.csv"):
        (logs / name).write_bytes((tmp_path / name).read_bytes())

    wrong = json.loads((logs / "config.json").read_text())
    (logs / "config.json").write_text(json.dumps({**wrong, "seed": wrong["seed"] + 1}))
    with pytest.raises(ValueError, match="its seed is 0.*has 1"):
        light_from_agent(tmp_path / "agent.pt", logs)
    (logs / "config.json").write_text(json.dumps(wrong))
    rows = (logs / "progress.csv").read_text().splitlines()
    (logs / "progress.csv").write_text("\n".join(rows[:-1]) + "\n")  # the logs end before the agent
    with pytest.raises(ValueError, match=f"no row at the agent's frame {first['frames']:,}"):
        light_from_agent(tmp_path / "agent.pt", logs)
    (logs / "progress.csv").write_text("\n".join(rows) + "\n")

    path = light_from_agent(tmp_path / "agent.pt", logs)
    with pytest.raises(FileExistsError, match="light.pt exists"):
        light_from_agent(tmp_path / "agent.pt", logs)
    light = load_checkpoint(path, required=("config", "counters", "model"))
    assert light["light"] is True and light["counters"]["frame"] == first["frames"]
    assert light["counters"]["updates"] == first["updates"] and light["counters"]["episodes"] == first["episodes"]
    assert light["counters"]["last_eval"] == first["mt_success"]
    assert all(torch.equal(light["model"][k], v.half()) for k, v in shipped["model"].items())

    summary = train(Config(env_id=SINGLE, algo="actrce", **{**TINY, "total_frames": 3_000}), logs, resume=True, progress=False)
    after = load_checkpoint(logs / "checkpoint.pt", required=("counters",))
    assert after["counters"]["segments"] == [{"frame": first["frames"], "light": True}]
    assert summary["frames"] >= 3_000 and summary["updates"] > first["updates"]
    assert summary["episodes"] > first["episodes"]
    frames = [int(r["frame"]) for r in _read(logs / "progress.csv")]
    assert frames == sorted(set(frames)) and first["frames"] in frames  # each frame once, across the two segments
