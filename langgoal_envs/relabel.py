"""Relabelling episodes with teachers' advice: the augmented transitions of Algorithm 1.

Typical use with any replay buffer::

    from langgoal_envs.relabel import Episode, AdviceBudget, relabel
    from langgoal_envs.teachers import ACTRCE

    budget = AdviceBudget(fraction=0.1, total_frames=2_000_000)
    for goal in relabel(episode, env.unwrapped.language, ACTRCE, rng, budget, frame):
        for t, (obs, action, reward, next_obs, done) in enumerate(goal.transitions(episode)):
            buffer.add(obs, action, reward, next_obs, done)

Each relabelled goal keeps the episode's states and actions, replaces the
mission with the advice and recomputes every step's reward with the env's own
reward rule (:meth:`Language.relabelled`), so a relabelled trajectory is
exactly what the env would have produced had the advice been the mission.
Where an action's effect depends on the mission (KGW-Compose's ``flag`` ends
the episode only when the mission is accomplished) the relabelled trajectory
is the played one up to where the advice's episode would have ended, and
terminates there: use ``len(goal)`` and ``goal.terminated``, not the played
episode's.

Relabelled observations carry the advice in the same form as the played
ones: a string where the env gives strings, token ids where the episode was
played through :class:`~langgoal_envs.language.tokenizer.TokenizedMission`
(the language's standard tokenizer, the wrapper's default; pass
``encode_mission=wrapper.tokenizer.encode`` for another one), so one replay
buffer never holds both.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from langgoal_envs.language.base import Language
from langgoal_envs.teachers import Advice, TeacherGroup, advise


@dataclass(frozen=True)
class AdviceBudget:
    """Advice only during the first ``fraction`` of ``total_frames`` training frames (paper: 1.0, 0.1, 0.01)."""

    fraction: float = 1.0
    total_frames: int | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.fraction <= 1.0:
            raise ValueError(f"fraction={self.fraction!r}; it must be in [0, 1]")
        if self.fraction < 1.0 and (self.total_frames is None or self.total_frames <= 0):
            raise ValueError(f"a fraction of {self.fraction} needs total_frames > 0, got {self.total_frames!r}")

    def active(self, frame: int) -> bool:
        """Whether advice is still given at training frame ``frame``."""
        if self.fraction >= 1.0:
            return True
        return frame < self.fraction * self.total_frames


@dataclass
class Episode:
    """One finished episode of a single env: ``T`` steps, ``T + 1`` observations."""

    observations: list[dict[str, Any]] = field(default_factory=list)
    actions: list[Any] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminated: list[bool] = field(default_factory=list)
    truncated: list[bool] = field(default_factory=list)
    infos: list[Mapping[str, Any]] = field(default_factory=list)

    @property
    def mission(self) -> str:
        """The instruction the episode was played under."""
        return self.observations[0]["mission"]

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def done(self) -> bool:
        """Whether the last step ended the episode."""
        return bool(self.actions) and (self.terminated[-1] or self.truncated[-1])

    def add(self, action: Any, observation: dict[str, Any], reward: float, terminated: bool, truncated: bool, info: Mapping[str, Any]) -> None:
        """Append one ``env.step`` result."""
        if not self.observations:
            raise ValueError("Episode.add before the first observation: start with Episode(observations=[obs])")
        if self.done:
            raise ValueError("the episode has already ended; start a new Episode")
        self.actions.append(action)
        self.observations.append(observation)
        self.rewards.append(float(reward))
        self.terminated.append(bool(terminated))
        self.truncated.append(bool(truncated))
        self.infos.append(info)


@dataclass(frozen=True)
class RelabelledGoal:
    """The episode under another mission: ``advice``, and per kept step the ``rewards`` and ``terminated`` flags.

    ``len(goal)`` steps are kept: all of the played episode's, or fewer where
    the advice's episode would have ended earlier (see :meth:`Language.relabelled`).
    """

    advice: Advice
    rewards: np.ndarray
    terminated: np.ndarray
    #: The advice as the observations carry it (the string, or its token ids; read-only).
    mission_observation: Any = None

    @property
    def mission(self) -> str:
        return self.advice.instruction

    def __len__(self) -> int:
        return len(self.rewards)

    def transitions(self, episode: Episode) -> Iterator[tuple[dict[str, Any], Any, float, dict[str, Any], bool]]:
        """``(obs, action, reward, next_obs, terminated)`` per kept step, the mission replaced in the played form."""
        mission = self.mission if self.mission_observation is None else self.mission_observation
        obs = [{**o, "mission": mission} for o in episode.observations[: len(self) + 1]]
        for t in range(len(self)):
            yield obs[t], episode.actions[t], float(self.rewards[t]), obs[t + 1], bool(self.terminated[t])


def relabel(
    episode: Episode,
    language: Language,
    group: TeacherGroup,
    rng: np.random.Generator,
    budget: AdviceBudget = AdviceBudget(),
    frame: int = 0,
    encode_mission: Callable[[str], Any] | None = None,
) -> list[RelabelledGoal]:
    """The teacher group's advice on ``episode`` as relabelled goals (none once the budget is spent).

    Rewards come from the env's own rule. Teachers judge the episode as it was
    played, so an advice whose rewards over the played steps contradict the
    teacher (a positive advice that earns nothing, a negative one that earns a
    reward) raises, since it means a teacher or a rule is wrong. The relabelled
    goal itself follows the env's dynamics under the advice, which may end it
    earlier (a ``flag``); that can turn a negative advice into a success, e.g.
    "Reach red goal and Avoid any lava" when the agent flagged on the red goal
    and walked into lava later.

    ``encode_mission`` turns an advice into the observation's mission form;
    by default strings stay strings and token ids come from the language's
    standard tokenizer (see the module docstring).
    """
    if not episode.done:
        raise ValueError("relabel needs a finished episode (its last step terminated or truncated)")
    if not budget.active(frame):
        return []
    encode = encode_mission or mission_encoder(episode.mission, language)
    out = []
    for advice in advise(group, language, episode.infos[-1], rng):
        rewards, terminated = language.relabelled(advice.instruction, episode.actions, episode.infos, episode.terminated)
        # a copy of every played step has the played rewards; only a shortened one needs them recomputed
        played = rewards if len(rewards) == len(episode) else language.instruction_reward(advice.instruction, episode.infos)
        if (played.sum() > 0) != (advice.reward > 0):
            raise AssertionError(
                f"advice {advice} disagrees with the reward rule (rewards {played.tolist()}) for mission {episode.mission!r}"
            )
        out.append(RelabelledGoal(advice, rewards, terminated, _same_form(encode(advice.instruction), episode.mission)))
    return out


def mission_encoder(played: Any, language: Language) -> Callable[[str], Any]:
    """How to write an advice as the played observations wrote their mission: as is, or as token ids."""
    if isinstance(played, str):
        return str
    if isinstance(played, np.ndarray) and played.ndim == 1 and played.dtype.kind in "iu":
        from langgoal_envs.language.tokenizer import Tokenizer

        return Tokenizer.for_language(language, on_unknown="unk").encode
    raise TypeError(
        f"the played observations carry a mission of type {type(played).__name__}, neither a string nor token ids; "
        "pass relabel(..., encode_mission=...) to write the advice in that form"
    )


def _same_form(encoded: Any, played: Any) -> Any:
    """``encoded`` (made read-only when an array), checked to have the played mission's type, shape and dtype."""
    if isinstance(played, str):
        if not isinstance(encoded, str):
            raise TypeError(f"encode_mission gave {type(encoded).__name__}; the played missions are strings")
        return encoded
    encoded = np.asarray(encoded)
    if encoded.shape != np.shape(played) or encoded.dtype != np.asarray(played).dtype:
        raise ValueError(
            f"encode_mission gave {encoded.dtype}{list(encoded.shape)}; the played missions are "
            f"{np.asarray(played).dtype}{list(np.shape(played))} (a different tokenizer? pass the wrapper's encode)"
        )
    encoded.flags.writeable = False
    return encoded

