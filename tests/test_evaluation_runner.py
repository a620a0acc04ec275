"""The runner (Python API) and ``langgoal evaluate``."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import pytest

from langgoal_envs.agents import RandomAgent
from langgoal_envs.evaluation import Protocol, evaluate, evaluate_submission, run_protocol, submission
from langgoal_envs.evaluation.agent_process import PrivilegeError
from langgoal_envs.evaluation.cli import main as evaluate_main
from langgoal_envs.evaluation.cli import parse_agent_args
from langgoal_envs.evaluation.protocol import Draw, suite

SMALL = Protocol(episodes_per_split={"kgw": 12, "doom": 6})


class Recorder:
    """An agent that records what the runner calls."""

    log: list = []

    def __init__(self, action_space, env_id):
        self.space, self.env_id = action_space, env_id

    def bind(self, env):
        Recorder.log.append(("bind", self.env_id, type(env.unwrapped).__name__))

    def reset(self, seed):
        Recorder.log.append(("reset", seed))

    def act(self, obs):
        return 0


def test_outcomes_follow_the_protocol():
    out = evaluate("random", "kgw", "all", protocol=SMALL, progress=False)
    for env_id, by_split in out.items():
        steps = gym.make(env_id).unwrapped.max_steps
        for split, rows in by_split.items():
            assert [(r["seed"], r["instruction"]) for r in rows] == [tuple(e) for e in SMALL.episodes(env_id, split)]
            for r in rows:
                assert 1 <= r["length"] <= steps and r["success"] == (r["return"] > 0)


def test_parallel_equals_serial():
    serial = evaluate("random", "kgw", "test,train-syn", protocol=SMALL, progress=False)
    parallel = evaluate("random", "kgw", "test,train-syn", protocol=SMALL, workers=2, progress=False)
    assert serial == parallel


def test_a_broken_agent_fails_fast_on_local_workers(tmp_path):
    """A broken agent raises its own error after a few load attempts, not one per queued chunk."""
    log = tmp_path / "attempts.log"
    chunks = len(suite("kgw")) * 4 * 20  # the KGW suite's envs x 4 splits x 20 chunks of 50 episodes
    with pytest.raises(ValueError, match="the agent cannot load"):
        evaluate("ray_agents:broken", "kgw", "all", agent_kwargs={"log": str(log)}, workers=2, progress=False)
    attempts = log.read_text().count("load")
    assert 1 <= attempts <= 6, f"{attempts} load attempts for {chunks} chunks"


class OneThreadOnly:
    """An agent that fails unless its process computes on one thread (torch and OpenMP)."""

    def __init__(self, action_space, env_id):
        import torch

        self.threads = (torch.get_num_threads(), os.environ.get("OMP_NUM_THREADS"))

    def act(self, obs):
        if self.threads != (1, "1"):
            raise RuntimeError(f"worker computes on {self.threads} threads; the runner sets one per worker")
        return 0


def test_parallel_workers_compute_on_one_thread_each():
    pytest.importorskip("torch")
    rows = evaluate(OneThreadOnly, "LangGoal/KGW-Single-v0", "train", protocol=SMALL, workers=2, progress=False)
    assert len(rows["LangGoal/KGW-Single-v0"]["train"]) == 12


def test_serial_evaluation_computes_on_one_thread_and_restores_the_caller_s():
    torch = pytest.importorskip("torch")
    before, omp = torch.get_num_threads(), os.environ.get("OMP_NUM_THREADS")
    torch.set_num_threads(2)
    try:
        rows = evaluate(OneThreadOnly, "LangGoal/KGW-Single-v0", "train", protocol=SMALL, workers=1, progress=False)
        assert len(rows["LangGoal/KGW-Single-v0"]["train"]) == 12
        assert torch.get_num_threads() == 2 and os.environ.get("OMP_NUM_THREADS") == omp
    finally:
        torch.set_num_threads(before)


def test_bind_and_reset_seed():
    """A privileged run builds the agent here and hands it the env; reset gets the agent seeds."""
    Recorder.log = []
    run = run_protocol(Recorder, "LangGoal/KGW-Single-v0", "train", protocol=SMALL, progress=False, privileged=True)
    assert run.privileged
    assert Recorder.log[0] == ("bind", "LangGoal/KGW-Single-v0", "KrazyGridEnv")
    # reset gets the protocol's agent seeds, never the env's reset seeds
    agent_seeds = list(SMALL.agent_seeds("LangGoal/KGW-Single-v0", "train"))
    assert [x[1] for x in Recorder.log[1:]] == agent_seeds
    assert not set(agent_seeds) & {e.seed for e in SMALL.episodes("LangGoal/KGW-Single-v0", "train")}


class Logged:
    """An agent without bind that writes where it runs and what it is handed to ``log`` (one JSON line each)."""

    def __init__(self, action_space, env_id, log):
        self.log = log
        self._write("build", os.getpid(), env_id, sorted(k for k in ("bind",) if hasattr(self, k)))

    def _write(self, *item):
        with open(self.log, "a") as f:
            f.write(json.dumps(item) + "\n")

    def reset(self, seed=None):
        self._write("reset", seed)

    def act(self, obs):
        self._write("act", sorted(obs), obs["mission"])
        return 0


def _log(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_an_unprivileged_agent_plays_from_its_own_process_on_observations_and_agent_seeds(tmp_path):
    env_id = "LangGoal/KGW-Single-v0"
    log = tmp_path / "log"
    run = run_protocol(Logged, env_id, "train", agent_kwargs={"log": str(log)}, protocol=SMALL, progress=False)
    assert not run.privileged
    items = _log(log)
    assert items[0][0] == "build" and items[0][1] != os.getpid() and items[0][2] == env_id
    assert [x[1] for x in items if x[0] == "reset"] == list(SMALL.agent_seeds(env_id, "train"))
    acts = [x for x in items if x[0] == "act"]
    assert len(acts) == sum(r["length"] for r in run.outcomes[env_id]["train"])
    assert all(x[1] == ["image", "mission"] for x in acts)
    # an agent with bind is refused unprivileged: it would never be handed the env there
    with pytest.raises(PrivilegeError, match="'Recorder' has bind\\(env\\).*run it privileged"):
        evaluate(Recorder, env_id, "train", protocol=SMALL, progress=False)


def test_evaluate_errors():
    with pytest.raises(ValueError, match="workers=0"):
        evaluate("random", "kgw", protocol=SMALL, workers=0, progress=False)
    with pytest.raises(ValueError, match="'dev'"):
        evaluate("random", "kgw", "dev", protocol=SMALL, progress=False)


def test_evaluate_submission_api(tmp_path):
    curves = {"LangGoal/KGW-Single-v0": {0: [(0, 0.0), (1000, 0.2)], 1: [(0, 0.0), (1000, 0.3)]}}
    data = evaluate_submission("oracle", tmp_path / "o.json", training_seeds=[0, 1], env="LangGoal/KGW-Single-v0",
                               metadata={"agent": "oracle", "authors": ["a"], "training_frames": 0,
                                         "advice_budget": None, "encoder": "none"},
                               learning_curves=curves, protocol=SMALL, progress=False)
    assert data["metadata"]["privileged"] is True and data["metadata"]["training_seeds"] == [0, 1]
    submission.validate(submission.load(tmp_path / "o.json"), SMALL)
    agg = data["results"]["LangGoal/KGW-Single-v0"]["splits"]["train"]["aggregate"]
    assert agg["runs"] == 2 and agg["success_iqm"] == 1.0


def test_evaluate_submission_checks_metadata_before_playing(tmp_path):
    Recorder.log.clear()
    with pytest.raises(submission.SubmissionError, match="metadata.agent: has 65 characters; allowed 1-64"):
        evaluate_submission(Recorder, tmp_path / "r.json", env="LangGoal/KGW-Single-v0", protocol=SMALL, progress=False,
                            metadata={"agent": "x" * 65, "authors": ["a"], "training_frames": 0, "advice_budget": None, "encoder": "none"})
    assert Recorder.log == [] and not (tmp_path / "r.json").exists()


def test_cli_table_and_submission(tmp_path, capsys, monkeypatch):
    assert evaluate_main(["--agent", "oracle", "--env", "LangGoal/KGW-Single-v0", "--split", "train", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "LangGoal/KGW-Single-v0" in out and "1.000" in out
    assert evaluate_main(["--agent", "random", "--split", "train", "--out", str(tmp_path / "x.json"), "--no-progress"]) == 1
    assert "--split all" in capsys.readouterr().err
    target = tmp_path / "r.json"
    args = ["--agent", "random", "--env", "LangGoal/KGW-Single-v0", "--out", str(target), "--no-progress", "--workers", "1",
            "--name", "my random", "--authors", "A", "B", "--advice-budget", "0.1", "--encoder", "gru"]
    monkeypatch.chdir(tmp_path)  # not a git checkout: code_commit is "unknown", and the run says so
    assert evaluate_main(args) == 0
    assert "code_commit is 'unknown'" in capsys.readouterr().err
    data = json.loads(target.read_text())
    assert data["metadata"]["agent"] == "my random" and data["metadata"]["advice_budget"] == 0.1
    assert data["metadata"]["code_commit"] == "unknown"
    assert len(data["results"]["LangGoal/KGW-Single-v0"]["splits"]["test"]["runs"][0]["episodes"]) == 1000
    submission.validate(data)
    assert evaluate_main(args) == 1  # never overwrites
    assert "exists" in capsys.readouterr().err
    assert evaluate_main(["--agent", "nobody", "--no-progress"]) == 1
    assert "unknown agent 'nobody'" in capsys.readouterr().err


def test_parse_agent_args():
    assert parse_agent_args(["n=3", "path=run/x.pt", "flag=true"]) == {"n": 3, "path": "run/x.pt", "flag": True}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_agent_args(["oops"])


def test_ready_agent_object():
    from langgoal_envs.kgw.expert import KGWExpert

    by_object = evaluate(KGWExpert(), "LangGoal/KGW-Compose-v0", "test", protocol=SMALL, progress=False, privileged=True)
    assert by_object == evaluate("oracle", "LangGoal/KGW-Compose-v0", "test", protocol=SMALL, progress=False)


class Batched:
    """A deterministic batched agent: each row's action is a function of that row's observation.

    Writes every ``act_batch`` call (rows, image shape, starts) and every ``reset`` seed to ``log``
    (it plays from its own process). ``lockstep`` is the protocol's opt-out attribute; ``width``
    makes it return that many actions (a broken agent).
    """

    def __init__(self, action_space, lockstep=True, width=None, log=None):
        self.n, self.lockstep, self.width, self.log = int(action_space.n), lockstep, width, log

    def _write(self, *item):
        if self.log is not None:
            with open(self.log, "a") as f:
                f.write(json.dumps(item) + "\n")

    def reset(self, seed=None):
        self._write("reset", seed)

    def act(self, obs):
        return int(obs["image"].astype(int).sum() * 7 + len(obs["mission"])) % self.n

    def act_batch(self, obs, starts=None):
        self._write("batch", len(obs["mission"]), list(obs["image"].shape), [bool(x) for x in starts])
        rows = [self.act({"image": obs["image"][i], "mission": obs["mission"][i]}) for i in range(len(obs["mission"]))]
        return rows[: self.width] if self.width is not None else rows


MANY = Protocol(episodes_per_split={"kgw": 130, "doom": 6})


def test_a_batched_agent_plays_kgw_in_lockstep_groups_with_the_per_episode_outcomes(tmp_path):
    from langgoal_envs.evaluation.runner import LOCKSTEP

    env_id = "LangGoal/KGW-Compose-v0"
    log = tmp_path / "per-episode"
    per_episode = evaluate(Batched, env_id, "train", agent_kwargs={"lockstep": False, "log": str(log)}, protocol=MANY,
                           progress=False)
    calls = _log(log)
    assert not [c for c in calls if c[0] == "batch"]  # lockstep=False: act, one episode at a time
    assert [c[1] for c in calls] == list(MANY.agent_seeds(env_id, "train"))
    log = tmp_path / "batched"
    batched = evaluate(Batched, env_id, "train", agent_kwargs={"log": str(log)}, protocol=MANY, progress=False)
    assert batched == per_episode
    calls = _log(log)
    batches = [c for c in calls if c[0] == "batch"]
    # every call holds exactly LOCKSTEP rows, short groups padded: 130 episodes are 3 groups, one reset each
    assert {c[1] for c in batches} == {LOCKSTEP} and batches[0][2] == [LOCKSTEP, 9, 9, 7]
    assert [c for c in calls if c[0] == "reset"] == [["reset", None]] * 3
    assert sum(all(c[3]) for c in batches) == 3 and all(all(c[3]) or not any(c[3]) for c in batches)


def test_lockstep_outcomes_do_not_depend_on_chunks_or_workers():
    from langgoal_envs.evaluation.runner import AgentHost, play_chunk

    env_id = "LangGoal/KGW-Single-v0"
    serial = evaluate(Batched, env_id, "test", protocol=MANY, progress=False)[env_id]["test"]
    assert evaluate(Batched, env_id, "test", protocol=MANY, workers=2, progress=False)[env_id]["test"] == serial
    # a chunk that cuts a lockstep group (episodes 30-69) plays those episodes as the whole split did
    _, _, start, rows = play_chunk(Batched, None, None, env_id, "test", 30, 70, MANY, Draw(), AgentHost())
    assert (start, rows) == (30, serial[30:70])


class RandomAlone(RandomAgent):
    """The random agent played one episode at a time."""

    lockstep = False


def test_the_random_agent_draws_the_same_actions_batched_and_alone():
    """Its lockstep rows are seeded with their episodes' agent seeds: the outcomes are the per-episode ones."""
    env_id = "LangGoal/KGW-Compose-v0"
    batched = evaluate("random", env_id, "all", protocol=MANY, progress=False)
    assert evaluate(RandomAlone, env_id, "all", protocol=MANY, progress=False) == batched


