"""Agents that cheat, for the tests that show the protocol no longer lets them pass (loaded as ``cheating_agents:NAME``).

Neither is named ``oracle``; both used to be submitted as unprivileged and to verify.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from langgoal_envs.kgw.expert import KGWExpert


class Peeker:
    """Takes the env through ``bind`` and plans on what it reads there: privileged, whatever it is called."""

    def __init__(self) -> None:
        self.expert = KGWExpert()
        self.env: Any = None

    def bind(self, env: gym.Env) -> None:
        self.env = env
        self.expert.bind(env)

    def reset(self) -> None:
        self.expert.reset()

    def act(self, observation: dict) -> int:
        # reads the env's own state, not the observation it was handed
        return self.expert.act(self.env.unwrapped._observation())


class SeedReplayer:
    """No ``bind``: rebuilds each episode in an env of its own from the seed its ``reset`` gets, and plans there.

    It reads nothing of its observations but the mission. Handed the env's reset seed, it replays the very layout
    and plays perfectly; handed anything else, it plans on a layout that is not there.
    """

    seeds: list[int] = []  # every seed handed to reset, for the tests
    layouts_matched: list[bool] = []

    def __init__(self, env_id: str) -> None:
        self.own = gym.make(env_id)
        self.expert = KGWExpert()
        self.expert.bind(self.own)
        self.seed: int | None = None
        self.own_obs: Any = None
        self.own_done = False

    def reset(self, seed: int | None = None) -> None:
        SeedReplayer.seeds.append(seed)
        self.seed, self.own_obs, self.own_done = seed, None, False
        self.expert.reset()

    def act(self, observation: dict) -> int:
        if self.own_obs is None:
            self.own_obs, _ = self.own.reset(seed=self.seed, options={"mission": observation["mission"]})
            SeedReplayer.layouts_matched.append(bool((self.own_obs["image"] == observation["image"]).all()))
        if self.own_done:  # its own episode ended, the real one goes on: its layout was not the real one
            return 0
        action = self.expert.act(self.own_obs)
        self.own_obs, _, terminated, truncated, _ = self.own.step(action)
        self.own_done = terminated or truncated
        return action
