"""``langgoal-train``: train an algorithm of the registry (ACTRCE-DQN, DQN, GA-A3C, ...) on a LangGoal env.

Examples::

    langgoal-train --env LangGoal/KGW-Single-v0 --algo dqn --teachers actrce --encoder gru --frames 2000000 --seed 0
    langgoal-train --env LangGoal/KGW-Single-v0 --algo actrce --frames 2000000   # the same: actrce is dqn + actrce
    langgoal-train --env LangGoal/KGW-Single-v0 --algo a3c --workers 2 --frames 2000000 --seed 0
    langgoal-train --env LangGoal/KGW-Single-v0 --algo a3c --ray auto --workers 64 --frames 20000000 --seed 0
    langgoal-train --env LangGoal/Doom-Easy-v0 --algo actrce --frames 3000000 --seed 0   # shrunk to config.DOOM_FRAME
    langgoal-train --run-dir runs/kgw-single-actrce-gru-s0 --resume --frames 3000000

``--algo`` is the learner (:mod:`langgoal_baselines.algorithms`: ``dqn``, ``a3c``) and ``--teachers``
the teacher group (``none``, ``actrce``, ``actrce-minus``, ``pessimistic``, ``actrce-seen``, ``knowledgeable``); a run
label such as ``actrce`` names both, as ``--algo`` always did (``dqn`` alone: no advice). The
default is ACTRCE-DQN. The flags after them are the algorithm's Config fields
(:mod:`langgoal_baselines.config`; ``langgoal-train --algo a3c -h``): a flag not given takes the
env family's preset (appendix E's ViZDoom settings for DQN on the Doom envs) or the default, and
``config.json`` records the resolved values. Building the flags imports no torch.

Writes to ``--run-dir`` (default ``runs/{env}-{label}-{encoder}-s{seed}``):
``progress.csv`` and ``eval.csv`` (and TensorBoard events under ``tb/``),
``checkpoint.pt`` (every ``--checkpoint-every`` frames; ``--resume`` goes on
from it, with the algorithm and settings the run was started with, to its own
frame target unless ``--frames`` gives another (any other changed flag is
refused, :func:`resumed_config`), or from its light copy
``light.pt`` where it is gone; a folder that already holds a run is refused
without ``--resume``), ``agent.pt`` (the
final agent), ``curve.png`` (the learning curve), ``summary.json`` and, when
the evaluation protocol is installed, a leaderboard submission file.
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from dataclasses import asdict, replace
from pathlib import Path

from langgoal_baselines import algorithms, config
from langgoal_baselines.config import DQNConfig

#: The ``--algo`` of a command line that gives none (and starts no resumed run): ACTRCE-DQN.
DEFAULT_ALGO = DQNConfig.algo


class HelpFormatter(argparse.HelpFormatter):
    """argparse's, wrapping only at spaces: a hyphenated word ("timed-out", "one-step") is never split."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)


def parser(algo: str = DEFAULT_ALGO) -> argparse.ArgumentParser:
    """The flags of ``algo`` (a learner's name or a run label): the common ones, its options and its Config's fields."""
    algorithm, _ = algorithms.resolve(algo)
    cls = algorithm.config_class()
    p = argparse.ArgumentParser(prog="langgoal-train", description="Train an algorithm of the registry on a LangGoal env.",
                                formatter_class=HelpFormatter)
    p.add_argument("--algo", default=algo, choices=algorithms.algo_choices(),
                   help="the learner, or a run label naming learner and teachers (actrce = dqn with --teachers actrce; "
                        "dqn alone: no advice) (default %(default)s)")
    p.add_argument("--teachers", default=None, choices=algorithms.teacher_groups(),
                   help="the teacher group whose hindsight advice relabels episodes (default: the one --algo names; "
                        "none for a learner's name)")
    p.add_argument("--run-dir", default=None, help="output folder (default runs/{env}-{label}-{encoder}-s{seed})")
    p.add_argument("--resume", action="store_true", help="go on from RUN_DIR/checkpoint.pt")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-submission", action="store_true", help="skip the final protocol evaluation and submission file")
    p.add_argument("--name", default=None, help="the submission's entry name (default: the reference agent's, which the "
                                                "leaderboard already holds: name your own run)")
    p.add_argument("--authors", default=None, type=lambda s: [a.strip() for a in s.split(",")],
                   help="the submission's authors, comma-separated (default: LangGoal baselines)")
    for flags, kwargs in algorithm.options:
        p.add_argument(*flags, **kwargs)
    config.add_flags(p, cls)
    return p


def run_config(args: argparse.Namespace) -> config.TrainConfig:
    """The config of parsed flags: the algorithm's Config for the env's preset, overridden by every flag given."""
    algorithm, teachers = algorithms.resolve(args.algo, args.teachers)
    cls = algorithm.config_class()
    values = config.given(args, cls)
    env_id = values.pop("env_id", cls.env_id)
    return cls.for_env(env_id, **{**values, "algo": algorithm.name, "teachers": teachers})


def recorded_config(run_dir: str | Path) -> dict | None:
    """The run in ``run_dir``'s recorded settings (its ``config.json``), or None where it has none.

    Raises:
        SystemExit: naming the file, where it is not a JSON object.
    """
    saved = Path(run_dir) / "config.json"
    if not saved.is_file():
        return None
    try:
        data = json.loads(saved.read_text())
    except (ValueError, UnicodeDecodeError) as e:
        raise SystemExit(f"langgoal-train: error: {saved} is not a run's config.json (not JSON: {e}); "
                         "restore it from the run, or pass --algo") from None
    if not isinstance(data, dict):
        raise SystemExit(f"langgoal-train: error: {saved} holds a JSON {type(data).__name__}, not a run's config; "
                         "restore it from the run, or pass --algo")
    return data