def test_a_batched_agent_with_the_wrong_number_of_actions_is_named():
    with pytest.raises(ValueError, match="act_batch returned 3 actions for a batch of 50 observations"):
        evaluate(Batched, "LangGoal/KGW-Single-v0", "train", agent_kwargs={"width": 3}, protocol=SMALL, progress=False)


class BoundBatched(Batched):
    """A batched agent that takes the env: it reads the env it was given, so it plays that env's episodes."""

    def bind(self, env):
        self.env = env

    def act(self, obs):
        assert self.env.unwrapped._mission == obs["mission"], "playing an episode on an env it was not given"
        return super().act(obs)


def test_a_binding_agent_with_act_batch_plays_one_episode_at_a_time(tmp_path):
    log = tmp_path / "log"
    rows = evaluate(BoundBatched, "LangGoal/KGW-Single-v0", "train", agent_kwargs={"log": str(log)}, protocol=SMALL,
                    progress=False, privileged=True)
    assert len(rows["LangGoal/KGW-Single-v0"]["train"]) == 12
    assert not [c for c in _log(log) if c[0] == "batch"]


def test_a_secret_draw_plays_its_order_with_its_agent_seeds_and_lists_the_protocol_s(tmp_path):
    env_id = "LangGoal/KGW-Single-v0"
    draw = Draw("ab" * 32)
    log = tmp_path / "log"
    run = run_protocol(Logged, env_id, "train", agent_kwargs={"log": str(log)}, protocol=SMALL, progress=False, draw=draw)
    schedule = SMALL.schedule(env_id, "train", draw)
    assert [x[1] for x in _log(log) if x[0] == "reset"] == list(schedule.agent_seeds)
    assert schedule.places != tuple(range(12))  # played out of the listed order ...
    rows = run.outcomes[env_id]["train"]  # ... and listed in it
    assert [(r["seed"], r["instruction"]) for r in rows] == [tuple(e) for e in SMALL.episodes(env_id, "train")]
    assert run.draw == draw
    # one draw, one set of outcomes: serial, on two workers, batched or one episode at a time
    serial = evaluate("random", "kgw", "test,train", protocol=MANY, progress=False, draw=draw)
    assert evaluate("random", "kgw", "test,train", protocol=MANY, workers=2, progress=False, draw=draw) == serial
    assert evaluate(RandomAlone, "kgw", "test", protocol=MANY, progress=False, draw=draw) == \
        {e: {"test": by["test"]} for e, by in serial.items()}
    assert serial != evaluate("random", "kgw", "test,train", protocol=MANY, progress=False)  # the public draw's


