"""MuJoCo scene of the ``mujoco_panda`` backend: the Franka Panda of PyBullet's URDF, a table and the task's object.

Both engines run the same robot model: the URDF that ``pybullet_data`` installs (``franka_panda/panda.urdf``, its
collision meshes, its placeholder inertias), compiled by MuJoCo's URDF importer (:func:`build_model`). Frames and
numbers are the ``panda`` backend's (:mod:`robots.franka`): table top at z = 0, the arm's base at the origin, the
grasp site between the fingertip pads, the gripper pointing down at roll-pitch-yaw (π, 0, 0) with the fingers
closing along world y.

What the importer leaves and this module adds through :class:`mujoco.MjSpec`:

- **Fixed links merge into link 7** (the hand, ``panda_link8``, ``panda_grasptarget``): the grasp point is the site
  ``grasp`` on link 7, 0.212 m along its z axis, turned -π/4 about it (the URDF's hand joint).
- **Joint force caps from the URDF efforts**: kept on the arm (87 / 12 N·m); on the fingers the 20 N cap would
  silently stop the grip below the backend's limit, so they are off (the grip loop clamps at
  ``grip_force_limit_n``).
- **The mimic joint** of the right finger becomes an equality in MuJoCo, which PyBullet does not enforce: removed,
  both fingers are driven alike by the backend.
- **Actuators**: a position servo per arm joint (stiffness and damping of Franka's own impedance defaults, the
  arm's weight compensated on its bodies, ``gravcomp``) whose target is an integrator of its control: the backend
  sets the target at a tick's start and its speed over the tick, so the target ramps smoothly within the tick
  instead of jumping every 10 ms (a jump shakes a held object against its soft contacts at 100 Hz), and one general actuator per finger whose gains the
  backend sets per mode (width servo, velocity-limited closing, force).
- **Contacts**: the robot never collides with itself (as PyBullet loads a URDF), only with the table and the object;
  the object touches each fingertip through a box pad in place of the finger mesh's inner face (a cylinder sliding
  along the mesh's hull lost its contacts in bursts and fell where PyBullet's slid 3 cm and stopped); friction between two geoms is that of the geom of
  higher ``priority``: the table (``table_friction``) over the object, the object (the task's μ) over the fingers.
  Elliptic friction cones with ``impratio`` and ``noslip_iterations`` stop the creep of a firmly held object that
  MuJoCo's default soft pyramidal contacts allow ("slow slippage" in MuJoCo's modelling guide).
"""

from __future__ import annotations

import dataclasses
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless pictures (Mesa's EGL); set before the first import

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from forcelfd.task import G_M_S2  # noqa: E402
from robots import franka  # noqa: E402

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
FINGER_BODIES = ("panda_leftfinger", "panda_rightfinger")
ARM_KP = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
"""Arm servo stiffness (N·m/rad), Franka's joint impedance defaults scaled to the URDF's placeholder inertias."""
ARM_KV = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0)
"""Arm servo damping (N·m·s/rad)."""
ARM_KV_OVER_KP = np.asarray(ARM_KV) / np.asarray(ARM_KP)
"""Per arm joint, the servo's damping over its stiffness (s): what turns a velocity feed-forward into a target."""
ARM_ARMATURE = 0.1
"""Rotor inertia added to each arm joint (kg·m²): what keeps the stiff servos stable at a 2 ms step."""
MARGIN_M = 0.0
"""Contact margin of the object (m): its contacts are found this far out of its surface ..."""
GAP_M = 0.0
"""... and push from ``MARGIN_M - GAP_M`` out (m): a grip held at the edge of its contacts does not flicker."""
ARM_BIT, TABLE_BIT, OBJECT_BIT, FINGER_BIT, PAD_BIT = 1, 2, 4, 8, 16
"""Collision bits (a pair collides when one's ``conaffinity`` holds the other's ``contype``): the arm and hand touch
the table and the object, never themselves; the finger meshes touch only the table; the object touches the
fingertips through their pads (boxes, :data:`PAD_HALF_M`) and stands on the table."""
PAD_CENTRE_M = (0.0, 0.00187, 0.045)
"""Centre of a fingertip pad in its finger mesh's frame (m): the mesh's inner face spans x ±0.0104 m, z 0.036-0.054 m
at y ≈ -0.0001 m (its vertices, ``franka_panda/meshes/collision/finger.obj``)."""
PAD_HALF_M = (0.0104, 0.002, 0.009)
"""Half extents of a fingertip pad (m)."""
GRASP_SITE_Z_M = 0.107 + 0.105
"""The grasp point along link 7's z axis (m): link 8's offset plus the hand's ``panda_grasptarget``."""


