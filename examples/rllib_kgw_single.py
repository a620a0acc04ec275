"""PPO on LangGoal/KGW-Single-v0 with RLlib's current API stack and a gated-attention RLModule.

Train (writes ``runs/rllib-kgw-single/checkpoint``), then score the agent on the protocol's
splits with ``langgoal evaluate`` through this file's agent adapter::

    python examples/rllib_kgw_single.py --iterations 100 --out runs/rllib-kgw-single
    PYTHONPATH=examples langgoal evaluate --agent rllib_kgw_single:make_agent \\
        --agent-arg checkpoint=runs/rllib-kgw-single/checkpoint --env LangGoal/KGW-Single-v0 --split all

(``PYTHONPATH=examples``: this file is a script, not an installed package.) Needs
``pip install "langgoal-envs[ray]"``.

What is in here, top to bottom:

* :class:`Config`: every setting, each a command-line flag (``--iterations 100``).
* :class:`GatedAttentionKGW`: a torch ``RLModule`` mirroring the KGW-Single net of the
  ACTRCE paper's appendix C: convs 32, 64 (stride 2), 64, 128 (stride 2) over the 9x9x7
  grid; the mission's token ids through word embeddings (32) and a GRU (128), whose last
  state gives a 128-unit sigmoid vector that gates the 128 feature maps channel-wise;
  FC 256; then a policy head (logits) and a value head (PPO needs ``ValueFunctionAPI``).
* :func:`ppo_config`, :func:`train`: RLlib's PPO (RLModule / Learner / EnvRunner) on the
  envs that ``langgoal_envs.rllib`` registers with Tune (mission tokenized); the
  checkpoint is RLlib's own (``Algorithm.save_to_path``, to go on training in RLlib) plus
  the Learner's module weights (``module.pt``, tensors only) and ``langgoal.json`` (env id,
  tokenizer, net sizes).
* :class:`RLlibAgent`, :func:`make_agent`: the agent protocol (``act(observation)``) on raw
  observations: it builds the module from this file, loads ``module.pt`` with
  ``torch.load(weights_only=True)`` (RLlib's files are pickles, which run code when loaded:
  an agent never reads them), tokenizes the mission itself with the tokenizer it was
  trained with and acts greedily (argmax of the logits).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import ray
import torch
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import ValueFunctionAPI
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.models.torch.misc import normc_initializer
from torch import nn

from langgoal_envs.rllib import make_env, register_envs


@dataclass
class Config:
    """Every setting of a run (each one is a flag: ``--train-batch-size 2000``)."""

    env_id: str = "LangGoal/KGW-Single-v0"
    instructions: str = "train"  # the split missions are sampled from while training
    iterations: int = 100  # PPO iterations (one batch of train_batch_size env steps each)
    seed: int = 0
    out: str = "runs/rllib-kgw-single"  # the checkpoint goes to OUT/checkpoint
    # Sampling: EnvRunner actors (0: sample in the driver), envs in each.
    num_env_runners: int = 1
    num_envs_per_env_runner: int = 8
    rollout_fragment_length: int = 125
    # PPO
    train_batch_size: int = 2000
    minibatch_size: int = 250
    num_epochs: int = 4
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_param: float = 0.2
    entropy_coeff: float = 0.01
    vf_loss_coeff: float = 0.5
    # The net (appendix C sizes)
    embed_dim: int = 32
    gru_hidden: int = 128
    # torch threads of this process, which holds the Learner (None: torch's default, one per core).
    # On the shared 2-core machine a PPO minibatch took 73 ms of CPU on 1 thread and 892 ms on 2,
    # whose threads spin on cores that other processes hold (measured).
    torch_threads: int | None = 1
    # ray.init(num_cpus=...) when this script starts Ray (None: every core)
    num_cpus: int | None = None

    def __post_init__(self) -> None:
        # RLlib checks its own settings; these two are the example's.
        if self.iterations < 1:
            raise ValueError(f"iterations={self.iterations!r}; it must be >= 1")
        if self.torch_threads is not None and self.torch_threads < 1:
            raise ValueError(f"torch_threads={self.torch_threads!r}; it must be >= 1 or None")


#: The env, tokenizer and net sizes a checkpoint was trained with, next to RLlib's files.
META_FILE = "langgoal.json"
#: The Learner's RLModule weights (a dict of tensors), next to RLlib's files.
WEIGHTS_FILE = "module.pt"


def _he(*modules: nn.Module) -> None:
    """He weights, zero biases: the default init shrinks KGW's sparse one-hot features (see baselines/networks.py)."""
    for module in modules:
        for m in module.modules():
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                nn.init.zeros_(m.bias)


