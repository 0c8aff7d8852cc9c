"""Recorded nail-camera sessions: readers, writers, synchronisation, calibration on recordings, the CLI."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from forcelfd import registry
from forcelfd.errors import DataError, FileFormatError
from sensors.nail_camera import exposure_average
from sensors.nail_gls import NotCalibratedError
from sensors.nail_cli import main
from sensors.nail_recording import (EXAMPLE_SESSIONS, ForceLog, FrameRecording, RecordedSession, load_session,
                                    make_example, read_camera, read_force_log, read_video, synchronise,
                                    sidecar_path, write_force_log, write_frame_times, write_video)

pytestmark = pytest.mark.xdist_group("test_nail_recording")  # one xdist worker: its module fixtures are made once

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "nail_recording"
CALIB = [(EXAMPLE / f"calib_{k}.avi", EXAMPLE / f"calib_{k}.force.csv") for k in (1, 2, 3)]
FAST = {"name": "nail_gls", "image_size_px": 48, "calib_duration_s": 8.0, "norm_size_px": 36, "region_grid": 9,
        "oracle": False}


def run(argv):
    """``main(argv)`` with its stdout and stderr captured: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def calibrate_argv(pairs, out):
    return ["calibrate", *[x for v, f in pairs for x in ("--video", v, "--force", f)], "--finger", "index",
            "--out", out]


@pytest.fixture(scope="module")
def example_model(tmp_path_factory):
    out = tmp_path_factory.mktemp("models")
    rc, stdout, stderr = run(calibrate_argv(CALIB, out))
    assert rc == 0, stderr
    return out, stdout


@pytest.fixture(scope="module")
def example_sessions():
    return [load_session(v, f, size_px=64) for v, f in CALIB]


# --- the shipped example, end to end --------------------------------------------------------------

def test_example_is_small_and_complete():
    files = sorted(p.name for p in EXAMPLE.iterdir() if p.suffix in (".avi", ".csv"))
    assert files == sorted(f"{n}{ext}" for n, *_ in EXAMPLE_SESSIONS for ext in (".avi", ".frames.csv", ".force.csv"))
    assert sum(p.stat().st_size for p in EXAMPLE.iterdir()) < 2e6


def test_calibrate_cli_on_the_example(example_model):
    """Fit on calib_1, calib_2, validate on calib_3; Lin et al.: 0.3012 N RMS, "usually ... around 8 %"."""
    out, stdout = example_model
    assert {p.name for p in out.iterdir()} >= {"gls_index.npz", "sensor.json", "calibration_report_index.json",
                                               "fig05_segmentation_index.png", "fig06_gls_validation_index.png"}
    assert all((out / f).stat().st_size > 10_000 for f in ("fig05_segmentation_index.png",
                                                           "fig06_gls_validation_index.png"))
    rep = json.loads((out / "calibration_report_index.json").read_text())
    m = rep["fingers"]["index"]
    assert m["validate_session"] == "calib_3" and [s["role"] for s in m["sessions"]] == ["train", "train", "validate"]
    assert [round(s["force_rate_hz"]) for s in m["sessions"]] == [1000, 500, 250]          # any log rate
    assert all(s["time_source"].startswith("sidecar") for s in m["sessions"])
    assert all(s["n_valid"] > 0.7 * s["n_frames"] for s in m["sessions"])
    assert 0 < m["rms_n"] < 0.3 and m["rms_normal_pct_range"] < 8 and m["range_normal_n"] > 7
    assert m["train_rms_n"] < m["rms_n"] * 1.5
    row = next(line for line in stdout.splitlines() if line.startswith("index"))
    assert f"{m['rms_n']:.4g}" in row and "calib_3" in row


