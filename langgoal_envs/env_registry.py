"""The env registry: every LangGoal env family, its variants and its registered ids, as data.

One place answers "what is this env?". A :class:`Family` (KrazyGrid ``kgw``, ViZDoom ``doom``)
holds its entry points and the facts the rest of the house acts on: whether its image is a
first-person view, whether each env holds an engine process, where its expert, language and bench
live, its name on the page. A :class:`Variant` holds the facts of one value of the envs'
``variant=`` argument within its family: actions, step limit T, what ends an episode, whether the
observation has a ``history``, whether there is a ``flag`` action, whether missions are
compositions. :data:`ENVS` maps every registered id to its family, variant and constructor
arguments.

The envs, the experts, the baselines' nets, the protocol, the bench and the CLIs read these facts
(:func:`family_of`, :func:`variant_of`, :func:`entry_of`); no module outside this one compares a
family or variant name (``tests/test_env_registry.py`` reads the sources to hold that). The names
themselves (``"kgw"``, ``"single"``) stay data: dict keys, CLI choices, labels written to files.

Adding a variant of a family: one :class:`Variant` in its family's ``variants``, its ids in
:data:`ENVS`, the split file ``data/splits/<family>-<variant>.json``; the env reads the new facts.
Adding a family: a :class:`Family` in :data:`FAMILIES` with its env, vector env, language,
expert and bench.

This module imports nothing of the envs (it is read by them): Gymnasium only, for an id
registered elsewhere with a LangGoal entry point.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from gymnasium.envs.registration import registry as gym_registry

__all__ = [
    "DEFAULT_FAMILY", "DOOM", "ENVS", "EnvEntry", "FAMILIES", "Family", "KGW", "Variant",
    "entry_of", "family_ids", "family_named", "family_of", "language_of", "register_envs", "variant_of",
]


@dataclass(frozen=True)
class Variant:
    """The facts of one env variant within its family (the value of the envs' ``variant=`` argument).

    ``name``: the argument's value and the suffix of its split file (``kgw-single.json``).
    ``n_actions``: size of the ``Discrete`` action space. ``max_steps``: the step limit T
    (``max_steps=None``). ``ends_after``: the episode terminates once this many different targets
    (KGW goals, Doom objects) have been reached (KGW: also on any lava). ``compositional``: missions
    join two instructions ("A and B"), so the grammar and the goal encoder are the compositional
    ones. ``has_history``: the observation carries ``"history"`` (what has been reached so far).
    ``has_flag``: the last action is ``flag`` (ends the episode when the mission then holds).
    ``hud``: the frame shows what has been reached (Doom's HUD; the envs' ``hud=None``).
    """

    name: str
    n_actions: int
    max_steps: int
    ends_after: int
    compositional: bool
    has_history: bool = False
    has_flag: bool = False
    hud: bool = False


@dataclass(frozen=True)
class Family:
    """An env family: its envs' entry points, its variants and the facts that differ between families.

    ``name``: the family's key (``langgoal_envs.family`` answers it; the suite name of the protocol
    and ``langgoal bench``). ``display_name``: how pages and messages write it. ``entry_point`` /
    ``vector_entry_point``: the env and batched env (``module:Class``). ``default_variant``: the
    envs' ``variant=`` default. ``first_person``: the image is a first-person RGB view, partially
    observed (the baselines read it with the recurrent, frame-shrinking net), not the whole symbolic
    grid. ``engine_process``: each env holds an engine process (a step costs the engine's time), so
    the protocol plays its episodes one by one over worker processes rather than in lockstep in one
    process. ``language``: ``module:function`` giving a variant's shared language object.
    ``expert``: module holding the family's one oracle class (with ``bind(env)`` and ``act(obs)``).
    ``bench``: ``module:function`` of ``langgoal bench <name>``. ``legend``: what ``langgoal play``'s
    picture shows. ``analyses_compositions``: the paper's embedding analysis (section 4.2.2) covers
    the compositions of the goal space (KGW); Doom's covers its 70 single-target instructions.
    """

    name: str
    display_name: str
    entry_point: str
    vector_entry_point: str
    variants: Mapping[str, Variant]
    first_person: bool
    engine_process: bool
    language: str
    expert: str
    bench: str
    legend: str
    analyses_compositions: bool
    default_variant: str = "single"

    def __post_init__(self) -> None:
        object.__setattr__(self, "variants", MappingProxyType(dict(self.variants)))
        if self.default_variant not in self.variants:
            raise ValueError(f"family {self.name!r}: default_variant {self.default_variant!r} is not one of {tuple(self.variants)}")

    def variant(self, name: Any) -> Variant:
        """The facts of variant ``name``; a ValueError naming the value and the allowed ones otherwise."""
        if isinstance(name, str) and name in self.variants:
            return self.variants[name]
        from langgoal_envs.language.base import brief_repr

        raise ValueError(f"unknown {self.display_name} variant {brief_repr(name)}; "
                         f"choose {' or '.join(repr(v) for v in self.variants)}")

    def variant_with(self, **facts: Any) -> Variant:
        """The one variant whose facts are ``facts`` (e.g. ``has_history=True``): what an observation tells of its env."""
        found = [v for v in self.variants.values() if all(getattr(v, k) == x for k, x in facts.items())]
        if len(found) != 1:
            raise ValueError(f"{len(found)} {self.display_name} variants have {facts}: {[v.name for v in found]}")
        return found[0]


def _variants(*variants: Variant) -> dict[str, Variant]:
    return {v.name: v for v in variants}


#: KrazyGrid World (appendix A): T 25 single / 50 compose; compose adds the history and the flag action.
KGW = Family(
    name="kgw", display_name="KGW",
    entry_point="langgoal_envs.kgw.env:KrazyGridEnv", vector_entry_point="langgoal_envs.kgw.vector:KrazyGridVectorEnv",
    variants=_variants(
        Variant("single", n_actions=4, max_steps=25, ends_after=1, compositional=False),
        Variant("compose", n_actions=5, max_steps=50, ends_after=2, compositional=True, has_history=True, has_flag=True),
    ),
    first_person=False, engine_process=False,
    language="langgoal_envs.kgw.language:kgw_language", expert="langgoal_envs.kgw.expert",
    bench="langgoal_envs.bench:main_kgw", legend="diamond = goal, striped square = lava, black disc = you",
    analyses_compositions=True,
)

#: ViZDoom rooms (appendix B): T 30 single (B.1); none given for compositions, doubled to 60 as KGW's 25 -> 50.
DOOM = Family(
    name="doom", display_name="Doom",
    entry_point="langgoal_envs.doom.env:DoomRoomEnv", vector_entry_point="langgoal_envs.doom.vector:DoomVectorEnv",
    variants=_variants(
        Variant("single", n_actions=3, max_steps=30, ends_after=1, compositional=False),
        Variant("compose", n_actions=3, max_steps=60, ends_after=2, compositional=True, hud=True),
    ),
    first_person=True, engine_process=True,
    language="langgoal_envs.doom.language:doom_language", expert="langgoal_envs.doom.expert",
    bench="langgoal_envs.doom.bench:main", legend="first person; Compose: HUD (bottom left) = objects reached",
    analyses_compositions=False,
)

#: Every family by name, in the order suites and pages list them.
FAMILIES: Mapping[str, Family] = MappingProxyType({f.name: f for f in (KGW, DOOM)})
#: The family a suite argument defaults to (``--env kgw``); its suite's reference entries carry the plain agent name.
DEFAULT_FAMILY: str = KGW.name


@dataclass(frozen=True)
class EnvEntry:
    """One registered id: its family, its variant and the constructor arguments it is registered with."""

    env_id: str
    family: Family
    variant: Variant
    kwargs: Mapping[str, Any] = field(default_factory=dict)


def _entries(fam: Family, ids: Mapping[str, Mapping[str, Any]]) -> dict[str, EnvEntry]:
    return {i: EnvEntry(i, fam, fam.variant(kw.get("variant", fam.default_variant)), MappingProxyType(dict(kw)))
            for i, kw in ids.items()}


#: Every LangGoal env id registered by ``import langgoal_envs``, with its family, variant and kwargs.
ENVS: Mapping[str, EnvEntry] = MappingProxyType({
    **_entries(KGW, {
        "LangGoal/KGW-Single-v0": {"variant": "single", "n_lava": 3},
        "LangGoal/KGW-Single-6Lava-v0": {"variant": "single", "n_lava": 6},
        "LangGoal/KGW-Compose-v0": {"variant": "compose", "n_lava": 3},
    }),
    **_entries(DOOM, {
        "LangGoal/Doom-Easy-v0": {"mode": "easy"},
        "LangGoal/Doom-Medium-v0": {"mode": "medium"},
        "LangGoal/Doom-Hard-v0": {"mode": "hard"},
        # 7 objects in a room of 1.5x the area (side 384 * sqrt(1.5) = 470).
        "LangGoal/Doom-Hard7-v0": {"mode": "hard", "n_objects": 7, "room_side": 470},
        "LangGoal/Doom-Compose-v0": {"mode": "easy", "variant": "compose"},
    }),
})


def family_ids(name: str) -> dict[str, dict]:
    """The ids this registry holds for family ``name``, each with (a copy of) its constructor arguments."""
    fam = family_named(name)
    return {i: dict(e.kwargs) for i, e in ENVS.items() if e.family is fam}


def family_named(name: Any) -> Family:
    """The family called ``name``; a ValueError naming the families otherwise."""
    if isinstance(name, str) and name in FAMILIES:
        return FAMILIES[name]
    raise ValueError(f"unknown env family {name!r}; choose one of {', '.join(FAMILIES)}")


def _langgoal_ids() -> tuple[str, ...]:
    return tuple(k for k in gym_registry if k.startswith("LangGoal/"))


def family_of(env_id: str) -> Family:
    """The family of a registered env id: the family whose env makes it, read from the id's entry point.

    So an id registered elsewhere with a LangGoal env (``register("MyRoom-v0",
    entry_point="langgoal_envs.doom.env:DoomRoomEnv", ...)``) has its family too.
    """
    spec = gym_registry.get(env_id) if isinstance(env_id, str) else None
    entry = spec.entry_point if spec is not None and isinstance(spec.entry_point, str) else ""
    for fam in FAMILIES.values():
        if entry == fam.entry_point or entry.startswith(fam.entry_point.partition(":")[0].rpartition(".")[0] + "."):
            return fam
    why = f"its entry point is {spec.entry_point!r}" if spec is not None else "it is not registered"
    raise ValueError(f"env id {env_id!r} is not a LangGoal env ({why}); known: {', '.join(_langgoal_ids())}")


def variant_of(env_id: str) -> Variant:
    """The variant facts of a registered env id: its registered ``variant`` kwarg, or its family's default."""
    fam = family_of(env_id)
    return fam.variant(gym_registry[env_id].kwargs.get("variant", fam.default_variant))


def entry_of(env_id: str) -> EnvEntry:
    """Family, variant and registered kwargs of a registered env id (also one registered elsewhere)."""
    if env_id in ENVS:
        return ENVS[env_id]
    fam = family_of(env_id)
    kwargs = gym_registry[env_id].kwargs
    return EnvEntry(env_id, fam, variant_of(env_id), MappingProxyType(dict(kwargs)))


def language_of(env_id: str) -> Any:
    """The shared language object of ``env_id``'s family and variant, got without making the env (a Doom env
    would start its engine): what the env's own ``language`` is."""
    import importlib

    module, _, function = family_of(env_id).language.partition(":")
    return getattr(importlib.import_module(module), function)(variant_of(env_id).name)


def register_envs() -> None:
    """Register every id of :data:`ENVS` with Gymnasium (its family's entry points; ids already there are kept)."""
    from gymnasium.envs.registration import register

    for env_id, e in ENVS.items():
        if env_id not in gym_registry:
            register(id=env_id, entry_point=e.family.entry_point, vector_entry_point=e.family.vector_entry_point,
                     kwargs=dict(e.kwargs))
