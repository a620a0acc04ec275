"""Reading and writing agent files and training checkpoints: no code runs on load, writes are atomic.

Every ``.pt`` file the baselines read (a saved agent, a shipped checkpoint,
``--init-from``, ``--resume``, a submission's agents) goes through
:func:`load_checkpoint`. A pickle can name any Python callable, so
``torch.load(weights_only=False)`` on a crafted file runs its code before
anything can be checked. Here the file is loaded with ``weights_only=True``:
tensors and plain Python data only, plus numpy arrays and scalars (the
replay buffer of a DQN resume checkpoint), which numpy rebuilds from a dtype
and bytes without calling anything else. A file that names any other global
is refused before it is unpickled, with the globals it names.

Damaged files (empty, truncated by a kill mid-write, random bytes) raise
:class:`CheckpointError` naming the file and what to do, not a raw PyTorch
traceback. The files themselves are written by :func:`save_checkpoint`
through a temporary file and a rename, so a kill never leaves half a file.
"""

from __future__ import annotations

import os
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch

#: What every agent file and checkpoint holds (training checkpoints hold more).
REQUIRED_KEYS = ("metadata", "instructions", "model")

#: Globals a checkpoint may name besides torch's own tensor types: numpy's array and scalar
#: rebuilders (they take a dtype and raw bytes) and the dtype itself. Read off numpy rather than
#: spelled out, since numpy 2 moved them (``numpy._core``) and numpy 1 did not (``numpy.core``).
SAFE_GLOBALS: tuple[Any, ...] = (
    np.array(0).__reduce__()[0],  # numpy.(_)core.multiarray._reconstruct
    np.float32(0).__reduce__()[0],  # numpy.(_)core.multiarray.scalar
    np.ndarray,
    np.dtype,
    *{type(np.dtype(c)) for c in "?bBhHiIlLqQefdgFDGSUV"},  # numpy.dtypes.*DType
)

_SAFE_NAMES = frozenset(f"{g.__module__}.{g.__qualname__}" for g in SAFE_GLOBALS)

_DAMAGED_HINT = (
    "For --resume, start from an intact copy of the run's checkpoint.pt or begin a new run folder; "
    "for an agent, save or ship it again from its run (langgoal_baselines.agent.ship)."
)


class CheckpointError(ValueError):
    """A file that is not a loadable langgoal_baselines agent or checkpoint; the message names it and what to do."""


def _refuse(path: Path, why: str, hint: str = _DAMAGED_HINT) -> CheckpointError:
    return CheckpointError(f"cannot load {str(path)!r}: {why}. {hint}")


def unsafe_globals(path: str | Path) -> list[str]:
    """Python globals (``module.name``) the pickle in ``path`` names outside the allow-list; nothing is run."""
    from torch.serialization import get_unsafe_globals_in_checkpoint

    return sorted(set(get_unsafe_globals_in_checkpoint(str(path))) - _SAFE_NAMES)


def load_checkpoint(path: str | Path, required: Iterable[str] = REQUIRED_KEYS) -> dict[str, Any]:
    """Load an agent file or training checkpoint with ``weights_only=True`` (see the module docstring).

    Args:
        path: the ``.pt`` file.
        required: keys the loaded dict must have.

    Returns:
        The saved dict, tensors on the CPU.

    Raises:
        CheckpointError: the file is missing, empty, damaged or not a PyTorch file, names Python
            globals outside the allow-list (it would run code), or lacks ``required`` keys.
    """
    path = Path(path)
    if not path.is_file():
        raise _refuse(path, "no such file" if not path.exists() else "it is not a file",
                      "Check the path (a run folder's agent.pt or checkpoint.pt).")
    size = path.stat().st_size
    if size == 0:
        raise _refuse(path, "the file is empty (0 bytes)")
    if not zipfile.is_zipfile(path):
        raise _refuse(path, f"it is not a PyTorch file ({size:,} bytes, not the zip archive torch.save writes: "
                            "truncated, corrupted or some other file)")
    try:
        unsafe = unsafe_globals(path)
    except Exception as e:  # a zip whose pickle cannot even be scanned
        raise _refuse(path, f"its contents are damaged ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
    if unsafe:
        raise _refuse(path, f"it names Python objects that loading would have to run code for ({', '.join(unsafe)}), "
                            "which files written by langgoal_baselines never do (they hold tensors and plain data only)",
                      "Do not load it; if you wrote it yourself, save tensors and plain Python data instead.")
    try:
        with torch.serialization.safe_globals(list(SAFE_GLOBALS)):
            data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        first = str(e).splitlines()[0] if str(e) else ""
        raise _refuse(path, f"its contents are damaged ({type(e).__name__}: {first[:200]})") from None
    if not isinstance(data, dict):
        raise _refuse(path, f"it holds a {type(data).__name__}, not the dict of an agent or checkpoint",
                      "Load agent.pt or checkpoint.pt files written by langgoal_baselines.")
    missing = [k for k in required if k not in data]
    if missing:
        raise _refuse(path, f"it lacks {missing} (it has {sorted(data)[:10]}), so it is not a langgoal_baselines "
                            "agent or training checkpoint", "Load agent.pt or checkpoint.pt files written by langgoal_baselines.")
    return data


def save_checkpoint(obj: dict[str, Any], path: str | Path) -> Path:
    """``torch.save`` through a temporary file and an atomic rename: a kill leaves the old file or the new one."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)
    return path
