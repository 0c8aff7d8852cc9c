"""PyBullet scene of the ``panda`` backend: Franka Panda + hand, a table and the object (a cup); sensing.

Frames and numbers (world frame, metres):

- The table top is the plane z = 0; the Panda's base stands on it at the origin.
- The object ("the cup" below, whatever ``task.object`` is) stands on the table at ``cup_xy`` turned
  ``cup_yaw_rad`` about the vertical (its centre at z = height/2): a solid cylinder of ``radius_m``, or with
  ``task.object.shape = box`` a box of ``depth_m`` x ``2 radius_m`` x ``height_m`` along its x, y, z axes, whose
  two faces normal to its y axis the fingers close on (at yaw 0 the fingers close along world y).
- The end effector is the Panda's ``panda_grasptarget`` link (between the fingertip pads). With
  roll-pitch-yaw (π, 0, 0) the gripper points down and the fingers close along world y.

Friction: Bullet combines two bodies' lateral frictions by **multiplying** them. The task's
finger-cup coefficient μ is therefore set on the finger links and 1.0 on the cup, so the finger-cup
contact has exactly μ; the table's coefficient is then also the cup-table coefficient.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import pybullet as p
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from robots.quiet import c_output_silenced

from forcelfd.errors import ConfigError
from robots.franka import (ARM_EFFORT_NM, DOWN_RPY, FINGER_MAX_M, FINGER_NAMES, FINGERTIP_BELOW_EE_M,  # noqa: F401
                           READY_Q, TABLE_CENTRE_X_M, TABLE_HALF_M, URDF_RELPATH, object_inertia_per_kg)

ARM_JOINTS = (0, 1, 2, 3, 4, 5, 6)
FINGER_JOINTS = (9, 10)
MOVABLE_JOINTS = (*ARM_JOINTS, *FINGER_JOINTS)
"""Every joint that moves: the arm's seven, then both fingers."""
HAND_LINKS = (8, 9, 10, 11)
EE_LINK = 11
SENSED_LINKS = (9, 10, 11)
"""Links whose states one sensing pass reads: both fingers, then the end effector."""
ARM_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
ARM_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


@dataclasses.dataclass
class Scene:
    """Handles of one built scene."""

    client: BulletClient
    cid: int
    robot: int
    table: int
    cup: int
    cup_rest_z_m: float
    cup_inertia_per_kg: tuple[float, float, float]


def connect(gui: bool) -> BulletClient:
    """A new physics client of its own (never the global default connection)."""
    with c_output_silenced():  # the C library prints argv on connect
        return BulletClient(connection_mode=p.GUI if gui else p.DIRECT)


