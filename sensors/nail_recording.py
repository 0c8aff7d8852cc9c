"""Recorded nail-camera sessions: video and force-log files, their readers and writers, synchronisation.

With these, ``nail_gls`` calibrates on a real finger (a webcam and a force sensor) the way its
calibration station does in simulation (Lin et al. III-A): each frame's force label is the force
log's mean over the frame's exposure, the GLS model is fitted on all sessions but one and
validated on the held-out one, and the RMS report and figures 5 and 6 follow.

Files
-----
**Video**: any file OpenCV's FFMPEG backend reads (``.avi``, ``.mp4``, ``.mkv``...), or a
folder of images (``.png``, ``.jpg``, ``.bmp``, ``.tif``; in name order, numbers compared as
numbers). Frames are cropped to ``roi`` (x, y, width, height px) when given, centre-cropped to a
square, and resized to the sensor's ``image_size_px``.

**Frame time stamps** (s, the middle of each exposure, on the force log's clock), the first of:

1. a sidecar CSV, ``frame_times=`` or found next to the video as ``<video stem>.frames.csv``
   (for an image folder ``<folder>/frames.csv``): a header ``t_s`` and one row per frame;
2. the container's time stamp of each frame (``CAP_PROP_POS_MSEC``, the first frame at 0) when
   they increase strictly, else frame index / the container's frame rate (``CAP_PROP_FPS``);
   for an image folder, index / ``fps``.

``offset_s`` is added to the times: without a sidecar it is the time of the first frame on the
force log's clock; with one, a latency correction (e.g. -0.02 s for frames stamped 20 ms after
the middle of their exposure).

**Force log**: a CSV with a header line and one row per sample, at any rate (it need not be
regular): ``t_s`` (s, strictly increasing) and ``normal_n``, ``shear_x_n``, ``shear_y_n`` (N), or
``normal_n`` alone. Header aliases: ``time_s``/``time``/``t``, and the force names without
``_n``. A log of another layout is read with ``columns=(time, normal[, shear_x, shear_y])``
naming its columns (the others are then ignored). Lines starting with ``#`` are comments.

The writers (:func:`write_video` (MJPG ``.avi`` or ``mp4v`` ``.mp4``), :func:`write_frame_times`,
:func:`write_force_log`) write these formats atomically; :func:`make_example` uses them to write
the simulated example in ``examples/nail_recording/``.

The command line (calibrate, estimate, record) is :mod:`sensors.nail_cli`.
"""

from __future__ import annotations

import dataclasses
import io
import os
import re
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from forcelfd.errors import DataError, FileFormatError
from forcelfd.io import atomic_write
from sensors.nail_camera import asymmetric_lag, exposure_average

