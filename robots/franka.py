"""The Franka Panda and its table, whatever engine simulates them: the geometry both backends share.

The robot model is the URDF that ``pybullet_data`` installs (``franka_panda/panda.urdf``); the ``panda`` (PyBullet)
and ``mujoco_panda`` (MuJoCo) backends load the same file, so their arms, hands and reach are the same. World
frame: the table top is the plane z = 0 and the arm's base stands on it at the origin; with roll-pitch-yaw
(π, 0, 0) the gripper points down and the fingers close along world y.

:class:`FrankaTable` gives a backend the poses of the robot contract (``grasp_pose``, ``open_width_m``) and the
reach check (:class:`forcelfd.robot.TableReach`) from that geometry.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Literal

import numpy as np

from forcelfd.errors import ConfigError, DataError
from forcelfd.noise import NoiseBlocks
from forcelfd.params import param
from forcelfd.robot import ObjectLoad, RobotCommand
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState
from robots.control import FirstOrderLag, GripForceLoop

__all__ = ["URDF_RELPATH", "urdf_dir", "urdf_text", "ARM_EFFORT_NM", "READY_Q", "FINGER_MAX_M",
           "FINGERTIP_BELOW_EE_M", "DOWN_RPY", "TABLE_HALF_M", "TABLE_CENTRE_X_M", "REACH_RADIUS_M",
           "REACH_BEARING_RAD", "REACH_YAW_RAD", "FINGER_NAMES", "FrankaTable", "checked_seed", "check_command",
           "fingertip_contacts", "object_inertia_per_kg"]

_NOISE_BLOCK = 512  # fingertip force noise samples drawn at once (FrankaTable.start_noise)

URDF_RELPATH = "franka_panda/panda.urdf"
"""The Panda's URDF inside ``pybullet_data``."""
ARM_EFFORT_NM = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
"""Joint torque limits of the arm (N·m), the URDF's efforts."""
READY_Q = (0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785)
"""A posture with the hand above the table in front of the base (rad): where inverse kinematics starts."""
FINGER_MAX_M = 0.04
"""Travel of each finger (m): the hand opens to 0.08 m."""
FINGERTIP_BELOW_EE_M = 0.0075
"""The fingertips reach this far past the end-effector point (m)."""
DOWN_RPY = (math.pi, 0.0, 0.0)
"""Roll-pitch-yaw (rad) of the gripper pointing down, the fingers closing along world y."""
TABLE_HALF_M = (0.6, 0.6, 0.02)
"""Half extents of the table (m); its top is z = 0."""
TABLE_CENTRE_X_M = 0.4
"""x of the table's centre (m)."""
FINGER_NAMES = ("left", "right")
REACH_RADIUS_M = (0.35, 0.75)
"""Distance (m) of a grasp or place from the arm's base, on the table, that the arm reaches (min, max)."""
REACH_BEARING_RAD = math.radians(45.0)
"""Largest bearing (rad) of a grasp or place from the base's +x axis."""
REACH_YAW_RAD = 1.0
"""Largest turn (rad) of the grasp about the vertical (the wrist's range with the hand pointing down)."""


def urdf_dir() -> str:
    """The folder of the Panda URDF and its meshes, as ``pybullet_data`` installs it."""
    import pybullet_data

    return os.path.join(pybullet_data.getDataPath(), os.path.dirname(URDF_RELPATH))


def urdf_text() -> str:
    """The Panda URDF's text."""
    with open(os.path.join(urdf_dir(), os.path.basename(URDF_RELPATH)), encoding="utf-8") as f:
        return f.read()


def object_inertia_per_kg(obj) -> tuple[float, float, float]:
    """Principal moments of inertia per kg (m²) of ``task.object``: a solid cylinder of its radius and height, or
    with ``shape = box`` a box of ``depth_m`` x ``2 radius_m`` x ``height_m``."""
    r, h = obj.radius_m, obj.height_m
    if obj.shape == "box":
        d, w = obj.box_depth_m, 2 * r
        return ((w * w + h * h) / 12.0, (d * d + h * h) / 12.0, (d * d + w * w) / 12.0)
    ixx = (3 * r * r + h * h) / 12.0
    return (ixx, ixx, r * r / 2.0)


