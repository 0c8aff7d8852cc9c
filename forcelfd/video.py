"""Videos of a run: the robot's scene frame by frame, the grip forces written on each frame.

``experiment.video=true`` (``pickplace``, ``cup_water``, ``combined``) records one episode into
``figures/<experiment>.mp4`` of the run folder and a strip of its key moments into
``figures/<experiment>_keyframes.png``. The pictures come from the robot backend
(:class:`forcelfd.robot.Renderable`, e.g. the ``panda`` backend's fixed camera with PyBullet's CPU
renderer); this module only samples, annotates and encodes them:

- :class:`VideoRecorder` is fed every control tick (:meth:`VideoRecorder.tick`: the time and the grip
  forces, desired and measured, and the least force that holds the cup where it is known). It keeps
  the forces of every tick for its strip chart and asks the backend for a picture at ``fps`` frames
  per second of simulated time (every ``1 / (fps · dt)``-th tick) and at each key moment the caller
  names (``key="grasp"``, ...). Each frame gets the overlay (the time, the forces, a few notes) and a
  strip chart of the forces so far, drawn with OpenCV.
- :meth:`VideoRecorder.close` finishes the MP4 (``mp4v``, which ``opencv-python-headless`` writes
  without a system codec), checks that it reopens with the frames written, and only then moves it
  into place (a temporary file and ``os.replace``: an interrupted run leaves no half video); the key
  frames go into one matplotlib figure.

Nothing here runs unless a run asks for a video: without ``experiment.video`` no recorder exists, the
tick loops call no hook, nothing is rendered or collected.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcelfd.errors import ConfigError, DataError
from forcelfd.robot import Renderable
from forcelfd.task import TaskConfig

__all__ = ["VideoRecorder", "film", "require_renderable", "run_recorder", "optional_recorder", "count_frames", "FOURCC",
           "KEY_ORDER", "FPS", "SIZE"]

FOURCC = "mp4v"
"""The MP4 codec tag: MPEG-4 part 2, built into OpenCV's FFmpeg (H.264 needs a system encoder)."""
KEY_ORDER = ("approach", "grasp", "lift", "pour", "poured", "place", "release")
"""The order key moments appear in the keyframe strip (others follow in the order they happened)."""

# overlay colours (RGB)
_DESIRED = (255, 140, 0)
_MEASURED = (0, 170, 60)
_LEAST = (220, 30, 30)
_TEXT = (20, 20, 20)


def require_renderable(robot: Any, *, key: str = "experiment.video", needed_by: str = "the experiment") -> None:
    """Fail with one ConfigError naming ``key`` unless ``robot`` can picture its scene
    (:class:`forcelfd.robot.Renderable`); call it before the first stage."""
    # ABCMeta caches a class's positive isinstance check: look the method up each time too
    if not isinstance(robot, Renderable) or not callable(getattr(robot, "render", None)):
        raise ConfigError(f"{key}: the robot plugin {type(robot).__module__}.{type(robot).__qualname__} cannot "
                          f"render its scene (no render(width_px, height_px) method, forcelfd.robot.Renderable); "
                          f"{needed_by} records a video only of a robot that can, e.g. robot=panda, or set "
                          f"{key}=false")


FPS = 25.0
"""Frames per simulated second of a run's video."""
SIZE = (480, 360)
"""Width and height (px) of a run's video."""


def run_recorder(ctx: Any, name: str, robot: Renderable, title: str = "") -> VideoRecorder:
    """The recorder of ``experiment.video`` in a run (``ctx``: a :class:`forcelfd.runner.RunContext`):
    ``figures/<name>.mp4`` and ``figures/<name>_keyframes.png`` in the run folder, :data:`FPS` frames per
    simulated second of :data:`SIZE`, pictures from ``robot.render`` (checked before the first stage by
    :func:`require_renderable`)."""
    return VideoRecorder(ctx.path("figures", f"{name}.mp4"), robot.render, float(robot.control_dt_s), fps=FPS,
                         size=SIZE, title=title, keyframes_path=ctx.path("figures", f"{name}_keyframes.png"))


