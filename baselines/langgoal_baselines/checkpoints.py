"""Reading and writing agent files and training checkpoints: no code runs on load, writes are atomic.

Every ``.pt`` file the baselines read (a saved agent, a shipped checkpoint,
``--init-from``, ``--resume``, a submission's agents) goes through
:func:`load_checkpoint`. A pickle can name any Python callable, so
``torch.load(weights_only=False)`` on a crafted file runs its code before
anything can be checked; and even ``weights_only=True`` lets a pickle call
what it allows with any arguments (numpy rebuilds a dtype from any state, so a
void dtype can claim an object field and raw bytes become an object pointer:
a segfault; a storage class called with a count allocates that much). So the
file is checked before anything in it is unpickled, against what
langgoal_baselines writes, and only then loaded with ``weights_only=True``:

* **Size.** The file is at most :data:`MAX_FILE_BYTES` (8 GiB), and its zip
  members unpack to at most the file's own size: ``torch.save`` stores them
  uncompressed, so a compressed member (a DEFLATE bomb: 262 KB on disk, 256 MB
  loaded) is refused without being inflated.
* **Pickle.** The pickle's opcodes are read (``pickletools``, nothing built)
  and played on a stack of stand-ins, opcode for opcode as torch's
  ``weights_only`` unpickler plays them, so every call is checked with the
  arguments it would get. Allowed: only the opcodes that unpickler knows; the
  globals :data:`ALLOWED_GLOBALS`; calls of the form ``torch.save`` writes
  (``OrderedDict()``, ``_codecs.encode(str, "latin1")`` and ``bytes()`` for bytes, a tensor
  rebuilt from a storage the zip holds, a storage class only inside a
  storage's persistent id); state set only on an ``OrderedDict`` or the numpy
  objects below. A file naming any other global is refused with the globals
  it names; any other call, with what it calls.
* **Numpy** (the replay buffer of an older DQN resume checkpoint; arrays
  and scalars as numpy pickles them): plain numeric and bool dtypes only
  (:data:`NUMPY_DTYPES`: no void, structured, subarray, object, string or
  datetime dtype), each built by ``numpy.dtype(code, False, True)`` with the
  plain state or none; an array only from ``_reconstruct(ndarray, (0,), b"b")``
  with the state ``(1, shape, dtype, fortran, raw)`` where ``raw`` holds
  exactly ``prod(shape) * itemsize`` bytes; a scalar from a dtype and exactly
  its itemsize of bytes. Every array's bytes are in the pickle, so its size is
  bounded by the file's.

Tensors are bounded by their storages, hence by the file too: a tensor has
no more elements than its storage (no broadcast view of stride 0, which
``.float()`` or a copy would allocate in full: 1 stored element, 2**40
loaded), and torch itself checks a tensor's sizes and strides against its
storage and a storage's element count against its zip member.

Damaged files (empty, truncated by a kill mid-write, random bytes) and files
that are not an agent or checkpoint raise :class:`CheckpointError` naming the
file and what to do, not a raw PyTorch traceback. The files themselves are
written by :func:`save_checkpoint` through a temporary file and a rename, so a
kill never leaves half a file.
"""

from __future__ import annotations

import math
import os
import pickletools
import zipfile
from _compat_pickle import IMPORT_MAPPING, NAME_MAPPING
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

#: What every agent file and checkpoint holds (training checkpoints hold more).
REQUIRED_KEYS = ("metadata", "instructions", "model")

#: The largest file :func:`load_checkpoint` reads. A full KGW replay buffer packs to ~13 MB and the
#: shipped agents are under 5 MB; 8 GiB leaves room for Doom buffers while bounding what a file can make us load.
MAX_FILE_BYTES = 8 * 2**30

#: Numpy dtypes a checkpoint may hold (the codes numpy pickles them by): bool and plain numbers, either byte order.
NUMPY_DTYPES = frozenset({"b1", "i1", "u1", "i2", "u2", "i4", "u4", "i8", "u8", "f2", "f4", "f8", "c8", "c16"})

_reconstruct = np.array(0).__reduce__()[0]  # numpy.(_)core.multiarray._reconstruct (numpy 2 moved it)
_scalar = np.float32(0).__reduce__()[0]  # numpy.(_)core.multiarray.scalar


def _name(obj: Any) -> str:
    return f"{obj.__module__}.{obj.__qualname__}"


_TENSOR_STORAGES = ("Bool", "Byte", "Char", "Short", "Int", "Long", "Half", "BFloat16", "Float", "Double",
                    "ComplexFloat", "ComplexDouble")