__all__ = ["FrameRecording", "ForceLog", "RecordedSession", "read_video", "read_camera", "read_frame_times",
           "read_force_log", "load_session", "synchronise", "write_video", "write_frame_times", "write_force_log",
           "grasp_force", "make_example", "EXAMPLE_SESSIONS", "sidecar_path"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
VIDEO_CODECS = {".avi": "MJPG", ".mp4": "mp4v"}
FORCE_COLUMNS = ("t_s", "normal_n", "shear_x_n", "shear_y_n")
_ALIASES = {"t_s": ("t_s", "time_s", "time", "t"), "normal_n": ("normal_n", "normal"),
            "shear_x_n": ("shear_x_n", "shear_x"), "shear_y_n": ("shear_y_n", "shear_y")}


# --- recordings ------------------------------------------------------------------------------------

def _strictly_increasing(t: np.ndarray, where: str, what: str = "time stamps") -> None:
    """A :class:`DataError` naming the first duplicate or out-of-order time stamp of ``t``."""
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise DataError(f"{where}: {what}: non-finite value at data row {i + 1}")
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size == 0:
        return
    i = int(bad[0])
    if d[i] == 0:
        raise DataError(f"{where}: duplicate {what}: t = {t[i]:.6g} s at data rows {i + 1} and {i + 2} "
                        f"(time stamps must increase strictly)")
    raise DataError(f"{where}: {what} are not sorted: data row {i + 2} (t = {t[i + 1]:.6g} s) comes after row "
                    f"{i + 1} (t = {t[i]:.6g} s) (time stamps must increase strictly)")


@dataclasses.dataclass(frozen=True, eq=False)
class FrameRecording:
    """Camera frames with their time stamps.

    Attributes
    ----------
    frames : ndarray (N, H, W, 3) uint8
        BGR frames (square ``(N, S, S, 3)`` once read with :func:`read_video`).
    t_s : ndarray (N,)
        Mid-exposure time of each frame (s), strictly increasing, on the force log's clock.
    source : str
        Where the frames came from (a path, ``camera 0``).
    time_source : str
        Where the time stamps came from: ``sidecar <path>``, ``container``, ``fps``, ``clock``.
    """

    frames: np.ndarray
    t_s: np.ndarray
    source: str
    time_source: str

    def __post_init__(self) -> None:
        f = np.asarray(self.frames)
        if f.ndim != 4 or f.shape[-1] != 3 or f.dtype != np.uint8 or f.shape[0] == 0:
            raise DataError(f"{self.source}: expected frames (N, H, W, 3) uint8 BGR, got {f.shape} {f.dtype}")
        t = np.asarray(self.t_s, dtype=float)
        if t.shape != (f.shape[0],):
            raise DataError(f"{self.source}: {f.shape[0]} frames but {t.size} time stamps")
        _strictly_increasing(t, self.source, "frame times")
        object.__setattr__(self, "frames", f)
        object.__setattr__(self, "t_s", t)


@dataclasses.dataclass(frozen=True, eq=False)
class ForceLog:
    """A force sensor's log: ``t_s`` (T,) s, strictly increasing, and ``force_n`` (T, 3) or (T, 1) N."""

    t_s: np.ndarray
    force_n: np.ndarray
    source: str

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float)
        f = np.asarray(self.force_n, dtype=float)
        if f.ndim == 1:
            f = f[:, None]
        if t.ndim != 1 or t.size < 2 or f.shape not in ((t.size, 1), (t.size, 3)):
            raise DataError(f"{self.source}: expected t_s (T,) with T >= 2 and force_n (T, 3) or (T, 1), got "
                            f"{t.shape} and {f.shape}")
        _strictly_increasing(t, self.source)
        if not np.all(np.isfinite(f)):
            i = int(np.flatnonzero(~np.all(np.isfinite(f), axis=1))[0])
            raise DataError(f"{self.source}: non-finite force at data row {i + 1}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "force_n", f)

    @property
    def rate_hz(self) -> float:
        """Median sampling rate (Hz)."""
        return float(1.0 / np.median(np.diff(self.t_s)))


@dataclasses.dataclass(frozen=True, eq=False)
class RecordedSession:
    """One recording of a finger: its frames and the force log on the same clock."""

    video: FrameRecording
    force: ForceLog
    name: str = ""

    def __post_init__(self) -> None:
        if not self.name:
            object.__setattr__(self, "name", Path(str(self.video.source)).stem or str(self.video.source))


# --- CSV -----------------------------------------------------------------------------------------

def _read_csv(path: str | os.PathLike, what: str) -> tuple[list[str], np.ndarray]:
    """Header names and the ``(rows, columns)`` float data of a comma-separated file with a header."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such {what} file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (UnicodeDecodeError, OSError) as exc:
        raise FileFormatError(f"{path}: cannot be read as a text CSV {what} ({exc})") from None
    lines = text.splitlines()
    at = next((i for i, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#")), None)
    if at is None:
        raise FileFormatError(f"{path}: empty {what} (no header, no rows)")
    header = [c.strip() for c in lines[at].split(",")]
    if len(header) == 1 and any(sep in lines[at] for sep in (";", "\t")):
        raise FileFormatError(f"{path}: expected comma-separated columns, got the header {lines[at]!r}")
    if all(_is_number(c) for c in header):
        raise FileFormatError(f"{path}: the first line must be a header naming the columns (e.g. "
                              f"{','.join(FORCE_COLUMNS)}), got the numbers {lines[at]!r}")
    if len(set(header)) != len(header) or not all(header):
        raise FileFormatError(f"{path}: empty or repeated column names in the header {header}")
    body = "\n".join(lines[at + 1:])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = np.loadtxt(io.StringIO(body), delimiter=",", comments="#", ndmin=2, dtype=float)
    except ValueError as exc:
        raise FileFormatError(f"{path}: {what}: {exc} (rows counted after the header)") from None
    if data.shape[0] == 0:
        raise FileFormatError(f"{path}: {what} has a header but no rows")
    if data.shape[1] != len(header):
        raise FileFormatError(f"{path}: the header names {len(header)} columns {header}, the rows hold "
                              f"{data.shape[1]}")
    return header, data


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _columns(path: Path, header: list[str], columns: Sequence[str] | None) -> list[int]:
    """Indices of the time column and the force columns (1 or 3 axes) in ``header``."""
    expected = "t_s,normal_n[,shear_x_n,shear_y_n]"
    if columns is not None:
        columns = list(columns)
        if len(columns) not in (2, 4):
            raise DataError(f"columns: expected (time, normal) or (time, normal, shear_x, shear_y), got {columns}")
        missing = [c for c in columns if c not in header]
        if missing:
            raise FileFormatError(f"{path}: no column(s) {missing}; the header is {header}")
        return [header.index(c) for c in columns]
    canonical = {alias: name for name, aliases in _ALIASES.items() for alias in aliases}
    names = [canonical.get(h.lower()) for h in header]
    unknown = [h for h, n in zip(header, names) if n is None]
    if unknown:
        raise FileFormatError(f"{path}: unknown column(s) {unknown} in the header {header}; expected {expected} "
                              f"(to read another layout, name its columns: columns=(time, normal[, shear_x, "
                              f"shear_y]) or --force-columns)")
    if len(set(names)) != len(names):
        raise FileFormatError(f"{path}: a column appears twice (under two names) in the header {header}")
    present = set(names)
    layouts = ({"t_s", "normal_n"}, set(FORCE_COLUMNS))
    if present not in layouts:
        raise FileFormatError(f"{path}: the columns {header} are neither t_s,normal_n nor "
                              f"t_s,normal_n,shear_x_n,shear_y_n (expected {expected}, in any order)")
    order = [c for c in FORCE_COLUMNS if c in present]
    return [names.index(c) for c in order]


def read_force_log(path: str | os.PathLike, columns: Sequence[str] | None = None) -> ForceLog:
    """Read a force-sensor log CSV (see the module doc): time stamps (s) and forces (N), any rate.

    Parameters
    ----------
    path : path
        The CSV file.
    columns : sequence of str, optional
        Names of the (time, normal[, shear_x, shear_y]) columns in a file of another layout.

    Raises
    ------
    FileFormatError
        Missing file, no header, a wrong column layout, a non-numeric value or a ragged row.
    DataError
        Unsorted or duplicate time stamps, non-finite values.
    """
    path = Path(path)
    header, data = _read_csv(path, "force log")
    idx = _columns(path, header, columns)
    t, force = data[:, idx[0]], data[:, idx[1:]]
    if t.size < 2:
        raise DataError(f"{path}: the force log holds {t.size} sample; at least 2 are needed")
    return ForceLog(t_s=t, force_n=force, source=str(path))


def read_frame_times(path: str | os.PathLike, n_frames: int | None = None) -> np.ndarray:
    """Frame time stamps (s) from a sidecar CSV with the one column ``t_s``; ``n_frames`` rows if given."""
    path = Path(path)
    header, data = _read_csv(path, "frame-time file")
    if len(header) != 1 or header[0].lower() not in _ALIASES["t_s"]:
        raise FileFormatError(f"{path}: expected the single column t_s (one time stamp per frame), got the "
                              f"header {header}")
    t = data[:, 0]
    if n_frames is not None and t.size != n_frames:
        raise FileFormatError(f"{path}: {t.size} time stamps for {n_frames} frames")
    _strictly_increasing(t, str(path), "frame times")
    return t


def _write_csv(path: str | os.PathLike, header: Sequence[str], columns: Sequence[np.ndarray],
               formats: Sequence[str]) -> Path:
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(columns), delimiter=",", fmt=list(formats), header=",".join(header),
               comments="")
    text = buf.getvalue()
    return atomic_write(path, lambda f: f.write(text.encode()))


def write_force_log(path: str | os.PathLike, t_s: np.ndarray, force_n: np.ndarray) -> Path:
    """Write a force log CSV: ``t_s`` (s) and ``normal_n[, shear_x_n, shear_y_n]`` (N), atomically."""
    log = ForceLog(t_s=t_s, force_n=force_n, source=str(path))
    d = log.force_n.shape[1]
    return _write_csv(path, FORCE_COLUMNS[:d + 1], [log.t_s, *log.force_n.T], ["%.6f"] + ["%.4f"] * d)


def write_frame_times(path: str | os.PathLike, t_s: np.ndarray) -> Path:
    """Write a sidecar CSV of frame time stamps (``t_s``, s), atomically."""
    t = np.asarray(t_s, dtype=float)
    _strictly_increasing(t, str(path), "frame times")
    return _write_csv(path, ["t_s"], [t], ["%.6f"])


# --- video ---------------------------------------------------------------------------------------

def _natural_key(path: Path) -> list:
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", path.name)]


class _FramePrep:
    """Crop to ``roi``, centre-crop to a square and resize to ``size_px``, one frame at a time."""

    def __init__(self, source: str, roi: Sequence[int] | None, size_px: int | None) -> None:
        self.source, self.roi, self.size_px, self.shape = source, roi, size_px, None

    def __call__(self, frame: np.ndarray, where: str) -> np.ndarray:
        if frame.ndim == 2:
            frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        if self.shape is None:
            self.shape = frame.shape
            self._check_roi()
        elif frame.shape != self.shape:
            raise FileFormatError(f"{where}: frame of shape {frame.shape}, the first was {self.shape}")
        if self.roi is not None:
            x, y, w, h = self.roi
            frame = frame[y:y + h, x:x + w]
        h, w = frame.shape[:2]
        side = min(h, w)
        y0, x0 = (h - side) // 2, (w - side) // 2
        frame = frame[y0:y0 + side, x0:x0 + side]
        if self.size_px and side != self.size_px:
            interp = cv2.INTER_AREA if side > self.size_px else cv2.INTER_LINEAR
            frame = cv2.resize(frame, (self.size_px, self.size_px), interpolation=interp)
        return np.ascontiguousarray(frame)

    def _check_roi(self) -> None:
        if self.roi is None:
            return
        if len(self.roi) != 4:
            raise DataError(f"roi: expected (x, y, width, height) px, got {self.roi}")
        x, y, w, h = (int(v) for v in self.roi)
        H, W = self.shape[:2]
        if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > W or y + h > H:
            raise DataError(f"roi: ({x}, {y}, {w}, {h}) px does not lie inside the {W} x {H} px frames of "
                            f"{self.source}")
        self.roi = (x, y, w, h)


def sidecar_path(path: Path) -> Path:
    """The frame-time sidecar of a video file (``<stem>.frames.csv`` beside it) or image folder (``frames.csv``)."""
    return path / "frames.csv" if path.is_dir() else path.with_name(path.stem + ".frames.csv")


def read_video(path: str | os.PathLike, *, frame_times: str | os.PathLike | None = None, offset_s: float = 0.0,
               fps: float | None = None, roi: Sequence[int] | None = None,
               size_px: int | None = None) -> FrameRecording:
    """Read a video file or an image folder with its frame time stamps (see the module doc).

    Parameters
    ----------
    path : path
        A video file or a folder of images.
    frame_times : path, optional
        A sidecar CSV of frame times; default ``<stem>.frames.csv`` next to the video (or
        ``frames.csv`` in the folder) when it exists.
    offset_s : float
        Added to the frame times (s): without a sidecar the time of the first frame on the force
        log's clock, with one a latency correction.
    fps : float, optional
        Without a sidecar: the frame rate (Hz) of an image folder (or to override a container's).
    roi : (x, y, width, height), optional
        Crop (px) applied before the centre square crop.
    size_px : int, optional
        Side (px) the square frames are resized to.

    Raises
    ------
    FileFormatError
        A missing or unreadable video or image, frames of different sizes, a bad sidecar.
    """
    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{path}: no such video file or image folder")
    if fps is not None and not fps > 0:
        raise DataError(f"fps: got {fps}, expected a frame rate > 0 Hz")
    prep = _FramePrep(str(path), roi, size_px)
    if path.is_dir():
        frames, stamps, rate = _read_images(path, prep), None, fps
    else:
        frames, stamps, rate = _read_container(path, prep)
        rate = fps or rate
    side = Path(frame_times) if frame_times is not None else sidecar_path(path)
    if frame_times is not None or side.is_file():
        t, source = read_frame_times(side, len(frames)) + offset_s, f"sidecar {side.name}"
    elif stamps is not None and fps is None and np.all(np.isfinite(stamps)) and np.all(np.diff(stamps) > 0):
        t, source = stamps - stamps[0] + offset_s, "container"
    elif rate:
        t, source = offset_s + np.arange(len(frames)) / rate, "fps"
    else:
        raise FileFormatError(f"{path}: no frame times: give a sidecar CSV ({side.name}) or a frame rate (fps)")
    return FrameRecording(frames=np.stack(frames), t_s=t, source=str(path), time_source=source)


def _read_images(folder: Path, prep: _FramePrep) -> list[np.ndarray]:
    files = sorted((p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=_natural_key)
    if not files:
        raise FileFormatError(f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)}) in the folder")
    frames = []
    for f in files:   # one OpenCV decode per image
        img = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if img is None:
            raise FileFormatError(f"{f}: not an image OpenCV can read (damaged or of an unknown format)")
        frames.append(prep(img, str(f)))
    return frames


def _read_container(path: Path, prep: _FramePrep) -> tuple[list[np.ndarray], np.ndarray, float | None]:
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise FileFormatError(f"{path}: OpenCV cannot open it as a video (not a video, damaged, or a codec "
                                  f"its FFMPEG backend lacks)")
        rate = cap.get(cv2.CAP_PROP_FPS)
        frames, stamps = [], []
        while True:   # one decode per frame
            ok, frame = cap.read()
            if not ok:
                break
            stamps.append(cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0)
            frames.append(prep(frame, f"{path}, frame {len(frames)}"))
    finally:
        cap.release()
    if not frames:
        raise FileFormatError(f"{path}: the video holds no readable frame (empty or damaged)")
    return frames, np.asarray(stamps), (rate if rate and np.isfinite(rate) and rate > 0 else None)


def read_camera(device: int | str = 0, *, duration_s: float | None = None, n_frames: int | None = None,
                clock: Callable[[], float] = time.time, fps: float | None = None) -> FrameRecording:
    """Grab frames from a camera (``cv2.VideoCapture(device)``), stamped by ``clock`` on arrival.

    The time stamps are ``clock()`` (default wall-clock seconds, ``time.time``) as each frame
    arrives: log the force with the same clock and, for a camera whose delivery lags its exposure
    noticeably, shift them with the reader's ``offset_s``. Frames are kept as the camera gives them;
    :func:`write_video` and :func:`write_frame_times` store them as a session.
    """
    if (duration_s is None) == (n_frames is None):
        raise DataError("read_camera: give one of duration_s or n_frames")
    if (duration_s is not None and not duration_s > 0) or (n_frames is not None and not n_frames > 0):
        raise DataError(f"read_camera: duration_s and n_frames must be > 0, got {duration_s}, {n_frames}")
    name = f"camera {device}"
    cap = cv2.VideoCapture(device)
    try:
        if not cap.isOpened():
            raise FileFormatError(f"{name}: cannot be opened by OpenCV")
        if fps:
            cap.set(cv2.CAP_PROP_FPS, float(fps))
        frames, stamps = [], []
        start = clock()
        while (n_frames is None or len(frames) < n_frames) and (duration_s is None or clock() - start < duration_s):
            ok, frame = cap.read()
            if not ok:
                break
            stamps.append(clock())
            frames.append(frame)
    finally:
        cap.release()
    if not frames:
        raise FileFormatError(f"{name}: delivered no frame")
    return FrameRecording(frames=np.stack(frames), t_s=np.asarray(stamps), source=name, time_source="clock")


MAX_CONTAINER_FPS = 1000.0
"""Frame rates above this (Hz) are written as this: OpenCV's AVI header rounds the frame period, and at a few
thousand frames per second the container's frame count comes out short (3 of 5 frames at 2028 fps). The
frames' own times travel in the sidecar, so only a player's pace changes."""


def write_video(path: str | os.PathLike, frames: np.ndarray, fps: float) -> Path:
    """Write BGR frames ``(N, H, W, 3)`` uint8 as a video (MJPG ``.avi`` or ``mp4v`` ``.mp4``), atomically; the
    container's rate is ``fps`` (Hz), at most :data:`MAX_CONTAINER_FPS`."""
    path = Path(path)
    codec = VIDEO_CODECS.get(path.suffix.lower())
    if codec is None:
        raise DataError(f"{path}: expected a .avi (MJPG) or .mp4 (mp4v) file name")
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or frames.shape[0] == 0:
        raise DataError(f"write_video: expected frames (N, H, W, 3) uint8 BGR, got {frames.shape} {frames.dtype}")
    if not fps > 0:
        raise DataError(f"write_video: fps must be > 0, got {fps}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    h, w = frames.shape[1:3]
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*codec), min(float(fps), MAX_CONTAINER_FPS), (w, h))
    try:
        if not writer.isOpened():
            raise FileFormatError(f"{path}: OpenCV cannot write a {codec} video here")
        for frame in frames:   # one encode per frame
            writer.write(frame)
        writer.release()
        os.replace(tmp, path)
    finally:
        writer.release()
        if tmp.exists():
            tmp.unlink()
    return path


# --- sessions and synchronisation ------------------------------------------------------------------

def load_session(video: str | os.PathLike, force: str | os.PathLike, *, name: str = "",
                 columns: Sequence[str] | None = None, **video_kw: Any) -> RecordedSession:
    """A :class:`RecordedSession` from a video (:func:`read_video` keywords) and a force log CSV."""
    return RecordedSession(video=read_video(video, **video_kw), force=read_force_log(force, columns), name=name)


def synchronise(session: RecordedSession, exposure_s: float, lag_tau_s: float = 0.0) -> dict[str, np.ndarray]:
    """Force labels of a session's frames by their time stamps.

    Each frame's label is the force log's mean over its exposure ``[t - e/2, t + e/2]``
    (trapezoid integral of the log, whatever its rate); frames whose exposure the log does not
    cover are left out. With ``lag_tau_s > 0`` also the label of the log through a first-order
    lag of that time constant (what the coloration follows, for lag compensation).

    Returns ``t_s`` (M,), ``frames`` (M, S, S, 3), ``label_n`` and ``fit_n`` (M, d) N,
    ``n_outside`` (frames left out) and the log itself, ``force_t_s`` (T,) s and ``force_n``
    (T, d) N (from which :func:`sensors.nail_lag.fit_lagged_gls` fits the coloration lag). Raises :class:`DataError` naming both files when no frame
    lies inside the log.
    """
    v, log = session.video, session.force
    half = max(float(exposure_s), 0.0) / 2
    inside = (v.t_s - half >= log.t_s[0]) & (v.t_s + half <= log.t_s[-1])
    if not np.any(inside):
        hint = ("are the frame-time file and the force log stamped by the same clock? an offset shifts the frames"
                if v.time_source.startswith("sidecar") else
                f"give the frame times in a sidecar CSV {Path(v.source).stem}.frames.csv, or the time of the first "
                f"frame on the log's clock as an offset")
        raise DataError(
            f"session {session.name!r}: the frames of {v.source} ({v.t_s[0]:.3f} to {v.t_s[-1]:.3f} s, times from "
            f"{v.time_source}) and the force log {log.source} ({log.t_s[0]:.3f} to {log.t_s[-1]:.3f} s) do not "
            f"overlap: both must be on one clock ({hint})")
    t = v.t_s[inside]
    label = exposure_average(log.t_s, log.force_n, t, exposure_s)
    fit = label
    if lag_tau_s > 0:
        fit = exposure_average(log.t_s, asymmetric_lag(log.t_s, log.force_n, lag_tau_s, lag_tau_s), t, exposure_s)
    return {"t_s": t, "frames": v.frames[inside], "label_n": label, "fit_n": fit,
            "n_outside": int((~inside).sum()), "force_t_s": log.t_s, "force_n": log.force_n}


# --- the simulated example -------------------------------------------------------------------------

#: The example's sessions: name, station, duration (s), force-log rate (Hz).
EXAMPLE_SESSIONS = (("calib_1", "calib", 10.0, 1000.0), ("calib_2", "calib", 10.0, 500.0),
                    ("calib_3", "calib", 10.0, 250.0), ("grasp", "demo", 6.0, 500.0))


def grasp_force(duration_s: float, rate_hz: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A pick-and-place grip ``(t_s, force_n (T, 3))``: ramp to 4-6 N, hold with a wobble, release; small shears."""
    t = np.arange(int(round(duration_s * rate_hz))) / rate_hz

    def smooth(x):
        x = np.clip(x, 0, 1)
        return x * x * (3 - 2 * x)

    peak = rng.uniform(4.0, 6.0)
    hold = smooth((t - 0.8) / 0.6) * (1 - smooth((t - (duration_s - 1.6)) / 0.6))
    grip = hold * (peak + 0.5 * np.sin(2 * np.pi * rng.uniform(0.3, 0.6) * t))
    return t, np.column_stack([grip, 0.15 * grip * np.sin(0.8 * t + rng.uniform(-np.pi, np.pi)), 0.12 * grip])


def make_example(folder: str | os.PathLike, *, seed: int = 0, finger: str = "index", subject_seed: int = 0,
                 fps: float = 29.97, sessions: Sequence[tuple] = EXAMPLE_SESSIONS,
                 only: Sequence[str] | None = None) -> list[Path]:
    """Write a recorded-looking example made by the simulator: per session a video, frame times, a force log.

    For each of ``sessions`` (name, station, duration s, force-log rate Hz) the simulated nail
    camera (``nail_gls`` defaults, the MJPG stream as its only compression) films ``finger`` of
    subject ``subject_seed`` at ``fps`` with a little time-stamp jitter, starting 0.25 s into the
    force log, on a lab clock where the sessions follow one another; the force sensor logs at the
    session's rate with its noise. ``calib`` sessions are the calibration station's force
    trajectory under its light, ``demo`` a grasp under the demonstration station's light, with
    its jitter and occlusions. Files go through :func:`write_video`, :func:`write_frame_times`
    and :func:`write_force_log`. ``only`` names the sessions to write (default all; each is
    the same whichever others are written).
    """
    from forcelfd import registry

    from sensors.nail_camera import finger_seed

    src = registry.build("sensor", {"name": "nail_gls", "jpeg_quality": 0})
    folder = Path(folder)
    paths: list[Path] = []
    for k, (name, station, duration_s, rate_hz) in enumerate(sessions):
        if only is not None and name not in only:
            continue
        rng = np.random.default_rng(finger_seed(seed, finger, f"example-{name}"))
        if station == "calib":
            t, applied, _ = src.station_force(rng, duration_s)
        else:
            t, applied = grasp_force(duration_s, src.force_rate_hz, rng)
        clock0 = 100.0 + 40.0 * k                        # the lab clock: sessions one after another
        n = int((duration_s - 0.5 - src.exposure_s) * fps)
        tf = 0.25 + np.arange(n) / fps + rng.normal(0, 5e-4, n)
        cam = src.simulate_frames(finger, t, applied, tf, seed=seed + k, subject_seed=subject_seed,
                                  station=station, occlusions=station == "demo")
        t_log = np.arange(0.0, t[-1], 1.0 / rate_hz)
        log = exposure_average(t, applied, t_log, 0.0)  # the load cell samples the applied force
        log += src.force_noise_n * rng.standard_normal(log.shape)
        paths += [write_video(folder / f"{name}.avi", cam["frames"], fps),
                  write_frame_times(folder / f"{name}.frames.csv", clock0 + cam["t_s"]),
                  write_force_log(folder / f"{name}.force.csv", clock0 + t_log, log)]
    return paths


if __name__ == "__main__":
    sys.exit("the command line is python -m sensors.nail_cli (calibrate, estimate, record)")
