"""LangGoal in RLlib (langgoal_envs.rllib, examples/rllib_kgw_single.py): real Ray on this host, no mocks.

Ray starts once for the module (2 CPUs, no dashboard) and is shut down after.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

ray = pytest.importorskip(
    "ray", reason="Ray is not installed: pip install 'langgoal-envs[ray]' (CI installs it with [all])")

from ray.rllib.env.env_context import EnvContext  # noqa: E402
from ray.tune.registry import ENV_CREATOR, _global_registry  # noqa: E402  (what RLlib's EnvRunner reads)

import langgoal_envs  # noqa: E402
from langgoal_envs.evaluation.protocol import Protocol  # noqa: E402
from langgoal_envs.evaluation.runner import evaluate  # noqa: E402
from langgoal_envs.language.base import SPLIT_NAMES  # noqa: E402
from langgoal_envs.language.tokenizer import TokenizedMission  # noqa: E402
from langgoal_envs.rllib import make_env, register_envs  # noqa: E402

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
ENV = "LangGoal/KGW-Single-v0"


EARLY = "LangGoal/KGW-Single-6Lava-v0"  # registered before ray.init


@pytest.fixture(scope="module")
def ray_on_host():
    """Ray on this host; yields whether an env registered before ``ray.init`` was in its registry right after."""
    register_envs(EARLY)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield _global_registry.contains(ENV_CREATOR, EARLY)
    finally:
        ray.shutdown()


@pytest.fixture
def example(monkeypatch):
    """examples/rllib_kgw_single.py imported by name, as ``langgoal evaluate`` imports it with PYTHONPATH=examples.

    Its training and its agent set torch's thread count (to 1); the count is restored after.
    """
    import torch

    threads = torch.get_num_threads()
    monkeypatch.syspath_prepend(str(EXAMPLES))
    import rllib_kgw_single

    yield rllib_kgw_single
    torch.set_num_threads(threads)


def test_registering_before_ray_init_reaches_the_cluster(ray_on_host):
    assert ray_on_host


def test_every_langgoal_env_is_registered_with_tune(ray_on_host):
    ids = register_envs()
    assert ids == langgoal_envs.env_ids()
    assert set(langgoal_envs.KGW_ENVS) | set(langgoal_envs.DOOM_ENVS) <= set(ids)
    for env_id in ids:
        assert _global_registry.contains(ENV_CREATOR, env_id), env_id
    assert not _global_registry.contains(ENV_CREATOR, "LangGoal/KGW-Nothing-v0")


@pytest.mark.parametrize("env_id", [*langgoal_envs.KGW_ENVS, "LangGoal/Doom-Easy-v0"])
def test_env_from_the_registry_is_tokenized_and_plays(ray_on_host, env_id):
    register_envs(env_id)
    creator = _global_registry.get(ENV_CREATOR, env_id)  # as a worker gets it: unpickled from the cluster
    env = creator(EnvContext({"instructions": "test"}, worker_index=1))
    raw = gym.make(env_id, instructions="test")
    try:
        assert isinstance(env, TokenizedMission) and env.spec.id == env_id
        assert isinstance(env.observation_space["mission"], gym.spaces.MultiDiscrete)
        obs, _ = env.reset(seed=3)
        raw_obs, _ = raw.reset(seed=3)
        assert raw_obs["mission"] in env.unwrapped.language.instructions("test")  # env_config reached gym.make
        np.testing.assert_array_equal(obs["mission"], env.tokenizer.encode(raw_obs["mission"]))
        np.testing.assert_array_equal(obs["image"], raw_obs["image"])
        for _ in range(3):
            action = env.action_space.sample()
            obs, _, terminated, truncated, _ = env.step(action)
            raw_obs, *_ = raw.step(action)
            assert env.observation_space.contains(obs)
            np.testing.assert_array_equal(obs["image"], raw_obs["image"])
            if terminated or truncated:
                break
    finally:
        env.close()
        raw.close()


def test_bad_ids_and_batched_requests_are_refused():
    with pytest.raises(ValueError, match=r"'LangGoal/KGW-Nothing-v0' is not a LangGoal env.*KGW-Single-v0"):
        register_envs(["LangGoal/KGW-Single-v0", "LangGoal/KGW-Nothing-v0"])
    with pytest.raises(ValueError, match="'CartPole-v1' is not a LangGoal env"):
        make_env("CartPole-v1")
    with pytest.raises(ValueError, match=r"num_envs=4.*vector_entry_point.*'sync'"):
        make_env(ENV, {"num_envs": 4})


def test_example_trains_saves_and_its_agent_is_scored_by_the_protocol(ray_on_host, example, tmp_path):
    cfg = example.Config(iterations=2, train_batch_size=128, minibatch_size=64, num_epochs=1, num_env_runners=1,
                         num_envs_per_env_runner=2, rollout_fragment_length=64, out=str(tmp_path / "run"))
    checkpoint = example.train(cfg, log=False)
    meta = json.loads((checkpoint / example.META_FILE).read_text())
    assert meta["env_id"] == ENV and meta["iterations"] == 2 and meta["env_steps"] >= 2 * 128
    with pytest.raises(FileExistsError, match="never overwritten"):
        example.train(cfg, log=False)

    protocol = Protocol(episodes_per_split={"kgw": 5})
    spec = "rllib_kgw_single:make_agent"  # what `langgoal evaluate --agent` takes
    kwargs = {"checkpoint": str(checkpoint)}
    outcomes = evaluate(spec, ENV, "all", agent_kwargs=kwargs, protocol=protocol, progress=False)
    for split in SPLIT_NAMES:
        rows = outcomes[ENV][split]
        assert [(r["seed"], r["instruction"]) for r in rows] == list(protocol.episodes(ENV, split))
        assert all(1 <= r["length"] <= 25 and r["return"] in (0.0, 1.0) for r in rows)
    # greedy: the same episodes give the same outcomes
    again = evaluate(spec, ENV, "train", agent_kwargs=kwargs, protocol=protocol, progress=False)
    assert again[ENV]["train"] == outcomes[ENV]["train"]

    # On raw observations the adapter acts as its module does on the registry's tokenized env.
    import torch
    from ray.rllib.core.columns import Columns

    agent = example.make_agent(str(checkpoint), ENV)
    raw, tokenized = gym.make(ENV), make_env(ENV)
    for seed in range(3):
        obs, _ = raw.reset(seed=seed)
        tok, _ = tokenized.reset(seed=seed)
        done = False
        while not done:
            batch = {k: torch.as_tensor(v[None]) for k, v in tok.items()}
            logits = agent.module.forward_inference({Columns.OBS: batch})[Columns.ACTION_DIST_INPUTS]
            action = agent.act(obs)
            assert action == int(logits[0].argmax())
            obs, _, terminated, truncated, _ = raw.step(action)
            tok, *_ = tokenized.step(action)
            done = terminated or truncated

    # module.pt holds the weights RLlib checkpointed for the Learner's module
    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_LEARNER_GROUP, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID
    from ray.rllib.core.rl_module.rl_module import RLModule

    rllib_module = RLModule.from_checkpoint(
        checkpoint / COMPONENT_LEARNER_GROUP / COMPONENT_LEARNER / COMPONENT_RL_MODULE / DEFAULT_MODULE_ID)
    ours, theirs = agent.module.state_dict(), rllib_module.state_dict()
    assert ours.keys() == theirs.keys() and all(torch.equal(ours[k], theirs[k]) for k in ours)

    with pytest.raises(ValueError, match=r"KGW-Compose-v0 tokenizes missions as .*trained on LangGoal/KGW-Single-v0"):
        example.make_agent(str(checkpoint), "LangGoal/KGW-Compose-v0")
    with pytest.raises(FileNotFoundError, match="langgoal.json not found"):
        example.make_agent(str(tmp_path), ENV)


class _OpensAFile:
    """Unpickling this creates a file: what a crafted checkpoint could do instead."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (str(self.path), "w"))


