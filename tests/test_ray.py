"""Evaluation and A3C on Ray (langgoal_envs.evaluation.ray_backend, langgoal_baselines.a3c_ray): real Ray, no mocks.

Each test runs on Ray started in one process (``ray.init``, 2 CPUs) and on Ray's own multi-node
test cluster (``ray.cluster_utils.Cluster``: two raylets on this host, one CPU each), started and
stopped by the module's fixture. Worker processes find the test agents (tests/ray_agents.py) on
their PYTHONPATH.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ray = pytest.importorskip(
    "ray", reason="Ray is not installed: pip install 'langgoal-envs[ray]' (CI installs it with [all])")

from ray.cluster_utils import Cluster  # noqa: E402

from langgoal_envs.evaluation import Protocol, evaluate, run_protocol  # noqa: E402
from langgoal_envs.evaluation.cli import main as evaluate_main  # noqa: E402
from langgoal_envs.evaluation.protocol import Draw  # noqa: E402
from langgoal_envs.evaluation.ray_backend import RayCluster  # noqa: E402
from langgoal_envs.leaderboard.cli import main as leaderboard_main  # noqa: E402

TESTS = Path(__file__).resolve().parent
SINGLE = "LangGoal/KGW-Single-v0"
SMALL = Protocol(episodes_per_split={"kgw": 30, "doom": 4})
TINY = dict(workers=2, optimizer="adam", eval_every=10**9, eval_episodes=16, log_every=500, checkpoint_every=1_000)

#: Seconds any one test (with its share of the fixture) may take before it is failed.
TEST_LIMIT = 240


@pytest.fixture(autouse=True)
def bounded():
    """Fail a test that runs past TEST_LIMIT (a Ray wait that never returns, say) instead of hanging the suite."""
    def expire(signum, frame):
        raise TimeoutError(f"this test ran past {TEST_LIMIT} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(TEST_LIMIT)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module", params=["init", "cluster"])
def on_ray(request):
    """Ray on this host, in one raylet (``init``) or two (``cluster``); yields the kind."""
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([str(TESTS), *([old] if old else [])])  # inherited by every worker
    cluster = None
    try:
        if request.param == "init":
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        else:
            cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
            cluster.add_node(num_cpus=1)
            cluster.wait_for_nodes()
            ray.init(address=cluster.address, log_to_driver=False)
        yield request.param
    finally:
        ray.shutdown()
        if cluster is not None:
            cluster.shutdown()
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


def test_ray_evaluation_equals_the_local_one_episode_for_episode(on_ray):
    local = run_protocol("oracle", "kgw", "all", protocol=SMALL, workers=1, progress=False)
    # a chunk size that cuts splits unevenly (30 = 7 + 7 + 7 + 7 + 2): boundaries must not show
    remote = run_protocol("oracle", "kgw", "all", protocol=SMALL, workers=RayCluster(chunk=7), progress=False)
    assert remote.outcomes == local.outcomes
    assert remote.privileged and local.privileged  # the oracle binds the env, in a Ray task too
    assert evaluate("random", SINGLE, "test", protocol=SMALL, workers=RayCluster(chunk=4), progress=False) == \
        evaluate("random", SINGLE, "test", protocol=SMALL, workers=1, progress=False)


def test_a_killed_worker_is_retried_with_the_same_outcomes(on_ray, tmp_path):
    marker, nodes = tmp_path / "killed", tmp_path / "nodes"
    nodes.mkdir()
    kwargs = {"marker": str(marker), "nodes": str(nodes)}
    rows = evaluate("ray_agents:dies_once", SINGLE, "all", agent_kwargs=kwargs, protocol=SMALL,
                    workers=RayCluster(chunk=5), progress=False)
    # a worker process really died: the pid it wrote is gone
    pid = int(marker.read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert rows == evaluate("random", SINGLE, "all", protocol=SMALL, workers=1, progress=False)
    if on_ray == "cluster":  # the chunks ran on both raylets
        assert len(list(nodes.iterdir())) == 2


def test_an_agent_that_fails_to_load_fails_fast_with_its_own_error(on_ray, tmp_path):
    log = tmp_path / "loads"
    # 3 envs x 4 splits x 6 chunks = 72 tasks; the agent is built once before any is queued
    with pytest.raises(ValueError, match=r"no checkpoint at .*loads\.pt \(the agent cannot load\)") as err:
        evaluate("ray_agents:broken", "kgw", "all", agent_kwargs={"log": str(log)}, protocol=SMALL,
                 workers=RayCluster(chunk=5), progress=False)
    assert log.read_text() == "load\n"
    assert any("raised in a Ray task, loading the agent for LangGoal/KGW-Single-v0" in n for n in err.value.__notes__)


@pytest.mark.parametrize("on_ray", ["init"], indirect=True)  # the CLI path is the same on both: once is enough
def test_cli_submission_through_ray_is_the_local_one_apart_from_the_backend(on_ray, tmp_path, capsys):
    # one episode secret for both runs (each run draws its own otherwise)
    common = ["--agent", "random", "--env", SINGLE, "--no-progress", "--code-commit", "abc1234", "--name", "r",
              "--episode-secret", "c" * 64]
    assert evaluate_main([*common, "--out", str(tmp_path / "local.json"), "--workers", "2"]) == 0
    assert evaluate_main([*common, "--out", str(tmp_path / "ray.json"), "--ray"]) == 0
    local, remote = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("local", "ray"))
    assert remote["metadata"]["package_versions"].pop("ray") == ray.__version__
    assert "ray" not in local["metadata"]["package_versions"]
    assert remote == local
    capsys.readouterr()
    # a leaderboard verification through Ray re-plays every episode of the local file
    assert leaderboard_main(["verify", str(tmp_path / "local.json"), "--agent", "random", "--ray", "--no-progress",
                             "--root", str(tmp_path / "board")]) == 0
    assert "outcomes match" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # one backend or the other
        evaluate_main([*common, "--workers", "2", "--ray"])


@pytest.mark.parametrize("on_ray", ["init"], indirect=True)
def test_evaluate_submission_through_ray_names_it_in_the_package_versions(on_ray, tmp_path):
    from langgoal_envs.evaluation import evaluate_submission

    meta = {"agent": "r", "authors": ["A"], "training_frames": 0, "advice_budget": None, "encoder": "none",
            "code_commit": "abc1234", "date": "2026-01-01"}
    draw = Draw("d" * 64)  # one episode secret for both runs
    local = evaluate_submission("random", tmp_path / "local.json", metadata=meta, env=SINGLE, protocol=SMALL, workers=2,
                                progress=False, draw=draw)
    remote = evaluate_submission("random", tmp_path / "ray.json", metadata=meta, env=SINGLE, protocol=SMALL,
                                 workers=RayCluster(chunk=8), progress=False, draw=draw)
    assert remote["metadata"]["package_versions"].pop("ray") == ray.__version__
    assert remote == local


def test_backend_settings_are_checked():
    with pytest.raises(ValueError, match="chunk=0; it must be a positive int"):
        RayCluster(chunk=0)
    with pytest.raises(ValueError, match="max_retries=-1; it must be an int >= 0"):
        RayCluster(max_retries=-1)
    with pytest.raises(TypeError, match="address=6379; it must be a string"):
        RayCluster(address=6379)
    with pytest.raises(TypeError, match=r"workers='2'; it must be an int >= 1, None to choose, or a chunk backend"):
        evaluate("random", SINGLE, protocol=SMALL, workers="2", progress=False)


def test_without_ray_the_commands_name_the_extra(tmp_path):
    from langgoal_envs.extras import install_command

    code = ("import sys; sys.modules['ray'] = None\n"  # how Python marks a module absent: `import ray` fails
            "from langgoal_envs.evaluation.cli import main\n"
            f"sys.exit(main(['--agent', 'random', '--env', '{SINGLE}', '--ray', '--no-progress']))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stderr
    assert "the optional extra 'ray' is needed for distributed evaluation and training (--ray)" in out.stderr
    assert install_command("ray") in out.stderr
    code = ("import sys; sys.modules['ray'] = None\n"
            "from langgoal_baselines.cli import main\n"
            f"sys.exit(main(['--algo', 'a3c', '--ray', '--frames', '100', '--run-dir', {str(tmp_path / 'run')!r}]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "the optional extra 'ray' is needed" in out.stderr, out.stderr


def test_the_ray_backends_import_ray_only_when_used():
    code = ("import sys\n"
            "import langgoal_envs.evaluation.cli, langgoal_envs.leaderboard.cli, langgoal_envs.evaluation.ray_backend\n"
            "import langgoal_baselines.cli, langgoal_baselines.a3c, langgoal_baselines.a3c_ray\n"
            "print(sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == "[]"


def test_a_ray_worker_s_update_is_the_hogwild_update():
    """The actor's rollout and gradient, flattened for Ray's object store and applied by the driver, move the
    weights and Adam's state exactly as the Hogwild worker's update does; a parameter without a gradient
    (frozen here) is skipped by the optimizer alike."""
    import copy

    from langgoal_baselines import a3c
    from langgoal_baselines.a3c_ray import RolloutWorker, apply_flat, flat

    cfg = a3c.Config(env_id=SINGLE, workers=1, optimizer="adam")
    torch.manual_seed(0)
    actor = RolloutWorker(cfg, 0, None, 0)  # the actor's body, run in this process
    player = a3c.Player(cfg, 0, list(actor.player.table.strings), 0)  # a Hogwild worker of the same rank and frame
    frozen = next(iter(dict(actor.player.local.named_parameters())))
    for local in (actor.player.local, player.local):
        local.get_parameter(frozen).requires_grad_(False)
    net = copy.deepcopy(actor.player.local)
    hog_net, start = copy.deepcopy(net), net.head.actor.weight.detach().clone()
    hog_state, ray_state = a3c.shared_optimizer_state(cfg, hog_net), a3c.shared_optimizer_state(cfg, net)
    hog_opt, ray_opt = a3c.make_optimizer(cfg, hog_net, hog_state), a3c.make_optimizer(cfg, net, ray_state)
    for _ in range(3):
        grads, frames, _ = actor.rollout(flat(list(net.parameters())))
        apply_flat(net, ray_opt, grads)
        player.local.load_state_dict(hog_net.state_dict())
        rollout, _ = player.play()
        a3c.learn(player.local, hog_net, hog_opt, rollout, cfg)
        player.next_episode()
        assert frames == len(rollout.actions)
    assert all(torch.equal(a, b) for a, b in zip(net.state_dict().values(), hog_net.state_dict().values()))
    assert all(torch.equal(ray_state[n][k], hog_state[n][k]) for n in hog_state for k in hog_state[n])
    assert not torch.equal(net.head.actor.weight, start)  # three updates landed
    assert float(ray_state[frozen]["step"]) == 0 and float(ray_state["head.actor.weight"]["step"]) == 3


@pytest.mark.parametrize("on_ray", ["cluster"], indirect=True)
def test_a3c_on_ray_trains_and_its_checkpoints_resume_locally_and_back(on_ray, tmp_path):
    from langgoal_baselines import a3c, a3c_ray
    from langgoal_baselines.agent import load_agent
    from langgoal_baselines.checkpoints import load_checkpoint
    from langgoal_baselines.cli import main as train_main

    run = tmp_path / "run"
    # the command line, as a user runs it; Ray is connected already, so it joins that one
    assert train_main(["--algo", "a3c", "--optimizer", "adam", "--env", SINGLE, "--ray", "--workers", "2", "--frames", "2000",
                       "--run-dir", str(run), "--eval-every", str(10**9), "--eval-episodes", "16", "--log-every", "500",
                       "--checkpoint-every", "1000", "--no-progress", "--no-submission"]) == 0
    first = json.loads((run / "summary.json").read_text())
    on_ray_ckpt = load_checkpoint(run / "checkpoint.pt", required=("config", "counters", "model", "optimizer"))
    assert first["frames"] >= 2_000 and first["updates"] > 0 and first["workers"] == 2 and first["episodes"] > 0
    # one Adam state, stepped once per gradient as each arrived (no update lost, unlike Hogwild)
    assert {float(e["step"]) for e in on_ray_ckpt["optimizer"].values()} == {float(first["updates"])}
    assert on_ray_ckpt["counters"]["frame"] == first["frames"] and (run / "curve.png").exists()

    local = a3c.train(a3c.Config(env_id=SINGLE, total_frames=3_000, **TINY), run, resume=True, progress=False)
    local_ckpt = load_checkpoint(run / "checkpoint.pt")
    assert local["frames"] >= 3_000 and local["updates"] > first["updates"]
    # the same checkpoint format whichever backend wrote it
    assert set(local_ckpt) == set(on_ray_ckpt) and set(local_ckpt["counters"]) == set(on_ray_ckpt["counters"])
    assert {k: v.shape for k, v in local_ckpt["model"].items()} == {k: v.shape for k, v in on_ray_ckpt["model"].items()}
    assert {n: set(e) for n, e in local_ckpt["optimizer"].items()} == {n: set(e) for n, e in on_ray_ckpt["optimizer"].items()}
    assert not torch.equal(local_ckpt["model"]["head.actor.weight"], on_ray_ckpt["model"]["head.actor.weight"])

    back = a3c_ray.train(a3c.Config(env_id=SINGLE, total_frames=4_000, **TINY), run, resume=True, progress=False)
    final = load_checkpoint(run / "checkpoint.pt")
    assert back["frames"] >= 4_000 and back["updates"] > local["updates"]
    # Ray's segment stepped Adam once per update on top of the state it resumed from
    added = back["updates"] - local["updates"]
    assert all(float(e["step"]) == float(local_ckpt["optimizer"][n]["step"]) + added for n, e in final["optimizer"].items())
    with (run / "progress.csv").open() as f:
        frames = [int(line.split(",")[0]) for line in list(f)[1:]]
    assert frames == sorted(set(frames)) and frames[-1] >= 4_000
    assert load_agent(run / "agent.pt").metadata["algo"] == "a3c"
    saved = torch.load(run / "agent.pt", weights_only=True)
    assert saved["metadata"]["frames"] == back["frames"]
    assert all(torch.equal(saved["model"][k], v) for k, v in final["model"].items())
