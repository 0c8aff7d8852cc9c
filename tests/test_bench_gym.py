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
    assert [(r["peer"], r["processes"]) for r in rows] == [(peer, "1") for peer in bench.PEERS]
    for r in rows:
        for key in ("steps_per_s", "us_per_step", "vs_bare", "scaling"):
            assert math.isfinite(r[key]) and r[key] > 0, (r["peer"], key, r[key])
        assert r["us_per_step"] == pytest.approx(1e6 / r["steps_per_s"])
    assert {r["peer"]: r["vs_bare"] for r in rows}["bare"] == 1.0
    assert 0 < extra["reset_s"]["1"] < math.inf
    assert extra["last_tick"]["phase"] == 1  # 5 ticks: the grip is rising, the cup not yet lifted