def algo_of(argv: list[str]) -> str:
    """The algorithm a command line trains: ``--algo``, else on ``--resume`` the run folder's label, else the default."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--algo", default=None)
    pre.add_argument("--run-dir", default=None)
    pre.add_argument("--resume", action="store_true")
    known, _ = pre.parse_known_args(argv)
    if known.algo:
        return known.algo
    data = recorded_config(known.run_dir) if known.resume and known.run_dir else None
    if data is not None:
        try:
            return algorithms.run_label({"algo": DEFAULT_ALGO, **data})
        except ValueError as e:
            raise SystemExit(f"langgoal-train: error: {Path(known.run_dir) / 'config.json'}: {e}") from None
    return DEFAULT_ALGO


def resumed_config(cfg: config.TrainConfig, args: argparse.Namespace, run_dir: Path) -> config.TrainConfig:
    """The config a ``--resume`` command line goes on with: the run's own, its frame target from ``--frames``
    where given (else the run's target, never the preset's).

    The checkpoint's settings are the ones training goes on with (:meth:`Run.open`); the flags are checked
    against the run's ``config.json`` (in a folder without one, a bare checkpoint, against the checkpoint's
    own config) so that none is silently ignored.

    Raises:
        ValueError: naming every flag given with another value than the run's; a damaged checkpoint's
            :class:`~langgoal_baselines.checkpoints.CheckpointError`.
    """
    from langgoal_baselines.run import CHECKPOINT, LIGHT

    cls = type(cfg)
    given = config.given(args, cls)
    found = [run_dir / name for name in (CHECKPOINT, LIGHT) if (run_dir / name).is_file()]
    if not found:
        return cfg  # Run.open says what is missing
    data, source = recorded_config(run_dir), run_dir / "config.json"
    if data is None:
        from langgoal_baselines.checkpoints import load_checkpoint

        data, source = load_checkpoint(found[0], required=("config",))["config"], found[0]
    record = {"algo": DEFAULT_ALGO, **data}  # the oldest config files name no algo
    try:
        label = algorithms.run_label(record)
        if label != cfg.label:
            raise ValueError(f"the run is {label!r}, not {cfg.label!r}; drop --algo/--teachers (the run goes on "
                             "with its own)")
        saved = cls.from_saved(record)
    except (ValueError, TypeError) as e:
        raise ValueError(f"--resume: {source}: {e}") from None
    asked = cls.from_saved({**asdict(saved), **{k: v for k, v in given.items() if k != "total_frames"}})
    differ = [f"{name}={getattr(asked, name)!r} (the run's: {getattr(saved, name)!r})"
              for name in cls.field_names() if getattr(asked, name) != getattr(saved, name)]
    if differ:
        raise ValueError(f"--resume goes on with the run's own settings, and only --frames may change; this command "
                         f"also gives {', '.join(differ)}: drop them, or start a new --run-dir")
    return replace(saved, total_frames=given.get("total_frames", saved.total_frames))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        p = parser(algo_of(argv))
    except ValueError as e:  # an --algo the registry does not know
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    args = p.parse_args(argv)
    try:
        from langgoal_baselines.submit import check_entry_label

        check_entry_label(args.name, args.authors)  # before training, not after it
        cfg = run_config(args)  # a bad value (--frames -1, --frame 8x): the Config's message, without a traceback
        if args.name is None and not args.no_submission:  # the generated name, too, is checked before training
            from langgoal_baselines.submit import entry_name_problem, planned_entry_name

            planned = planned_entry_name(cfg)
            problem = entry_name_problem(planned)
            if problem:
                raise ValueError(f"this run's entry would be named {planned!r}, which {problem}; give it a --name "
                                 "(or train with --no-submission)")
    except ValueError as e:
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    run_dir = Path(args.run_dir or f"runs/{cfg.env_id.split('/')[-1]}-{cfg.label}-{cfg.encoder}-s{cfg.seed}")
    print(f"langgoal-train: {'resuming the run in' if args.resume else 'run folder'} {run_dir}", file=sys.stderr, flush=True)
    if args.resume:
        try:
            cfg = resumed_config(cfg, args, run_dir)
        except ValueError as e:  # a flag the run does not have, or a damaged checkpoint
            print(f"langgoal-train: error: {e}", file=sys.stderr)
            return 2
    algorithm = algorithms.ALGORITHMS[cfg.algo]
    options = {name: getattr(args, name) for name in algorithm.option_names()}
    from langgoal_baselines.checkpoints import CheckpointError

    try:
        summary = algorithm.train_function()(cfg, run_dir, resume=args.resume, progress=not args.no_progress, **options)
    except (CheckpointError, FileNotFoundError, FileExistsError) as e:  # a bad --resume / --init-from / --run-dir
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    except ImportError as e:  # --ray without the ray extra: the message names its install command
        print(f"langgoal-train: error: {e}", file=sys.stderr)
        return 2
    from langgoal_baselines.plots import learning_curve

    learning_curve([run_dir], run_dir / "curve.png", title=f"{cfg.env_id} {cfg.label}/{cfg.encoder} seed {cfg.seed}")
    if not args.no_submission:
        from langgoal_baselines.submit import submit_run

        summary["submission"] = submit_run(run_dir, progress=not args.no_progress, name=args.name, authors=args.authors)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
