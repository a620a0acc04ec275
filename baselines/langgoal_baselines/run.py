"""What every training run needs, whatever its algorithm (``dqn.py``, ``a3c.py``): one :class:`Run`.

A run folder holds ``config.json``, ``progress.csv`` and ``eval.csv``,
TensorBoard events under ``tb/``, ``checkpoint.pt`` (written atomically),
``light.pt`` (its light copy, see below), ``agent.pt`` (the final agent) and
``summary.json``; the training command adds ``curve.png`` and the leaderboard
submission (:mod:`langgoal_baselines.submit`).

Light checkpoints. ``checkpoint.pt`` holds the replay buffer (a Doom DQN
run's is ~200 MB), too big to keep anywhere but the machine that trains; a
machine can be lost between sittings. So every checkpoint also writes
``light.pt``: the online net's weights in float16, the counters, the config,
the instruction table and the small RNG states the algorithm names, no
buffer, no target net, no optimizer state (2.3 MB for a 60x108 Doom net).
It is small enough to commit beside a run's curves. ``resume`` in a folder
with ``light.pt`` but no ``checkpoint.pt`` goes on from it: the weights are
read back to float32 (shipped agents are float16 too), the target net is a
copy of the online net, the optimizer starts afresh and the replay buffer
starts empty, so a DQN run waits ``learning_starts`` frames to refill it
before it learns again (the cost is measured in ``baselines/README.md``).
``counters["segments"]`` records, per resumed segment, the frame it started
at and whether it came from a light checkpoint.

:meth:`Run.open` does the start: on ``resume`` it reads the folder's
checkpoint before it writes anything (a wrong ``--run-dir`` leaves nothing
behind) and takes the run's config from it, where only the frame budget
may change; ``init_from`` (pre-trained weights) is read and checked likewise.
Rows of the logs after the checkpoint's frame are dropped, so a killed and
resumed run has each frame once. The algorithm keeps its own loop and says
what its checkpoint holds; the run adds the config, metadata, instruction
table and counters, and schedules logging, MT evaluation and checkpoints
every ``log_every`` / ``eval_every`` / ``checkpoint_every`` frames.
"""

from __future__ import annotations

import csv
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from langgoal_baselines.checkpoints import load_checkpoint, save_checkpoint
from langgoal_baselines.evaluate import EvalResult, evaluate_split

EVAL_COLUMNS = ["frame", "wall", "split", "episodes", "success", "mean_length", "terminated"]
#: What every algorithm's ``progress.csv`` has (the learning curve, ``plots.curve_points``, reads them); each adds its own.
PROGRESS_REQUIRED = ("frame", "wall", "train_success")
CHECKPOINT, LIGHT = "checkpoint.pt", "light.pt"


def light_copy(state: dict[str, Any], keep: tuple[str, ...] = ()) -> dict[str, Any]:
    """The light checkpoint of a full one: the ``model`` weights in float16, the run's bookkeeping and ``keep``.

    Args:
        state: a full checkpoint as :meth:`Run.checkpoint` writes it (``model``, ``config``, ``metadata``,
            ``instructions``, ``counters`` and the algorithm's state).
        keep: further keys of ``state`` that are small and worth carrying (RNG states).
    """
    model = {k: (v.half() if v.is_floating_point() else v) for k, v in state["model"].items()}
    light = {k: state[k] for k in ("config", "metadata", "instructions", "counters", *keep) if k in state}
    return {**light, "model": model, "light": True}



