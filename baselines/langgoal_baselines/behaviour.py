"""What an agent does, counted: ``langgoal-analyze behaviour``.

Plays the agent on ``episodes`` train episodes (reset seeds ``seed``, ``seed + 1``, ...; the agent
reset at each) and counts its actions by name, its successes, its episode lengths and, on the Doom
rooms, how many objects each episode reached (``info["reached"]``). It tells a stalled learner from a
slow one: the Doom-Compose agents at 275k frames turned on 94-96% of their steps and reached no object
in most episodes, where a Doom-Easy agent that solves its room goes forward on about half of them
(baselines/README.md, "Doom-Compose runs").

On a single-target Doom room it also splits the episodes by whether the target was in view at the
start (``info["seen"]`` after the reset: the field of view against the true positions,
:mod:`langgoal_envs.doom.view`) and counts, of those that began with it out of view, how many brought
it into view; in each group, how many succeeded and how many ended at another object. It tells a
learner that cannot find the target from one that sees it and does not go to it.

Where the actions include ``turn_left`` and ``turn_right`` (the Doom rooms), ``turn_reversals`` is the
share of steps that turn the other way from the step before: a learner dithering in place (left, right,
left, ...) scores near 1, one that sweeps the room in one direction near 0, uniform random play 2/9.

Where the agent keeps its action scores (a Q-agent's ``last_scores``), ``action_gap`` is the median over
steps of the best score minus the second best, and ``relative_gap`` the median of that over the best
score. With discount gamma, acting right one step later costs a fraction 1 - gamma of the value
(0.01 at the Doom rooms' 0.99): where the net's own gaps are several times that, the order of its near-equal
actions is its estimation noise, not the discount.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

import gymnasium as gym
import numpy as np

from langgoal_envs.agents import reset_agent

#: Where a single-target room's target was: in view at the start, brought into view later, never seen.
WHERE = ("in_view", "found", "never_seen")


def behaviour(agent: Any, env_id: str, episodes: int = 40, seed: int = 1000) -> dict[str, Any]:
    """Counts of ``agent`` playing ``episodes`` train episodes of ``env_id`` (see the module docstring)."""
    env = gym.make(env_id, instructions="train")
    names = list(getattr(env.unwrapped, "action_names", range(env.action_space.n)))
    actions: Counter[int] = Counter()
    lengths, successes, reached = [], [], Counter()
    search = Counter()  # the single-target split (module docstring)
    single = False
    turns = {names.index("turn_left"), names.index("turn_right")} if {"turn_left", "turn_right"} <= set(names) else None
    reversals = 0
    gaps, relative = [], []
    try:
        for k in range(episodes):
            obs, info = env.reset(seed=seed + k)
            room = getattr(env.unwrapped, "room", None)  # a Doom room's layout, drawn at the reset
            single = room is not None and len(room.targets) == 1  # Doom-Compose has two: no one "the target"
            target = room.targets[0] if single else None
            at_start = single and target in info["seen"]
            reset_agent(agent, None)
            done, steps, reward, last = False, 0, 0.0, None
            while not done:
                action = int(agent.act(obs))
                actions[action] += 1
                scores = getattr(agent, "last_scores", None)
                if scores is not None:
                    best, second = np.sort(np.asarray(scores, dtype=np.float64).reshape(-1))[::-1][:2]
                    gaps.append(best - second)
                    relative.append((best - second) / best if best > 0 else np.nan)
                reversals += bool(turns) and {last, action} == turns
                last = action
                obs, reward, terminated, truncated, info = env.step(action)
                steps, done = steps + 1, terminated or truncated
            lengths.append(steps)
            successes.append(float(reward) > 0)
            if "reached" in info:
                reached[len(info["reached"])] += 1
            if single:
                found = target in info["seen"]
                key = "in_view" if at_start else "found" if found else "never_seen"
                search[key] += 1
                search[key + "_success"] += successes[-1]
                search[key + "_wrong"] += bool(info["reached"]) and not successes[-1]  # ended at another object
    finally:
        env.close()
    total = sum(actions.values())
    return {
        "env_id": env_id,
        "episodes": episodes,
        "success": float(np.mean(successes)),
        "mean_length": float(np.mean(lengths)),
        "action_share": {str(names[a]): actions[a] / total for a in range(len(names))},
        "action_counts": {str(names[a]): actions[a] for a in range(len(names))},
        "objects_reached": {str(n): reached[n] for n in sorted(reached)} or None,
        "turn_reversals": reversals / total if turns else None,
        "action_gap": float(np.median(gaps)) if gaps else None,
        "relative_gap": float(np.nanmedian(relative)) if gaps and not np.isnan(relative).all() else None,
        # episodes (and their successes) by where the target was: in view at the start, brought into view, never
        "target": {f"{where}{what}": search[f"{where}{what}"] for where in WHERE
                   for what in ("", "_success", "_wrong")} if single else None,
    }


def report(result: dict[str, Any]) -> str:
    """The counts in a few lines."""
    shares = ", ".join(f"{name} {share:.0%}" for name, share in result["action_share"].items())
    lines = [f"{result['env_id']}, {result['episodes']} train episodes: success {result['success']:.3f}, "
             f"mean length {result['mean_length']:.1f}", f"actions: {shares}"]
    if result.get("turn_reversals") is not None:
        lines[-1] += f"; turn reversals {result['turn_reversals']:.0%} of steps"
    if result.get("action_gap") is not None:
        rel = result.get("relative_gap")
        lines.append(f"action gap (best minus second-best score, median over steps): {result['action_gap']:.4f}"
                     + (f", {rel:.1%} of the best score" if rel is not None else ""))
    if result["objects_reached"]:
        lines.append("objects reached per episode: " + ", ".join(f"{n}: {c}" for n, c in result["objects_reached"].items()))
    t = result.get("target")
    if t:
        said = {w: f"{t[w]} ({t[w + '_success']} successes, {t[w + '_wrong']} at another object)"
                for w in WHERE}
        lines.append(f"the target in view at the start: {said['in_view']}; out of view: brought into view in "
                     f"{said['found']}, never seen in {said['never_seen']}")
    return "\n".join(lines)


def run(agent: Any, env_id: str, episodes: int, seed: int, out: str | None) -> int:
    """``langgoal-analyze behaviour``: print the counts (and write them to ``out`` as JSON)."""
    result = behaviour(agent, env_id, episodes, seed)
    print(report(result), flush=True)
    if out:
        with open(out, "x") as f:  # never overwrites
            json.dump(result, f, indent=1)
    return 0
