"""Pictures of the ``panda`` scene: a fixed camera, PyBullet's TinyRenderer, the water made visible.

:class:`SceneCamera` renders one RGB image of a built scene (:mod:`robots.bullet_scene`) with
``getCameraImage`` and the CPU renderer (``ER_TINY_RENDERER``), which runs in DIRECT mode without a
display or a GPU. The camera is fixed in the world, in front of the robot and to its side, aimed
just behind the cup's start, so the arm, the hand, the cup and a carry away from the robot stay in
view; the sky in the top right is left for an overlay.

The pictures come from a mirror: a client of the camera's own holding only what is seen (the robot
loaded with its visual meshes, copies of the table's and the cup's visual shapes), set to the physics
client's joint angles and cup pose before each picture. The physics client loads no visual meshes
(without a GUI), which makes every reset about 45 ms faster; the mirror is built on the first picture
of a scene, so a run that renders nothing pays nothing, and it never touches the simulation.

The water is drawn, not simulated: the cup is recoloured a light glass grey and a blue column,
slightly wider than the cup, rises inside it from its base to the level of the water poured so far
(the water's volume over the cup's cross-section, 1000 kg/m³). The columns are created on first use
and moved, never rebuilt: one per level step (``LEVEL_STEPS`` of the cup's height), parked out of
sight when not shown.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pybullet_data

from robots.bullet_scene import MOVABLE_JOINTS, Scene, connect

__all__ = ["SceneCamera", "water_level", "LEVEL_STEPS"]

LEVEL_STEPS = 40
"""Resolution of the drawn water level: steps over the cup's height."""
WATER_RGBA = (0.1, 0.35, 1.0, 1.0)
GLASS_RGBA = (0.86, 0.89, 0.93, 1.0)
_PARKED = (0.0, 0.0, -10.0)
"""Where hidden visual bodies wait: under the table, far outside the camera's view."""
WATER_DENSITY_KG_M3 = 1000.0


def water_level(water_kg: float, radius_m: float, height_m: float) -> float:
    """Fill of a cylindrical cup of ``radius_m``, ``height_m`` holding ``water_kg`` of water: its level
    over the cup's height, 0 to 1."""
    if water_kg <= 0 or radius_m <= 0 or height_m <= 0:
        return 0.0
    level_m = water_kg / (WATER_DENSITY_KG_M3 * math.pi * radius_m * radius_m)
    return min(level_m / height_m, 1.0)


