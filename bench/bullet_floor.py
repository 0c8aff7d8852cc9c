"""The physics floor the simulation benchmarks share: a robot scene stepped with ``stepSimulation`` alone.

Used by ``bench/sim.py`` (the ``bare`` peers) and ``bench/gym.py`` (the floor of ``env.step``); import
it from a script in ``bench/`` (the script's folder is on ``sys.path``).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import pybullet as p

from robots import bullet_scene as bs
from robots.control import substep_schedule


def bare_ticks(cid: int, robot_uid: int, physics_hz: float, arm_hz: float, n_ticks: int, per_tick: bool = True,
               grip_n: float = 4.0) -> Callable[[], tuple[float, float]]:
    """A function that advances the scene of client ``cid`` by ``n_ticks`` control ticks with
    ``stepSimulation`` alone and returns ``(wall s, cpu s)`` of the stepping.

    ``per_tick``: one call per control tick with the tick's substeps (``numSubSteps``), as the robot's
    control clock schedules them (:func:`robots.control.substep_schedule`: equal ticks when
    ``physics_hz`` is a multiple of ``arm_hz``); else one call per physics step. The fingers hold the
    cup with their joint motors (``grip_n`` each), so no Python runs between calls.
    """
    if per_tick:
        runs: list[list[int]] = []  # [substeps, ticks] of consecutive ticks of equal length
        for n in substep_schedule(physics_hz, arm_hz, n_ticks).tolist():
            if runs and runs[-1][0] == n:
                runs[-1][1] += 1
            else:
                runs.append([n, 1])
    else:
        runs = [[1, int(round(n_ticks * physics_hz / arm_hz))]]

    def run() -> tuple[float, float]:
        p.setJointMotorControlArray(robot_uid, bs.FINGER_JOINTS, p.VELOCITY_CONTROL, targetVelocities=[-0.05] * 2,
                                    forces=[grip_n] * 2, physicsClientId=cid)
        engine, step = p.setPhysicsEngineParameter, p.stepSimulation
        if len(runs) == 1:  # set outside the timed loop: stepping alone is timed
            engine(fixedTimeStep=runs[0][0] / physics_hz, numSubSteps=runs[0][0], physicsClientId=cid)
        t0, c0 = time.perf_counter(), time.process_time()
        for n, count in runs:
            if len(runs) > 1:
                engine(fixedTimeStep=n / physics_hz, numSubSteps=n, physicsClientId=cid)
            for _ in range(count):
                step(physicsClientId=cid)
        return time.perf_counter() - t0, time.process_time() - c0

    return run