_STORAGE_NAMES = frozenset(f"torch.{t}Storage" for t in _TENSOR_STORAGES)
_ORDERED_DICT, _ENCODE, _BYTES = "collections.OrderedDict", "_codecs.encode", "builtins.bytes"
_REBUILD_TENSOR = "torch._utils._rebuild_tensor_v2"
_NP_DTYPE, _NP_NDARRAY, _NP_RECONSTRUCT, _NP_SCALAR = (_name(np.dtype), _name(np.ndarray), _name(_reconstruct),
                                                       _name(_scalar))

#: Every global (``module.name``) a checkpoint's pickle may name: what ``torch.save`` writes for our files.
ALLOWED_GLOBALS = frozenset({_ORDERED_DICT, _ENCODE, _BYTES, _REBUILD_TENSOR, *_STORAGE_NAMES,
                             _NP_DTYPE, _NP_NDARRAY, _NP_RECONSTRUCT, _NP_SCALAR})

#: What torch's ``weights_only`` unpickler is told it may use besides its own defaults: the numpy rebuilders, the
#: dtype classes of :data:`NUMPY_DTYPES` (it sets a dtype's state only if its class is allowed) and ``bytes`` (an
#: empty array's data is pickled as ``bytes()``; the check lets no other call of it through).
SAFE_GLOBALS: tuple[Any, ...] = (_reconstruct, _scalar, np.ndarray, np.dtype, bytes,
                                 *{type(np.dtype(c)) for c in NUMPY_DTYPES})

#: The only opcodes torch's ``weights_only`` unpickler plays (it refuses the rest); the stand-in machine plays the same.
_OPCODES = frozenset({"PROTO", "STOP", "MARK", "GLOBAL", "REDUCE", "NEWOBJ", "BUILD", "BINPERSID",
                      "APPEND", "APPENDS", "SETITEM", "SETITEMS", "TUPLE", "TUPLE1", "TUPLE2", "TUPLE3",
                      "EMPTY_TUPLE", "EMPTY_LIST", "EMPTY_DICT", "EMPTY_SET", "NONE", "NEWTRUE", "NEWFALSE",
                      "BININT", "BININT1", "BININT2", "LONG1", "BINFLOAT", "BINUNICODE", "SHORT_BINSTRING",
                      "BINGET", "LONG_BINGET", "BINPUT", "LONG_BINPUT"})
#: A plain dtype's state as numpy pickles it, less its byte order (2nd): no subarray, fields, own size or flags.
_PLAIN_DTYPE_STATE = (3, None, None, None, -1, -1, 0)

_DAMAGED_HINT = (
    "For --resume, start from an intact copy of the run's checkpoint.pt or begin a new run folder; "
    "for an agent, save or ship it again from its run (langgoal_baselines.agent.ship)."
)
#: The hint of a file that loads but is not an agent or checkpoint of ours.
FOREIGN_HINT = "Load agent.pt or checkpoint.pt files written by langgoal_baselines."
_CRAFTED_HINT = ("Do not load it; if you wrote it yourself, save tensors, plain Python data and numeric numpy "
                 "arrays instead.")


class CheckpointError(ValueError):
    """A file that is not a loadable langgoal_baselines agent or checkpoint; the message names it and what to do."""


def checkpoint_error(path: str | Path, why: str, hint: str = _DAMAGED_HINT) -> CheckpointError:
    """The error for the file ``path``: ``cannot load 'PATH': WHY. HINT``."""
    return CheckpointError(f"cannot load {str(path)!r}: {why}. {hint}")


class _Refused(Exception):
    """The file breaks a rule (the message says which); ``damaged``: it is broken rather than crafted."""

    def __init__(self, why: str, damaged: bool = False) -> None:
        super().__init__(why)
        self.damaged = damaged


@dataclass(frozen=True)
class _Global:
    name: str


@dataclass(eq=False)
class _Made:
    """Stands in for an object the unpickler would make; ``code``: a numpy dtype's; ``numel``: a storage's elements."""

    kind: str
    code: str = ""
    numel: int = 0


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _pickle_ops(pickle: bytes) -> list[tuple[str, Any]]:
    try:
        return [(op.name, arg) for op, arg, _ in pickletools.genops(pickle)]
    except Exception as e:  # truncated or not a pickle
        raise _Refused(f"its pickle is damaged ({type(e).__name__}: {e})", damaged=True) from None


def _global_name(arg: str) -> str:
    """``module.name`` of a GLOBAL opcode's ``"module name"``, with Python 2's names mapped as torch maps them."""
    module, name = arg.split(" ", 1)
    if (module, name) in NAME_MAPPING:
        module, name = NAME_MAPPING[(module, name)]
    elif module in IMPORT_MAPPING:
        module = IMPORT_MAPPING[module]
    return f"{module}.{name}"


