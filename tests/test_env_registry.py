"""One place decides an env id's family (langgoal_envs.family), and the env layers never import the evaluation."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import gymnasium as gym
import pytest

import langgoal_envs
from langgoal_envs import env_registry

PACKAGE = Path(langgoal_envs.__file__).parent


@pytest.mark.parametrize("env_id", langgoal_envs.env_ids())
def test_every_registered_env_has_the_family_that_holds_it(env_id):
    fam = langgoal_envs.family(env_id)
    assert env_id in langgoal_envs.FAMILIES[fam][0]


def test_an_id_registered_elsewhere_with_a_langgoal_env_has_its_family():
    gym.register("MyRoom-v0", entry_point="langgoal_envs.doom.env:DoomRoomEnv", kwargs={"mode": "hard"})
    try:
        assert langgoal_envs.family("MyRoom-v0") == "doom"
    finally:
        del gym.registry["MyRoom-v0"]
    with pytest.raises(ValueError, match=r"'CartPole-v1' is not a LangGoal env \(its entry point is .*cartpole"):
        langgoal_envs.family("CartPole-v1")
    with pytest.raises(ValueError, match=r"'LangGoal/KGW-Nothing-v0' is not a LangGoal env \(it is not registered\); "
                                         r"known: LangGoal/KGW-Single-v0"):
        langgoal_envs.family("LangGoal/KGW-Nothing-v0")
    with pytest.raises(ValueError, match=r"5 is not a LangGoal env"):
        langgoal_envs.family(5)



# ------------------------------------------------------------------ the registry's facts are the envs' own
#: One env of each (family, variant) pair and every KGW id: Doom envs each start an engine.
FACT_ENVS = [*langgoal_envs.KGW_ENVS, "LangGoal/Doom-Easy-v0", "LangGoal/Doom-Compose-v0"]


@pytest.mark.parametrize("env_id", FACT_ENVS)
def test_the_facts_of_an_id_are_what_its_env_does(env_id):
    entry = env_registry.entry_of(env_id)
    assert entry.family is env_registry.family_of(env_id) and entry.variant is env_registry.variant_of(env_id)
    assert dict(entry.kwargs) == gym.spec(env_id).kwargs and entry.family.name == langgoal_envs.family(env_id)
    env = gym.make(env_id)
    try:
        base, facts = env.unwrapped, entry.variant
        assert base.variant == facts.name and base.max_steps == facts.max_steps
        assert env.action_space.n == facts.n_actions
        assert ("history" in env.observation_space.spaces) == facts.has_history
        assert (base.action_names[-1] == "flag") == facts.has_flag
        assert (env.observation_space["image"].shape[-1] == 3) == entry.family.first_person  # an RGB view, not the grid
        assert (getattr(base, "hud", None) is not None) == facts.hud
        assert (" and " in " ".join(base.language.goal_space)) == facts.compositional
        assert base.language is env_registry.language_of(env_id)
    finally:
        env.close()


@pytest.mark.parametrize("fam", env_registry.FAMILIES.values(), ids=list(env_registry.FAMILIES))
def test_the_envs_default_variant_is_the_familys(fam):
    from gymnasium.envs.registration import load_env_creator

    params = [inspect.signature(load_env_creator(e)).parameters for e in (fam.entry_point, fam.vector_entry_point)]
    assert params[0]["variant"].default == fam.default_variant
    # the batched env has the same default, or hands its kwargs on to the env
    assert params[1]["variant"].default == fam.default_variant if "variant" in params[1] else "kwargs" in params[1]


def test_the_kgw_termination_table_is_appendix_as_rule():
    from langgoal_envs.kgw import rules

    codes = range(rules.N_CODES)
    goals = [bin(m & rules.GOAL_BITS).count("1") for m in codes]
    # single: any goal or lava ends the episode; compose: any lava, or two different goals
    assert rules.TERMINATES["single"].tolist() == [m & (rules.GOAL_BITS | rules.LAVA_BITS) != 0 for m in codes]
    assert rules.TERMINATES["compose"].tolist() == [(m & rules.LAVA_BITS) != 0 or g >= 2 for m, g in zip(codes, goals)]
    assert rules.MAX_STEPS == {"single": 25, "compose": 50} and rules.N_ACTIONS == {"single": 4, "compose": 5}


def test_an_id_registered_elsewhere_has_its_variant_facts():
    gym.register("MyComposeRoom-v0", entry_point="langgoal_envs.doom.env:DoomRoomEnv", kwargs={"variant": "compose"})
    gym.register("MyGrid-v0", entry_point="langgoal_envs.kgw.env:KrazyGridEnv", kwargs={"n_lava": 4})
    try:
        assert env_registry.variant_of("MyComposeRoom-v0") is env_registry.DOOM.variants["compose"]
        assert env_registry.entry_of("MyGrid-v0").variant is env_registry.KGW.variants["single"]
        assert env_registry.entry_of("MyGrid-v0").kwargs == {"n_lava": 4}
    finally:
        del gym.registry["MyComposeRoom-v0"], gym.registry["MyGrid-v0"]


def test_unknown_names_are_clear_errors():
    with pytest.raises(ValueError, match=r"unknown KGW variant 'maze'; choose 'single' or 'compose'"):
        env_registry.KGW.variant("maze")
    with pytest.raises(ValueError, match=r"unknown Doom variant \['x'\]; choose 'single' or 'compose'"):
        env_registry.DOOM.variant(["x"])
    with pytest.raises(ValueError, match=r"unknown env family 'atari'; choose one of kgw, doom"):
        env_registry.family_ids("atari")
    with pytest.raises(ValueError, match=r"0 KGW variants have \{'has_flag': True, 'has_history': False\}"):
        env_registry.KGW.variant_with(has_flag=True, has_history=False)


def test_the_views_of_the_registry_keep_their_shapes():
    assert langgoal_envs.KGW_ENVS is langgoal_envs.FAMILIES["kgw"][0] and langgoal_envs.DOOM_ENVS is langgoal_envs.FAMILIES["doom"][0]
    assert set(env_registry.ENVS) == {*langgoal_envs.KGW_ENVS, *langgoal_envs.DOOM_ENVS} <= set(langgoal_envs.env_ids())
    assert langgoal_envs.DOOM_ENVS["LangGoal/Doom-Easy-v0"] == {"mode": "easy"}  # registered kwargs unchanged
    with pytest.raises(AttributeError):
        env_registry.KGW.variants["single"].max_steps = 3  # frozen facts
    with pytest.raises(TypeError):
        env_registry.KGW.variants["maze"] = env_registry.KGW.variants["single"]  # type: ignore[index]


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_the_env_layers_import_nothing_of_the_evaluation():
    # The evaluation (protocol, runner, leaderboard) sits above the envs, teachers and agents: nothing imports upward.
    lower = [*PACKAGE.glob("kgw/*.py"), *PACKAGE.glob("doom/*.py"), *PACKAGE.glob("language/*.py"),
             *(PACKAGE / f for f in ("__init__.py", "agents.py", "teachers.py", "relabel.py", "play.py", "window.py",
                                     "extras.py"))]
    upward = {str(p.relative_to(PACKAGE)): sorted(m for m in _imports(p) if m.startswith("langgoal_envs.evaluation"))
              for p in lower}
    assert {p: m for p, m in upward.items() if m} == {}


# ------------------------------------------------------------------ no family or variant name compared outside the registry
BASELINES = PACKAGE.parent / "baselines" / "langgoal_baselines"
#: Every family and variant name: comparing one of them outside langgoal_envs.env_registry is branching on a string.
NAMES = frozenset(env_registry.FAMILIES) | {v for fam in env_registry.FAMILIES.values() for v in fam.variants}


def _named(node: ast.AST) -> list[str]:
    """The family/variant names a compared operand spells: a literal, or literals in a tuple/list/set/dict's keys."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value] if node.value in NAMES else []
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return [n for e in node.elts for n in _named(e)]
    if isinstance(node, ast.Dict):
        return [n for k in node.keys if k is not None for n in _named(k)]
    if isinstance(node, ast.JoinedStr):  # f"{x}" is not a name; f"doom" is
        return [n for v in node.values for n in _named(v)]
    return []


