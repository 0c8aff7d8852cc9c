"""Simulated nail camera: finger response, coloration dynamics, exposure, image formation."""

from __future__ import annotations

import numpy as np
import pytest

from forcelfd.errors import DataError
from sensors.nail_camera import (BACKGROUND_DN, Illumination, SensorModel, asymmetric_lag, exposure_average,
                                 frame_times, make_finger, pose_track, render_frames)

S = 48


def test_fingers_are_seeded_and_differ():
    a, b = make_finger("index", 3, S), make_finger("index", 3, S)
    assert np.array_equal(a.fields, b.fields) and np.array_equal(a.weights, b.weights)
    other_seed, thumb = make_finger("index", 4, S), make_finger("thumb", 3, S)
    assert not np.allclose(a.fields, other_seed.fields)
    assert thumb.alpha.sum() > a.alpha.sum()          # the thumb is wider


def test_response_is_smooth_saturating_and_mixed():
    finger = make_finger("index", 0, S, nonlinearity=1.0)
    f = np.array([[0, 0, 0], [2, 0, 0], [4, 0, 0], [8, 0, 0]], float)
    r = finger.response(f)
    assert np.allclose(r[0], 0)
    slope_low, slope_high = (r[2] - r[1]) / 2, (r[3] - r[2]) / 4
    assert np.all(np.abs(slope_high) < np.abs(slope_low))          # saturates
    linear = make_finger("index", 0, S, nonlinearity=0.0).response(f)
    assert np.allclose(linear[3], 2 * linear[2])
    # no pixel is a force sensor on its own: each finger pixel mixes several fields
    fields = np.abs(finger.fields).reshape(finger.n_fields, -1, 3).sum(axis=2)
    assert np.median((fields > 1.0).sum(axis=0)[finger.alpha.ravel() > 0.5]) >= 2


def test_asymmetric_lag_has_the_loading_and_unloading_time_constants():
    t = np.arange(0, 4, 0.001)
    f = np.where((t >= 1) & (t < 2.5), 5.0, 0.0)[:, None]
    s = asymmetric_lag(t, f, 0.15, 0.30)[:, 0]
    up = s[np.searchsorted(t, 1.0 + 0.15)] / 5
    down = s[np.searchsorted(t, 2.5 + 0.30)] / s[np.searchsorted(t, 2.5) - 1]
    assert up == pytest.approx(1 - np.exp(-1), abs=0.02)
    assert down == pytest.approx(np.exp(-1), abs=0.02)
    assert np.array_equal(asymmetric_lag(t, f, 0.0, 0.0), f)


def test_lag_is_exact_over_long_records():
    t = np.arange(0, 200, 0.001)        # decays far beyond float range in one product: chunked
    f = np.ones((t.size, 1)) * 2.0
    s = asymmetric_lag(t, np.vstack([np.zeros((1, 1)), f[1:]]), 0.1, 0.1)
    assert np.all(np.isfinite(s)) and s[-1, 0] == pytest.approx(2.0)


def test_exposure_average_and_frame_times():
    t = np.arange(0, 1, 0.001)
    x = np.column_stack([3 * t, np.ones_like(t)])
    tf = frame_times(t, 30.0, 0.01)
    assert np.allclose(np.diff(tf), 1 / 30) and tf[0] >= t[0] + 0.005 and tf[-1] <= t[-1] - 0.005
    avg = exposure_average(t, x, tf, 0.01)
    assert np.allclose(avg[:, 0], 3 * tf) and np.allclose(avg[:, 1], 1.0)


def test_pose_track_has_the_requested_spread():
    p = pose_track(20000, 30.0, np.random.default_rng(0), shift_px=2.0, rot_deg=5.0, scale=0.04, corr_s=0.2)
    assert np.allclose(p.std(axis=0), [2.0, 2.0, np.deg2rad(5.0), 0.04], rtol=0.1)


def test_frames_are_deterministic_noisy_and_lit_by_the_station():
    finger = make_finger("index", 0, S)
    f = np.tile([3.0, 0.5, 0.0], (6, 1))
    poses = np.zeros((6, 4))
    light = Illumination(flicker=0.0)
    a = render_frames(finger, f, poses, light, SensorModel(), np.random.default_rng(1))
    b = render_frames(finger, f, poses, light, SensorModel(), np.random.default_rng(1))
    c = render_frames(finger, f, poses, light, SensorModel(), np.random.default_rng(2))
    assert a.dtype == np.uint8 and a.shape == (6, S, S, 3)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    clean = render_frames(finger, f, poses, light, None, None)
    noise = a.astype(float) - clean
    assert 0.5 < noise.std() < 6 and abs(noise.mean()) < 1.5
    corner = (slice(None), slice(0, 4), slice(0, 4))
    dim = render_frames(finger, f, poses, Illumination(gain=0.5, flicker=0.0), None, None)
    assert dim[corner].mean() == pytest.approx(0.5 * clean[corner].mean(), rel=0.03)
    assert clean[corner].mean() == pytest.approx(BACKGROUND_DN, rel=0.15)      # the grey backdrop


def test_pressing_blanches_the_nail():
    finger = make_finger("index", 0, S)
    light = Illumination(flicker=0.0)
    rest, press = render_frames(finger, np.array([[0, 0, 0], [8, 0, 0]], float), np.zeros((2, 4)), light, None,
                                None).astype(float)
    nail = finger.nail > 0.9
    sat = lambda img: (img.max(axis=2) - img.min(axis=2))[nail].mean()   # noqa: E731
    assert sat(press) < sat(rest) - 5          # paler: less saturated


def test_occluder_and_bad_poses():
    finger = make_finger("index", 0, S)
    occ = np.full((2, 4), np.nan)
    occ[1] = [0, 0, S / 2, S]
    img = render_frames(finger, np.zeros((2, 3)), np.zeros((2, 4)), Illumination(flicker=0.0), None, None,
                        occlusion=occ)
    assert img[1, :, : S // 2 - 1].max() < 40 and img[0, :, : S // 2 - 1].max() > 100
    with pytest.raises(DataError, match="poses must have shape"):
        render_frames(finger, np.zeros((2, 3)), np.zeros((3, 4)), Illumination(), None, None)


def test_time_varying_lag_matches_the_recursion():
    from sensors.nail_camera import ltv_lag

    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.0005, 0.0015, 2000))
    x = rng.normal(size=(t.size, 2))
    tau = rng.choice([0.0004, 0.05], size=x.shape)      # fast samples force several chunks
    s = ltv_lag(t, x, tau, x[0])
    ref = np.empty_like(x)
    ref[0] = x[0]
    for k in range(1, t.size):
        a = np.exp(-(t[k] - t[k - 1]) / tau[k])
        ref[k] = a * ref[k - 1] + (1 - a) * x[k]
    assert np.allclose(s, ref, atol=1e-9)
