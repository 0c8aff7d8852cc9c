"""``mujoco_panda``: the Franka Panda in MuJoCo, through the same robot contract as the PyBullet ``panda``.

The robot model, the table, the object and their frames are the ``panda`` backend's (:mod:`robots.franka`, the same
URDF; :mod:`robots.mujoco_scene` builds the MuJoCo scene). So is the control, from the same code
(:mod:`robots.control`):

- **Physics** at ``physics_hz`` (default 500 Hz: MuJoCo's 2 ms step, 5 per tick), run by one ``mj_step`` call per
  control tick of ``1 / arm_hz``; actuator commands and the scene's forces hold over the tick.
- **Arm** (every tick): hybrid motion/force control as in ``panda``: along force-controlled directions of the
  gripper frame the target is a reference pose that integrates ``gain · (wrench_des − wrench_measured)``
  (:func:`robots.control.admittance_step`), along the others the commanded pose
  (:func:`robots.control.hybrid_target`); damped-least-squares inverse kinematics of that target (warm-started at
  the last joint targets, a null-space pull towards the ready posture) gives the joint targets, at most
  ``max_joint_speed_rad_s`` from the last; the joints' position servos get them with their change over the tick as
  velocity feed-forward. The arm's weight is compensated on its bodies (MuJoCo's ``gravcomp``).
- **Hand** (every ``arm_hz / hand_hz`` ticks): the same 1-D grip-force loop on the mean measured fingertip normal
  force (:class:`robots.control.GripForceLoop`), the same first-order actuator lag, the same drive: both fingers
  close velocity-limited at ``closing_speed_m_s`` with at most the commanded force until both touch, then each is
  driven by the force through its contact normal (``τ = (a · n) f``); ``open_width_m`` servos the opening.
- **Grip-force limit** ``grip_force_limit_n`` per finger, clamped and reported (``force_limited``,
  ``force_limit_hits``). The URDF's 20 N effort caps are off on the finger joints (see :mod:`robots.mujoco_scene`).
- **Sensing** (every tick): per fingertip the force it applies to the object from the contact forces of the last
  physics step (``mj_contactForce``), in the sensor axes of ``panda`` (normal along the closing direction, shear x
  along the hand's x axis, shear y along its z axis towards the tip) plus Gaussian noise ``force_noise_n`` per axis;
  the slip speed of the object relative to the fingertip in the contact plane at the contact point; contact or not.
  MuJoCo's contacts are soft: a held grip reads smoothly step after step, so there is no ``tick_mean`` option.
- **Contacts**: elliptic friction cones, ``impratio`` 10 and ``noslip_iterations`` 5 by default: MuJoCo's default
  pyramidal cones let a firmly held cup creep by 1-6 mm/s, which a slip benchmark would read as slip
  (``bench/engines.py``; the README's "Robot backends").

World: the scene of the core (:class:`forcelfd.scene.Scene`) asks for a load on the object before each tick
(:meth:`apply_load`): its contents change the object's mass and inertia, its forces push on it over the tick.

Pictures (:class:`forcelfd.robot.Renderable`): MuJoCo's offscreen renderer, headless through EGL (``MUJOCO_GL``,
default ``egl``; ``osmesa`` is the software fallback); a machine with neither stops ``experiment.video`` with a
message saying so.

Install: ``pip install ".[mujoco]"`` (the ``mujoco`` wheel; the arm model is the URDF pybullet already installs).
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import os
from typing import Literal

import numpy as np

from forcelfd.errors import ConfigError, DataError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.robot import NO_LOAD, ObjectLoad, Robot, RobotCommand, RobotObservation
from forcelfd.task import TaskConfig
from forcelfd.types import ContactState
from robots import franka
from robots.control import admittance_step, hybrid_target, matrix_from_rpy, rpy_from_matrix
from robots.franka import FrankaTable, check_command, checked_seed

os.environ.setdefault("MUJOCO_GL", "egl")  # headless pictures, as robots.mujoco_scene chooses them, here too: a
# process may import MuJoCo itself before it builds this robot, and MuJoCo reads the choice once, at its import
mujoco = ms = None  # MuJoCo and robots.mujoco_scene, loaded by the first robot built (_load_mujoco)
_DIVERGED: tuple = ()


def _load_mujoco() -> None:
    """Import MuJoCo (the optional extra) and the scene module into this module's globals, once: registering the
    plugin costs no MuJoCo import (0.15 s), a process that never builds this robot none at all. A ConfigError
    naming the extra if MuJoCo is missing. MuJoCo's warnings go to the log, not to a MUJOCO_LOG.TXT in the user's
    folder."""
    global mujoco, ms, _DIVERGED
    if mujoco is not None:
        return
    try:
        from robots import mujoco_scene  # first: it chooses MuJoCo's headless GL before MuJoCo loads

        import mujoco as mj
    except ImportError as exc:
        raise ConfigError(f"robot=mujoco_panda needs MuJoCo: pip install \".[mujoco]\" ({exc})") from exc
    mj.set_mju_user_warning(lambda message: logging.getLogger("forcelfd").warning("mujoco: %s", message))
    _DIVERGED = (mj.mjtWarning.mjWARN_BADQPOS, mj.mjtWarning.mjWARN_BADQVEL, mj.mjtWarning.mjWARN_BADQACC)
    mujoco, ms = mj, mujoco_scene

__all__ = ["MujocoPandaRobot", "MujocoSnapshot"]

_MAX_LEAD_M, _MAX_LEAD_RAD = 0.005, 0.05
"""How far the force loop's reference pose may lead the arm (m, rad)."""
_WIDTH_KP, _WIDTH_KV = 2000.0, 40.0
"""Finger width servo: stiffness (N/m) and damping (N·s/m) of each finger joint."""
_CLOSE_KV = 400.0
"""Velocity-limited closing: damping (N·s/m) of the velocity servo, its force capped at the grip command."""
_REGRIP_S = 0.1
"""A force drive that has lost touch this long (s) closes velocity-limited again."""
_NULL_GAIN = 0.05
"""Inverse kinematics: the share of the way to the ready posture each iteration moves in the null space."""
_NO_SAMPLES = np.zeros((0, 2, 3))
_NO_SAMPLES.flags.writeable = False
_NO_TIMES = np.zeros(0)
_NO_TIMES.flags.writeable = False
_NO_POINTS = np.zeros((2, 3))
_NO_POINTS.flags.writeable = False
_THREE = np.arange(3)
_ZERO3 = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class MujocoSnapshot:
    """A saved state of one scene: MuJoCo's data, the object's mass and a copy of the controller's."""

    scene: object
    data: object = dataclasses.field(repr=False)
    controller: dict = dataclasses.field(repr=False)


