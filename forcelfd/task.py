"""The task: the object to grasp, where to place it, the water poured into it and the other disturbances.

This is core config (``conf/task/*.yaml``), shared by every robot backend and
experiment. Override paths the project keeps: ``task.object.mass_kg``,
``task.object.lateral_friction``, ``task.object.radius_m``, ``task.water.mass_kg``
(0 = no water), ``task.water.start_s``, ``task.water.duration_s``.

Objects (``conf/task/cup.yaml``, ``bottle.yaml``, ``box.yaml``; ``task=bottle`` picks one): ``task.object.shape``
is ``cylinder`` (a cup, a bottle) or ``box``. The two fingers close across the object's y axis, so the **grip
width** is ``2 * task.object.radius_m`` for both shapes: a cylinder's radius, a box's half-width between its two
gripped flat faces. A box's size along its x axis is ``task.object.depth_m`` (null: square, ``2 * radius_m``).
A fragile object has a crush limit ``task.object.crush_force_n`` (null: never crushed): a true grip force per
finger above it for longer than ``task.object.crush_window_s`` crushes it (:meth:`TaskConfig.crush_metrics`);
the experiments judge a crushed object a failure.

Poses on the table (the robot's table coordinates: table top z = 0, x away from the robot's base):
``task.object.xy_m`` / ``task.object.yaw_rad`` (where the object stands at pick-up) and ``task.place.xy_m`` /
``task.place.yaw_rad`` (where it must be set down; null = carried as demonstrated, see
:meth:`TaskConfig.place_pose`). Whether a robot reaches them is the robot's to say
(:class:`forcelfd.robot.TableReach`); here they are only checked to be numbers on the table.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from typing import Any, Literal

from forcelfd.errors import ConfigError
from forcelfd.params import param, validate

__all__ = ["ObjectConfig", "PlaceConfig", "WaterConfig", "TaskConfig", "task_from_config", "min_grip_force_n", "G_M_S2",
           "SHAPES"]

SHAPES = ("cylinder", "box")
"""The shapes ``task.object.shape`` accepts."""

G_M_S2 = 9.81
"""Gravitational acceleration (m/s²)."""


@dataclasses.dataclass(frozen=True)
class ObjectConfig:
    """The grasped object: a cylinder (cup, bottle) or a box gripped on two flat faces.

    The fingers close along the object's y axis (its yaw turns the grasp): the grip width is ``2 * radius_m``
    for either shape. A box spans ``2 * radius_m`` along y, ``depth_m`` along x and ``height_m`` up.
    """

    name: str = param("cup", doc="object name, for logs and metadata")
    shape: Literal["cylinder", "box"] = param("cylinder", doc="collision shape: cylinder or box (gripped on the "
                                              "two flat faces normal to its y axis)")
    mass_kg: float = param(0.2, gt=0.0, le=10.0, unit="kg", doc="empty mass")
    radius_m: float = param(0.03, gt=0.005, le=0.2, unit="m", doc="half the grip width: a cylinder's radius, a "
                            "box's half-width across the grip (the robot says how wide its hand opens)")
    depth_m: float | None = param(None, gt=0.005, le=0.3, unit="m", doc="box only: its size along its x axis, "
                                  "perpendicular to the grip; null = 2 * radius_m (a square footprint)")
    height_m: float = param(0.10, gt=0.01, le=0.5, unit="m", doc="object height")
    lateral_friction: float = param(0.7, gt=0.0, le=2.0, doc="Coulomb friction coefficient finger-object")
    grasp_depth_m: float = param(0.025, ge=0.0, le=0.3, unit="m", doc="where the fingertips close: this far below "
                                 "the object's top (the grasp's height on it)")
    crush_force_n: float | None = param(None, gt=0.0, le=1000.0, unit="N", doc="crush limit: a true grip force "
                                        "per finger above it for longer than crush_window_s crushes the object; "
                                        "null = never crushed")
    crush_window_s: float = param(0.1, gt=0.0, le=10.0, unit="s", doc="how long a grip above crush_force_n "
                                  "lasts before the object is crushed (shorter contact transients do not crush)")
    xy_m: list[float] = param([0.5, 0.0], ge=-1.0, le=1.0, unit="m",
                              doc="where the object stands on the table, [x, y] (robot's table coordinates)")
    yaw_rad: float = param(0.0, ge=-math.pi, le=math.pi, unit="rad",
                           doc="the object's rotation about the vertical (the grasp turns with it)")

    def __post_init__(self) -> None:
        _check_xy("task.object.xy_m", self.xy_m)
        if self.shape not in SHAPES:  # validate() checks the Literal; a directly built config is checked here
            raise ConfigError(f"task.object.shape: unknown shape {self.shape!r}; choose from {', '.join(SHAPES)}")
        if self.shape == "cylinder" and self.depth_m is not None and abs(self.depth_m - 2 * self.radius_m) > 1e-9:
            raise ConfigError(f"task.object.depth_m: got {self.depth_m:g} m for a cylinder, whose depth is its "
                              f"diameter 2 * radius_m = {2 * self.radius_m:g} m; set it null, or shape=box")

    @property
    def box_depth_m(self) -> float:
        """The object's size along its x axis, perpendicular to the grip (m): ``depth_m`` or ``2 * radius_m``."""
        return 2 * self.radius_m if self.depth_m is None else float(self.depth_m)

    @property
    def half_extent_m(self) -> float:
        """The largest distance from the object's vertical axis to its side in the grip's plane (m): a cylinder's
        radius; a box's half-width or half-depth, whichever is larger (how far a tilted object's rim reaches)."""
        return self.radius_m if self.shape == "cylinder" else max(self.radius_m, 0.5 * self.box_depth_m)


