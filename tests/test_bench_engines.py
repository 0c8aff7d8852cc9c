"""bench/engines.py's table and disagreement list, and bench/mujoco_floor.py's rows, on small inputs."""

from __future__ import annotations

import math

import pytest

from helpers import load_bench


def _row(variant, policy, condition, seed, success, dropped=False, ratio=1.2, after=1.1, slip=0.5, react=25.0,
         message=None):
    return {"variant": variant, "policy": policy, "condition": condition, "seed": seed, "success": success,
            "dropped": dropped, "hold_force_ratio": ratio, "hold_force_after_water_ratio": after, "slip_mm": slip,
            "slip_reaction_ms": react, "message": message}


def test_the_table_and_the_disagreements_per_engine(monkeypatch):
    bench = load_bench(monkeypatch, "engines")
    pb, mj = "robot=panda_tick_mean", "robot=mujoco_panda"
    rows = [_row(pb, "hebbian", "nominal", 0, True, ratio=1.1), _row(mj, "hebbian", "nominal", 0, False, ratio=1.3,
                                                                       message="the grip was not gentle"),
            _row(pb, "hebbian", "dry", 0, True, react=None), _row(mj, "hebbian", "dry", 0, True, react=None),
            _row(pb, "fixed", "nominal", 0, False, dropped=True, ratio=9.0), _row(mj, "fixed", "nominal", 0, False,
                                                                                  dropped=True)]
    table = {(r[0], r[1]): r for r in bench.table(rows)}
    assert table[("pybullet", "hebbian")][2:6] == (2, "1.00", "1.15", "1.10")
    assert table[("mujoco", "hebbian")][3] == "0.50" and table[("mujoco", "hebbian")][4] == "1.25"
    assert table[("pybullet", "fixed")][4] == "-" and table[("pybullet", "fixed")][8] == 1  # a dropped cup: no ratio
    assert table[("pybullet", "all")][2] == 3 and table[("mujoco", "all")][8] == 1
    lines = bench.disagreements(rows)
    assert len(lines) == 1 and "hebbian" in lines[0] and "mujoco: the grip was not gentle" in lines[0]


def test_the_mujoco_rows_time_every_peer_from_the_held_state(monkeypatch):
    pytest.importorskip("mujoco")
    floor = load_bench(monkeypatch, "mujoco_floor")
    rows = floor.measure(0.05, 1)
    by_peer = {r[1]: r for r in rows}
    assert set(by_peer) == {"mujoco: control, hold", "mujoco: control, move", "mujoco: bare",
                            "mujoco: floor: engine reads", "mujoco: floor: + core types"}
    for hz, name, real_time, us, vs_bare, cpu_us, cpu_vs_bare, share, vs_floor in rows:
        assert hz == "500" and all(math.isfinite(v) and v > 0 for v in (real_time, us, vs_bare, cpu_us, vs_floor))
        assert real_time == pytest.approx(1e4 / us)
    assert by_peer["mujoco: bare"][4] == 1.0 and by_peer["mujoco: floor: + core types"][8] == 1.0
    assert by_peer["mujoco: control, hold"][3] > by_peer["mujoco: bare"][3]  # a control tick is more than its physics
