"""``panda``: PyBullet Franka Panda with a two-finger hand, a cup on a table and water poured into it.

Control, as on the robots of Lin et al. (§III-C: hand loop at 50 Hz, arm loop at 100 Hz) and
Tada et al. (§IV: a 1-DOF gripper whose grasping force is raised while the arm lifts a cup):

- **Physics** at ``physics_hz`` (≥ 240 Hz, default 300). Tick ``k`` (``1 / arm_hz`` = 0.01 s) ends
  at physics step ``round((k + 1) · physics_hz / arm_hz)``; joint torques and external forces hold
  over the tick. With ``force_reading="last_step"`` (default) the tick is one ``stepSimulation``
  call with ``numSubSteps`` steps (no Python per step, only the last step's contacts visible); with
  ``"tick_mean"`` each step is a call of its own, so the fingertip forces of every step can be read.
  A rate that is a multiple of ``arm_hz`` (300 Hz: 3 substeps) gives ticks of equal length; at 240
  Hz they alternate between 2 and 3 substeps (8.3 and 12.5 ms), which makes a commanded trajectory
  jerk slightly (about 1.3 mm of slip at lift-off at 1.05× the slip limit, against 0.2 mm at 300
  Hz).
- **Arm** (every tick): hybrid motion/force control. The pose error is taken in the gripper frame;
  along position-controlled directions (``force_selection == 0``) the target is the commanded pose,
  along force-controlled ones a reference pose that integrates ``gain · (wrench_des − wrench_measured)``
  (admittance with integral action: exact force at rest). Inverse kinematics of that combined target
  gives the joint angles of both subspaces at once (kinematically consistent, Fisher & Mujtaba 1991,
  not the naive ``J⁻¹S`` form). The joints' position servos (PyBullet ``POSITION_CONTROL``) get the
  angles with their change over the tick as velocity feed-forward and a low position gain, so the arm
  moves smoothly within a tick; the arm's gravity torques are fed forward (``gravity_compensation``),
  which removes the servos' sag (0.6 mm without, 0.04 mm with).
- **Hand** (every ``arm_hz / hand_hz`` ticks, 50 Hz): a 1-D grip-force loop on the mean fingertip
  normal force: feedforward of the desired force plus PI on the error against a reference model of
  the loop's own lag (:class:`robots.control.GripForceLoop`), so steps do not overshoot
  (``grip_lag_compensation``: the loop also inverts the actuator lag and the force follows a
  reference model of half a loop period instead of ``actuator_lag_s`` plus half a period). Its
  output passes a first-order actuator lag (``actuator_lag_s``) and becomes each finger's joint
  effort through the Jacobian transpose ``τ = Jᵀ f = (a · n) f`` (``a`` the finger's closing axis,
  ``n`` its contact normal). Once both fingertips touch the cup both are driven by
  ``TORQUE_CONTROL`` (their default motors switched off); until then both close at
  ``closing_speed_m_s`` with at most that force (a velocity-limited drive), so the finger that
  touches first does not shove the cup across the table at the full grip force into the other (that
  impact read 3.5× the commanded force). PyBullet does not enforce the URDF mimic joint: both
  fingers are driven independently with the same force. ``RobotCommand.open_width_m`` switches the
  fingers to position control of the opening instead (``grip_force_cmd_n`` is then 0).
- **Grip-force limit** ``grip_force_limit_n`` per finger: a desired force above it, or a loop output
  that would exceed it, is clamped; ``force_limited`` reports it each tick and ``force_limit_hits``
  counts the ticks since reset.
- **Sensing** (every tick, like the Nano17 F/T sensors in the paper's fingertips): per fingertip the
  force it applies to the cup in its sensor axes (normal along the closing direction, shear x along
  the hand's x axis, shear y along the hand's z axis towards the tip) from the contact points, plus
  Gaussian noise ``force_noise_n`` per axis; the slip speed of the cup relative to the fingertip in
  the contact plane at the contact point (0 without contact); contact or not. The forces are the
  last physics step's (``last_step``; PyBullet divides that step's impulse by the whole
  ``stepSimulation`` time step, so forces are scaled by the substeps) or the mean over the tick's
  steps (``tick_mean``: a sensor whose anti-aliasing filter spans the tick). A rigid contact
  resolves in one solver step, and once in a while one step's impulse reads 10–50 % above the held
  grip: a last-step reading reports it as a whole tick above the grip-force limit (2 of 400 jobs of
  ``bench/force_limit_sweep.py``, none with ``tick_mean``, which the ``compare`` experiment uses).
  ``tick_mean`` costs about 20 % more per tick and changes the Hebbian hold of ``cup_water`` enough
  to fail 2 of 135 grid runs (``bench/cup_water_grid.py``, seeds 0-4), so it is not the default.
  With ``sensor_1khz`` the forces are also sampled every millisecond (``force_samples_n``), which
  needs ``physics_hz`` a multiple of 1000; the hand loop then averages the samples of its period.
  :attr:`PandaRobot.true_contacts` gives the same without noise (simulation ground truth).

Scene: see :mod:`robots.bullet_scene` (table top at z = 0, cup at ``task.object.xy_m`` turned by
``task.object.yaw_rad``, plus the seeded ``cup_xy_jitter_m``; gripper pointing down
with roll-pitch-yaw (π, 0, 0), fingers closing along world y). Friction: Bullet multiplies the two
bodies' lateral frictions, so the task's μ is set on the fingers and 1.0 on the cup.

Reach (:meth:`PandaRobot.check_reach`, :class:`forcelfd.robot.TableReach`): the arm grasps at the table
and carries above it within ``REACH_RADIUS_M`` = 0.35-0.75 m of its base at bearings within
``REACH_BEARING_RAD`` (45°) of +x and with the grasp turned within ``REACH_YAW_RAD`` (1 rad) about the
vertical: where its inverse kinematics reaches the grasp height and 0.2 m with every yaw in that range
(measured from 0.30 to 0.80 m; the limits leave a margin). ``reset`` checks ``task.object``.

World: the scene of the core (:class:`forcelfd.scene.Scene`: the water of ``task.water``, the disturbances of
``task.disturbances``, the lift-off clock) asks for a load on the cup before each tick (:meth:`PandaRobot.apply_load`):
its contents change the cup's mass and inertia, its forces push on the cup over the tick's physics steps. The
backend keeps no schedule of the task; ``object_lifted`` reports the cup risen ``liftoff_height_m`` above its
resting height.

Start (``reset``): with ``start="above"`` the gripper is fully open, pointing down,
``approach_height_m`` above :meth:`PandaRobot.grasp_pose`; with ``start="around"`` it is at the grasp
pose with the fingers open ``finger_clearance_m`` away from each side of the cup. Either way the cup
stands untouched at :attr:`PandaRobot.object_pose0`.

Usage::

    robot = registry.build("robot", cfg.robot)
    with robot:
        obs = robot.reset(task, seed)
        grasp = robot.grasp_pose()                     # (6,) pads around the cup, below its rim
        obs = robot.step(RobotCommand(pose=grasp, open_width_m=obs.finger_width_m))   # descend open
        obs = robot.step(RobotCommand(pose=grasp, grip_force_n=3.0))                  # squeeze
        log = robot.grasp_and_lift(task, seed, grip_force_n=3.0)   # scripted, on top of step()
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Callable
from typing import Literal

import numpy as np
import pybullet as p

from forcelfd.errors import ConfigError, DataError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.robot import NO_LOAD, ObjectLoad, Robot, RobotCommand, RobotObservation
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState
from robots import bullet_scene as bs
from robots.franka import (REACH_BEARING_RAD, REACH_RADIUS_M, REACH_YAW_RAD, FrankaTable, check_command, checked_seed,
                           fingertip_contacts)
from robots.control import admittance_step, hybrid_target
from robots._bullet_render import SceneCamera
from robots._bullet_script import LiftLog, run_grasp_and_lift
from robots.quiet import c_output_silenced

__all__ = ["PandaRobot", "PandaSnapshot", "LiftLog", "REACH_RADIUS_M", "REACH_BEARING_RAD", "REACH_YAW_RAD",
           "ik_damping_kwargs"]


_ZERO7 = (0.0,) * 7
_MAX_LEAD_M, _MAX_LEAD_RAD = 0.005, 0.05
"""How far the force loop's reference pose may lead the arm (m, rad)."""
_NO_SAMPLES = np.zeros((0, 2, 3))
_NO_SAMPLES.flags.writeable = False
_NO_TIMES = np.zeros(0)
_NO_TIMES.flags.writeable = False
_HOLD_TOL_M = 5e-5
"""Position error (m) under which an unchanged pose target needs no new IK."""
_SETTLED_M = 1e-6
"""Change of the hand's position error (m) over a tick under which an unchanged target's solves have settled."""
_ZEROS9 = (0.0,) * 9
_ONES7 = (1.0,) * 7
_ARM_LIMITS = tuple(zip(bs.ARM_LOWER.tolist(), bs.ARM_UPPER.tolist()))
"""Per arm joint (lower, upper) limit (rad), as floats for the per-tick clamp."""


