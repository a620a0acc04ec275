"""``langgoal-train``: train ACTRCE-DQN or DQN on a LangGoal env.

Examples::

    langgoal-train --env LangGoal/KGW-Single-v0 --algo actrce --encoder gru --frames 2000000 --seed 0
    langgoal-train --run-dir runs/kgw-single-actrce-gru-s0 --resume --frames 3000000

Writes to ``--run-dir`` (default ``runs/{env}-{algo}-{encoder}-s{seed}``):
``progress.csv`` and ``eval.csv`` (and TensorBoard events under ``tb/``),
``checkpoint.pt`` (every ``--checkpoint-every`` frames; ``--resume`` goes on
from it), ``agent.pt`` (the final agent), ``curve.png`` (the learning curve),
``summary.json`` and, when the evaluation protocol is installed, a
leaderboard submission file.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from langgoal_baselines.checkpoints import CheckpointError
from langgoal_baselines.dqn import ALGOS, Config, train
from langgoal_baselines.encoders import ENCODERS


#: Config fields exposed as ``--flag`` options with their defaults.
TUNED = ("learning_rate", "buffer_size", "batch_size", "gamma", "train_every", "target_sync_frames", "learning_starts",
         "eps_frames", "teacher_k", "discouraging_k", "eval_every", "eval_episodes", "log_every", "checkpoint_every", "threads",
         "num_envs")


def parser() -> argparse.ArgumentParser:
    d = Config()
    p = argparse.ArgumentParser(prog="langgoal-train", description="Train ACTRCE-DQN / DQN on a LangGoal env.")
    p.add_argument("--env", default=d.env_id, help="registered env id (default %(default)s)")
    p.add_argument("--algo", default=d.algo, choices=tuple(ALGOS), help="teacher group, or dqn for none")
    p.add_argument("--encoder", default=d.encoder, choices=ENCODERS, help="goal encoder")
    p.add_argument("--frames", type=int, default=d.total_frames, help="total training frames")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--run-dir", default=None, help="output folder (default runs/{env}-{algo}-{encoder}-s{seed})")
    p.add_argument("--resume", action="store_true", help="go on from RUN_DIR/checkpoint.pt")
    p.add_argument("--advice-fraction", type=float, default=d.advice_fraction, help="advice only in this first fraction of frames")
    p.add_argument("--init-from", default="", help="start from the weights of this agent.pt/checkpoint.pt (pre-training)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-submission", action="store_true", help="skip the final protocol evaluation and submission file")
    for name in TUNED:
        value = getattr(d, name)
        note = {"teacher_k": "advice per episode from each teacher of achieved goals, 0 = all; KGW-Compose uses 0. ",
                "discouraging_k": "advice per episode from the discouraging teacher, 0 = all. "}.get(name, "")
        p.add_argument("--" + name.replace("_", "-"), type=type(value), default=value, help=f"{note}(default {value})")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    cfg = Config(
        env_id=args.env, algo=args.algo, encoder=args.encoder, total_frames=args.frames, seed=args.seed,
        advice_fraction=args.advice_fraction, init_from=args.init_from,
        **{k: getattr(args, k) for k in TUNED},
    )
    run_dir = Path(args.run_dir or f"runs/{cfg.env_id.split('/')[-1]}-{cfg.algo}-{cfg.encoder}-s{cfg.seed}")
    try:
        summary = train(cfg, run_dir, resume=args.resume, progress=not args.no_progress)
    except (CheckpointError, FileNotFoundError) as e:  # a bad --resume / --init-from file: say so, no traceback
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    from langgoal_baselines.plots import learning_curve

    learning_curve([run_dir], run_dir / "curve.png", title=f"{cfg.env_id} {cfg.algo}/{cfg.encoder} seed {cfg.seed}")
    if not args.no_submission:
        from langgoal_baselines.submit import submit_run

        summary["submission"] = submit_run(run_dir)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
