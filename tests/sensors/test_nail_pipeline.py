"""OpenCV nail pipeline: registration undoes jitter, invalid frames are flagged, bad input fails."""

from __future__ import annotations

import numpy as np
import pytest

from forcelfd.errors import DataError
from sensors.gls import GLSForceEstimator
from sensors.nail_camera import Illumination, SensorModel, entry_pose, make_finger, pose_track, render_frames
from sensors.nail_pipeline import REASONS, NailPipeline

pytestmark = pytest.mark.xdist_group("test_nail_pipeline")  # one xdist worker: its module fixtures are made once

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


# --- a finger entering from an image edge ---------------------------------------------------------
# A camera close to the nail sees the finger reach in from one border. ``entry_pose`` pushes the
# simulated finger across a border (cut_frac: share of its length beyond it). Frames are compared
# without vignetting: a finger moved ~19 px towards the edge is darkened by the lens fall-off,
# which is photometry that no registration can undo (calibrate with the finger where it will be).

FLAT = Illumination(flicker=0.0, vignetting=0.0)
JITTER = {"shift_px": 1.0, "rot_deg": 2.0, "scale": 0.02}


def station_forces(n, rng):
    """Normal 0-8 N with shears inside a 0.28 friction cone (N)."""
    normal = rng.uniform(0, 8, n)
    return np.column_stack([normal, 0.4 * normal[:, None] * rng.uniform(-0.7, 0.7, (n, 2))])


@pytest.fixture(scope="module")
def calib(finger):
    """Whole-fingertip calibration frames (N = 300, pose jitter, sensor noise) and their forces."""
    rng = np.random.default_rng(10)
    f = station_forces(300, rng)
    poses = pose_track(300, 30.0, rng, **JITTER)
    return render_frames(finger, f, poses, FLAT, SensorModel(), rng), f


@pytest.fixture(scope="module")
def bottom(calib):
    return NailPipeline(finger_enters_from="bottom").fit(calib[0])


def drift(pipe, finger, poses, force=(6.0, 0.0, 0.0)):
    """Median over features of |h - h(canonical pose)| / |h(6 N) - h(0 N)| (noise-free frames)."""
    ref = pipe.transform(render_frames(finger, np.array([[0.0, 0, 0], force]), np.zeros((2, 4)), FLAT, None, None))
    res = pipe.transform(render_frames(finger, np.tile(force, (len(poses), 1)), poses, FLAT, None, None))
    assert res.valid.all(), set(res.reason)
    signal = np.abs(ref.h[1] - ref.h[0])
    return float(np.median(np.abs(res.h - ref.h[1]).mean(axis=0) / np.maximum(signal, 1e-3)))


def test_a_finger_cut_by_its_entry_border_is_valid_only_with_the_option(finger, pipe, bottom):
    rng = np.random.default_rng(11)
    poses = pose_track(40, 30.0, rng, **JITTER) + entry_pose(finger, "bottom", cut_frac=0.2)
    frames = render_frames(finger, station_forces(40, rng), poses, FLAT, SensorModel(), rng)
    plain = pipe.transform(frames)
    assert set(plain.reason) == {"finger out of view"} and np.all(np.isnan(plain.h))
    cut = bottom.transform(frames)
    assert cut.valid.all() and np.all(cut.iou >= bottom.min_iou) and np.all(np.isfinite(cut.h))
    # the same frames with a pipeline of the default (none) keep the default's behaviour exactly
    assert NailPipeline(finger_enters_from="none").set_state(pipe.state()).transform(frames).reason == plain.reason


def test_cut_and_whole_views_give_the_same_colour_vector(finger, bottom):
    """Registration on the distal part: cutting 10-20 % of the finger off adds at most half again to the
    colour drift that the pose jitter alone leaves, and both stay near the whole-fingertip pipeline's
    bound for jitter (0.1 of the 6 N signal, test_pipeline_undoes_known_jitter; measured 0.07-0.09)."""
    poses = pose_track(12, 30.0, np.random.default_rng(12), **JITTER)
    whole = drift(bottom, finger, poses)
    for cut_frac in (0.1, 0.2):
        cut = drift(bottom, finger, poses + entry_pose(finger, "bottom", cut_frac))
        assert cut < 1.5 * whole and cut < 0.12, (cut_frac, cut, whole)


