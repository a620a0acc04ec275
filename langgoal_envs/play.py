"""``langgoal play ENV_ID``: play an env with the keyboard and read the teachers' advice.

A pygame window shows the env, its mission and what has been reached. At
the end of each episode the window and stdout show the teachers' advice on
it: the ACTRCE group (one knowledgeable and one discouraging advice, as
relabelling would use) and everything a knowledgeable teacher could say
(``k=None``).

Keys are mapped by action name (``env.unwrapped.action_names``), so every
family works: arrows or WASD move (KrazyGrid: up/down/left/right; ViZDoom:
forward, turn left/right), space is ``flag``; ``r`` starts a new episode,
``q`` or Esc quits. After an episode ends, any action key starts the next.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import langgoal_envs
from langgoal_envs import env_registry
from langgoal_envs.teachers import ACTRCE, Advice, Knowledgeable, advise
from langgoal_envs.window import NoDisplayError, Window, open_display

#: Action name -> pygame key names that trigger it (the first is shown in the help line).
ACTION_KEYS: dict[str, tuple[str, ...]] = {
    "up": ("UP", "w"),
    "down": ("DOWN", "s"),
    "left": ("LEFT", "a"),
    "right": ("RIGHT", "d"),
    "flag": ("SPACE",),
    "forward": ("UP", "w"),
    "backward": ("DOWN", "s"),
    "turn_left": ("LEFT", "a"),
    "turn_right": ("RIGHT", "d"),
}
N_LINES = 15  # text lines under the frame, fixed so the window never changes size
#: What the picture shows, per env family (the last line but one under the frame; :attr:`Family.legend
#: <langgoal_envs.env_registry.Family>`).
LEGEND = {name: fam.legend for name, fam in env_registry.FAMILIES.items()}
WRAP = 42  # characters per line that fit the narrowest window (360 px)


def key_map(action_names: Sequence[str]) -> dict[int, int]:
    """pygame key code -> action index for an env's action names (a clear error for an unknown name)."""
    import pygame

    unknown = [n for n in action_names if n not in ACTION_KEYS]
    if unknown:
        raise ValueError(f"no key for actions {unknown}; langgoal play knows {sorted(ACTION_KEYS)}")
    return {getattr(pygame, f"K_{key}"): i for i, name in enumerate(action_names) for key in ACTION_KEYS[name]}


def describe(advice: Sequence[Advice]) -> str:
    """Advice as one line: ``'Reach red goal' (1), 'Reach blue goal' (0)``."""
    return ", ".join(f"{a.instruction!r} ({a.reward:g})" for a in advice) or "(none)"


