"""Silence what the Bullet C library prints (its build time on import, argv on connect).

The library writes to file descriptors 1 and 2 directly, past Python's ``sys.stdout`` and
``sys.stderr``, so the descriptors themselves point at the null device for the duration.
"""

from __future__ import annotations

import contextlib
import os
import sys


@contextlib.contextmanager
def c_output_silenced():
    """Redirect the process's file descriptors 1 and 2 to the null device inside the block."""
    for stream in (sys.stdout, sys.stderr):  # what Python buffered goes out before the redirect
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    fds, saved = [], []
    for fd in (1, 2):  # the C library writes to these whatever sys.stdout is (a pipe, a StringIO, ...)
        try:
            saved.append(os.dup(fd))
            fds.append(fd)
        except OSError:  # closed: nothing to silence
            pass
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        for fd, keep in zip(fds, saved):
            os.dup2(keep, fd)
            os.close(keep)
        os.close(devnull)
