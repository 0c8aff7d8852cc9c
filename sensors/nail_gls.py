"""The ``nail_gls`` force source: fingertip force from fingernail colour (Lin et al. II-B, III-A, IV-A).

A demonstrator's finger is seen by a 30 fps camera (:mod:`sensors.nail_camera`), the frames go
through the OpenCV pipeline (:mod:`sensors.nail_pipeline`) to colour vectors ``h``, and a GLS
model per finger (:class:`sensors.GLSForceEstimator`, eq. 1) turns them into 3-D force.

**Calibration station** (fig. 3, section III-A): a force controller (settling < 0.25 s, tracking
error 0.02-0.04 N RMS in the paper) presses the restrained fingertip along a trajectory over the
finger's force cone, 0-8 N normal with shears up to ``calib_friction`` times the normal force,
as a staircase of 0.3 s steps; the force sensor samples at 1 kHz and the camera at 30 fps. Each
frame's force label is the sensor's mean over the frame's exposure (the two clocks are
synchronised by the frame time stamps). Three sets are recorded; the GLS model is fitted on two
and validated on the held-out one (the paper: 0.3012 N RMS, "usually ... around 8 %").

**Demonstration station** (section III-B): the same camera model under other light (gain,
offset, colour temperature), with more pose jitter and occasional occlusions; the pipeline's white
balance and HSV are what carry the calibration across.

Usage::

    src = registry.build("sensor", cfg.sensor)
    report = src.calibrate(fingers=("index", "thumb"), seed=0)
    m = src.measure("index", t_s, force_n, seed=1)      # -> ForceMeasurement at 30 fps
    src.save(run_dir / "data")                          # per-finger gls_estimator files

A real camera and force sensor take the simulator's place through :mod:`sensors.nail_recording`
(its command line: :mod:`sensors.nail_cli`):
``calibrate_recorded(sessions, finger)`` fits the same pipeline and GLS model on recorded video
and force-log sessions, and ``estimate_frames(finger, frames, t_s)`` turns new frames into force.
A camera close to the nail usually sees the finger reach in from one image edge: set
``finger_enters_from`` to that side (or ``auto``) so that frames cut by it stay valid (the
pipeline then registers the distal part of the fingertip, :mod:`sensors.nail_pipeline`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from threadpoolctl import threadpool_limits

from forcelfd.errors import ConfigError, DataError, FileFormatError, ForcelfdError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.sources import ForceMeasurement
from forcelfd.types import as_array
from sensors.gls import GLSForceEstimator
from sensors.gls_metrics import AXES, force_metrics, pad_axes
from sensors.nail_camera import (FingerModel, Illumination, SensorModel, asymmetric_lag, exposure_average,
                                 finger_seed, frame_times, make_finger, pose_track, render_frames)
from sensors.nail_lag import LagFit, fit_lagged_gls
from sensors.nail_pipeline import NailPipeline, check_frames

__all__ = ["NailGLSSource", "NotCalibratedError", "calibration_trajectory", "force_metrics"]


class NotCalibratedError(ForcelfdError, RuntimeError):
    """A finger is measured before it was calibrated (or its model loaded)."""


# --- calibration station ---------------------------------------------------------------------------

def calibration_trajectory(duration_s: float, rate_hz: float, rng: np.random.Generator, *,
                           max_normal_n: float = 8.0, friction: float = 0.4, sweeps: float = 1.0,
                           turns: float = 1.5, step_s: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Commanded calibration force ``(t_s (T,), force_n (T, 3))`` over the finger's force cone.

    The normal force sweeps ``0 -> max_normal_n -> 0`` ``sweeps`` times (a raised cosine), so
    every set spans the range; the shear stays inside the cone ``|shear| <= friction * normal``,
    its direction turning ``turns`` times round (random start, random sense) and its share of the
    cone varying smoothly (random phase). The command is a staircase of ``step_s`` steps (the
    paper's station tracks trajectories "with an interval of 0.3 seconds").
    """
    t = np.arange(int(round(duration_s * rate_hz))) / rate_hz
    held = np.floor(t / step_s) * step_s if step_s > 0 else t
    phase = held / duration_s
    normal = 0.5 * max_normal_n * (1 - np.cos(2 * np.pi * sweeps * phase))
    direction = rng.uniform(-np.pi, np.pi) + rng.choice([-1, 1]) * 2 * np.pi * turns * phase
    share = 0.55 + 0.45 * np.sin(2 * np.pi * rng.uniform(1.5, 2.5) * phase + rng.uniform(-np.pi, np.pi))
    shear = friction * normal * share
    return t, np.stack([normal, shear * np.cos(direction), shear * np.sin(direction)], axis=1)


def _force_controller(t_s: np.ndarray, command_n: np.ndarray, tau_s: float, error_n: float,
                      rng: np.random.Generator) -> np.ndarray:
    """Force actually applied: the command through a first-order loop plus a slow tracking error."""
    from scipy.signal import lfilter

    dt = float(t_s[1] - t_s[0])
    out = command_n.copy()
    if tau_s > 0:
        a = np.exp(-dt / tau_s)
        out = lfilter([1 - a], [1, -a], command_n, axis=0, zi=command_n[:1] * a)[0]
    if error_n > 0:
        a = np.exp(-dt / 0.05)
        err = lfilter([1.0], [1, -a], rng.standard_normal(command_n.shape), axis=0)
        out = out + error_n * err / np.sqrt(1.0 / (1 - a ** 2))
    out[:, 0] = np.maximum(out[:, 0], 0.0)
    return out


