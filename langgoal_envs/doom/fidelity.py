"""Measure what Doom's vanishing pickups would do under the original's reach rule.

``python -m langgoal_envs.doom.fidelity [--episodes N] [--envs ID ...]``

In Doom, keys and armor are pickups: they vanish as soon as the player's box
touches them (``16 + 20`` units from the centre along an axis, up to 51
units on a diagonal), while the original benchmark counts an object reached
only when the agent *ends a step* within 40 units of it (Euclidean). A
pickup touched in passing, or at a corner, is then gone from view but not
reached. This plays episodes with the engine's own pickups
(``DoomEngine(vanishing_pickups=True)``) under the rooms' rules and counts,
for the random agent and the scripted expert, the episodes in which a
pickup vanished before it was reached, and those in which that pickup was
the target. The rooms avoid this by spawning copies that stay
(:mod:`langgoal_envs.doom.wad`).
"""

from __future__ import annotations

import argparse
from typing import Any

import gymnasium as gym
import numpy as np

DEFAULT_ENVS = ("LangGoal/Doom-Easy-v0", "LangGoal/Doom-Medium-v0", "LangGoal/Doom-Hard-v0", "LangGoal/Doom-Hard7-v0")


def vanishing_pickups(env_id: str, episodes: int, agent: str, seed: int = 0) -> dict[str, float]:
    """Fractions of episodes in which a pickup (any / the target) vanished before it was reached."""
    import langgoal_envs  # noqa: F401  (registers the ids)
    from langgoal_envs.doom.expert import DoomExpert
    from langgoal_envs.doom.game import DoomEngine
    from langgoal_envs.doom.objects import OBJECTS

    env = gym.make(env_id)
    core = env.unwrapped
    # The engine's own pickup classes, and the objects' info to see which are still there.
    core._engine.close()
    core._engine = DoomEngine(core.room_side, core._mode_w, core._mode_h, labels=True, vanishing_pickups=True)
    expert = DoomExpert().bind(env) if agent == "expert" else None
    rng = np.random.default_rng(seed)
    with_pickup = any_lost = target_lost = 0
    try:
        for episode in range(episodes):
            obs, info = env.reset(seed=seed + episode)
            room = core.room
            pickups = {i for i, c in enumerate(room.objects) if not OBJECTS[c].solid}
            with_pickup += bool(pickups)
            lost: set[int] = set()
            if expert is not None:
                expert.reset()
            done = False
            while not done:
                action = expert.act(obs) if expert is not None else int(rng.integers(3))
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
                present = {(round(o.position_x), round(o.position_y))
                           for o in core.engine.game.get_state().objects if o.name != "DoomPlayer"}
                lost |= {i for i in pickups if i not in info["reached"] and tuple(room.positions[i]) not in present}
            any_lost += bool(lost)
            target_lost += bool(lost & set(room.targets))
    finally:
        env.close()
    return {"episodes": episodes, "with_pickup": with_pickup / episodes,
            "pickup_lost": any_lost / episodes, "target_lost": target_lost / episodes}


def main(argv: list[str] | None = None) -> int:
    """Print the table; returns 0."""
    parser = argparse.ArgumentParser(prog="python -m langgoal_envs.doom.fidelity", description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=200, help="episodes per env and agent (default 200)")
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS), help="env ids")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1 (got {args.episodes})")
    print(f"{'env':<26} {'agent':<7} {'episodes':>8} {'a pickup vanished unreached':>28} {'the target did':>15}")
    for env_id in args.envs:
        for agent in ("random", "expert"):
            r: dict[str, Any] = vanishing_pickups(env_id, args.episodes, agent)
            print(f"{env_id:<26} {agent:<7} {r['episodes']:>8} {r['pickup_lost']:>28.1%} {r['target_lost']:>15.1%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
