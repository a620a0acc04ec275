"""LangGoal envs in RLlib: every env registered with Ray Tune's registry, the mission tokenized.

Needs Ray (``pip install "langgoal-envs[ray]"``); nothing else in ``langgoal_envs``
imports Ray. Usage::

    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from langgoal_envs.rllib import register_envs

    ray.init()
    register_envs()  # after ray.init: the registry lives in the running cluster
    config = PPOConfig().environment("LangGoal/KGW-Single-v0", env_config={"instructions": "train"})

Each env is registered under its Gymnasium id. RLlib's default encoders take
no text, so every env comes wrapped in
:class:`~langgoal_envs.language.tokenizer.TokenizedMission`: ``obs["mission"]``
is ``MultiDiscrete`` token ids of the env's standard tokenizer (unknown words,
from synonym splits, map to ``<unk>``). The observation stays a ``Dict``, so a
model needs an ``RLModule`` that reads it (``examples/rllib_kgw_single.py``
has a gated-attention one for KGW-Single). ``env_config`` is passed to
``gymnasium.make`` as keyword arguments (``instructions``, ``frame_shape``, ...).

The registry is held by the running Ray cluster: call :func:`register_envs`
after ``ray.init`` (again after a new ``ray.init``; registering twice is
harmless). Called before ``ray.init``, the registrations wait and are sent
when Ray starts.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from functools import partial
from typing import Any

try:
    from ray.tune.registry import register_env
except ImportError as err:  # Ray is an optional extra
    from langgoal_envs.extras import missing_extra

    raise missing_extra("ray", "langgoal_envs.rllib (Ray RLlib)", err) from err

import gymnasium as gym

import langgoal_envs
from langgoal_envs.language.tokenizer import TokenizedMission

__all__ = ["make_env", "register_envs"]


def make_env(env_id: str, env_config: Mapping[str, Any] | None = None) -> gym.Env:
    """A LangGoal env with its mission tokenized: what the Tune registry's creator of ``env_id`` returns.

    Args:
        env_id: A registered LangGoal id (see :func:`langgoal_envs.env_ids`).
        env_config: Keyword arguments for ``gymnasium.make`` (RLlib passes its
            ``env_config``, an ``EnvContext``, here).

    Returns:
        ``TokenizedMission(gymnasium.make(env_id, **env_config))``.

    Raises:
        ValueError: for an unknown id, or an ``env_config`` with ``num_envs``
            (RLlib's ``gym_env_vectorize_mode="vector_entry_point"``, which the
            single-env wrapper cannot serve).
    """
    if env_id not in langgoal_envs.env_ids():
        raise ValueError(f"env id {env_id!r} is not a LangGoal env; registered: {', '.join(langgoal_envs.env_ids())}")
    kwargs = dict(env_config or {})
    if "num_envs" in kwargs:
        raise ValueError(
            f"env_config has num_envs={kwargs['num_envs']!r}: RLlib asked for a batched env "
            "(gym_env_vectorize_mode='vector_entry_point'), but TokenizedMission wraps single envs; "
            "use gym_env_vectorize_mode 'sync' (RLlib's default) or 'async'"
        )
    return TokenizedMission(gym.make(env_id, **kwargs))


def register_envs(env_ids: str | Iterable[str] | None = None) -> tuple[str, ...]:
    """Register LangGoal envs with Ray Tune's registry, each under its Gymnasium id.

    Args:
        env_ids: Which ids: one id, several, or ``None`` (default) for every
            registered LangGoal env, KGW and Doom.

    Returns:
        The ids registered, in order.

    Raises:
        ValueError: for an id that is not a registered LangGoal env.
    """
    known = langgoal_envs.env_ids()
    if env_ids is None:
        ids = known
    elif isinstance(env_ids, str):
        ids = (env_ids,)
    else:
        ids = tuple(dict.fromkeys(env_ids))
    for env_id in ids:
        if env_id not in known:
            raise ValueError(f"env id {env_id!r} is not a LangGoal env; registered: {', '.join(known)}")
    for env_id in ids:
        # A partial of a module-level function pickles by reference: a worker
        # unpickling it imports this module, which registers the Gymnasium ids.
        register_env(env_id, partial(make_env, env_id))
    return ids
