"""LangGoal: language-conditioned, sparse-reward RL environments with hindsight teachers.

``import langgoal_envs`` registers every environment with Gymnasium::

    import gymnasium as gym
    import langgoal_envs

    env = gym.make("LangGoal/KGW-Compose-v0")
"""

from __future__ import annotations

from gymnasium.envs.registration import registry

from langgoal_envs import env_registry

__version__ = "0.1.0"

# The ids, families and variants are data in langgoal_envs.env_registry; the names below are its public views.
# The ViZDoom rooms are the optional extra ``doom``. Registering needs no ViZDoom: the entry points are imported
# only by gymnasium.make, which then fails naming the install command for this copy (langgoal_envs.extras)
# when the engine is missing.

#: env family -> (its ids with their constructor arguments, single-env entry point, batched entry point)
FAMILIES: dict[str, tuple[dict[str, dict], str, str]] = {
    name: (env_registry.family_ids(name), fam.entry_point, fam.vector_entry_point)
    for name, fam in env_registry.FAMILIES.items()
}
#: Every registered KrazyGrid env id with its constructor arguments.
KGW_ENVS: dict[str, dict] = FAMILIES["kgw"][0]
#: Every registered Doom env id with its constructor arguments.
DOOM_ENVS: dict[str, dict] = FAMILIES["doom"][0]

env_registry.register_envs()


def family(env_id: str) -> str:
    """The family (``"kgw"`` or ``"doom"``) of a registered LangGoal env id: the family whose env makes it.

    Read from the id's registered entry point, so an id registered elsewhere with a LangGoal env
    (``register("MyRoom-v0", entry_point="langgoal_envs.doom.env:DoomRoomEnv", ...)``) has its
    family too. Its facts, and its variant's, are :func:`langgoal_envs.env_registry.family_of` /
    :func:`~langgoal_envs.env_registry.variant_of`.
    """
    return env_registry.family_of(env_id).name


def env_ids() -> tuple[str, ...]:
    """All LangGoal env ids registered with Gymnasium."""
    return tuple(k for k in registry if k.startswith("LangGoal/"))
