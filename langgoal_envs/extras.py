"""Optional extras (``doom``, ``leaderboard``, ...): the install command that works for this copy of LangGoal.

``pip install 'langgoal-envs[doom]'`` installs from PyPI, which is wrong advice
for a source checkout (and for an editable install of one): there the extra
comes from the checkout's own ``pyproject.toml``.
"""

from __future__ import annotations

import shlex
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def checkout_root() -> Path | None:
    """The source checkout this package runs from (its folder holds our ``pyproject.toml``), or None."""
    pyproject = PACKAGE_DIR.parent / "pyproject.toml"
    try:
        if 'name = "langgoal-envs"' in pyproject.read_text(encoding="utf-8"):
            return PACKAGE_DIR.parent
    except OSError:
        pass
    return None


def install_command(extra: str) -> str:
    """The shell command that installs ``extra`` for this copy: ``pip install -e '/path[extra]'`` or from PyPI."""
    root = checkout_root()
    if root is not None:
        return f"pip install -e {shlex.quote(f'{root}[{extra}]')}"
    return f"pip install {shlex.quote(f'langgoal-envs[{extra}]')}"


def missing_extra(extra: str, what: str, err: BaseException) -> ImportError:
    """An ImportError that says what needs the extra and how to install it (raise it ``from err``)."""
    return ImportError(f"the optional extra {extra!r} is needed for {what}: {install_command(extra)} (import failed: {err})")