class Session:
    """One person's play: the env, the window, the episode in progress and the tally."""

    def __init__(self, env: gym.Env, window: Window, mission: str | None, seed: int | None, legend: str = "") -> None:
        self.env, self.window = env, window
        self.legend = legend
        self.options = {"mission": mission} if mission else None
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.language = env.unwrapped.language
        self.episodes = self.successes = 0
        self.done = False
        flag = ", space flag" if "flag" in env.unwrapped.action_names else ""
        self.help = f"arrows/WASD move{flag}, r reset, q quit"
        self.status: list[str] = []

    def reset(self) -> None:
        """Start an episode (the first one with ``--seed``)."""
        obs, info = self.env.reset(seed=self.seed, options=self.options)
        self.seed = None  # later episodes continue the seeded stream
        self.mission, self.t, self.done = obs["mission"], 0, False
        print(f"episode {self.episodes + 1}: {self.mission!r}", flush=True)
        self.status = [self._progress(info, 0.0)]
        self.draw()

    def step(self, action: int) -> None:
        """Take one action; at the episode's end, show and print the advice."""
        _, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        self.status = [self._progress(info, reward)]
        if terminated or truncated:
            self.done = True
            self.episodes += 1
            self.successes += bool(info["success"])
            self.status += self.advice(info, "terminated" if terminated else "truncated")
        self.draw()

    def advice(self, info: Mapping[str, Any], how: str) -> list[str]:
        """The end-of-episode report (also printed)."""
        verdict = "SUCCESS" if info["success"] else "failed"
        actrce = advise(ACTRCE, self.language, info, self.rng)
        everything = Knowledgeable(k=None).advise(self.language, info, self.rng)
        lines = [
            f"{verdict} ({how} after {self.t} steps). Any action key: next episode.",
            "ACTRCE advice: " + describe(actrce),
            "knowledgeable (all): " + describe(everything),
        ]
        for line in lines:
            print("  " + line, flush=True)
        return lines

    def _progress(self, info: Mapping[str, Any], reward: float) -> str:
        reached = info.get("achieved", info.get("reached", ()))
        reached = ", ".join(map(str, reached)) if isinstance(reached, (list, tuple)) else str(reached)
        limit = getattr(self.env.unwrapped, "max_steps", "?")
        return f"step {self.t}/{limit}  reward {reward:g}  reached: {reached or '-'}"

    def draw(self) -> None:
        """Show the current frame with :meth:`lines` under it."""
        self.window.show(self.env.render(), self.lines())

    def lines(self) -> list[str]:
        """The text under the frame: mission and status (wrapped, cut to fit), the legend, the keys."""
        lines: list[str] = []
        for text in [f"mission: {self.mission}", *self.status]:
            lines += textwrap.wrap(text, WRAP) or [""]
        if len(lines) > N_LINES - 2:
            lines = lines[: N_LINES - 3] + ["... (the full advice is on stdout)"]
        return lines + [""] * (N_LINES - 2 - len(lines)) + [self.legend, self.help]


def play(env_id: str, mission: str | None = None, seed: int | None = None, fps: int = 30) -> tuple[int, int]:
    """Run the game loop until the person quits; returns (episodes finished, successes).

    Raises :class:`~langgoal_envs.window.NoDisplayError` before anything starts when there is no display.
    """
    import pygame

    open_display()  # fail at once on a headless machine, before an engine starts
    env = gym.make(env_id, render_mode="rgb_array")
    if mission is not None:
        env.unwrapped.language.canonical(mission)  # a clear error before any window opens
    keys = key_map(env.unwrapped.action_names)
    window = Window(f"langgoal play {env_id}", fps)
    session = Session(env, window, mission, seed, env_registry.family_of(env_id).legend)
    try:
        session.reset()
        while True:
            event = pygame.event.wait()
            if event.type == pygame.QUIT:
                break
            if event.type != pygame.KEYDOWN:
                continue
            if event.key in (pygame.K_q, pygame.K_ESCAPE):
                break
            if event.key == pygame.K_r:
                session.reset()
            elif event.key in keys and session.done:
                session.reset()
            elif event.key in keys:
                session.step(keys[event.key])
    finally:
        window.close()
        env.close()
    print(f"{session.episodes} episodes, {session.successes} successes", flush=True)
    return session.episodes, session.successes


def main(argv: Sequence[str] | None = None) -> int:
    """``langgoal play ENV_ID [--mission M] [--seed S] [--fps N]``."""
    parser = argparse.ArgumentParser(prog="langgoal play", description=__doc__.split("\n\n")[0])
    parser.add_argument("env_id", help="a LangGoal env id, e.g. LangGoal/KGW-Compose-v0")
    parser.add_argument("--mission", help="play this instruction every episode (default: the env's own draw)")
    parser.add_argument("--seed", type=int, help="seed of the first episode (later ones follow from it)")
    parser.add_argument("--fps", type=int, default=30, help="frame-rate cap of the window (default 30)")
    args = parser.parse_args(list(argv) if argv is not None else None)
    if args.env_id not in langgoal_envs.env_ids():
        parser.error(f"unknown env {args.env_id!r}; choose one of: {', '.join(langgoal_envs.env_ids())}")
    try:
        play(args.env_id, args.mission, args.seed, args.fps)
    except (ValueError, NoDisplayError) as err:  # unknown mission, unmapped action, no display
        print(f"langgoal play: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
