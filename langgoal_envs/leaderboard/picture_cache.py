"""The page's pictures, each drawn once for its inputs: a cache addressed by what is drawn.

A picture of :mod:`.plots` is a function of its arguments (plain numbers, names, styles) and
of the drawing code. :meth:`PictureCache.draw` hashes the two, the arguments with
:func:`digest` and the code as :func:`code_version` (the source of the drawing function's
module and matplotlib's version), and copies the PNG drawn earlier for that hash instead of
drawing it again. So a rebuild draws only the pictures whose inputs changed: adding an entry
redraws the pictures of its envs, a page built twice from the same files draws nothing the
second time, and a change to :mod:`.plots` redraws everything.

The cache is a folder of ``<hash>.png`` files (:func:`default_folder`: ``$LANGGOAL_CACHE_DIR``,
else ``$XDG_CACHE_HOME/langgoal`` or ``~/.cache/langgoal``, then ``pictures``), outside the
board: its files are not the board's, and a pull request that changes a board cannot change
them. Being addressed by content, one folder serves every board, temporary copies included.
Files are written whole (a temporary name, then a rename), so a build stopped halfway leaves
no half picture; :meth:`PictureCache.prune` keeps the :data:`KEEP` most recently used.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import struct
import sys
import tempfile
from collections.abc import Callable, Mapping
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

#: The environment variable naming the cache's parent folder; set to the empty string, no cache is used.
CACHE_ENV = "LANGGOAL_CACHE_DIR"
#: Pictures kept after a build (the most recently used): about eight boards' worth.
KEEP = 400


def default_folder() -> Path | None:
    """Where pictures are cached: ``$LANGGOAL_CACHE_DIR/pictures`` (None when it is set empty), else the user's cache."""
    if CACHE_ENV in os.environ:
        parent = os.environ[CACHE_ENV]
        return Path(parent) / "pictures" if parent else None
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "langgoal" / "pictures"


def digest(value: Any) -> str:
    """SHA-256 of ``value`` written out unambiguously: every type tagged, every length given.

    Takes None, bools, ints, floats (their exact bits), strings, numpy arrays (dtype, shape,
    bytes), sequences, mappings (in their order: a legend's order is drawn) and dataclasses.

    Raises:
        TypeError: anything else (a value the hash cannot see would let two pictures share one).
    """
    h = hashlib.sha256()
    _feed(h, value)
    return h.hexdigest()


def _feed(h: Any, value: Any) -> None:
    if value is None or isinstance(value, bool):
        h.update(b"N" if value is None else b"T" if value else b"F")
    elif isinstance(value, (int, np.integer)):
        text = str(int(value)).encode()
        h.update(b"i" + struct.pack(">I", len(text)) + text)
    elif isinstance(value, (float, np.floating)):
        h.update(b"f" + struct.pack(">d", float(value)))
    elif isinstance(value, str):
        raw = value.encode("utf-8", "surrogatepass")
        h.update(b"s" + struct.pack(">I", len(raw)) + raw)
    elif isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        h.update(b"a" + array.dtype.str.encode() + struct.pack(">I", array.ndim) + struct.pack(f">{array.ndim}Q", *array.shape))
        h.update(array.tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        _feed(h, type(value).__qualname__)
        _feed(h, {f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    elif isinstance(value, Mapping):
        h.update(b"m" + struct.pack(">I", len(value)))
        for k, v in value.items():
            _feed(h, k)
            _feed(h, v)
    elif isinstance(value, (list, tuple)):
        h.update(b"l" + struct.pack(">I", len(value)))
        for item in value:
            _feed(h, item)
    else:
        raise TypeError(f"cannot hash a {type(value).__name__} for the picture cache: {value!r:.80}")


@cache
def code_version(module: str) -> str:
    """SHA-256 of the drawing code: the source file of ``module`` and the matplotlib version that draws it."""
    import matplotlib

    source = Path(sys.modules[module].__file__).read_bytes()
    return hashlib.sha256(source + b"\0matplotlib " + matplotlib.__version__.encode()).hexdigest()


class PictureCache:
    """Draws pictures through the cache in ``folder`` (None: no cache, every picture drawn).

    ``drawn`` and ``reused`` name the pictures of this cache's builds (file names), in order.
    """

    def __init__(self, folder: str | Path | None) -> None:
        self.folder = Path(folder) if folder is not None else None
        self.drawn: list[str] = []
        self.reused: list[str] = []

    @classmethod
    def default(cls) -> PictureCache:
        """The cache in :func:`default_folder`."""
        return cls(default_folder())

    def key(self, function: Callable[..., Any], args: tuple[Any, ...]) -> str:
        """The hash a picture is cached under: the function, its module's code version, its arguments."""
        return digest((function.__module__, function.__qualname__, code_version(function.__module__), list(args)))

    def draw(self, path: Path, function: Callable[..., None], *args: Any) -> None:
        """``function(path, *args)``, or a copy of the PNG it drew earlier from the same arguments and code."""
        if self.folder is None:
            function(path, *args)
            self.drawn.append(path.name)
            return
        cached = self.folder / f"{self.key(function, args)}.png"
        if cached.is_file():
            try:
                shutil.copyfile(cached, path)
                os.utime(cached)  # recently used: kept by prune
            except FileNotFoundError:
                pass  # pruned by another build in between: draw it
            else:
                self.reused.append(path.name)
                return
        function(path, *args)
        self.drawn.append(path.name)
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".new-", suffix=".png", dir=self.folder)
        os.close(fd)
        try:
            shutil.copyfile(path, tmp)
            os.replace(tmp, cached)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def prune(self, keep: int = KEEP) -> int:
        """Remove all but the ``keep`` most recently used pictures; returns how many went."""
        if self.folder is None or not self.folder.is_dir():
            return 0
        files = sorted(self.folder.glob("*.png"), key=lambda p: p.stat().st_mtime, reverse=True)
        for old in files[keep:]:
            old.unlink(missing_ok=True)
        return max(len(files) - keep, 0)