_NOT_SNAPSHOT = frozenset({"_scene", "_task", "_renderers", "_ik_data", "_force6", "_ik", "_v6"})
"""Attributes a snapshot leaves out: the engine's handles, the task and the renderers."""


@register("robot", "mujoco_panda")
@dataclasses.dataclass
class MujocoPandaRobot(FrankaTable, Robot):
    """MuJoCo Franka Panda: the task's object on a table, hybrid motion/force control, fingertip force and slip."""

    physics_hz: float = param(500.0, ge=100.0, le=10000.0, unit="Hz", doc="physics rate (MuJoCo steps per s)")
    ik_iterations: int = param(1, ge=1, le=200, doc="damped-least-squares IK iterations per tick, warm-started at "
                               "the last targets (a target held still converges over a few ticks; 1-3 track "
                               "within 0.5 mm of each other)")
    ik_damping: float = param(0.01, gt=0.0, le=1.0, doc="damping of the damped-least-squares IK (m, rad)")
    object_xy_jitter_m: float = param(0.0, ge=0.0, le=0.05, unit="m",
                                      doc="seeded uniform jitter of the object position around task.object.xy_m")
    cone: Literal["elliptic", "pyramidal"] = param("elliptic", doc="friction cone of the contacts")
    impratio: float = param(10.0, ge=1.0, le=100.0, doc="frictional-to-normal impedance ratio (elliptic cones)")
    noslip_iterations: int = param(5, ge=0, le=100, doc="noslip solver iterations after the main solver "
                                   "(0: MuJoCo's default, a held object creeps)")

    def __post_init__(self) -> None:
        _load_mujoco()
        self.control_dt_s = 1.0 / self.arm_hz
        self._hand_every = self.hand_every_ticks()
        self._scene = None
        self._task: TaskConfig | None = None
        self._renderers: dict = {}

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Free the scene and the renderers; safe to call twice."""
        for r in self._renderers.values():
            r.close()
        self._renderers = {}
        self._scene = None

    def reset(self, task: TaskConfig, seed: int) -> RobotObservation:
        """Build the scene for ``task`` (object on the table, gripper at the start pose) and observe.

        The whole world is rebuilt, so the same ``task`` and ``seed`` give identical runs.
        """
        seed = checked_seed(task, seed)
        self.close()
        clearance = self.start_clearance_m(task)
        self.check_reach(task.object.xy_m, task.object.yaw_rad, key="task.object.xy_m")
        rng = np.random.default_rng([seed, 3])
        xy = np.asarray(task.object.xy_m, float) + rng.uniform(-1, 1, 2) * self.object_xy_jitter_m
        yaw = float(task.object.yaw_rad)
        contacts = ms.Contacts(cone=self.cone, impratio=self.impratio, noslip_iterations=self.noslip_iterations)
        spec = ms.build_model(task, object_xy_m=xy, object_yaw_rad=yaw, physics_hz=self.physics_hz,
                              table_friction=self.table_friction, contacts=contacts)
        sc = self._scene = ms.compile_scene(spec, task)
        self._task = task
        self.object_pose0 = np.array([xy[0], xy[1], sc.rest_z_m, 0.0, 0.0, yaw])
        self._ik_data = mujoco.MjData(sc.model)
        self._force6 = np.zeros(6)
        self._v6 = np.zeros((3, 6))  # 6-D velocities (rotation, translation) of the fingers and the object
        lo, hi = sc.model.jnt_range[sc.arm_joint_ids, 0].copy(), sc.model.jnt_range[sc.arm_joint_ids, 1].copy()
        jac = np.zeros((6, sc.model.nv))  # rows: translation, rotation; the arm's dofs come first
        self._ik = {"jacp": jac[:3], "jacr": jac[3:], "J": jac[:, sc.arm_dof_slice], "err": np.zeros(6),
                    "quat": np.zeros(4), "quat_des": np.zeros(4), "rot": np.zeros(3),
                    "ready": np.asarray(franka.READY_Q), "damping": self.ik_damping ** 2 * np.eye(6), "lo": lo, "hi": hi}
        self.start_noise(seed)
        if self.start == "around":
            start, width = self.grasp_pose(), 2 * (task.object.radius_m + clearance)
        else:
            start, width = self.pregrasp_pose(), 2 * franka.FINGER_MAX_M
        q = self._solve_ik(start[:3], matrix_from_rpy(start[3:]), np.array(franka.READY_Q), 200)
        m, d = sc.model, sc.data
        d.qpos[sc.arm_qpos] = q
        d.qpos[sc.finger_qpos] = width / 2
        mujoco.mj_forward(m, d)
        pos = d.site_xpos[sc.site]
        if np.linalg.norm(pos - start[:3]) > 2e-3:
            raise ConfigError(f"robot: the start pose {np.round(start[:3], 3).tolist()} m is out of the Panda's reach "
                              f"(inverse kinematics ends {np.linalg.norm(pos - start[:3]) * 1e3:.1f} mm away); move "
                              f"task.object.xy_m closer to (0.5, 0)")
        # controller state
        self._q_cmd = q.copy()
        self._q_vel = np.zeros(7)
        self._ik_key: bytes | None = None  # the pose target whose solve converged (held without solving again)
        self._hybrid_ref = None
        self._hybrid_sel = None
        self._max_step = self.max_joint_speed_rad_s * self.control_dt_s
        self._grip, self._lag = self.grip_loops(self._hand_every)
        self._finger_mode: str | None = None
        self._untouched_ticks = 0  # ticks of the force drive without both fingertips touching
        self._regrip_ticks = max(1, int(round(_REGRIP_S / self.control_dt_s)))
        self._hand_meas: list[float] = []
        self._tick = 0
        self._steps = 0
        self._force_limit_hits = 0
        self._load: ObjectLoad = NO_LOAD
        self._fill_kg = 0.0
        self._pushed = False  # an external wrench is on the object (xfrc_applied)
        self._mass_kg = task.object.mass_kg
        self._last_sense = None
        self._true = None
        self._set_arm_ctrl()
        self._drive_width(width)
        mujoco.mj_step(m, d, nstep=5)  # the object settles on the table and the servos engage before t = 0
        self._steps = 0
        self._grip_cmd = 0.0
        self._limited = False
        return self._observe()

    # ------------------------------------------------------------------ stepping
    def step(self, command: RobotCommand) -> RobotObservation:
        """Apply ``command`` for one control tick (``control_dt_s``) and observe.

        Raises
        ------
        DataError
            If ``command`` is not a RobotCommand or holds a non-finite value (nothing is sent to a joint).
        """
        sc = self._require_scene("step")
        check_command(command)
        self._arm(command)
        if self._tick % self._hand_every == 0:
            s = self._last_sense
            self.grip_loop_period(command, s is not None and s["touch"][0] and s["touch"][1])
        self._hand_drive(command)
        self._apply_object_load()
        n = int(round((self._tick + 1) * self.physics_hz / self.arm_hz)) - self._steps
        mujoco.mj_step(sc.model, sc.data, nstep=n)
        for kind in _DIVERGED:  # MuJoCo reset the state to go on: not a run
            if sc.data.warning[kind].number:
                raise DataError(f"mujoco_panda: the physics diverged at t = {self._steps / self.physics_hz:.3f} s "
                                f"(MuJoCo: {kind.name} at dof {sc.data.warning[kind].lastinfo}); a smaller step "
                                f"(robot.physics_hz) or softer contacts may help")
        self._steps += n
        self._tick += 1
        return self._observe()

    def _arm(self, cmd: RobotCommand) -> None:
        """Hybrid motion/force tick of the arm: combined pose target → IK → joint servo targets."""
        sc = self._scene
        R_des = matrix_from_rpy(cmd.pose[3:])
        p_des = cmd.pose[:3]
        if 1.0 in cmd.force_selection.tolist():
            d = sc.data
            p_ee, R_ee = d.site_xpos[sc.site].copy(), d.site_xmat[sc.site].reshape(3, 3).copy()
            sel = cmd.force_selection
            if self._hybrid_ref is None or not np.array_equal(sel, self._hybrid_sel):
                self._hybrid_ref, self._hybrid_sel = (p_ee, R_ee), sel.copy()
            w_err = cmd.wrench_n - self.gripper_wrench
            gains = np.array([self.arm_force_gain] * 3 + [self.arm_torque_gain] * 3)
            self._hybrid_ref = admittance_step(*self._hybrid_ref, p_ee, R_ee, w_err, gains, self.control_dt_s, sel,
                                               (_MAX_LEAD_M, _MAX_LEAD_RAD))
            p_des, R_des = hybrid_target(p_ee, R_ee, p_des, R_des, *self._hybrid_ref, sel)
        else:
            self._hybrid_ref = None
        key = None if self._hybrid_ref is not None else cmd.pose.tobytes()
        if key is not None and key == self._ik_key:  # the same target, already solved: the servos hold it
            q_ik = self._q_cmd
        else:
            q_ik = self._solve_ik(p_des, R_des, self._q_cmd, self.ik_iterations)
            self._ik_key = key if self._ik_converged else None
        q = np.clip(q_ik, self._q_cmd - self._max_step, self._q_cmd + self._max_step)
        q = np.clip(q, self._ik["lo"], self._ik["hi"])
        self._q_vel = (q - self._q_cmd) / self.control_dt_s
        self._set_arm_ctrl()
        self._q_cmd = q

    def _solve_ik(self, pos_m, R, q0: np.ndarray, iterations: int) -> np.ndarray:
        """Arm joint angles (7,) rad that put the grasp site at ``pos_m`` turned ``R`` (3, 3): damped least squares
        from ``q0``, with a pull towards the ready posture in the Jacobian's null space (the arm's redundancy),
        ``dq = z + Jᵀ (J Jᵀ + λ² I)⁻¹ (e − J z)``, ``z`` the pull; it stops once the error is below 1 µm and 1 µrad or a
        step moves no joint by 0.1 µrad (where the damping and the pull balance, some 10 µm off)."""
        sc, data, ik = self._scene, self._ik_data, self._ik
        m, arm, J, err, quat = sc.model, sc.arm_qpos_slice, ik["J"], ik["err"], ik["quat"]
        mujoco.mju_mat2Quat(ik["quat_des"], np.ascontiguousarray(R).reshape(9))
        q = np.array(q0, dtype=np.float64)
        for _ in range(iterations):
            data.qpos[arm] = q
            mujoco.mj_kinematics(m, data)
            mujoco.mj_comPos(m, data)
            np.subtract(pos_m, data.site_xpos[sc.site], out=err[:3])
            mujoco.mju_mat2Quat(quat, data.site_xmat[sc.site])
            mujoco.mju_subQuat(ik["rot"], ik["quat_des"], quat)  # body-frame rotation vector from the site to R
            err[3:] = data.site_xmat[sc.site].reshape(3, 3) @ ik["rot"]  # in the world frame, as the Jacobian's
            if float(np.abs(err).max()) < 1e-6:
                self._ik_converged = True
                return q
            mujoco.mj_jacSite(m, data, ik["jacp"], ik["jacr"], sc.site)
            z = _NULL_GAIN * (ik["ready"] - q)
            dq = z + J.T @ np.linalg.solve(J @ J.T + ik["damping"], err - J @ z)
            q += dq
            np.clip(q, ik["lo"], ik["hi"], out=q)
            if float(np.abs(dq).max()) < 1e-7:  # a fixed point: the damping and the posture pull balance (~10 um)
                self._ik_converged = True
                return q
        self._ik_converged = False
        return q

    def _set_arm_ctrl(self) -> None:
        """The arm servos' targets over the next tick: from the last joint targets at the joint speeds ``_q_vel``
        (rad/s), each led by the speed through the servo's damping, its velocity feed-forward
        (``kp (q* + kv/kp q̇* − q) − kv q̇ = kp (q* − q) + kv (q̇* − q̇)``)."""
        sc = self._scene
        sc.data.act[sc.arm_act_adr] = self._q_cmd + ms.ARM_KV_OVER_KP * self._q_vel
        sc.data.ctrl[sc.arm_act] = self._q_vel

    def _hand_drive(self, cmd: RobotCommand) -> None:
        """Finger actuators for this tick: the width servo, the velocity-limited closing, or the lagged force."""
        if cmd.open_width_m is not None:
            self._lag.value = 0.0
            self._drive_width(min(cmd.open_width_m, 2 * franka.FINGER_MAX_M))
            return
        if cmd.grip_force_n > self.grip_force_limit_n:  # reported even between hand-loop periods
            self._limited = True
        u = self._lag.update(self._grip_cmd)
        s = self._last_sense
        both = s is not None and s["touch"][0] and s["touch"][1]
        if both:
            self._untouched_ticks = 0
        elif self._finger_mode == "force":
            self._untouched_ticks += 1
        # the force drive once both fingertips touch, kept through a brief loss of touch (a sliding object's soft
        # contacts come and go); until then, or after a longer loss, both close velocity-limited
        if not both and (self._finger_mode != "force" or self._untouched_ticks > self._regrip_ticks):
            self._drive("velocity", -self.closing_speed_m_s, u)
            return
        cos = s["cos_normal"]
        self._drive("force", (-u * cos[0], -u * cos[1]), self.grip_force_limit_n)

    def _drive_width(self, width_m: float) -> None:
        self._drive("width", width_m / 2, self.grip_force_limit_n)

    def _drive(self, mode: str, ctrl, force_cap_n: float) -> None:
        """Both finger actuators in ``mode`` (``width``: position servo, ``velocity``: velocity servo, ``force``:
        a force per finger, N) with ``ctrl`` (m, m/s or (N, N)) and their force capped at ``force_cap_n``."""
        sc = self._scene
        m, act = sc.model, sc.finger_act
        if self._finger_mode != mode:
            gain, bias = {"width": (_WIDTH_KP, (0.0, -_WIDTH_KP, -_WIDTH_KV)),
                          "velocity": (_CLOSE_KV, (0.0, 0.0, -_CLOSE_KV)),
                          "force": (1.0, (0.0, 0.0, 0.0))}[mode]
            m.actuator_gainprm[act, 0] = gain
            m.actuator_biasprm[act, :3] = bias
            self._finger_mode = mode
        cap = max(force_cap_n, 1e-6)
        m.actuator_forcerange[act] = (-cap, cap)
        sc.data.ctrl[act] = ctrl

    def _apply_object_load(self) -> None:
        """This tick's object mass and external wrench from the scene's load (held over the tick's steps)."""
        sc, load = self._scene, self._load
        if load.fill_kg != self._fill_kg:
            self._fill_kg = load.fill_kg
            self._mass_kg = self._task.object.mass_kg + load.fill_kg
            self._set_object_mass(self._mass_kg)
        if not load.forces and not self._pushed:
            return
        self._pushed = bool(load.forces)
        wrench = np.zeros(6)
        com = sc.data.xipos[sc.object_body]
        for force, point in load.forces:
            f = np.asarray(force, dtype=np.float64)
            wrench[:3] += f
            if point is not None:
                wrench[3:] += np.cross(np.asarray(point, dtype=np.float64) - com, f)
        sc.data.xfrc_applied[sc.object_body] = wrench

    def _set_object_mass(self, mass_kg: float) -> None:
        sc = self._scene
        sc.model.body_mass[sc.object_body] = mass_kg
        sc.model.body_inertia[sc.object_body] = sc.inertia_per_kg * mass_kg

    # ------------------------------------------------------------------ sensing
    def _sense(self) -> dict:
        """One sensing pass on the last physics step: per fingertip the force it applies to the object in its
        sensor axes (N), the mean contact point in the hand's axes from the finger's origin (m), the slip speed of
        the object at that point in the contact plane (m/s), touch, and the cosine between the mean contact normal
        and the closing axis. Plain-float arithmetic on a few contacts: numpy's per-call cost would dominate."""
        sc = self._scene
        m, d = sc.model, sc.data
        width = float(d.qpos[sc.finger_qpos[0]] + d.qpos[sc.finger_qpos[1]])
        obj, of_finger = sc.object_geom, sc.geom_finger
        picked = []  # (contact, finger, sign of frameᵀf as the finger's force on the object)
        active = d.contact.efc_address.tolist()  # -1: found within the margin but out of reach (no force)
        for i, (g1, g2) in enumerate(d.contact.geom.tolist()):
            if active[i] < 0:
                continue
            if g2 == obj and of_finger[g1] >= 0:
                picked.append((i, of_finger[g1], 1.0))
            elif g1 == obj and of_finger[g2] >= 0:
                picked.append((i, of_finger[g2], -1.0))
        if not picked:
            return {"force": [[0.0] * 3, [0.0] * 3], "point": _NO_POINTS, "slip": [0.0, 0.0],
                    "cos_normal": [1.0, 1.0], "touch": [False, False], "width": width}
        con = d.contact
        idx = [i for i, _, _ in picked]
        frames, pos = con.frame[idx].tolist(), con.pos[idx].tolist()
        forces = self._contact_forces(idx, con.efc_address[idx]).tolist()
        acc = [[0.0] * 10, [0.0] * 10]  # per finger: force on the object (3), sum of points (3), of normals (3), count
        for (_, k, sign), fr, pt, (fn, f1, f2) in zip(picked, frames, pos, forces):
            a = acc[k]
            a[0] += sign * (fr[0] * fn + fr[3] * f1 + fr[6] * f2)
            a[1] += sign * (fr[1] * fn + fr[4] * f1 + fr[7] * f2)
            a[2] += sign * (fr[2] * fn + fr[5] * f1 + fr[8] * f2)
            a[3] += pt[0]
            a[4] += pt[1]
            a[5] += pt[2]
            a[6] -= sign * fr[0]  # the normal from the object towards the finger
            a[7] -= sign * fr[1]
            a[8] -= sign * fr[2]
            a[9] += 1.0
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = d.site_xmat[sc.site].tolist()  # row-major: the hand's y axis (r1, r4, r7)
        v = self._v6
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, sc.object_body, v[2], 0)
        wox, woy, woz, vox, voy, voz = v[2].tolist()
        ox, oy, oz = d.xipos[sc.object_body].tolist()
        force, points, slip, cos_n, touch = [], [_ZERO3, _ZERO3], [0.0, 0.0], [1.0, 1.0], [False, False]
        for k, a in enumerate(acc):
            sign = -1.0 if k == 0 else 1.0  # the left finger closes along -y of the hand, the right along +y
            ax, ay, az = sign * r1, sign * r4, sign * r7
            fx, fy, fz = a[0], a[1], a[2]
            force.append([fx * ax + fy * ay + fz * az, fx * r0 + fy * r3 + fz * r6, fx * r2 + fy * r5 + fz * r8])
            if a[9] == 0.0:
                continue
            touch[k] = True
            inv = 1.0 / a[9]
            cx, cy, cz = a[3] * inv, a[4] * inv, a[5] * inv
            body = sc.finger_body[k]
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, v[k], 0)
            wfx, wfy, wfz, vfx, vfy, vfz = v[k].tolist()
            fcx, fcy, fcz = d.xipos[body].tolist()
            # the object's velocity minus the finger's, at the contact point (v + ω × r for each)
            rx, ry, rz, sx, sy, sz = cx - ox, cy - oy, cz - oz, cx - fcx, cy - fcy, cz - fcz
            ux = vox + woy * rz - woz * ry - vfx - (wfy * sz - wfz * sy)
            uy = voy + woz * rx - wox * rz - vfy - (wfz * sx - wfx * sz)
            uz = voz + wox * ry - woy * rx - vfz - (wfx * sy - wfy * sx)
            along = ux * ax + uy * ay + uz * az
            slip[k] = math.sqrt((ux - along * ax) ** 2 + (uy - along * ay) ** 2 + (uz - along * az) ** 2)
            bx, by, bz = d.xpos[body].tolist()
            dx, dy, dz = cx - bx, cy - by, cz - bz  # in the hand's axes (the fingers slide on it)
            points[k] = (r0 * dx + r3 * dy + r6 * dz, r1 * dx + r4 * dy + r7 * dz, r2 * dx + r5 * dy + r8 * dz)
            norm = math.sqrt(a[6] ** 2 + a[7] ** 2 + a[8] ** 2)
            cos_n[k] = abs(a[6] * ax + a[7] * ay + a[8] * az) / max(norm, 1e-12)
        return {"force": force, "point": np.array(points), "slip": slip, "cos_normal": cos_n, "touch": touch,
                "width": width}

    def _contact_forces(self, idx: list[int], efc_address: np.ndarray) -> np.ndarray:
        """Contact-frame forces (n, 3) of the contacts ``idx``: normal, then the two frictional directions (N).
        With elliptic cones they are the solver's own (``efc_force``); pyramidal ones go through
        ``mj_contactForce``."""
        d = self._scene.data
        if self.cone == "elliptic":
            return d.efc_force[efc_address[:, None] + _THREE]
        out = np.empty((len(idx), 3))
        for row, i in enumerate(idx):
            mujoco.mj_contactForce(self._scene.model, d, i, self._force6)
            out[row] = self._force6[:3]
        return out

    def _observe(self) -> RobotObservation:
        sc = self._scene
        d = sc.data
        sense = self._last_sense = self._sense()
        t = self._steps / self.physics_hz
        measured = self._noisy(sense["force"])
        self._hand_meas.append(0.5 * (max(measured[0][0], 0.0) + max(measured[1][0], 0.0)))
        if self._limited:
            self._force_limit_hits += 1
        contacts, self._true = franka.fingertip_contacts(t, measured, sense["force"], sense["slip"], sense["touch"],
                                                         sense["point"], "mujoco_panda")
        obj = sc.object_body
        obj_pos = d.xpos[obj].tolist()
        lifted = obj_pos[2] - sc.rest_z_m > self.liftoff_height_m
        return RobotObservation.trusted(
            t_s=t, contacts=contacts,
            ee_pose=np.array([*d.site_xpos[sc.site].tolist(), *rpy_from_matrix(d.site_xmat[sc.site].reshape(3, 3))]),
            object_pose=np.array([*obj_pos, *rpy_from_matrix(d.xmat[obj].reshape(3, 3))]),
            object_velocity_m_s=d.qvel[sc.object_dof:sc.object_dof + 3].copy(), grip_force_cmd_n=self._grip_cmd,
            force_limited=self._limited, finger_width_m=sense["width"], object_mass_kg=self._mass_kg,
            object_lifted=bool(lifted), force_limit_hits=self._force_limit_hits, force_samples_t_s=_NO_TIMES,
            force_samples_n=_NO_SAMPLES)

    @property
    def true_contacts(self) -> tuple[ContactState, ...]:
        """The last tick's contact states without sensor noise (simulation ground truth)."""
        return () if self._true is None else self._true

    @property
    def gripper_wrench(self) -> np.ndarray:
        """Wrench (6,) the gripper applies to everything it touches after the last tick, in the gripper frame
        (N, N·m about the grasp point): what the hybrid force loop measures, without sensor noise."""
        sc = self._require_scene("gripper_wrench")
        m, d = sc.model, sc.data
        p_ee, R = d.site_xpos[sc.site], d.site_xmat[sc.site].reshape(3, 3)
        f_tot, t_tot = np.zeros(3), np.zeros(3)
        bodies = m.geom_bodyid[d.contact.geom[:d.ncon]]
        on_hand = np.isin(bodies, list(sc.hand_bodies))
        for i in np.flatnonzero(on_hand[:, 0] != on_hand[:, 1]).tolist():  # the hand against anything else
            mujoco.mj_contactForce(m, d, i, self._force6)
            con = d.contact[i]
            f = con.frame.reshape(3, 3).T @ self._force6[:3]  # what geom 1 applies to geom 2
            if on_hand[i, 1]:
                f = -f  # geom 2 is the hand: it applies the opposite
            f_tot += f
            t_tot += np.cross(con.pos - p_ee, f)
        return np.concatenate([R.T @ f_tot, R.T @ t_tot])

    @property
    def scene(self):
        """The compiled scene of the last reset (:class:`robots.mujoco_scene.Scene`: MuJoCo's model and data and the
        ids the backend reads); None before ``reset`` and after ``close``. Simulation ground truth, for tests,
        benchmarks and pictures: no estimator reads it."""
        return self._scene

    @property
    def water_mass_kg(self) -> float:
        """Contents (water) the scene has added to the object now (kg)."""
        return self._fill_kg

    def _require_scene(self, what: str):
        if self._scene is None:
            raise DataError(f"{what}: the robot is not reset (call reset(task, seed) first) or was closed")
        return self._scene

    # ------------------------------------------------------------------ snapshots
    def snapshot(self) -> MujocoSnapshot:
        """The simulation and the controller now, to go back to with :meth:`restore` (the ticks after it repeat
        to the bit)."""
        sc = self._require_scene("snapshot")
        settings = {f.name for f in dataclasses.fields(self)}
        controller = {k: v for k, v in vars(self).items() if k not in settings and k not in _NOT_SNAPSHOT}
        return MujocoSnapshot(sc, copy.copy(sc.data), copy.deepcopy(controller))

    def restore(self, snapshot: MujocoSnapshot) -> None:
        """Return the simulation and the controller to ``snapshot`` (see :meth:`snapshot`)."""
        sc = self._require_scene("restore")
        if not isinstance(snapshot, MujocoSnapshot) or snapshot.scene is not sc:
            raise DataError(f"restore: expected a snapshot of this robot's current scene (taken after the last "
                            f"reset), got {snapshot!r}")
        mujoco.mj_copyData(sc.data, sc.model, snapshot.data)
        vars(self).update(copy.deepcopy(snapshot.controller))
        self._set_object_mass(self._mass_kg)
        mode, self._finger_mode = self._finger_mode, None  # the actuator gains live in the model: set them again
        if mode is not None:
            ctrl = sc.data.ctrl[sc.finger_act].copy()
            cap = float(sc.model.actuator_forcerange[sc.finger_act[0], 1])
            self._drive(mode, ctrl, cap)

    # ------------------------------------------------------------------ pictures
    def render(self, width_px: int, height_px: int) -> np.ndarray:
        """RGB image (height_px, width_px, 3) uint8 of the scene now from a fixed camera, offscreen (EGL or
        OSMesa through ``MUJOCO_GL``); the simulation is not changed."""
        sc = self._require_scene("render")
        key = (int(width_px), int(height_px))
        renderer = self._renderers.get(key)
        if renderer is None:
            try:
                renderer = self._renderers[key] = mujoco.Renderer(sc.model, key[1], key[0])
            except Exception as exc:  # no GL context on this machine
                raise ConfigError(f"experiment.video: robot=mujoco_panda cannot render here ({type(exc).__name__}: "
                                  f"{exc}); MuJoCo renders headless through EGL or OSMesa (MUJOCO_GL=egl or osmesa "
                                  f"with Mesa installed), or run with experiment.video=false") from exc
        cam = mujoco.MjvCamera()
        x0, y0 = self.object_pose0[:2]
        cam.lookat[:] = (x0 - 0.05, y0 + 0.05, 0.18)
        cam.distance, cam.azimuth, cam.elevation = 1.1, -60.0, -15.0
        renderer.update_scene(sc.data, camera=cam)
        return renderer.render()

