"""OpenCV nail pipeline: registration undoes jitter, invalid frames are flagged, bad input fails."""

from __future__ import annotations

import numpy as np
import pytest

from forcelfd.errors import DataError
from sensors.nail_camera import Illumination, SensorModel, make_finger, pose_track, render_frames
from sensors.nail_pipeline import REASONS, NailPipeline

S = 64
LIGHT = Illumination(flicker=0.0)


@pytest.fixture(scope="module")
def finger():
    return make_finger("index", 0, S)


@pytest.fixture(scope="module")
def pipe(finger):
    rng = np.random.default_rng(0)
    f = np.column_stack([rng.uniform(0, 8, 60), rng.uniform(-1, 1, (60, 2))])
    poses = pose_track(60, 30.0, rng, shift_px=1.0, rot_deg=2.0, scale=0.02)
    return NailPipeline().fit(render_frames(finger, f, poses, LIGHT, SensorModel(), rng))


def test_pipeline_undoes_known_jitter(finger, pipe):
    forces = np.array([[0.0, 0, 0], [6.0, 0, 0]])
    rest, pressed = pipe.transform(render_frames(finger, forces, np.zeros((2, 4)), LIGHT, None, None)).h
    signal = np.abs(pressed - rest)
    poses = np.array([[4, -3, np.deg2rad(12), np.log(1.08)], [-5, 2, np.deg2rad(-10), np.log(0.93)],
                      [3, 4, np.deg2rad(5), 0.0]])
    f = np.tile(forces[1], (len(poses), 1))
    res = pipe.transform(render_frames(finger, f, poses, LIGHT, None, None))
    assert res.valid.all() and np.all(res.iou > 0.95)
    # the registration is the inverse of the pose: camera->normalised composed with canonical->camera
    for A, (dx, dy, th, ls) in zip(res.affine, poses):
        rot = A[:, :2]
        scale = np.sqrt(abs(np.linalg.det(rot)))
        ref_scale = np.sqrt(abs(np.linalg.det(pipe.transform(
            render_frames(finger, f[:1], np.zeros((1, 4)), LIGHT, None, None)).affine[0][:, :2])))
        assert scale * np.exp(ls) == pytest.approx(ref_scale, rel=0.03)
        angle = np.arctan2(rot[1, 0], rot[0, 0])
        assert np.rad2deg(angle) == pytest.approx(np.rad2deg(th), abs=1.5)
    # and the colour vector hardly moves compared with what 6 N does to it
    drift = np.abs(res.h - pressed).mean(axis=0)
    assert np.median(drift / np.maximum(signal, 1e-3)) < 0.1


def test_invalid_frames_are_flagged_with_reasons(finger, pipe):
    f = np.full((1, 3), 2.0) * [1, 0, 0]
    ok = render_frames(finger, f, np.zeros((1, 4)), LIGHT, SensorModel(), np.random.default_rng(1))[0]
    blank = np.full_like(ok, 70)
    edge = render_frames(finger, f, np.array([[30, 0, 0, 0]]), LIGHT, None, None)[0]
    bright = render_frames(finger, f, np.zeros((1, 4)), Illumination(gain=2.5, flicker=0.0), None, None)[0]
    dark = render_frames(finger, f, np.zeros((1, 4)), Illumination(gain=0.08, flicker=0.0), None, None)[0]
    occ = np.array([[0, 0, S, S * 0.55]])
    covered = render_frames(finger, f, np.zeros((1, 4)), LIGHT, None, None, occlusion=occ)[0]
    res = pipe.transform(np.stack([ok, blank, edge, bright, dark, covered]))
    assert res.reason[:5] == ("", "finger not found", "finger out of view", "saturated", "underexposed")
    assert res.reason[5] in ("bad registration", "finger not found")
    assert set(res.reason) - {""} <= set(REASONS)
    assert list(res.valid) == [True, False, False, False, False, False]
    assert np.all(np.isfinite(res.h[0])) and np.all(np.isnan(res.h[1:]))    # never a colour of zero


def test_white_balance_carries_calibration_across_stations(finger, pipe):
    f = np.array([[4.0, 0.5, 0.0]])
    h_cal = pipe.transform(render_frames(finger, f, np.zeros((1, 4)), LIGHT, None, None)).h[0]
    other = Illumination(gain=0.8, colour_temp=0.08, flicker=0.0)
    frame = render_frames(finger, f, np.zeros((1, 4)), other, None, None)
    plain = NailPipeline(white_balance=False).set_state(pipe.state())
    err_wb = np.abs(pipe.transform(frame).h[0] - h_cal).mean()
    err_plain = np.abs(plain.transform(frame).h[0] - h_cal).mean()
    assert err_wb < 0.3 * err_plain


def test_state_round_trip_and_steps(finger, pipe):
    frames = render_frames(finger, np.full((3, 3), 1.0), np.zeros((3, 4)), LIGHT, None, None)
    again = NailPipeline().set_state({k: v.copy() for k, v in pipe.state().items()})
    assert np.array_equal(again.transform(frames).h, pipe.transform(frames).h)
    assert len(pipe.feature_names()) == pipe.n_features == 3 * pipe.cells_.size
    steps = pipe.steps(frames[0])
    assert steps["aligned"].shape == (48, 48, 3) and steps["mask"].shape == (S, S)
    assert (steps["regions"] >= 0).sum() == pipe.cells_.size * (48 // 12) ** 2
    with pytest.raises(DataError, match="does not fit this pipeline"):
        NailPipeline(grid=8).set_state(pipe.state())


@pytest.mark.parametrize("frames, match", [
    (np.zeros((2, 64, 64, 3), np.float32), "dtype uint8"),
    (np.zeros((2, 64, 64), np.uint8), r"shape \(N, S, S, 3\)"),
    (np.zeros((2, 64, 48, 3), np.uint8), r"shape \(N, S, S, 3\)"),
])
def test_bad_frames_are_a_clear_error(pipe, frames, match):
    with pytest.raises(DataError, match=match):
        pipe.transform(frames)


def test_unfitted_pipeline_and_bad_grid():
    with pytest.raises(DataError, match="call fit"):
        NailPipeline().transform(np.zeros((1, 64, 64, 3), np.uint8))
    with pytest.raises(DataError, match="multiple of grid"):
        NailPipeline(norm_size_px=48, grid=7)
    with pytest.raises(DataError, match="no fingertip was found"):
        NailPipeline().fit(np.full((3, 64, 64, 3), 70, np.uint8))
