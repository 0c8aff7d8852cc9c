"""Sensor faults: a dead, stuck or NaN tactile receptor or fingertip force sensor, and dropped camera frames.

Each acts on what a controller sees, from ``start_s`` (time since reset) for ``duration_s`` (null: to the end).
``dead``: the output reads 0; ``stuck``: it keeps the value it had when the fault began; ``nan``: it reads NaN
(a broken cable; a controller must not send it to a motor).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from forcelfd.errors import ConfigError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.scene import Disturbance
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState

__all__ = ["ReceptorFault", "ForceSensorFault", "CameraDropout"]

MODES = ("dead", "stuck", "nan")


@dataclasses.dataclass
class _Timed(Disturbance):
    """A fault active from ``start_s`` for ``duration_s`` (None: to the end), on the run's clock (s)."""

    start_s: float = param(0.0, ge=0.0, unit="s", doc="when the fault begins, since reset")
    duration_s: float | None = param(None, gt=0.0, unit="s", doc="how long it lasts; null: to the end")

    def active(self, t_s: float) -> bool:
        return t_s >= self.start_s and (self.duration_s is None or t_s <= self.start_s + self.duration_s)


@register("disturbance", "receptor_fault")
@dataclasses.dataclass
class ReceptorFault(_Timed):
    """Tactile receptors that fail: dead (0 V), stuck at their last value, or NaN."""

    indices: list[int] = param([0], ge=0, doc="indices of the failing receptor outputs")
    mode: Literal["dead", "stuck", "nan"] = param("dead", doc="dead (0 V), stuck (last value) or nan")

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"receptor_fault.mode: got {self.mode!r}, expected one of {', '.join(MODES)}")
        self._idx = np.asarray(self.indices, dtype=np.int64)

    def reset(self, task: TaskConfig, seed: int) -> None:
        self._held: np.ndarray | None = None
        self._last: np.ndarray | None = None

    def receptors(self, t_s: float, volts: np.ndarray) -> np.ndarray:  # noqa: D102  (the hook of the base)
        if self._idx.size and self._idx.max() >= volts.size:
            raise ConfigError(f"receptor_fault.indices: index {int(self._idx.max())} out of range for a sensor "
                              f"with {volts.size} receptor outputs")
        if not self.active(t_s):
            self._last, self._held = volts, None
            return volts
        out = np.array(volts, dtype=np.float64)
        if self.mode == "stuck":
            if self._held is None:
                self._held = (self._last if self._last is not None else out)[self._idx].copy()
            out[self._idx] = self._held
        else:
            out[self._idx] = 0.0 if self.mode == "dead" else np.nan
        return out


@register("disturbance", "force_sensor_fault")
@dataclasses.dataclass
class ForceSensorFault(_Timed):
    """A fingertip force sensor that fails: reads 0 N (dead), its last reading (stuck) or NaN."""

    finger: int = param(0, ge=0, le=9, doc="index of the fingertip whose sensor fails")
    mode: Literal["dead", "stuck", "nan"] = param("dead", doc="dead (0 N), stuck (last value) or nan")

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"force_sensor_fault.mode: got {self.mode!r}, expected one of {', '.join(MODES)}")

    def reset(self, task: TaskConfig, seed: int) -> None:
        self._held: ContactState | None = None
        self._last: ContactState | None = None

    def contacts(self, t_s: float, contacts: tuple[ContactState, ...]) -> tuple[ContactState, ...]:
        k = self.finger
        if k >= len(contacts):
            raise ConfigError(f"force_sensor_fault.finger: got {k}, the robot has {len(contacts)} fingertips")
        if not self.active(t_s):
            self._last, self._held = contacts[k], None
            return contacts
        c = contacts[k]
        if self.mode == "stuck":
            self._held = self._held or self._last or c
            h = self._held
            bad = ContactState.trusted(c.t_s, h.normal_force_n, h.tangential_force_n, h.slip_velocity_m_s,
                                       h.in_contact, c.finger, h.contact_point_m)
        else:
            v = 0.0 if self.mode == "dead" else float("nan")
            bad = ContactState.trusted(c.t_s, v, v, v, c.in_contact and self.mode == "nan", c.finger,
                                       c.contact_point_m)
        return contacts[:k] + (bad,) + contacts[k + 1:]


@register("disturbance", "camera_dropout")
@dataclasses.dataclass
class CameraDropout(_Timed):
    """Dropped camera frames: a lost tick shows the last state that came through.

    Each tick's state is lost with probability ``drop_fraction`` (seeded); the controller then sees the last
    state that came through (0 before any)."""

    drop_fraction: float = param(0.3, ge=0.0, le=1.0, doc="fraction of ticks whose camera state is lost")

    def reset(self, task: TaskConfig, seed: int) -> None:
        self._rng = np.random.default_rng([int(seed), 0xCA3])
        self._last = 0

    def vision(self, t_s: float, state: int) -> int:
        if self.active(t_s) and self._rng.random() < self.drop_fraction:
            return self._last
        self._last = state
        return state
