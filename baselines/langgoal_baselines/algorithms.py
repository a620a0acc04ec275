"""The algorithm registry: every learner ``langgoal-train`` can train, and how its runs are named.

An :class:`Algorithm` says where its :class:`~langgoal_baselines.config.TrainConfig` subclass and its
``train`` function live (as ``"module:attribute"``, imported when first used: building the command
line's flags imports no torch), its display name, and whether it learns from advice. The CLI
(:mod:`langgoal_baselines.cli`), the submissions (:mod:`langgoal_baselines.submit`), the shipped
agents' training facts and the bench read it; nothing else keeps a list of algorithms.

A run is a learner (``algo``: ``dqn``, ``a3c``, ...) and a teacher group (``teachers``: ``none`` or a
group of :data:`langgoal_envs.teachers.GROUPS`). Its *label* names both in one string: the learner's
name without teachers, ``{name}-{group}`` with them, except DQN's, which keep the names the runs
and entries had before the two were split (``actrce``, ``actrce-minus``, ``pessimistic``,
``actrce-seen``, ``knowledgeable``; ``dqn`` alone is DQN without advice). Every label is also accepted where an
``algo`` is (:func:`resolve`), so ``--algo actrce`` and a ``config.json`` holding ``"algo": "actrce"``
still mean DQN with the ACTRCE teachers. Agent files, run folders, submission files and
leaderboard entries carry the label.

Adding an algorithm: its own file (Config and ``train``) and one line in :data:`ALGORITHMS`, or
:func:`register` from outside the package (baselines/README.md, "Adding an algorithm").
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

#: Teachers of a run without advice.
NO_TEACHERS = "none"


def teacher_groups() -> tuple[str, ...]:
    """``none`` and every teacher group ``langgoal_envs.teachers`` defines (a group added there is a choice here)."""
    from langgoal_envs.teachers import GROUPS

    return (NO_TEACHERS, *GROUPS)


def load(ref: str) -> Any:
    """The object ``"package.module:attribute"`` names (imported now)."""
    module, _, attr = ref.partition(":")
    if not module or not attr:
        raise ValueError(f"{ref!r} is not 'module:attribute'")
    return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class Algorithm:
    """One learner of the registry.

    Attributes:
        name: what ``--algo`` and ``config.json`` call it (``dqn``).
        display: its name in leaderboard entries (``DQN``).
        config: ``"module:Class"`` of its :class:`~langgoal_baselines.config.TrainConfig` subclass (keep that
            module free of torch so that ``langgoal-train --help`` stays fast).
        train: ``"module:function"`` of ``train(cfg, run_dir, resume=False, progress=True, **options) -> summary``,
            which writes the run folder through :class:`~langgoal_baselines.run.Run` and ``agent.pt`` through
            :func:`~langgoal_baselines.agent.save_agent` (so ``load_agent`` and submissions read it).
        learns_from_advice: whether a teacher group can be given (its Config then derives from
            :class:`~langgoal_baselines.config.AdviceConfig`).
        labels: run labels of teacher groups that differ from ``{name}-{group}`` (DQN's older names).
        displays: entry names of teacher groups that differ from ``{display} + {group} teachers``.
        options: extra command-line flags, ``(flags, argparse keywords)``; their values reach ``train``
            as keywords (A3C's ``--ray``), so they choose how a run is carried out, not what it is.
    """

    name: str
    display: str
    config: str
    train: str
    learns_from_advice: bool = False
    labels: Mapping[str, str] = field(default_factory=dict)
    displays: Mapping[str, str] = field(default_factory=dict)
    options: tuple[tuple[tuple[str, ...], Mapping[str, Any]], ...] = ()

    def config_class(self) -> type:
        """The algorithm's Config class."""
        return load(self.config)

    def train_function(self) -> Any:
        """The algorithm's ``train`` (importing its module: torch for the built-in ones)."""
        return load(self.train)

    def label(self, teachers: str) -> str:
        """The run label of this learner with ``teachers`` (see the module docstring)."""
        if teachers == NO_TEACHERS:
            return self.name
        return self.labels.get(teachers, f"{self.name}-{teachers}")

    def display_name(self, teachers: str) -> str:
        """The leaderboard name of this learner with ``teachers``."""
        if teachers in self.displays:
            return self.displays[teachers]
        return self.display if teachers == NO_TEACHERS else f"{self.display} + {teachers} teachers"

    def option_names(self) -> tuple[str, ...]:
        """The ``train`` keywords of :attr:`options` (their argparse destinations)."""
        return tuple(kw.get("dest", flags[0].lstrip("-").replace("-", "_")) for flags, kw in self.options)


_DQN_GROUPS = ("actrce", "actrce-minus", "pessimistic", "actrce-seen", "knowledgeable")
_RAY_HELP = ("workers as Ray actors: on a Ray started here without ADDRESS, else on the cluster at ADDRESS (auto, "
             "HOST:6379, ray://HOST:10001); needs the ray extra. Default: local Hogwild processes")

#: The registry, by name. One line per algorithm.
ALGORITHMS: dict[str, Algorithm] = {a.name: a for a in (
    Algorithm("dqn", "DQN", "langgoal_baselines.config:DQNConfig", "langgoal_baselines.dqn:train", learns_from_advice=True,
              labels={g: g for g in _DQN_GROUPS},
              displays={"actrce": "ACTRCE-DQN", "actrce-minus": "ACTRCE-minus DQN", "pessimistic": "Pessimistic-DQN",
                        "actrce-seen": "ACTRCE-seen DQN", "knowledgeable": "Knowledgeable-DQN"}),
    Algorithm("a3c", "GA-A3C", "langgoal_baselines.config:A3CConfig", "langgoal_baselines.a3c:train",
              options=((("--ray",), dict(nargs="?", const="", default=None, metavar="ADDRESS", help=_RAY_HELP)),)),
)}


def labels() -> dict[str, tuple[Algorithm, str]]:
    """Every run label of every registered algorithm: ``label -> (algorithm, teachers)``."""
    out: dict[str, tuple[Algorithm, str]] = {}
    for algorithm in ALGORITHMS.values():
        for group in (teacher_groups() if algorithm.learns_from_advice else (NO_TEACHERS,)):
            out[algorithm.label(group)] = (algorithm, group)
    return out


def algo_choices() -> tuple[str, ...]:
    """What ``--algo`` takes: the learners' names, then the labels that also name teachers."""
    return (*ALGORITHMS, *(k for k in labels() if k not in ALGORITHMS))


def resolve(algo: str, teachers: str | None = None) -> tuple[Algorithm, str]:
    """``(algorithm, teachers)`` of an ``algo`` (a learner's name or a run label) and ``teachers`` (None: not given).

    A learner's name without ``teachers`` trains without advice; a label brings its own teachers, and
    ``teachers`` may only repeat them.

    Raises:
        ValueError: naming the unknown ``algo`` or ``teachers`` and the choices, or a contradiction
            (``algo='actrce'`` with ``teachers='pessimistic'``; teachers for a learner that takes no advice).
    """
    known = labels()
    if algo not in known:
        raise ValueError(f"algo={algo!r}; choose one of {algo_choices()}")
    algorithm, implied = known[algo]
    if teachers is None or teachers == implied:
        return algorithm, implied
    groups = teacher_groups()
    if teachers not in groups:
        raise ValueError(f"teachers={teachers!r}; choose one of {groups}")
    if algo != algorithm.name:
        raise ValueError(f"algo={algo!r} already names its teachers ({implied!r}); teachers={teachers!r} contradicts it: "
                         f"give algo={algorithm.name!r} with teachers={teachers!r}")
    if not algorithm.learns_from_advice:
        takers = [a.name for a in ALGORITHMS.values() if a.learns_from_advice]
        raise ValueError(f"algo={algorithm.name!r} learns from no advice, so teachers={teachers!r} would be ignored; "
                         f"give teachers='none', or an algorithm that learns from advice: {takers}")
    return algorithm, teachers


def run_label(config: Mapping[str, Any]) -> str:
    """The run label of a ``config.json``'s contents (older files: their ``algo`` is the label)."""
    algorithm, teachers = resolve(config["algo"], config.get("teachers"))
    return algorithm.label(teachers)


def register(algorithm: Algorithm) -> Algorithm:
    """Add ``algorithm`` to the registry (an algorithm outside this package, or a test's).

    Raises:
        ValueError: where its name or one of its labels is taken already.
    """
    taken = labels()
    mine = [algorithm.label(g) for g in (teacher_groups() if algorithm.learns_from_advice else (NO_TEACHERS,))]
    clash = sorted({algorithm.name, *mine} & set(taken))
    if algorithm.name in ALGORITHMS or clash:
        raise ValueError(f"algorithm {algorithm.name!r}: the names {clash} are taken (registered: {tuple(ALGORITHMS)})")
    ALGORITHMS[algorithm.name] = algorithm
    return algorithm


def unregister(name: str) -> None:
    """Remove algorithm ``name`` from the registry (the inverse of :func:`register`)."""
    if name not in ALGORITHMS:
        raise ValueError(f"no algorithm {name!r} is registered ({tuple(ALGORITHMS)})")
    del ALGORITHMS[name]