def test_runs_reuse_an_idle_worker_and_end_it_after_an_error(tmp_path):
    """Python and the agent's imports start once per process, not once per run; an error ends the worker."""
    env_id, log = "LangGoal/KGW-Single-v0", tmp_path / "log"

    def worker_pids():
        run_protocol(Logged, env_id, "train", agent_kwargs={"log": str(log)}, protocol=SMALL, progress=False)
        return [x[1] for x in _log(log) if x[0] == "build"]

    worker_pids()
    first, again = worker_pids()
    assert first == again
    with pytest.raises(ValueError, match="the agent cannot load"):
        evaluate("ray_agents:broken", env_id, "train", agent_kwargs={"log": str(tmp_path / "loads")}, protocol=SMALL,
                 progress=False)
    assert worker_pids()[-1] != first


class _Count:
    """A larger job's bar, as ``overall`` is used: something with ``update(n)``."""

    def __init__(self) -> None:
        self.n = 0

    def update(self, n: int = 1) -> None:
        self.n += n


@pytest.mark.parametrize("workers", [1, 2])
def test_a_larger_job_s_bar_counts_every_episode_even_with_this_run_s_bar_hidden(workers):
    overall = _Count()
    run_protocol("random", "LangGoal/KGW-Single-v0", ["train", "test"], protocol=SMALL, workers=workers,
                 progress=False, overall=overall)
    assert overall.n == 2 * 12


def test_the_worker_choice_and_the_plan():
    from langgoal_envs.evaluation.runner import choose_workers, plan_chunks

    assert choose_workers(None, suite("kgw")) == (1, None)  # KGW episodes are too short to spread
    assert choose_workers(None, ["LangGoal/Doom-Easy-v0"]) == (os.cpu_count() or 1, None)
    assert choose_workers(3, suite("kgw")) == (3, None)
    for bad in (True, 2.0, "2"):
        with pytest.raises(TypeError, match=f"workers={bad!r}; it must be an int >= 1"):
            choose_workers(bad, suite("kgw"))
    many = Protocol(episodes_per_split={"kgw": 250, "doom": 6})
    assert plan_chunks(["LangGoal/KGW-Single-v0"], ["train", "test"], many, Draw(), 100) == [
        ("LangGoal/KGW-Single-v0", s, a, b) for s in ("train", "test") for a, b in ((0, 100), (100, 200), (200, 250))]