def build_scene(client: BulletClient, *, physics_hz: float, solver_iterations: int, task,
                cup_xy_m: np.ndarray, table_friction: float, cup_yaw_rad: float = 0.0) -> Scene:
    """Reset ``client``'s world and build table, robot and cup for ``task`` (a TaskConfig)."""
    cid = client._client
    client.resetSimulation()
    client.setAdditionalSearchPath(pybullet_data.getDataPath())
    client.setPhysicsEngineParameter(fixedTimeStep=1.0 / physics_hz, numSubSteps=1,
                                     numSolverIterations=solver_iterations, deterministicOverlappingPairs=1)
    client.setGravity(0.0, 0.0, -9.81)
    if client.getConnectionInfo()["connectionMethod"] == p.GUI:
        client.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)
        client.resetDebugVisualizerCamera(0.8, 50, -30, [float(cup_xy_m[0]), float(cup_xy_m[1]), 0.05])

    half = list(TABLE_HALF_M)
    table = client.createMultiBody(
        0, client.createCollisionShape(p.GEOM_BOX, halfExtents=half),
        client.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.55, 0.4, 0.3, 1]),
        basePosition=[TABLE_CENTRE_X_M, 0.0, -half[2]])
    client.changeDynamics(table, -1, lateralFriction=table_friction)

    # the meshes are for eyes: only a GUI loads them (pictures come from robots._bullet_render's mirror)
    looks = 0 if client.getConnectionInfo()["connectionMethod"] == p.GUI else p.URDF_IGNORE_VISUAL_SHAPES
    robot = client.loadURDF(URDF_RELPATH, [0, 0, 0], useFixedBase=True,
                            flags=p.URDF_USE_INERTIA_FROM_FILE | looks)
    mu = task.object.lateral_friction
    for j in FINGER_JOINTS:
        client.changeDynamics(robot, j, lateralFriction=mu)
        # the URDF's default joint motors would fight the torque-controlled fingers
        client.setJointMotorControl2(robot, j, p.VELOCITY_CONTROL, force=0.0)

    obj = task.object
    r, h = obj.radius_m, obj.height_m
    if obj.shape == "box":  # gripped on the two faces normal to its y axis, 2 r apart
        d = obj.box_depth_m
        box_half = [d / 2, r, h / 2]
        collision = client.createCollisionShape(p.GEOM_BOX, halfExtents=box_half)
        visual = client.createVisualShape(p.GEOM_BOX, halfExtents=box_half, rgbaColor=[0.85, 0.65, 0.3, 1])
    else:
        collision = client.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=h)
        visual = client.createVisualShape(p.GEOM_CYLINDER, radius=r, length=h, rgbaColor=[0.2, 0.5, 0.9, 1])
    cup = client.createMultiBody(
        obj.mass_kg, collision, visual,
        basePosition=[float(cup_xy_m[0]), float(cup_xy_m[1]), h / 2],
        baseOrientation=p.getQuaternionFromEuler([0.0, 0.0, float(cup_yaw_rad)]))
    client.changeDynamics(cup, -1, lateralFriction=1.0, spinningFriction=0.0, rollingFriction=0.0,
                          restitution=0.0)
    return Scene(client, cid, robot, table, cup, h / 2, object_inertia_per_kg(obj))


def solve_ik(scene: Scene, pos: np.ndarray, quat, iterations: int = 200) -> np.ndarray:
    """Joint angles (7,) placing the end effector at ``pos``/``quat``, set on the robot (rad)."""
    c, rob = scene.client, scene.robot
    for j, v in zip(ARM_JOINTS, READY_Q):
        c.resetJointState(rob, j, v)
    q = np.array(READY_Q)
    for _ in range(4):  # IK starts from the current state: re-seed until it settles
        q = np.array(c.calculateInverseKinematics(rob, EE_LINK, list(pos), list(quat), maxNumIterations=iterations,
                                                  residualThreshold=1e-7)[:7])
        for j, v in zip(ARM_JOINTS, q):
            c.resetJointState(rob, j, float(v))
    got = np.array(c.getLinkState(rob, EE_LINK, computeForwardKinematics=1)[4])
    if np.linalg.norm(got - pos) > 2e-3 or np.any(q < ARM_LOWER - 1e-3) or np.any(q > ARM_UPPER + 1e-3):
        raise ConfigError(f"robot: the pose {np.round(pos, 3).tolist()} m is out of the Panda's reach "
                          f"(inverse kinematics ends {np.linalg.norm(got - pos) * 1e3:.1f} mm away or past a "
                          f"joint limit); move task.object.xy_m (or task.place.xy_m) closer to (0.5, 0)")
    return q


def quat_to_matrix(quat) -> np.ndarray:
    """Rotation matrix (3, 3) of an (x, y, z, w) quaternion."""
    return np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)


