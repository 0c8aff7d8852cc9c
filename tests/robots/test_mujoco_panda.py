"""The ``mujoco_panda`` backend's own behaviour (the robot contract itself: tests/robots/test_conformance.py).

The same URDF as PyBullet's Panda, contacts that hold a gripped cup still and let an overloaded one slide and stop as
Coulomb friction says, slip read from the simulation's relative motion, the scene's water as the object's mass.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

pytest.importorskip("mujoco")

from forcelfd import registry  # noqa: E402
from forcelfd.engine import Engine, HoldPose, MoveTo  # noqa: E402
from forcelfd.errors import ConfigError, DataError  # noqa: E402
from forcelfd.robot import ObjectLoad, RobotCommand  # noqa: E402
from forcelfd.task import task_from_config  # noqa: E402
from robots import franka  # noqa: E402
from robots.control import matrix_from_rpy  # noqa: E402

pytestmark = pytest.mark.xdist_group("mujoco_panda")

TASK = task_from_config({"duration_s": 3.0})



def test_registering_the_backend_imports_no_mujoco_until_one_is_built():
    """``import robots`` (every command line run registers the backends) stays 0.15 s faster: MuJoCo loads when the
    first mujoco_panda robot is built, with the headless GL chosen even where the process imported MuJoCo first;
    without MuJoCo the build fails naming the extra to install."""
    import subprocess
    import sys

    code = ("import os, sys, robots\n"
            "assert 'mujoco' not in sys.modules, 'imported too early'\n"
            "assert os.environ['MUJOCO_GL'] == 'egl'\n"
            "from forcelfd import registry\n"
            "sys.modules['mujoco'] = None  # as without the extra: the build fails naming it\n"
            "try:\n"
            "    registry.build('robot', {'name': 'mujoco_panda'}, path='robot')\n"
            "except Exception as exc:\n"
            "    print('without:', type(exc).__name__, exc)\n"
            "del sys.modules['mujoco']\n"
            "registry.build('robot', {'name': 'mujoco_panda'}, path='robot')\n"
            "print('ok', 'mujoco' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0 and "ok True" in out.stdout, out.stderr
    assert 'without: ConfigError robot=mujoco_panda needs MuJoCo: pip install ".[mujoco]"' in out.stdout, out.stdout

def _robot(**settings):
    return registry.build("robot", {"name": "mujoco_panda", **settings}, path="robot")


def _held(robot, task=TASK, grip_ratio: float = 2.0, lift_m: float = 0.05):
    """Grasp ``task``'s cup at ``grip_ratio`` times its least holding grip and lift it ``lift_m``: the engine."""
    dt = robot.control_dt_s
    engine = Engine(robot)
    engine.reset(task, 0)
    grasp = np.asarray(robot.grasp_pose(task))
    grip = grip_ratio * task.min_grip_force_n()
    engine.run(MoveTo(grasp, 0.6, dt, width_m=robot.open_width_m(task)))
    engine.run(HoldPose(grasp, 0.5, dt, grip_force_n=grip))
    engine.run(MoveTo(grasp + [0, 0, lift_m, 0, 0, 0], 0.5, dt, grip_force_n=grip))
    engine.run(HoldPose(grasp + [0, 0, lift_m, 0, 0, 0], 0.3, dt, grip_force_n=grip))
    return engine, grasp + [0, 0, lift_m, 0, 0, 0], grip


def test_the_same_urdf_puts_the_grasp_point_where_pybullet_does():
    pybullet = pytest.importorskip("pybullet")
    import pybullet_data

    with _robot() as robot:
        robot.reset(TASK, 0)
        sc = robot.scene
        client = pybullet.connect(pybullet.DIRECT)
        try:
            pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
            arm = pybullet.loadURDF(franka.URDF_RELPATH, useFixedBase=True, physicsClientId=client)
            import mujoco

            for q in (franka.READY_Q, (0.3, 0.2, -0.1, -1.9, 0.2, 2.2, 0.1)):
                for j, v in enumerate(q):
                    pybullet.resetJointState(arm, j, v, physicsClientId=client)
                state = pybullet.getLinkState(arm, 11, computeForwardKinematics=1, physicsClientId=client)
                sc.data.qpos[sc.arm_qpos] = q
                mujoco.mj_kinematics(sc.model, sc.data)
                np.testing.assert_allclose(sc.data.site_xpos[sc.site], state[4], atol=1e-6)
                R = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                np.testing.assert_allclose(sc.data.site_xmat[sc.site].reshape(3, 3), R, atol=1e-6)
        finally:
            pybullet.disconnect(client)


def test_a_firm_grip_holds_the_cup_still_and_reads_no_slip():
    with _robot() as robot:
        engine, top, grip = _held(robot, grip_ratio=2.0)
        before = engine.ticks[-1].obs
        for _ in range(100):
            obs = robot.step(RobotCommand(pose=top, grip_force_n=grip))
        creep_mm_s = abs(obs.object_pose[2] - before.object_pose[2]) * 1e3 / 1.0
        assert creep_mm_s < 0.05  # elliptic cones, impratio 10, noslip: no slow slippage
        assert max(c.slip_velocity_m_s for c in robot.true_contacts) < 1e-4
        assert all(c.in_contact for c in obs.contacts)
        # the fingertips push with the commanded force, sensed on their normal axis (noise 0.1 N)
        assert np.mean([c.normal_force_n for c in robot.true_contacts]) == pytest.approx(grip, rel=0.05)


