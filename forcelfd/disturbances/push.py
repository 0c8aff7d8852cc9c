"""``tug`` and ``shake``: an external force on the held object, a step with soft edges or a sinusoid."""

from __future__ import annotations

import dataclasses
import math

from forcelfd.engine import minimum_jerk
from forcelfd.errors import ConfigError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.scene import NO_LOAD, Disturbance, ObjectLoad, WorldState

__all__ = ["Tug", "Shake"]


def _window(hold_t_s: float | None, start_s: float, duration_s: float) -> float | None:
    """Time into the window ``[start_s, start_s + duration_s]`` of the hold clock (s), None outside it."""
    if hold_t_s is None or hold_t_s < start_s or hold_t_s > start_s + duration_s:
        return None
    return hold_t_s - start_s


def _vector(key: str, value) -> tuple[float, float, float]:
    v = tuple(float(x) for x in value)
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ConfigError(f"{key}: expected [x, y, z] of finite numbers, got {list(value)!r}")
    return v


@register("disturbance", "tug")
@dataclasses.dataclass
class Tug(Disturbance):
    """A steady pull on the held object, as a hand tugging at the cup.

    ``force_n`` in the world frame, at its centre, from ``start_s`` after lift-off for ``duration_s``, rising and
    falling over ``rise_s`` (minimum jerk)."""

    force_n: list[float] = param([0.0, 0.0, -1.0], ge=-50.0, le=50.0, unit="N", doc="the pull [x, y, z], world frame")
    start_s: float = param(1.0, ge=0.0, unit="s", doc="start after lift-off")
    duration_s: float = param(1.0, gt=0.0, unit="s", doc="how long it pulls")
    rise_s: float = param(0.1, ge=0.0, unit="s", doc="rise and fall time")

    def __post_init__(self) -> None:
        self._f = _vector("tug.force_n", self.force_n)
        if 2 * self.rise_s > self.duration_s:
            raise ConfigError(f"tug.rise_s: got {self.rise_s:g} s, more than half of duration_s = "
                              f"{self.duration_s:g} s")

    def load(self, world: WorldState) -> ObjectLoad:
        tau = _window(world.hold_t_s, self.start_s, self.duration_s)
        if tau is None:
            return NO_LOAD
        s = 1.0 if self.rise_s == 0 else min(tau, self.duration_s - tau, self.rise_s) / self.rise_s
        w = minimum_jerk(s)
        return ObjectLoad(0.0, ((tuple(w * f for f in self._f), None),))


@register("disturbance", "shake")
@dataclasses.dataclass
class Shake(Disturbance):
    """A sinusoidal force on the held object, as a shaken cup.

    Amplitude ``amplitude_n`` along ``axis`` (world frame) at ``frequency_hz``, from ``start_s`` after lift-off
    for ``duration_s``."""

    amplitude_n: float = param(1.0, gt=0.0, le=50.0, unit="N", doc="force amplitude")
    axis: list[float] = param([0.0, 1.0, 0.0], doc="direction [x, y, z] (normalised), world frame")
    frequency_hz: float = param(5.0, gt=0.0, le=100.0, unit="Hz", doc="shake frequency")
    start_s: float = param(1.0, ge=0.0, unit="s", doc="start after lift-off")
    duration_s: float = param(1.0, gt=0.0, unit="s", doc="how long it shakes")

    def __post_init__(self) -> None:
        a = _vector("shake.axis", self.axis)
        norm = math.sqrt(sum(x * x for x in a))
        if norm == 0:
            raise ConfigError("shake.axis: got [0, 0, 0], expected a direction")
        self._axis = tuple(x / norm for x in a)

    def load(self, world: WorldState) -> ObjectLoad:
        tau = _window(world.hold_t_s, self.start_s, self.duration_s)
        if tau is None:
            return NO_LOAD
        f = self.amplitude_n * math.sin(2 * math.pi * self.frequency_hz * tau)
        return ObjectLoad(0.0, ((tuple(f * x for x in self._axis), None),))