def matrix_to_quat(R: np.ndarray) -> list[float]:
    """(x, y, z, w) quaternion of a rotation matrix."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-12))
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    return q


@dataclasses.dataclass
class FingerSense:
    """Ground truth of one sensing pass, both fingertips (index 0 = left, 1 = right).

    Attributes
    ----------
    force_n : two sequences of 3 floats (left, right)
        Force each fingertip applies to the cup in its sensor axes (N): normal (along the
        finger's closing direction), shear x (hand x axis), shear y (hand z axis, towards the tip).
        Plain floats, not an array: the per-tick path adds the sensor noise to them without numpy.
    n_points : tuple of int, length 2
        Contact points with the cup.
    point_m : ndarray, shape (2, 3)
        Mean contact point in each fingertip's link frame (m); zeros without contact.
    slip_m_s : tuple of float, length 2
        Speed of the cup relative to each fingertip in the contact plane at the contact point (m/s);
        zero without contact.
    width_m : float
        Finger opening (m).
    cos_normal : tuple of float, length 2
        Cosine between each finger's closing axis and its mean contact normal (1 without contact).
    """

    force_n: Sequence[Sequence[float]]
    n_points: tuple[int, int]
    point_m: np.ndarray
    slip_m_s: tuple[float, float]
    width_m: float
    cos_normal: tuple[float, float]

    @property
    def both_touch(self) -> bool:
        return self.n_points[0] > 0 and self.n_points[1] > 0


_NO_POINT = (0.0, 0.0, 0.0)


def sense_fingers(scene: Scene, R_ee: tuple, cup_pos, cup_vel, cup_omega, substeps: int, links=None) -> FingerSense:
    """Fingertip forces, contact points and slip from the contact points of the last physics step.

    ``R_ee`` is the end effector's rotation matrix as PyBullet's row-major 9-tuple. PyBullet
    reports a contact force as the last substep's impulse divided by the whole ``stepSimulation``
    time step, so forces are scaled back by ``substeps``. ``links``: the fingers' link states with
    velocities (``getLinkStates(..., SENSED_LINKS, computeLinkVelocity=1)``), read here if not given.
    The fingers slide on prismatic joints of the hand, so their link frames turn with it: contact
    points are expressed in them with ``R_ee``. Plain-float arithmetic written out: this runs every
    control tick on a few 3-vectors, where numpy's per-call overhead would dominate.
    """
    if links is None:
        links = p.getLinkStates(scene.robot, FINGER_JOINTS, computeLinkVelocity=1, physicsClientId=scene.cid)
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = R_ee  # the hand's y axis (r1, r4, r7): the fingers close along it
    vcx, vcy, vcz = cup_vel
    wx, wy, wz = cup_omega
    acc = _contact_sums(scene)
    force, points, slip, cos_normal = [], [], [], []
    for i, a in enumerate(acc):
        sign = -1.0 if i == 0 else 1.0  # left finger closes along -y of the hand, right along +y
        force.append(_in_sensor_axes(a, i, R_ee, substeps))
        if a[9] == 0.0:
            points.append(_NO_POINT)
            slip.append(0.0)
            cos_normal.append(1.0)
            continue
        ax, ay, az = sign * r1, sign * r4, sign * r7
        inv = 1.0 / a[9]
        cx, cy, cz = a[3] * inv, a[4] * inv, a[5] * inv
        link = links[i]
        com, origin, v_f, (ux, uy, uz) = link[0], link[4], link[6], link[7]
        # velocity of the cup minus that of the fingertip, at the contact point
        rx, ry, rz = cx - cup_pos[0], cy - cup_pos[1], cz - cup_pos[2]
        sx, sy, sz = cx - com[0], cy - com[1], cz - com[2]
        vx = vcx + wy * rz - wz * ry - v_f[0] - (uy * sz - uz * sy)
        vy = vcy + wz * rx - wx * rz - v_f[1] - (uz * sx - ux * sz)
        vz = vcz + wx * ry - wy * rx - v_f[2] - (ux * sy - uy * sx)
        along = vx * ax + vy * ay + vz * az
        slip.append(math.sqrt((vx - along * ax) ** 2 + (vy - along * ay) ** 2 + (vz - along * az) ** 2))
        dx, dy, dz = cx - origin[0], cy - origin[1], cz - origin[2]  # the fingers slide on the hand: its axes
        points.append((r0 * dx + r3 * dy + r6 * dz, r1 * dx + r4 * dy + r7 * dz, r2 * dx + r5 * dy + r8 * dz))
        norm = math.sqrt(a[6] ** 2 + a[7] ** 2 + a[8] ** 2)
        cos_normal.append(abs(a[6] * ax + a[7] * ay + a[8] * az) / max(norm, 1e-12))
    o0, o1 = links[0][4], links[1][4]
    width = abs((o0[0] - o1[0]) * r1 + (o0[1] - o1[1]) * r4 + (o0[2] - o1[2]) * r7)
    return FingerSense((force[0], force[1]), (int(acc[0][9]), int(acc[1][9])), np.array(points), (slip[0], slip[1]),
                       width, (cos_normal[0], cos_normal[1]))


def finger_forces(scene: Scene, R_ee: tuple) -> np.ndarray:
    """Force (2, 3) each fingertip applies to the cup in its sensor axes after one physics step (N):
    the force part of :func:`sense_fingers`, for reading every step of a tick."""
    acc = _contact_sums(scene)
    return np.array([_in_sensor_axes(acc[0], 0, R_ee, 1), _in_sensor_axes(acc[1], 1, R_ee, 1)])


def _contact_sums(scene: Scene) -> list[list[float]]:
    """Per fingertip, over its contact points with the cup: the force on the cup (3), the sum of the
    contact points (3) and of the normals (3), and the point count."""
    acc = [[0.0] * 10, [0.0] * 10]
    first = FINGER_JOINTS[0]
    for cp in p.getContactPoints(scene.robot, scene.cup, physicsClientId=scene.cid):
        i = cp[3] - first
        if i != 0 and i != 1:
            continue  # the palm or another link
        a = acc[i]
        nb, n, f1, d1, f2, d2, pa = cp[7], cp[9], cp[10], cp[11], cp[12], cp[13], cp[5]
        # the fingertip (body A) gets n·nb + friction; the cup the opposite
        a[0] -= n * nb[0] + f1 * d1[0] + f2 * d2[0]
        a[1] -= n * nb[1] + f1 * d1[1] + f2 * d2[1]
        a[2] -= n * nb[2] + f1 * d1[2] + f2 * d2[2]
        a[3] += pa[0]
        a[4] += pa[1]
        a[5] += pa[2]
        a[6] += nb[0]
        a[7] += nb[1]
        a[8] += nb[2]
        a[9] += 1.0
    return acc


def _in_sensor_axes(sums: list[float], i: int, R_ee: tuple, substeps: int) -> tuple[float, float, float]:
    """Fingertip ``i``'s summed force (``sums[:3]``, scaled by ``substeps``) as (normal, shear x, shear y)."""
    sign = -1.0 if i == 0 else 1.0  # left finger closes along -y of the hand, right along +y
    fx, fy, fz = sums[0] * substeps, sums[1] * substeps, sums[2] * substeps
    return (sign * (fx * R_ee[1] + fy * R_ee[4] + fz * R_ee[7]), fx * R_ee[0] + fy * R_ee[3] + fz * R_ee[6],
            fx * R_ee[2] + fy * R_ee[5] + fz * R_ee[8])


def gripper_wrench(scene: Scene, p_ee: np.ndarray, R_ee: np.ndarray, substeps: int) -> np.ndarray:
    """Wrench the gripper applies to everything it touches, in the gripper frame (N, N·m) about the EE point.

    ``substeps``: physics steps of the last ``stepSimulation`` call (see :func:`sense_fingers`).
    """
    f_tot = np.zeros(3)
    t_tot = np.zeros(3)
    for cp in p.getContactPoints(bodyA=scene.robot, physicsClientId=scene.cid):
        if cp[3] not in HAND_LINKS:
            continue
        f = -(cp[9] * np.asarray(cp[7]) + cp[10] * np.asarray(cp[11]) + cp[12] * np.asarray(cp[13]))
        f_tot += f
        t_tot += np.cross(np.asarray(cp[5]) - p_ee, f)
    return np.concatenate([R_ee.T @ f_tot, R_ee.T @ t_tot]) * substeps