@dataclasses.dataclass(frozen=True)
class PlaceConfig:
    """Where the object must be set down; null fields: carried as demonstrated (:meth:`TaskConfig.place_pose`)."""

    xy_m: list[float] | None = param(None, ge=-1.0, le=1.0, unit="m",
                                     doc="place target on the table, [x, y]; null = the object's position plus "
                                         "the demonstrated carry")
    yaw_rad: float | None = param(None, ge=-math.pi, le=math.pi, unit="rad",
                                  doc="the object's yaw when set down; null = its yaw at pick-up")

    def __post_init__(self) -> None:
        if self.xy_m is not None:
            _check_xy("task.place.xy_m", self.xy_m)


def _check_xy(key: str, xy) -> None:
    if len(xy) != 2:
        raise ConfigError(f"{key}: expected [x, y] in m, got {list(xy)!r}")


@dataclasses.dataclass(frozen=True)
class WaterConfig:
    """Water poured into the held object: a mass increase over a window, plus the pour's impact."""

    mass_kg: float = param(0.0, ge=0.0, le=5.0, unit="kg", doc="water mass; 0 means no water")
    start_s: float = param(12.0, ge=0.0, unit="s", doc="pour start on ``clock``")
    duration_s: float = param(2.0, gt=0.0, unit="s", doc="pour duration")
    clock: Literal["liftoff", "trial"] = param("liftoff", doc="the pour's clock: time since lift-off (the "
                                               "project's reading) or since the hold trial's start (the time axis "
                                               "of Tada et al.'s fig. 9, which pours at 12-14 s)")
    impact_n: float = param(0.3, ge=0.0, le=20.0, unit="N", doc="peak downward force of the falling water")
    splash_s: float = param(0.2, gt=0.0, le=5.0, unit="s", doc="decay of the first impact to the steady stream's "
                            "force (half the peak)")
    jitter: float = param(0.3, ge=0.0, le=1.0, doc="relative fluctuation of the impact force (seeded, per tick)")

    def start_after_liftoff_s(self, liftoff_t_s: float) -> float:
        """The pour's start on the hold clock (s after lift-off) for a lift-off at ``liftoff_t_s`` (s since the
        trial's start)."""
        return self.start_s if self.clock == "liftoff" else self.start_s - liftoff_t_s


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """A grasp-and-hold task; ``duration_s`` is the length of the hold phase."""

    name: str = param("cup", doc="task name")
    duration_s: float = param(16.0, gt=0.0, le=600.0, unit="s", doc="length of the hold after lift-off")
    object: ObjectConfig = dataclasses.field(default_factory=ObjectConfig)
    place: PlaceConfig = dataclasses.field(default_factory=PlaceConfig)
    water: WaterConfig = dataclasses.field(default_factory=WaterConfig)
    disturbances: list[dict] = param([], doc="more disturbances of the world or the sensors during the run, "
                                     "config nodes by name (conf/disturbance/): e.g. [{name: tug, force_n: [0, 0, "
                                     "-1]}]; the water pour is task.water")

    def __post_init__(self) -> None:
        w = self.water
        if w.mass_kg > 0 and w.start_s + w.duration_s > self.duration_s:
            raise ConfigError(
                f"task.water: the pour ends at start_s + duration_s = {w.start_s + w.duration_s:g} s, past "
                f"the end of the hold task.duration_s = {self.duration_s:g} s; pour earlier or hold longer")

    def place_pose(self, carry_m: float = 0.0) -> tuple[np.ndarray, float]:
        """The place target ``(xy (2,) m, yaw rad)``: ``task.place`` where set, else the object's position moved
        ``carry_m`` along the object's x axis (its yaw) and the object's yaw (the demonstrated carry)."""
        obj_xy = np.asarray(self.object.xy_m, dtype=np.float64)
        if self.place.xy_m is not None:
            xy = np.asarray(self.place.xy_m, dtype=np.float64)
        else:
            yaw = self.object.yaw_rad
            xy = obj_xy + carry_m * np.array([math.cos(yaw), math.sin(yaw)])
        yaw = self.object.yaw_rad if self.place.yaw_rad is None else float(self.place.yaw_rad)
        return xy, float(yaw)

    def total_mass_kg(self, with_water: bool = True) -> float:
        """Object mass plus (optionally) all the water (kg)."""
        return self.object.mass_kg + (self.water.mass_kg if with_water else 0.0)

    def min_grip_force_n(self, with_water: bool = False, n_fingers: int = 2) -> float:
        """Analytic minimum grip force per finger m·g/(n·μ) to hold the object (N)."""
        return min_grip_force_n(self.total_mass_kg(with_water), self.object.lateral_friction, n_fingers)

    def crush_metrics(self, t_s, grip_n) -> dict[str, Any]:
        """Whether a grip crushed the object: ``crushed`` (bool) and ``crush_t_s`` (s, on ``t_s``'s clock; None
        when not crushed).

        ``t_s`` (T,) tick times (s) and ``grip_n`` (T,) the true grip force per finger (N, the simulation's:
        judging, not estimating). The object is crushed at the first tick at which the force has stood above
        ``task.object.crush_force_n`` for at least ``task.object.crush_window_s``, counted from the last tick at
        or below it (from one tick before the first for a record that starts above). Never with no crush limit.
        """
        limit = self.object.crush_force_n
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        f = np.asarray(grip_n, dtype=np.float64).reshape(-1)
        if t.shape != f.shape:
            raise ValueError(f"crush_metrics: t_s and grip_n need the same length, got {t.size} and {f.size}")
        if limit is None or t.size == 0:
            return {"crushed": False, "crush_t_s": None}
        above = f > limit
        dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        # the time each tick's run above the limit started: the last tick at or below it
        below_t = np.where(above, -np.inf, t)
        since = np.maximum.accumulate(np.concatenate([[t[0] - dt], below_t]))[1:]
        hit = np.flatnonzero(above & (t - since >= self.object.crush_window_s - 1e-9))
        if hit.size == 0:
            return {"crushed": False, "crush_t_s": None}
        return {"crushed": True, "crush_t_s": float(t[hit[0]])}

    def crush_message(self, crush_t_s: float | None, peak_n: float | None = None) -> str:
        """One sentence on a crushed object, naming its crush limit and the learned minimum that holds it."""
        obj = self.object
        at = "" if crush_t_s is None else f" at t = {crush_t_s:.2f} s"
        peak = "" if peak_n is None else f" (the grip peaked at {peak_n:.2f} N)"
        return (f"the {obj.name} was crushed{at}: the grip stood above its crush limit task.object.crush_force_n = "
                f"{obj.crush_force_n:g} N per finger for longer than task.object.crush_window_s = "
                f"{obj.crush_window_s:g} s{peak}, while {self.min_grip_force_n():.2f} N per finger holds it")


def min_grip_force_n(mass_kg: float, friction: float, n_fingers: int = 2) -> float:
    """Coulomb limit: the normal force per finger that holds ``mass_kg`` with ``n_fingers`` (N)."""
    if mass_kg < 0 or friction <= 0 or n_fingers < 1:
        raise ValueError(f"min_grip_force_n: need mass_kg >= 0, friction > 0, n_fingers >= 1; "
                         f"got {mass_kg}, {friction}, {n_fingers}")
    return mass_kg * G_M_S2 / (n_fingers * friction)


def task_from_config(node) -> TaskConfig:
    """Validate the ``task`` config node into a :class:`TaskConfig`."""
    return validate(TaskConfig, node, path="task")
