"""``langgoal-train``: train ACTRCE-DQN, DQN or GA-A3C on a LangGoal env.

Examples::

    langgoal-train --env LangGoal/KGW-Single-v0 --algo actrce --encoder gru --frames 2000000 --seed 0
    langgoal-train --env LangGoal/KGW-Single-v0 --algo a3c --workers 2 --frames 2000000 --seed 0
    langgoal-train --env LangGoal/KGW-Single-v0 --algo a3c --ray auto --workers 64 --frames 20000000 --seed 0
    langgoal-train --env LangGoal/Doom-Easy-v0 --algo actrce --frames 3000000 --seed 0   # shrunk to agent.DOOM_FRAME
    langgoal-train --run-dir runs/kgw-single-actrce-gru-s0 --resume --frames 3000000

Writes to ``--run-dir`` (default ``runs/{env}-{algo}-{encoder}-s{seed}``):
``progress.csv`` and ``eval.csv`` (and TensorBoard events under ``tb/``),
``checkpoint.pt`` (every ``--checkpoint-every`` frames; ``--resume`` goes on
from it, with the algorithm the run was started with, or from its light copy
``light.pt`` where it is gone; a folder that already holds a run is refused
without ``--resume``), ``agent.pt`` (the
final agent), ``curve.png`` (the learning curve), ``summary.json`` and, when
the evaluation protocol is installed, a leaderboard submission file.
The flags after ``--algo`` are that algorithm's (``langgoal-train --algo a3c -h``).
A DQN run takes its env family's settings (``dqn.PRESETS``: appendix E's
ViZDoom settings on the Doom envs) where a flag is not given; ``config.json``
records the resolved values.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from pathlib import Path

from langgoal_baselines import a3c, dqn
from langgoal_baselines.agent import DOOM_FRAME
from langgoal_baselines.checkpoints import CheckpointError
from langgoal_baselines.dqn import ALGOS, Config, train
from langgoal_baselines.encoders import ENCODERS

#: DQN Config fields exposed as ``--flag`` options with their defaults.
TUNED = ("learning_rate", "buffer_size", "batch_size", "gamma", "train_every", "target_sync_frames", "learning_starts",
         "eps_frames", "teacher_k", "discouraging_k", "eval_every", "eval_episodes", "log_every", "checkpoint_every", "threads",
         "num_envs", "sequence_length", "frame", "stored_copies")
#: A3C Config fields exposed as ``--flag`` options.
A3C_TUNED = ("workers", "learning_rate", "optimizer", "gamma", "gae_tau", "rollout", "entropy_coef", "value_coef", "grad_clip",
             "frame", "eval_every", "eval_episodes", "log_every", "checkpoint_every")
NOTES = {"teacher_k": "advice per episode from each teacher of achieved goals, 0 = all; KGW-Compose uses 0. ",
         "discouraging_k": "advice per episode from the discouraging teacher, 0 = all. ",
         "workers": "Hogwild worker processes, one compute thread each; default: the CPU count. ",
         "optimizer": "sgd (Chaplot et al.'s code) or adam (shared state; killed the Doom net at 1e-3, README). ",
         "value_coef": "weight of the summed squared value error (their code: 0.25). ",
         "frame": f"Doom: HxW the agent shrinks frames to in its forward pass, e.g. 84x150; '' = the full frame; "
                  f"default {DOOM_FRAME} on Doom (measured, README), none on KGW",
         "batch_size": "transitions, or sequences on the recurrent Doom net. ",
         "sequence_length": "consecutive frames per sequence of the recurrent Doom net's minibatch. ",
         "stored_copies": "replay copies of each episode: all (the played one and the advice) or advice (Algorithm 1: "
                          "the advice copies only). "}


def preset_note(name: str) -> str:
    """The Doom presets' values of DQN field ``name`` for ``--help`` ('' where no preset sets it)."""
    if name == "target_sync_frames":
        return f"; Doom: {dqn.DOOM_TARGET_SYNC_UPDATES} updates' worth of frames"
    values = [f"{k} {v[name]}" for k, v in dqn.PRESETS.items() if v.get(name, getattr(Config, name)) != getattr(Config, name)]
    return f"; {', '.join(values)}" if values else ""


