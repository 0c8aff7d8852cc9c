"""The ``flexiforce`` force source: thin-film sensors on the object (Lin et al. IV-A, figs. 7-8).

Lin et al. put two FlexiForce sensors on the object to compare with nail imaging and found "a
large noise of the force measurement by FlexiForce sensors"; citing Park (1999), "the
repeatability of the FlexiForce sensor ranges from 75% to 91% and it is worst for lowest
forces". The simulated sensor reads only the **normal** force; its shear outputs are always 0
with infinite variance in ``force_cov`` (not measured, not a force of zero).

Reading model for one recording (one loading of the sensor), per finger:

* **repeatability**: a gain ``1 + N(0, cv_gain)`` and an offset ``N(0, offset_n)`` drawn per
  recording, chosen so that the coefficient of variation across recordings,
  ``sqrt(cv_gain^2 + (offset_n / f)^2)``, is ``1 - repeatability_low`` at ``low_force_n`` and
  ``1 - repeatability_high`` at ``high_force_n`` (repeatability here = 1 - CV);
* **hysteresis**: reads low while loading and high while unloading, at most ``hysteresis`` of
  full scale at mid-range, switching with the sign of the force rate;
* **drift (creep)**: the reading grows by ``creep_per_decade`` per decade of time under load;
* **sensitivity**: each sensor's raw sensitivity differs by ``sensitivity_spread`` (std); the
  linear calibration of :meth:`FlexiForceSource.calibrate` (known loads) removes it;
* **electronics**: white noise, an activation threshold, clipping at full scale and an ADC.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from forcelfd.errors import ConfigError, DataError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.sources import ForceMeasurement
from forcelfd.types import as_array
from sensors.nail_camera import finger_seed
from sensors.nail_gls import NotCalibratedError

__all__ = ["FlexiForceSource"]


@register("sensor", "flexiforce")
@dataclasses.dataclass
class FlexiForceSource:
    """Thin-film FlexiForce sensor on the object: 1-D normal force, 75-91 % repeatability (Lin et al.)."""

    rate_hz: float = param(100.0, gt=0, le=10000, unit="Hz", doc="sampling rate of the sensor's DAQ")
    full_scale_n: float = param(20.0, gt=0, unit="N", doc="full-scale force; readings clip there")
    repeatability_low: float = param(0.75, gt=0, lt=1, doc="repeatability (1 - CV) at low_force_n")
    repeatability_high: float = param(0.91, gt=0, lt=1, doc="repeatability (1 - CV) at high_force_n")
    low_force_n: float = param(1.0, gt=0, unit="N", doc="force where repeatability_low holds")
    high_force_n: float = param(8.0, gt=0, unit="N", doc="force where repeatability_high holds")
    hysteresis: float = param(0.03, ge=0, lt=0.5, doc="largest loading/unloading difference / full scale")
    hysteresis_rate_n_s: float = param(1.0, gt=0, unit="N/s", doc="force rate at which hysteresis is fully on")
    creep_per_decade: float = param(0.03, ge=0, doc="relative reading growth per decade of time under load")
    noise_n: float = param(0.08, ge=0, unit="N", doc="white noise of the reading (std)")
    threshold_n: float = param(0.15, ge=0, unit="N", doc="activation threshold: lower forces read 0")
    adc_bits: int = param(10, ge=4, le=24, doc="ADC resolution over full scale")
    sensitivity_spread: float = param(0.2, ge=0, lt=0.5, doc="sensor-to-sensor sensitivity spread (std)")
    calib_loads_n: list[float] = param([0.5, 1.0, 2.0, 4.0, 6.0, 8.0], gt=0, unit="N",
                                       doc="known loads applied by calibrate()")
    calib_repeats: int = param(5, ge=1, doc="loadings per calibration load")

    def __post_init__(self) -> None:
        if self.low_force_n >= self.high_force_n:
            raise ConfigError(f"sensor.low_force_n: got {self.low_force_n} N, expected less than high_force_n "
                              f"({self.high_force_n} N)")
        if self.repeatability_low > self.repeatability_high:
            raise ConfigError(f"sensor.repeatability_low: got {self.repeatability_low}, expected at most "
                              f"repeatability_high ({self.repeatability_high}): worst at low force")
        if not self.calib_loads_n or len(set(self.calib_loads_n)) < 2:
            raise ConfigError(f"sensor.calib_loads_n: got {self.calib_loads_n}, expected at least 2 distinct loads")
        cv_lo, cv_hi = 1 - self.repeatability_low, 1 - self.repeatability_high
        lo, hi = self.low_force_n, self.high_force_n
        offset2 = (cv_lo ** 2 - cv_hi ** 2) / (1 / lo ** 2 - 1 / hi ** 2)
        self.offset_n_ = float(np.sqrt(max(offset2, 0.0)))
        self.cv_gain_ = float(np.sqrt(max(cv_hi ** 2 - offset2 / hi ** 2, 0.0)))
        self.sensors_: dict[str, dict[str, float]] = {}
        self.calibration_: dict[str, dict[str, Any]] = {}

    # --- the sensor ------------------------------------------------------------------------

    def repeatability(self, force_n: np.ndarray | float) -> np.ndarray:
        """Model repeatability (1 - CV across loadings) at ``force_n`` (N)."""
        f = np.maximum(np.abs(np.asarray(force_n, dtype=float)), 1e-9)
        return 1 - np.sqrt(self.cv_gain_ ** 2 + (self.offset_n_ / f) ** 2)

    def _sensitivity(self, finger: str, seed: int) -> float:
        rng = np.random.default_rng(finger_seed(seed, finger, "flexiforce"))
        return float(np.clip(1 + self.sensitivity_spread * rng.standard_normal(), 0.3, 3.0))

    def _raw(self, t_s: np.ndarray, normal_n: np.ndarray, sensitivity: float,
             rng: np.random.Generator) -> np.ndarray:
        """Raw reading (in N of the nominal sensitivity) of one loading, at the samples ``t_s``."""
        f = np.maximum(normal_n, 0.0)
        gain = 1 + self.cv_gain_ * rng.standard_normal()
        offset = self.offset_n_ * rng.standard_normal()
        loaded = f > self.threshold_n
        dt = np.diff(t_s, prepend=t_s[0])
        t_load = np.cumsum(dt * loaded)                                   # time under load (s)
        creep = 1 + self.creep_per_decade * np.log10(1 + t_load)
        rate = np.gradient(f, t_s) if f.size > 1 else np.zeros_like(f)
        k = max(1, int(round(0.05 / max(np.median(dt[1:]) if f.size > 1 else 1.0, 1e-6))))
        rate = np.convolve(rate, np.ones(k) / k, mode="same")            # 50 ms smoothing
        fs = self.full_scale_n
        u = np.clip(f / fs, 0, 1)
        hyst = -4 * self.hysteresis * fs * u * (1 - u) * np.tanh(rate / self.hysteresis_rate_n_s)
        reading = (gain * f * creep + hyst + offset * loaded) * sensitivity
        return np.where(loaded, reading, 0.0)

    def _electronics(self, raw: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Noise, clipping and ADC; returns the reading and whether it clipped."""
        y = raw + self.noise_n * rng.standard_normal(raw.shape)
        lsb = self.full_scale_n / (2 ** self.adc_bits - 1)
        clipped = y >= self.full_scale_n
        return np.clip(np.round(y / lsb) * lsb, 0, self.full_scale_n), clipped

    # --- ForceSource -------------------------------------------------------------------------

    def calibrate(self, fingers: Sequence[str] = ("index", "thumb"), seed: int = 0) -> dict:
        """Linear calibration of each finger's sensor with known loads; a JSON-safe report.

        Each load of ``calib_loads_n`` is applied ``calib_repeats`` times (one loading each,
        held 2 s, the reading averaged over the last second); ``gain`` and ``offset`` come from a
        least-squares line. The report gives per finger the fit's RMS error (N) and the measured
        repeatability (1 - CV) at each load.
        """
        if isinstance(fingers, str):
            fingers = (fingers,)
        names = tuple(str(f) for f in fingers)
        if not names or len(set(names)) != len(names):
            raise DataError(f"fingers: expected distinct finger names, got {fingers!r}")
        report: dict[str, Any] = {"fingers": {}}
        t = np.arange(0, 2.0, 1 / self.rate_hz)
        for name in names:
            sens = self._sensitivity(name, seed)
            rng = np.random.default_rng(finger_seed(seed, name, "flexiforce-calib"))
            loads = np.repeat(np.asarray(self.calib_loads_n, dtype=float), self.calib_repeats)
            ramp = np.clip(t / 0.3, 0, 1)
            reads = np.array([self._electronics(self._raw(t, load * ramp, sens, rng), rng)[0][t >= 1.0].mean()
                              for load in loads])                        # a few dozen loadings, not samples
            A = np.column_stack([loads, np.ones_like(loads)])
            (gain, offset), *_ = np.linalg.lstsq(A, reads, rcond=None)
            est = (reads - offset) / gain
            per_load = est.reshape(-1, self.calib_repeats)
            rep = 1 - per_load.std(axis=1, ddof=1) / np.asarray(self.calib_loads_n) if self.calib_repeats > 1 \
                else np.full(len(self.calib_loads_n), np.nan)
            self.sensors_[name] = {"sensitivity": sens, "gain": float(gain), "offset": float(offset)}
            self.calibration_[name] = {"loads_n": loads, "estimated_n": est}
            report["fingers"][name] = {
                "rms_n": float(np.sqrt(np.mean((est - loads) ** 2))), "gain": float(gain), "offset_n": float(offset),
                "repeatability": {f"{load:g}_n": (None if not np.isfinite(r) else float(r))
                                  for load, r in zip(self.calib_loads_n, rep)}}
        report["rms_n"] = float(np.sqrt(np.mean([m["rms_n"] ** 2 for m in report["fingers"].values()])))
        return report

    def measure(self, finger: str, t_s: np.ndarray, force_n: np.ndarray, seed: int) -> ForceMeasurement:
        """The sensor's reading of the true force: normal only, at ``rate_hz``.

        ``force_n[:, 0]`` (the normal force, N) is what the film sees; the estimate's shear
        columns are 0 with infinite variance (not measured). Samples where the film clipped at
        full scale are invalid ("saturated").
        """
        if finger not in self.sensors_:
            known = ", ".join(sorted(self.sensors_)) or "none"
            raise NotCalibratedError(f"finger {finger!r} has no calibrated FlexiForce sensor (calibrated: {known}); "
                                     f"call calibrate(fingers=[...], seed=...) first")
        t = as_array("measure: t_s", t_s, (None,))
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise DataError(f"measure: t_s must hold at least 2 strictly increasing times, got {t.size} samples")
        f = as_array("measure: force_n", force_n, (t.size, 3))
        n = int(np.floor((t[-1] - t[0]) * self.rate_hz + 1e-9)) + 1
        ts = t[0] + np.arange(n) / self.rate_hz
        normal = np.interp(ts, t, f[:, 0])
        cal = self.sensors_[finger]
        rng = np.random.default_rng(finger_seed(seed, finger, "flexiforce"))
        reading, clipped = self._electronics(self._raw(ts, normal, cal["sensitivity"], rng), rng)
        est = np.zeros((n, 3))
        est[:, 0] = np.maximum((reading - cal["offset"]) / cal["gain"], 0.0)
        # the reading's own variance model: repeatability (gain and offset per loading) plus noise
        scale = cal["sensitivity"] / cal["gain"]
        cov = np.zeros((n, 3, 3))
        cov[:, 0, 0] = (self.cv_gain_ * est[:, 0]) ** 2 + (self.offset_n_ ** 2 + self.noise_n ** 2) * scale ** 2
        cov[:, 1, 1] = cov[:, 2, 2] = np.inf
        valid = ~clipped
        est[~valid] = np.nan
        reason = tuple("" if v else "saturated" for v in valid)
        return ForceMeasurement(t_s=ts, force_n=est, valid=valid, reason=reason, force_cov=cov)
