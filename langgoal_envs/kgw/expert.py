"""A KrazyGrid oracle: plans the shortest action sequence that satisfies the mission.

It reads only the observation (the global ``image``, the compose
``history``, the ``mission``) and knows the rules (:mod:`langgoal_envs.kgw.rules`)
and the grammar (:mod:`langgoal_envs.kgw.language`), so it scores every
instruction of the goal space, synonyms included, not just the desired ones.

Planning is a breadth-first search over (cell, achievement mask) with the
env's own tables: a step that ends the episode without satisfying the
mission is a dead end, the first step at which the mission holds is the
target. In compose, when the mission holds but the episode goes on (e.g.
"Reach red goal"), it then flags to end the episode. Missions satisfied only
by the episode's end ("Avoid any lava" with every goal walled off by lava)
fall back to reaching a state where it would hold and idling until the step
limit. The plan is made once per episode and redone only if an observation
differs from what the plan predicts. With no plan at all (the mission is
impossible on this layout), it idles.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from langgoal_envs.env_registry import KGW, Variant
from langgoal_envs.kgw import rules
from langgoal_envs.kgw.language import kgw_language

_NEXT = rules.NEXT.tolist()
_EVENT = rules.EVENT.tolist()


class KGWExpert:
    """Shortest-plan KrazyGrid agent: ``act(observation) -> action``.

    Arguments: ``max_steps`` (the env's step limit; ``None`` takes it from
    :meth:`bind` or the paper's T for the variant seen in the observation).
    The variant's facts (actions, termination, flag) are the env's after :meth:`bind`; unbound, the
    variant whose observations have (or lack) a ``history`` (:meth:`~langgoal_envs.env_registry.Family.variant_with`).
    """

    def __init__(self, max_steps: int | None = None) -> None:
        self.max_steps = max_steps
        self.variant: Variant | None = None
        self.reset()

    def bind(self, env: Any) -> None:
        """Read the step limit and the variant from the env (as made by ``gymnasium.make``)."""
        self.max_steps = int(env.unwrapped.max_steps)
        self.variant = KGW.variant(env.unwrapped.variant)

    def reset(self) -> None:
        """Forget the plan; called at each episode start."""
        self._plan: list[int] = []
        self._expect: list[tuple[int, int]] = []
        self._t = 0

    def act(self, observation: Mapping[str, Any]) -> int:
        variant = self.variant or KGW.variant_with(has_history="history" in observation)
        image = np.asarray(observation["image"])
        pos = int(np.argmax(image[..., rules.AGENT_CHANNEL].reshape(-1)))
        mask = 0
        if variant.has_history:
            mask = int(np.dot(np.asarray(observation["history"], dtype=np.int64), 1 << np.arange(6)))
        if not self._plan or self._expect[0] != (pos, mask):
            self._replan(variant, image, observation["mission"], pos, mask)
        action = self._plan.pop(0)
        self._expect.pop(0)
        self._t += 1
        return action

    # ---------------------------------------------------------------- planning
    def _replan(self, variant: Variant, image: np.ndarray, mission: str, pos: int, mask: int) -> None:
        language = kgw_language(variant.name)
        truth = language.table[language.index(mission)].tolist()
        flat = image.reshape(rules.N_CELLS, len(rules.CHANNELS))
        function = np.argmax(flat[:, :3], axis=1)
        colour = np.argmax(flat[:, 3:6], axis=1)
        event = [_EVENT[f * 3 + c] if f != rules.NORMAL else 0 for f, c in zip(function.tolist(), colour.tolist())]
        limit = self.max_steps or variant.max_steps
        actions, states = _search(variant, event, truth, pos, mask, self._t, limit)
        # Each plan entry is paired with the (cell, mask) expected when it is taken.
        self._plan, self._expect = actions, states


def _search(variant: Variant, event: list[int], truth: list[bool], pos: int, mask: int, t: int, limit: int) -> tuple[list[int], list[tuple[int, int]]]:
    """Breadth-first plan from ``(pos, mask)`` at step ``t``; returns (actions, state before each action)."""
    n_actions = variant.n_actions
    terminates = rules.TERMINATES[variant.name].tolist()
    can_flag = variant.has_flag
    start = (pos, mask)
    parent: dict[tuple[int, int], tuple[tuple[int, int], int] | None] = {start: None}
    frontier = [start]
    waiting: tuple[int, int] | None = start if truth[mask | rules.ENDED_BIT] else None

    def path_to(state: tuple[int, int]) -> tuple[list[int], list[tuple[int, int]]]:
        acts: list[int] = []
        befores: list[tuple[int, int]] = []
        while parent[state] is not None:
            prev, a = parent[state]  # type: ignore[misc]
            acts.append(a)
            befores.append(prev)
            state = prev
        return acts[::-1], befores[::-1]

    for step in range(t + 1, limit + 1):
        nxt: list[tuple[int, int]] = []
        for p, m in frontier:
            for a in range(n_actions):
                q = _NEXT[p][a]
                m2 = m | event[q]
                term = terminates[m2] or (a == rules.FLAG and truth[m2 | rules.ENDED_BIT])
                ended = term or step >= limit
                if truth[m2 | (rules.ENDED_BIT if ended else 0)]:
                    acts, befores = path_to((p, m))
                    acts.append(a)
                    befores.append((p, m))
                    if not ended and can_flag:
                        acts.append(rules.FLAG)
                        befores.append((q, m2))
                    return acts, befores
                if ended or (q, m2) in parent:
                    continue
                parent[(q, m2)] = ((p, m), a)
                nxt.append((q, m2))
                if waiting is None and truth[m2 | rules.ENDED_BIT]:
                    waiting = (q, m2)
        frontier = nxt
    # No step satisfies the mission before the limit; end there in a state where it holds, or just idle.
    acts, befores = path_to(waiting) if waiting is not None else ([], [])
    cell, m = waiting if waiting is not None else start
    for _ in range(limit - t - len(acts)):
        a = next((a for a in range(4) if event[_NEXT[cell][a]] | m == m), 0)
        acts.append(a)
        befores.append((cell, m))
        cell = _NEXT[cell][a]
    return (acts, befores) if acts else ([0], [start])
