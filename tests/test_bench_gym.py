"""Smoke test of bench/gym.py: its measuring function, a few ticks in one process (no vector env)."""

from __future__ import annotations

import math

import pytest

from helpers import load_bench

pytest.importorskip("gymnasium")


@pytest.fixture
def bench(monkeypatch):
    """bench/gym.py as a module (``bench_gym``; its folder on sys.path for ``bullet_floor``, only meanwhile)."""
    return load_bench(monkeypatch, "gym")


def test_measure_in_one_process_gives_positive_finite_rates(bench):
    rows, extra = bench.measure(ticks=5, repeats=1, workers=0)
    from sensors import receptor_kernel

    numpy_row = [("receptors, numpy", "1")] if receptor_kernel.available() else []  # where the compiled loop runs
    assert [(r["peer"], r["processes"]) for r in rows] == [
        ("env.step", "1"), ("robot.step (panda)", "1"), ("receptors", "1"), *numpy_row, ("receptors, recorded", "1"),
        ("bare", "1")]
    assert {r["robot"] for r in rows} == {"panda"}
    for r in rows:
        for key in ("steps_per_s", "us_per_step", "vs_bare", "scaling"):
            assert math.isfinite(r[key]) and r[key] > 0, (r["peer"], key, r[key])
        assert r["us_per_step"] == pytest.approx(1e6 / r["steps_per_s"])
    assert {r["peer"]: r["vs_bare"] for r in rows}["bare"] == 1.0
    assert 0 < extra["reset_s"]["1"] < math.inf
    assert extra["last_tick"]["phase"] == 1  # 5 ticks: the grip is rising, the cup not yet lifted


def test_the_robots_measured_default_to_every_registered_backend(bench, monkeypatch):
    from forcelfd import registry

    measured = []
    monkeypatch.setattr(bench, "measure", lambda *a, robot=None, **k: (measured.append(robot), ([], {
        "reset_s": {}, "last_tick": {"t_s": 0.0, "phase": 0, "held": False, "grip_n": 0.0, "min_grip_n": 1.0}}))[1])
    monkeypatch.setattr("sys.argv", ["gym.py", "--quick", "--workers", "0"])
    bench.main()
    assert measured == registry.names("robot") and "panda" in measured
    monkeypatch.setattr("sys.argv", ["gym.py", "--robots", "no_such_robot"])
    with pytest.raises(SystemExit):
        bench.main()


def test_the_mujoco_backend_has_its_bare_row(bench):
    """bench/mujoco_floor.py's mj_step floor is the MuJoCo rows' bare peer, so they get their vs-bare ratios."""
    pytest.importorskip("mujoco")
    rows, _ = bench.measure(ticks=5, repeats=1, workers=0, robot="mujoco_panda")
    by_peer = {r["peer"]: r for r in rows}
    assert by_peer["bare"]["vs_bare"] == 1.0 and {r["robot"] for r in rows} == {"mujoco_panda"}
    assert all(math.isfinite(r["vs_bare"]) and r["vs_bare"] > 0 for r in rows)