def _pattern_names(pattern: ast.pattern) -> list[str]:
    if isinstance(pattern, ast.MatchValue):
        return _named(pattern.value)
    return [n for child in ast.iter_child_nodes(pattern) if isinstance(child, ast.pattern) for n in _pattern_names(child)]


def name_comparisons(source: str, filename: str = "<source>") -> list[str]:
    """``filename:line: code`` of every comparison of a family or variant name in ``source``.

    Counted: ``==``/``!=``/``is``/``in`` (and their negations) with a name as one operand (also inside a
    tuple/list/set or a dict's keys), ``match``/``case`` on one, and ``str.startswith``/``endswith`` of one.
    """
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        names: list[str] = []
        if isinstance(node, ast.Compare):
            names = [n for operand in (node.left, *node.comparators) for n in _named(operand)]
        elif isinstance(node, ast.match_case):
            names = _pattern_names(node.pattern)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr in ("startswith", "endswith")):
            names = [n for a in node.args for n in _named(a)]
        if names:
            line = node.pattern.lineno if isinstance(node, ast.match_case) else node.lineno
            found.append(f"{filename}:{line}: {sorted(set(names))}")
    return found


def package_sources() -> list[Path]:
    """Every module of both packages, except the registry itself."""
    registry_file = Path(env_registry.__file__).resolve()
    files = [*sorted(PACKAGE.rglob("*.py")), *sorted(BASELINES.rglob("*.py"))]
    return [p for p in files if p.resolve() != registry_file]


@pytest.mark.parametrize("snippet", [
    'x == "kgw"', '"compose" != variant', 'v in ("single", "compose")', 'v not in ["doom"]', 'v is "single"',
    'd == {"kgw": 1000, "doom": 500}', 'preset.startswith("doom")', 'name.endswith(("x", "compose"))',
    'match fam:\n    case "doom":\n        pass', 'match fam:\n    case "a" | "kgw":\n        pass',
    'a < b == "single"',
])
def test_the_check_finds_every_form_of_comparison(snippet):
    assert len(name_comparisons(snippet)) == 1


@pytest.mark.parametrize("snippet", [
    'op != "or"', 'x = {"kgw": 1}', 'f(family="doom")', 'LEGEND["kgw"]', 'name == family.name',
    'v in fam.variants', 'match fam:\n    case Family(name=n):\n        pass', '"doom-easy" == p',
])
def test_the_check_leaves_names_used_as_data(snippet):
    assert name_comparisons(snippet) == []


def test_no_module_compares_a_family_or_variant_name_outside_the_registry():
    # The envs, experts, nets, protocol, bench and CLIs read the registry's facts instead (module doc of
    # langgoal_envs.env_registry); a name may be data (a dict key, a CLI choice, a label written), not a branch.
    sources = package_sources()
    assert len(sources) > 50 and any(p.parent == BASELINES for p in sources)
    found = [c for p in sources for c in name_comparisons(p.read_text(encoding="utf-8"), str(p.relative_to(PACKAGE.parent)))]
    assert found == []
