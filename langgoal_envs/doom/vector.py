"""A batched Doom env: ``num_envs`` rooms stepped in lock-step threads of one process.

Reach it with ``gymnasium.make_vec(env_id, num_envs=N,
vectorization_mode="vector_entry_point")``. Each sub-env is a
:class:`~langgoal_envs.doom.env.DoomRoomEnv` with its own engine process;
ViZDoom releases the GIL while an engine renders, so N engines run on N
cores from one Python process, without the pickling and pipes of
``AsyncVectorEnv``. The threads hand work over by spinning briefly before
they block (:mod:`langgoal_envs.doom.lockstep`): a thread wake-up on an idle
virtual core costs about as much as a Doom step. Sub-env ``i`` of a reset
with ``seed=s`` follows exactly the trajectory of a ``DoomRoomEnv`` reset
with seed ``s + i`` (as ``SyncVectorEnv`` seeds its sub-envs).

Autoreset follows Gymnasium 1.x ``NEXT_STEP``: the step after an episode ends
resets that sub-env, ignores its action and returns the first observation of
the new episode with reward 0 and both flags false.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from langgoal_envs.doom.env import ACTION_NAMES, DoomRoomEnv
from langgoal_envs.doom.lockstep import LockstepPool
from langgoal_envs.language.actions import check_actions
from langgoal_envs.language.env_api import LanguageGoalMixin, check_flag, check_int, sub_env_seeds


class DoomVectorEnv(LanguageGoalMixin, gym.vector.VectorEnv):
    """``num_envs`` Doom rooms stepped together; other arguments as :class:`DoomRoomEnv`.

    Observations: ``image (N, H, W, 3) uint8`` and ``mission``, a tuple of N
    strings. ``info`` holds arrays ``success`` and ``step`` and object arrays
    ``objects``/``reached``/``seen``/``mission`` (one tuple or string per sub-env), each
    with its ``_key`` mask, so teachers can read any sub-env's info.
    ``threads`` sets the worker threads (default: one per sub-env but the
    first, which runs in the calling thread; sub-envs are split among the
    caller and the workers in contiguous groups). ``spin`` chooses whether
    idle threads poll before they block (default: when the threads, the
    caller included, fit the machine's cores; polling threads on a
    crowded machine only steal the engines' time).

    A pickled or deep-copied batched env is made of its sub-envs' copies (each
    re-creates its engine and replays its episode) and new threads, and goes on
    like the original.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 7, "autoreset_mode": AutoresetMode.NEXT_STEP}
    action_names: tuple[str, ...] = ACTION_NAMES

    def __init__(self, num_envs: int, render_mode: str | None = None, threads: int | None = None,
                 spin: bool | None = None, **kwargs: Any) -> None:
        num_envs = check_int("num_envs", num_envs, 1)
        threads = num_envs - 1 if threads is None else check_int("threads", threads, 0, num_envs - 1, " (num_envs - 1)")
        spin = check_flag("spin", spin, " (None: automatic)")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}; the batched env supports 'rgb_array' or None")
        self._args = {"num_envs": int(num_envs), "render_mode": render_mode, "threads": int(threads), "spin": spin}
        self.envs: list[DoomRoomEnv] = []
        self._pool: LockstepPool | None = None
        try:
            for _ in range(int(num_envs)):
                self.envs.append(DoomRoomEnv(render_mode=render_mode, **kwargs))
        except BaseException:
            self.close()
            raise
        self._start()

    def _start(self) -> None:
        """Spaces, worker threads and buffers around the sub-envs of ``self.envs`` (made or unpickled)."""
        self.num_envs, self.render_mode = self._args["num_envs"], self._args["render_mode"]
        threads, spin = self._args["threads"], self._args["spin"]
        first = self.envs[0]
        self.language, self.missions = first.language, first.missions
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.spaces.MultiDiscrete(np.full(self.num_envs, self.single_action_space.n))
        if spin is None:
            spin = threads + 1 <= len(os.sched_getaffinity(0))
        self._pool = LockstepPool(threads, spin_s=0.002 if spin else 0.0, name="langgoal-doom")
        self._images = np.zeros((self.num_envs, *first.frame_shape, 3), dtype=np.uint8)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def _map(self, fn, *args):
        """``fn`` over the sub-envs, in lock-step threads (the first group in this thread)."""
        if self._pool is None:
            raise RuntimeError("the batched Doom env is closed; create a new one")
        return self._pool.map(fn, list(zip(*args)))

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        seeds = sub_env_seeds(seed, self.num_envs)
        per_env: list[dict[str, Any] | None] = [options] * self.num_envs
        if options and "mission" in options and not isinstance(options["mission"], str):
            missions = list(options["mission"])
            if len(missions) != self.num_envs:
                raise ValueError(f"options['mission'] has {len(missions)} missions for {self.num_envs} envs")
            per_env = [{**options, "mission": m} for m in missions]
        results = self._map(lambda e, s, o: e.reset(seed=s, options=o), self.envs, seeds, per_env)
        self._autoreset[:] = False
        obs = [r[0] for r in results]
        return self._batch(obs), self._batch_info([r[1] for r in results])

    # ------------------------------------------------------------------- step
    def step(self, actions):
        actions = check_actions(actions, self.num_envs, ACTION_NAMES)

        def one(i: int):
            env = self.envs[i]
            if self._autoreset[i]:
                obs, info = env.reset()
                return obs, 0.0, False, False, info
            return env.step(int(actions[i]))

        results = self._map(one, range(self.num_envs))
        rewards = np.array([r[1] for r in results], dtype=np.float32)
        terminated = np.array([r[2] for r in results], dtype=bool)
        truncated = np.array([r[3] for r in results], dtype=bool)
        self._autoreset = terminated | truncated
        return self._batch([r[0] for r in results]), rewards, terminated, truncated, self._batch_info([r[4] for r in results])

    def _batch(self, obs: list[dict[str, Any]]) -> dict[str, Any]:
        for i, o in enumerate(obs):
            self._images[i] = o["image"]
        return {"image": self._images.copy(), "mission": tuple(o["mission"] for o in obs)}

    def _batch_info(self, infos: list[dict[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {
            "success": np.array([i["success"] for i in infos], dtype=bool),
            "step": np.array([i["step"] for i in infos], dtype=np.int64),
        }
        for key in ("objects", "reached", "seen", "mission"):
            arr = np.empty(self.num_envs, dtype=object)
            arr[:] = [i[key] for i in infos]
            out[key] = arr
        ones = np.ones(self.num_envs, dtype=bool)
        out.update({f"_{k}": ones for k in list(out)})
        return out

    # ------------------------------------------------------------- utilities

    def render(self):
        if self.render_mode != "rgb_array":
            gym.logger.warn("render() needs render_mode='rgb_array'")
            return None
        return tuple(e.render() for e in self.envs)

    # --------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        # the worker threads and their locks cannot be pickled; the sub-envs can (DoomRoomEnv)
        return {"args": self._args, "envs": self.envs, "autoreset": self._autoreset.copy(), "spec": self.spec}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._args, self.envs, self._pool = state["args"], state["envs"], None
        self._start()
        self._autoreset[:] = state["autoreset"]
        self.spec = state["spec"]

    def close_extras(self, **kwargs: Any) -> None:
        """Stop every engine process and the worker threads; idempotent."""
        for env in self.envs:
            env.close()
        if self._pool is not None:
            self._pool.close()
            self._pool = None