def test_a_carried_cup_sways_in_its_soft_contacts_and_the_fingertips_feel_no_more_than_that():
    """While the hand carries the cup sideways, the cup sways in the hand by under 2 mm (MuJoCo's contacts are soft)
    and comes back; the slip the fingertips report is never more than the cup's motion in the hand's frame (its
    centre, 2-3 cm from the contacts, swings further than the contact points)."""
    with _robot() as robot:
        engine, top, grip = _held(robot, grip_ratio=2.0)
        n0 = len(engine.ticks)
        engine.run(MoveTo(top + [0.08, 0.0, 0.0, 0, 0, 0], 0.8, robot.control_dt_s, grip_force_n=grip))
        ticks = engine.ticks[n0 - 1:]
        rel = np.array([matrix_from_rpy(t.obs.ee_pose[3:]).T @ (t.obs.object_pose[:3] - t.obs.ee_pose[:3])
                        for t in ticks])
        moved_mm_s = np.linalg.norm(np.diff(rel, axis=0), axis=1) / robot.control_dt_s * 1e3
        sensed_mm_s = np.array([max(c.slip_velocity_m_s for c in t.obs.contacts) for t in ticks[1:]]) * 1e3
        assert np.abs(rel - rel[0]).max() < 0.002 and np.abs(rel[-1] - rel[0]).max() < 5e-4
        assert np.all(sensed_mm_s <= moved_mm_s + 0.5) and sensed_mm_s.max() < 5.0


def test_an_overloaded_cup_slides_and_the_fingers_catch_it_as_coulomb_friction_says():
    """At 1.1x its least grip, a 0.6 N downward pull for 0.05 s overloads the grip (2.56 N against 2.16 N of
    friction): the cup slides, and once the pull ends it decelerates and stops. Coulomb friction says 7.5 mm
    (2 m/s² for 0.05 s, then 1 m/s² of braking); PyBullet's cup slides 7.9 mm, this one 6.5 mm."""
    with _robot() as robot:
        _, top, grip = _held(robot, grip_ratio=1.1)
        z0 = robot.step(RobotCommand(pose=top, grip_force_n=grip)).object_pose[2]
        drops, felt_m = [], 0.0
        for k in range(60):
            force = -0.6 if k < 5 else 0.0
            robot.apply_load(ObjectLoad(0.0, (((0.0, 0.0, force), None),)))
            obs = robot.step(RobotCommand(pose=top, grip_force_n=grip))
            drops.append(z0 - obs.object_pose[2])
            felt_m += max(c.slip_velocity_m_s for c in obs.contacts) * robot.control_dt_s
        slid_m = drops[-1]
        assert felt_m == pytest.approx(slid_m, rel=0.35)  # the slip the fingertips felt is the distance it slid
        assert 0.005 < slid_m < 0.015, slid_m
        assert drops[-1] - drops[-11] < 1e-4  # and has stopped
        assert all(c.in_contact for c in obs.contacts)


def test_the_scenes_water_is_the_objects_mass_and_a_restore_takes_it_back():
    with _robot() as robot:
        _, top, grip = _held(robot, grip_ratio=3.0)
        snap = robot.snapshot()
        robot.apply_load(ObjectLoad(0.1))
        obs = robot.step(RobotCommand(pose=top, grip_force_n=grip))
        assert obs.object_mass_kg == pytest.approx(TASK.object.mass_kg + 0.1)
        assert robot.scene.model.body_mass[robot.scene.object_body] == pytest.approx(TASK.object.mass_kg + 0.1)
        for _ in range(50):
            robot.step(RobotCommand(pose=top, grip_force_n=grip))
        load = sum(c.tangential_force_n for c in robot.true_contacts)
        assert load == pytest.approx((TASK.object.mass_kg + 0.1) * 9.81, rel=0.05)  # the fingers carry its weight
        robot.restore(snap)
        robot.apply_load(ObjectLoad(0.0))
        assert robot.step(RobotCommand(pose=top, grip_force_n=grip)).object_mass_kg == pytest.approx(
            TASK.object.mass_kg)


def test_a_machine_without_offscreen_gl_stops_video_naming_the_key(monkeypatch):
    import mujoco

    def no_gl(*args, **kwargs):
        raise RuntimeError("an OpenGL platform library has not been loaded into this process")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    with _robot() as robot:
        robot.reset(TASK, 0)
        with pytest.raises(ConfigError, match="experiment.video"):
            robot.render(64, 48)


def test_bad_settings_and_an_object_out_of_reach_fail_clearly():
    with pytest.raises(ConfigError, match="hand_hz"):
        _robot(hand_hz=30.0)
    with _robot() as robot:
        with pytest.raises(ConfigError, match="task.object.xy_m"):
            robot.reset(task_from_config({"object": {"xy_m": [1.2, 0.0]}}), 0)
        with pytest.raises(DataError, match="reset"):
            robot.step(RobotCommand(pose=np.zeros(6)))


def test_a_diverged_simulation_raises_instead_of_going_on_from_a_reset(caplog):
    """MuJoCo resets a diverged state and goes on; the backend stops the run, naming the time, and MuJoCo's warning
    lands in the log, not in a file in the user's folder."""
    with _robot() as robot:
        robot.reset(TASK, 0)
        sc = robot.scene
        sc.data.qvel[sc.object_dof:sc.object_dof + 3] = 1e12  # the object flung at an absurd speed
        with pytest.raises(DataError, match="diverged at t = "):
            robot.step(RobotCommand(pose=robot.grasp_pose(TASK), open_width_m=0.07))
    assert any("mujoco: " in r.getMessage() for r in caplog.records)
