"""The board's files: reading only regular files, within a size bound, and writing atomically.

Every file the leaderboard stores (a submission, a verification record, a submission
written by ``langgoal evaluate --out``) is written by :func:`atomic_write`: into a
temporary file in the same folder, flushed and ``fsync``-ed, then renamed into place
(``os.link`` when the name must not exist yet, so an entry is never replaced), and the
folder ``fsync``-ed. A write that fails on a full disk or a file-size limit removes its
temporary file and leaves nothing under the final name, so one failed ``submit`` cannot
block every later one with a truncated entry.

:func:`read_regular` opens without blocking and refuses anything but a regular file,
so a FIFO (which would wait forever for a writer), a device or a folder passed as a
submission is named and refused at once.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from pathlib import Path

#: What a file that is not a regular one is, by its type bits (for the error message).
_KINDS = {stat.S_IFIFO: "a FIFO (named pipe)", stat.S_IFCHR: "a character device", stat.S_IFBLK: "a block device",
          stat.S_IFDIR: "a folder", stat.S_IFSOCK: "a socket"}


class NotAFileError(ValueError):
    """A path that is not a regular file, or one past the size bound; the message names it and what it is."""


def read_regular(path: str | Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, refusing other kinds of file and files over ``limit`` bytes.

    The file is opened with ``O_NONBLOCK``, so opening a FIFO returns at once (and is then refused)
    instead of waiting for a writer; the size is checked on the open descriptor and the read is
    bounded too, so a file that grows meanwhile is still refused.
    """
    p = Path(path)
    fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        info = os.fstat(fd)
    except BaseException:
        os.close(fd)
        raise
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        kind = _KINDS.get(stat.S_IFMT(info.st_mode), "not a regular file")
        raise NotAFileError(f"{p} is {kind}, not a regular file; give the path of a file")
    with os.fdopen(fd, "rb") as fh:
        if info.st_size > limit:
            raise NotAFileError(f"{p} is {info.st_size:,} bytes; the limit is {limit:,}")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise NotAFileError(f"{p} grew past {limit:,} bytes while it was read")
    return data


def atomic_write(path: str | Path, data: bytes, *, replace: bool) -> Path:
    """Write ``data`` to ``path`` whole or not at all; ``replace=False`` refuses an existing ``path``.

    Raises ``FileExistsError`` (``replace=False`` and the name is taken) or ``OSError`` with the
    path and the cause (e.g. ``ENOSPC``); either way nothing is left behind.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp: Path | None = None
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        tmp = Path(tmp_name)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if replace:
            os.replace(tmp, p)
        else:
            _link_new(tmp, p)
    except BaseException as err:
        if tmp is not None:
            with contextlib.suppress(OSError):
                tmp.unlink()
        if isinstance(err, OSError) and not isinstance(err, FileExistsError) and err.errno is not None:
            raise OSError(err.errno, f"could not write {p}: {os.strerror(err.errno)}; nothing was written "
                                     "(free some space, or lift the file-size limit, and run it again)") from None
        raise
    _sync_folder(p.parent)
    return p


def _link_new(tmp: Path, target: Path) -> None:
    """Give ``tmp`` the name ``target`` only if that name is free (atomically where the file system links)."""
    try:
        os.link(tmp, target)  # fails with FileExistsError rather than replace, even in a race
    except OSError as err:
        if err.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
            raise
        # no hard links here (some FUSE and FAT file systems): the board's lock keeps this check and rename together
        if target.exists():
            raise FileExistsError(errno.EEXIST, f"{target} exists", str(target)) from None
        os.replace(tmp, target)
        return
    tmp.unlink()


def _sync_folder(folder: Path) -> None:
    """``fsync`` a folder so a rename in it survives a crash (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems refuse fsync on a folder; the data itself was synced
    finally:
        os.close(fd)