def parser(algo: str = Config.algo) -> argparse.ArgumentParser:
    """The flags of ``algo`` (DQN's teacher groups or ``a3c``)."""
    module = a3c if algo == "a3c" else dqn
    d = module.Config()
    p = argparse.ArgumentParser(prog="langgoal-train", description="Train ACTRCE-DQN / DQN / GA-A3C on a LangGoal env.")
    p.add_argument("--env", default=d.env_id, help="registered env id (default %(default)s)")
    p.add_argument("--algo", default=algo, choices=(*ALGOS, "a3c"), help="a DQN teacher group, dqn for none, or a3c")
    p.add_argument("--encoder", default=d.encoder, choices=ENCODERS, help="goal encoder")
    p.add_argument("--frames", type=int, default=d.total_frames, help="total training frames")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--run-dir", default=None, help="output folder (default runs/{env}-{algo}-{encoder}-s{seed})")
    p.add_argument("--resume", action="store_true", help="go on from RUN_DIR/checkpoint.pt")
    if module is a3c:
        p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                       help="workers as Ray actors: on a Ray started here without ADDRESS, else on the cluster at ADDRESS "
                            "(auto, HOST:6379, ray://HOST:10001); needs the ray extra. Default: local Hogwild processes")
    if module is dqn:
        p.add_argument("--advice-fraction", type=float, default=d.advice_fraction, help="advice only in this first fraction of frames")
    p.add_argument("--init-from", default="", help="start from the weights of this agent.pt/checkpoint.pt (pre-training)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-submission", action="store_true", help="skip the final protocol evaluation and submission file")
    p.add_argument("--name", default=None, help="the submission's entry name (default: the reference agent's, which the "
                                                "leaderboard already holds: name your own run)")
    p.add_argument("--authors", default=None, type=lambda s: [a.strip() for a in s.split(",")],
                   help="the submission's authors, comma-separated (default: LangGoal baselines)")
    for name in (A3C_TUNED if module is a3c else TUNED):
        value = getattr(d, name)
        choices = {"optimizer": a3c.OPTIMIZERS, "stored_copies": dqn.STORED_COPIES}.get(name)
        flag = "--" + name.replace("_", "-")
        if name == "frame":  # None = not given: the env family's size (agent.default_frame), which NOTES names
            p.add_argument(flag, type=str, default=None, help=NOTES[name])
        elif module is dqn:  # None = not given: the env's preset or the Config default applies (dqn.config_for)
            p.add_argument(flag, type=type(value), default=None, choices=choices,
                           help=f"{NOTES.get(name, '')}(default {value}{preset_note(name)})")
        else:
            p.add_argument(flag, type=type(value), default=value, choices=choices,
                           help=f"{NOTES.get(name, '')}(default {value})")
    return p


def dqn_config(args: argparse.Namespace) -> Config:
    """The DQN config of parsed flags: the env's preset, overridden by every flag given (:func:`dqn.config_for`)."""
    given = {k: getattr(args, k) for k in TUNED if getattr(args, k) is not None}
    return dqn.config_for(args.env, algo=args.algo, encoder=args.encoder, total_frames=args.frames, seed=args.seed,
                          init_from=args.init_from, advice_fraction=args.advice_fraction, **given)


def algo_of(argv: list[str]) -> str:
    """The algorithm a command line trains: ``--algo``, else on ``--resume`` the run folder's, else the default."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--algo", default=None)
    pre.add_argument("--run-dir", default=None)
    pre.add_argument("--resume", action="store_true")
    known, _ = pre.parse_known_args(argv)
    if known.algo:
        return known.algo
    saved = Path(known.run_dir or "") / "config.json"
    if known.resume and known.run_dir and saved.is_file():
        try:
            config = json.loads(saved.read_text())
        except (ValueError, UnicodeDecodeError) as e:
            raise SystemExit(f"langgoal-train: error: {saved} is not a run's config.json (not JSON: {e}); "
                             "restore it from the run, or pass --algo") from None
        if not isinstance(config, dict):
            raise SystemExit(f"langgoal-train: error: {saved} holds a JSON {type(config).__name__}, not a run's config; "
                             "restore it from the run, or pass --algo")
        return config.get("algo", Config.algo)
    return Config.algo


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser(algo_of(argv)).parse_args(argv)
    try:
        from langgoal_baselines.submit import check_entry_label

        check_entry_label(args.name, args.authors)  # before training, not after it
    except ValueError as e:
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    common = dict(env_id=args.env, algo=args.algo, encoder=args.encoder, total_frames=args.frames, seed=args.seed,
                  init_from=args.init_from)
    try:  # a bad value (--frames -1, --frame 8x): the Config's message, without a traceback
        if args.algo == "a3c":
            cfg, run = a3c.Config(**common, **{k: getattr(args, k) for k in A3C_TUNED}), a3c.train
            if args.ray is not None:
                from langgoal_baselines import a3c_ray

                run = functools.partial(a3c_ray.train, address=args.ray or None)
        else:
            cfg, run = dqn_config(args), train
    except ValueError as e:
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    run_dir = Path(args.run_dir or f"runs/{cfg.env_id.split('/')[-1]}-{cfg.algo}-{cfg.encoder}-s{cfg.seed}")
    print(f"langgoal-train: {'resuming the run in' if args.resume else 'run folder'} {run_dir}", file=sys.stderr, flush=True)
    try:
        summary = run(cfg, run_dir, resume=args.resume, progress=not args.no_progress)
    except (CheckpointError, FileNotFoundError, FileExistsError) as e:  # a bad --resume / --init-from / --run-dir
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    except ImportError as e:  # --ray without the ray extra: the message names its install command
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    from langgoal_baselines.plots import learning_curve

    learning_curve([run_dir], run_dir / "curve.png", title=f"{cfg.env_id} {cfg.algo}/{cfg.encoder} seed {cfg.seed}")
    if not args.no_submission:
        from langgoal_baselines.submit import submit_run

        summary["submission"] = submit_run(run_dir, progress=not args.no_progress, name=args.name, authors=args.authors)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
