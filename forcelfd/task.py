"""The task: the object to grasp and the water poured into it.

This is core config (``conf/task/*.yaml``), shared by every robot backend and
experiment. Override paths the project keeps: ``task.object.mass_kg``,
``task.object.lateral_friction``, ``task.object.radius_m``, ``task.water.mass_kg``
(0 = no water), ``task.water.start_s``, ``task.water.duration_s``.
"""

from __future__ import annotations

import dataclasses

from forcelfd.errors import ConfigError
from forcelfd.params import param, validate

__all__ = ["ObjectConfig", "WaterConfig", "TaskConfig", "task_from_config", "min_grip_force_n", "G_M_S2"]

G_M_S2 = 9.81
"""Gravitational acceleration (m/s²)."""


@dataclasses.dataclass(frozen=True)
class ObjectConfig:
    """The grasped object: a cylinder (cup)."""

    name: str = param("cup", doc="object name, for logs and metadata")
    mass_kg: float = param(0.2, gt=0.0, le=10.0, unit="kg", doc="empty mass")
    radius_m: float = param(0.03, gt=0.005, le=0.04, unit="m", doc="cylinder radius (the hand opens to 0.08 m)")
    height_m: float = param(0.10, gt=0.01, le=0.5, unit="m", doc="cylinder height")
    lateral_friction: float = param(0.7, gt=0.0, le=2.0, doc="Coulomb friction coefficient finger-object")


@dataclasses.dataclass(frozen=True)
class WaterConfig:
    """Water poured into the held object: a mass increase over a window, plus the pour's impact."""

    mass_kg: float = param(0.0, ge=0.0, le=5.0, unit="kg", doc="water mass; 0 means no water")
    start_s: float = param(12.0, ge=0.0, unit="s", doc="pour start, from the start of the hold")
    duration_s: float = param(2.0, gt=0.0, unit="s", doc="pour duration")
    impact_n: float = param(0.3, ge=0.0, le=20.0, unit="N", doc="peak downward force of the falling water")


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """A grasp-and-hold task; ``duration_s`` is the length of the hold phase."""

    name: str = param("cup", doc="task name")
    duration_s: float = param(16.0, gt=0.0, le=600.0, unit="s", doc="length of the hold after lift-off")
    object: ObjectConfig = dataclasses.field(default_factory=ObjectConfig)
    water: WaterConfig = dataclasses.field(default_factory=WaterConfig)

    def __post_init__(self) -> None:
        w = self.water
        if w.mass_kg > 0 and w.start_s + w.duration_s > self.duration_s:
            raise ConfigError(
                f"task.water: the pour ends at start_s + duration_s = {w.start_s + w.duration_s:g} s, past "
                f"the end of the hold task.duration_s = {self.duration_s:g} s; pour earlier or hold longer")

    def total_mass_kg(self, with_water: bool = True) -> float:
        """Object mass plus (optionally) all the water (kg)."""
        return self.object.mass_kg + (self.water.mass_kg if with_water else 0.0)

    def min_grip_force_n(self, with_water: bool = False, n_fingers: int = 2) -> float:
        """Analytic minimum grip force per finger m·g/(n·μ) to hold the object (N)."""
        return min_grip_force_n(self.total_mass_kg(with_water), self.object.lateral_friction, n_fingers)


def min_grip_force_n(mass_kg: float, friction: float, n_fingers: int = 2) -> float:
    """Coulomb limit: the normal force per finger that holds ``mass_kg`` with ``n_fingers`` (N)."""
    if mass_kg < 0 or friction <= 0 or n_fingers < 1:
        raise ValueError(f"min_grip_force_n: need mass_kg >= 0, friction > 0, n_fingers >= 1; "
                         f"got {mass_kg}, {friction}, {n_fingers}")
    return mass_kg * G_M_S2 / (n_fingers * friction)


def task_from_config(node) -> TaskConfig:
    """Validate the ``task`` config node into a :class:`TaskConfig`."""
    return validate(TaskConfig, node, path="task")
