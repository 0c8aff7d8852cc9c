"""Files: atomic writes and pickle-free ``.npz`` containers with a format name and schema version.

A forcelfd file is an ``.npz`` holding plain numeric/string arrays plus three
header entries: ``__format__`` (``"forcelfd"``), ``__kind__`` (what it holds:
``demonstration_set``, ``trajectory``, ``gmm_regressor``, ...) and ``__schema__``
(an int). Metadata travels as a JSON string. Files are read with
``allow_pickle=False``, so a shared file can never run code.

Writes go to a temporary file in the target folder, are fsynced, then renamed
over the target: a crash leaves the previous file intact and no partial file
under the final name.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from forcelfd.errors import DataError, FileFormatError
from forcelfd.types import Demonstration, DemonstrationSet, Trajectory

__all__ = ["atomic_write", "write_json", "save_arrays", "load_arrays", "save", "load", "SCHEMA_VERSION"]

FORMAT_NAME = "forcelfd"
SCHEMA_VERSION = 1
_HEADER = ("__format__", "__kind__", "__schema__", "__meta__")
_UMASK = os.umask(0)
os.umask(_UMASK)  # read once: temporary files are created 0600, the result gets the usual mode


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> Path:
    """Write ``path`` atomically: ``write(fileobj)`` fills a temp file that is fsynced and renamed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
            with contextlib.suppress(OSError, AttributeError):  # not on every platform
                os.fchmod(f.fileno(), 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename durable; not possible on every platform
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    return path


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as indented JSON, atomically."""
    text = json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n"
    return atomic_write(path, lambda f: f.write(text.encode()))


def save_arrays(path: str | os.PathLike, kind: str, arrays: Mapping[str, Any],
                meta: Mapping[str, Any] | None = None) -> Path:
    """Save named arrays as a forcelfd file of ``kind`` (atomic, no pickles)."""
    out: dict[str, np.ndarray] = {}
    for key, val in arrays.items():
        if key in _HEADER:
            raise DataError(f"array name {key!r} is reserved for the file header")
        arr = np.asarray(val)
        if arr.dtype == object:
            raise DataError(f"array {key!r} has dtype object; only numeric and string arrays can be saved")
        out[key] = arr
    out["__format__"] = np.array(FORMAT_NAME)
    out["__kind__"] = np.array(kind)
    out["__schema__"] = np.array(SCHEMA_VERSION)
    out["__meta__"] = np.array(json.dumps(dict(meta or {}), allow_nan=False))
    return atomic_write(path, lambda f: np.savez(f, **out))


def load_arrays(path: str | os.PathLike, kind: str) -> tuple[dict[str, np.ndarray], dict]:
    """Load a forcelfd file of ``kind``: ``(arrays, meta)``; fails clearly naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    try:
        npz = np.load(path, allow_pickle=False)
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise FileFormatError(f"{path}: not a forcelfd file (a bare .npy array, not an .npz archive)")
        with npz:
            data = {k: npz[k] for k in npz.files}
    except FileFormatError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise FileFormatError(f"{path}: corrupt or truncated file, or not an .npz archive "
                              f"({type(exc).__name__}: {exc})") from None
    fmt = str(data.pop("__format__", ""))
    if fmt != FORMAT_NAME:
        raise FileFormatError(f"{path}: not a forcelfd file (no '__format__ = {FORMAT_NAME}' header)")
    got_kind = str(data.pop("__kind__", ""))
    if got_kind != kind:
        raise FileFormatError(f"{path}: holds a {got_kind!r}, expected a {kind!r}")
    try:
        schema = int(data.pop("__schema__"))
        meta = json.loads(str(data.pop("__meta__")))
    except (KeyError, ValueError, TypeError) as exc:
        raise FileFormatError(f"{path}: damaged header ({exc})") from None
    if schema > SCHEMA_VERSION:
        raise FileFormatError(f"{path}: written with schema {schema}, newer than this forcelfd reads "
                              f"({SCHEMA_VERSION}); upgrade forcelfd")
    return data, meta


# --- core types -------------------------------------------------------------------------------

def _demo_arrays(prefix: str, d: Demonstration) -> dict[str, np.ndarray]:
    out = {f"{prefix}t_s": d.t_s, f"{prefix}pose": d.pose, f"{prefix}force_n": d.force_n}
    out.update({f"{prefix}extras.{k}": v for k, v in d.extras.items()})
    return out


def _demo_from(prefix: str, arrays: dict, meta: dict, fingers: list[str]) -> Demonstration:
    extras = {k[len(prefix) + 7:]: v for k, v in arrays.items() if k.startswith(prefix + "extras.")}
    return Demonstration(arrays[prefix + "t_s"], arrays[prefix + "pose"], arrays[prefix + "force_n"],
                         tuple(fingers), meta, extras)


def save(path: str | os.PathLike, obj: DemonstrationSet | Trajectory) -> Path:
    """Save a demonstration set or trajectory to ``path`` (``.npz``)."""
    if isinstance(obj, DemonstrationSet):
        arrays: dict[str, np.ndarray] = {}
        for i, tr in enumerate(obj.trials):
            arrays.update(_demo_arrays(f"trial{i}.", tr))
        meta = {"set": obj.meta, "trials": [tr.meta for tr in obj.trials], "fingers": list(obj.fingers)}
        return save_arrays(path, "demonstration_set", arrays, meta)
    if isinstance(obj, Trajectory):
        arrays = {"t_s": obj.t_s, "pose": obj.pose, "force_n": obj.force_n,
                  "pose_cov": obj.pose_cov, "force_cov": obj.force_cov}
        return save_arrays(path, "trajectory", arrays, obj.meta)
    raise TypeError(f"save: expected a DemonstrationSet or Trajectory, got {type(obj).__name__}")


def load(path: str | os.PathLike, kind: str) -> DemonstrationSet | Trajectory:
    """Load a ``"demonstration_set"`` or ``"trajectory"`` saved by :func:`save`."""
    arrays, meta = load_arrays(path, kind)
    try:
        if kind == "demonstration_set":
            trials = [_demo_from(f"trial{i}.", arrays, m, meta["fingers"]) for i, m in enumerate(meta["trials"])]
            return DemonstrationSet(tuple(trials), meta["set"])
        if kind == "trajectory":
            return Trajectory(arrays["t_s"], arrays["pose"], arrays["force_n"], arrays["pose_cov"],
                              arrays["force_cov"], meta)
    except (KeyError, TypeError, DataError) as exc:
        raise FileFormatError(f"{path}: damaged {kind} file ({type(exc).__name__}: {exc})") from None
    raise ValueError(f"load: unknown kind {kind!r}; expected 'demonstration_set' or 'trajectory'")
