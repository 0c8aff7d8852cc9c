"""The coloration time constant is learnt from calibration data, never read from the simulated finger."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from forcelfd import registry
from forcelfd.errors import DataError
from forcelfd.io import load_arrays, save_arrays
from sensors import nail_lag
from sensors.gls import FILE_KIND
from sensors.nail_gls import NailGLSSource
from sensors.nail_lag import first_order_lag, fit_lagged_gls, lagged_labels
from sensors.nail_recording import ForceLog, FrameRecording, RecordedSession

FAST = {"name": "nail_gls", "image_size_px": 48, "calib_duration_s": 8.0, "norm_size_px": 36, "region_grid": 9,
        "oracle": False}


def synthetic_sets(tau_s, n_sets=2, seed=0, duration_s=12.0, fps=30.0, P=12, noise=0.05):
    """Colour vectors linear in a first-order-lagged force (tau_s), with a 1 kHz force log per set."""
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(P, 3))
    out = {"h": [], "t_s": [], "force_t_s": [], "force_n": []}
    for _ in range(n_sets):
        t = np.arange(0, duration_s, 1e-3)
        step = np.floor(t / 0.3)                     # a staircase, as at the calibration station
        f = np.column_stack([4 + 3 * np.sin(0.7 * step + rng.uniform(0, 6)),
                             np.sin(1.3 * step + rng.uniform(0, 6)), np.cos(0.9 * step + rng.uniform(0, 6))])
        tf = np.arange(0.05, duration_s - 0.05, 1 / fps)
        h = lagged_labels(t, f, tf, 0.01, tau_s) @ B.T + noise * rng.standard_normal((tf.size, P))
        for k, v in zip(out, (h, tf, t, f)):
            out[k].append(v)
    return out


# --- the fitting function: arrays in, time constant out ----------------------------------------------

def test_the_fitting_function_takes_arrays_only():
    params = inspect.signature(fit_lagged_gls).parameters
    assert list(params)[:4] == ["h", "t_s", "force_t_s", "force_n"]
    banned = ("finger", "source", "sim", "tau_load", "tau_unload", "model")
    assert not [p for p in params if any(b in p for b in banned)]
    src = inspect.getsource(nail_lag)
    assert "tau_load" not in src and "tau_unload" not in src and "nail_gls" not in src
    # the source's fitting step passes its sets' arrays, and no simulator time constant
    fit_sets = inspect.getsource(NailGLSSource.fit_sets)
    assert "tau_load" not in fit_sets and "tau_unload" not in fit_sets and "fingers_" not in fit_sets


@pytest.mark.parametrize("tau", [0.1, 0.3, 0.6])
def test_fitted_tau_from_arrays(tau):
    fit = fit_lagged_gls(**synthetic_sets(tau), exposure_s=0.01)
    assert fit.lag_tau_source == "fitted" and fit.lag_tau_s == pytest.approx(tau, rel=0.15)
    assert fit.cv_rms_n < fit.cv_rms_uncompensated_n
    assert fit.estimator.lag_tau_s == fit.lag_tau_s
    assert fit.curve and all(np.isfinite(r) for _, r in fit.curve)


def test_no_lag_in_the_data_gives_little_or_none():
    fit = fit_lagged_gls(**synthetic_sets(0.0), exposure_s=0.01)
    assert fit.lag_tau_s <= 0.03


def test_fixed_and_zero_tau_skip_the_search():
    sets = synthetic_sets(0.3)
    fixed = fit_lagged_gls(**sets, exposure_s=0.01, lag_tau_s=0.25)
    assert (fixed.lag_tau_s, fixed.lag_tau_source, fixed.cv_rms_n) == (0.25, "fixed", None)
    none = fit_lagged_gls(**sets, exposure_s=0.01, lag_tau_s=0)
    assert (none.lag_tau_s, none.lag_tau_source, none.estimator.lag_tau_s) == (0.0, "none", 0.0)
    with pytest.raises(DataError, match="lag_tau_s"):
        fit_lagged_gls(**sets, exposure_s=0.01, lag_tau_s=-1)
    with pytest.raises(DataError, match="one entry per calibration set"):
        fit_lagged_gls(sets["h"], sets["t_s"][:1], sets["force_t_s"], sets["force_n"], exposure_s=0.01)


def test_one_fit_set_is_split_in_blocks():
    sets = synthetic_sets(0.3, n_sets=1, duration_s=16.0)
    assert fit_lagged_gls(**sets, exposure_s=0.01).lag_tau_s == pytest.approx(0.3, rel=0.2)


def test_first_order_lag_on_uniform_and_irregular_clocks():
    t = np.arange(0, 2, 1e-3)
    x = (t > 0.5).astype(float)[:, None]
    y = first_order_lag(t, x, 0.2)
    assert y[np.searchsorted(t, 0.7), 0] == pytest.approx(1 - np.exp(-1), abs=0.01)
    keep = np.sort(np.random.default_rng(0).choice(t.size, 800, replace=False))
    assert first_order_lag(t[keep], x[keep], 0.2)[-1, 0] == pytest.approx(y[-1, 0], abs=0.01)


# --- the nail_gls source: simulated station and recorded sessions ------------------------------------

@pytest.mark.parametrize("tau_load_s, tau_unload_s", [(0.15, 0.25), (0.4, 0.6)])
def test_calibration_fits_the_fingers_time_constant(tau_load_s, tau_unload_s):
    src = registry.build("sensor", {**FAST, "tau_load_s": tau_load_s, "tau_unload_s": tau_unload_s})
    rep = src.calibrate(("index",), seed=3)
    truth = 0.5 * (tau_load_s + tau_unload_s)
    m = rep["fingers"]["index"]
    assert m["lag_tau_source"] == "fitted" and m["lag_tau_s"] == pytest.approx(truth, rel=0.25)
    assert rep["lag_tau_s"] == m["lag_tau_s"] and src.estimators_["index"].lag_tau_s == m["lag_tau_s"]
    assert m["lag_cv_rms_n"] < m["lag_cv_rms_uncompensated_n"]


def test_the_fit_does_not_see_the_simulators_time_constants():
    """Sets filmed with a slow finger, fitted by a source configured with other (default) constants."""
    slow = registry.build("sensor", {**FAST, "tau_load_s": 0.4, "tau_unload_s": 0.6})
    fitter = registry.build("sensor", FAST)                              # tau_load_s 0.15, tau_unload_s 0.25
    fitter.calibration_set = slow.calibration_set
    tau = fitter.calibrate(("index",), seed=3)["fingers"]["index"]["lag_tau_s"]
    assert tau == pytest.approx(0.5, rel=0.25)


def test_recorded_sessions_fit_the_time_constant_too(tmp_path):
    sim = registry.build("sensor", {**FAST, "tau_load_s": 0.4, "tau_unload_s": 0.6})
    finger = sim.finger_model("index", 4)
    sets = [sim.calibration_set(finger, 4, k) for k in range(3)]
    sessions = [RecordedSession(FrameRecording(s["frames"], s["t_s"], f"set{k}.avi", "sim"),
                                ForceLog(s["force_t_s"], s["force_reading_n"], f"set{k}.csv"))
                for k, s in enumerate(sets)]
    rec = registry.build("sensor", FAST)                                  # default (wrong) finger constants
    rep = rec.calibrate_recorded(sessions, "index")
    m = rep["fingers"]["index"]
    assert m["lag_tau_source"] == "fitted" and m["lag_tau_s"] == pytest.approx(0.5, rel=0.25)
    assert rep["lag_tau_s"] == m["lag_tau_s"]
    # a normal-only log: the time constant from the one axis
    normal = [RecordedSession(s.video, ForceLog(s.force.t_s, s.force.force_n[:, :1], s.force.source), s.name)
              for s in sessions]
    m1 = registry.build("sensor", FAST).calibrate_recorded(normal, "index")["fingers"]["index"]
    assert m1["axes"] == ["normal"] and m1["lag_tau_s"] == pytest.approx(0.5, rel=0.3)
    # saved and loaded: the fitted time constant comes back, estimates agree
    rec.save(tmp_path)
    fresh = registry.build("sensor", FAST)
    back = fresh.load(tmp_path, fingers=("index",))
    assert fresh.estimators_["index"].lag_tau_s == m["lag_tau_s"] and back["lag_tau_s"] == m["lag_tau_s"]
    assert back["fingers"]["index"]["lag_tau_source"] == "fitted"
    a = rec.estimate_frames("index", sets[2]["frames"], sets[2]["t_s"])
    b = fresh.estimate_frames("index", sets[2]["frames"], sets[2]["t_s"])
    assert np.array_equal(a.force_n, b.force_n, equal_nan=True)
    # a fixed lag_tau_s replaces the saved one
    fixed = registry.build("sensor", {**FAST, "lag_tau_s": 0.3})
    assert fixed.load(tmp_path, fingers=("index",))["lag_tau_s"] == 0.3
    assert fixed.estimators_["index"].lag_tau_s == 0.3
    # a model file saved before the time constant was fitted: keeps its own, with a warning
    path = tmp_path / "gls_index.npz"
    arrays, meta = load_arrays(path, FILE_KIND)
    meta["extra"].pop("lag")
    meta["extra"]["report"].pop("lag_tau_s")
    meta["estimator"]["params"]["lag_tau_s"] = 0.2
    save_arrays(path, FILE_KIND, arrays, meta)
    old = registry.build("sensor", FAST)
    with pytest.warns(UserWarning, match="saved before the coloration time constant was fitted"):
        rep_old = old.load(tmp_path, fingers=("index",))
    assert old.estimators_["index"].lag_tau_s == 0.2
    assert rep_old["lag_tau_s"] == 0.2 and rep_old["fingers"]["index"]["lag_tau_source"] == "saved"


@pytest.mark.parametrize("over, tau, source", [({"lag_tau_s": 0.3}, 0.3, "fixed"), ({"lag_tau_s": 0}, 0.0, "none"),
                                               ({"lag_compensation": False}, 0.0, "none")])
def test_fixed_or_no_compensation_at_the_station(over, tau, source):
    src = registry.build("sensor", {**FAST, "calib_duration_s": 6.0, **over})
    m = src.calibrate(("index",), seed=1)["fingers"]["index"]
    assert (m["lag_tau_s"], m["lag_tau_source"], src.estimators_["index"].lag_tau_s) == (tau, source, tau)
    assert m["lag_cv_rms_n"] is None and 0 < m["rms_n"] < 1.5


def test_config_default_is_auto(compose):
    cfg = compose([])
    assert cfg.sensor.lag_tau_s == "auto"
    assert registry.build("sensor", cfg.sensor).lag_tau_s == "auto"
    assert registry.build("sensor", {"name": "nail_gls", "lag_tau_s": 0.2}).lag_tau_s == 0.2
