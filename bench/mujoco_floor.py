"""The ``mujoco_panda`` rows of ``bench/sim.py``: its control tick against bare ``mj_step`` and the reads sensing needs.

Scene: the MuJoCo Panda holding a 0.3 kg cup 5 cm above the table, as ``bench/sim.py``'s PyBullet scene. From the same
snapshot each peer advances the same simulated time at the backend's physics rate (500 Hz, 5 steps per 10 ms tick):

- ``mujoco: control, hold`` / ``mujoco: control, move``: ``robot.step()`` with a fixed pose target / a new one each
  tick (one IK iteration per tick);
- ``mujoco: bare``: ``mj_step(model, data, nstep=5)`` per tick, the actuators as the held state left them;
- ``mujoco: floor: engine reads``: that plus what any per-tick sensing of this scene must read from MuJoCo (the
  contacts' geoms, solver rows, frames and points, their forces, the object's and both fingers' velocities, the grasp
  site's pose, the object's pose and velocity) without arithmetic on them;
- ``mujoco: floor: + core types``: that plus building the core's observation (a ``RobotObservation`` with two
  ``ContactState``) with the unchecked constructors the backend uses. ``vs floor`` is against this peer.
"""

from __future__ import annotations

import dataclasses
import time

import mujoco
import numpy as np

from forcelfd import registry
from forcelfd.engine import Engine, HoldPose, MoveTo
from forcelfd.robot import RobotCommand, RobotObservation
from forcelfd.task import ObjectConfig, TaskConfig
from forcelfd.types import ContactState
from robots.control import substep_schedule

NAME = "mujoco_panda"


def bare_ticks(robot, n_ticks: int):
    """A function that advances ``robot``'s MuJoCo scene by ``n_ticks`` control ticks with ``mj_step`` alone (the
    backend's substeps per tick, the actuators as the last tick left them) and returns ``(wall s, cpu s)`` of the
    stepping: the ``bare`` peer of ``bench/gym.py`` and of this module's rows. The ticks' substeps follow the
    robot's control clock (:func:`robots.control.substep_schedule`), as ``bench/bullet_floor.py``'s do."""
    sc = robot.scene
    steps = substep_schedule(robot.physics_hz, robot.arm_hz, n_ticks).tolist()

    def run() -> tuple[float, float]:
        m, d, step = sc.model, sc.data, mujoco.mj_step
        t0, c0 = time.perf_counter(), time.process_time()
        for n in steps:
            step(m, d, nstep=n)
        return time.perf_counter() - t0, time.process_time() - c0

    return run


def held_robot():
    """The MuJoCo Panda holding the cup 5 cm above the table, and its snapshot there."""
    robot = registry.build("robot", {"name": NAME, "start": "around"})
    task = TaskConfig(object=ObjectConfig(mass_kg=0.3, lateral_friction=0.7))
    engine = Engine(robot)
    engine.reset(task, 0)
    grasp = robot.grasp_pose()
    dt = robot.control_dt_s
    engine.run(HoldPose(grasp, 0.3, dt, grip_force_n=4.0))
    engine.run(MoveTo(grasp + np.array([0, 0, 0.05, 0, 0, 0]), 0.5, dt, grip_force_n=4.0))
    engine.run(HoldPose(grasp + np.array([0, 0, 0.05, 0, 0, 0]), 0.3, dt, grip_force_n=4.0))
    if not engine.ticks[-1].obs.object_lifted:
        raise RuntimeError("bench/mujoco_floor.py: the cup was not lifted; the scene to measure is wrong")
    return robot, robot.snapshot()


def measure(seconds: float, repeats: int) -> list[tuple]:
    """Rows in ``bench/sim.py``'s format: (physics Hz, peer, x real time, us/tick, vs bare, cpu us/tick,
    cpu vs bare, in-loop share, vs floor)."""
    robot, held = held_robot()
    n_ticks = int(round(seconds * robot.arm_hz))
    top = robot.grasp_pose() + np.array([0, 0, 0.05, 0, 0, 0])
    hold_cmds = [RobotCommand(pose=top, grip_force_n=4.0)] * n_ticks
    wave = 0.03 * np.sin(2 * np.pi * np.arange(n_ticks) / n_ticks)
    move_cmds = [RobotCommand(pose=top + np.array([0, w, 0, 0, 0, 0]), grip_force_n=4.0) for w in wave]
    steps = substep_schedule(robot.physics_hz, robot.arm_hz, n_ticks).tolist()  # bare_ticks's substeps
    sample = robot.step(hold_cmds[0])  # a real observation to copy the fields of
    obs_fields = {f.name: getattr(sample, f.name) for f in dataclasses.fields(sample)}
    contact_fields = [f.name for f in dataclasses.fields(sample.contacts[0])]

    def control(cmds):
        def run():
            for c in cmds:
                robot.step(c)
        return run

    def floor(observe: bool):
        """The physics with the engine reads a tick's sensing needs, and with ``observe`` the core types built."""
        def run():
            sc = robot.scene
            m, d = sc.model, sc.data
            step, objvel, body = mujoco.mj_step, mujoco.mj_objectVelocity, mujoco.mjtObj.mjOBJ_BODY
            v = np.zeros(6)
            bodies, site, obj, dof = (sc.object_body, *sc.finger_body), sc.site, sc.object_body, sc.object_dof
            t0, c0 = time.perf_counter(), time.process_time()
            for n in steps:
                step(m, d, nstep=n)
                con = d.contact
                con.geom.tolist()
                con.efc_address.tolist()
                con.frame.tolist()
                con.pos.tolist()
                d.efc_force[:12].tolist()
                for b in bodies:
                    objvel(m, d, body, b, v, 0)
                d.site_xpos[site].tolist()
                d.site_xmat[site].tolist()
                d.xpos[obj].tolist()
                d.xmat[obj].tolist()
                d.qvel[dof:dof + 3].copy()
                if observe:
                    cs = tuple(ContactState.trusted(*(getattr(c, k) for k in contact_fields)) for c in sample.contacts)
                    RobotObservation.trusted(**{**obs_fields, "contacts": cs, "ee_pose": np.array(sample.ee_pose),
                                                "object_pose": np.array(sample.object_pose)})
            run.elapsed = (time.perf_counter() - t0, time.process_time() - c0)
        return run

    bare_run = bare_ticks(robot, n_ticks)

    def bare():
        bare.elapsed = bare_run()

    peers = {"mujoco: control, hold": control(hold_cmds), "mujoco: control, move": control(move_cmds),
             "mujoco: bare": bare, "mujoco: floor: engine reads": floor(False),
             "mujoco: floor: + core types": floor(True)}
    best = {name: np.array([np.inf, np.inf]) for name in peers}
    for _ in range(repeats):
        for name, fn in peers.items():
            robot.restore(held)
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            got = getattr(fn, "elapsed", (time.perf_counter() - t0, time.process_time() - c0))
            best[name] = np.minimum(best[name], got)
    robot.close()
    ref, floor_wall = best["mujoco: bare"], best["mujoco: floor: + core types"][0]
    return [(f"{robot.physics_hz:g}", name, seconds / wall, wall / n_ticks * 1e6, ref[0] / wall, cpu / n_ticks * 1e6,
             ref[1] / cpu, 1.0, wall / floor_wall) for name, (wall, cpu) in best.items()]
