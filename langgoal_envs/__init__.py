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


def family(env_id: str) -> str:
    """The family (``"kgw"`` or ``"doom"``) of a registered LangGoal env id: the family whose env makes it.

    Read from the id's registered entry point, so an id registered elsewhere with a LangGoal env
    (``register("MyRoom-v0", entry_point="langgoal_envs.doom.env:DoomRoomEnv", ...)``) has its
    family too. The one place a family is decided: the protocol, the agents and the baselines ask here.
    """
    spec = registry.get(env_id) if isinstance(env_id, str) else None
    entry = spec.entry_point if spec is not None and isinstance(spec.entry_point, str) else ""
    for name, (_ids, env_entry, _vector_entry) in FAMILIES.items():
        if entry == env_entry or entry.startswith(env_entry.partition(":")[0].rpartition(".")[0] + "."):
            return name
    why = f"its entry point is {spec.entry_point!r}" if spec is not None else "it is not registered"
    raise ValueError(f"env id {env_id!r} is not a LangGoal env ({why}); known: {', '.join(env_ids())}")


def env_ids() -> tuple[str, ...]:
    """All LangGoal env ids registered with Gymnasium."""
    return tuple(k for k in registry if k.startswith("LangGoal/"))
