"""What teacher groups say about objects in view, over random-play Doom episodes (issue 27).

``python -m langgoal_envs.doom.advice_survey [--env ID] [--episodes N] [--seed S] [--groups G ...] [--labels]``
(also ``main(argv)``; :func:`survey` returns the numbers). Each episode is
played once with uniformly random actions; every group then advises on it
(its own generator, seeded from ``--seed`` and the group's place in
``--groups``), with one piece of advice per teacher as in training
(``teacher_k = discouraging_k = 1``). The actions' generator follows
``--seed`` and the number of groups, so the same ``--seed`` with another
number of groups plays other episodes. Per group:

* ``copies_per_episode``: advice copies per played episode (positive and
  negative apart too);
* ``negative_naming_unseen``: the share of negative advice that describes
  an object never in view during the episode (``info["seen"]``,
  :mod:`langgoal_envs.doom.view`); ``negative_only_unseen``: the share that
  describes nothing but such objects;
* ``reached_copies_rewarded``: of the stored copies of episodes that reached
  an object (the played one and the advice copies), the share whose reward
  is 1: how often reaching an object pays in what the agent learns from
  (negative advice makes each such object a terminal 0 under another
  instruction);
* with ``--labels``, the same two shares with "in view" taken from the
  engine's labels buffer instead (the env's engine is replaced by one that
  renders it: same room, same frames), an account independent of the
  geometry.

Also per run: ``reached_share`` (episodes that reached an object),
``target_in_view_at_start`` and ``seen_per_episode`` (objects ever in view).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from langgoal_envs.doom.language import PHRASES
from langgoal_envs.teachers import advise, teacher_group

DEFAULT_GROUPS = ("actrce", "actrce-seen")


def _labels_engine(core: Any) -> None:
    """Give the env ``core`` an engine that also renders the labels buffer (slower; same frames)."""
    from langgoal_envs.doom.game import DoomEngine

    core._engine.close()
    core._engine = DoomEngine(core.room_side, core._mode_w, core._mode_h, labels=True, timeout_s=core.engine_timeout)


def _labelled(core: Any) -> set[int]:
    """Indices of the room's objects that show in the engine's current labels buffer."""
    from langgoal_envs.doom.objects import OBJECTS

    names = [OBJECTS[c].engine_name for c in core.room.objects]
    return {names.index(lab.object_name) for lab in core.engine.game.get_state().labels if lab.object_name in names}


def survey(env_id: str = "LangGoal/Doom-Hard-v0", episodes: int = 300, seed: int = 0,
           groups: Sequence[str] = DEFAULT_GROUPS, labels: bool = False) -> dict[str, Any]:
    """The numbers of the module doc over ``episodes`` random-play episodes of ``env_id`` (a Doom env)."""
    env = gym.make(env_id)
    core = env.unwrapped
    if not hasattr(core, "room"):
        env.close()
        raise ValueError(f"env_id={env_id!r} is not a Doom room; the survey reads what the agent saw (info['seen'])")
    language = core.language
    teams = {name: teacher_group(name) for name in groups}  # validates the names
    rngs = {name: np.random.default_rng([seed, i]) for i, name in enumerate(groups)}
    actions = np.random.default_rng([seed, len(groups)])
    keys = ("positive", "negative", "naming_unseen", "only_unseen", "naming_unlabelled", "only_unlabelled",
            "reached_copies", "reached_rewarded")
    counts = {name: dict.fromkeys(keys, 0) for name in groups}
    reached = target_at_start = seen_total = 0
    try:
        if labels:
            _labels_engine(core)
        for e in range(episodes):
            _, info = env.reset(seed=seed * 1_000_003 + e)
            target_at_start += core.room.targets[0] in info["seen"]
            shown = _labelled(core) if labels else set()
            done = False
            while not done:
                _, reward, terminated, truncated, info = env.step(int(actions.integers(3)))
                done = terminated or truncated
                if labels:
                    shown |= _labelled(core)
            reached += bool(info["reached"])
            seen_total += len(info["seen"])
            present = language.present(info)
            for name, group in teams.items():
                c = counts[name]
                advice = advise(group, language, info, rngs[name])
                if info["reached"]:  # the played copy, then each advice copy, ends at that object
                    c["reached_copies"] += 1 + len(advice)
                    c["reached_rewarded"] += (reward > 0) + sum(a.reward > 0 for a in advice)
                for a in advice:
                    if a.reward > 0:
                        c["positive"] += 1
                        continue
                    c["negative"] += 1
                    about = {j for p in language.parts(a.instruction) for j in range(len(present))
                             if PHRASES[p].describes(j, present)}
                    c["naming_unseen"] += bool(about - set(info["seen"]))
                    c["only_unseen"] += not about & set(info["seen"])
                    c["naming_unlabelled"] += bool(about - shown)
                    c["only_unlabelled"] += not about & shown
    finally:
        env.close()

    def share(n: int, d: int) -> float | None:
        return round(n / d, 4) if d else None

    out: dict[str, Any] = {"env_id": env_id, "episodes": episodes, "seed": seed,
                           "reached_share": share(reached, episodes),
                           "target_in_view_at_start": share(target_at_start, episodes),
                           "seen_per_episode": share(seen_total, episodes), "groups": {}}
    for name, c in counts.items():
        row = {"copies_per_episode": share(c["positive"] + c["negative"], episodes),
               "positive_per_episode": share(c["positive"], episodes),
               "negative_per_episode": share(c["negative"], episodes),
               "negative_naming_unseen": share(c["naming_unseen"], c["negative"]),
               "negative_only_unseen": share(c["only_unseen"], c["negative"]),
               "reached_copies_rewarded": share(c["reached_rewarded"], c["reached_copies"])}
        if labels:
            row["negative_naming_unlabelled"] = share(c["naming_unlabelled"], c["negative"])
            row["negative_only_unlabelled"] = share(c["only_unlabelled"], c["negative"])
        out["groups"][name] = row
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Print :func:`survey`'s numbers as JSON; returns 0."""
    parser = argparse.ArgumentParser(prog="python -m langgoal_envs.doom.advice_survey",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="LangGoal/Doom-Hard-v0", help="a Doom env id (default %(default)s)")
    parser.add_argument("--episodes", type=int, default=300, help="random-play episodes (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--groups", nargs="+", default=list(DEFAULT_GROUPS),
                        help="teacher groups (default %(default)s)")
    parser.add_argument("--labels", action="store_true",
                        help="also judge 'in view' by the engine's labels buffer (slower)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1 (got {args.episodes})")
    import langgoal_envs  # noqa: F401  (registers the ids)

    print(json.dumps(survey(args.env, args.episodes, args.seed, args.groups, args.labels), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
