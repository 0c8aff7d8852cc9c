"""The nail_gls force source: config, calibration station, measurement, files, accuracy target."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forcelfd import registry
from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.sources import ForceMeasurement, ForceSource
from sensors.nail_camera import exposure_average
from sensors.nail_gls import NotCalibratedError, calibration_trajectory

pytestmark = pytest.mark.xdist_group("test_nail_gls")  # one xdist worker: its module fixtures are made once

FAST = {"name": "nail_gls", "image_size_px": 48, "calib_duration_s": 8.0, "norm_size_px": 36, "region_grid": 9}


def grip_force(duration_s=6.0, rate_hz=1000.0):
    """A pick-and-place-like grip: ramp to 5 N, hold with a slow wobble, release; small shears."""
    t = np.arange(0, duration_s, 1 / rate_hz)
    s = lambda x: np.clip(x, 0, 1) ** 2 * (3 - 2 * np.clip(x, 0, 1))   # noqa: E731
    grip = 5 * s(t - 1) * (1 - s(t - (duration_s - 1.5))) + 0.5 * np.sin(2 * np.pi * 0.3 * t) * (t > 2)
    return t, np.column_stack([grip, 0.2 * grip * np.sin(0.5 * t), 0.15 * grip])


@pytest.fixture(scope="module")
def source():
    src = registry.build("sensor", FAST)
    src.report = src.calibrate(fingers=("index", "thumb"), seed=7)
    return src


def test_built_from_the_project_config(compose):
    cfg = compose(["sensor.image_size_px=48"])
    src = registry.build("sensor", cfg.sensor)
    assert isinstance(src, ForceSource) and src.image_size_px == 48 and src.sigma == "full"
    with pytest.raises(ConfigError, match="sensor.image_size_px: got 49, expected an even number"):
        registry.build("sensor", {"name": "nail_gls", "image_size_px": 49})
    with pytest.raises(ConfigError, match="sensor.region_grid"):
        registry.build("sensor", {"name": "nail_gls", "region_grid": 7})
    with pytest.raises(ConfigError, match="sensor.sigma"):
        registry.build("sensor", {"name": "nail_gls", "sigma": "banded"})


def test_calibration_trajectory_covers_the_force_cone():
    t, f = calibration_trajectory(20.0, 1000.0, np.random.default_rng(0), max_normal_n=8.0, friction=0.4)
    assert f[:, 0].min() == pytest.approx(0, abs=0.05) and f[:, 0].max() == pytest.approx(8, abs=0.1)
    shear = np.hypot(f[:, 1], f[:, 2])
    assert np.all(shear <= 0.4 * f[:, 0] + 1e-9)
    assert np.ptp(f[:, 1]) > 3 and np.ptp(f[:, 2]) > 3                          # all directions
    steps = np.flatnonzero(np.any(np.diff(f, axis=0) != 0, axis=1)) + 1
    assert np.allclose(np.diff(t[steps]), 0.3, atol=1e-3)                       # a 0.3 s staircase


def test_calibration_report(source):
    rep = source.report
    json.dumps(rep, allow_nan=False)                                            # JSON-safe
    assert set(rep["fingers"]) == {"index", "thumb"}
    for m in rep["fingers"].values():
        assert 0 < m["rms_n"] < 1.0 and m["n_frames"] > 200
        assert m["range_normal_n"] > 7.0                                          # held-out set spans 0-8 N
        assert {"rms_normal_pct_range", "rms_shear_x_n", "oracle_rms_n", "rms_over_oracle"} <= set(m)
    ms = list(rep["fingers"].values())
    pooled = np.sqrt(sum(m["rms_n"] ** 2 * m["n_frames"] for m in ms) / sum(m["n_frames"] for m in ms))
    assert rep["rms_n"] == pytest.approx(pooled)                               # pooled over valid frames
    cal = source.calibration_["thumb"]
    assert cal["estimated_n"].shape == cal["true_n"].shape == (cal["t_s"].size, 3)


def test_calibration_is_reproducible_for_a_seed(source):
    again = registry.build("sensor", FAST)
    assert again.calibrate(("index",), seed=7)["fingers"]["index"] == source.report["fingers"]["index"]
    other = registry.build("sensor", FAST).calibrate(("index",), seed=8)["fingers"]["index"]
    assert other["rms_n"] != source.report["fingers"]["index"]["rms_n"]


def test_measure_at_the_demonstration_station(source):
    t, f = grip_force()
    m = source.measure("index", t, f, seed=3)
    assert isinstance(m, ForceMeasurement)
    assert np.allclose(np.diff(m.t_s), 1 / 30) and m.force_cov.shape == (m.t_s.size, 3, 3)
    assert np.all(np.isnan(m.force_n[~m.valid])) and all(m.reason[i] for i in np.flatnonzero(~m.valid))
    assert m.valid.mean() > 0.8
    truth = exposure_average(t, f, m.t_s, source.exposure_s)
    rms = np.sqrt(np.nanmean((m.force_n[m.valid, 0] - truth[m.valid, 0]) ** 2))
    assert rms < 0.8
    same = source.measure("index", t, f, seed=3)
    assert np.array_equal(same.force_n, m.force_n, equal_nan=True)
    assert not np.array_equal(source.measure("index", t, f, seed=4).force_n, m.force_n, equal_nan=True)


def test_measure_bad_input(source):
    t, f = grip_force(2.0)
    with pytest.raises(NotCalibratedError, match="'middle' is not calibrated"):
        source.measure("middle", t, f, seed=0)
    with pytest.raises(DataError, match=r"force_n: expected shape \(2000, 3\)"):
        source.measure("index", t, f[:, :2], seed=0)
    with pytest.raises(DataError, match="strictly increasing"):
        source.measure("index", t[::-1], f, seed=0)


def test_save_and_load_models(source, tmp_path):
    paths = source.save(tmp_path)
    assert sorted(p.name for p in paths) == ["gls_index.npz", "gls_thumb.npz"]
    t, f = grip_force(2.0)
    fresh = registry.build("sensor", FAST)
    rep = fresh.load(tmp_path, fingers=("index", "thumb"))
    assert rep["rms_n"] == pytest.approx(source.report["rms_n"])
    assert np.array_equal(fresh.measure("thumb", t, f, 5).force_n, source.measure("thumb", t, f, 5).force_n,
                          equal_nan=True)
    assert np.array_equal(fresh.calibration_["index"]["estimated_n"], source.calibration_["index"]["estimated_n"],
                          equal_nan=True)
    other = registry.build("sensor", {**FAST, "region_grid": 12})
    with pytest.raises(FileFormatError, match="other camera/pipeline parameters"):
        other.load(tmp_path, fingers=("index",))


def test_segmentation_steps(source):
    steps = source.segmentation_steps("index")
    assert steps["original"].shape == (48, 48, 3) and steps["aligned"].shape == (36, 36, 3)
    assert steps["reason"] == ""


@pytest.mark.slow
def test_default_accuracy_meets_the_paper_and_the_oracle():
    """Defaults: RMS <= 0.30 N on the held-out set over 0-8 N (Lin et al.: 0.3012 N), within 1.15x of the oracle."""
    src = registry.build("sensor", {"name": "nail_gls"})
    rep = src.calibrate(fingers=("index", "thumb"), seed=0)
    assert rep["rms_n"] <= 0.30 and rep["rms_normal_n"] <= 0.30
    assert rep["rms_over_oracle"] <= 1.15
    for m in rep["fingers"].values():
        assert m["rms_over_oracle"] <= 1.15
