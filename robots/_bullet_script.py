"""Scripted grasp-and-lift on any :class:`forcelfd.robot.Robot` with ``grasp_pose()``, tick by tick.

The script runs the robot through the core's engine (:class:`forcelfd.engine.Engine`), phase by phase
(approach, close, lift, hold): what it does, an experiment can do itself.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from forcelfd.engine import Engine, HoldPose, MoveTo, Percept
from forcelfd.errors import DataError
from forcelfd.robot import RobotCommand
from forcelfd.task import TaskConfig

__all__ = ["LiftLog", "run_grasp_and_lift", "PHASES"]

PHASES = ("approach", "close", "lift", "hold")


@dataclasses.dataclass(frozen=True, eq=False)
class LiftLog:
    """Per-tick record of a grasp-and-lift (all arrays of length T, one row per control tick).

    Attributes
    ----------
    t_s : time since reset (s).
    phase : index into :data:`PHASES` ("approach", "close", "lift", "hold").
    grip_force_des_n, grip_force_cmd_n : desired and commanded (after the limit) grip force per finger (N).
    normal_n, tangential_n : (T, 2) measured fingertip forces, left and right (N), noise included.
    normal_true_n : (T, 2) fingertip normal forces without sensor noise (N).
    slip_velocity_m_s : largest fingertip slip speed (m/s).
    ee_z_m, cup_z_m : gripper and cup heights (m).
    object_mass_kg : cup mass including water (kg).
    in_contact : (T, 2) bool.
    grasp_index : tick at the end of the close phase (the reference for slip).
    liftoff_t_s : lift-off time (s), None if the cup never left the table.
    """

    t_s: np.ndarray
    phase: np.ndarray
    grip_force_des_n: np.ndarray
    grip_force_cmd_n: np.ndarray
    normal_n: np.ndarray
    tangential_n: np.ndarray
    normal_true_n: np.ndarray
    slip_velocity_m_s: np.ndarray
    ee_z_m: np.ndarray
    cup_z_m: np.ndarray
    object_mass_kg: np.ndarray
    in_contact: np.ndarray
    grasp_index: int
    liftoff_t_s: float | None

    @property
    def relative_drop_mm(self) -> np.ndarray:
        """How far the cup has slid down relative to the gripper since the grasp (mm), per tick."""
        gap = self.ee_z_m - self.cup_z_m
        return (gap - gap[self.grasp_index]) * 1e3

    def _index_at(self, t_s: float) -> int:
        return int(np.searchsorted(self.t_s, t_s))

    @property
    def lifted(self) -> bool:
        """The cup ended off the table, between the fingers."""
        return bool(self.liftoff_t_s is not None and self.cup_z_m[-1] - self.cup_z_m[0] > 0.002
                    and self.in_contact[-1].all())

    @property
    def dropped(self) -> bool:
        """The cup was lifted and then lost."""
        return self.liftoff_t_s is not None and not self.lifted

    @property
    def slip_before_liftoff_mm(self) -> float:
        """Relative slide from the grasp to lift-off (mm); the whole lift's slide if it never lifted."""
        i = len(self.t_s) - 1 if self.liftoff_t_s is None else self._index_at(self.liftoff_t_s)
        return float(self.relative_drop_mm[i])

    @property
    def slip_after_liftoff_mm(self) -> float:
        """Relative slide from lift-off to the end (mm); NaN if the cup never lifted."""
        if self.liftoff_t_s is None:
            return float("nan")
        d = self.relative_drop_mm
        return float(d[-1] - d[self._index_at(self.liftoff_t_s)])

    def slip_between_mm(self, t0_s: float, t1_s: float) -> float:
        """Relative slide between two times (mm)."""
        d = self.relative_drop_mm
        return float(d[min(self._index_at(t1_s), len(d) - 1)] - d[min(self._index_at(t0_s), len(d) - 1)])