def _pad_cov(cov: np.ndarray) -> np.ndarray:
    """Covariances ``(n, d, d)`` as ``(n, 3, 3)``: unmeasured axes get infinite variance."""
    d = cov.shape[1]
    if d == len(AXES):
        return cov
    out = np.zeros((cov.shape[0], len(AXES), len(AXES)))
    out[:, :d, :d] = cov
    idx = np.arange(d, len(AXES))
    out[:, idx, idx] = np.inf
    return out


# --- the plugin ------------------------------------------------------------------------------------

def one_blas_thread(method: Callable[..., Any]) -> Callable[..., Any]:
    """Run ``method`` with one BLAS thread: calibration is many small matrix products and solves (P x P, a few
    hundred frames), which a second thread only slows down (3x on a busy 2-core machine)."""
    @functools.wraps(method)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        with threadpool_limits(limits=1, user_api="blas"):
            return method(*args, **kwargs)
    return wrapped


@register("sensor", "nail_gls")
@dataclasses.dataclass
class NailGLSSource:
    """Fingertip force from fingernail colour: nail camera, OpenCV pipeline, per-finger GLS (Lin et al.)."""

    # camera and finger
    image_size_px: int = param(64, ge=32, le=512, unit="px", doc="camera image side (even)")
    fps: float = param(30.0, gt=0, le=1000, unit="Hz", doc="camera frame rate")
    exposure_s: float = param(0.01, ge=0, unit="s", doc="exposure time per frame")
    finger_width_frac: float = param(0.40, gt=0.1, lt=0.7, doc="finger width / image side")
    n_response_fields: int = param(10, ge=3, le=64, doc="random colour-response fields per finger")
    response_amplitude_dn: float = param(45.0, gt=0, unit="DN", doc="colour change per unit field response")
    response_nonlinearity: float = param(0.6, ge=0, doc="saturation of the colour response (0 = linear)")
    read_noise_dn: float = param(1.5, ge=0, unit="DN", doc="read noise per photosite")
    shot_noise: float = param(0.04, ge=0, unit="DN^2/DN", doc="shot-noise variance per DN of signal")
    jpeg_quality: int = param(90, ge=0, le=100, doc="JPEG quality of the camera stream (0 = raw)")
    flicker: float = param(0.005, ge=0, doc="per-frame relative light fluctuation (std)")
    vignetting: float = param(0.12, ge=0, lt=1, doc="relative light fall-off at the image corners")
    tau_load_s: float = param(0.15, ge=0, unit="s", doc="coloration time constant while loading")
    tau_unload_s: float = param(0.25, ge=0, unit="s", doc="coloration time constant while unloading")
    # stations: light and pose
    calib_gain: float = param(1.0, gt=0, doc="calibration-station light gain")
    calib_offset_dn: float = param(0.0, unit="DN", doc="calibration-station light offset")
    calib_colour_temp: float = param(0.0, gt=-0.5, lt=0.5, doc="calibration-station colour temperature (+ warmer)")
    demo_gain: float = param(0.85, gt=0, doc="demonstration-station light gain")
    demo_offset_dn: float = param(1.0, unit="DN", doc="demonstration-station light offset")
    demo_colour_temp: float = param(0.05, gt=-0.5, lt=0.5, doc="demonstration-station colour temperature")
    calib_jitter_px: float = param(1.0, ge=0, unit="px", doc="calibration pose jitter, translation (std)")
    calib_jitter_deg: float = param(2.0, ge=0, unit="deg", doc="calibration pose jitter, rotation (std)")
    calib_jitter_scale: float = param(0.02, ge=0, doc="calibration pose jitter, relative scale (std)")
    demo_jitter_px: float = param(3.0, ge=0, unit="px", doc="demonstration pose jitter, translation (std)")
    demo_jitter_deg: float = param(6.0, ge=0, unit="deg", doc="demonstration pose jitter, rotation (std)")
    demo_jitter_scale: float = param(0.05, ge=0, doc="demonstration pose jitter, relative scale (std)")
    jitter_corr_s: float = param(0.3, ge=0, unit="s", doc="correlation time of the pose jitter")
    demo_dropout_rate_hz: float = param(0.2, ge=0, unit="1/s", doc="occlusions per second at the demonstration")
    demo_dropout_s: float = param(0.2, ge=0, unit="s", doc="duration of one occlusion")
    # calibration station
    calib_n_sets: int = param(3, ge=2, doc="calibration sets per finger: fit on all but the last")
    calib_duration_s: float = param(20.0, gt=0, unit="s", doc="duration of one calibration set")
    calib_max_normal_n: float = param(8.0, gt=0, unit="N", doc="largest normal force applied")
    calib_friction: float = param(0.4, ge=0, le=1.5, doc="shear limit / normal force (force cone)")
    calib_sweeps: float = param(1.0, gt=0, doc="normal-force sweeps 0 -> max -> 0 per calibration set")
    calib_turns: float = param(1.5, ge=0, doc="turns of the shear direction round the cone per set")
    calib_step_s: float = param(0.3, ge=0, unit="s", doc="staircase interval of the force controller")
    force_rate_hz: float = param(1000.0, gt=0, unit="Hz", doc="force-sensor sampling rate")
    force_noise_n: float = param(0.005, ge=0, unit="N", doc="force-sensor noise (std, per sample)")
    control_error_n: float = param(0.03, ge=0, unit="N", doc="force-controller tracking error (RMS)")
    control_tau_s: float = param(0.06, ge=0, unit="s", doc="force-controller time constant")
    # pipeline
    norm_size_px: int = param(48, ge=16, le=512, unit="px", doc="side of the normalised fingertip image")
    region_grid: int = param(12, ge=2, le=128, doc="grid x grid cells; those inside the finger are the regions")
    region_fill: float = param(0.30, gt=0.05, lt=0.8, doc="fraction of the normalised image the finger fills")
    white_balance: bool = param(True, doc="white-balance every frame on the grey backdrop")
    min_iou: float = param(0.90, ge=0, le=1, doc="least mask overlap with the reference (else bad registration)")
    max_saturated_frac: float = param(0.02, ge=0, le=1, doc="largest fraction of clipped fingertip pixels")
    hsv_of: Literal["regions", "pixels"] = param("regions", doc="HSV of region mean colours, or mean of pixel HSV")
    finger_enters_from: Literal["none", "top", "bottom", "left", "right", "auto"] = param(
        "none", doc="image border the finger reaches in from: that border may cut it (the distal part is registered); "
        "'none': the whole fingertip in view, 'auto': per frame")
    # estimator
    sigma: Literal["diag", "full"] = param("full", doc="GLS residual covariance: 'diag' or 'full'")
    shrinkage: float | Literal["auto"] = param("auto", ge=0, le=1,
                                               doc="shrinkage of a full Sigma ('auto' = Ledoit-Wolf)")
    lag_compensation: bool = param(True, doc="invert the coloration lag: fit on the lagged force, add tau df/dt "
                                   "to estimates (false: none, as lag_tau_s = 0)")
    lag_tau_s: float | Literal["auto"] = param("auto", ge=0, le=5, unit="s",
                                               doc="coloration time constant inverted: 'auto' = fitted per finger on "
                                               "the calibration sets, a number = fixed, 0 = no compensation")
    lag_window_s: float = param(0.3, gt=0, unit="s", doc="window of the slope estimate for lag compensation")
    oracle: bool = param(True, doc="also report an oracle GLS given the simulator's true linear model")

    def __post_init__(self) -> None:
        if self.image_size_px % 2:
            raise ConfigError(f"sensor.image_size_px: got {self.image_size_px}, expected an even number "
                              f"(the camera has a 2x2 Bayer mosaic)")
        if self.norm_size_px % self.region_grid:
            raise ConfigError(f"sensor.region_grid: got {self.region_grid}, expected a divisor of norm_size_px "
                              f"({self.norm_size_px})")
        if self.exposure_s * self.fps > 1:
            raise ConfigError(f"sensor.exposure_s: got {self.exposure_s} s, longer than a frame at {self.fps} fps")
        self.fingers_: dict[str, FingerModel] = {}
        self.pipelines_: dict[str, NailPipeline] = {}
        self.estimators_: dict[str, GLSForceEstimator] = {}
        self.calibration_: dict[str, dict[str, Any]] = {}
        self.report_: dict[str, Any] = {}
        self.subject_seed_: int | None = None
        self.recorded_: dict[str, dict[str, Any]] = {}

    # --- parts -------------------------------------------------------------------------------

    def finger_model(self, name: str, seed: int) -> FingerModel:
        """The simulated subject's finger ``name`` for ``seed``: what :meth:`calibration_set` and the
        demonstrations image (the simulator's truth; the estimator sees only its frames and force log)."""
        return make_finger(name, seed, self.image_size_px, n_fields=self.n_response_fields,
                           nonlinearity=self.response_nonlinearity, amplitude_dn=self.response_amplitude_dn,
                           width_frac=self.finger_width_frac)

    def new_pipeline(self) -> NailPipeline:
        """An unfitted nail-imaging pipeline with this source's settings."""
        return NailPipeline(norm_size_px=self.norm_size_px, grid=self.region_grid, fill=self.region_fill,
                            white_balance=self.white_balance, min_iou=self.min_iou,
                            max_saturated_frac=self.max_saturated_frac, hsv_of=self.hsv_of,
                            finger_enters_from=self.finger_enters_from)

    def _lag_setting(self) -> float | str:
        """The coloration time constant asked for: "auto" (fit it), or a fixed number of seconds (0: none)."""
        if not self.lag_compensation:
            return 0.0
        return "auto" if self.lag_tau_s == "auto" else float(self.lag_tau_s)

    def _sensor(self) -> SensorModel:
        return SensorModel(read_noise_dn=self.read_noise_dn, shot_noise=self.shot_noise,
                           jpeg_quality=self.jpeg_quality)

    def illumination(self, station: Literal["calib", "demo"]) -> Illumination:
        """The light of the calibration (``"calib"``) or demonstration (``"demo"``) station."""
        if station == "calib":
            return Illumination(self.calib_gain, self.calib_offset_dn, self.calib_colour_temp, self.flicker,
                                self.vignetting)
        return Illumination(self.demo_gain, self.demo_offset_dn, self.demo_colour_temp, self.flicker,
                            self.vignetting)

    def _jitter(self, station: str) -> dict:
        if station == "calib":
            return {"shift_px": self.calib_jitter_px, "rot_deg": self.calib_jitter_deg,
                    "scale": self.calib_jitter_scale, "corr_s": self.jitter_corr_s}
        return {"shift_px": self.demo_jitter_px, "rot_deg": self.demo_jitter_deg,
                "scale": self.demo_jitter_scale, "corr_s": self.jitter_corr_s}

    def _camera(self, finger: FingerModel, t_s: np.ndarray, force_n: np.ndarray, rng: np.random.Generator,
                station: str, *, occlusions: bool = False,
                frame_t_s: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Frames of ``finger`` while the true force is ``force_n`` (T, 3) at ``t_s``: the camera's view.

        The frames are taken at ``fps`` from the start of ``t_s``, or at the mid-exposure times
        ``frame_t_s`` (s) when given.
        """
        effective = asymmetric_lag(t_s, force_n, self.tau_load_s, self.tau_unload_s)
        tf = frame_times(t_s, self.fps, self.exposure_s) if frame_t_s is None else np.asarray(frame_t_s, float)
        if tf.size == 0:
            raise DataError(f"the force trace lasts {t_s[-1] - t_s[0]:.4g} s, shorter than one camera exposure "
                            f"({self.exposure_s} s)")
        f_frame = exposure_average(t_s, effective, tf, self.exposure_s)
        poses = pose_track(tf.size, self.fps, rng, **self._jitter(station))
        occ = self._occlusions(tf, rng) if occlusions else None
        frames = render_frames(finger, f_frame, poses, self.illumination(station), self._sensor(), rng,
                               occlusion=occ)
        return {"t_s": tf, "frames": frames, "effective_n": f_frame, "poses": poses}

    def _occlusions(self, tf: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Occluder rectangles (N, 4) px, NaN for none: an object edge across part of the fingertip."""
        occ = np.full((tf.size, 4), np.nan)
        span = tf[-1] - tf[0] + 1.0 / self.fps
        n_events = rng.poisson(self.demo_dropout_rate_hz * span)
        if n_events == 0 or self.demo_dropout_s <= 0:
            return occ
        S = self.image_size_px
        starts = np.sort(tf[0] + rng.uniform(0, span, n_events))
        side = rng.integers(0, 4, n_events)
        depth = rng.uniform(0.45, 0.8, n_events) * S
        rects = np.tile([0.0, 0.0, S, S], (n_events, 1))
        rects[side == 0, 2] = depth[side == 0]          # from the left
        rects[side == 1, 0] = S - depth[side == 1]      # from the right
        rects[side == 2, 3] = depth[side == 2]          # from the top
        rects[side == 3, 1] = S - depth[side == 3]      # from the bottom
        last = np.searchsorted(starts, tf, side="right") - 1     # latest occlusion begun by each frame
        inside = (last >= 0) & (tf - starts[np.maximum(last, 0)] < self.demo_dropout_s)
        occ[inside] = rects[last[inside]]
        return occ

    # --- calibration -------------------------------------------------------------------------

    def station_force(self, rng: np.random.Generator,
                      duration_s: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One set's force at the calibration station: ``(t_s, applied_n, reading_n)``.

        The commanded trajectory (:func:`calibration_trajectory`) through the force controller is
        the force applied ``(T, 3)`` (N); the force sensor's reading adds its noise. Sampled at
        ``force_rate_hz`` for ``duration_s`` (default ``calib_duration_s``).
        """
        t, command = calibration_trajectory(self.calib_duration_s if duration_s is None else duration_s,
                                            self.force_rate_hz, rng, max_normal_n=self.calib_max_normal_n,
                                            friction=self.calib_friction, sweeps=self.calib_sweeps,
                                            turns=self.calib_turns, step_s=self.calib_step_s)
        applied = _force_controller(t, command, self.control_tau_s, self.control_error_n, rng)
        return t, applied, applied + self.force_noise_n * rng.standard_normal(applied.shape)

    def calibration_set(self, finger: FingerModel, seed: int, index: int) -> dict[str, np.ndarray]:
        """Record one calibration set of ``finger``: frames, synchronised force labels, truth."""
        rng = np.random.default_rng(finger_seed(seed, finger.name, f"calib{index}"))
        t, applied, reading = self.station_force(rng)
        cam = self._camera(finger, t, applied, rng, "calib")
        cam["force_t_s"], cam["force_reading_n"] = t, reading
        cam["label_n"] = exposure_average(t, reading, cam["t_s"], self.exposure_s)
        cam["true_n"] = exposure_average(t, applied, cam["t_s"], self.exposure_s)
        return cam

    @one_blas_thread
    def calibrate(self, fingers: Sequence[str] = ("index", "thumb"), seed: int = 0) -> dict:
        """Calibrate each finger at the calibration station; returns a JSON-safe report.

        Per finger: ``calib_n_sets`` sets are recorded, the pipeline's reference and the GLS model
        are fitted on all but the last, and the last (held out) validates. The report holds per
        finger and overall ``rms_n`` (N, all axes), ``rms_normal_n``, per-axis RMS and % of range,
        frame counts and, with ``oracle``, ``oracle_rms_n`` (the better of the two oracles of
        :meth:`_oracle`: ``oracle_noise_rms_n``, ``oracle_total_rms_n``) and ``rms_over_oracle``;
        ``lag_tau_s`` (s) is the coloration time constant inverted, per finger (with
        ``lag_tau_source``: fitted, fixed or none, and the search's held-out-block RMS
        ``lag_cv_rms_n``, ``lag_cv_rms_uncompensated_n``) and overall (the mean over fingers).
        With ``lag_tau_s = "auto"`` it is fitted on the fit sets alone (:mod:`sensors.nail_lag`).
        Validation traces are kept in ``calibration_[finger]`` (``t_s``, ``true_n``, ``estimated_n``,
        ``valid``, ``frame``) for the figures.
        """
        fingers = self._check_fingers(fingers)
        seed = int(seed)
        per_finger: dict[str, dict] = {}
        for name in fingers:
            finger = self.finger_model(name, seed)
            sets = [self.calibration_set(finger, seed, k) for k in range(self.calib_n_sets)]
            train, held = sets[:-1], sets[-1]
            for s in sets:
                s["force_n"] = s["force_reading_n"]
            pipe, est, est_val, lag = self.fit_sets(name, train, held)
            m = force_metrics(held["label_n"], est_val, held["valid"])
            m["n_train_frames"] = int(sum(s["valid"].sum() for s in train))
            m["n_features"] = int(est.n_features_in_)
            m["rms_vs_applied_n"] = force_metrics(held["true_n"], est_val, held["valid"])["rms_n"]
            m.update(lag.summary())
            if self.oracle:
                for kind, oracle in self._oracle(finger, pipe, train, est).items():
                    pred = oracle.predict(held["h"], t_s=held["t_s"])
                    rms = force_metrics(held["label_n"], pred, held["valid"])["rms_n"]
                    m[f"oracle_{kind}_rms_n"] = rms
                m["oracle_rms_n"] = min(m["oracle_noise_rms_n"], m["oracle_total_rms_n"])
                m["rms_over_oracle"] = m["rms_n"] / m["oracle_rms_n"] if m["oracle_rms_n"] else None
            per_finger[name] = m
            self.fingers_[name], self.pipelines_[name], self.estimators_[name] = finger, pipe, est
            self.recorded_.pop(name, None)
            self.calibration_[name] = {"t_s": held["t_s"], "true_n": held["label_n"], "estimated_n": est_val,
                                       "valid": held["valid"], "frame": held["frames"][len(held["t_s"]) // 2]}
        self.subject_seed_ = seed
        self.report_ = self._summarise(per_finger)
        return self.report_

    def fit_sets(self, name: str, train: list[dict], held: dict
                  ) -> tuple[NailPipeline, GLSForceEstimator, np.ndarray, LagFit]:
        """Fit the pipeline's reference and the GLS model on ``train``, estimate ``held``'s force.

        Each set holds ``frames``, ``t_s`` and the force log ``force_t_s``, ``force_n``; the
        colour vectors ``h`` and ``valid`` are added to every set. The GLS model and its coloration
        time constant come from :func:`sensors.nail_lag.fit_lagged_gls` on the training sets'
        arrays alone (``held`` is not seen). Returns the pipeline, the estimator, the held-out
        estimate ``(M, d)`` (N) and the :class:`~sensors.nail_lag.LagFit`.
        """
        pipe = self.new_pipeline()
        fitted = pipe.fit_transform(np.concatenate([s["frames"] for s in train]))
        bounds = np.cumsum([0] + [s["t_s"].size for s in train])
        for k, s in enumerate(train):
            part = slice(bounds[k], bounds[k + 1])
            s["h"], s["valid"] = fitted.h[part], fitted.valid[part]
        res = pipe.transform(held["frames"])
        held["h"], held["valid"], held["reason"] = res.h, res.valid, res.reason
        if not any(s["valid"].any() for s in train):
            raise DataError(f"calibration of {name!r}: no valid frame in the training sets")
        lag = fit_lagged_gls([s["h"] for s in train], [s["t_s"] for s in train], [s["force_t_s"] for s in train],
                             [s["force_n"] for s in train], valid=[s["valid"] for s in train],
                             exposure_s=self.exposure_s, lag_tau_s=self._lag_setting(), sigma=self.sigma,
                             shrinkage=self.shrinkage, lag_window_s=self.lag_window_s)
        est = lag.estimator
        return pipe, est, est.predict(held["h"], t_s=held["t_s"]), lag

    # --- recorded sessions -------------------------------------------------------------------

    @one_blas_thread
    def calibrate_recorded(self, sessions: Sequence[Any], finger: str = "index", validate: int | str = -1) -> dict:
        """Calibrate ``finger`` on recorded sessions, as :meth:`calibrate` does on simulated sets.

        Parameters
        ----------
        sessions : sequence of :class:`sensors.nail_recording.RecordedSession`
            At least two sessions of the one finger: video frames (``image_size_px`` square)
            with mid-exposure time stamps and a force log (N) on the same clock.
        finger : str
            The finger's name (the model is saved as ``gls_<finger>.npz``).
        validate : int or str
            The held-out session (index or name; default the last): the model is fitted on the
            others and validated on it.

        Each frame's force label is the log's mean over the frame's exposure (``exposure_s``
        centred on its time stamp); frames whose exposure the log does not cover are left out.
        The model is fitted to the lagged force, its time constant ``lag_tau_s`` fitted on the
        training sessions (``"auto"``) or fixed, as in :meth:`calibrate`.
        A log of the normal force alone gives a normal-only model (shear 0 with infinite variance
        in estimates). Returns the report of :meth:`calibrate` (no oracle: there is no true model)
        with, per finger, ``train_rms_n``, ``axes`` and ``sessions`` (per session: role, frames,
        synchronised and valid frames, force-log rate, where the frame times came from).
        """
        from sensors.nail_recording import synchronise

        name = self._check_fingers((finger,))[0]
        sessions = list(sessions)
        if len(sessions) < 2:
            raise DataError(f"calibrate_recorded: got {len(sessions)} session(s) of {name!r}; need at least 2 "
                            f"(the model is fitted on all but one and validated on the held-out one)")
        names = [s.name for s in sessions]
        held_at = self._session_index(names, validate)
        sets = [synchronise(s, self.exposure_s) for s in sessions]
        for s, sess in zip(sets, sessions):
            if s["frames"].shape[1] != self.image_size_px:
                raise DataError(f"session {sess.name!r}: frames of {s['frames'].shape[1]} px, but image_size_px is "
                                f"{self.image_size_px}; read the video with size_px={self.image_size_px}")
        n_axes = min(s["label_n"].shape[1] for s in sets)
        for s in sets:
            s["label_n"], s["force_n"] = s["label_n"][:, :n_axes], s["force_n"][:, :n_axes]
        held = sets[held_at]
        train = [s for k, s in enumerate(sets) if k != held_at]
        pipe, est, est_val, lag = self.fit_sets(name, train, held)
        m = force_metrics(held["label_n"], est_val, held["valid"])
        m.update(lag.summary())
        train_est = np.concatenate([est.predict(s["h"], t_s=s["t_s"]) for s in train])
        m["train_rms_n"] = force_metrics(np.concatenate([s["label_n"] for s in train]), train_est,
                                         np.concatenate([s["valid"] for s in train]))["rms_n"]
        m["n_train_frames"] = int(sum(s["valid"].sum() for s in train))
        m["n_features"] = int(est.n_features_in_)
        m["axes"] = list(AXES[:n_axes])
        m["validate_session"] = names[held_at]
        m["sessions"] = [{"name": sess.name, "role": "validate" if k == held_at else "train",
                          "video": str(sess.video.source), "force_log": str(sess.force.source),
                          "time_source": sess.video.time_source, "n_frames": int(sess.video.t_s.size),
                          "n_synchronised": int(s["t_s"].size), "n_valid": int(s["valid"].sum()),
                          "force_rate_hz": float(sess.force.rate_hz), "force_axes": int(sess.force.force_n.shape[1])}
                         for k, (sess, s) in enumerate(zip(sessions, sets))]
        self.pipelines_[name], self.estimators_[name] = pipe, est
        self.fingers_.pop(name, None)
        self.recorded_[name] = {"sessions": names, "validate_session": names[held_at], "axes": m["axes"]}
        self.calibration_[name] = {"t_s": held["t_s"], "true_n": pad_axes(held["label_n"], np.nan),
                                   "estimated_n": pad_axes(est_val, np.nan), "valid": held["valid"],
                                   "frame": held["frames"][len(held["t_s"]) // 2]}
        per_finger = {k: v for k, v in self.report_.get("fingers", {}).items() if k in self.estimators_}
        per_finger[name] = m
        self.report_ = self._summarise(per_finger)
        return self.report_

    @staticmethod
    def _session_index(names: list[str], validate: int | str) -> int:
        if isinstance(validate, str) and not validate.lstrip("-").isdigit():
            if validate not in names:
                raise DataError(f"validate: no session named {validate!r}; sessions: {', '.join(names)}")
            return names.index(validate)
        k = int(validate)
        if not -len(names) <= k < len(names):
            raise DataError(f"validate: session index {k} out of range for {len(names)} sessions")
        return k % len(names)

    def estimate_frames(self, finger: str, frames: np.ndarray, t_s: np.ndarray) -> ForceMeasurement:
        """Force of ``finger`` from camera frames ``(N, S, S, 3)`` uint8 BGR taken at ``t_s`` (N,) s.

        ``S`` is ``image_size_px``. Invalid frames give NaN (with their reason); a normal-only
        model gives shear 0 with infinite variance.
        """
        self._check_calibrated(finger)
        frames = check_frames(frames)
        if frames.shape[1] != self.image_size_px:
            raise DataError(f"estimate_frames: frames of {frames.shape[1]} px, expected image_size_px = "
                            f"{self.image_size_px} (the size the model was calibrated at)")
        t = as_array("estimate_frames: t_s", t_s, (frames.shape[0],))
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise DataError("estimate_frames: frame times t_s must increase strictly")
        return self._estimate(finger, frames, t)

    def _estimate(self, finger: str, frames: np.ndarray, t_s: np.ndarray) -> ForceMeasurement:
        res = self.pipelines_[finger].transform(frames)
        est, cov = self.estimators_[finger].predict(res.h, return_cov=True, t_s=t_s)
        est, cov = pad_axes(est, 0.0), _pad_cov(cov)
        est[~res.valid] = np.nan
        cov[~res.valid] = np.nan
        return ForceMeasurement(t_s=t_s, force_n=est, valid=res.valid, reason=res.reason, force_cov=cov)

    def _check_calibrated(self, finger: str) -> None:
        if finger not in self.estimators_:
            known = ", ".join(sorted(self.estimators_)) or "none"
            raise NotCalibratedError(f"finger {finger!r} is not calibrated (calibrated: {known}); call "
                                     f"calibrate(fingers=[...], seed=...) or load(folder) first")

    def _oracle(self, finger: FingerModel, pipe: NailPipeline, train: list[dict], fitted: GLSForceEstimator,
                stride: int = 2) -> dict[str, GLSForceEstimator]:
        """GLS estimators given the simulator's true linearised model (Lin et al. eq. 1 at its best).

        The noise-free colour vectors of the training frames (the same camera, demosaicing and
        JPEG, but no sensor noise, flicker or pose jitter), regressed on the effective force the
        tissue felt, give the true linearised model ``a*``, ``B*``; the recorded minus the
        noise-free colour vectors are the noise (its mean joins ``a*``). Two oracles use it:
        ``"noise"`` weights by the full noise covariance, ``"total"`` by the full covariance of
        everything the linear model leaves (noise, nonlinearity, lag), the best weighting a GLS
        with this model can have. Both invert the coloration lag as the ``fitted`` model does
        (its time constant).
        Every ``stride``-th training frame is used.
        """
        clean_light = dataclasses.replace(self.illumination("calib"), flicker=0.0)
        clean_sensor = dataclasses.replace(self._sensor(), read_noise_dn=0.0, shot_noise=0.0)
        H_clean, H_noisy, F_eff = [], [], []
        for s in train:
            pick = slice(None, None, stride)
            eff = s["effective_n"][pick]
            res = pipe.transform(render_frames(finger, eff, np.zeros((eff.shape[0], 4)), clean_light, clean_sensor,
                                               None))
            ok = res.valid & s["valid"][pick]
            H_clean.append(res.h[ok])
            H_noisy.append(s["h"][pick][ok])
            F_eff.append(eff[ok])
        H_clean, H_noisy, F_eff = map(np.concatenate, (H_clean, H_noisy, F_eff))
        X = np.hstack([np.ones((F_eff.shape[0], 1)), F_eff])
        coef, *_ = np.linalg.lstsq(X, H_clean, rcond=None)
        noise = H_noisy - H_clean
        a, B = coef[0] + noise.mean(axis=0), coef[1:].T
        ridge = 1e-9 * np.eye(noise.shape[1])
        total = H_noisy - a - F_eff @ B.T
        lag = {k: v for k, v in fitted.get_params().items() if k.startswith("lag")}
        return {"noise": GLSForceEstimator.from_model(a, B, np.cov(noise, rowvar=False) + ridge, **lag),
                "total": GLSForceEstimator.from_model(a, B, total.T @ total / total.shape[0] + ridge, **lag)}

    @staticmethod
    def _summarise(per_finger: dict[str, dict]) -> dict:
        def pooled(key):
            vals = [(m[key], m["n_frames"]) for m in per_finger.values() if m.get(key) is not None]
            if not vals:
                return None
            return float(np.sqrt(sum(v * v * n for v, n in vals) / sum(n for _, n in vals)))

        out: dict[str, Any] = {"fingers": per_finger}
        for key in ("rms_n", "rms_normal_n", "rms_shear_x_n", "rms_shear_y_n", "oracle_rms_n",
                    "oracle_noise_rms_n", "oracle_total_rms_n"):
            out[key] = pooled(key)
        pct = [m["rms_normal_pct_range"] for m in per_finger.values() if m.get("rms_normal_pct_range")]
        out["rms_normal_pct_range"] = float(np.mean(pct)) if pct else None
        taus = [m["lag_tau_s"] for m in per_finger.values() if m.get("lag_tau_s") is not None]
        out["lag_tau_s"] = float(np.mean(taus)) if taus else None     # mean over fingers (s)
        if out.get("oracle_rms_n"):
            out["rms_over_oracle"] = out["rms_n"] / out["oracle_rms_n"]
        return out

    @staticmethod
    def _check_fingers(fingers: Sequence[str]) -> tuple[str, ...]:
        if isinstance(fingers, str):
            fingers = (fingers,)
        names = tuple(str(f) for f in fingers)
        if not names or len(set(names)) != len(names) or not all(names):
            raise DataError(f"fingers: expected distinct, non-empty finger names, got {fingers!r}")
        return names

    # --- measurement -------------------------------------------------------------------------

    def measure(self, finger: str, t_s: np.ndarray, force_n: np.ndarray, seed: int) -> ForceMeasurement:
        """What the nail camera at the demonstration station reports for the true force ``force_n``.

        Parameters
        ----------
        finger : str
            A calibrated finger.
        t_s : ndarray (T,)
            Sample times (s) of the true force, strictly increasing (e.g. 1 kHz).
        force_n : ndarray (T, 3)
            True fingertip force (N): normal, shear x, shear y.
        seed : int
            Seeds the camera noise, pose jitter and occlusions of this recording.

        Returns
        -------
        ForceMeasurement
            At the camera's frame times (``fps``): GLS estimate (NaN where the frame is invalid),
            validity, reasons and the GLS covariance ``(B' Sigma^-1 B)^-1``.
        """
        self._check_calibrated(finger)
        if finger not in self.fingers_:
            raise NotCalibratedError(f"finger {finger!r} was calibrated on recorded sessions: there is no "
                                     f"simulated finger to measure; estimate from its frames with "
                                     f"estimate_frames(finger, frames, t_s)")
        t = as_array("measure: t_s", t_s, (None,))
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise DataError(f"measure: t_s must hold at least 2 strictly increasing times, got {t.size} samples")
        f = as_array("measure: force_n", force_n, (t.size, 3))
        rng = np.random.default_rng(finger_seed(seed, finger, "demo"))
        cam = self._camera(self.fingers_[finger], t, f, rng, "demo", occlusions=True)
        return self._estimate(finger, cam["frames"], cam["t_s"])

    def simulate_frames(self, finger: str, t_s: np.ndarray, force_n: np.ndarray, frame_t_s: np.ndarray, *,
                        seed: int, subject_seed: int = 0, station: Literal["calib", "demo"] = "calib",
                        occlusions: bool = False) -> dict[str, np.ndarray]:
        """The simulated nail camera's frames of ``finger`` (of subject ``subject_seed``) at given times.

        Parameters
        ----------
        t_s, force_n : ndarray (T,), (T, 3)
            The true force (N) on a fine time grid (s), strictly increasing.
        frame_t_s : ndarray (N,)
            Mid-exposure time (s) of each frame; every exposure must lie inside ``t_s``.
        seed : int
            Seeds the camera noise and pose jitter.

        Returns ``t_s`` (N,), ``frames`` (N, S, S, 3) uint8 BGR and ``effective_n`` (N, 3), the
        lagged, exposure-averaged force the tissue showed.
        """
        t = as_array("simulate_frames: t_s", t_s, (None,))
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise DataError("simulate_frames: t_s must hold at least 2 strictly increasing times")
        f = as_array("simulate_frames: force_n", force_n, (t.size, 3))
        tf = as_array("simulate_frames: frame_t_s", frame_t_s, (None,))
        half = self.exposure_s / 2
        if tf.size == 0 or np.any(np.diff(tf) <= 0) or tf[0] - half < t[0] or tf[-1] + half > t[-1]:
            raise DataError(f"simulate_frames: frame_t_s must increase strictly with every exposure inside "
                            f"[{t[0]}, {t[-1]}] s")
        rng = np.random.default_rng(finger_seed(seed, finger, f"frames-{station}"))
        cam = self._camera(self.finger_model(finger, subject_seed), t, f, rng, station, occlusions=occlusions,
                           frame_t_s=tf)
        return {"t_s": cam["t_s"], "frames": cam["frames"], "effective_n": cam["effective_n"]}

    def segmentation_steps(self, finger: str, frame: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Pipeline steps on one frame (default: a held-out calibration frame), for figure 5."""
        if finger not in self.pipelines_:
            raise NotCalibratedError(f"finger {finger!r} is not calibrated")
        if frame is None:
            if "frame" not in self.calibration_.get(finger, {}):
                raise DataError(f"no calibration frame of {finger!r} is kept; pass a frame")
            frame = self.calibration_[finger]["frame"]
        return self.pipelines_[finger].steps(frame)

    # --- files -------------------------------------------------------------------------------

    def _fingerprint(self) -> dict:
        """The parameters a saved model depends on (a file made with others is refused)."""
        keys = ("image_size_px", "finger_width_frac", "n_response_fields", "response_amplitude_dn",
                "response_nonlinearity", "norm_size_px", "region_grid", "region_fill", "white_balance", "hsv_of")
        out = {k: getattr(self, k) for k in keys}
        if self.finger_enters_from != "none":     # only then: models saved before the option still load
            out["finger_enters_from"] = self.finger_enters_from
        return out

    def save(self, folder: str | os.PathLike) -> list[Path]:
        """Save every calibrated finger as ``<folder>/gls_<finger>.npz`` (kind ``gls_estimator``)."""
        if not self.estimators_:
            raise NotCalibratedError("nothing to save: no finger is calibrated")
        paths = []
        for name, est in self.estimators_.items():
            extras = {f"pipeline.{k}": v for k, v in self.pipelines_[name].state().items()}
            cal = self.calibration_.get(name, {})
            extras.update({f"validation.{k}": v for k, v in cal.items()})
            recorded = self.recorded_.get(name)
            report = self.report_.get("fingers", {}).get(name, {})
            meta = {"finger": name, "subject_seed": None if recorded else self.subject_seed_, "source": "nail_gls",
                    "config": self._fingerprint(), "report": report, "recorded": recorded,
                    "lag": {"lag_tau_s": float(est.lag_tau_s),
                            "lag_tau_source": report.get("lag_tau_source", "fixed" if est.lag_tau_s else "none")}}
            paths.append(est.save(Path(folder) / f"gls_{name}.npz", extras=extras, meta=meta))
        return paths

    def _loaded_lag(self, path: Path, est: GLSForceEstimator, meta: dict) -> dict[str, Any]:
        """The coloration time constant a loaded model inverts, and where it came from.

        ``lag_tau_s = "auto"``: the one saved with the model (fitted at its calibration). A model
        file saved before the time constant was fitted (no ``lag`` entry) keeps the ``lag_tau_s``
        its estimator was fitted with (``lag_tau_source = "saved"``), with a warning to
        recalibrate. A fixed ``lag_tau_s`` (or ``lag_compensation = false``) replaces it.
        """
        setting = self._lag_setting()
        saved = meta.get("lag")
        if setting != "auto":
            return {"lag_tau_s": float(setting), "lag_tau_source": "fixed" if setting else "none"}
        if isinstance(saved, dict) and saved.get("lag_tau_s") is not None:
            return {"lag_tau_s": float(saved["lag_tau_s"]), "lag_tau_source": str(saved.get("lag_tau_source", "fitted"))}
        tau = float(est.lag_tau_s)
        warnings.warn(f"{path}: a model saved before the coloration time constant was fitted per finger; it keeps "
                      f"the lag_tau_s it was fitted with ({tau:g} s). Recalibrate to fit it from the calibration "
                      f"data, or set sensor.lag_tau_s to your finger's value", UserWarning, stacklevel=3)
        return {"lag_tau_s": tau, "lag_tau_source": "saved"}

    def load(self, folder: str | os.PathLike, fingers: Sequence[str] = ("index", "thumb")) -> dict:
        """Load the fingers saved by :meth:`save`; returns their calibration report.

        The coloration time constant is the one saved with each model (``lag_tau_s = "auto"``)
        or the fixed ``lag_tau_s``; see :meth:`_loaded_lag`.
        """
        per_finger = {}
        for name in self._check_fingers(fingers):
            path = Path(folder) / f"gls_{name}.npz"
            est, extras, meta = GLSForceEstimator.load_with_extras(path)
            if meta.get("source") != "nail_gls" or meta.get("finger") != name:
                raise FileFormatError(f"{path}: not a nail_gls model of finger {name!r}")
            if meta.get("config") != self._fingerprint():
                raise FileFormatError(f"{path}: saved with other camera/pipeline parameters "
                                      f"({meta.get('config')}); recalibrate")
            recorded = meta.get("recorded")
            pipe = self.new_pipeline().set_state({k[9:]: v for k, v in extras.items() if k.startswith("pipeline.")})
            if pipe.n_features != est.n_features_in_:
                raise FileFormatError(f"{path}: pipeline regions and GLS model disagree in size")
            lag = self._loaded_lag(path, est, meta)
            est.set_params(lag_tau_s=lag["lag_tau_s"], lag_window_s=self.lag_window_s)
            self.pipelines_[name], self.estimators_[name] = pipe, est
            self.calibration_[name] = {k[11:]: v for k, v in extras.items() if k.startswith("validation.")}
            per_finger[name] = dict(meta.get("report", {}))
            if per_finger[name]:
                per_finger[name].update(lag)
            if recorded:                      # calibrated on recordings: no simulated finger
                self.fingers_.pop(name, None)
                self.recorded_[name] = dict(recorded)
                continue
            seed = int(meta["subject_seed"])
            self.fingers_[name] = self.finger_model(name, seed)
            self.recorded_.pop(name, None)
            if self.subject_seed_ not in (None, seed):
                raise FileFormatError(f"{path}: finger of subject seed {seed}, others loaded are of "
                                      f"{self.subject_seed_}")
            self.subject_seed_ = seed
        self.report_ = self._summarise(per_finger) if all(per_finger.values()) else {"fingers": per_finger}
        return self.report_