def test_gls_on_cut_frames_agrees_with_the_whole_view(finger, pipe, bottom, calib):
    """A GLS model (eq. 1) fitted on whole-fingertip frames estimates the same forces from frames whose
    proximal 20 % lies beyond the border: held-out RMS within 25 % of the uncut frames' (measured
    over subjects 0-3 at cuts of 10 and 20 %: within 6 %; 150 frames leave a few % of sampling
    noise in an RMS). Registering the distal part rather than the whole fingertip changes the RMS
    by -14 to +22 % over those subjects (other regions), hence the looser second bound."""
    frames, f = calib
    rng = np.random.default_rng(13)
    f_val = station_forces(150, rng)
    poses = pose_track(150, 30.0, rng, **JITTER)
    rms = {}
    for name, p in (("whole", pipe), ("distal", bottom)):
        fit = p.transform(frames)
        est = GLSForceEstimator().fit(fit.h[fit.valid], f[fit.valid])
        for view, shift in (("uncut", 0.0), ("cut", entry_pose(finger, "bottom", 0.2))):
            if name == "whole" and view == "cut":
                continue
            res = p.transform(render_frames(finger, f_val, poses + shift, FLAT, SensorModel(),
                                            np.random.default_rng(14)))
            assert res.valid.mean() > 0.9, (name, view, set(res.reason))
            err = est.predict(res.h)[res.valid] - f_val[res.valid]
            rms[name, view] = float(np.sqrt(np.mean(err ** 2)))
    assert rms["distal", "cut"] < 1.25 * rms["distal", "uncut"], rms
    assert rms["distal", "uncut"] < 1.35 * rms["whole", "uncut"], rms
    assert rms["distal", "cut"] < 0.4, rms                       # Lin et al.: about 0.3 N RMS


@pytest.mark.parametrize("side", ["top", "left", "right"])
def test_a_finger_touching_another_border_is_still_rejected(finger, bottom, side):
    frame = render_frames(finger, np.array([[3.0, 0, 0]]), entry_pose(finger, side, 0.15)[None], FLAT, None, None)
    res = bottom.transform(frame)
    assert res.reason == ("finger out of view",) and not res.valid[0] and np.all(np.isnan(res.h))


def test_entry_border_plus_a_second_border_or_a_deep_cut_is_out_of_view(finger, bottom):
    corner = entry_pose(finger, "bottom", 0.15) + [25, 0, 0, 0]        # also across the right border
    deep = entry_pose(finger, "bottom", 0.45)                         # the distal part itself is cut
    poses = np.stack([entry_pose(finger, "bottom", 0.15), corner, deep])
    res = bottom.transform(render_frames(finger, np.full((3, 3), 2.0) * [1, 0, 0], poses, FLAT, None, None))
    assert res.reason == ("", "finger out of view", "finger out of view")


def test_auto_takes_the_side_per_frame(finger, calib):
    auto = NailPipeline(finger_enters_from="auto").fit(calib[0])
    assert auto.state()["entry_side"] == 1                           # no calibration frame touched a border: bottom
    sides = ("bottom", "top", "left", "right")
    res = auto.transform(render_frames(finger, np.full((4, 3), 6.0) * [1, 0, 0],
                                       np.stack([entry_pose(finger, s, 0.15) for s in sides]), FLAT, None, None))
    assert res.valid.all(), res.reason
    ref = auto.transform(render_frames(finger, np.array([[6.0, 0, 0]]), np.zeros((1, 4)), FLAT, None, None)).h[0]
    assert np.all(np.abs(res.h - ref).mean(axis=1) < 1.0)         # deg / % of H, S, V: the same fingertip
    corner = entry_pose(finger, "bottom", 0.15) + [25, 0, 0, 0]
    res = auto.transform(render_frames(finger, np.array([[2.0, 0, 0]]), corner[None], FLAT, None, None))
    assert res.reason == ("finger out of view",)


def test_auto_learns_the_side_from_calibration_frames(finger):
    """Calibrated with the finger entering from the top, a whole fingertip pointing down is read tip first."""
    rng = np.random.default_rng(15)
    poses = pose_track(30, 30.0, rng, **JITTER) + entry_pose(finger, "top", 0.1)
    auto = NailPipeline(finger_enters_from="auto").fit(render_frames(finger, station_forces(30, rng), poses, FLAT,
                                                                        SensorModel(), rng))
    again = NailPipeline(finger_enters_from="auto").set_state(auto.state())
    assert auto.entry_ == again.entry_ == 0                          # top
    down = np.array([[0.0, 0.0, np.pi, 0.0]])                         # whole fingertip, tip down, no border touched
    f = np.array([[4.0, 0.5, 0]])
    res = again.transform(render_frames(finger, f, down, FLAT, None, None))
    cut = again.transform(render_frames(finger, f, entry_pose(finger, "top", 0.1)[None], FLAT, None, None))
    assert res.valid[0] and cut.valid[0] and np.abs(res.h - cut.h).mean() < 1.0


