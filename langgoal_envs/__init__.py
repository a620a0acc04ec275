"""LangGoal: language-conditioned, sparse-reward RL environments with hindsight teachers.

``import langgoal_envs`` registers every environment with Gymnasium::

    import gymnasium as gym
    import langgoal_envs

    env = gym.make("LangGoal/KGW-Compose-v0")
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

#: Every registered KrazyGrid env id with its constructor arguments.
KGW_ENVS: dict[str, dict] = {
    "LangGoal/KGW-Single-v0": {"variant": "single", "n_lava": 3},
    "LangGoal/KGW-Single-6Lava-v0": {"variant": "single", "n_lava": 6},
    "LangGoal/KGW-Compose-v0": {"variant": "compose", "n_lava": 3},
}

# ViZDoom language rooms (optional extra ``doom``). Registering needs no ViZDoom:
# the entry points are imported only by gymnasium.make, which then fails naming
# the install command for this copy (langgoal_envs.extras) when the engine is missing.
#: Every registered Doom env id with its constructor arguments.
DOOM_ENVS: dict[str, dict] = {
    "LangGoal/Doom-Easy-v0": {"mode": "easy"},
    "LangGoal/Doom-Medium-v0": {"mode": "medium"},
    "LangGoal/Doom-Hard-v0": {"mode": "hard"},
    # 7 objects in a room of 1.5x the area (side 384 * sqrt(1.5) = 470).
    "LangGoal/Doom-Hard7-v0": {"mode": "hard", "n_objects": 7, "room_side": 470},
    "LangGoal/Doom-Compose-v0": {"mode": "easy", "variant": "compose"},
}


#: env family -> (its ids, single-env entry point, batched entry point)
FAMILIES: dict[str, tuple[dict[str, dict], str, str]] = {
    "kgw": (KGW_ENVS, "langgoal_envs.kgw.env:KrazyGridEnv", "langgoal_envs.kgw.vector:KrazyGridVectorEnv"),
    "doom": (DOOM_ENVS, "langgoal_envs.doom.env:DoomRoomEnv", "langgoal_envs.doom.vector:DoomVectorEnv"),
}

for _ids, _entry, _vector_entry in FAMILIES.values():
    for _env_id, _kwargs in _ids.items():
        if _env_id not in registry:
            register(id=_env_id, entry_point=_entry, vector_entry_point=_vector_entry, kwargs=dict(_kwargs))


def env_ids() -> tuple[str, ...]:
    """All LangGoal env ids registered with Gymnasium."""
    return tuple(k for k in registry if k.startswith("LangGoal/"))
