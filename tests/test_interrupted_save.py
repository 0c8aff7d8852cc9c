"""A save killed with SIGKILL mid-write leaves the previous file intact and no partial file."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from forcelfd import io

CHILD = textwrap.dedent("""
    import sys, numpy as np
    from forcelfd import io
    big = {f"a{i}": np.random.default_rng(i).normal(size=(2_000_000,)) for i in range(8)}  # 128 MB
    print("writing", flush=True)
    io.save_arrays(sys.argv[1], "thing", big)
    print("done", flush=True)
""")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_sigkill_during_save_keeps_previous_file(tmp_path):
    path = tmp_path / "model.npz"
    io.save_arrays(path, "thing", {"x": np.arange(5)})
    before = path.read_bytes()
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "writing"
    # wait until the temporary file exists and is growing, then kill
    deadline = time.time() + 30
    while time.time() < deadline:
        tmps = [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
        if tmps and tmps[0].stat().st_size > 1_000_000:
            break
        time.sleep(0.005)
    else:
        child.kill()
        pytest.fail("the child never started writing its temporary file")
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    assert child.returncode == -signal.SIGKILL
    assert path.read_bytes() == before
    arrays, _ = io.load_arrays(path, "thing")
    np.testing.assert_array_equal(arrays["x"], np.arange(5))
    # only a hidden temporary file may remain, never a partial file under the final name
    assert all(p == path or p.name.startswith(".model.npz.") for p in tmp_path.iterdir())
