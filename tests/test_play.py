"""``langgoal play`` driven headless by real pygame key events (SDL dummy video driver)."""

from __future__ import annotations

import os
import re

import pygame
import pytest

from langgoal_envs import play as play_module
from langgoal_envs.cli import main as cli_main
from langgoal_envs.kgw import rules

from test_kgw_rules import cell_of, layout_with_paths, path  # noqa: E402  (tests dir is on sys.path)

KEY_OF_ACTION = {rules.UP: pygame.K_UP, rules.DOWN: pygame.K_s, rules.LEFT: pygame.K_a, rules.RIGHT: pygame.K_RIGHT}


@pytest.fixture
def keyboard(monkeypatch):
    """Post key presses into pygame's real event queue before ``langgoal play`` reads it."""
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    pygame.display.init()
    pygame.display.set_mode((8, 8))

    def press(*keys: int) -> None:
        for key in keys:
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode="", scancode=0))

    yield press
    pygame.display.quit()


def test_play_an_episode_to_the_goal_and_read_the_advice(keyboard, capsys):
    import gymnasium as gym

    env = gym.make("LangGoal/KGW-Compose-v0")
    mission = "Reach green goal"
    obs, _ = layout_with_paths(env, [(rules.GOAL, rules.COLOURS.index("green"))], mission)
    seed = next(s for s in range(1000) if (env.reset(seed=s, options={"mission": mission})[0]["image"] == obs["image"]).all())
    actions = path(obs, cell_of(obs, rules.GOAL, 2))
    keyboard(*(KEY_OF_ACTION[a] for a in actions), pygame.K_SPACE)  # walk there, then flag
    keyboard(pygame.K_UP, pygame.K_SPACE)  # next episode starts; flag does nothing (nothing reached)
    keyboard(pygame.K_r, pygame.K_q)
    assert play_module.main(["LangGoal/KGW-Compose-v0", "--mission", mission, "--seed", str(seed)]) == 0
    out = capsys.readouterr().out
    assert f"episode 1: {mission!r}" in out
    assert out.count(f"episode 2: {mission!r}") == 2  # "r" restarts the unfinished episode 2
    assert "SUCCESS (terminated after" in out
    assert re.search(r"ACTRCE advice: '[^']*green goal[^']*' \(1\), '[^']+' \(0\)\n", out)  # knowledgeable + discouraging
    everything = re.search(r"knowledgeable \(all\): (.*)\n", out).group(1)
    for said in ("Reach green goal", "Reach green goal and Avoid any lava", "Reach green goal or Reach red goal"):
        assert f"'{said}' (1)" in everything
    assert "1 episodes, 1 successes" in out


def test_single_goal_lava_and_the_cli_dispatch(keyboard, capsys):
    import gymnasium as gym

    env = gym.make("LangGoal/KGW-Single-v0")
    obs, _ = layout_with_paths(env, [(rules.LAVA, 0)], "Reach blue goal")
    seed = next(s for s in range(1000) if (env.reset(seed=s, options={"mission": "Reach blue goal"})[0]["image"] == obs["image"]).all())
    keyboard(*(KEY_OF_ACTION[a] for a in path(obs, cell_of(obs, rules.LAVA, 0))), pygame.K_ESCAPE)
    assert cli_main(["play", "LangGoal/KGW-Single-v0", "--mission", "Reach blue goal", "--seed", str(seed)]) == 0
    out = capsys.readouterr().out
    assert "failed (terminated after" in out
    assert "'Reach red lava' (1)" in out and "'Avoid any goal' (1)" in out
    assert "1 episodes, 0 successes" in out


def test_window_close_quits(keyboard, capsys):
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    assert play_module.main(["LangGoal/KGW-Single-v0"]) == 0
    assert "0 episodes" in capsys.readouterr().out


def test_bad_arguments(capsys):
    with pytest.raises(SystemExit):
        play_module.main(["LangGoal/Nope-v0"])
    assert "unknown env" in capsys.readouterr().err
    assert play_module.main(["LangGoal/KGW-Single-v0", "--mission", "Fly to the moon"]) == 2
    assert "Fly to the moon" in capsys.readouterr().err
    with pytest.raises(ValueError, match="jump"):
        play_module.key_map(("up", "jump"))


def test_key_map_by_action_name():
    assert play_module.key_map(("up", "down", "left", "right", "flag"))[pygame.K_SPACE] == 4
    doom = play_module.key_map(("turn_left", "turn_right", "forward"))
    assert doom[pygame.K_LEFT] == doom[pygame.K_a] == 0 and doom[pygame.K_UP] == doom[pygame.K_w] == 2
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"


def test_no_display_fails_at_once_with_a_clear_message(tmp_path):
    """Without a display SDL picks its invisible 'offscreen' driver; play must refuse, not wait for keys forever."""
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY")}
    # the timeout only bounds a regression (the old code waited for key presses forever)
    done = subprocess.run(
        [sys.executable, "-m", "langgoal_envs.cli", "play", "LangGoal/KGW-Single-v0"],
        env=env, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    assert "no display" in done.stderr and "xvfb-run" in done.stderr
    # the way round it it names is the README's (SDL_VIDEODRIVER=dummy), not the driver SDL fell back to
    assert "SDL_VIDEODRIVER=dummy" in done.stderr and "SDL_VIDEODRIVER=offscreen" not in done.stderr
    assert "episode 1" not in done.stdout  # nothing started


def test_small_frames_are_shown_enlarged_and_the_legend_is_drawn(keyboard):
    import gymnasium as gym
    import numpy as np

    from langgoal_envs.window import Window, upscale

    doom_frame = np.zeros((168, 300, 3), np.uint8)
    assert upscale(doom_frame).shape == (336, 600, 3)
    kgw_frame = np.arange(288 * 288 * 3, dtype=np.uint32).astype(np.uint8).reshape(288, 288, 3)
    big = upscale(kgw_frame)
    assert big.shape == (576, 576, 3) and (big[::2, ::2] == kgw_frame).all()
    assert upscale(np.zeros((600, 700, 3), np.uint8)).shape == (600, 700, 3)  # large frames unchanged

    window = Window("t", 1000)
    env = gym.make("LangGoal/KGW-Single-v0", render_mode="rgb_array")
    session = play_module.Session(env, window, None, 0, play_module.LEGEND["kgw"])
    session.reset()
    assert window._screen.get_size()[0] == 576
    lines = session.lines()
    assert len(lines) == play_module.N_LINES
    assert lines[-2] == "diamond = goal, striped square = lava, black disc = you"
    assert lines[-1].startswith("arrows/WASD move")
    window.close()
    env.close()