def optional_recorder(ctx: Any, enabled: bool, name: str, robot: Renderable,
                      title: str = "") -> contextlib.AbstractContextManager[VideoRecorder | None]:
    """``with optional_recorder(ctx, experiment.video, ...) as film``: :func:`run_recorder`'s recorder (closed, the
    MP4 moved into place, when the block ends; dropped on an error), or None when ``enabled`` is false."""
    return run_recorder(ctx, name, robot, title) if enabled else contextlib.nullcontext()


class VideoRecorder:
    """Samples, annotates and encodes the frames of one episode; see the module doc.

    Parameters
    ----------
    path : path-like
        The MP4 to write (``.mp4``); written only by :meth:`close`.
    render : callable
        ``render(width_px, height_px)`` -> RGB image (H, W, 3) uint8: e.g. a Renderable robot's ``render``.
    dt_s : float
        The control tick (s): :meth:`tick` is called once per tick.
    fps : float
        Frames per second of simulated time (also the file's frame rate: the video plays in real time).
    size : (int, int)
        Frame width and height (px).
    title : str
        Written on every frame (e.g. the experiment and the grip policy).
    keyframes_path : path-like or None
        Where :meth:`close` saves the strip of key frames (PNG); None: no strip.
    """

    def __init__(self, path: str | os.PathLike, render: Callable[[int, int], np.ndarray], dt_s: float, *,
                 fps: float = 25.0, size: tuple[int, int] = (480, 360), title: str = "",
                 keyframes_path: str | os.PathLike | None = None) -> None:
        if not (fps > 0 and dt_s > 0):
            raise DataError(f"VideoRecorder: expected fps > 0 and dt_s > 0, got fps={fps!r}, dt_s={dt_s!r}")
        self.path = Path(path)
        self.keyframes_path = Path(keyframes_path) if keyframes_path is not None else None
        self.render, self.dt_s, self.fps = render, float(dt_s), float(fps)
        self.width, self.height = int(size[0]), int(size[1])
        self.title = title
        self.n_frames = 0
        self.render_wall_s = 0.0
        self.keyframes: dict[str, tuple[float, np.ndarray]] = {}
        self._tmp = self.path.with_name(f".{self.path.name}.tmp.mp4")
        self._writer = None
        self._next_t: float | None = None
        self._hist: list[tuple[float, float, float, float]] = []  # t, desired, measured, least (nan: unknown)
        self._closed = False

    # ------------------------------------------------------------------ feeding
    def tick(self, t_s: float, desired_n: float, measured_n: float, least_n: float | None = None,
             notes: Sequence[str] = (), key: str | None = None) -> None:
        """One control tick at ``t_s`` (s): the grip force desired (commanded) and measured, and the least
        force that holds the cup (N per finger; None: not known). A frame is rendered when one is due
        (``fps``) and, once per name, at a key moment ``key`` (kept for the keyframe strip, not written
        unless also due). ``notes``: short lines written under the forces (e.g. the water poured)."""
        least = math.nan if least_n is None else float(least_n)
        self._hist.append((float(t_s), float(desired_n), float(measured_n), least))
        if self._next_t is None:
            self._next_t = float(t_s)
        due = t_s >= self._next_t - 0.5 * self.dt_s
        keep = key is not None and key not in self.keyframes
        if not (due or keep):
            return
        t0 = time.perf_counter()
        rgb = np.asarray(self.render(self.width, self.height))
        if rgb.shape != (self.height, self.width, 3) or rgb.dtype != np.uint8:
            raise DataError(f"render: expected an RGB image of shape ({self.height}, {self.width}, 3), uint8; "
                            f"got {rgb.shape}, {rgb.dtype}")
        frame = self.annotate(rgb, t_s, desired_n, measured_n, least_n, notes)
        if keep:
            self.keyframes[key] = (float(t_s), frame)
        if due:
            self._write(frame)
            while self._next_t <= t_s + 0.5 * self.dt_s:
                self._next_t += 1.0 / self.fps
        self.render_wall_s += time.perf_counter() - t0

    def annotate(self, rgb: np.ndarray, t_s: float, desired_n: float, measured_n: float,
                 least_n: float | None = None, notes: Sequence[str] = ()) -> np.ndarray:
        """A copy of ``rgb`` with the overlay: the title, the time, the forces (N), ``notes`` and the strip
        chart of the forces fed so far."""
        import cv2

        img = np.ascontiguousarray(rgb, dtype=np.uint8).copy()
        font = cv2.FONT_HERSHEY_SIMPLEX
        scale = max(0.35, 0.5 * self.height / 360.0)
        lh = int(round(22 * scale / 0.5))
        lines = [(f"t = {t_s:6.2f} s", _TEXT), (f"desired  {desired_n:5.2f} N", _DESIRED),
                 (f"measured {measured_n:5.2f} N", _MEASURED)]
        if least_n is not None:
            lines.append((f"least    {least_n:5.2f} N", _LEAST))
        lines += [(str(n), _TEXT) for n in notes]
        if self.title:
            lines.insert(0, (self.title, _TEXT))
        box_w = int(max(cv2.getTextSize(s, font, scale, 1)[0][0] for s, _ in lines)) + 12
        _shade(img, 0, 0, box_w, lh * len(lines) + 8)
        for i, (s, colour) in enumerate(lines):
            cv2.putText(img, s, (6, lh * (i + 1)), font, scale, colour, 1, cv2.LINE_AA)
        self._chart(img, scale, box_w)
        return img

    def _chart(self, img: np.ndarray, scale: float, left_px: int = 0) -> None:
        """The forces so far as a strip chart in the top right of ``img`` (the last 10 s at most): desired
        (orange, thick), measured (green, thin, on top) and least (red); right of ``left_px``."""
        import cv2

        if len(self._hist) < 2:
            return
        h, w = img.shape[:2]
        x0, x1, y0, y1 = max(int(0.5 * w), left_px + 4), w - 4, 4, 4 + max(40, int(0.24 * h))
        if x1 - x0 < 40:
            return
        _shade(img, x0, y0, x1, y1)
        hist = np.asarray(self._hist)
        t1 = hist[-1, 0]
        t0 = max(hist[0, 0], t1 - 10.0)
        hist = hist[hist[:, 0] >= t0]
        vals = hist[:, 1:][np.isfinite(hist[:, 1:])]
        top = max(1.0, float(np.ceil(vals.max() * 1.1))) if vals.size else 1.0
        span = max(t1 - t0, 1e-6)
        x = x0 + 3 + (x1 - x0 - 6) * (hist[:, 0] - t0) / span
        for col, colour, thick in ((3, _LEAST, 1), (1, _DESIRED, 3), (2, _MEASURED, 1)):
            y = hist[:, col]
            ok = np.isfinite(y)
            if ok.sum() < 2:
                continue
            py = y1 - 3 - (y1 - y0 - 6) * np.clip(y[ok], 0.0, top) / top
            pts = np.stack([x[ok], py], axis=1).round().astype(np.int32)
            cv2.polylines(img, [pts], False, colour, thick, cv2.LINE_AA)
        font = cv2.FONT_HERSHEY_SIMPLEX
        label = f"{top:g} N, last {t1 - t0:.0f} s"
        cv2.putText(img, label, (x0 + 4, y0 + int(14 * scale / 0.5)), font, 0.8 * scale, _TEXT, 1, cv2.LINE_AA)

    def _write(self, frame: np.ndarray) -> None:
        import cv2

        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*FOURCC), self.fps,
                                           (self.width, self.height))
            if not self._writer.isOpened():
                self._writer = None
                raise DataError(f"video: OpenCV cannot write {FOURCC!r} MP4 files here ({self._tmp})")
        self._writer.write(np.ascontiguousarray(frame[:, :, ::-1]))  # OpenCV writes BGR
        self.n_frames += 1

    # ------------------------------------------------------------------ finishing
    def close(self) -> Path | None:
        """Finish the MP4 (checked: it reopens with every frame) and move it into place, then save the
        keyframe strip; returns the video's path (None if no frame was fed). Safe to call twice."""
        if self._closed:
            return self.path if self.path.exists() else None
        self._closed = True
        if self._writer is None:
            return None
        self._writer.release()
        self._writer = None
        frames = count_frames(self._tmp)
        if frames != self.n_frames:
            self._tmp.unlink(missing_ok=True)
            raise DataError(f"video: {self.path.name} reopens with {frames} frames, {self.n_frames} were written")
        os.replace(self._tmp, self.path)
        if self.keyframes_path is not None and self.keyframes:
            self.save_keyframes(self.keyframes_path)
        return self.path

    def abort(self) -> None:
        """Drop the unfinished video (after an error): nothing is left in the run folder."""
        self._closed = True
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._tmp.unlink(missing_ok=True)

    def save_keyframes(self, path: str | os.PathLike) -> Path:
        """The key frames side by side in one PNG (matplotlib), in :data:`KEY_ORDER`, each titled with its
        moment and time; written atomically."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        names = sorted(self.keyframes, key=lambda k: (KEY_ORDER.index(k) if k in KEY_ORDER else len(KEY_ORDER),
                                                      self.keyframes[k][0]))
        n = len(names)
        aspect = self.height / self.width
        fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.2 * aspect + 0.5), squeeze=False)
        for ax, name in zip(axes[0], names):
            t, frame = self.keyframes[name]
            ax.imshow(frame)
            ax.set_title(f"{name}  (t = {t:.2f} s)", fontsize=9)
            ax.set_axis_off()
        if self.title:
            fig.suptitle(self.title, fontsize=10)
        fig.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp.png")
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        os.replace(tmp, path)
        return path

    def metrics(self) -> dict[str, float]:
        """What a run reports of its video: ``video_frames`` and ``video_wall_s`` (the rendering's wall time, s)."""
        return {"video_frames": self.n_frames, "video_wall_s": self.render_wall_s}

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def film(recorder: VideoRecorder, task: TaskConfig, *, skip: Sequence[str] = ()) -> Callable[[Any], None]:
    """The one film hook: an :class:`forcelfd.engine.Engine` hook that feeds ``recorder`` every tick (but those of
    the phases in ``skip``, e.g. ``("approach",)``): the time, the grip force sent (desired, 0 while the fingers are
    position-controlled) and sensed (measured), the least force that holds the object with the water poured so
    far (m·g/(2μ)), the water, and the run's key moments from what happened: ``approach`` (the first tick),
    ``grasp`` (first force-controlled tick with both fingertips on the object), ``lift`` (the object off the
    table, held), ``pour`` (the first water), ``poured`` (all of it), ``place`` (the object, lifted before, on the
    table again), ``release`` (the hand opening after the lift)."""
    from forcelfd.task import min_grip_force_n

    seen: set[str] = set()
    empty_kg, mu, full_kg = task.object.mass_kg, task.object.lateral_friction, task.water.mass_kg

    def on_tick(tick) -> None:
        if tick.phase in skip:
            return
        obs, cmd = tick.obs, tick.command
        force_mode = cmd.open_width_m is None
        mass = obs.object_mass_kg if obs.object_mass_kg > 0 else empty_kg
        water = max(0.0, mass - empty_kg)
        key = None
        if "approach" not in seen and tick.phase == "approach":
            key = "approach"
        elif "grasp" not in seen and force_mode and tick.held:
            key = "grasp"
        elif "grasp" in seen and "lift" not in seen and obs.object_lifted and tick.held:
            key = "lift"
        elif "lift" in seen and "pour" not in seen and water > 1e-6:
            key = "pour"
        elif "pour" in seen and "poured" not in seen and water >= full_kg - 1e-9:
            key = "poured"
        elif "lift" in seen and "place" not in seen and not obs.object_lifted:
            key = "place"
        elif "lift" in seen and "release" not in seen and not force_mode:
            key = "release"
        if key is not None:
            seen.add(key)
        notes = [f"water {1000 * water:4.0f} g"] if full_kg > 0 else []
        recorder.tick(obs.t_s, cmd.grip_force_n if force_mode else 0.0, obs.grip_force_n, min_grip_force_n(mass, mu),
                      notes, key)

    return on_tick


def count_frames(path: str | os.PathLike) -> int:
    """Frames of a video file as OpenCV decodes them (0 if it does not open)."""
    import cv2

    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            return 0
        n = 0
        while cap.grab():
            n += 1
        return n
    finally:
        cap.release()


def _shade(img: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> None:
    """Lighten ``img[y0:y1, x0:x1]`` towards white so text on it reads over any background."""
    region = img[y0:y1, x0:x1]
    region[:] = (region.astype(np.uint16) * 2 // 5 + 153).astype(np.uint8)