class SceneCamera:
    """A fixed camera on one built scene; :meth:`render` gives an RGB image of its current state.

    Parameters
    ----------
    scene
        The built scene (the robot's cup, robot and client).
    radius_m, height_m
        The cup's size (m).
    target_m
        Point the camera looks at (m, world frame); by default just behind the cup's start, above the
        table: the arm on the left, the cup and a carry along +x (towards the camera's right) in view.
    distance_m, yaw_deg, pitch_deg
        The camera's distance to ``target_m`` (m) and its direction (PyBullet's convention: yaw about
        the vertical, pitch below the horizontal negative); ``fov_deg``: the vertical field of view;
        ``shadow``: cast shadows (about twice the rendering time).
    """

    def __init__(self, scene: Scene, radius_m: float, height_m: float, target_m=None, *, distance_m: float = 1.1,
                 yaw_deg: float = 30.0, pitch_deg: float = -15.0, fov_deg: float = 50.0, shadow: bool = False) -> None:
        self.scene = scene
        self.radius_m, self.height_m = float(radius_m), float(height_m)
        self.fov_deg, self.shadow = float(fov_deg), bool(shadow)
        if target_m is None:
            cup = p.getBasePositionAndOrientation(scene.cup, physicsClientId=scene.cid)[0]
            target_m = (cup[0] - 0.05, cup[1] + 0.05, 0.18)
        self._client = connect(False)
        cid = self.cid = self._client._client
        self.view = p.computeViewMatrixFromYawPitchRoll(list(target_m), distance_m, yaw_deg, pitch_deg, 0.0, 2,
                                                        physicsClientId=cid)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        self._robot = p.loadURDF("franka_panda/panda.urdf", [0, 0, 0], useFixedBase=True,
                                 flags=p.URDF_IGNORE_COLLISION_SHAPES, physicsClientId=cid)
        self._table = _copy_visual(scene.table, scene.cid, cid)
        self._cup = _copy_visual(scene.cup, scene.cid, cid, rgba=GLASS_RGBA)
        self._columns: dict[int, int] = {}
        self._shown: int | None = None

    def close(self) -> None:
        """Disconnect the mirror; safe to call twice."""
        client, self._client = self._client, None
        if client is not None and client._client >= 0:
            try:
                client.disconnect()
            except p.error:  # already gone
                pass

    def _sync(self) -> tuple[tuple, tuple]:
        """The mirror's robot and cup set to the physics client's; returns the cup's pose (position, quaternion)."""
        src, cid = self.scene.cid, self.cid
        q = [[s[0]] for s in p.getJointStates(self.scene.robot, MOVABLE_JOINTS, physicsClientId=src)]
        p.resetJointStatesMultiDof(self._robot, MOVABLE_JOINTS, q, physicsClientId=cid)
        pos, orn = p.getBasePositionAndOrientation(self.scene.cup, physicsClientId=src)
        p.resetBasePositionAndOrientation(self._cup, pos, orn, physicsClientId=cid)
        return pos, orn

    def _column(self, step: int) -> int:
        """The visual body of the water column ``step`` level steps high (created on first use)."""
        if step not in self._columns:
            cid = self.cid
            shape = p.createVisualShape(p.GEOM_CYLINDER, radius=1.04 * self.radius_m,
                                        length=self.height_m * step / LEVEL_STEPS, rgbaColor=list(WATER_RGBA),
                                        physicsClientId=cid)
            self._columns[step] = p.createMultiBody(0.0, -1, shape, basePosition=list(_PARKED), physicsClientId=cid)
        return self._columns[step]

    def _show_water(self, water_kg: float, pos: tuple, orn: tuple) -> None:
        """Put the column of the current level inside the cup at ``pos``, ``orn``, standing on its base; the
        others parked."""
        cid = self.cid
        step = int(round(water_level(water_kg, self.radius_m, self.height_m) * LEVEL_STEPS))
        if self._shown is not None and step != self._shown:
            p.resetBasePositionAndOrientation(self._columns[self._shown], _PARKED, (0, 0, 0, 1), physicsClientId=cid)
        self._shown = step if step > 0 else None
        if step == 0:
            return
        axis = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 2]
        centre = np.asarray(pos) + axis * (0.5 * self.height_m * (step / LEVEL_STEPS - 1.0))
        p.resetBasePositionAndOrientation(self._column(step), centre.tolist(), orn, physicsClientId=cid)

    def render(self, width_px: int, height_px: int, water_kg: float = 0.0) -> np.ndarray:
        """RGB image (height_px, width_px, 3) uint8 of the scene now, the water drawn at ``water_kg``."""
        if self._client is None:
            raise RuntimeError("SceneCamera.render: the camera was closed")
        cid = self.cid
        w, h = int(width_px), int(height_px)
        self._show_water(water_kg, *self._sync())
        proj = p.computeProjectionMatrixFOV(self.fov_deg, w / h, 0.05, 5.0, physicsClientId=cid)
        img = p.getCameraImage(w, h, self.view, proj, renderer=p.ER_TINY_RENDERER, shadow=int(self.shadow),
                               lightDirection=[0.6, -0.4, 1.0], flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=cid)
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(h, w, 4)
        return np.ascontiguousarray(rgba[:, :, :3])


def _copy_visual(body: int, src: int, dst: int, rgba=None) -> int:
    """A massless, collision-free body in client ``dst`` that looks like the base of ``body`` in ``src`` (a
    box or a cylinder, as :func:`robots.bullet_scene.build_scene` makes them), at its pose; ``rgba``
    recolours it."""
    base_shape, = p.getVisualShapeData(body, physicsClientId=src)  # one shape: the base's
    geom, dims, frame_pos, frame_orn = base_shape[2], base_shape[3], base_shape[5], base_shape[6]
    colour = list(base_shape[7] if rgba is None else rgba)
    if geom == p.GEOM_BOX:
        shape = p.createVisualShape(p.GEOM_BOX, halfExtents=[d / 2 for d in dims], rgbaColor=colour,
                                    visualFramePosition=frame_pos, visualFrameOrientation=frame_orn,
                                    physicsClientId=dst)
    elif geom == p.GEOM_CYLINDER:
        shape = p.createVisualShape(p.GEOM_CYLINDER, length=dims[0], radius=dims[1], rgbaColor=colour,
                                    visualFramePosition=frame_pos, visualFrameOrientation=frame_orn,
                                    physicsClientId=dst)
    else:
        raise ValueError(f"SceneCamera: cannot mirror a body of visual geometry type {geom} (box or cylinder)")
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=src)
    return p.createMultiBody(0.0, -1, shape, basePosition=pos, baseOrientation=orn, physicsClientId=dst)