def _globals_of(ops: list[tuple[str, Any]]) -> list[str]:
    return [_global_name(arg) for name, arg in ops if name == "GLOBAL"]


def _call(func: Any, args: Any) -> Any:
    """The stand-in for ``func(*args)``, or :class:`_Refused` unless it is a call ``torch.save`` writes."""
    name = func.name if isinstance(func, _Global) else f"a {getattr(func, 'kind', type(func).__name__)}"
    if not isinstance(args, tuple):
        raise _Refused(f"its pickle calls {name} with arguments that are not a tuple")
    if name == _ORDERED_DICT and args == ():
        return _Made("OrderedDict")
    if name == _ENCODE and len(args) == 2 and isinstance(args[0], str) and args[1] == "latin1":
        try:
            return args[0].encode("latin1")
        except UnicodeEncodeError:
            raise _Refused("its pickle encodes bytes that are not latin-1") from None
    if name == _BYTES and args == ():
        return b""
    if name == _REBUILD_TENSOR and len(args) >= 4 and _is(args[0], "storage"):
        size = args[2]
        if not (isinstance(size, tuple) and all(type(n) is int and n >= 0 for n in size)):
            raise _Refused(f"it rebuilds a tensor of size {_short(size)}, not a tuple of sizes")
        if math.prod(size) > args[0].numel:  # a broadcast view (stride 0): .float() or a copy would allocate it all
            raise _Refused(f"it rebuilds a tensor of size {_short(size)} ({math.prod(size):,} elements) over a "
                           f"storage of {args[0].numel:,}")
        return _Made("tensor")  # torch checks the sizes, strides and offset against the storage
    if name == _NP_DTYPE and len(args) == 3 and args[1:] == (False, True) and isinstance(args[0], str):
        if args[0] not in NUMPY_DTYPES:
            raise _Refused(f"it holds a numpy dtype {args[0]!r}, not a plain numeric or bool one "
                           f"({', '.join(sorted(NUMPY_DTYPES))})")
        return _Made("dtype", args[0])
    if name == _NP_RECONSTRUCT and len(args) == 3 and args[0] == _Global(_NP_NDARRAY) and args[1:] == ((0,), b"b"):
        return _Made("array")
    if name == _NP_SCALAR and len(args) == 2 and _is(args[0], "dtype") and isinstance(args[1], bytes):
        if len(args[1]) != np.dtype(args[0].code).itemsize:
            raise _Refused(f"it holds a numpy {args[0].code} scalar of {len(args[1])} bytes, "
                           f"not {np.dtype(args[0].code).itemsize}")
        return _Made("scalar")
    raise _Refused(f"its pickle calls {name} with {_short(args)}, which torch.save never writes for a tensor, "
                   "plain data or a numeric numpy array")


def _is(value: Any, kind: str) -> bool:
    return isinstance(value, _Made) and value.kind == kind


def _build(inst: Any, state: Any) -> None:
    """Check the stand-in for ``inst.__setstate__(state)``: :class:`_Refused` unless it is one ``torch.save`` writes."""
    if _is(inst, "OrderedDict") and _is(state, "dict"):
        return  # a state dict's ``_metadata`` attribute
    if _is(inst, "dtype"):
        if not (isinstance(state, tuple) and len(state) == 8 and state[1] in ("<", ">", "|", "=")
                and (state[0], *state[2:]) == _PLAIN_DTYPE_STATE):
            raise _Refused(f"it sets a numpy {inst.code} dtype's state to {_short(state)}, not a plain dtype's "
                           "(no subarray, fields or flags)")
        return
    if _is(inst, "array"):
        if not (isinstance(state, tuple) and len(state) == 5 and state[0] == 1):
            raise _Refused(f"it sets a numpy array's state to {_short(state)}, not (1, shape, dtype, fortran, bytes)")
        _, shape, dtype, fortran, raw = state
        if not _is(dtype, "dtype"):
            raise _Refused(f"it builds a numpy array of {_short(dtype)}, not of a plain numeric or bool dtype")
        if not (isinstance(shape, tuple) and all(type(n) is int and n >= 0 for n in shape)):
            raise _Refused(f"it builds a numpy array of shape {_short(shape)}, not a tuple of sizes")
        if not (isinstance(fortran, bool) and isinstance(raw, bytes)):
            raise _Refused("it builds a numpy array whose order flag or data is not a bool and bytes")
        need = math.prod(shape) * np.dtype(dtype.code).itemsize
        if len(raw) != need:
            raise _Refused(f"it builds a numpy {dtype.code} array of shape {_short(shape)} ({need:,} bytes) "
                           f"from {len(raw):,} bytes")
        return
    kind = inst.name if isinstance(inst, _Global) else getattr(inst, "kind", type(inst).__name__)
    raise _Refused(f"its pickle sets the state of {kind} to {_short(state)}, which torch.save never writes")


