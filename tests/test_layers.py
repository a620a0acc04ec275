"""The package's layers, read from the source with ``ast``: nothing imports upward.

From the bottom: the envs, languages, teachers and agents (everything of ``langgoal_envs``
outside the two folders below); the protocol layer, ``langgoal_envs.evaluation`` (episodes,
runner, submission format, names); the leaderboard, ``langgoal_envs.leaderboard`` (store,
records, page). A module may import its own layer and those below it, never one above:
the protocol layer imports nothing of the page. Every import counts, a lazy one inside a
function too, and relative imports are resolved. (``langgoal_envs/cli.py`` dispatches its
sub-commands by module name strings, which are not imports.)
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import langgoal_envs

PACKAGE = Path(langgoal_envs.__file__).parent
#: Layer rank of a module by its package, bottom (0) to top; anything else of langgoal_envs is 0.
LAYERS = {"langgoal_envs.evaluation": 1, "langgoal_envs.leaderboard": 2}


def module_name(path: Path) -> str:
    """``langgoal_envs/leaderboard/site.py`` -> ``langgoal_envs.leaderboard.site`` (a package is its folder)."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every module name ``source`` (the code of ``module``) imports, anywhere in it.

    ``from X import y`` counts as ``X`` and ``X.y`` (``y`` may be a module: ``from langgoal_envs
    import leaderboard``); a relative import is resolved against ``module``.
    """
    here = module.split(".") if is_package else module.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = here[: len(here) - node.level + 1] if node.level else []
            target = ".".join([*base, *([node.module] if node.module else [])])
            out.add(target)
            out |= {f"{target}.{alias.name}" for alias in node.names if alias.name != "*"}
    return out


def layer(module: str) -> int:
    """The layer of a ``langgoal_envs`` module (see :data:`LAYERS`)."""
    return max((rank for pkg, rank in LAYERS.items() if module == pkg or module.startswith(pkg + ".")), default=0)


def upward_imports(source: str, module: str, is_package: bool = False) -> list[str]:
    """The ``langgoal_envs`` modules that ``source`` imports from a layer above ``module``'s."""
    return sorted(m for m in imported(source, module, is_package)
                  if m.startswith("langgoal_envs") and layer(m) > layer(module))


def test_the_check_sees_every_form_of_an_upward_import():
    # Each of these, written in the protocol layer, is an import of the page; the check must see it.
    sources = ["from langgoal_envs.leaderboard import site",
               "import langgoal_envs.leaderboard.board",
               "from langgoal_envs import leaderboard",
               "from ..leaderboard import display",
               "from ..leaderboard.display import frames",
               "def build():\n    from langgoal_envs.leaderboard.site import build\n    return build"]
    for source in sources:
        assert upward_imports(source, "langgoal_envs.evaluation.runner"), source
    assert upward_imports("from .evaluation import runner", "langgoal_envs", is_package=True) == [
        "langgoal_envs.evaluation", "langgoal_envs.evaluation.runner"]
    # Downward and sideways imports are allowed.
    assert upward_imports("from langgoal_envs.evaluation import protocol\nfrom . import display",
                          "langgoal_envs.leaderboard.site") == []
    assert upward_imports("from .protocol import suite\nimport langgoal_envs.kgw.env",
                          "langgoal_envs.evaluation.runner") == []


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_layer_above_its_own(path):
    module = module_name(path)
    assert upward_imports(path.read_text(encoding="utf-8"), module, path.name == "__init__.py") == [], \
        f"{path.relative_to(PACKAGE)} (layer {layer(module)}) imports upward"


def test_the_layers_hold_what_they_say():
    # The page's modules are the leaderboard's, the protocol's stay below it (a moved module fails here first).
    names = {module_name(p) for p in PACKAGE.rglob("*.py")}
    page = {"board", "breakdown", "cli", "curves", "display", "fresh", "lock", "paper", "picture_cache", "plots",
            "records", "review", "site", "suite_agents"}
    protocol = {"agent_process", "cli", "files", "metrics", "names", "protocol", "ray_backend", "runner", "sandbox",
                "submission"}
    assert {n.split(".")[-1] for n in names if layer(n) == 2} - {"leaderboard"} == page
    assert {n.split(".")[-1] for n in names if layer(n) == 1} - {"evaluation"} == protocol