def run_grasp_and_lift(robot, task: TaskConfig, seed: int,
                       grip_force_n: float | Callable[[Percept], float], *, lift_height_m: float = 0.05,
                       lift_s: float = 1.0, settle_s: float = 0.5, hold_s: float | None = None,
                       approach_s: float = 1.0, max_close_s: float = 3.0) -> LiftLog:
    """Reset, descend to the grasp pose (if starting above), close, lift and hold the cup, through the engine
    (:class:`forcelfd.engine.Engine`: the task's water and disturbances act on the cup).

    The lift follows a minimum-jerk profile, so it starts with zero acceleration and the cup's
    weight passes from the table to the fingers gradually rather than at once.

    Parameters
    ----------
    robot : Robot with ``grasp_pose()`` and ``true_contacts``
        The backend (``panda``).
    grip_force_n : float or callable(percept) -> float
        Desired grip force per finger (N) from the close phase on: a constant, or a schedule / feedback
        law evaluated each tick on the last tick's :class:`forcelfd.engine.Percept` (what the robot's sensors
        report, e.g. ``lambda p: 1.0 + 0.5 * p.t_s``).
    lift_height_m, lift_s : float
        The lift: height (m) along a minimum-jerk profile of duration (s).
    settle_s : float
        Time both fingertips must touch the cup before the lift starts (s).
    hold_s : float, optional
        Hold at the top (s); defaults to ``task.duration_s``.
    approach_s : float
        Descent from the pre-grasp pose, fingers open (s), when the robot starts above the cup.
    max_close_s : float
        The lift starts after this long even without contact on both fingers (s).
    """
    schedule = _checked(grip_force_n if callable(grip_force_n) else (lambda _p, f=float(grip_force_n): f))
    hold_s = task.duration_s if hold_s is None else float(hold_s)
    dt = robot.control_dt_s
    engine = Engine(robot)
    tick = engine.reset(task, seed)
    grasp = robot.grasp_pose(task)
    top = grasp.copy()
    top[2] += lift_height_m
    if np.linalg.norm(tick.percept.ee_pose[:3] - grasp[:3]) > 1e-3:
        engine.run(MoveTo(grasp, approach_s, dt, width_m=tick.percept.finger_width_m, name="approach"))
    engine.run(_Close(grasp, schedule, settle_s, max_close_s, dt))
    grasp_index = len(engine.ticks) - 1
    engine.run(MoveTo(top, lift_s, dt, grip_force_n=schedule, start=grasp, name="lift"))
    engine.run(HoldPose(top, hold_s, dt, grip_force_n=schedule))
    return _lift_log(engine, grasp_index)


class _Close:
    """Close on the cup at ``grasp`` with the schedule's force until both fingertips have touched for
    ``settle_s`` (or ``max_close_s`` has passed)."""

    name = "close"

    def __init__(self, grasp: np.ndarray, schedule: Callable[[Percept], float], settle_s: float,
                 max_close_s: float, dt_s: float) -> None:
        self.grasp, self.schedule, self.settle_s, self.max_s, self.dt = grasp, schedule, settle_s, max_close_s, dt_s
        self.touching_s = self.closing_s = 0.0
        self.started = False

    def command(self, percept: Percept) -> RobotCommand | None:
        if self.started:
            self.touching_s = self.touching_s + self.dt if percept.touching else 0.0
            self.closing_s += self.dt
        if self.touching_s >= self.settle_s or self.closing_s >= self.max_s:
            return None
        self.started = True
        return RobotCommand(pose=self.grasp, grip_force_n=self.schedule(percept))


def _lift_log(engine: Engine, grasp_index: int) -> LiftLog:
    ticks = engine.ticks
    phase = {name: k for k, name in enumerate(PHASES)}
    cmd = [t.command for t in ticks]
    return LiftLog(
        t_s=np.array([t.t_s for t in ticks]),
        phase=np.array([phase[t.phase] for t in ticks], dtype=np.int64),
        grip_force_des_n=np.array([0.0 if c.open_width_m is not None else c.grip_force_n for c in cmd]),
        grip_force_cmd_n=np.array([t.obs.grip_force_cmd_n for t in ticks]),
        normal_n=np.array([[c.normal_force_n for c in t.obs.contacts] for t in ticks]),
        tangential_n=np.array([[c.tangential_force_n for c in t.obs.contacts] for t in ticks]),
        normal_true_n=np.array([[c.normal_force_n for c in t.felt] for t in ticks]),
        slip_velocity_m_s=np.array([t.obs.slip_velocity_m_s for t in ticks]),
        ee_z_m=np.array([t.obs.ee_pose[2] for t in ticks]), cup_z_m=np.array([t.obs.object_pose[2] for t in ticks]),
        object_mass_kg=np.array([t.obs.object_mass_kg for t in ticks]),
        in_contact=np.array([[c.in_contact for c in t.obs.contacts] for t in ticks], dtype=bool),
        grasp_index=grasp_index, liftoff_t_s=engine.liftoff_t_s)


def _checked(schedule: Callable[[Percept], float]) -> Callable[[Percept], float]:
    def desired(percept: Percept) -> float:
        f = float(schedule(percept))
        if not np.isfinite(f) or f < 0:
            raise DataError(f"grasp_and_lift: the grip force schedule returned {f!r}; expected a finite force >= 0 N")
        return f

    return desired