@dataclasses.dataclass(frozen=True)
class Contacts:
    """Contact settings of the scene (see the module docstring)."""

    cone: str = "elliptic"
    impratio: float = 10.0
    noslip_iterations: int = 5
    torsional_friction: float = 0.005
    timeconst_s: float = 0.01
    """Time constant of the object's contacts (s): 5 ms holds a carried cup stiffer but lets one that starts to slide
    lose its contacts; 20 ms (MuJoCo's default) lets it sway 2.6 mm in the hand as the arm accelerates."""
    solimp: tuple[float, float, float] = (0.5, 0.95, 0.005)
    """Impedance of the object's contacts from 0.5 at first touch to 0.95 at 5 mm: a soft fingertip that engages
    gradually (1.4 mm deep at 2.8 N), so a grip pushed apart by a sliding contact does not lose it (with MuJoCo's
    (0.9, 0.95, 0.001) an overloaded cup lost its contacts and fell where Coulomb friction stops it in 7.5 mm)."""


@dataclasses.dataclass
class Scene:
    """A compiled scene and the ids the backend reads every tick."""

    model: mujoco.MjModel
    data: mujoco.MjData
    arm_joint_ids: np.ndarray
    arm_qpos: np.ndarray
    arm_qpos_slice: slice
    arm_dof_slice: slice
    finger_qpos: np.ndarray
    arm_act: np.ndarray
    arm_act_adr: np.ndarray
    finger_act: np.ndarray
    site: int
    object_body: int
    object_geom: int
    geom_finger: list[int]
    """Per geom: 0 for the left fingertip's, 1 for the right's, -1 for any other (a list: read per contact)."""
    finger_body: tuple[int, int]
    hand_bodies: frozenset[int]
    object_dof: int
    rest_z_m: float
    inertia_per_kg: np.ndarray


def panda_spec() -> mujoco.MjSpec:
    """The Panda URDF of ``pybullet_data`` as a MuJoCo spec (its meshes found where pybullet_data installs them)."""
    text = franka.urdf_text()
    return mujoco.MjSpec.from_string(text.replace("package://", franka.urdf_dir() + "/"))