def test_estimate_cli_on_the_example_grasp(example_model, tmp_path):
    """The model from the calibration station, on a grasp under the demonstration station's light."""
    out, _ = example_model
    csv = tmp_path / "forces.csv"
    rc, stdout, stderr = run(["estimate", "--video", EXAMPLE / "grasp.avi", "--model", out, "--out", csv,
                              "--force", EXAMPLE / "grasp.force.csv"])
    assert rc == 0, stderr
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t_s", "normal_n", "shear_x_n", "shear_y_n"] and header[-2:] == ["valid", "reason"]
    est = np.genfromtxt(csv, delimiter=",", skip_header=1, usecols=range(8))
    frames_t = np.loadtxt(EXAMPLE / "grasp.frames.csv", skiprows=1)
    assert np.allclose(est[:, 0], frames_t)
    valid = est[:, 7] == 1
    assert valid.mean() > 0.8 and np.all(np.isnan(est[~valid, 1]))
    log = read_force_log(EXAMPLE / "grasp.force.csv")
    truth = exposure_average(log.t_s, log.force_n, est[:, 0], 0.01)
    rms_normal = np.sqrt(np.mean((est[valid, 1] - truth[valid, 0]) ** 2))
    assert rms_normal < 0.4 and np.ptp(truth[:, 0]) > 3
    assert f"{rms_normal:.4g}" in stdout                                                  # printed RMS agrees


def test_shipped_example_is_what_the_script_writes(tmp_path):
    make_example(tmp_path, only=("grasp",))
    for ext in (".frames.csv", ".force.csv"):
        assert (tmp_path / f"grasp{ext}").read_bytes() == (EXAMPLE / f"grasp{ext}").read_bytes()
    new, shipped = read_video(tmp_path / "grasp.avi"), read_video(EXAMPLE / "grasp.avi")
    assert np.array_equal(new.t_s, shipped.t_s)
    assert np.abs(new.frames.astype(int) - shipped.frames.astype(int)).mean() < 0.5


# --- the recorded path is the calibration station's ------------------------------------------------

def test_recorded_calibration_matches_the_simulated_station(tmp_path):
    """The station's own sets, as recordings (frames, frame times, 1 kHz log), give the same model."""
    sim = registry.build("sensor", FAST)
    rep = sim.calibrate(("index",), seed=5)["fingers"]["index"]
    sets = [sim.calibration_set(sim.fingers_["index"], 5, k) for k in range(sim.calib_n_sets)]
    sessions = [RecordedSession(FrameRecording(s["frames"], s["t_s"], f"set{k}.avi", "sim"),
                                ForceLog(s["force_t_s"], s["force_reading_n"], f"set{k}.csv"))
                for k, s in enumerate(sets)]
    rec = registry.build("sensor", FAST)
    got = rec.calibrate_recorded(sessions, "index")["fingers"]["index"]
    assert np.array_equal(rec.estimators_["index"].M_, sim.estimators_["index"].M_)
    assert got["rms_n"] == rep["rms_n"] and got["validate_session"] == "set2"
    # a held-out session chosen by name: another model, another validation
    other = registry.build("sensor", FAST).calibrate_recorded(sessions, "index", validate="set0")["fingers"]["index"]
    assert other["validate_session"] == "set0" and other["rms_n"] != got["rms_n"]
    # saved and loaded: the same estimates; no simulated finger to measure
    rec.save(tmp_path)
    fresh = registry.build("sensor", FAST)
    fresh.load(tmp_path, fingers=("index",))
    a = rec.estimate_frames("index", sets[2]["frames"], sets[2]["t_s"])
    b = fresh.estimate_frames("index", sets[2]["frames"], sets[2]["t_s"])
    assert np.array_equal(a.force_n, b.force_n, equal_nan=True) and a.valid.mean() > 0.8
    with pytest.raises(NotCalibratedError, match="calibrated on recorded sessions"):
        fresh.measure("index", sets[0]["force_t_s"], sets[0]["force_reading_n"], seed=0)
    with pytest.raises(NotCalibratedError, match="'thumb' is not calibrated"):
        fresh.estimate_frames("thumb", sets[2]["frames"], sets[2]["t_s"])
    with pytest.raises(DataError, match="expected image_size_px = 48"):
        fresh.estimate_frames("index", np.zeros((2, 64, 64, 3), np.uint8), [0.0, 0.1])
    with pytest.raises(DataError, match="at least 2"):
        rec.calibrate_recorded(sessions[:1], "index")
    with pytest.raises(DataError, match="no session named 'set9'"):
        rec.calibrate_recorded(sessions, "index", validate="set9")