def light_from_agent(agent_path: str | Path, run_dir: str | Path) -> Path:
    """Write ``run_dir/light.pt`` from a shipped agent and the run's committed logs; returns its path.

    For a run whose full and light checkpoints are both gone but whose agent shipped
    (``langgoal_baselines/checkpoints/``) and whose ``config.json`` / ``progress.csv`` / ``eval.csv`` are
    committed under ``baselines/results/``: the agent's float16 weights, its instruction table, the
    config and the counters of the ``progress.csv`` row at the agent's frame make a light checkpoint that
    ``--resume`` goes on from (empty buffer, fresh optimizer, fresh target). It carries no RNG states, so
    the resumed run's random streams start from the config's seed and the frame, not where they stood.

    Raises:
        FileExistsError: ``run_dir`` already holds ``checkpoint.pt`` or ``light.pt`` (nothing is overwritten).
        ValueError: the agent is not this run's (env, seed or algorithm differ) or ``progress.csv`` has
            no row at the agent's frame.
    """
    run_dir = Path(run_dir)
    for name in (CHECKPOINT, LIGHT):
        if (run_dir / name).exists():
            raise FileExistsError(f"{run_dir / name} exists: resume from it (nothing was overwritten)")
    missing = [name for name in ("config.json", "progress.csv") if not (run_dir / name).is_file()]
    if missing:
        raise FileNotFoundError(f"{run_dir} has no {' or '.join(missing)}: copy the run's committed logs there first")
    agent = load_checkpoint(agent_path, required=("metadata", "instructions", "model"))
    meta = agent["metadata"]
    config = json.loads((run_dir / "config.json").read_text())
    from langgoal_baselines import algorithms

    algorithm, teachers = algorithms.resolve(config["algo"], config.get("teachers"))
    ours = {"env_id": config["env_id"], "seed": config["seed"], "algo": algorithm.label(teachers)}
    for key, theirs in ((k, meta.get(k)) for k in ours):
        if ours[key] != theirs:
            raise ValueError(f"{agent_path}: its {key} is {theirs!r}, the run in {run_dir} has {ours[key]!r}: "
                             "not this run's agent")
    frame = int(meta["frames"])
    with (run_dir / "progress.csv").open() as f:
        rows = {int(r["frame"]): r for r in csv.DictReader(f)}
    if frame not in rows:
        raise ValueError(f"{run_dir / 'progress.csv'} has no row at the agent's frame {frame:,} (its last: "
                         f"{max(rows, default=0):,}): the logs are not the agent's run, or end before it")
    row = rows[frame]
    counters: dict[str, Any] = {"frame": frame, "wall": float(row["wall"]), "last_eval": None, "segments": []}
    counters.update({k: int(row[k]) for k in ("updates", "episodes", "advice") if row.get(k)})
    evals = run_dir / "eval.csv"
    if evals.exists():
        with evals.open() as f:
            at = [r for r in csv.DictReader(f) if r["split"] == "train" and int(r["frame"]) == frame]
        if at:
            counters["last_eval"], counters["last_eval_frame"] = float(at[-1]["success"]), frame
    state = {"config": config, "metadata": {k: v for k, v in meta.items() if k not in ("frames", "name")},
             "instructions": list(agent["instructions"]), "counters": counters, "model": agent["model"]}
    return save_checkpoint(light_copy(state), run_dir / LIGHT)

class CSVLog:
    """Append-only CSV whose rows after a resume point can be dropped (no duplicated frames)."""

    def __init__(self, path: Path, columns: list[str], resume_frame: int | None) -> None:
        self.path, self.columns = path, columns
        rows = []
        if resume_frame is not None and path.exists():
            with path.open() as f:
                rows = [r for r in csv.DictReader(f) if int(float(r["frame"])) <= resume_frame]
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, columns)
            w.writeheader()
            w.writerows(rows)

    def write(self, row: dict[str, Any]) -> None:
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, self.columns).writerow({k: row.get(k, "") for k in self.columns})