def _check_pickle(ops: list[tuple[str, Any]], members: frozenset[str]) -> None:
    """Play the opcodes on stand-ins as torch's ``weights_only`` unpickler would, checking every call and state.

    ``members``: the zip's member names (without its top folder), which storages must name.
    """
    stack: list[Any] = []
    marks: list[list[Any]] = []
    memo: dict[int, Any] = {}

    def pop_mark() -> list[Any]:
        nonlocal stack
        items, stack = stack, marks.pop()
        return items

    for name, arg in ops:
        if name not in _OPCODES:
            raise _Refused(f"its pickle uses the opcode {name}, which torch.save never writes")
        if name == "STOP":
            return
        if name == "PROTO":
            continue
        if name == "MARK":
            marks.append(stack)
            stack = []
        elif name == "GLOBAL":
            stack.append(_Global(_global_name(arg)))
        elif name == "REDUCE":
            args = stack.pop()
            stack[-1] = _call(stack[-1], args)
        elif name == "NEWOBJ":
            args = stack.pop()
            raise _Refused(f"its pickle creates {_short(stack[-1])} with {_short(args)} (NEWOBJ), which torch.save "
                           "never writes for our files")
        elif name == "BUILD":
            state = stack.pop()
            _build(stack[-1], state)
        elif name == "BINPERSID":
            stack.append(_storage(stack.pop(), members))
        elif name in ("APPEND", "APPENDS"):
            if name == "APPENDS":
                pop_mark()
            else:
                stack.pop()
            if not _is(stack[-1], "list"):
                raise _Refused(f"its pickle appends to {_short(stack[-1])}, not a list")
        elif name in ("SETITEM", "SETITEMS"):
            items = pop_mark() if name == "SETITEMS" else [stack.pop(), stack.pop()]
            if not (_is(stack[-1], "dict") or _is(stack[-1], "OrderedDict")):
                raise _Refused(f"its pickle sets items of {_short(stack[-1])}, not a dict")
            if name == "SETITEMS" and len(items) % 2:
                raise _Refused("its pickle sets a key without a value")
        elif name == "TUPLE":
            items = pop_mark()  # before naming ``stack``: pop_mark rebinds it
            stack.append(tuple(items))
        elif name in ("TUPLE1", "TUPLE2", "TUPLE3"):
            n = int(name[-1])
            if len(stack) < n:
                raise IndexError("tuple of an empty stack")
            stack[-n:] = [tuple(stack[-n:])]
        elif name in ("EMPTY_LIST", "EMPTY_DICT", "EMPTY_SET"):
            stack.append(_Made(name[6:].lower()))
        elif name in ("BINPUT", "LONG_BINPUT"):
            memo[arg] = stack[-1]
        elif name in ("BINGET", "LONG_BINGET"):
            stack.append(memo[arg])
        elif name == "SHORT_BINSTRING":  # torch.load decodes these as UTF-8 where pickletools reads latin-1
            stack.append(arg.encode("latin-1").decode("utf-8"))
        else:  # a constant: None, True, False, an int, a float, a str, () (pickletools decoded it)
            stack.append({"NONE": None, "NEWTRUE": True, "NEWFALSE": False, "EMPTY_TUPLE": ()}.get(name, arg))
    raise _Refused("its pickle has no STOP")


def _storage(pid: Any, members: frozenset[str]) -> _Made:
    """The stand-in for a storage: ``("storage", torch.<T>Storage, key, location, numel)``, ``key`` a zip member."""
    if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage" and isinstance(pid[1], _Global)
            and pid[1].name in _STORAGE_NAMES and isinstance(pid[2], str) and f"data/{pid[2]}" in members
            and type(pid[4]) is int):
        raise _Refused(f"its pickle loads a storage {_short(pid)} that is not a tensor storage the file holds")
    return _Made("storage", numel=pid[4])  # torch checks the count against the member's size