def test_normal_only_logs_give_a_normal_only_model(example_sessions):
    """One session logs the normal force alone: the model is normal-only, shear unmeasured (inf variance)."""
    s0 = example_sessions[0]
    normal_only = RecordedSession(s0.video, ForceLog(s0.force.t_s, s0.force.force_n[:, 0], "normal.csv"), "n0")
    src = registry.build("sensor", {"name": "nail_gls", "oracle": False})
    rep = src.calibrate_recorded([normal_only, *example_sessions[1:]], "index")
    m = rep["fingers"]["index"]
    json.dumps(rep, allow_nan=False)
    assert m["axes"] == ["normal"] and m["rms_shear_x_n"] is None and m["rms_n"] == m["rms_normal_n"] < 0.4
    v = example_sessions[2].video
    est = src.estimate_frames("index", v.frames, v.t_s)
    ok = est.valid
    assert np.all(est.force_n[ok, 1:] == 0) and np.all(np.isinf(est.force_cov[ok, 1, 1]))
    assert np.all(np.isfinite(est.force_cov[ok, 0, 0]))


# --- readers and writers ---------------------------------------------------------------------------

def test_force_log_round_trip_and_other_layouts(tmp_path):
    t = 5.0 + np.arange(50) / 200.0
    f = np.column_stack([np.linspace(0, 4, 50), np.sin(t), np.cos(t)])
    log = read_force_log(write_force_log(tmp_path / "a.csv", t, f))
    assert np.allclose(log.t_s, t) and np.allclose(log.force_n, f, atol=1e-4) and log.rate_hz == pytest.approx(200)
    normal = read_force_log(write_force_log(tmp_path / "n.csv", t, f[:, 0]))
    assert normal.force_n.shape == (50, 1)
    (tmp_path / "nano17.csv").write_text("# a foreign logger\nstamp,Fz,Tx\n0.0,1.5,9\n0.013,1.7,9\n0.02,1.6,9\n")
    other = read_force_log(tmp_path / "nano17.csv", columns=("stamp", "Fz"))
    assert np.allclose(other.t_s, [0, 0.013, 0.02]) and np.allclose(other.force_n[:, 0], [1.5, 1.7, 1.6])
    (tmp_path / "alias.csv").write_text("normal,time\n1.0,0.1\n2.0,0.2\n")           # aliases, any order
    assert np.allclose(read_force_log(tmp_path / "alias.csv").t_s, [0.1, 0.2])


@pytest.mark.parametrize("text, error, match", [
    ("t_s,normal_n\n0.0,1\n0.002,1\n0.001,1\n", DataError, r"not sorted: data row 3 \(t = 0.001 s\) comes after"),
    ("t_s,normal_n\n0.0,1\n0.001,1\n0.001,1\n", DataError, r"duplicate time stamps: t = 0.001 s at data rows 2 and 3"),
    ("t_s,normal_n\n0.0,1\nnan,1\n", DataError, "non-finite value at data row 2"),
    ("t_s,normal_n\n0.0,1\n0.1,inf\n", DataError, "non-finite force at data row 2"),
    ("t_s,shear_x_n,shear_y_n\n0,1,1\n1,1,1\n", FileFormatError, "neither t_s,normal_n nor"),
    ("t_s,normal_n,shear_x_n\n0,1,1\n1,1,1\n", FileFormatError, "neither t_s,normal_n nor"),
    ("t_s,Fz\n0,1\n1,1\n", FileFormatError, r"unknown column\(s\) \['Fz'\].*--force-columns"),
    ("t_s,normal_n,normal\n0,1,1\n1,1,1\n", FileFormatError, "appears twice"),
    ("0.0,1.0\n0.1,1.0\n", FileFormatError, "must be a header"),
    ("t_s;normal_n\n0;1\n", FileFormatError, "expected comma-separated"),
    ("t_s,normal_n\n0,1\n1,1,3\n", FileFormatError, "columns"),
    ("t_s,normal_n\n0,1\n1,abc\n", FileFormatError, "abc"),
    ("t_s,normal_n\n", FileFormatError, "no rows"),
    ("t_s,normal_n\n0,1\n", DataError, "at least 2"),
])
def test_bad_force_logs_name_the_file_and_the_problem(tmp_path, text, error, match):
    path = tmp_path / "log.csv"
    path.write_text(text)
    with pytest.raises(error, match=match) as info:
        read_force_log(path)
    assert str(path) in str(info.value)


