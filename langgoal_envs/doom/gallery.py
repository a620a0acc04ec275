"""A picture of what the agents see: ``python -m langgoal_envs.doom.gallery OUT.png [--seed S]``.

One row per registered Doom env, each with its own mission (row ``k`` plays
reset seed ``S + k``): the first frame of a scripted-expert episode, then for
each object it reaches the frame just before (the object in full view: at the
reaching step itself it fills or leaves the view), then the episode's last
frame (for the composition env the HUD's thumbnails show there). Each frame is
captioned with its step and what it shows; the mission and outcome head the row.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np


def episode_frames(env_id: str, seed: int) -> tuple[str, list[tuple[np.ndarray, str]]]:
    """The row's title and its captioned frames ``(image, caption)`` of one expert episode."""
    import langgoal_envs  # noqa: F401  (registers the ids)
    from langgoal_envs.doom.expert import DoomExpert

    env = gym.make(env_id)
    try:
        expert = DoomExpert().bind(env)
        obs, info = env.reset(seed=seed)
        expert.reset()
        frames, step = [(obs["image"], "step 0: start")], 0
        while True:
            before = obs["image"]
            obs, _, terminated, truncated, new = env.step(expert.act(obs))
            step += 1
            for index in new["reached"][len(info["reached"]):]:  # indices into the room's objects
                frames.append((before, f"step {step - 1}: {new['objects'][index]} next"))
            info = new
            if terminated or truncated:
                break
        outcome = "success" if info["success"] else "failure"
        frames.append((obs["image"], f"step {step}: last frame ({outcome})"))
        return f"{env_id.split('/')[-1]}, seed {seed}: \"{obs['mission']}\" ({outcome} in {step} steps)", frames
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
    rows = [episode_frames(env_id, args.seed + k) for k, env_id in enumerate(DOOM_ENVS)]
    cols = max(len(f) for _, f in rows)
    fig, axes = plt.subplots(len(rows), cols, figsize=(2.4 * cols, 1.75 * len(rows)), squeeze=False)
    for r, (title, frames) in enumerate(rows):
        for c, ax in enumerate(axes[r]):
            ax.axis("off")
            if c < len(frames):
                ax.imshow(frames[c][0])
                ax.set_title(frames[c][1], fontsize=7)
        axes[r, 0].text(0, -0.28, title, transform=axes[r, 0].transAxes, fontsize=8, ha="left", va="bottom")
    fig.subplots_adjust(left=0.02, right=0.98, top=0.95, bottom=0.04, hspace=0.55, wspace=0.05)
    fig.savefig(args.out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
