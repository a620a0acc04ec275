"""Training settings of the reference agents, without torch: Configs, presets, frame sizes and their help.

Every hyperparameter is declared once, as a field made by :func:`hp` with its default, its help
text and its check (CleanRL's ``Args`` dataclass is the model): ``langgoal-train`` turns the fields
into flags (:func:`flags`), the checks run in :meth:`TrainConfig.__post_init__`, and the
submissions read which fields are the agent's settings from the same place.

* :class:`TrainConfig`: what every algorithm's run has (env, learner, teachers, encoder, length,
  seed, learning rate, discount, frame size, the evaluation, log and checkpoint schedule,
  pre-trained weights). :class:`AdviceConfig` adds the advice budget and the teachers' counts, for
  learners that learn from advice. :class:`DQNConfig` and :class:`A3CConfig` are the two algorithms'.
* Presets: a Config class's ``presets`` hold what it sets differently per env family
  (:func:`preset_name`); :meth:`TrainConfig.for_env` resolves a run's config as the defaults < the
  env's preset < the values given (the command line's flags).
* Frames: ``frame`` is the ``"HxW"`` a ViZDoom agent shrinks frames to, ``""`` for the full frame.
  Given as None (not given), it is the env family's size (:func:`default_frame`); any of the
  forms older code and files use (``"84X150"``, ``[84, 150]``, ``(84, 150)``) is read
  (:func:`parse_frame`) and stored as ``"84x150"``.
* Older ``config.json`` files (checkpoints, run folders) load with :meth:`TrainConfig.from_saved`:
  ``"algo": "actrce"`` is DQN with the ACTRCE teachers (:func:`~langgoal_baselines.algorithms.resolve`)
  and a field a file predates takes the value those runs had (:attr:`TrainConfig.legacy`).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import MISSING, Field, asdict, dataclass, field, fields
from typing import Any, ClassVar

from langgoal_baselines import algorithms

#: The HxW a ViZDoom agent shrinks its frames to (inside its forward pass) when no ``frame`` is given. The protocol's
#: observation stays 168x300. Chosen by measured learning speed (baselines/README.md, "Frame size"): ACTRCE-DQN on
#: Doom-Easy, two seeds, learned faster per frame at 84x150 than at 60x108 and about as fast per CPU hour. The full
#: frame costs ~8x 84x150's step (issue 15: 370 vs 47 ms per Adam step on 32 frames). KGW agents take the grid as is.
DOOM_FRAME = "84x150"
#: Goal encoders (:func:`langgoal_baselines.encoders.make_encoder`).
ENCODERS: tuple[str, ...] = ("gru", "onehot", "pretrained")
#: What goes into DQN's replay buffer per finished episode: ``all`` (its played copy and the advice copies),
#: ``advice`` (the advice copies only: Algorithm 1 as written).
STORED_COPIES = ("all", "advice")
#: What the step limit is to the learner: ``bootstrap`` (Gymnasium's truncation: the state after the last step has a
#: value, unknown, so that step is not trained on) or ``terminal`` (the limit ends the task: a timed-out episode's last
#: step is a terminal 0, as every episode end is in Arnold, the ViZDoom DQN code the paper built on).
TIMEOUTS = ("bootstrap", "terminal")
#: The arithmetic of DQN's gradient step (:mod:`langgoal_baselines.precision`): ``float32``; ``bfloat16`` (autocast of
#: the forward and backward passes, float32 weights, optimizer and loss); ``auto`` (bfloat16 where a probe at the start
#: of each run segment times it faster on this machine, else float32).
PRECISIONS = ("auto", "float32", "bfloat16")
#: A3C's optimizers on the shared parameters.
OPTIMIZERS = ("adam", "sgd")
#: Gradient steps between target-net copies on ViZDoom (appendix E); :meth:`DQNConfig.for_env` turns it into
#: ``target_sync_frames`` at the run's ``train_every`` unless ``target_sync_frames`` is given.
DOOM_TARGET_SYNC_UPDATES = 500
#: The presets of the first-person (ViZDoom) envs, easy and hard rooms (:func:`preset_name`).
DOOM_PRESETS: tuple[str, str] = ("doom-easy", "doom-hard")


# ------------------------------------------------------------------ env families
def family_facts(env_id: str) -> Any:
    """The env registry's facts of ``env_id``'s family (:class:`langgoal_envs.env_registry.Family`).

    Raises ValueError naming ``env_id`` when it is not registered or not a LangGoal env.
    """
    import gymnasium as gym

    from langgoal_envs.env_registry import family_of  # importing langgoal_envs registers the envs

    try:
        gym.spec(env_id)
    except gym.error.Error as e:
        raise ValueError(f"env_id={env_id!r} is not a registered env ({e})") from None
    return family_of(env_id)


def preset_name(env_id: str) -> str:
    """The preset of a registered env: ``kgw``, or ``doom-easy`` / ``doom-hard`` by the room's mode.

    Doom-Easy and Doom-Compose (easy rooms, as the paper's composition task) take ``doom-easy``; Doom-Hard,
    Doom-Hard7 and Doom-Medium (a mode the paper does not have) take ``doom-hard``.
    """
    if not family_facts(env_id).first_person:
        return family_facts(env_id).name  # the whole-grid family's one preset, named by it
    import gymnasium as gym

    easy, hard = DOOM_PRESETS
    return easy if gym.spec(env_id).kwargs.get("mode", "easy") == "easy" else hard


def default_frame(env_id: str) -> str:
    """The ``frame`` an agent of ``env_id`` uses when none is given: :data:`DOOM_FRAME` on ViZDoom, ``""`` on KGW.

    ViZDoom's: the family whose image is a first-person view (:attr:`langgoal_envs.env_registry.Family.first_person`).
    """
    return DOOM_FRAME if family_facts(env_id).first_person else ""


# ------------------------------------------------------------------ frames
def parse_frame(value: str | Sequence[int] | None) -> tuple[int, int] | None:
    """The ``(H, W)`` of a frame setting in any form it is written: ``"84x150"`` (``"84X150"``), ``[84, 150]``,
    ``(84, 150)``; ``""``, ``None`` or an empty sequence -> None (the full frame).

    Raises:
        ValueError: naming the value, for anything but two positive integers.
    """
    if value is None or (not isinstance(value, str) and isinstance(value, Sequence) and len(value) == 0) or value == "":
        return None
    if isinstance(value, str):
        parts = value.lower().split("x")
        if len(parts) == 2 and all(p.isdigit() and int(p) > 0 for p in parts):
            return int(parts[0]), int(parts[1])
    elif isinstance(value, Sequence) and len(value) == 2 and all(
            isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value):
        return int(value[0]), int(value[1])
    raise ValueError(f"frame={value!r}; write HxW with positive integers, such as '84x150', or '' for the full frame")


def frame_text(shape: tuple[int, int] | None) -> str:
    """``(84, 150)`` -> ``"84x150"``; None -> ``""`` (the form a Config stores)."""
    return "" if shape is None else f"{shape[0]}x{shape[1]}"


# ------------------------------------------------------------------ checks
Check = Callable[[Any], str | None]


def positive_int(value: Any) -> str | None:
    """None for an int >= 1, else what is wrong."""
    return None if isinstance(value, int) and not isinstance(value, bool) and value >= 1 else "it must be a positive int"


def non_negative_int(value: Any) -> str | None:
    """None for an int >= 0, else what is wrong."""
    return None if isinstance(value, int) and not isinstance(value, bool) and value >= 0 else "it must be an int >= 0"


def positive(value: Any) -> str | None:
    """None for a number > 0 (NaN is not)."""
    return None if _number(value) and value > 0 else "it must be > 0"


def non_negative(value: Any) -> str | None:
    """None for a number >= 0."""
    return None if _number(value) and value >= 0 else "it must be >= 0"


def unit_interval(value: Any) -> str | None:
    """None for a number in [0, 1]."""
    return None if _number(value) and 0.0 <= value <= 1.0 else "it must be in [0, 1]"


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# ------------------------------------------------------------------ fields
def hp(default: Any = MISSING, help: str = "", *, factory: Callable[[], Any] | None = None, check: Check | None = None,
       choices: Sequence[str] | None = None, flag: str | None = None, cli: bool = True, setting: bool = True,
       in_name: str | None = None) -> Any:
    """A Config field with everything said about it in one place.

    Args:
        default: its default (or ``factory``, called per Config, for one that depends on the machine).
        help: the ``--help`` text (the default and the presets' values are added to it).
        check: a function of the value giving what is wrong with it, or None (run by ``__post_init__``).
        choices: the values allowed (checked, and the flag's choices).
        flag: the flag's name where it is not ``--field-name`` (``--frames`` for ``total_frames``).
        cli: False for a field no flag sets.
        setting: False for what is not the agent's setting: what the run is, its length, schedules,
            how it ran (submissions leave these out of an entry's settings).
        in_name: where a changed value also goes into a leaderboard entry's name, how (``"update every {}"``).
    """
    metadata = {"help": help, "check": check, "choices": tuple(choices) if choices else None, "flag": flag, "cli": cli,
                "setting": setting, "in_name": in_name}
    if factory is not None:
        return field(default_factory=factory, metadata=metadata)
    return field(default=default, metadata=metadata)


_FRAME_HELP = (f"Doom: HxW the agent shrinks frames to in its forward pass, e.g. 84x150; '' = the full frame; default "
               f"{DOOM_FRAME} on Doom (measured, README), none on KGW")


@dataclass
class TrainConfig:
    """What every algorithm's run has; a subclass adds its algorithm's hyperparameters (see the module docstring).

    Class attributes: ``learner`` (the registry name the Config is for), ``presets`` (field values per
    :func:`preset_name`), ``legacy`` (values a saved config predating a field implies), ``derived_from``
    (fields whose preset :meth:`derived` computes from other fields).
    """

    learner: ClassVar[str] = ""
    presets: ClassVar[Mapping[str, Mapping[str, Any]]] = {}
    legacy: ClassVar[Mapping[str, Any]] = {"frame": ""}  # before the frame setting every agent took the full frame
    derived_from: ClassVar[Mapping[str, tuple[str, ...]]] = {}  # fields derived() computes -> the fields they follow

    env_id: str = hp("LangGoal/KGW-Single-v0", "registered env id", flag="--env", setting=False)
    algo: str = hp("", "the learner or a run label (algorithms.resolve); '' = this Config's learner", cli=False,
                   setting=False)
    teachers: str | None = hp(None, "the teacher group; None = the one algo names (none for a learner's name)",
                              cli=False, setting=False)
    encoder: str = hp("gru", "goal encoder", choices=ENCODERS, setting=False)
    total_frames: int = hp(2_000_000, "total training frames", check=positive_int, flag="--frames", setting=False)
    seed: int = hp(0, "training seed", setting=False)
    learning_rate: float = hp(1e-3, "learning rate", check=positive)
    gamma: float = hp(0.99, "discount", check=unit_interval)
    frame: str | None = hp(None, _FRAME_HELP, setting=False)
    eval_every: int = hp(100_000, "frames between MT evaluations", check=positive_int, setting=False)
    eval_episodes: int = hp(240, "episodes of each MT evaluation", check=positive_int, setting=False)
    log_every: int = hp(10_000, "frames between progress.csv rows", check=positive_int, setting=False)
    checkpoint_every: int = hp(100_000, "frames between checkpoints", check=positive_int, setting=False)
    init_from: str = hp("", "start from the weights of this agent.pt/checkpoint.pt (pre-training)", setting=False)

    def __post_init__(self) -> None:
        algorithm, self.teachers = algorithms.resolve(self.algo or self.learner, self.teachers)
        if algorithm.name != self.learner:
            raise ValueError(f"algo={self.algo!r} is a run of {algorithm.name!r}; {type(self).__name__} is "
                             f"{self.learner!r}'s (use {algorithm.config.split(':')[-1]})")
        self.algo = algorithm.name
        if self.frame is None:  # not given: the env family's size, resolved here so config.json records it
            self.frame = default_frame(self.env_id)
        self.frame = frame_text(parse_frame(self.frame))
        for f in fields(self):
            value, meta = getattr(self, f.name), f.metadata
            if meta.get("choices") and value not in meta["choices"]:
                raise ValueError(f"{f.name}={value!r}; choose one of {meta['choices']}")
            problem = meta["check"](value) if meta.get("check") else None
            if problem:
                raise ValueError(f"{f.name}={value!r}; {problem}")
        self.validate()

    def validate(self) -> None:
        """Checks across fields (a subclass's); raise ValueError naming the values."""

    # ---------------------------------------------------------------- derived
    @property
    def label(self) -> str:
        """The run's label (``actrce``, ``dqn``, ``a3c``): what agent files, run folders and entries carry."""
        return algorithms.ALGORITHMS[self.algo].label(self.teachers)

    @property
    def frame_shape(self) -> tuple[int, int] | None:
        """``frame`` as ``(H, W)``, or None for the full frame."""
        return parse_frame(self.frame)

    # ---------------------------------------------------------------- building
    @classmethod
    def field_names(cls) -> list[str]:
        """Names of the Config's fields."""
        return [f.name for f in fields(cls)]

    @classmethod
    def for_env(cls, env_id: str, **values: Any) -> "TrainConfig":
        """The config of a run on ``env_id``: defaults, then the env's preset, then ``values`` (the flags given).

        Raises:
            ValueError: naming unknown fields, an unregistered env, or a bad value.
        """
        unknown = sorted(set(values) - set(cls.field_names()) - {"env_id"})
        if unknown:
            raise ValueError(f"unknown Config fields {unknown}; known: {cls.field_names()}")
        name = preset_name(env_id)
        resolved = {**cls.presets.get(name, {}), **values}
        return cls(env_id=env_id, **{**resolved, **cls.derived(name, resolved, values)})

    @classmethod
    def derived(cls, preset: str, resolved: Mapping[str, Any], given: Mapping[str, Any]) -> dict[str, Any]:
        """Fields whose preset follows other fields' resolved values (none here; DQN's target sync)."""
        return {}

    @classmethod
    def from_saved(cls, saved: Mapping[str, Any]) -> "TrainConfig":
        """The Config of a saved ``config.json`` or checkpoint config, older forms included (module docstring)."""
        unknown = sorted(set(saved) - set(cls.field_names()))
        if unknown:
            raise ValueError(f"the saved config has fields this {cls.__name__} does not know: {unknown}")
        return cls(**{**cls.legacy, **saved})

    @classmethod
    def env_defaults(cls, saved: Mapping[str, Any]) -> dict[str, Any]:
        """What ``langgoal-train`` uses on the saved config's env for its learner and teachers when no flag is given.

        A field that follows others (:attr:`derived_from`) follows the saved config's own values: on ViZDoom
        a target sync of 500 updates at the run's own ``train_every`` is the default, not a change.
        """
        base = {"algo": saved["algo"], "teachers": saved.get("teachers")}
        defaults = asdict(cls.for_env(saved["env_id"], **base))
        inputs = {k: saved[k] for deps in cls.derived_from.values() for k in deps if k in saved}
        if inputs:
            own = asdict(cls.for_env(saved["env_id"], **base, **inputs))
            defaults.update({k: own[k] for k in cls.derived_from})
        return defaults

    @classmethod
    def settings(cls) -> tuple[str, ...]:
        """The fields that are the agent's settings (``hp(setting=True)``)."""
        return tuple(f.name for f in fields(cls) if f.metadata.get("setting", True))

    @classmethod
    def in_name(cls) -> dict[str, str]:
        """Settings that go into an entry's name when changed, with their words (``hp(in_name=...)``)."""
        return {f.name: f.metadata["in_name"] for f in fields(cls) if f.metadata.get("in_name")}


@dataclass
class AdviceConfig(TrainConfig):
    """A run of a learner that learns from advice: its budget and how much each teacher says."""

    advice_fraction: float = hp(1.0, "advice only in this first fraction of frames (1.0, 0.1, 0.01)", check=unit_interval,
                                setting=False)
    # Section 3 makes "each different description of the goal" its own teacher: KGW-Compose needs that
    # (teacher_k=0), since one episode there fits ~7 descriptions and one of them alone was too little (measured).
    teacher_k: int = hp(1, "advice per episode from each teacher of achieved goals, 0 = all; KGW-Compose uses 0",
                        check=non_negative_int)
    discouraging_k: int = hp(1, "advice per episode from the discouraging teacher, 0 = all", check=non_negative_int)


#: Appendix E's ViZDoom DQN settings, shared by both modes: Adam 1e-4, epsilon 1.0 -> 0.01 over 10k frames,
#: learning from frame 1,000, 16 parallel envs (the paper's 16 threads). A minibatch is one run of 32 consecutive
#: frames (appendix E samples "the start of a random episode and select[s] 32 consecutive frames"; its 16 threads
#: each stepped on such a batch), so an update costs 32 frames of work: 8 per frame played at every-4, 2 at
#: every-16. Gamma is not given for ViZDoom: 0.99 is Arnold's default (the DQN code the paper built on) and
#: Chaplot et al.'s. Frames are shrunk to :data:`DOOM_FRAME` in the agent (measured; :func:`default_frame`).
DOOM_DQN: dict[str, Any] = dict(learning_rate=1e-4, gamma=0.99, eps_start=1.0, eps_end=0.01, eps_frames=10_000,
                                learning_starts=1_000, num_envs=16, batch_size=1, sequence_length=32)


@dataclass
class DQNConfig(AdviceConfig):
    """Hyperparameters of an ACTRCE-DQN / DQN run (defaults: KrazyGrid, within appendix E's ranges where it gives them).

    :attr:`presets` hold what appendix E sets differently for ViZDoom: the buffer is 10k transitions on
    easy and 20k on hard, with one update every 4 / 16 frames; the target net is copied every
    :data:`DOOM_TARGET_SYNC_UPDATES` updates.
    """

    learner: ClassVar[str] = "dqn"
    legacy: ClassVar[Mapping[str, Any]] = {**TrainConfig.legacy, "precision": "float32"}  # runs before the field
    presets: ClassVar[Mapping[str, Mapping[str, Any]]] = {
        "kgw": {},
        "doom-easy": {**DOOM_DQN, "buffer_size": 10_000, "train_every": 4},
        "doom-hard": {**DOOM_DQN, "buffer_size": 20_000, "train_every": 16},
    }
    derived_from: ClassVar[Mapping[str, tuple[str, ...]]] = {"target_sync_frames": ("train_every",)}

    algo: str = hp("actrce", "the learner or a run label (algorithms.resolve); default ACTRCE-DQN", cli=False,
                   setting=False)
    learning_rate: float = hp(1e-3, "Adam's learning rate (appendix E range {3e-4, 1e-3, 3e-3})", check=positive)
    gamma: float = hp(0.9, "discount; not given for KGW: 0.99 left action gaps of ~1% that the net could not resolve "
                           "(measured)", check=unit_interval)
    num_envs: int = hp(16, "parallel sub-envs of the batched env", check=positive_int)
    buffer_size: int = hp(100_000, "replay transitions, advice copies included", check=positive_int)
    batch_size: int = hp(64, "transitions, or sequences on the recurrent Doom net", check=positive_int)
    sequence_length: int = hp(32, "consecutive frames per sequence of the recurrent Doom net's minibatch (appendix E)",
                              check=positive_int)
    train_every: int = hp(16, "frames per gradient step (one step per batched env step)", check=positive_int,
                          in_name="update every {}")
    target_sync_frames: int = hp(8_000, f"frames between target-net copies; Doom: {DOOM_TARGET_SYNC_UPDATES} updates' "
                                        "worth of frames at the run's train_every", check=positive_int)
    learning_starts: int = hp(1_000, "frames before the first gradient step (appendix E)", check=non_negative_int)
    eps_start: float = hp(1.0, "epsilon-greedy's first epsilon", check=unit_interval)
    eps_end: float = hp(0.01, "epsilon after eps_frames", check=unit_interval)
    eps_frames: int = hp(10_000, "frames of the linear epsilon decay", check=positive_int)
    threads: int = hp(2, "torch threads: 2 measured faster than 1 (875 vs 659 frames/s, bench.py); the reproduction runs "
                         "used 1", check=positive_int, setting=False)
    # float32 by default until bfloat16's effect on learning is measured (issue 26: two seeds, 200k frames); not an
    # agent setting: a resumed run may take another on another machine (counters["precision"] records each segment's)
    precision: str = hp("float32", "arithmetic of the gradient step: float32; bfloat16 (autocast forward and backward, "
                                   "float32 weights, optimizer and loss; fast only where the CPU has bfloat16 "
                                   "arithmetic, AVX-512 BF16 or AMX); auto = bfloat16 where a probe at the start of "
                                   "each run segment times it faster, else float32", choices=PRECISIONS, setting=False)
    stored_copies: str = hp("all", "replay copies of each episode: all (the played one and the advice) or advice "
                                   "(Algorithm 1: the advice copies only)", choices=STORED_COPIES,
                            in_name="no played copy")  # the words of its one non-default value, advice
    # The paper does not say; Arnold's replay marks every episode end final (ViZDoom's is_episode_finished(), timeouts
    # included). Issue 27: with bootstrapped timeouts, turning in place until T is never worth less than the value the
    # net guesses for the next state, while walking into a wrong object is a terminal 0
    timeouts: str = hp("bootstrap", "the step limit T in the targets: bootstrap (Gymnasium's truncation, the step "
                                    "after T has a value; the last step is not trained on) or terminal (a timed-out "
                                    "episode's last step is a terminal 0, as in Arnold's DQN)", choices=TIMEOUTS,
                       in_name="time-outs terminal")  # the words of its one non-default value, terminal
    # Appendix E: the sequential minibatch "allows us to perform n-step Q learning as outlined in [A3C]", no n given
    # (Arnold's recurrent DQN, which the paper built on, is one-step); the recurrent Doom net only, whose minibatch is
    # a run of consecutive frames
    n_step: int = hp(1, "n-step returns (1 = one-step targets; appendix E allows n-step, gives no n); > 1: the discounted rewards of up to n "
                        "steps, bootstrapped after them, cut at the episode's end and the sequence's (Doom nets only)",
                     check=positive_int, in_name="{}-step returns")

    def validate(self) -> None:
        if self.sequence_length < 2:
            raise ValueError(f"sequence_length={self.sequence_length!r}; it must be >= 2 (the last frame only bootstraps)")
        if self.n_step > 1:
            if not family_facts(self.env_id).first_person:
                raise ValueError(f"n_step={self.n_step!r} on {self.env_id}: n-step returns need the recurrent Doom net's "
                                 "runs of consecutive frames; this env's net learns from single transitions (n_step 1)")
            if self.n_step >= self.sequence_length:
                raise ValueError(f"n_step={self.n_step!r} with sequence_length={self.sequence_length!r}: n must be "
                                 "shorter than the sequence (its last frame only bootstraps)")
        if self.stored_copies == "advice" and (self.teachers == algorithms.NO_TEACHERS or self.advice_fraction < 1.0):
            raise ValueError(f"stored_copies='advice' with algo={self.label!r} and advice_fraction="
                             f"{self.advice_fraction!r} would store nothing where no advice is given; it needs a "
                             "teacher group and advice_fraction 1")

    @classmethod
    def derived(cls, preset: str, resolved: Mapping[str, Any], given: Mapping[str, Any]) -> dict[str, Any]:
        """On ViZDoom ``target_sync_frames`` is :data:`DOOM_TARGET_SYNC_UPDATES` updates at the resolved ``train_every``."""
        if preset in DOOM_PRESETS and "target_sync_frames" not in given:
            return {"target_sync_frames": DOOM_TARGET_SYNC_UPDATES * resolved.get("train_every", cls.train_every)}
        return {}


@dataclass
class A3CConfig(TrainConfig):
    """Hyperparameters of a GA-A3C run (defaults: Chaplot et al.'s; :mod:`langgoal_baselines.a3c` gives the choices)."""

    learner: ClassVar[str] = "a3c"

    workers: int = hp(help="Hogwild worker processes, one compute thread each; default: the CPU count",
                      factory=lambda: os.cpu_count() or 1, check=positive_int, setting=False)
    optimizer: str = hp("sgd", "sgd (Chaplot et al.'s code) or adam (shared state; killed the Doom net at 1e-3, README)",
                        choices=OPTIMIZERS, in_name="{}")
    gae_tau: float = hp(1.0, "GAE's lambda (1.0: the n-step return's advantage)", check=unit_interval)
    rollout: int = hp(20, "steps per update (fewer where an episode ends)", check=positive_int)
    entropy_coef: float = hp(0.01, "weight of the policy's entropy bonus", check=non_negative)
    value_coef: float = hp(0.5, "weight of the summed squared value error (their code: 0.25)", check=non_negative)
    grad_clip: float = hp(40.0, "gradient-norm clip", check=positive)
    learn: bool = hp(True, "False: act and count frames only (the speed bench's loop without learning)", cli=False,
                     setting=False)


# ------------------------------------------------------------------ flags
def _default_of(f: Field) -> Any:
    return f.default_factory() if f.default_factory is not MISSING else f.default


def flag_help(cls: type[TrainConfig], f: Field) -> str:
    """A field's ``--help``: its text, its default and what the presets set differently."""
    text, default = f.metadata.get("help", ""), _default_of(f)
    if f.name == "frame" or f.default_factory is not MISSING:
        return text  # the text says the default: it depends on the env or the machine
    presets = [f"{name} {values[f.name]}" for name, values in cls.presets.items()
               if f.name in values and values[f.name] != default]
    shown = "''" if default == "" else default
    return f"{text} (default {shown}{'; ' + ', '.join(presets) if presets else ''})"


def add_flags(parser: argparse.ArgumentParser, cls: type[TrainConfig]) -> None:
    """One flag per field of ``cls`` that has one; a flag not given is absent from the parsed namespace
    (``argparse.SUPPRESS``), so the env's preset or the default applies (:func:`given`)."""
    for f in fields(cls):
        if not f.metadata.get("cli", True):
            continue
        default = _default_of(f)
        kind = str if default is None else type(default)
        flag = f.metadata.get("flag") or "--" + f.name.replace("_", "-")
        choices = f.metadata.get("choices")
        metavar = None if choices else flag[2:].upper().replace("-", "_")  # --frames FRAMES, not TOTAL_FRAMES
        parser.add_argument(flag, dest=f.name, metavar=metavar, type=kind, default=argparse.SUPPRESS, choices=choices,
                            help=flag_help(cls, f).replace("%", "%%"))  # argparse formats help with %


def given(args: argparse.Namespace, cls: type[TrainConfig]) -> dict[str, Any]:
    """The fields of ``cls`` that the parsed command line gave."""
    return {name: getattr(args, name) for name in cls.field_names() if hasattr(args, name)}