def build_model(task, *, object_xy_m, object_yaw_rad: float, physics_hz: float, table_friction: float,
                contacts: Contacts) -> mujoco.MjSpec:
    """The scene's spec for ``task`` (a TaskConfig): the Panda, a table and the object standing at ``object_xy_m``."""
    spec = panda_spec()
    opt = spec.option
    opt.timestep = 1.0 / physics_hz
    opt.gravity = [0.0, 0.0, -G_M_S2]
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if contacts.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    opt.impratio = contacts.impratio
    opt.noslip_iterations = contacts.noslip_iterations
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960

    for body in spec.bodies:
        if body.name.startswith("panda_"):
            body.gravcomp = 1.0
    for name in ARM_JOINTS:
        spec.joint(name).armature = ARM_ARMATURE
    for name in FINGER_JOINTS:
        j = spec.joint(name)
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        j.armature = 0.01
        j.damping = [1.0, 0.0, 0.0]
    c, s = math.cos(-math.pi / 8), math.sin(-math.pi / 8)
    spec.body("panda_link7").add_site(name="grasp", pos=[0.0, 0.0, GRASP_SITE_Z_M], quat=[c, 0.0, 0.0, s])
    for eq in list(spec.equalities):  # the URDF's mimic joint: the fingers are driven apart, as in PyBullet
        spec.delete(eq)
    for g in spec.geoms:  # the robot never collides with itself (as PyBullet loads a URDF), only with the world
        g.contype, g.conaffinity = ARM_BIT, TABLE_BIT | OBJECT_BIT
    for name in FINGER_BODIES:
        (mesh,) = spec.body(name).geoms
        mesh.name, mesh.contype, mesh.conaffinity = f"{name}_mesh", FINGER_BIT, TABLE_BIT
        q = np.asarray(mesh.quat, dtype=np.float64)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        spec.body(name).add_geom(  # the fingertip's pad: a box where the mesh's inner face is
            name=f"{name}_pad", type=mujoco.mjtGeom.mjGEOM_BOX, size=PAD_HALF_M, pos=R.reshape(3, 3) @ PAD_CENTRE_M,
            quat=q, contype=PAD_BIT, conaffinity=TABLE_BIT | OBJECT_BIT, condim=4, group=3, mass=0.0,
            friction=[task.object.lateral_friction, contacts.torsional_friction, 0.0])  # condim 4: no pivoting

    for k, (name, kp, kv, effort) in enumerate(zip(ARM_JOINTS, ARM_KP, ARM_KV, franka.ARM_EFFORT_NM)):
        a = spec.add_actuator(name=f"arm{k + 1}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.gaintype, a.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
        a.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR  # the target ramps at the commanded joint speed within a tick
        a.gainprm[0] = kp
        a.biasprm[:3] = [0.0, -kp, -kv]
        a.forcelimited, a.forcerange = mujoco.mjtLimited.mjLIMITED_TRUE, [-effort, effort]
    for name in FINGER_JOINTS:  # gains set per mode by the backend (mujoco_panda.FingerDrive)
        a = spec.add_actuator(name=f"{name}_drive", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.gaintype, a.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
        a.forcelimited, a.forcerange = mujoco.mjtLimited.mjLIMITED_TRUE, [-1.0, 1.0]

    world = spec.worldbody
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=franka.TABLE_HALF_M,
                   pos=[franka.TABLE_CENTRE_X_M, 0.0, -franka.TABLE_HALF_M[2]], rgba=[0.55, 0.4, 0.3, 1.0],
                   friction=[table_friction, contacts.torsional_friction, 0.0], priority=2, condim=4,
                   contype=TABLE_BIT, conaffinity=OBJECT_BIT)
    world.add_light(pos=[0.5, -0.5, 1.5], dir=[-0.2, 0.4, -1.0], diffuse=[0.8, 0.8, 0.8])
    obj = task.object
    r, h = obj.radius_m, obj.height_m
    body = world.add_body(name="object", pos=[float(object_xy_m[0]), float(object_xy_m[1]), h / 2],
                          quat=[math.cos(object_yaw_rad / 2), 0.0, 0.0, math.sin(object_yaw_rad / 2)])
    body.add_freejoint(name="object_free")
    body.explicitinertial = True
    body.ipos, body.iquat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    body.mass = obj.mass_kg
    body.inertia = list(np.asarray(franka.object_inertia_per_kg(obj)) * obj.mass_kg)
    if obj.shape == "box":
        geom = dict(type=mujoco.mjtGeom.mjGEOM_BOX, size=[obj.box_depth_m / 2, r, h / 2], rgba=[0.85, 0.65, 0.3, 1])
    else:
        geom = dict(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, h / 2, 0.0], rgba=[0.2, 0.5, 0.9, 1.0])
    body.add_geom(name="object", priority=1, condim=4, mass=0.0, solref=[contacts.timeconst_s, 1.0], margin=MARGIN_M,
                  gap=GAP_M,
                  solimp=[*contacts.solimp, 0.5, 2.0], contype=OBJECT_BIT, conaffinity=TABLE_BIT,
                  friction=[obj.lateral_friction, contacts.torsional_friction, 0.0], **geom)
    return spec


def compile_scene(spec: mujoco.MjSpec, task) -> Scene:
    """Compile ``spec`` (from :func:`build_model`) and look up what the backend reads each tick."""
    m = spec.compile()
    d = mujoco.MjData(m)
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS + FINGER_JOINTS]
    aid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"arm{k}") for k in range(1, 8)]
    fid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_drive") for n in FINGER_JOINTS]
    fbody = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in FINGER_BODIES)
    hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "panda_link7")
    obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
    free = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object_free")
    geom_finger = [-1] * m.ngeom
    for k, b in enumerate(fbody):
        for g in np.flatnonzero(m.geom_bodyid == b).tolist():
            geom_finger[g] = k
    return Scene(model=m, data=d, arm_joint_ids=np.array(jid[:7]), arm_qpos=m.jnt_qposadr[jid[:7]],
                 finger_qpos=m.jnt_qposadr[jid[7:]], arm_act=np.array(aid),
                 arm_act_adr=m.actuator_actadr[aid], arm_qpos_slice=_contiguous(m.jnt_qposadr[jid[:7]]),
                 arm_dof_slice=_contiguous(m.jnt_dofadr[jid[:7]]),
                 finger_act=np.array(fid), site=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "grasp"),
                 object_body=obj, object_geom=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object"),
                 geom_finger=geom_finger, finger_body=fbody, hand_bodies=frozenset((hand, *fbody)),
                 object_dof=int(m.jnt_dofadr[free]),
                 rest_z_m=task.object.height_m / 2, inertia_per_kg=np.asarray(franka.object_inertia_per_kg(task.object)))


def _contiguous(ids: np.ndarray) -> slice:
    """The slice of consecutive indices ``ids`` (the arm's joints are the model's first)."""
    first = int(ids[0])
    if not np.array_equal(ids, np.arange(first, first + len(ids))):
        raise AssertionError(f"expected consecutive indices, got {ids.tolist()}")
    return slice(first, first + len(ids))
