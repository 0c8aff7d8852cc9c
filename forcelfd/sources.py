"""Sensor protocols: what experiments expect of sensor plugins.

Sensors differ in what they look at, so there are a few small protocols rather
than one: a **force source** measures a demonstrator's fingertip force (nail
imaging, thin-film sensors); a **tactile sensor** turns the robot's contact
states into receptor outputs (soft fingertip); a **vision sensor** turns the
robot's observation into a discrete slip state. A plugin implements the one that
fits; experiments check with ``isinstance(obj, ForceSource)``.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from forcelfd.errors import DataError
from forcelfd.robot import RobotObservation
from forcelfd.types import ContactState, as_array

__all__ = ["ForceMeasurement", "ForceSource", "SavableSource", "CalibrationView", "TactileSensor", "ReceptorNodes", "ReceptorArray", "VisionSensor"]


@dataclasses.dataclass(frozen=True, eq=False)
class ForceMeasurement:
    """Force of one finger as a force source measured it.

    Attributes
    ----------
    t_s : ndarray, shape (M,)
        Sample times (s), e.g. camera frame times.
    force_n : ndarray, shape (M, 3)
        Estimated force (N): normal, shear x, shear y. Rows where ``valid`` is False
        hold NaN: an invalid frame is never a force of zero.
    valid : ndarray of bool, shape (M,)
        Whether each sample is usable.
    reason : tuple of str, length M
        Why a sample is invalid ("" when valid): "finger not found", "saturated", ...
    force_cov : ndarray, shape (M, 3, 3), optional
        Covariance of the estimate (N²), when the source has one.
    """

    t_s: np.ndarray
    force_n: np.ndarray
    valid: np.ndarray
    reason: tuple[str, ...]
    force_cov: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = as_array("ForceMeasurement.t_s", self.t_s, (None,))
        M = t.size
        f = as_array("ForceMeasurement.force_n", self.force_n, (M, 3), finite=False)
        valid = np.asarray(self.valid, dtype=bool)
        if valid.shape != (M,) or len(self.reason) != M:
            raise DataError(f"ForceMeasurement: valid {valid.shape} and reason ({len(self.reason)}) must have "
                            f"length {M}")
        if not np.all(np.isfinite(f[valid])):
            raise DataError("ForceMeasurement.force_n: a sample marked valid is not finite")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "force_n", f)
        object.__setattr__(self, "valid", valid)
        object.__setattr__(self, "reason", tuple(str(r) for r in self.reason))
        if self.force_cov is not None:
            object.__setattr__(self, "force_cov",
                               as_array("ForceMeasurement.force_cov", self.force_cov, (M, 3, 3), finite=False))


@runtime_checkable
class ForceSource(Protocol):
    """Measures a demonstrator's fingertip force without (or with) a sensor on the finger."""

    def calibrate(self, fingers: Sequence[str], seed: int) -> dict:
        """Calibrate per finger (may be a no-op); returns a JSON-safe report (e.g. RMS error in N)."""

    def measure(self, finger: str, t_s: np.ndarray, force_n: np.ndarray, seed: int) -> ForceMeasurement:
        """Measure the true force ``force_n`` (T, 3) sampled at ``t_s`` (T,) as this source would."""


@runtime_checkable
class SavableSource(Protocol):
    """A force source that writes its per-finger calibration to files (pickle-free)."""

    def save(self, folder: str | os.PathLike) -> list[Path]:
        """Write the fitted per-finger models into ``folder``; returns the files written."""


@runtime_checkable
class CalibrationView(Protocol):
    """A camera-based force source that shows its calibration (Lin et al. figs. 5 and 6)."""

    calibration_: dict[str, dict[str, np.ndarray]]
    """Per finger, the held-out calibration set: ``t_s`` (M,) s, ``true_n`` (M, 3) N, ``estimated_n`` (M, 3) N
    (empty before :meth:`ForceSource.calibrate`)."""

    def segmentation_steps(self, finger: str) -> dict[str, np.ndarray]:
        """The image-processing steps of one calibration frame of ``finger`` (named images)."""


@runtime_checkable
class TactileSensor(Protocol):
    """Turns the robot's contact states, tick by tick, into receptor outputs."""

    def reset(self, seed: int) -> None:
        """Start a new episode (new noise stream; receptor placement is fixed by the plugin's seed)."""

    def read(self, contacts: Sequence[ContactState]) -> np.ndarray:
        """Receptor outputs (V) for this control tick."""


@runtime_checkable
class ReceptorNodes(Protocol):
    """A receptor array's node transform, fitted on a recorded lift: receptor volts -> network inputs."""

    baseline_v: np.ndarray
    """(R,) no-contact output of each receptor (V)."""

    def strain(self, volts: np.ndarray) -> np.ndarray:
        """Strain-gauge nodes ``s`` (..., R) of receptor outputs ``volts`` (..., R) V (PVDF columns 0)."""

    def pvdf(self, volts: np.ndarray) -> np.ndarray:
        """PVDF nodes ``p`` (..., R) of ``volts`` (..., R) V (strain-gauge columns 0)."""


@runtime_checkable
class ReceptorArray(TactileSensor, Protocol):
    """A tactile sensor of R uncalibrated receptors, strain gauges and PVDF films (Tada et al. II): what the
    Hebbian grip learner (``cup_water``, ``combined``, the Gymnasium environment) needs of its skin."""

    n_receptors: int
    """R, the length of :meth:`read`'s output."""
    is_strain: np.ndarray
    """(R,) bool: True for a strain gauge, False for a PVDF film."""
    receptor_names: tuple[str, ...]
    """R short names, for files and figures."""
    rail_v: float
    """The amplifier's output range is +/- this (V); ``math.inf`` if unbounded."""

    def fit_nodes(self, volts: np.ndarray) -> ReceptorNodes:
        """The node transform of one recorded lift, ``volts`` (T, R) V, its first ticks without contact."""

    def saturated(self, volts: np.ndarray) -> np.ndarray:
        """(R,) bool: receptors that reached the rails in ``volts`` (T, R) V (never to be selected)."""


@runtime_checkable
class VisionSensor(Protocol):
    """A camera's discrete reading of the grasp from the robot's observation."""

    def reset(self, seed: int) -> None:
        """Start a new episode."""

    def read(self, observation: RobotObservation) -> int:
        """+1 picking-up success, 0 hand stopped, -1 picking-up failure."""
