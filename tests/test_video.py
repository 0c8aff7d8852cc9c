"""``experiment.video``: the recorder (frames in, an MP4 and a keyframe strip out), the hooks of the tick
loops, the check of the robot before the first stage, and a reduced pickplace run that films itself."""

import math

import numpy as np
import pytest

from forcelfd import video
from helpers import config_runner
from forcelfd.errors import ConfigError
from forcelfd.runner import RunFailed, run_experiment
from forcelfd.video import VideoRecorder, count_frames, require_renderable

pytestmark = pytest.mark.xdist_group("test_video")  # one xdist worker: its module fixtures are made once

# a reduced pickplace run without figures, its demonstrations measured by the thin-film sensor (no camera to
# calibrate or image): the video is of the robot's execution
SMALL = ["+experiment=pickplace", "sensor=flexiforce", "experiment.n_demos=2", "experiment.figures=false"]


def _grey(width_px, height_px):
    return np.full((height_px, width_px, 3), 128, np.uint8)


def test_recorder_writes_a_video_that_reopens_with_its_frames(tmp_path):
    calls = []

    def render(w, h):
        calls.append((w, h))
        return _grey(w, h)

    path = tmp_path / "figures" / "clip.mp4"
    rec = VideoRecorder(path, render, 0.01, fps=20.0, size=(160, 120), keyframes_path=tmp_path / "keys.png")
    with rec:
        for k in range(100):  # 1 s of ticks at 100 Hz
            rec.tick(0.01 * (k + 1), 2.0, 1.9 + 0.01 * math.sin(k), 1.4,
                     key="grasp" if k == 37 else ("lift" if k == 60 else None))
            assert not path.exists()  # written whole at the end, never half
    assert rec.n_frames == 20  # 20 fps of 1 s of simulated time
    assert count_frames(path) == 20
    import cv2

    cap = cv2.VideoCapture(str(path))
    assert cap.get(cv2.CAP_PROP_FRAME_WIDTH) == 160 and cap.get(cv2.CAP_PROP_FRAME_HEIGHT) == 120
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(20.0)
    cap.release()
    # a frame per 1/fps, and one more for the key moment at tick 37, which is between two frames
    assert len(calls) == 21 and set(calls) == {(160, 120)}
    assert set(rec.keyframes) == {"grasp", "lift"} and rec.keyframes["grasp"][0] == pytest.approx(0.38)
    assert (tmp_path / "keys.png").stat().st_size > 0
    assert [p.name for p in path.parent.iterdir()] == ["clip.mp4"]  # no temporary file left


def test_overlay_draws_the_time_and_forces_where_the_text_is(tmp_path):
    rec = VideoRecorder(tmp_path / "x.mp4", _grey, 0.01, size=(320, 240))
    rgb = _grey(320, 240)
    plain = rec.annotate(rgb, 1.0, 2.0, 1.9, None)
    full = rec.annotate(rgb, 1.0, 2.0, 1.9, 1.4, notes=["water  50 g"])
    assert np.array_equal(rgb, _grey(320, 240))  # the input is not drawn on
    text = np.abs(plain[:80, :150].astype(int) - 128).sum(axis=2) > 60
    assert text.sum() > 200  # the time and the forces are written in the top left
    assert np.array_equal(plain[200:, 200:], rgb[200:, 200:])  # away from the overlay, untouched
    # the least force and the note add lines of their own, in the least force's red
    added = np.abs(full.astype(int) - plain.astype(int)).sum(axis=2) > 0
    assert added[45:90, :150].sum() > 100 and not added[90:].any()
    red = (full[..., 0] > 150) & (full[..., 1] < 120) & (full[..., 2] < 120)
    assert red[45:65, :150].sum() > 30 and red.sum() == red[45:65, :150].sum()
    # with a history the strip chart appears in the top right
    with VideoRecorder(tmp_path / "y.mp4", _grey, 0.01, fps=0.1, size=(320, 240)) as fed:
        for k in range(50):
            fed.tick(0.01 * k, 2.0 + 0.02 * k, 1.9, 1.4)
        chart = fed.annotate(rgb, 0.5, 2.0, 1.9, 1.4)
    assert (np.abs(chart[:70, 170:].astype(int) - full[:70, 170:].astype(int)).sum(axis=2) > 0).sum() > 200


def test_an_error_leaves_no_video(tmp_path):
    path = tmp_path / "clip.mp4"
    with pytest.raises(RuntimeError):
        with VideoRecorder(path, _grey, 0.01, size=(64, 48)) as rec:
            rec.tick(0.01, 1.0, 1.0)
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_a_robot_that_cannot_render_is_refused_naming_the_key():
    class Blind:
        pass

    with pytest.raises(ConfigError, match=r"experiment\.video: the robot plugin .*Blind cannot render"):
        require_renderable(Blind(), needed_by="pickplace")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    return config_runner(tmp_path_factory, SMALL, reuse=True)  # each named run once per module


def _filmed(small_run, monkeypatch):
    monkeypatch.setattr(video, "FPS", 5.0)  # a few frames suffice here (runs record 25 per simulated second)
    return small_run(["experiment.video=true"], "video")


@pytest.mark.slow
def test_reduced_pickplace_films_its_execution(small_run, monkeypatch):
    import cv2

    m, out = _filmed(small_run, monkeypatch)
    assert m["lifted"] and m["placed"]
    path = out / "figures" / "pickplace.mp4"
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened()
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == video.SIZE
    ok, frame = cap.read()
    cap.release()
    assert ok and frame.shape == (video.SIZE[1], video.SIZE[0], 3)
    n = count_frames(path)
    assert n == m["video_frames"] and abs(n - m["robot_sim_s"] * 5.0) <= 2
    assert (out / "figures" / "pickplace_keyframes.png").stat().st_size > 10_000
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["pickplace.mp4", "pickplace_keyframes.png"]


@pytest.mark.slow
def test_without_video_nothing_is_rendered_or_written(small_run, monkeypatch):
    from robots.panda import PandaRobot

    def refuse(self, width_px, height_px):
        raise AssertionError("render called without experiment.video")

    filmed, _ = _filmed(small_run, monkeypatch)
    monkeypatch.setattr(PandaRobot, "render", refuse)
    m, out = small_run([], "novideo")
    assert m["lifted"] and "video_frames" not in m
    assert not (out / "figures").exists() or not any((out / "figures").iterdir())
    # and filming changes nothing of the run: the water column and the camera are no physics
    same = {k for k in m if "wall" not in k and k != "config_sha256"}  # the digest: another config (video)
    assert same == {k for k in filmed if "wall" not in k and not k.startswith("video_") and k != "config_sha256"}
    assert {k: m[k] for k in same} == {k: filmed[k] for k in same}


def test_video_on_a_robot_that_cannot_render_fails_before_the_first_stage(small_run, monkeypatch):
    from robots.panda import PandaRobot

    monkeypatch.delattr(PandaRobot, "render")
    with pytest.raises(RunFailed, match=r"experiment\.video: the robot plugin robots\.panda\.PandaRobot cannot render"):
        small_run(["experiment.video=true"], "blind")


@pytest.mark.parametrize("name", ["cup_water", "combined"])
def test_the_other_experiments_check_the_robot_too(compose, tmp_path, monkeypatch, name):
    from robots.panda import PandaRobot

    monkeypatch.delattr(PandaRobot, "render")
    overrides = [f"+experiment={name}", "experiment.video=true"]
    with pytest.raises(RunFailed, match=rf"experiment\.video: .* {name} records a video only"):
        run_experiment(compose(overrides), tmp_path, progress=False)
