"""Products a sweep's jobs share: computed by the first job that needs them, loaded by the others.

A product (a demonstration's GMR trajectory, a set of recorded learning trials) is named by what it is
and a hash of everything it depends on (:func:`product_key`), and kept as one file in the sweep's cache
folder. :func:`cached` computes it under an exclusive file lock, so jobs that start together on the
same product wait for the first instead of computing it twice. Used by ``compare`` (demonstrations
and learning, shared over policies and conditions) and ``cup_water`` (learning, shared over water).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

from forcelfd.runner import json_safe

__all__ = ["product_key", "cached", "locked"]

log = logging.getLogger(__name__)
T = TypeVar("T")


def product_key(what: str, depends_on: Mapping[str, Any]) -> str:
    """``<what>-<16 hex digits>``: the product's name and a hash of the plain values it depends on."""
    text = json.dumps(json_safe(dict(depends_on)), sort_keys=True)
    return f"{what}-{hashlib.sha256(text.encode()).hexdigest()[:16]}"


def cached(folder: str | Path | None, key: str, compute: Callable[[Path | None], T],
           load: Callable[[Path], T]) -> T:
    """The product ``key`` (``<folder>/<key>.npz``): loaded if there, else computed and saved.

    ``compute(path)`` makes the product and saves it at ``path`` (``None``: no folder, nothing to save);
    ``load(path)`` reads a saved one.
    """
    if not folder:
        return compute(None)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{key}.npz"
    with locked(path.with_suffix(".lock")):
        if path.is_file():
            log.info("%s from the cache %s", key.partition("-")[0], path)
            return load(path)
        return compute(path)


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path`` across processes (POSIX ``flock``; no lock where unavailable)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: the jobs may compute the products twice
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
