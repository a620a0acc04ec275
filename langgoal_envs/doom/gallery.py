"""A picture of what the agents see: ``python -m langgoal_envs.doom.gallery OUT.png [--seed S]``.

One row per registered Doom env: the first frame of an episode, then the
frames at which the scripted expert reaches objects (for the composition env
the HUD's thumbnails appear there), with the mission written above.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np


def episode_frames(env_id: str, seed: int) -> tuple[str, list[np.ndarray]]:
    """The mission and the frames worth showing of one expert episode."""
    import langgoal_envs  # noqa: F401  (registers the ids)
    from langgoal_envs.doom.expert import DoomExpert

    env = gym.make(env_id)
    try:
        expert = DoomExpert().bind(env)
        obs, info = env.reset(seed=seed)
        expert.reset()
        frames, reached = [obs["image"]], 0
        while True:
            obs, _, terminated, truncated, info = env.step(expert.act(obs))
            if len(info["reached"]) > reached:
                reached = len(info["reached"])
                frames.append(obs["image"])
            if terminated or truncated:
                break
        if len(frames) == 1:
            frames.append(obs["image"])
        return f"{env_id.split('/')[-1]}: {obs['mission']} ({'success' if info['success'] else 'failure'})", frames
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    """Write the gallery PNG; returns 0."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from langgoal_envs import DOOM_ENVS

    parser = argparse.ArgumentParser(prog="langgoal-doom-gallery", description=__doc__.split("\n\n")[0])
    parser.add_argument("out", help="PNG file to write")
    parser.add_argument("--seed", type=int, default=0, help="reset seed of every episode (default 0)")
    args = parser.parse_args(argv)
    rows = [episode_frames(env_id, args.seed) for env_id in DOOM_ENVS]
    cols = max(len(f) for _, f in rows)
    h, w = rows[0][1][0].shape[:2]
    fig, axes = plt.subplots(len(rows), 1, figsize=(2.6 * cols, 1.75 * len(rows)), squeeze=False)
    for ax, (title, frames) in zip(axes[:, 0], rows):
        strip = np.full((h, cols * (w + 6) - 6, 3), 255, dtype=np.uint8)
        for c, frame in enumerate(frames):
            strip[:, c * (w + 6) : c * (w + 6) + w] = frame
        ax.imshow(strip)
        ax.set_title(title, fontsize=8, loc="left")
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