def test_missing_or_unreadable_inputs(tmp_path):
    with pytest.raises(FileFormatError, match=f"{tmp_path / 'nope.avi'}: no such video file"):
        read_video(tmp_path / "nope.avi")
    with pytest.raises(FileFormatError, match="no such force log file"):
        read_force_log(tmp_path / "nope.csv")
    (tmp_path / "bad.avi").write_bytes(b"not a video" * 100)
    with pytest.raises(FileFormatError, match=f"{tmp_path / 'bad.avi'}: OpenCV cannot open it as a video"):
        read_video(tmp_path / "bad.avi")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(FileFormatError, match="bin.csv: cannot be read as a text CSV"):
        read_force_log(tmp_path / "bin.csv")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FileFormatError, match="empty: no images"):
        read_video(empty)
    (empty / "0001.png").write_bytes(b"broken")
    with pytest.raises(FileFormatError, match="0001.png: not an image OpenCV can read"):
        read_video(empty)


def _frames(n, h=32, w=40):
    """Frames whose brightness codes their index; red left and blue right margins of 4 px."""
    f = np.zeros((n, h, w, 3), np.uint8)
    f[:] = (20 + 10 * np.arange(n))[:, None, None, None]
    f[:, :, :4] = (0, 0, 255)
    f[:, :, -4:] = (255, 0, 0)
    return f


def test_frame_time_sources_crop_and_resize(tmp_path):
    frames = _frames(6)
    video = write_video(tmp_path / "v.avi", frames, 30.0)
    rec = read_video(video, offset_s=2.0, size_px=16)                                    # container time stamps
    assert rec.time_source == "container" and np.allclose(rec.t_s, 2.0 + np.arange(6) / 30.0)
    assert rec.frames.shape == (6, 16, 16, 3)
    centre = rec.frames.reshape(6, -1, 3).mean(axis=1)
    assert np.allclose(centre, (20 + 10 * np.arange(6))[:, None], atol=6)             # margins cropped away
    assert np.allclose(read_video(video, fps=10.0).t_s, np.arange(6) / 10.0)            # frame rate override
    stamps = 50.0 + np.cumsum(np.full(6, 0.031))
    write_frame_times(tmp_path / "v.frames.csv", stamps)                                 # found next to the video
    rec = read_video(video, offset_s=-0.01)
    assert rec.time_source == "sidecar v.frames.csv" and np.allclose(rec.t_s, stamps - 0.01)
    roi = read_video(video, roi=(0, 0, 8, 32))                                           # the red margin and more
    assert roi.frames.shape == (6, 8, 8, 3) and roi.frames[0, :, :4, 2].mean() > 200
    with pytest.raises(DataError, match="roi: .* does not lie inside the 40 x 32 px frames"):
        read_video(video, roi=(30, 0, 20, 20))
    write_frame_times(tmp_path / "short.csv", stamps[:5])
    with pytest.raises(FileFormatError, match="short.csv: 5 time stamps for 6 frames"):
        read_video(video, frame_times=tmp_path / "short.csv")
    (tmp_path / "dup.csv").write_text("t_s\n0\n1\n1\n2\n3\n4\n")
    with pytest.raises(DataError, match="dup.csv: duplicate frame times"):
        read_video(video, frame_times=tmp_path / "dup.csv")


def test_image_folder_in_natural_order(tmp_path):
    folder = tmp_path / "imgs"
    folder.mkdir()
    frames = _frames(3, 24, 24)
    for k, name in zip(range(3), ("img_1.png", "img_2.png", "img_10.png")):
        cv2.imwrite(str(folder / name), frames[k])
    with pytest.raises(FileFormatError, match="no frame times"):
        read_video(folder)
    rec = read_video(folder, fps=20.0)
    assert rec.time_source == "fps" and np.allclose(rec.t_s, [0, 0.05, 0.1])
    assert list(rec.frames[:, 12, 12, 0]) == [20, 30, 40]                                  # 1, 2, 10
    write_frame_times(folder / "frames.csv", [3.0, 3.1, 3.3])
    assert np.allclose(read_video(folder).t_s, [3.0, 3.1, 3.3])
    cv2.imwrite(str(folder / "img_11.png"), np.zeros((20, 24, 3), np.uint8))
    with pytest.raises(FileFormatError, match="img_11.png: frame of shape"):
        read_video(folder, fps=20.0)