def _archive_members(path: Path, size: int) -> frozenset[str]:
    """The zip's member names (without its top folder), once their unpacked sizes are checked against ``size``."""
    try:
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        raise _Refused(f"its contents are damaged ({type(e).__name__}: {e})", damaged=True) from None
    unpacked = sum(info.file_size for info in infos)
    if unpacked > size:
        biggest = max(infos, key=lambda i: i.file_size)
        raise _Refused(f"its zip members unpack to {unpacked:,} bytes, more than the file's own {size:,} "
                       f"({biggest.filename!r}: {biggest.compress_size:,} bytes stored, "
                       f"{biggest.file_size:,} unpacked); "
                       "torch.save stores them uncompressed, so a compressed member is refused unread")
    return frozenset(info.filename.split("/", 1)[-1] for info in infos)


def check_checkpoint(path: str | Path, max_bytes: int = MAX_FILE_BYTES) -> None:
    """Check ``path`` against the rules of the module docstring without unpickling it; :class:`CheckpointError` if not.

    ``max_bytes``: the largest file accepted. The caller has made sure ``path`` is a non-empty zip file
    (:func:`load_checkpoint` does).
    """
    path = Path(path)
    size = path.stat().st_size
    if size > max_bytes:
        raise checkpoint_error(path, f"it is {size:,} bytes, more than the {max_bytes:,} an agent or checkpoint may "
                                     "have here (langgoal_baselines.checkpoints.MAX_FILE_BYTES)",
                               "A langgoal_baselines agent is a few MB; a file this large is not one to load blindly.")
    try:
        members = _archive_members(path, size)
        try:
            pickle = torch._C.PyTorchFileReader(str(path)).get_record("data.pkl")  # the bytes torch.load unpickles
        except Exception as e:
            first = str(e).splitlines()[0][:200] if str(e) else ""
            raise _Refused(f"its contents are damaged ({type(e).__name__}: {first})", damaged=True) from None
        ops = _pickle_ops(pickle)
        unsafe = sorted(set(_globals_of(ops)) - ALLOWED_GLOBALS)
        if unsafe:
            raise checkpoint_error(
                path, f"it names Python objects that loading would have to run code for ({', '.join(unsafe)}), "
                      "which files written by langgoal_baselines never do (they hold tensors and plain data only)",
                _CRAFTED_HINT)
        try:
            _check_pickle(ops, members)
        except (IndexError, KeyError, UnicodeDecodeError) as e:  # an empty stack, a memo entry never put
            raise _Refused(f"its pickle is damaged ({type(e).__name__}: {e})", damaged=True) from None
    except _Refused as e:
        raise checkpoint_error(path, str(e), _DAMAGED_HINT if e.damaged else _CRAFTED_HINT) from None


def load_checkpoint(path: str | Path, required: Iterable[str] = REQUIRED_KEYS,
                    max_bytes: int = MAX_FILE_BYTES) -> dict[str, Any]:
    """Load an agent file or training checkpoint: checked unread (:func:`check_checkpoint`), then ``weights_only=True``.

    Args:
        path: the ``.pt`` file.
        required: keys the loaded dict must have.
        max_bytes: the largest file accepted (:data:`MAX_FILE_BYTES` by default).

    Returns:
        The saved dict, tensors on the CPU.

    Raises:
        CheckpointError: the file is missing, empty, damaged or not a PyTorch file, breaks a rule of the
            module docstring (too large, a compressed member, a global or call or numpy dtype we never
            write), or lacks ``required`` keys.
    """
    path = Path(path)
    if not path.is_file():
        raise checkpoint_error(path, "no such file" if not path.exists() else "it is not a file",
                               "Check the path (a run folder's agent.pt or checkpoint.pt).")
    size = path.stat().st_size
    if size == 0:
        raise checkpoint_error(path, "the file is empty (0 bytes)")
    if not zipfile.is_zipfile(path):
        raise checkpoint_error(path, f"it is not a PyTorch file ({size:,} bytes, not the zip archive torch.save writes: "
                                     "truncated, corrupted or some other file)")
    check_checkpoint(path, max_bytes)
    try:
        with torch.serialization.safe_globals(list(SAFE_GLOBALS)):
            data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        first = str(e).splitlines()[0] if str(e) else ""
        raise checkpoint_error(path, f"its contents are damaged ({type(e).__name__}: {first[:200]})") from None
    if not isinstance(data, dict):
        raise checkpoint_error(path, f"it holds a {type(data).__name__}, not the dict of an agent or checkpoint",
                               FOREIGN_HINT)
    missing = [k for k in required if k not in data]
    if missing:
        raise checkpoint_error(path, f"it lacks {missing} (it has {sorted(data)[:10]}), so it is not a langgoal_baselines "
                                     "agent or training checkpoint", FOREIGN_HINT)
    return data


def save_checkpoint(obj: dict[str, Any], path: str | Path) -> Path:
    """``torch.save`` through a temporary file and an atomic rename: a kill leaves the old file or the new one."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)
    return path