def test_bad_entry_options():
    with pytest.raises(DataError, match="finger_enters_from must be one of"):
        NailPipeline(finger_enters_from="below")
    with pytest.raises(DataError, match="distal_widths must be at least 1"):
        NailPipeline(finger_enters_from="bottom", distal_widths=0.5)
    with pytest.raises(DataError, match="side must be one of"):
        entry_pose(make_finger("index", 0, 32), "front")


# --- through nail_gls and the recording command line ---------------------------------------------

def write_cut_session(folder, name, seed):
    """A recorded-looking session (MJPG video, frame times, 500 Hz force log) of a finger entering
    from the bottom edge, its proximal 15 % beyond it: what a webcam close to the nail records."""
    from sensors.nail_camera import asymmetric_lag, exposure_average
    from sensors.nail_recording import write_force_log, write_frame_times, write_video

    rng = np.random.default_rng(seed)
    t = np.arange(0, 8, 0.002)
    phase = 2 * np.pi * t / 4 + rng.uniform(0, np.pi)
    normal = 3.5 * (1 - np.cos(2 * np.pi * t / 4))
    f = np.column_stack([normal, 0.3 * normal * np.cos(phase), 0.3 * normal * np.sin(phase)])
    tf = 0.1 + np.arange(int(7.7 * 30)) / 30
    seen = exposure_average(t, asymmetric_lag(t, f, 0.15, 0.25), tf, 0.01)
    finger = make_finger("index", 0, S, nonlinearity=0.6)
    poses = pose_track(tf.size, 30.0, rng, **JITTER) + entry_pose(finger, "bottom", 0.15)
    frames = render_frames(finger, seen, poses, Illumination(flicker=0.005), SensorModel(jpeg_quality=0), rng)
    video = write_video(folder / f"{name}.avi", frames, 30.0)
    write_frame_times(folder / f"{name}.frames.csv", tf)
    return video, write_force_log(folder / f"{name}.force.csv", t, f + 0.005 * rng.standard_normal(f.shape))


@pytest.mark.slow
def test_recording_cli_calibrates_a_finger_entering_from_an_edge(tmp_path):
    """``--set finger_enters_from=bottom`` reaches the pipeline through nail_gls; without it every
    frame is "finger out of view" and there is nothing to fit."""
    import contextlib
    import io
    import json

    from forcelfd import registry
    from forcelfd.errors import ConfigError, FileFormatError
    from sensors.nail_cli import main

    assert registry.build("sensor", {"name": "nail_gls", "finger_enters_from": "left"}).new_pipeline() \
        .finger_enters_from == "left"
    with pytest.raises(ConfigError, match="finger_enters_from"):
        registry.build("sensor", {"name": "nail_gls", "finger_enters_from": "below"})
    pairs = [write_cut_session(tmp_path, f"edge_{k}", k) for k in (1, 2)]
    argv = ["calibrate", *[str(x) for v, f in pairs for x in ("--video", v, "--force", f)], "--out"]

    def run(args):
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            return main([str(a) for a in args]), err.getvalue()

    rc, err = run(argv + [tmp_path / "plain"])
    assert rc == 2 and "finger out of view (231)" in err and "needs finger_enters_from" in err
    out = tmp_path / "edge"
    rc, err = run(argv + [out, "--set", "finger_enters_from=bottom"])
    assert rc == 0, err
    m = json.loads((out / "calibration_report_index.json").read_text())["fingers"]["index"]
    assert all(s["n_valid"] > 0.9 * s["n_synchronised"] for s in m["sessions"])
    # one 7.7 s training session: the same sessions filmed uncut through the default pipeline give
    # 0.315 N RMS over all axes, 0.44 N normal (cut, as here: 0.313 N, 0.49 N); Lin et al.: 0.3012 N
    assert m["rms_n"] < 0.4 and m["rms_normal_n"] < 0.6 and m["range_normal_n"] > 6
    assert json.loads((out / "sensor.json").read_text())["finger_enters_from"] == "bottom"
    with pytest.raises(FileFormatError, match="other camera/pipeline parameters"):   # a model cut at the distal part
        registry.build("sensor", {"name": "nail_gls"}).load(out, fingers=("index",))
    rc, err = run(["estimate", "--video", pairs[1][0], "--model", out, "--out", tmp_path / "est.csv"])
    assert rc == 0, err
    valid = np.genfromtxt(tmp_path / "est.csv", delimiter=",", skip_header=1, usecols=7)
    assert valid.mean() > 0.9
