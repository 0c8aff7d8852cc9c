"""Smoke test of bench/sim.py: every peer and the part table from a few ticks at one physics rate."""

from __future__ import annotations

import math

import pybullet
import pytest

from helpers import load_bench


@pytest.fixture
def bench(monkeypatch):
    """bench/sim.py as a module (``bench_sim``; its folder on sys.path for ``bullet_floor``, only meanwhile)."""
    return load_bench(monkeypatch, "sim")


def test_measure_times_every_peer_from_the_held_state_and_restores_the_engine(bench):
    step = pybullet.stepSimulation
    rows, parts = bench.measure(300.0, 0.05, 1, 10)
    assert pybullet.stepSimulation is step  # the in-loop timer and the physics-free tick put it back
    by_peer = {r[1]: r for r in rows}
    control = [name for name in by_peer if name.startswith("control")]
    assert len(control) == 5 and {"bare", "floor: + core types", "floor: + arm command"} <= set(by_peer)
    for hz, name, real_time, us, vs_bare, cpu_us, cpu_vs_bare, share, vs_floor in rows:
        assert hz == "300" and all(math.isfinite(v) and v > 0 for v in (real_time, us, vs_bare, cpu_us, vs_floor))
        assert real_time == pytest.approx(1e4 / us)  # 0.01 s of simulation per tick
        assert 0 < share <= 1.0, (name, share)
    assert by_peer["floor: + core types"][8] == 1.0 and by_peer["bare"][4] == 1.0
    assert all(by_peer[name][7] < 1.0 for name in control)  # a control tick is more than its physics
    assert set(parts) == {"ik_us", "sense_us", "tick_us"} and all(v > 0 for v in parts.values())
