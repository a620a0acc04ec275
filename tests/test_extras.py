"""Install advice for optional extras names a command that works for this copy (a checkout is not PyPI)."""

from __future__ import annotations

import shutil
import subprocess
import sys

from langgoal_envs import extras


def test_a_checkout_is_told_to_install_from_itself():
    root = extras.checkout_root()
    assert root is not None and (root / "langgoal_envs" / "extras.py").exists()
    assert extras.install_command("doom") == f"pip install -e '{root}[doom]'"
    err = extras.missing_extra("leaderboard", "langgoal leaderboard build", ModuleNotFoundError("No module named 'rliable'"))
    assert "optional extra 'leaderboard' is needed for langgoal leaderboard build" in str(err) and f"'{root}[leaderboard]'" in str(err) and "rliable" in str(err)


def test_an_installed_copy_is_told_to_install_from_pypi(tmp_path):
    """A copy of the package outside any checkout (as a wheel installs it) suggests PyPI."""
    shutil.copytree(extras.PACKAGE_DIR, tmp_path / "langgoal_envs", ignore=shutil.ignore_patterns("__pycache__"))
    code = "from langgoal_envs import extras; print(extras.install_command('doom'))"
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert out.stdout.strip() == "pip install 'langgoal-envs[doom]'"


def test_the_leaderboard_without_its_extra_names_the_extra(tmp_path):
    """``langgoal leaderboard build`` where matplotlib cannot be imported says which extra to install, no traceback."""
    (tmp_path / "submissions").mkdir()
    code = ("import sys; sys.modules['matplotlib'] = None; sys.modules['rliable'] = None\n"
            "from langgoal_envs.leaderboard.cli import main; sys.exit(main(['build', '--root', sys.argv[1]]))")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out
    assert "optional extra 'leaderboard' is needed for langgoal leaderboard build" in out.stderr
    assert extras.install_command("leaderboard") in out.stderr and "Traceback" not in out.stderr
