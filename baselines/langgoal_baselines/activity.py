"""``langgoal-analyze activity``: is a trained net still alive, and does what it sees change what it does?

A net whose ReLU units have all died (their inputs below zero on every
frame) computes the same action scores whatever the frame: its policy is
then blind, an open-loop sequence driven by the recurrent state and the
step. That happened to GA-A3C on Doom-Easy with a shared Adam at 1e-3
(``baselines/README.md``, "GA-A3C"). This module measures it on the env's own
first frames (``reset(seed=s)`` for ``s`` in ``range(frames)``, each with its
own mission), at the first step of an episode (the recurrent state zero):

* per ``Conv2d`` / ``Linear`` layer of the net: the share of its outputs above
  zero, and its units (channels of a conv, features of a linear layer) above
  zero on at least one frame. For a layer followed by a ReLU (the convs, the
  Doom net's ``fc``) a unit never above zero is dead: nothing it computes
  reaches the next layer;
* ``score_spread``: the standard deviation of each action's score (Q-value
  or policy logit) across the frames, averaged over actions; 0 means the
  frames do not change the scores at all;
* ``greedy``: how many frames chose each action.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from langgoal_envs.evaluation.runner import stack_observations

from langgoal_baselines.agent import obs_tensors, played_obs
from langgoal_baselines.networks import action_scores


def first_frames(env_id: str, frames: int) -> dict[str, Any]:
    """A batch of the env's first observations, ``reset(seed=s)`` for ``s`` in ``range(frames)``."""
    import langgoal_envs  # noqa: F401  (registers the envs)

    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 2:
        raise ValueError(f"frames={frames!r}; it must be an int >= 2 (a spread needs two frames)")
    env = gym.make(env_id)
    try:
        obs = [env.reset(seed=s)[0] for s in range(frames)]
    finally:
        env.close()
    return stack_observations(obs)


def activity(agent: Any, env_id: str, frames: int = 20) -> dict[str, Any]:
    """The numbers of the module docstring for ``agent`` (a baselines ``QAgent``: ``net``, ``encode``) on ``env_id``."""
    net: nn.Module = agent.net
    batch = first_frames(env_id, frames)
    outputs: dict[str, torch.Tensor] = {}
    hooks = [module.register_forward_hook(lambda _m, _i, out, name=name: outputs.__setitem__(name, out.detach()))
             for name, module in net.named_modules() if isinstance(module, (nn.Conv2d, nn.Linear))]
    try:
        with torch.no_grad():
            goal = agent.encode(batch["mission"])
            image, history = obs_tensors(played_obs(net, batch))
            if getattr(net, "recurrent", False):
                out, _ = net(image, goal, None)
            else:
                out = net(image, goal, history)
            scores = action_scores(out)
    finally:
        for hook in hooks:
            hook.remove()
    layers = []
    for name, out in outputs.items():
        if out.shape[0] != frames:  # a layer that does not run per frame (the goal encoder's, once per mission)
            continue
        positive = out > 0
        per_unit = positive.flatten(2).any(2) if positive.dim() > 2 else positive  # (frames, units)
        layers.append({"layer": name, "units": int(per_unit.shape[1]), "active_units": int(per_unit.any(0).sum()),
                       "active_share": round(float(positive.float().mean()), 4)})
    return {"env_id": env_id, "frames": frames, "layers": layers,
            "score_spread": float(scores.std(0).mean()),
            "greedy": np.bincount(scores.argmax(1).numpy(), minlength=scores.shape[1]).tolist()}


def report(result: Mapping[str, Any]) -> str:
    """The result as a small text table."""
    lines = [f"{result['env_id']}, first step of {result['frames']} reset frames (seeds 0-{result['frames'] - 1})",
             f"{'layer':<24}{'units active':>14}{'outputs > 0':>14}"]
    for layer in result["layers"]:
        lines.append(f"{layer['layer']:<24}{layer['active_units']:>8} / {layer['units']:<5}{layer['active_share']:>13.1%}")
    lines.append(f"action scores' spread across frames: {result['score_spread']:.6f}  (0: the frames change nothing)")
    lines.append(f"greedy actions over the frames: {result['greedy']}")
    return "\n".join(lines)


def run(agent: Any, env_id: str, frames: int, out: str | None) -> int:
    """``langgoal-analyze activity``: print the report, write the JSON to ``out`` if given."""
    result = activity(agent, env_id, frames)
    print(report(result), flush=True)
    if out:
        with open(out, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=1)
        print(f"wrote {out}", flush=True)
    return 0
