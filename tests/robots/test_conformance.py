"""The robot conformance suite: what every registered robot backend must do to plug in.

Parametrised over every plugin of kind ``robot`` (``python -m forcelfd.plugins --kind robot``): a second backend
is accepted when it passes this module unchanged. Each test runs the backend with its own defaults through the
core's engine (forcelfd.engine.Engine), as the experiments do.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from forcelfd import registry
from forcelfd.engine import Engine, HoldPose, MoveTo
from forcelfd.errors import ConfigError, DataError
from forcelfd.judge import judge_place
from forcelfd.robot import NO_LOAD, ObjectLoad, Renderable, Robot, RobotCommand, RobotObservation
from forcelfd.task import task_from_config
from forcelfd.types import ContactState

ROBOTS = registry.names("robot")

pytestmark = [pytest.mark.parametrize("name", ROBOTS), pytest.mark.xdist_group("conformance")]

TASK = task_from_config({"duration_s": 3.0})
WATER = task_from_config({"duration_s": 3.0, "water": {"mass_kg": 0.1, "start_s": 0.3, "duration_s": 0.5}})


def _robot(name: str) -> Robot:
    return registry.build("robot", {"name": name}, path="robot")


def _steps(robot: Robot, task, n: int, grip_n: float = 0.0):
    """Reset on ``task`` (seed 0) and hold the pregrasp pose ``n`` ticks: the observations."""
    obs = [robot.reset(task, 0)]
    pose = np.asarray(obs[0].ee_pose, dtype=float)
    for _ in range(n):
        obs.append(robot.step(RobotCommand(pose=pose, grip_force_n=grip_n)))
    return obs


def _pick_place(robot: Robot, task, grip_n: float, *, open_above_m: float = 0.0):
    """Through the engine: descend open, close with ``grip_n``, lift 5 cm, hold, set down ``open_above_m`` above
    where it stood and open the hand. Returns the engine."""
    dt = robot.control_dt_s
    engine = Engine(robot)
    engine.reset(task, 0)
    grasp = np.asarray(robot.grasp_pose(task), dtype=float)
    top = grasp + [0.0, 0.0, 0.05, 0.0, 0.0, 0.0]
    down = grasp + [0.0, 0.0, open_above_m, 0.0, 0.0, 0.0]
    engine.run(MoveTo(grasp, 0.6, dt, width_m=robot.open_width_m(task), name="approach"))
    engine.run(HoldPose(grasp, 0.6, dt, grip_force_n=grip_n, name="close"))
    engine.run(MoveTo(top, 0.6, dt, grip_force_n=grip_n, name="lift"))
    engine.run(HoldPose(top, 1.5, dt, grip_force_n=grip_n))
    engine.run(MoveTo(down, 0.6, dt, grip_force_n=grip_n, name="set down"))
    engine.run(HoldPose(down, 0.4, dt, width_m=robot.open_width_m(task), name="release"))
    return engine


def test_the_contract_members_and_the_observation_units(name):
    with _robot(name) as robot:
        assert isinstance(robot, Robot)
        assert robot.control_dt_s > 0 and robot.grip_force_limit_n > 0
        obs = _steps(robot, TASK, 3)
        assert all(isinstance(o, RobotObservation) for o in obs)
        first = obs[0]
        assert first.t_s == 0.0
        np.testing.assert_allclose(np.diff([o.t_s for o in obs]), robot.control_dt_s, rtol=1e-9)
        for o in obs:
            assert np.asarray(o.ee_pose).shape == (6,) and np.asarray(o.object_pose).shape == (6,)
            assert np.asarray(o.object_velocity_m_s).shape == (3,)
            assert len(o.contacts) >= 2 and all(isinstance(c, ContactState) for c in o.contacts)
            assert o.object_mass_kg == pytest.approx(TASK.object.mass_kg)
        # the object stands where the task declares it, on the table, untouched
        np.testing.assert_allclose(first.object_pose[:2], TASK.object.xy_m, atol=0.01)
        assert not first.object_lifted and not any(c.in_contact for c in first.contacts)
        assert np.asarray(robot.grasp_pose(TASK)).shape == (6,) and robot.open_width_m(TASK) > 2 * TASK.object.radius_m
        assert len(robot.felt_contacts(obs[-1])) == len(obs[-1].contacts)


def test_the_same_seed_gives_the_same_run(name):
    def run():
        with _robot(name) as robot:
            return [(o.t_s, *o.ee_pose, *o.object_pose, *(c.normal_force_n for c in o.contacts))
                    for o in _steps(robot, TASK, 20, grip_n=2.0)]

    assert run() == run()


def test_the_grip_force_limit_is_never_exceeded(name):
    with _robot(name) as robot:
        limit = robot.grip_force_limit_n
        obs = robot.reset(TASK, 0)
        grasp = np.asarray(robot.grasp_pose(TASK), dtype=float)
        for _ in range(40):
            obs = robot.step(RobotCommand(pose=grasp, open_width_m=robot.open_width_m(TASK)))
        if not math.isfinite(limit):
            pytest.skip(f"{name} has no grip-force limit")
        for _ in range(60):
            obs = robot.step(RobotCommand(pose=grasp, grip_force_n=10.0 * limit))
            assert obs.grip_force_cmd_n <= limit + 1e-9
        assert obs.force_limited and obs.force_limit_hits > 0


def test_a_bad_command_or_load_is_refused_before_any_joint_moves(name):
    with _robot(name) as robot:
        robot.reset(TASK, 0)
        with pytest.raises(DataError):
            robot.step("not a command")
        bad = RobotCommand(pose=np.zeros(6))
        bad.pose[0] = np.nan  # changed after validation
        with pytest.raises(DataError, match="non-finite"):
            robot.step(bad)
        with pytest.raises((DataError, ConfigError)):
            robot.apply_load("not a load")
        robot.apply_load(NO_LOAD)  # the empty load every backend accepts


def test_a_scripted_grasp_lift_and_hold_under_the_water_then_a_release_on_the_table(name):
    with _robot(name) as robot:
        grip = 3.0 * WATER.min_grip_force_n(with_water=True)
        engine = _pick_place(robot, WATER, grip)
        run = engine.execution()
    assert engine.liftoff_t_s is not None
    poured = run.object_mass_kg.max() - WATER.object.mass_kg
    assert poured == pytest.approx(WATER.water.mass_kg)  # the scene's pour reached the backend
    verdict = judge_place(run, WATER, WATER.object.xy_m, lift_m=0.03, place_tolerance_m=0.02)
    assert verdict["lifted"] and verdict["placed"] and not verdict["dropped"], verdict
    assert verdict["carry_slip_mm"] < 3.0


def test_a_tug_on_the_held_object_reaches_the_fingers_and_an_open_hand_drops_it(name):
    tug = task_from_config({"duration_s": 3.0,
                            "disturbances": [{"name": "tug", "force_n": [0.0, 0.0, -2.0], "start_s": 0.5,
                                              "duration_s": 0.6, "rise_s": 0.1}]})
    with _robot(name) as robot:
        engine = _pick_place(robot, tug, 3.0 * tug.min_grip_force_n() + 2.0)
        carried = [t for t in engine.ticks if t.phase in ("lift", "hold")]
        load = np.array([sum(c.tangential_force_n for c in t.obs.contacts) for t in carried])
        hold_t = np.array([t.t_s - engine.liftoff_t_s for t in carried])
        during, after = load[(hold_t > 0.7) & (hold_t < 1.0)].mean(), load[(hold_t > 1.3) & (hold_t < 1.6)].mean()
        assert during - after == pytest.approx(2.0, abs=0.5)  # the fingers carry the pull as well as the weight
        dropped = _pick_place(robot, TASK, 3.0 * TASK.min_grip_force_n(), open_above_m=0.05)
        verdict = judge_place(dropped.execution(), TASK, TASK.object.xy_m, lift_m=0.03, place_tolerance_m=0.02)
        assert verdict["dropped"] and not verdict["placed"]


def test_snapshot_and_restore_where_the_backend_offers_them(name):
    with _robot(name) as robot:
        if not (hasattr(robot, "snapshot") and hasattr(robot, "restore")):
            pytest.skip(f"{name} offers no snapshot")
        robot.reset(TASK, 0)
        grasp = np.asarray(robot.grasp_pose(TASK), dtype=float)
        for _ in range(30):
            robot.step(RobotCommand(pose=grasp, grip_force_n=2.0))
        snap = robot.snapshot()

        def run():
            out = []
            for k in range(20):
                robot.apply_load(ObjectLoad(0.001 * k))
                o = robot.step(RobotCommand(pose=grasp + [0, 0, 0.001 * k, 0, 0, 0], grip_force_n=2.0 + 0.05 * k))
                out.append((o.t_s, *o.ee_pose, *o.object_pose, o.object_mass_kg))
            return out

        first = run()
        robot.restore(snap)
        assert run() == first


def test_pictures_where_the_backend_renders(name):
    with _robot(name) as robot:
        if not isinstance(robot, Renderable):
            pytest.skip(f"{name} does not render")
        def run(pictures: bool):
            robot.reset(TASK, 0)
            pose = np.asarray(robot.grasp_pose(TASK), dtype=float) + [0, 0, 0.1, 0, 0, 0]
            out = []
            for _ in range(5):
                o = robot.step(RobotCommand(pose=pose, open_width_m=robot.open_width_m(TASK)))
                out.append((*o.ee_pose, *o.object_pose))
                if pictures:
                    img = robot.render(64, 48)
                    assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 0
            return out

        assert run(pictures=True) == run(pictures=False)  # a picture changes nothing in the simulation