class GatedAttentionKGW(TorchRLModule, ValueFunctionAPI):
    """Gated-attention actor-critic for a ``Dict`` observation with ``image`` (H, W, C) and ``mission`` ids.

    ``model_config``: ``embed_dim`` (32) and ``gru_hidden`` (128). The image is
    channels-last (KGW's 9x9x7); ``mission`` is ``MultiDiscrete`` token ids,
    padded with 0 after the words (``TokenizedMission``).
    """

    def setup(self) -> None:
        space = self.observation_space
        if not isinstance(space, gym.spaces.Dict) or not {"image", "mission"} <= set(space.spaces):
            raise ValueError(f"GatedAttentionKGW needs a Dict observation with 'image' and 'mission'; got {space}")
        image, mission = space["image"], space["mission"]
        if len(image.shape) != 3 or not isinstance(mission, gym.spaces.MultiDiscrete):
            raise ValueError(
                f"GatedAttentionKGW needs image (H, W, C) and MultiDiscrete mission ids; got {image}, {mission}")
        if not isinstance(self.action_space, gym.spaces.Discrete):
            raise ValueError(f"GatedAttentionKGW needs a Discrete action space; got {self.action_space}")
        height, width, channels = image.shape
        embed, hidden = int(self.model_config.get("embed_dim", 32)), int(self.model_config.get("gru_hidden", 128))
        self.embedding = nn.Embedding(int(mission.nvec.max()), embed, padding_idx=0)
        self.gru = nn.GRU(embed, hidden, batch_first=True)
        # Appendix C: 32 3x3/1, 64 3x3/2, 64 3x3/1, 128 3x3/2 (padding 1: 9x9 -> 9, 5, 5, 3).
        self.convs = nn.Sequential(
            nn.Conv2d(channels, 32, 3, 1, 1), nn.ReLU(),
            nn.Conv2d(32, 64, 3, 2, 1), nn.ReLU(),
            nn.Conv2d(64, 64, 3, 1, 1), nn.ReLU(),
            nn.Conv2d(64, 128, 3, 2, 1), nn.ReLU(),
        )
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, channels, height, width)).numel()
        self.gate = nn.Linear(hidden, 128)  # the sigmoid vector over the last conv's 128 maps
        self.fc = nn.Sequential(nn.Linear(flat, 256), nn.ReLU())
        self.pi = nn.Linear(256, int(self.action_space.n))
        self.vf = nn.Linear(256, 1)
        _he(self.convs, self.fc)
        normc_initializer(0.01)(self.pi.weight)  # near-uniform first policy
        normc_initializer(1.0)(self.vf.weight)
        nn.init.zeros_(self.pi.bias)
        nn.init.zeros_(self.vf.bias)

    def features(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """The FC 256 features of a batch of observations (shared by the policy and the value head)."""
        tokens = obs["mission"].long()
        states, _ = self.gru(self.embedding(tokens))
        # Padding follows the words, so the output at the last word is the GRU's final state.
        last = (tokens != 0).sum(1).clamp(min=1) - 1
        summary = states[torch.arange(len(tokens), device=tokens.device), last]
        x = self.convs(obs["image"].permute(0, 3, 1, 2).float())
        x = x * torch.sigmoid(self.gate(summary))[:, :, None, None]
        return self.fc(x.flatten(1))

    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        return {Columns.ACTION_DIST_INPUTS: self.pi(self.features(batch[Columns.OBS]))}

    def _forward_train(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        embeddings = self.features(batch[Columns.OBS])
        return {Columns.ACTION_DIST_INPUTS: self.pi(embeddings), Columns.EMBEDDINGS: embeddings}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        if embeddings is None:
            embeddings = self.features(batch[Columns.OBS])
        return self.vf(embeddings).squeeze(-1)


def model_config(cfg: Config) -> dict[str, int]:
    """The ``model_config`` of :class:`GatedAttentionKGW` from a run's settings."""
    return {"embed_dim": cfg.embed_dim, "gru_hidden": cfg.gru_hidden}


def ppo_config(cfg: Config) -> PPOConfig:
    """RLlib's PPO on ``cfg.env_id`` (registered with Tune, mission tokenized) with :class:`GatedAttentionKGW`."""
    return (
        PPOConfig()
        .environment(cfg.env_id, env_config={"instructions": cfg.instructions})
        .env_runners(num_env_runners=cfg.num_env_runners, num_envs_per_env_runner=cfg.num_envs_per_env_runner,
                     rollout_fragment_length=cfg.rollout_fragment_length)
        .training(train_batch_size_per_learner=cfg.train_batch_size, minibatch_size=cfg.minibatch_size,
                  num_epochs=cfg.num_epochs, lr=cfg.lr, gamma=cfg.gamma, lambda_=cfg.gae_lambda,
                  clip_param=cfg.clip_param, entropy_coeff=cfg.entropy_coeff, vf_loss_coeff=cfg.vf_loss_coeff)
        .rl_module(rl_module_spec=RLModuleSpec(module_class=GatedAttentionKGW, model_config=model_config(cfg)))
        .debugging(seed=cfg.seed)
    )


def env_steps(result: dict[str, Any]) -> int:
    """Env steps sampled so far, from an ``Algorithm.train()`` result."""
    return int(result["env_runners"]["num_env_steps_sampled_lifetime"])


def train(cfg: Config, log: bool = True) -> Path:
    """Train PPO for ``cfg.iterations`` iterations on a running Ray; the checkpoint folder.

    The checkpoint (``cfg.out``/checkpoint, refused if it exists) is
    RLlib's ``Algorithm.save_to_path`` plus :data:`WEIGHTS_FILE` (the
    Learner's module weights) and :data:`META_FILE` (env id, tokenizer, net
    sizes, iterations and env steps trained, the config); an agent loads it
    with :func:`make_agent`.
    """
    out = Path(cfg.out) / "checkpoint"
    if out.exists():
        raise FileExistsError(f"{out} exists; choose another --out (a checkpoint is never overwritten)")
    if cfg.torch_threads is not None:
        torch.set_num_threads(cfg.torch_threads)
    if __name__ != "__main__":
        # Imported (by a test, say) rather than run: Ray's workers cannot import this
        # file by name, so its classes travel by value, as they do from a script.
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    register_envs(cfg.env_id)
    env = make_env(cfg.env_id, {"instructions": cfg.instructions})
    tokenizer = env.tokenizer
    env.close()
    algo = ppo_config(cfg).build_algo()
    try:
        start = time.perf_counter()
        for i in range(1, cfg.iterations + 1):
            result = algo.train()
            if log:
                ret = result["env_runners"].get("episode_return_mean", float("nan"))
                print(f"iteration {i:4d}  env steps {env_steps(result):8d}  return {ret:6.3f}  "
                      f"{time.perf_counter() - start:7.1f} s", flush=True)
        algo.save_to_path(out.resolve())
        component = "/".join((COMPONENT_LEARNER, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID))
        state = algo.learner_group.get_state(components=component)
        weights = state[COMPONENT_LEARNER][COMPONENT_RL_MODULE][DEFAULT_MODULE_ID]
        torch.save({k: torch.as_tensor(v) for k, v in weights.items()}, out / WEIGHTS_FILE)
    finally:
        algo.stop()
    meta = {"env_id": cfg.env_id, "tokens": list(tokenizer.tokens), "length": tokenizer.length,
            "model_config": model_config(cfg), "iterations": cfg.iterations, "env_steps": env_steps(result),
            "config": dataclasses.asdict(cfg)}
    (out / META_FILE).write_text(json.dumps(meta, indent=1))
    return out


class RLlibAgent:
    """A trained RLModule acting greedily on the protocol's raw observations (the mission as text).

    Args:
        checkpoint: A folder written by :func:`train`.
        env_id: The env it is evaluated on; its standard tokenizer must be the
            one the module was trained with (else ``ValueError``).
        threads: torch's thread count, set here (``None``: left as it is). One
            observation at a time gains nothing from more; with 2 threads on a
            busy 2-core machine an action took 16x longer (measured).
    """

    def __init__(self, checkpoint: str | Path, env_id: str, threads: int | None = 1) -> None:
        if threads is not None:
            if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
                raise ValueError(f"threads={threads!r}; it must be a positive int or None")
            torch.set_num_threads(threads)
        checkpoint = Path(checkpoint)
        meta_path = checkpoint / META_FILE
        if not meta_path.is_file():
            raise FileNotFoundError(f"{meta_path} not found: checkpoint must be a folder written by "
                                    f"examples/rllib_kgw_single.py (OUT/checkpoint)")
        meta = json.loads(meta_path.read_text())
        env = make_env(env_id)  # the wrapper training used: its spaces and tokenizer
        try:
            spaces, self.tokenizer = (env.observation_space, env.action_space), env.tokenizer
        finally:
            env.close()
        if list(self.tokenizer.tokens) != meta["tokens"] or self.tokenizer.length != meta["length"]:
            raise ValueError(
                f"{env_id} tokenizes missions as {self.tokenizer.tokens} (length {self.tokenizer.length}); "
                f"the checkpoint was trained on {meta['env_id']} with {tuple(meta['tokens'])} (length {meta['length']})"
            )
        self.module = GatedAttentionKGW(observation_space=spaces[0], action_space=spaces[1],
                                        model_config=meta["model_config"])
        path = checkpoint / WEIGHTS_FILE
        try:
            weights = torch.load(path, map_location="cpu", weights_only=True)
            self.module.load_state_dict(weights)
        except (pickle.UnpicklingError, RuntimeError, AttributeError, TypeError) as err:
            raise ValueError(f"{path} is not the weights of a GatedAttentionKGW for {env_id}: {err}") from err
        self.module.eval()
        self.keys = tuple(spaces[0].spaces)

    def act(self, observation: dict[str, Any]) -> int:
        """The most probable action (argmax of the policy's logits) for one raw observation."""
        obs = {k: torch.as_tensor(np.asarray(observation[k])[None]) for k in self.keys if k != "mission"}
        obs["mission"] = torch.as_tensor(self.tokenizer.encode(observation["mission"])[None])
        with torch.no_grad():
            logits = self.module.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
        return int(logits[0].argmax())


def make_agent(checkpoint: str, env_id: str, threads: int | None = 1) -> RLlibAgent:
    """Agent factory for ``langgoal evaluate --agent rllib_kgw_single:make_agent --agent-arg checkpoint=DIR``."""
    return RLlibAgent(checkpoint, env_id, threads)


def parse_args(argv: list[str] | None = None) -> Config:
    """A :class:`Config` from command-line flags (one per field)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for f in dataclasses.fields(Config):
        kind = {"int | None": _int_or_none, "float": float, "int": int, "str": str}[f.type]
        p.add_argument(f"--{f.name.replace('_', '-')}", type=kind, default=f.default, help=f"default: {f.default}")
    return Config(**vars(p.parse_args(argv)))


def _int_or_none(text: str) -> int | None:
    """``"none"`` -> None, else an int."""
    if text.lower() == "none":
        return None
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither an int nor 'none'") from None


def main(argv: list[str] | None = None) -> None:
    """Train (starting Ray on this machine unless it is running), then print the checkpoint folder."""
    cfg = parse_args(argv)
    if not ray.is_initialized():
        ray.init(num_cpus=cfg.num_cpus, include_dashboard=False)
    print(f"checkpoint: {train(cfg)}")


if __name__ == "__main__":
    main()