def checked_seed(task: TaskConfig, seed) -> int:
    """``seed`` as an int, after checking the arguments of a backend's ``reset(task, seed)``."""
    if not isinstance(task, TaskConfig):
        raise DataError(f"reset: expected a forcelfd.task.TaskConfig, got {type(task).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise DataError(f"reset: expected an int seed, got {seed!r}")
    return int(seed)


def fingertip_contacts(t_s: float, measured, true, slip_m_s, touch, points_m, backend: str
                       ) -> tuple[tuple[ContactState, ...], tuple[ContactState, ...]]:
    """Both fingertips' contact states at ``t_s`` (s) as their sensors measure them and as they are: ``measured`` and
    ``true`` the forces (2 x [normal, shear x, shear y], N, with noise and without), ``slip_m_s`` (2,), ``touch`` (2,)
    bools, ``points_m`` (2, 3) array (the contact points in the fingertip frames, m). Checked finite here (the measured
    forces are the true ones plus finite noise), so built unchecked; a non-finite reading fails naming ``backend``."""
    (l0, l1, l2), (r0, r1, r2) = measured
    if not math.isfinite(l0 + l1 + l2 + r0 + r1 + r2 + slip_m_s[0] + slip_m_s[1] + sum(points_m.ravel().tolist())):
        raise DataError(f"{backend}: the simulation produced non-finite fingertip readings (force {measured}, slip "
                        f"{slip_m_s}); the physics diverged")
    trusted, (left, right) = ContactState.trusted, FINGER_NAMES
    (t0, t1, t2), (u0, u1, u2) = true
    s_left, s_right = slip_m_s
    on_left, on_right = touch
    p_left, p_right = points_m[0], points_m[1]
    # written out (four contact states a tick): generators over the fingertips cost more than the states themselves
    return ((trusted(t_s, max(l0, 0.0), math.hypot(l1, l2), s_left, on_left, left, p_left),
             trusted(t_s, max(r0, 0.0), math.hypot(r1, r2), s_right, on_right, right, p_right)),
            (trusted(t_s, max(t0, 0.0), math.hypot(t1, t2), s_left, on_left, left, p_left),
             trusted(t_s, max(u0, 0.0), math.hypot(u1, u2), s_right, on_right, right, p_right)))


def check_command(command: RobotCommand) -> None:
    """Refuse what ``step`` must not send to a joint: not a RobotCommand, or one holding a non-finite value (a frozen
    dataclass can still hold an array changed after validation; one sum: any NaN or inf makes it non-finite)."""
    if not isinstance(command, RobotCommand):
        raise DataError(f"step: expected a forcelfd.robot.RobotCommand, got {type(command).__name__}")
    total = (sum(command.pose.tolist()) + sum(command.wrench_n.tolist()) + sum(command.force_selection.tolist())
             + command.grip_force_n + (0.0 if command.open_width_m is None else command.open_width_m))
    if not math.isfinite(total):
        raise DataError(f"step: non-finite command rejected: pose={command.pose.tolist()}, "
                        f"grip_force_n={command.grip_force_n}, open_width_m={command.open_width_m}, "
                        f"wrench_n={command.wrench_n.tolist()}")


@dataclasses.dataclass
class FrankaTable:
    """The settings both Panda backends share (the arm and hand rates, the grip loop, the reset pose, the table),
    and the poses, reach, grip loops and object load they build from them. A backend sets ``_task`` (the last
    reset's TaskConfig) and ``object_pose0`` (where its object stands, (6,)) and calls :meth:`start_noise` at each
    reset, and applies ``_load`` each tick."""

    arm_hz: float = param(100.0, ge=10.0, le=1000.0, unit="Hz", doc="arm control rate = one step() call")
    hand_hz: float = param(50.0, gt=0.0, le=1000.0, unit="Hz", doc="grip force loop rate; arm_hz/hand_hz integer")
    grip_force_limit_n: float = param(20.0, gt=0.0, le=100.0, unit="N",
                                      doc="grip force limit per finger (the URDF's effort is 20 N)")
    actuator_lag_s: float = param(0.025, ge=0.0, le=0.5, unit="s", doc="finger actuator time constant")
    force_noise_n: float = param(0.1, ge=0.0, le=5.0, unit="N", doc="fingertip force noise, std per axis")
    force_kp: float = param(0.1, ge=0.0, le=5.0, doc="grip loop proportional gain (N/N)")
    force_ki: float = param(2.0, ge=0.0, le=200.0, unit="1/s", doc="grip loop integral gain (N/(N*s))")
    grip_lag_compensation: bool = param(False, doc="the grip loop inverts the actuator lag: the force follows "
                                        "a command with half a loop period's lag instead of actuator_lag_s more")
    closing_speed_m_s: float = param(0.05, gt=0.0, le=0.2, unit="m/s", doc="finger speed in free space")
    finger_clearance_m: float = param(0.008, gt=0.0, le=0.03, unit="m",
                                      doc="gap fingertip-object per side at the 'around' start")
    max_joint_speed_rad_s: float = param(2.0, gt=0.0, le=2.6, unit="rad/s", doc="arm joint speed limit")
    arm_force_gain: float = param(1e-3, ge=0.0, le=0.05, unit="m/(N*s)",
                                  doc="admittance along force-controlled translations")
    arm_torque_gain: float = param(1e-2, ge=0.0, le=0.5, unit="rad/(N*m*s)",
                                   doc="admittance along force-controlled rotations")
    table_friction: float = param(0.5, gt=0.0, le=2.0, doc="object-table Coulomb coefficient")
    approach_height_m: float = param(0.10, ge=0.0, le=0.4, unit="m", doc="pre-grasp height above the grasp")
    start: Literal["above", "around"] = param("above", doc="reset pose: above the object or fingers around it")
    liftoff_height_m: float = param(0.002, gt=0.0, le=0.05, unit="m", doc="rise that marks the object lifted "
                                    "(RobotObservation.object_lifted)")

    def hand_every_ticks(self) -> int:
        """Arm ticks per grip-loop period; a ConfigError naming ``robot.hand_hz`` unless it is a whole number."""
        ratio = self.arm_hz / self.hand_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(f"robot.hand_hz: got {self.hand_hz:g} Hz; arm_hz / hand_hz must be a whole number "
                              f">= 1 (arm_hz = {self.arm_hz:g} Hz)")
        return int(round(ratio))

    def grip_loops(self, hand_every: int) -> tuple[GripForceLoop, FirstOrderLag]:
        """A reset's grip-force loop (run every ``hand_every`` ticks) and finger actuator lag (every tick). With
        ``grip_lag_compensation`` the loop inverts the actuator lag and its reference model is its own half period;
        without, the model is the actuator lag plus that."""
        dt = 1.0 / self.arm_hz
        hand_dt = hand_every * dt
        comp = self.actuator_lag_s if self.grip_lag_compensation else 0.0  # compensated: the loop's own delay
        loop = GripForceLoop(self.grip_force_limit_n, self.force_kp, self.force_ki, hand_dt,
                             model_tau_s=self.actuator_lag_s - comp + hand_dt / 2, actuator_tau_s=comp)
        return loop, FirstOrderLag(self.actuator_lag_s, dt)

    def start_noise(self, seed: int) -> None:
        """A reset's fingertip force noise stream (seeded by ``seed``; N, both fingertips' three axes a sample), drawn
        in blocks of ``_NOISE_BLOCK`` samples."""
        self._force_noise = NoiseBlocks(np.random.default_rng([seed, 1]), (2, 3), self.force_noise_n, _NOISE_BLOCK)

    def _noisy(self, force_n) -> list[list[float]]:
        """``force_n`` (2 × 3, N) plus the next sample's sensor noise, as lists: the same sums as numpy's."""
        nl0, nl1, nl2, nr0, nr1, nr2 = self._force_noise.take()
        (l0, l1, l2), (r0, r1, r2) = force_n
        return [[l0 + nl0, l1 + nl1, l2 + nl2], [r0 + nr0, r1 + nr1, r2 + nr2]]

    def grip_loop_period(self, cmd: RobotCommand, both_touch: bool) -> None:
        """One period of the grip-force loop (:meth:`grip_loops`'s ``_grip``): the desired force against the mean of
        the measured normal forces since the last period (``_hand_meas``, N) → ``_grip_cmd`` (N) and ``_limited``;
        a width command resets it. ``both_touch``: both fingertips touch the object (the integral runs only then)."""
        if cmd.open_width_m is not None:
            self._grip.reset()
            self._grip_cmd, self._limited = 0.0, False
            return
        meas = sum(self._hand_meas) / len(self._hand_meas) if self._hand_meas else 0.0
        self._hand_meas = []
        self._grip_cmd = self._grip.update(cmd.grip_force_n, meas, both_touch)
        self._limited = self._grip.limited

    def grasp_pose(self, task: TaskConfig | None = None) -> np.ndarray:
        """Gripper pose (6,) that puts the fingertip pads around the object, ``task.object.grasp_depth_m`` below
        its top.

        Without ``task``, for the object of the last reset (its actual, possibly jittered, position);
        with ``task``, for that task's object at its nominal ``task.object.xy_m``. The orientation is the nominal
        one (pointing down, fingers along world y) whatever the object's yaw: a trajectory turns it.
        """
        if task is None:
            if self._task is None:
                raise DataError("grasp_pose: call reset(task, seed) first or pass the task")
            task, xy = self._task, self.object_pose0[:2]
        else:
            xy = np.asarray(task.object.xy_m, float)
        z = max(task.object.height_m - task.object.grasp_depth_m, FINGERTIP_BELOW_EE_M + 0.004)
        return np.array([xy[0], xy[1], z, *DOWN_RPY])

    def pregrasp_pose(self, task: TaskConfig | None = None) -> np.ndarray:
        """The grasp pose raised by ``approach_height_m`` (6,): where ``start="above"`` resets to."""
        pose = self.grasp_pose(task)
        pose[2] += self.approach_height_m
        return pose

    def open_width_m(self, task: TaskConfig | None = None) -> float:
        """Finger opening (m) that clears the object by ``finger_clearance_m`` per side (or the hand's maximum)."""
        task = task or self._task
        if task is None:
            raise DataError("open_width_m: call reset(task, seed) first or pass the task")
        return min(2 * (task.object.radius_m + self.finger_clearance_m), 2 * FINGER_MAX_M)

    def start_clearance_m(self, task: TaskConfig) -> float:
        """The gap per side (m) between the open fingertips and ``task``'s object at the ``around`` start; a
        ConfigError naming ``task.object.radius_m`` for an object too wide for the hand."""
        r = task.object.radius_m
        clearance = min(self.finger_clearance_m, FINGER_MAX_M - r)
        if clearance < 0.002:
            raise ConfigError(f"task.object.radius_m: got {r:g} m; the Panda hand opens to "
                              f"{2 * FINGER_MAX_M:g} m, so the object's half grip width (a cylinder's radius, "
                              f"a box's half-width) must be at most {FINGER_MAX_M - 0.002:g} m to pass between "
                              f"the fingers")
        return clearance

    def apply_load(self, load: ObjectLoad) -> None:
        """The scene's load on the object for the next ticks (:meth:`forcelfd.robot.Robot.apply_load`): its contents
        (kg) change the object's mass and inertia, its forces (N) push at their points (the centre without one); the
        backend applies ``_load`` each tick."""
        if not isinstance(load, ObjectLoad):
            raise DataError(f"apply_load: expected a forcelfd.scene.ObjectLoad, got {type(load).__name__}")
        self._load = load

    def check_reach(self, xy_m, yaw_rad: float = 0.0, *, key: str, yaw_key: str | None = None) -> None:
        """None if the arm grasps (or sets down) an object at ``xy_m`` [x, y] m turned ``yaw_rad`` and carries it
        above there (:class:`forcelfd.robot.TableReach`); else a ConfigError naming ``key`` (the position's config
        path; ``yaw_key``, default ``key`` with ``xy_m`` -> ``yaw_rad``, the yaw's), the value and the region."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1)
        lo, hi = REACH_RADIUS_M
        region = (f"the Panda grasps and carries within {lo:g}-{hi:g} m of its base (the origin) at bearings "
                  f"within +-{math.degrees(REACH_BEARING_RAD):.0f} deg of +x, e.g. [0.5, 0.0]")
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise ConfigError(f"{key}: got {list(np.atleast_1d(xy_m))!r}, expected [x, y] in m; {region}")
        r, bearing = float(np.hypot(*xy)), float(math.atan2(xy[1], xy[0]))
        if not (lo <= r <= hi and abs(bearing) <= REACH_BEARING_RAD):
            raise ConfigError(f"{key}: got [{xy[0]:g}, {xy[1]:g}] m ({r:.3f} m from the base, bearing "
                              f"{math.degrees(bearing):.0f} deg), out of the robot's reach: {region}")
        if not (math.isfinite(yaw_rad) and abs(yaw_rad) <= REACH_YAW_RAD):
            name = yaw_key or key.replace("xy_m", "yaw_rad")
            raise ConfigError(f"{name}: got {yaw_rad:g} rad, out of the robot's reach: the Panda's wrist turns the "
                              f"grasp within [-{REACH_YAW_RAD:g}, {REACH_YAW_RAD:g}] rad about the vertical")