class Every:
    """A periodic event every ``period`` frames, due at the first multiple past ``frame`` (so it resumes in step)."""

    def __init__(self, period: int, frame: int) -> None:
        self.period = int(period)
        self.next = (frame // self.period + 1) * self.period

    def due(self, frame: int) -> bool:
        """True once per period reached (a jump over several periods fires once)."""
        if frame < self.next:
            return False
        self.next = (frame // self.period + 1) * self.period
        return True


def load_init(cfg: Any, head: str) -> dict[str, Any]:
    """The saved agent or checkpoint named by ``cfg.init_from`` whose weights start a run (pre-training).

    Its encoder and head must be the run's, and the run takes over its instruction
    table, so instruction ids (one-hot rows, cached sentence embeddings) line up.
    """
    data = load_checkpoint(cfg.init_from)
    saved = data["metadata"].get("encoder")
    if saved != cfg.encoder:
        raise ValueError(f"init_from={cfg.init_from!r} holds a {saved!r} goal encoder; this run has encoder={cfg.encoder!r}")
    saved_head = data["metadata"].get("net", {}).get("head", "q")
    if saved_head != head:
        raise ValueError(f"init_from={cfg.init_from!r} holds a net with a {saved_head!r} head; this run trains a {head!r} head")
    return data


class Run:
    """One training run's folder, logs, counters and schedule (see the module docstring).

    Attributes:
        cfg: the run's config (the checkpoint's on resume, with the new ``total_frames``).
        state: the loaded checkpoint on resume, else None.
        init: the ``init_from`` agent's saved dict, else None.
        counters: ``frame``, ``episodes``, ``updates``, ``wall`` (seconds), ``last_eval`` and
            whatever the algorithm adds; saved in every checkpoint and restored on resume.
        meta: the agent metadata: ``env_id``, ``encoder``, ``algo`` (the run's label, ``cfg.label``:
            ``actrce``, ``dqn``, ``a3c``, as agent files always had it), ``seed`` of the run's config, and
            what the algorithm adds (``kind``, ``net``).
    """

    def __init__(self, cfg: Any, run_dir: Path, state: dict | None, init: dict | None, progress_columns: list[str],
                 progress: bool = False) -> None:
        self.cfg, self.dir, self.state, self.init = cfg, run_dir, state, init
        self.progress = progress  # progress bars (training frames, evaluation episodes)
        # from the run's own config (on resume the checkpoint's, not the command line's defaults)
        self.meta: dict[str, Any] = {"env_id": cfg.env_id, "encoder": cfg.encoder, "algo": cfg.label, "seed": cfg.seed}
        self.counters: dict[str, Any] = {"frame": 0, "updates": 0, "episodes": 0, "wall": 0.0, "last_eval": None,
                                         "segments": []}
        if state:
            self.counters.update(state["counters"])
        self.resume_frame = self.counters["frame"] if state else None
        if state:
            segment = {"frame": self.resume_frame, "light": bool(state.get("light"))}
            self.counters["segments"] = [*self.counters["segments"], segment]
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "config.json").write_text(json.dumps(asdict(cfg), indent=1))
        self.progress_log = CSVLog(run_dir / "progress.csv", progress_columns, self.resume_frame)
        self.eval_log = CSVLog(run_dir / "eval.csv", EVAL_COLUMNS, self.resume_frame)
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(str(run_dir / "tb"), purge_step=self.resume_frame)
        frame = self.counters["frame"]
        self.log_due, self.eval_due, self.checkpoint_due = (Every(cfg.log_every, frame), Every(cfg.eval_every, frame),
                                                            Every(cfg.checkpoint_every, frame))
        self._clock = time.time() - self.counters["wall"]
        self._segment = (time.time(), frame)

    @classmethod
    def open(cls, config_type: type, cfg: Any, run_dir: str | Path, resume: bool, progress_columns: list[str],
             head: str = "q", progress: bool = False) -> "Run":
        """Start or resume a run in ``run_dir`` (nothing is written before the checkpoint has loaded).

        The algorithm adds what else its agent's metadata needs to ``run.meta`` (``kind``, ``net``).
        ``progress``: show a bar during each MT evaluation too (the training bar is :meth:`progress_bar`).
        ``progress_columns``: the algorithm's ``progress.csv`` columns, :data:`PROGRESS_REQUIRED` among them.
        """
        missing = [c for c in PROGRESS_REQUIRED if c not in progress_columns]
        if missing:
            raise ValueError(f"progress_columns={progress_columns!r} lack {missing}: every run logs {PROGRESS_REQUIRED}")
        run_dir = Path(run_dir)
        if run_dir.exists() and not run_dir.is_dir():
            raise FileExistsError(f"--run-dir {str(run_dir)!r} is a file, not a folder; name a folder")
        ckpt, light = run_dir / CHECKPOINT, run_dir / LIGHT
        state = None
        if resume:
            if not ckpt.exists() and not light.exists():
                raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}"
                                        + (f" (nor a light copy {LIGHT})" if run_dir.is_dir() else f" (no folder {run_dir})"))
            state = load_checkpoint(ckpt if ckpt.exists() else light, required=("config", "counters", "model"))
            if state.get("light"):
                print(f"langgoal-train: no {CHECKPOINT} in {run_dir}: resuming from {LIGHT} at frame "
                      f"{state['counters']['frame']:,} (float16 weights, fresh optimizer, empty replay buffer)",
                      file=sys.stderr, flush=True)
            saved = config_type.from_saved(state["config"])  # older forms too (config.TrainConfig.from_saved)
            # only the frame budget may change on resume; everything else comes from the checkpoint
            saved.total_frames = cfg.total_frames
            cfg = saved
        elif any((run_dir / name).exists() for name in (CHECKPOINT, LIGHT, "progress.csv")):
            raise FileExistsError(f"--run-dir {str(run_dir)!r} already holds a run (its {CHECKPOINT}, {LIGHT} or "
                                  "progress.csv); go on with --resume, or name a new --run-dir (nothing was overwritten)")
        init = load_init(cfg, head) if cfg.init_from and not state else None
        return cls(cfg, run_dir, state, init, progress_columns, progress)

    # ------------------------------------------------------------------ time
    @property
    def wall(self) -> float:
        """Seconds of training so far, over every segment of a resumed run."""
        return time.time() - self._clock

    def fps(self) -> float:
        """Frames per second since this segment (process) started."""
        start, frame = self._segment
        return (self.counters["frame"] - frame) / max(time.time() - start, 1e-9)

    # ------------------------------------------------------------------ logs
    def log_progress(self, row: dict[str, Any], scalars: tuple[str, ...]) -> None:
        """One ``progress.csv`` row (``frame`` and ``wall`` added) and its ``scalars`` to TensorBoard under ``train/``."""
        row = {"frame": self.counters["frame"], "wall": round(self.wall, 1), **row}
        self.progress_log.write(row)
        for k in scalars:
            if row.get(k, "") != "":
                self.writer.add_scalar(f"train/{k}", row[k], row["frame"])

    def evaluate(self, agent: Any) -> EvalResult:
        """The training-time MT monitor on ``agent`` (greedy, ``eval_episodes`` fixed episodes), logged."""
        episodes = self.cfg.eval_episodes
        label = f"MT evaluation at frame {self.counters['frame']:,}" if self.progress else None
        result = evaluate_split(agent, self.cfg.env_id, "train", episodes, num_envs=min(16, episodes), progress=label)
        c = self.counters
        c["last_eval"], c["last_eval_frame"] = result.success, c["frame"]
        self.eval_log.write({"frame": c["frame"], "wall": round(self.wall, 1), **asdict(result)})
        self.writer.add_scalar("eval/mt_success", result.success, c["frame"])
        self.writer.add_scalar("eval/mt_length", result.mean_length, c["frame"])
        self.writer.add_scalar("eval/mt_terminated", result.terminated, c["frame"])
        return result

    def progress_bar(self, desc: str):
        """A tqdm bar over the run's frames, starting where the run stands."""
        from tqdm import tqdm

        return tqdm(total=self.cfg.total_frames, initial=self.counters["frame"], unit="frame", unit_scale=True,
                    dynamic_ncols=True, desc=desc)

    # ----------------------------------------------------------- checkpoints
    def checkpoint(self, algorithm_state: dict[str, Any], instructions: list[str], light: tuple[str, ...] = ()) -> None:
        """Write ``checkpoint.pt`` (the algorithm's state plus config, metadata, instruction table and counters)
        and its :func:`light_copy` ``light.pt``, which carries the keys ``light`` of ``algorithm_state`` too."""
        self.counters["wall"] = self.wall
        state = {
            **algorithm_state,
            "config": asdict(self.cfg),
            "metadata": {**self.meta, "frames": self.counters["frame"]},
            "instructions": list(instructions),
            "counters": dict(self.counters),
        }
        save_checkpoint(state, self.dir / CHECKPOINT)
        save_checkpoint(light_copy(state, light), self.dir / LIGHT)

    def finish(self, save_agent: Any, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        """Close the logs, write ``agent.pt`` (through ``save_agent(path, metadata)``) and ``summary.json``; returns the summary."""
        c = self.counters
        c["wall"] = self.wall
        save_agent(self.dir / "agent.pt", {**self.meta, "frames": c["frame"]})
        self.writer.close()
        summary = {"frames": c["frame"], "wall_s": round(c["wall"], 1), "fps": round(c["frame"] / max(c["wall"], 1e-9), 1),
                   "updates": c["updates"], "episodes": c["episodes"], **(extra or {}), "mt_success": c["last_eval"]}
        (self.dir / "summary.json").write_text(json.dumps(summary, indent=1))
        return summary


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python -m langgoal_baselines.run",
                                     description="Make RUN_DIR/light.pt from a shipped agent and the run's committed "
                                                 "logs, so that langgoal-train --run-dir RUN_DIR --resume goes on.")
    parser.add_argument("agent", help="the shipped agent.pt of the run")
    parser.add_argument("run_dir", help="the run's folder: its config.json, progress.csv and eval.csv")
    args = parser.parse_args()
    from langgoal_baselines.checkpoints import CheckpointError

    try:
        print(f"wrote {light_from_agent(args.agent, args.run_dir)}")
    except (CheckpointError, FileNotFoundError, FileExistsError, ValueError) as e:
        sys.exit(f"python -m langgoal_baselines.run: error: {e}")