def test_agent_never_unpickles_code_from_a_checkpoint(ray_on_host, example, tmp_path):
    import shutil

    import torch

    cfg = example.Config(iterations=1, train_batch_size=64, minibatch_size=64, num_epochs=1, num_env_runners=0,
                         num_envs_per_env_runner=1, rollout_fragment_length=64, out=str(tmp_path / "run"))
    crafted = tmp_path / "crafted"
    shutil.copytree(example.train(cfg, log=False), crafted)
    marker = tmp_path / "ran"
    torch.save({"pi.weight": _OpensAFile(marker)}, crafted / example.WEIGHTS_FILE)
    with pytest.raises(ValueError, match=r"(?s)module.pt is not the weights of a GatedAttentionKGW.*Weights only load"):
        example.make_agent(str(crafted), ENV)
    assert not marker.exists()
    # weights of another net (a wrong size) are refused too, not loaded in part
    torch.save({"pi.weight": torch.zeros(3, 3)}, crafted / example.WEIGHTS_FILE)
    with pytest.raises(ValueError, match=r"(?s)not the weights of a GatedAttentionKGW.*Missing key"):
        example.make_agent(str(crafted), ENV)


def test_rest_of_langgoal_envs_never_imports_ray():
    code = (
        "import sys, gymnasium as gym\n"
        "import langgoal_envs, langgoal_envs.cli, langgoal_envs.agents, langgoal_envs.evaluation.runner\n"
        "from langgoal_envs.language.tokenizer import TokenizedMission\n"
        "env = TokenizedMission(gym.make('LangGoal/KGW-Single-v0')); env.reset(seed=0); env.step(0)\n"
        "print(sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == "[]"


def test_without_ray_the_module_names_the_extra():
    # None in sys.modules is how Python marks a module as absent: `import ray` then fails.
    code = "import sys; sys.modules['ray'] = None\nimport langgoal_envs.rllib\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 1
    from langgoal_envs.extras import install_command

    assert "ImportError: the optional extra 'ray' is needed for langgoal_envs.rllib (Ray RLlib)" in out.stderr
    assert install_command("ray") in out.stderr
