"""Learner protocols: what experiments expect of learner plugins.

Two families, one protocol each, beside the sensor protocols of :mod:`forcelfd.sources`:

- a **demonstration learner** (:class:`DemonstrationLearner`) turns a
  :class:`~forcelfd.types.DemonstrationSet` into a desired motion + force
  :class:`~forcelfd.types.Trajectory` (``gmm_gmr``; a ProMP plugin in ``examples/``);
- a **grip learner** (:class:`GripLearner`) learns the least grip force from touch and
  vision and then drives the grip tick by tick (Tada et al.'s Hebbian networks, ``hebbian``).

Optional capabilities a learner may offer (experiments test them with ``isinstance`` and
skip what a learner lacks): :class:`SavableLearner` (files) and, for the figures of
Lin et al. (figs. 10-11), :class:`TrialsView` (the trials as the learner saw them) and
:class:`MixtureView` (the Gaussian components over ``[t, pose, force]``); a task-parameterised learner
offers :class:`FrameConditioned` (the trajectory for new task frames) and :class:`FramesFigure`.

Experiments check a configured plugin with :func:`forcelfd.contracts.require` before any
stage runs, so a missing method stops the run with one line naming it.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np

from forcelfd.errors import DataError
from forcelfd.types import DemonstrationSet, Trajectory

__all__ = ["DemonstrationLearner", "SavableLearner", "TrialsView", "MixtureView", "Mixture", "TaskFrame",
           "FrameConditioned", "FramesFigure", "demo_frames", "GripLearner"]


@runtime_checkable
class DemonstrationLearner(Protocol):
    """Learns a desired motion and grip force over time from demonstrations (Lin et al. II-C/D)."""

    def fit(self, demos: DemonstrationSet) -> DemonstrationLearner:
        """Learn from ``demos`` (trials of any length: ``t_s`` (T,) s, ``pose`` (n_fingers, T, 6) m/rad,
        ``force_n`` (n_fingers, T, 3) N); returns ``self``."""

    def generate(self, t_s: np.ndarray | None = None) -> Trajectory:
        """The learned trajectory at times ``t_s`` (T,) s from the task's start (default: the learner's own
        time grid over the demonstrated duration): ``pose`` (T, 6) m/rad and ``force_n`` (T, 3) N of the
        fingertip midpoint in the demonstrator's frame, with ``pose_cov`` (T, 6, 6) and ``force_cov``
        (T, 3, 3) where the method has them (zeros otherwise)."""


@runtime_checkable
class SavableLearner(Protocol):
    """A learner that writes its fitted state to a pickle-free file and reads it back."""

    def save(self, path: str | os.PathLike) -> os.PathLike:
        """Write the fitted learner to ``path`` (``.npz``, atomically); returns the path written."""

    @classmethod
    def load(cls, path: str | os.PathLike) -> SavableLearner:
        """A learner fitted as the one that saved ``path``."""


@runtime_checkable
class TrialsView(Protocol):
    """A demonstration learner that shows the trials as it saw them (resampled, aligned): fig. 11's dots."""

    def training_trials(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """One ``(t_s (T,) s from the trial's start, signal (T, 9): pose m/rad then force N)`` per trial."""


@dataclasses.dataclass(frozen=True, eq=False)
class Mixture:
    """Gaussian components over ``[t (s), pose (6: m, rad), force (3: N)]`` (10 columns).

    ``weights`` (K,), ``means`` (K, 10), ``covariances`` (K, 10, 10) in those units.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray


@runtime_checkable
class MixtureView(Protocol):
    """A demonstration learner whose model is a Gaussian mixture over time, pose and force (fig. 10)."""

    def mixture(self) -> Mixture:
        """The fitted components."""


@dataclasses.dataclass(frozen=True, eq=False)
class TaskFrame:
    """A frame of the task (where the object stands, where it must go) in the world: its origin
    ``position_m`` (3,) m and its rotation ``yaw_rad`` (rad) about the vertical.

    Demonstrations record theirs in ``Demonstration.meta["frames"]`` as ``{name: {"position_m": [x, y, z],
    "yaw_rad": yaw}}`` (JSON-safe; :func:`demo_frames` reads them back).
    """

    position_m: np.ndarray
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        pos = np.asarray(self.position_m, dtype=np.float64)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)) or not np.isfinite(self.yaw_rad):
            raise DataError(f"TaskFrame: expected a finite position_m (3,) m and yaw_rad, got {self.position_m!r}, "
                             f"{self.yaw_rad!r}")
        object.__setattr__(self, "position_m", pos)
        object.__setattr__(self, "yaw_rad", float(self.yaw_rad))

    def to_meta(self) -> dict:
        """The JSON-safe form stored in a demonstration's metadata."""
        return {"position_m": [float(v) for v in self.position_m], "yaw_rad": self.yaw_rad}


def demo_frames(meta: Mapping) -> dict[str, TaskFrame]:
    """The task frames a demonstration's ``meta["frames"]`` records (empty if none)."""
    return {name: TaskFrame(np.asarray(f["position_m"], dtype=np.float64), float(f.get("yaw_rad", 0.0)))
            for name, f in dict(meta.get("frames") or {}).items()}


@runtime_checkable
class FrameConditioned(Protocol):
    """A demonstration learner that adapts its trajectory to new task frames (a task-parameterised model):
    the experiment passes the frames of the task at hand, in the same world as the demonstrations' frames."""

    frame_names: tuple[str, ...]
    """The frames it needs, e.g. ``("object", "place")``; each demonstration records them in its meta."""

    def generate_at(self, frames: Mapping[str, TaskFrame], t_s: np.ndarray | None = None) -> Trajectory:
        """The trajectory (as :meth:`DemonstrationLearner.generate`) for the task whose frames are ``frames``."""


@runtime_checkable
class FramesFigure(Protocol):
    """A frame-conditioned learner that draws its frames: the demonstrations as each frame sees them and the
    trajectory adapted to new frames (``pickplace`` saves it as ``figures/<learner>_frames.png``)."""

    def frames_figure(self, frames: Mapping[str, TaskFrame] | None = None):
        """A matplotlib Figure for ``frames`` (default: the learner's own default frames)."""


@runtime_checkable
class GripLearner(Protocol):
    """Learns the least grip force from touch and vision, then drives the grip (Tada et al. III, eqs. 1-7).

    The learning procedure (cup_water's learning lifts, replayed through :meth:`partial_fit`) and the
    after-learning hold (:meth:`start_hold`, then :meth:`step` and :meth:`grip_force` each control tick)
    are what ``cup_water``, ``combined``, ``compare`` and the Gymnasium environment call. The attributes
    exist from construction on (empty or zero before learning).
    """

    converged_: bool
    """Whether the last learning trial changed the weights by less than the learner's tolerance."""
    trials_to_converge_: int | None
    """Learning trials until convergence, None before."""
    weight_change_: list[float]
    """Relative change of the strain weights per learning trial."""
    history_: list[dict[str, np.ndarray]]
    """Per learning trial, the network outputs and weights after each tick: ``S_p``, ``S_s``, ``S_a``, ``S_m`` (T,),
    ``w_s`` (T, N), ``w_p`` (T, K) and ``w_v`` (T,) (cup_water's fig. 8 draws ``w_s``, ``w_p``, ``S_m``, ``w_v``)."""
    strain_idx_: np.ndarray | None
    """Indices of the selected strain gauges among the R receptors (None before selection)."""
    pvdf_idx_: np.ndarray | None
    """Indices of the selected PVDF films among the R receptors (None before selection)."""
    w_s_: np.ndarray
    """Strain-vision weights (N,), one per selected gauge."""
    w_p_: np.ndarray
    """PVDF-vision weights (K,), one per selected film."""
    last_: dict[str, float]
    """The last :meth:`step`'s outputs ``S_p``, ``S_s``, ``S_a``, ``S_m``."""

    def select_receptors(self, volts: np.ndarray, is_strain: np.ndarray, vision: np.ndarray,
                         exclude: np.ndarray | None = None) -> GripLearner:
        """Choose the receptors from one recorded lift: ``volts`` (T, R) V minus their baseline, ``is_strain``
        (R,) bool, ``vision`` (T,) in {+1, 0, -1}, ``exclude`` (R,) bool receptors never to choose."""

    def partial_fit(self, s: np.ndarray, p: np.ndarray, v: np.ndarray, m: np.ndarray | float = 1.0) -> GripLearner:
        """Learn from one recorded lift tick by tick: nodes ``s``, ``p`` (T, R), vision ``v`` (T,), motor ``m``."""

    def start_hold(self) -> None:
        """Enter the after-learning mode (v = 0, m = 0; the weights keep learning from touch)."""

    def step(self, s: np.ndarray, p: np.ndarray, v: float = 0.0, m: float = 0.0) -> float:
        """One control tick with nodes ``s``, ``p`` (R,); returns the motor output ``S^m``."""

    def grip_force(self, current_n: float, s_m: float) -> float:
        """The next grip command (N) from the current one (N) and the motor output ``s_m``."""