def test_camera_reader_and_record_cli(tmp_path):
    """A camera is any cv2.VideoCapture source: here a video file, with a fake clock."""
    video = write_video(tmp_path / "src.avi", _frames(5), 30.0)
    ticks = iter(np.arange(100) * 0.04)
    rec = read_camera(str(video), n_frames=4, clock=lambda: float(next(ticks)))
    assert rec.time_source == "clock" and rec.frames.shape == (4, 32, 40, 3)
    assert np.allclose(rec.t_s, [0.04, 0.08, 0.12, 0.16])
    rc, stdout, stderr = run(["record", "--camera", video, "--duration", "5", "--out", tmp_path / "rec.avi"])
    assert rc == 0, stderr
    back = read_video(tmp_path / "rec.avi")
    assert back.time_source == "sidecar rec.frames.csv" and back.frames.shape == (5, 32, 32, 3)
    with pytest.raises(FileFormatError, match="camera .*nope.avi: cannot be opened"):
        read_camera(str(tmp_path / "nope.avi"), n_frames=1)


def test_a_fast_camera_writes_every_frame(tmp_path):
    """A record of a source read faster than any camera (here a file: thousands of frames per second) keeps
    every frame: the AVI header once rounded the frame period and counted 3 of 5 frames at 2028 fps."""
    frames = _frames(5)
    for fps in (2027.66, 2845.0, 1e5):
        path = write_video(tmp_path / "fast.avi", frames, fps)
        write_frame_times(sidecar_path(path), np.arange(5) / fps)
        assert read_video(path).frames.shape[0] == 5, fps


# --- synchronisation -------------------------------------------------------------------------------

def test_labels_average_the_log_over_each_exposure():
    t_log = np.arange(0, 2000) / 1000.0
    step = (t_log >= 1.0).astype(float)                       # shear x steps to 1 N at 1 s
    log = ForceLog(t_log, np.column_stack([t_log, step, 0 * t_log]), "ramp.csv")        # normal: a 1 N/s ramp
    tf = np.array([-0.5, 0.004, 0.5, 1.0, 1.9955, 3.0])
    video = FrameRecording(np.zeros((6, 16, 16, 3), np.uint8), tf, "v.avi", "sidecar")
    s = synchronise(RecordedSession(video, log), exposure_s=0.01)
    assert np.allclose(s["t_s"], [0.5, 1.0]) and s["n_outside"] == 4                    # exposures inside the log
    assert np.allclose(s["label_n"][:, 0], [0.5, 1.0])
    # [0.995, 1.005] s: 0 N, a 1 ms ramp between samples, then 1 N for 5 ms: a mean of 0.55 N, not a sample
    assert s["label_n"][:, 1] == pytest.approx([0.0, 0.55])
    lagged = synchronise(RecordedSession(video, log), exposure_s=0.01, lag_tau_s=0.2)["fit_n"][:, 0]
    assert np.all(lagged < s["label_n"][:, 0]) and lagged[1] == pytest.approx(1.0 - 0.2, abs=0.02)


def test_non_overlapping_time_ranges(tmp_path):
    """Frames of calib_1 (lab clock 100-110 s) with the grasp's force log (220-226 s)."""
    rc, _, stderr = run(calibrate_argv([(CALIB[0][0], EXAMPLE / "grasp.force.csv"), *CALIB[1:]], tmp_path))
    assert rc == 2
    assert "do not overlap" in stderr and "calib_1.avi" in stderr and "grasp.force.csv" in stderr
    assert not any(tmp_path.iterdir())                                                   # nothing half-written
    rc, _, stderr = run(["calibrate", "--video", CALIB[0][0], "--video", CALIB[1][0], "--force", CALIB[0][1],
                         "--out", tmp_path])
    assert rc == 2 and "one force log per video" in stderr
