"""``robot.gui=true``: the PyBullet GUI opens, runs the same physics as headless, and paces the run.

The GUI needs an X display. The test runs in a child process (a GUI connection is one per process)
on ``$DISPLAY`` if set, else on a virtual screen through ``xvfb-run`` (Debian: ``apt install xvfb``);
with neither it is skipped.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

CHILD = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    import pybullet as p
    from forcelfd import registry
    from forcelfd.task import TaskConfig

    def lift(gui, speed):
        robot = registry.build("robot", {"name": "panda", "gui": gui, "gui_speed": speed, "start": "around"})
        with robot:
            t0 = time.perf_counter()
            log = robot.grasp_and_lift(TaskConfig(), 0, grip_force_n=4.0, lift_s=0.3, settle_s=0.2, hold_s=0.2)
            wall = time.perf_counter() - t0
            mode = p.getConnectionInfo(robot.scene.cid)["connectionMethod"]
            sim = robot._steps / robot.physics_hz
        return {"lifted": bool(log.lifted), "cup_z": log.cup_z_m.tolist(), "mode": mode, "wall": wall, "sim": sim}

    gui = lift(True, float(sys.argv[1]))
    direct = lift(False, 1.0)
    print("RESULT " + json.dumps({"gui": gui, "direct": direct, "GUI": p.GUI, "DIRECT": p.DIRECT}))
""")


def _launcher() -> list[str] | None:
    if os.environ.get("DISPLAY"):
        return []
    xvfb = shutil.which("xvfb-run")
    return [xvfb, "-a", "-s", "-screen 0 640x480x24"] if xvfb else None


@pytest.fixture(scope="module")
def gui_run() -> dict:
    prefix = _launcher()
    if prefix is None:
        pytest.skip("no X display and no xvfb-run: the PyBullet GUI cannot open here")
    proc = subprocess.run([*prefix, sys.executable, "-c", CHILD, "1.0"], capture_output=True, text=True, timeout=300)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(lines[-1][len("RESULT "):])


def test_gui_opens_a_gui_connection_and_lifts_the_cup(gui_run):
    assert gui_run["gui"]["mode"] == gui_run["GUI"]
    assert gui_run["direct"]["mode"] == gui_run["DIRECT"]
    assert gui_run["gui"]["lifted"]


def test_gui_runs_the_same_physics_as_headless(gui_run):
    assert gui_run["gui"]["cup_z"] == gui_run["direct"]["cup_z"]


def test_gui_is_paced_at_real_time_and_headless_is_not(gui_run):
    gui, direct = gui_run["gui"], gui_run["direct"]
    assert gui["wall"] >= 0.95 * gui["sim"], gui  # gui_speed 1: no faster than real time
    assert direct["wall"] < 0.5 * direct["sim"], direct  # headless: many times real time