@dataclasses.dataclass(frozen=True)
class PandaSnapshot:
    """A saved state of one scene: the engine's (``saveState``) and a copy of the controller's."""

    scene: bs.Scene
    state_id: int
    controller: dict = dataclasses.field(repr=False)


_NOT_SNAPSHOT = frozenset({"_client", "_scene", "_cid", "_task", "_camera", "_snapshots"})
"""Robot attributes a snapshot leaves out: the engine handles, the task and the live snapshots, which last until
the next reset."""


def ik_damping_kwargs(damping: float | None) -> dict[str, tuple[float, ...]]:
    """``calculateInverseKinematics`` keywords for ``robot.ik_damping``: one damping per movable joint (7 arm,
    2 fingers), none for PyBullet's own."""
    return {} if damping is None else {"jointDamping": (damping,) * 9}


@register("robot", "panda")
@dataclasses.dataclass
class PandaRobot(FrankaTable, Robot):
    """PyBullet Franka Panda: the task's object on a table, hybrid motion/force control, fingertip force and slip."""

    gui: bool = param(False, doc="open the PyBullet GUI instead of running headless (DIRECT)")
    gui_speed: float = param(1.0, ge=0.0, le=1000.0, doc="with gui: simulated seconds per wall second "
                             "(1 = real time, 0 = as fast as it runs); headless runs are never paced")
    physics_hz: float = param(300.0, ge=240.0, le=10000.0, unit="Hz", doc="physics rate (substeps per tick)")
    solver_iterations: int = param(10, ge=1, le=500, doc="Bullet constraint solver iterations per physics step")
    sensor_1khz: bool = param(False, doc="also sample fingertip forces at 1 kHz (needs physics_hz = k*1000)")
    force_reading: Literal["last_step", "tick_mean"] = param(
        "last_step", doc="fingertip forces each tick: the last physics step's contact (one engine call per "
        "tick) or the mean over the tick's steps (a sensor whose anti-aliasing filter spans the tick)")
    arm_position_gain: float = param(0.02, gt=0.0, le=1.0, doc="Bullet position-servo gain of the arm joints")
    ik_iterations: int = param(5, ge=1, le=200, doc="inverse-kinematics iterations per tick")
    ik_damping: float | None = param(None, gt=0.0, le=1.0, doc="per-joint damping of the damped-least-squares "
                                     "inverse kinematics; null: PyBullet's own. One iteration at 0.06 leaves the "
                                     "error of five at PyBullet's own, at 40 % of the cost (bench/sim.py)")
    ik_settle_rad: float = param(2e-5, ge=0.0, le=0.01, unit="rad", doc="an unchanged pose target is solved "
                                 "again each tick until a solve moves no arm joint target by more than this and "
                                 "brings the hand no closer (1 um); the servos then hold their targets without "
                                 "IK (0: solve every tick, as before)")
    gravity_compensation: bool = param(True, doc="feed the arm's gravity torques forward to the joints")
    cup_xy_m: list[float] | None = param(None, doc="removed: the cup's position is the task's, task.object.xy_m "
                                         "(set, it stops the run naming the new key)")
    cup_xy_jitter_m: float = param(0.0, ge=0.0, le=0.05, unit="m",
                                   doc="seeded uniform jitter of the cup position around task.object.xy_m")
    grasp_depth_m: float | None = param(None, doc="removed: where the fingers close is the task's, "
                                        "task.object.grasp_depth_m (set, it stops the run naming the new key)")
    water_splash_s: float | None = param(None, doc="removed: the pour is the scene's, task.water.splash_s (set, it "
                                         "stops the run naming the new key)")
    water_jitter: float | None = param(None, doc="removed: the pour is the scene's, task.water.jitter (set, it "
                                       "stops the run naming the new key)")

    def __post_init__(self) -> None:
        if self.sensor_1khz and abs(self.physics_hz / 1000.0 - round(self.physics_hz / 1000.0)) > 1e-9:
            raise ConfigError(f"robot.physics_hz: got {self.physics_hz:g} Hz; sensor_1khz needs a multiple of "
                              f"1000 Hz so that each millisecond ends on a physics step")
        for old, new in (("water_splash_s", "water.splash_s"), ("water_jitter", "water.jitter"),
                         ("grasp_depth_m", "object.grasp_depth_m")):
            if getattr(self, old) is not None:
                raise ConfigError(f"robot.{old}: got {getattr(self, old)!r}; it moved to the task (the world, not the "
                                  f"backend): set task.{new} instead")
        if self.cup_xy_m is not None:
            raise ConfigError(f"robot.cup_xy_m: got {self.cup_xy_m!r}; the cup's position moved to the task: set "
                              f"task.object.xy_m=[x, y] (m, the robot's table coordinates) instead")
        self.control_dt_s = 1.0 / self.arm_hz
        self._hand_every = self.hand_every_ticks()
        self._client = None
        self._scene: bs.Scene | None = None
        self._task: TaskConfig | None = None
        self._camera: SceneCamera | None = None  # render()'s camera on the current scene

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Disconnect the physics client (and the camera's); safe to call twice."""
        client, self._client, self._scene = self._client, None, None
        if self._camera is not None:
            self._camera.close()
            self._camera = None
        if client is not None and client._client >= 0:
            try:
                with c_output_silenced():  # the GUI's threads print their shutdown
                    client.disconnect()
            except p.error:  # already gone
                pass

    @property
    def connected(self) -> bool:
        """Whether this robot holds a live physics client."""
        return self._client is not None and p.getConnectionInfo(self._client._client)["isConnected"] == 1

    def reset(self, task: TaskConfig, seed: int) -> RobotObservation:
        """Build the scene for ``task`` (cup on the table, gripper at the start pose) and observe.

        The whole world is rebuilt, so the same ``task`` and ``seed`` give identical runs.
        """
        seed = checked_seed(task, seed)
        try:
            if self._client is None:
                self._client = bs.connect(self.gui)
            return self._build(task, seed)
        except BaseException:
            self.close()
            raise

    def _build(self, task: TaskConfig, seed: int) -> RobotObservation:
        r = task.object.radius_m
        clearance = self.start_clearance_m(task)
        self.check_reach(task.object.xy_m, task.object.yaw_rad, key="task.object.xy_m")
        rng_cup = np.random.default_rng([seed, 3])
        cup_xy = np.asarray(task.object.xy_m, float) + rng_cup.uniform(-1, 1, 2) * self.cup_xy_jitter_m
        cup_yaw = float(task.object.yaw_rad)
        self._task = task
        self.start_noise(seed)
        sc = self._scene = bs.build_scene(self._client, physics_hz=self.physics_hz,
                                          solver_iterations=self.solver_iterations, task=task, cup_xy_m=cup_xy,
                                          cup_yaw_rad=cup_yaw,
                                          table_friction=self.table_friction)
        self._cid = sc.cid
        self._snapshots: set[int] = set()  # the engine's saved states of this scene (snapshot(), release())
        self.object_pose0 = np.array([cup_xy[0], cup_xy[1], sc.cup_rest_z_m, 0.0, 0.0, cup_yaw])
        grasp = self.grasp_pose()
        if self.start == "around":
            start, width = grasp, 2 * (r + clearance)
        else:
            start, width = self.pregrasp_pose(), 2 * bs.FINGER_MAX_M
        q = bs.solve_ik(sc, start[:3], p.getQuaternionFromEuler(start[3:]))
        for j in bs.FINGER_JOINTS:
            sc.client.resetJointState(sc.robot, j, width / 2)
        # controller state
        self._q_cmd = q.tolist()
        self._rpy: bytes | None = None  # the orientation target (float64 bytes) self._quat was computed for
        self._quat: tuple | None = None
        self._arm_kp = (self.arm_position_gain,) * 7
        self._last_pose: bytes | None = None
        self._ik_settled = False  # the unchanged target's solves have settled (see _arm)
        self._hold_err_m = math.inf  # the hand's distance to the unchanged target at its last solve (m)
        self._hybrid_ref = None
        self._hybrid_sel = None
        self._last_clipped = False
        self._max_step = self.max_joint_speed_rad_s * self.control_dt_s
        self._grip, self._lag = self.grip_loops(self._hand_every)
        self._finger_mode: str | None = None  # "torque", "velocity" or "width": the same for both fingers
        self._hand_meas: list[float] = []
        self._tick = 0
        self._steps = 0
        self._substeps = 1
        self._force_limit_hits = 0
        self._load: ObjectLoad = NO_LOAD
        self._fill_kg = 0.0
        self._mass_kg = task.object.mass_kg
        self._set_arm_targets(self._q_cmd, None)
        self._drive_fingers_width(width)
        self._last_sense: bs.FingerSense | None = None
        self._true = None
        self._ee_pos = start[:3]
        self._torques = None
        self._forces: tuple = ()
        self._R_ee: tuple | None = None
        self._force_sum: tuple[np.ndarray, int] | None = None
        self._pace_t0 = time.perf_counter() if self.gui and self.gui_speed > 0 else None
        # let the cup settle on the table and the servos engage before t = 0
        for _ in range(5):
            self._apply_torques(None)
            self._advance(1)
        self._steps = 0
        self._tick = 0
        self._grip_cmd = 0.0
        self._limited = False
        return self._observe(samples=None)

    # ------------------------------------------------------------------ stepping
    def step(self, command: RobotCommand) -> RobotObservation:
        """Apply ``command`` for one control tick (``control_dt_s``) and observe.

        Raises
        ------
        DataError
            If ``command`` is not a RobotCommand or holds a non-finite value (nothing is sent to a joint).
        """
        self._require_scene("step")
        check_command(command)
        self._arm(command)
        if self._tick % self._hand_every == 0:
            s = self._last_sense
            self.grip_loop_period(command, s is not None and s.both_touch)
        self._apply_torques(self._hand_drive(command))
        self._apply_object_load()
        n = int(round((self._tick + 1) * self.physics_hz / self.arm_hz)) - self._steps
        samples = self._advance(n)
        self._tick += 1
        if self._pace_t0 is not None:
            self._pace()
        return self._observe(samples)

    def _pace(self) -> None:
        """With the GUI, wait until the wall clock has caught up with the simulation at ``gui_speed``."""
        ahead = self._pace_t0 + self._steps / (self.physics_hz * self.gui_speed) - time.perf_counter()
        if ahead > 0:
            time.sleep(ahead)

    def _arm(self, cmd: RobotCommand) -> None:
        """Hybrid motion/force tick of the arm: combined pose target → IK → joint position servos.

        The servos get the new joint angles and, as velocity feed-forward, the change since the last
        tick over the tick, so the arm moves smoothly within a tick instead of in 100 Hz jerks. An unchanged
        target is not solved again once the hand is within 50 um of it or the solutions have settled
        (``ik_settle_rad``): solving from the arm's state each tick then only moves the targets a few
        micro-radians along the arm's redundancy while the servos settle the same way.
        """
        hybrid = 1.0 in cmd.force_selection.tolist()
        if not hybrid:
            self._hybrid_ref = None
        key = cmd.pose.tobytes()
        same = not hybrid and not self._last_clipped and key == self._last_pose
        if same and self._ik_settled:
            self._hold()
            return
        pose = cmd.pose.tolist()
        err_m = math.inf
        if same:
            e = self._ee_pos
            err_m = math.sqrt((e[0] - pose[0]) ** 2 + (e[1] - pose[1]) ** 2 + (e[2] - pose[2]) ** 2)
            if err_m < _HOLD_TOL_M:
                self._hold()
                return
        self._last_pose = key
        quat = self._quat_of(key[24:], pose[3:])
        if hybrid:
            p_cmd, quat = self._hybrid_target(cmd, quat)
            self._last_pose = None  # the force directions change every tick
        else:
            p_cmd = pose[:3]
        q_ik = p.calculateInverseKinematics(self._scene.robot, bs.EE_LINK, p_cmd, quat,
                                            maxNumIterations=self.ik_iterations, residualThreshold=1e-10,
                                            physicsClientId=self._cid, **ik_damping_kwargs(self.ik_damping))
        q, velocity = self._joint_step(q_ik)
        # settled: this solve moved no joint target by more than ik_settle_rad and the last one brought the hand
        # no closer (within 1 um): solving again would only wander along the arm's redundancy
        moved_rad = max(abs(v) for v in velocity) * self.control_dt_s
        self._ik_settled = (same and self.ik_settle_rad > 0 and moved_rad <= self.ik_settle_rad
                            and abs(err_m - self._hold_err_m) < _SETTLED_M)
        self._hold_err_m = err_m
        self._set_arm_targets(q, velocity)

    def _hold(self) -> None:
        """The target is reached (or its solutions settled) and unchanged: the servos hold it, no feed-forward."""
        if self._q_vel is not None:  # still moving: hold the targets, no feed-forward
            self._set_arm_targets(self._q_cmd, None)

    def _quat_of(self, rpy_bytes: bytes, rpy: list[float]) -> tuple:
        """(x, y, z, w) quaternion of the roll-pitch-yaw target ``rpy`` (rad), computed again only when its
        bytes change (a pure function of them)."""
        if rpy_bytes != self._rpy:
            self._rpy, self._quat = rpy_bytes, p.getQuaternionFromEuler(rpy)
        return self._quat

    def _hybrid_target(self, cmd: RobotCommand, quat_des: tuple) -> tuple[list[float], list[float]]:
        """Position (m) and (x, y, z, w) quaternion to send to the IK this hybrid tick (see :func:`hybrid_target`)."""
        sc = self._scene
        ls = p.getLinkState(sc.robot, bs.EE_LINK, physicsClientId=self._cid)
        p_ee, R_ee = np.asarray(ls[4]), bs.quat_to_matrix(ls[5])
        sel = cmd.force_selection
        if self._hybrid_ref is None or not np.array_equal(sel, self._hybrid_sel):
            self._hybrid_ref, self._hybrid_sel = (p_ee, R_ee), sel.copy()  # start from where the arm is
        w_err = cmd.wrench_n - bs.gripper_wrench(sc, p_ee, R_ee, self._substeps)
        gains = np.array([self.arm_force_gain] * 3 + [self.arm_torque_gain] * 3)
        self._hybrid_ref = admittance_step(*self._hybrid_ref, p_ee, R_ee, w_err, gains, self.control_dt_s, sel,
                                           (_MAX_LEAD_M, _MAX_LEAD_RAD))
        p_cmd, R_cmd = hybrid_target(p_ee, R_ee, cmd.pose[:3], bs.quat_to_matrix(quat_des), *self._hybrid_ref, sel)
        return p_cmd.tolist(), bs.matrix_to_quat(R_cmd)

    def _joint_step(self, q_ik: tuple) -> tuple[list[float], list[float]]:
        """This tick's arm joint targets (rad) from the IK solution, and their change over the tick (rad/s).

        Each joint moves at most ``max_joint_speed_rad_s`` from its last target and stays within its limits:
        ``numpy.clip`` written out on floats, with its comparisons (a tie gives the bound, NaN passes), so the
        targets are the same to the bit; sets ``_last_clipped`` when the speed limit cut in (> 1e-9 rad).
        """
        step, dt = self._max_step, self.control_dt_s
        q, velocity, clipped = [], [], False
        for qi, qp, (lo, hi) in zip(q_ik, self._q_cmd, _ARM_LIMITS):
            c = qp - step if qi <= qp - step else qi
            c = qp + step if c >= qp + step else c
            clipped = clipped or abs(c - qi) > 1e-9
            c = lo if c <= lo else c
            c = hi if c >= hi else c
            q.append(c)
            velocity.append((c - qp) / dt)
        self._last_clipped = clipped
        return q, velocity

    def _apply_torques(self, fingers: tuple[float, float] | None) -> None:
        """This tick's joint torques in one call: the arm's gravity compensation and torque-driven fingers."""
        # (a finger under its position or velocity motor must not get a TORQUE_CONTROL call, even of 0 N)
        self._torques = None
        if fingers is not None:
            self._torque_joints = bs.MOVABLE_JOINTS
            self._torques = [*(self._tau_g if self.gravity_compensation else _ZERO7), *fingers]
        elif self.gravity_compensation:
            self._torque_joints, self._torques = bs.ARM_JOINTS, self._tau_g
        if self._torques is not None:
            p.setJointMotorControlArray(self._scene.robot, self._torque_joints, p.TORQUE_CONTROL,
                                        forces=self._torques, physicsClientId=self._cid)

    def _set_arm_targets(self, q: list[float], velocity: list[float] | None) -> None:
        """Arm joint position targets (rad) with velocity feed-forward (rad/s; None: hold), and their gravity torques."""
        self._q_cmd = q
        self._q_vel = velocity
        rob, cid = self._scene.robot, self._cid
        if self.gravity_compensation:
            self._tau_g = p.calculateInverseDynamics(rob, [*q, 0.0, 0.0], _ZEROS9, _ZEROS9, physicsClientId=cid)[:7]
        p.setJointMotorControlArray(rob, bs.ARM_JOINTS, p.POSITION_CONTROL, targetPositions=q,
                                    targetVelocities=_ZERO7 if velocity is None else velocity, forces=bs.ARM_EFFORT_NM,
                                    positionGains=self._arm_kp, velocityGains=_ONES7, physicsClientId=cid)

    def _hand_drive(self, cmd: RobotCommand) -> tuple[float, float] | None:
        """Finger actuators for this tick: width servo, or the lagged force as torque / velocity-limited drive.

        Returns the finger joint torques (N) to apply this tick, None while the fingers are not torque-driven.
        """
        sc, cid = self._scene, self._cid
        if cmd.open_width_m is not None:
            self._lag.value = 0.0
            self._drive_fingers_width(min(cmd.open_width_m, 2 * bs.FINGER_MAX_M))
            return None
        if cmd.grip_force_n > self.grip_force_limit_n:  # reported even between hand-loop periods
            self._limited = True
        u = self._lag.update(self._grip_cmd)
        s = self._last_sense
        touching = (False, False) if s is None else (s.n_points[0] > 0, s.n_points[1] > 0)
        # torque drive once both fingertips touch; until then both close velocity-limited, so the finger
        # that touches first does not shove the cup across the table at the full grip force
        torque = touching[0] and touching[1]
        if not torque or self._finger_mode != "torque":  # torque takes over: the joint motors off (force 0)
            p.setJointMotorControlArray(sc.robot, bs.FINGER_JOINTS, p.VELOCITY_CONTROL,
                                        targetVelocities=[-self.closing_speed_m_s] * 2,
                                        forces=[0.0, 0.0] if torque else [u, u], physicsClientId=cid)
            self._finger_mode = "torque" if torque else "velocity"
        if not torque:
            return None
        cos = s.cos_normal  # effort = Jᵀ f: the contact-normal force u through the closing axis
        return (-u * cos[0], -u * cos[1])

    def _drive_fingers_width(self, width: float) -> None:
        self._finger_mode = "width"
        p.setJointMotorControlArray(self._scene.robot, bs.FINGER_JOINTS, p.POSITION_CONTROL,
                                    targetPositions=[width / 2] * 2, forces=[self.grip_force_limit_n] * 2,
                                    positionGains=[0.05] * 2, physicsClientId=self._cid)

    def _apply_object_load(self) -> None:
        """This tick's cup mass and external forces from the scene's load (held over the tick's physics steps)."""
        load, sc, cid = self._load, self._scene, self._cid
        if load.fill_kg != self._fill_kg:
            self._fill_kg = load.fill_kg
            self._mass_kg = self._task.object.mass_kg + load.fill_kg
            self._set_cup_mass(self._mass_kg)
        forces = []
        for force, point in load.forces:
            if point is None:
                point = p.getBasePositionAndOrientation(sc.cup, physicsClientId=cid)[0]
            forces.append((list(force), list(point)))
            p.applyExternalForce(sc.cup, -1, forces[-1][0], forces[-1][1], p.WORLD_FRAME, physicsClientId=cid)
        self._forces = tuple(forces)

    def _set_cup_mass(self, mass_kg: float) -> None:
        """The cup's mass (kg) with its water, and the inertia that goes with it, in the engine."""
        sc = self._scene
        p.changeDynamics(sc.cup, -1, mass=mass_kg, localInertiaDiagonal=[mass_kg * i for i in sc.cup_inertia_per_kg],
                         physicsClientId=self._cid)

    def _advance(self, n: int) -> list[np.ndarray] | None:
        """Run ``n`` physics steps; with the 1 kHz sensor, return the force samples (2, 3) taken each ms."""
        if self.sensor_1khz:
            return self._advance_sampled(n)
        if self.force_reading == "tick_mean":
            self._advance_mean(n)
            return None
        if n != self._substeps:  # one stepSimulation call: the engine runs the n steps itself
            self._set_substeps(n)
        p.stepSimulation(physicsClientId=self._cid)
        self._steps += n
        return None

    def _set_substeps(self, n: int) -> None:
        """The engine's physics steps (each 1 / ``physics_hz``) per ``stepSimulation`` call."""
        p.setPhysicsEngineParameter(fixedTimeStep=n / self.physics_hz, numSubSteps=n, physicsClientId=self._cid)
        self._substeps = n

    def _step_once(self, k: int) -> None:
        """Physics step ``k`` of a tick stepped one call at a time (torques and forces last one call)."""
        cid = self._cid
        if self._substeps != 1:
            self._set_substeps(1)
        if k > 0:
            if self._torques is not None:
                p.setJointMotorControlArray(self._scene.robot, self._torque_joints, p.TORQUE_CONTROL,
                                            forces=self._torques, physicsClientId=cid)
            for force, point in self._forces:
                p.applyExternalForce(self._scene.cup, -1, force, point, p.WORLD_FRAME, physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)
        self._steps += 1

    def _advance_mean(self, n: int) -> None:
        """``n`` physics steps, summing the fingertip forces of all but the last (which the tick's sensing
        pass reads), so the tick reports their mean: a single step's contact impulse (a stick-slip or
        solver transient) reads as what it is, a few milliseconds of a 10 ms tick."""
        R, sc = self._R_ee, self._scene
        acc = np.zeros((2, 3))
        for k in range(n):
            self._step_once(k)
            if k < n - 1 and R is not None:
                acc += bs.finger_forces(sc, R)
        self._force_sum = (acc, n) if R is not None else None

    def _advance_sampled(self, n: int) -> list[np.ndarray]:
        """Physics one step at a time, sampling fingertip forces each ms."""
        per_ms = int(round(self.physics_hz / 1000.0))
        samples = []
        for k in range(n):
            self._step_once(k)
            if self._steps % per_ms == 0:
                samples.append(self._sense()[0].force_n)
        return samples

    # ------------------------------------------------------------------ sensing
    def _sense(self) -> tuple[bs.FingerSense, tuple, tuple, tuple]:
        sc, cid = self._scene, self._cid
        links = p.getLinkStates(sc.robot, bs.SENSED_LINKS, computeLinkVelocity=1, physicsClientId=cid)
        ls = links[2]
        cup = p.getBasePositionAndOrientation(sc.cup, physicsClientId=cid)
        cup_v, cup_w = p.getBaseVelocity(sc.cup, physicsClientId=cid)
        sense = bs.sense_fingers(sc, p.getMatrixFromQuaternion(ls[5]), cup[0], cup_v, cup_w, self._substeps, links)
        return sense, ls, cup, cup_v

    def _observe(self, samples: list[np.ndarray] | None) -> RobotObservation:
        sense, ls, (cup_pos, cup_orn), cup_v = self._sense()
        if self.force_reading == "tick_mean":  # the hand's axes for the next tick's per-step force reads
            self._R_ee = p.getMatrixFromQuaternion(ls[5])
        if self._force_sum is not None:  # the tick's mean force (tick_mean)
            acc, n = self._force_sum
            sense.force_n = ((acc + np.array(sense.force_n)) / n).tolist()
            self._force_sum = None
        self._last_sense = sense
        self._ee_pos = ls[4]
        t = self._steps / self.physics_hz
        lifted = cup_pos[2] - self._scene.cup_rest_z_m > self.liftoff_height_m
        measured = self._noisy(sense.force_n)
        if samples:
            s_meas = np.asarray(samples) + np.stack([self._force_noise.take_array() for _ in samples])
            self._hand_meas.extend(np.clip(s_meas[:, :, 0], 0, None).mean(axis=1).tolist())
            t_samples = t - (len(samples) - 1 - np.arange(len(samples))) * 1e-3
        else:
            s_meas, t_samples = _NO_SAMPLES, _NO_TIMES
            self._hand_meas.append(0.5 * (max(measured[0][0], 0.0) + max(measured[1][0], 0.0)))
        if self._limited:
            self._force_limit_hits += 1
        n = sense.n_points
        contacts, self._true = fingertip_contacts(t, measured, sense.force_n, sense.slip_m_s, (n[0] > 0, n[1] > 0),
                                                  sense.point_m, "panda")
        return RobotObservation.trusted(
            t_s=t, contacts=contacts,
            ee_pose=np.array([*ls[4], *p.getEulerFromQuaternion(ls[5])]),
            object_pose=np.array([*cup_pos, *p.getEulerFromQuaternion(cup_orn)]),
            object_velocity_m_s=np.array(cup_v), grip_force_cmd_n=self._grip_cmd, force_limited=self._limited,
            finger_width_m=sense.width_m, object_mass_kg=self._mass_kg, object_lifted=bool(lifted),
            force_limit_hits=self._force_limit_hits, force_samples_t_s=t_samples, force_samples_n=s_meas)

    @property
    def scene(self) -> bs.Scene | None:
        """The engine handles of the current scene (client id, robot, table and cup bodies); None before
        ``reset`` and after ``close``. Simulation ground truth, for tests, benchmarks and pictures: no
        estimator reads it."""
        return self._scene

    def sense(self) -> bs.FingerSense:
        """One sensing pass on the engine's state now, as each tick's observation is built from: both fingertips'
        forces (the last physics step's), contact points and slip, without sensor noise (ground truth)."""
        self._require_scene("sense")
        return self._sense()[0]

    @property
    def arm_targets_rad(self) -> tuple[float, ...]:
        """The seven arm joints' position targets (rad) the servos follow now."""
        return tuple(self._q_cmd)

    @property
    def gripper_wrench(self) -> np.ndarray:
        """Wrench (6,) the gripper applies to everything it touches after the last tick, in the gripper frame
        (N, N·m about the end-effector point): what the hybrid force loop measures, without sensor noise."""
        sc = self._require_scene("gripper_wrench")
        ls = p.getLinkState(sc.robot, bs.EE_LINK, physicsClientId=self._cid)
        return bs.gripper_wrench(sc, np.asarray(ls[4]), bs.quat_to_matrix(ls[5]), self._substeps)

    def snapshot(self) -> PandaSnapshot:
        """The simulation and the controller now, to go back to with :meth:`restore` (benchmarks, rollouts
        from one state; the robot's parameters are not part of it). The engine keeps its saved state (about
        0.25 MB) until :meth:`release`, the next ``reset`` or ``close``."""
        sc = self._require_scene("snapshot")
        settings = {f.name for f in dataclasses.fields(self)}
        controller = {k: v for k, v in vars(self).items() if k not in settings and k not in _NOT_SNAPSHOT}
        snap = PandaSnapshot(sc, p.saveState(physicsClientId=self._cid), copy.deepcopy(controller))
        self._snapshots.add(snap.state_id)
        return snap

    def release(self, snapshot: PandaSnapshot) -> None:
        """Free the engine's saved state of ``snapshot`` (it cannot be restored after); twice is fine."""
        if not isinstance(snapshot, PandaSnapshot):
            raise DataError(f"release: expected a PandaSnapshot (from snapshot()), got {snapshot!r}")
        if self._live(snapshot):
            self._snapshots.discard(snapshot.state_id)
            p.removeState(snapshot.state_id, physicsClientId=self._cid)

    def restore(self, snapshot: PandaSnapshot) -> None:
        """Return the simulation and the controller to ``snapshot`` (see :meth:`snapshot`): the ticks after it
        repeat those after the snapshot was taken, to the bit. The engine's saved state holds no motor settings,
        body masses or engine parameters, so the servo targets, the finger drive, the cup's mass and the
        substeps are sent again."""
        self._require_scene("restore")
        if not self._live(snapshot):
            raise DataError("restore: expected a snapshot of this robot's current scene (taken after the last "
                            f"reset, not released), got {snapshot!r}")
        p.restoreState(snapshot.state_id, physicsClientId=self._cid)
        vars(self).update(copy.deepcopy(snapshot.controller))
        self._set_arm_targets(self._q_cmd, self._q_vel)
        self._finger_mode = None  # the next tick sends the finger drive again
        self._set_cup_mass(self._mass_kg)
        self._set_substeps(self._substeps)
        if self._pace_t0 is not None:  # the GUI plays on at its pace from here
            self._pace_t0 = time.perf_counter() - self._steps / (self.physics_hz * self.gui_speed)

    def _live(self, snapshot) -> bool:
        """Whether ``snapshot`` is a snapshot of the current scene that is not released."""
        return (isinstance(snapshot, PandaSnapshot) and self._scene is not None and snapshot.scene is self._scene
                and snapshot.state_id in self._snapshots)

    def _require_scene(self, what: str) -> bs.Scene:
        if self._scene is None:
            raise DataError(f"{what}: the robot is not reset (call reset(task, seed) first) or was closed")
        return self._scene

    @property
    def true_contacts(self) -> tuple[ContactState, ...]:
        """The last tick's contact states without sensor noise (simulation ground truth, for tests and plots)."""
        return () if self._true is None else self._true

    @property
    def water_mass_kg(self) -> float:
        """Contents (water) the scene has added to the cup now (kg)."""
        return self._fill_kg

    def render(self, width_px: int, height_px: int) -> np.ndarray:
        """RGB image (height_px, width_px, 3) uint8 of the scene now from a fixed camera, the water poured so
        far drawn in the cup (:class:`robots._bullet_render.SceneCamera`; no display needed)."""
        self._require_scene("render")
        cam = self._camera
        if cam is None or cam.scene is not self._scene:
            if cam is not None:
                cam.close()
            obj = self._task.object
            cam = self._camera = SceneCamera(self._scene, obj.radius_m, obj.height_m)
        return cam.render(width_px, height_px, self._fill_kg)

    # ------------------------------------------------------------------ scripted primitive
    def grasp_and_lift(self, task: TaskConfig, seed: int,
                       grip_force_n: float | Callable[..., float], *, lift_height_m: float = 0.05,
                       lift_s: float = 1.0, settle_s: float = 0.5, hold_s: float | None = None,
                       approach_s: float = 1.0) -> LiftLog:
        """Reset, grasp the cup, lift it and hold it, all through :meth:`step`; see
        :func:`robots._bullet_script.run_grasp_and_lift`."""
        return run_grasp_and_lift(self, task, seed, grip_force_n, lift_height_m=lift_height_m, lift_s=lift_s,
                                  settle_s=settle_s, hold_s=hold_s, approach_s=approach_s)
