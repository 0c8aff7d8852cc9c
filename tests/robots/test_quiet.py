"""The Bullet C library's prints (argv on connect, GUI shutdown) never reach the user's terminal."""

from __future__ import annotations

import contextlib
import io
import os

from robots import bullet_scene as bs
from robots.quiet import c_output_silenced


def test_connect_prints_nothing_even_when_sys_stdout_is_not_a_file(capfd):
    # worker processes and notebooks often swap sys.stdout for an object without a file descriptor;
    # the C library writes to descriptor 1 regardless
    with contextlib.redirect_stdout(io.StringIO()) as buf:
        client = bs.connect(gui=False)
        client.disconnect()
    out, err = capfd.readouterr()
    assert "argv" not in out + err + buf.getvalue()


def test_silencing_restores_the_descriptors(capfd):
    with c_output_silenced():  # writes to the descriptors, as the C library does
        os.write(1, b"hidden-out\n")
        os.write(2, b"hidden-err\n")
    os.write(1, b"shown-out\n")
    os.write(2, b"shown-err\n")
    out, err = capfd.readouterr()
    assert "hidden" not in out + err
    assert "shown-out" in out and "shown-err" in err
