"""The ``panda`` PyBullet backend: the protocol, and the physics the experiments rely on.

Numbers reproduced: a cup held by two fingers with Coulomb friction slips below m·g/(2μ)
(Tada et al. §IV: "the fingertip slips on the surface of the object because of the insufficient
grasping force"; water poured at 12-14 s makes the held cup slip until the force is raised);
the hand's force loop settles within 0.25 s like the paper's calibration actuator (Lin et al.).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import yaml

from forcelfd import registry
from forcelfd.errors import ConfigError, DataError
from forcelfd.robot import NO_LOAD, ObjectLoad, Robot, RobotCommand, RobotObservation
from forcelfd.task import G_M_S2, ObjectConfig, TaskConfig, WaterConfig, min_grip_force_n
from forcelfd.types import ContactState

CONF = Path(__file__).resolve().parents[2] / "conf" / "robot" / "panda.yaml"


def make(**params):
    return registry.build("robot", {"name": "panda", **params})


def cup_task(mass_kg=0.2, mu=0.7, water=None):
    return TaskConfig(duration_s=6.0, object=ObjectConfig(mass_kg=mass_kg, lateral_friction=mu),
                      water=WaterConfig(**(water or {})))


# ---------------------------------------------------------------------------------------- protocol
def test_config_file_lists_every_parameter_with_its_default():
    node = yaml.safe_load(CONF.read_text())
    robot = registry.build("robot", node)
    assert isinstance(robot, Robot)
    defaults = {i.name: i.default for i in registry.get("robot", "panda").parameters()}
    node.pop("name")
    assert node == defaults
    assert not robot.connected  # building is cheap: the physics client starts at reset


@pytest.mark.parametrize("bad, key", [({"hand_hz": 30.0}, "hand_hz"), ({"sensor_1khz": True}, "physics_hz"),
                                      ({"physics_hz": 100.0}, "physics_hz"), ({"cup_xy_m": [0.5]}, "cup_xy_m"),
                                      ({"start": "beside"}, "start"), ({"grip_force_limit_n": -1.0}, "grip_force")])
def test_bad_parameters_fail_naming_the_key(bad, key):
    with pytest.raises(ConfigError, match=key):
        make(**bad)


def test_reset_puts_the_cup_on_the_table_and_the_open_hand_above_or_around_it():
    task = cup_task()
    for start in ("above", "around"):
        with make(start=start) as robot:
            obs = robot.reset(task, seed=0)
            want = robot.pregrasp_pose() if start == "above" else robot.grasp_pose()
            np.testing.assert_allclose(obs.ee_pose[:3], want[:3], atol=1e-3)
            np.testing.assert_allclose(obs.object_pose[:3], robot.object_pose0[:3], atol=1e-3)
            assert robot.object_pose0[2] == pytest.approx(task.object.height_m / 2)
            assert not any(c.in_contact for c in obs.contacts) and not obs.object_lifted
            assert obs.finger_width_m > 2 * task.object.radius_m
            assert obs.t_s == 0.0 and obs.object_mass_kg == task.object.mass_kg
    # the grasp pose puts the pads below the rim, gripper pointing down
    g = make().grasp_pose(task)
    assert g[2] == pytest.approx(task.object.height_m - 0.025)
    np.testing.assert_allclose(g[3:], [np.pi, 0, 0])


def test_reset_rejects_a_cup_the_hand_cannot_open_around():
    with make() as robot, pytest.raises(ConfigError, match="radius"):
        robot.reset(TaskConfig(object=ObjectConfig(radius_m=0.04)), seed=0)


def test_step_before_reset_and_non_finite_commands_are_rejected():
    robot = make(start="around")
    task = cup_task()
    with pytest.raises(DataError, match="reset"):
        robot.step(RobotCommand(pose=np.zeros(6)))
    with pytest.raises(DataError, match="non-finite"):
        RobotCommand(pose=[0.5, 0, np.nan, 0, 0, 0])
    with pytest.raises(DataError):
        RobotCommand(pose=np.zeros(6), grip_force_n=np.inf)
    with robot:
        robot.reset(task, seed=0)
        grasp = robot.grasp_pose()
        obs0 = robot.step(RobotCommand(pose=grasp, open_width_m=0.07))
        q_before = robot.arm_targets_rad
        cmd = RobotCommand(pose=grasp.copy(), grip_force_n=2.0)
        cmd.pose[2] = np.nan  # an array changed after validation still never reaches a joint
        with pytest.raises(DataError, match="non-finite"):
            robot.step(cmd)
        with pytest.raises(DataError):
            robot.step("close the hand")
        assert robot.arm_targets_rad == q_before
        obs1 = robot.step(RobotCommand(pose=grasp, open_width_m=0.07))
        assert obs1.t_s > obs0.t_s and np.isfinite(obs1.ee_pose).all()


def test_physics_client_is_closed_on_exit_and_on_error():
    robot = make()
    with robot:
        robot.reset(cup_task(), seed=0)
        cid = robot.scene.cid
        assert robot.connected
    assert not robot.connected and p.getConnectionInfo(cid)["isConnected"] == 0
    with pytest.raises(RuntimeError, match="boom"):
        with robot:
            robot.reset(cup_task(), seed=0)
            cid = robot.scene.cid
            raise RuntimeError("boom")
    assert p.getConnectionInfo(cid)["isConnected"] == 0
    robot.close()  # twice is fine
    # a failing reset leaves nothing connected either
    with pytest.raises(ConfigError):
        robot.reset(TaskConfig(object=ObjectConfig(radius_m=0.04)), seed=0)
    assert not robot.connected


def test_fast_contact_state_equals_the_validated_one():
    args = (0.5, 2.0, 0.3, 0.01, True, "left", np.array([0.0, 0.001, 0.05]))
    fast, slow = ContactState.trusted(*args), ContactState(*args)
    for f in dataclasses.fields(ContactState):
        np.testing.assert_array_equal(getattr(fast, f.name), getattr(slow, f.name))
        assert type(getattr(fast, f.name)) is type(getattr(slow, f.name))


def test_trusted_observation_equals_the_constructed_one():
    with make(start="around") as robot:
        obs = robot.reset(cup_task(), seed=0)
        obs = robot.step(RobotCommand(pose=robot.grasp_pose(), grip_force_n=2.0))
    fields = {f.name: getattr(obs, f.name) for f in dataclasses.fields(RobotObservation)}
    built = RobotObservation(**fields)
    assert type(obs) is RobotObservation and obs.__dict__.keys() == built.__dict__.keys()
    for name, value in fields.items():
        assert getattr(built, name) is value
    with pytest.raises(dataclasses.FrozenInstanceError):
        obs.t_s = 0.0


def test_same_seed_same_trajectories_other_seed_other_noise():
    task = cup_task()

    def run(seed):
        with make(start="around", cup_xy_jitter_m=0.005) as robot:
            return robot.grasp_and_lift(task, seed, grip_force_n=3.0, lift_s=0.4, settle_s=0.2, hold_s=0.3)

    a, b, c = run(3), run(3), run(4)
    for f in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)
    assert not np.array_equal(a.normal_n, c.normal_n)
    assert not np.array_equal(a.cup_z_m, c.cup_z_m)  # other cup jitter, other physics


@pytest.mark.parametrize("reading", ["last_step", "tick_mean"])
def test_restoring_a_snapshot_repeats_the_ticks_after_it_to_the_bit(reading):
    """A snapshot of a held cup before the water: the same commands and loads after restore repeat the same
    ticks, even after a run that poured the water (the cup's mass), opened the hand (the finger drive) and
    moved the arm (its servo targets), none of which the engine's saved state holds."""
    with make(start="around", force_reading=reading) as robot:
        robot.reset(cup_task(), seed=0)
        grasp = robot.grasp_pose()
        for _ in range(40):
            robot.step(RobotCommand(pose=grasp, grip_force_n=4.0))
        snap = robot.snapshot()

        def run():
            rows = []
            for k in range(80):
                pose = grasp + [0.0, 0.01 * np.sin(k / 10), 0.001 * min(k, 40), 0.0, 0.0, 0.0]
                top = (float(pose[0]), float(pose[1]), float(pose[2]))
                robot.apply_load(ObjectLoad(0.1 * min(k, 50) / 50, (((0.0, 0.0, -0.2), top),)))  # water, its push
                obs = robot.step(RobotCommand(pose=pose, grip_force_n=4.0 + 0.01 * k))
                rows.append([obs.t_s, *obs.ee_pose, *obs.object_pose, obs.object_mass_kg, obs.grip_force_cmd_n,
                             *(c.normal_force_n for c in obs.contacts)])
            return np.array(rows)

        first = run()
        assert first[-1, 13] == pytest.approx(0.3)  # the water was poured (0.2 kg cup + 0.1 kg)
        for _ in range(30):
            robot.step(RobotCommand(pose=grasp + [0.02, 0.0, 0.03, 0.0, 0.0, 0.0], open_width_m=0.08))
        robot.apply_load(NO_LOAD)
        robot.restore(snap)
        np.testing.assert_array_equal(run(), first)
        robot.restore(snap)  # as often as asked
        np.testing.assert_array_equal(run(), first)
        robot.release(snap)
        robot.release(snap)  # twice is fine
        with pytest.raises(DataError, match="not released"):
            robot.restore(snap)
        kept = robot.snapshot()
        robot.reset(cup_task(), seed=0)
        with pytest.raises(DataError, match="snapshot of this robot's current scene"):
            robot.restore(kept)  # another scene's


# ---------------------------------------------------------------------------------------- physics
GRID = [(0.1, 0.4), (0.1, 1.0), (0.4, 0.4), (0.4, 1.0), (0.25, 0.7)]  # 3x3 corners and centre


@pytest.mark.parametrize("mass_kg, mu", GRID)
def test_slip_threshold_is_the_coulomb_limit_within_5_percent(mass_kg, mu):
    """Held at 1.05·m·g/(2μ) the cup lifts without slipping; at 0.95· it stays on the table."""
    task = cup_task(mass_kg, mu)
    limit = min_grip_force_n(mass_kg, mu)
    with make(start="around") as robot:
        hold = robot.grasp_and_lift(task, 0, grip_force_n=1.05 * limit, lift_height_m=0.03, lift_s=1.0,
                                    settle_s=0.3, hold_s=0.5)
        drop = robot.grasp_and_lift(task, 0, grip_force_n=0.95 * limit, lift_height_m=0.03, lift_s=1.0,
                                    settle_s=0.3, hold_s=0.5)
    assert hold.lifted and hold.liftoff_t_s is not None
    assert abs(hold.slip_before_liftoff_mm) < 1.0  # reported apart from the hold
    assert abs(hold.slip_after_liftoff_mm) < 1.0
    assert np.mean(hold.normal_true_n[-20:]) == pytest.approx(1.05 * limit, rel=0.02)
    assert not drop.lifted and drop.liftoff_t_s is None
    assert drop.cup_z_m.max() - drop.cup_z_m[0] < 0.002
    assert drop.relative_drop_mm[-1] > 20.0  # the fingers slid up the cup


def test_water_makes_the_held_cup_slip_at_the_predicted_mass():
    """Constant grip F: the cup slips once (m0 + water)·g/(2μ) passes F, within 5 % of that water mass."""
    m0, mu, grip = 0.2, 0.7, 2.5
    task = cup_task(m0, mu, dict(mass_kg=0.3, start_s=0.5, duration_s=2.0, impact_n=0.0))
    with make(start="around") as robot:
        log = robot.grasp_and_lift(task, 0, grip_force_n=grip, lift_s=0.5, settle_s=0.3, hold_s=3.0)
    pour_start = log.liftoff_t_s + 0.5
    after = log.t_s > pour_start
    onset = np.flatnonzero(after & (log.slip_velocity_m_s > 5e-4))[0]
    assert log.relative_drop_mm[onset - 1] - log.relative_drop_mm[np.flatnonzero(after)[0]] < 0.1
    held_n = log.normal_true_n[onset - 5:onset].mean()
    predicted_water_kg = 2 * mu * held_n / G_M_S2 - m0
    water_kg = log.object_mass_kg[onset] - m0
    assert water_kg == pytest.approx(predicted_water_kg, rel=0.05)
    assert log.dropped


def test_raising_the_grip_in_time_stops_the_slip():
    m0, mu = 0.2, 0.7
    task = cup_task(m0, mu, dict(mass_kg=0.3, start_s=0.5, duration_s=2.0, impact_n=0.3))
    state = {"grip": 2.5, "since_s": None}

    def reflex(obs):  # raise the grip by 30 % 80 ms after slip is felt (humans: 74 ± 9 ms)
        if obs.slip_velocity_m_s > 1e-3 and state["since_s"] is None:
            state["since_s"] = obs.t_s
        if state["since_s"] is not None and obs.t_s - state["since_s"] >= 0.08:
            state["grip"] *= 1.3
            state["since_s"] = None
        return state["grip"]

    with make(start="around") as robot:
        log = robot.grasp_and_lift(task, 0, grip_force_n=reflex, lift_s=0.5, settle_s=0.3, hold_s=3.0)
    assert log.lifted and not log.dropped
    assert 0.0 < log.slip_after_liftoff_mm < 10.0
    final_water = log.object_mass_kg[-1] - m0
    assert final_water == pytest.approx(0.3)
    assert log.normal_true_n[-1].mean() > min_grip_force_n(m0 + final_water, mu)


def test_pour_impact_pushes_the_cup_down():
    task = cup_task(0.2, 0.7, dict(mass_kg=0.05, start_s=0.3, duration_s=0.5, impact_n=1.0, jitter=0.0))
    with make(start="around") as robot:
        log = robot.grasp_and_lift(task, 0, grip_force_n=6.0, lift_s=0.4, settle_s=0.2, hold_s=1.2)
    t_hold = log.t_s - log.liftoff_t_s
    before = log.tangential_n[(t_hold > 0.15) & (t_hold < 0.28)].sum(axis=1).mean()
    at_impact = log.tangential_n[(t_hold > 0.31) & (t_hold < 0.36)].sum(axis=1).mean()
    # the friction carries the cup's weight plus the stream's push (about 1 N at first impact)
    assert at_impact - before == pytest.approx(1.0, abs=0.35)


def test_grip_force_step_settles_fast_without_overshoot():
    """2 N -> 6 N with actuator lag, sensor noise and the 50 Hz loop (defaults): within 5 % in 0.25 s."""
    task = cup_task()
    with make(start="around") as robot:
        robot.reset(task, seed=0)
        grasp = robot.grasp_pose()
        for _ in range(80):
            robot.step(RobotCommand(pose=grasp, grip_force_n=2.0))
        assert np.mean([c.normal_force_n for c in robot.true_contacts]) == pytest.approx(2.0, abs=0.05)
        true, measured = [], []
        for _ in range(100):
            obs = robot.step(RobotCommand(pose=grasp, grip_force_n=6.0))
            true.append(np.mean([c.normal_force_n for c in robot.true_contacts]))
            measured.append(obs.grip_force_n)
    true, t = np.array(true), 0.01 * np.arange(1, 101)
    outside = np.abs(true - 6.0) > 0.05 * 4.0
    settle_s = t[np.flatnonzero(outside)[-1]] if outside.any() else 0.0
    assert settle_s <= 0.25
    assert (true.max() - 6.0) / 4.0 <= 0.05
    assert np.sqrt(np.mean((true[50:] - 6.0) ** 2)) <= 0.1
    assert np.sqrt(np.mean((np.array(measured[50:]) - 6.0) ** 2)) <= 0.15  # what the sensor says, noise included


def test_grip_force_limit_is_never_exceeded_and_is_reported():
    with make(start="around", grip_force_limit_n=8.0) as robot:
        robot.reset(cup_task(), seed=0)
        grasp = robot.grasp_pose()
        for _ in range(60):
            obs = robot.step(RobotCommand(pose=grasp, grip_force_n=2.0))
        assert not obs.force_limited and obs.force_limit_hits == 0
        peak, cmds = 0.0, []
        for _ in range(100):
            obs = robot.step(RobotCommand(pose=grasp, grip_force_n=30.0))
            peak = max(peak, *(c.normal_force_n for c in robot.true_contacts))
            cmds.append(obs.grip_force_cmd_n)
            assert obs.force_limited
        assert max(cmds) <= 8.0 and peak <= 8.0 * 1.01
        assert peak > 7.5 and obs.force_limit_hits == 100


def test_tick_mean_reading_agrees_with_the_last_step_in_a_steady_hold():
    from robots import bullet_scene as bs

    reads = {}
    for mode in ("tick_mean", "last_step"):
        with make(start="around", force_reading=mode, force_noise_n=0.0) as robot:
            log = robot.grasp_and_lift(cup_task(), 0, grip_force_n=3.0, lift_s=0.3, settle_s=0.2, hold_s=0.3)
            reads[mode] = log.normal_n[-10:].mean()
            if mode == "tick_mean":  # the per-step reader and the sensing pass see the same contact
                sc = robot.scene
                hand = p.getLinkState(sc.robot, bs.EE_LINK, physicsClientId=sc.cid)[5]
                step = bs.finger_forces(sc, p.getMatrixFromQuaternion(hand))
                np.testing.assert_allclose(step, robot.sense().force_n, atol=1e-9)
    assert reads["tick_mean"] == pytest.approx(3.0, rel=0.02)
    assert reads["tick_mean"] == pytest.approx(reads["last_step"], rel=0.01)


@pytest.mark.parametrize("offset_m", [0.004, -0.004])
def test_a_cup_off_centre_is_not_shoved_into_the_far_finger(offset_m):
    # the finger that touches first waits (velocity-limited) for the other instead of pushing the cup
    # across the table at the full grip force: that impact read 3.5x the command (10.4 N at 3 N)
    with make(start="around") as robot:
        robot.reset(cup_task(mass_kg=0.1), seed=0)
        sc = robot.scene
        cid = sc.cid
        pos, orn = p.getBasePositionAndOrientation(sc.cup, physicsClientId=cid)
        p.resetBasePositionAndOrientation(sc.cup, [pos[0], pos[1] + offset_m, pos[2]], orn, physicsClientId=cid)
        grasp = robot.grasp_pose()
        peak = 0.0
        for _ in range(60):
            obs = robot.step(RobotCommand(pose=grasp, grip_force_n=3.0))
            peak = max(peak, *(c.normal_force_n for c in robot.true_contacts))
        assert all(c.in_contact for c in robot.true_contacts)
        assert peak <= 1.3 * 3.0, peak  # the fingers' own impact at closing speed: about +20 %
        assert abs(obs.object_pose[1] - (pos[1] + offset_m)) < 0.006


def test_one_lightly_damped_ik_iteration_tracks_a_move_as_five_default_ones():
    """``ik_iterations=1 ik_damping=0.06`` (bench/sim.py's cheaper solve) follows a slow move of the held cup
    as closely as the default five iterations at PyBullet's own damping; one iteration at PyBullet's damping
    lags about twice as far, so the damping must reach the solver."""
    from robots.control import min_jerk

    def tracking_error_mm(**ik):
        with make(start="around", **ik) as robot:
            robot.reset(cup_task(), seed=0)
            grasp = robot.grasp_pose()
            for _ in range(40):
                obs = robot.step(RobotCommand(pose=grasp, grip_force_n=3.0))
            err = []
            for pos in min_jerk(grasp[:3], grasp[:3] + [0.0, 0.06, 0.04], 80):
                obs = robot.step(RobotCommand(pose=np.r_[pos, grasp[3:]], grip_force_n=3.0))
                err.append(np.linalg.norm(obs.ee_pose[:3] - pos) * 1e3)
            return float(np.mean(err))

    default, light, undamped = (tracking_error_mm(), tracking_error_mm(ik_iterations=1, ik_damping=0.06),
                                tracking_error_mm(ik_iterations=1))
    assert light <= 1.1 * default
    assert undamped > 1.3 * default


def test_a_held_target_is_solved_until_its_solutions_settle_then_held_without_ik(monkeypatch):
    """Holding the lifted cup at an unchanged pose (at 240 Hz, where the hand stays more than 50 um off it): the
    IK runs again only until one solve moves no joint target by more than ``ik_settle_rad`` and brings the hand
    no closer; the hand then holds as closely, and with the same grip, as with a solve every tick
    (``ik_settle_rad=0``), whose solutions only wander a few micro-radians along the arm's redundancy."""
    def hold(**ik):
        with make(start="around", physics_hz=240.0, **ik) as robot:
            task = TaskConfig(object=ObjectConfig(mass_kg=0.3, lateral_friction=0.7))
            assert robot.grasp_and_lift(task, 0, grip_force_n=4.0, lift_height_m=0.05, lift_s=0.5, settle_s=0.3,
                                        hold_s=0.3).lifted
            top = robot.grasp_pose() + np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
            solves, solve, tick = [], p.calculateInverseKinematics, [0]

            def counted(*args, **kwargs):
                solves.append(tick[0])
                return solve(*args, **kwargs)

            monkeypatch.setattr(p, "calculateInverseKinematics", counted)
            for tick[0] in range(60):
                obs = robot.step(RobotCommand(pose=top, grip_force_n=4.0))
            monkeypatch.undo()
            return solves, np.linalg.norm(obs.ee_pose[:3] - top[:3]), obs.grip_force_n

    settled, every = hold(), hold(ik_settle_rad=0.0)
    assert len(every[0]) == 60  # the hand sits > 50 um off: without settling, a solve every tick
    assert 0 < len(settled[0]) < 40 and settled[0] == list(range(len(settled[0])))  # solved until settled, then held
    assert settled[1] < every[1] + 5e-6 and settled[1] < 2e-4  # m
    assert settled[2] == pytest.approx(every[2], abs=0.3)  # N


def test_pictures_show_the_arm_as_the_physics_moves_it_though_the_physics_loads_no_meshes():
    """The physics client (headless) loads none of the arm's visual meshes (what it lists are the collision
    meshes); the camera's mirror follows the arm and the cup, rendering changes nothing in the simulation, and
    closing the robot closes the mirror too."""
    def connected() -> set[int]:  # the physics clients open in this process
        return {k for k in range(64) if p.getConnectionInfo(physicsClientId=k)["isConnected"]}

    def run(render: bool):
        before = connected()
        with make(start="around") as robot:
            robot.reset(cup_task(), seed=0)
            shapes = p.getVisualShapeData(robot.scene.robot, physicsClientId=robot.scene.cid)
            assert shapes and all(b"/meshes/collision/" in shape[4] for shape in shapes if shape[4])
            up = robot.grasp_pose() + np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
            first = robot.render(160, 120) if render else None
            for _ in range(60):
                obs = robot.step(RobotCommand(pose=up, open_width_m=0.08))
                if render:
                    last = robot.render(160, 120)
            opened = connected() - before
        assert len(opened) == (2 if render else 1)  # the physics, and the camera's mirror once it renders
        assert not opened & connected()  # closing the robot closed both
        if render:
            moved = np.abs(first.astype(int) - last.astype(int)).sum(axis=2) > 60
            assert 0.01 < moved.mean() < 0.5 and first.shape == (120, 160, 3) and first.dtype == np.uint8
        return obs

    filmed, plain = run(True), run(False)
    np.testing.assert_array_equal(filmed.ee_pose, plain.ee_pose)
    np.testing.assert_array_equal(filmed.object_pose, plain.object_pose)


def test_hybrid_control_presses_with_the_desired_force_and_holds_position():
    """Gripper z force-controlled (5 N down on the table), x, y and orientation position-controlled."""
    from robots.control import min_jerk

    with make(start="around") as robot:
        obs = robot.reset(cup_task(), seed=0)
        side = robot.grasp_pose()
        side[1] += 0.15
        side[2] = 0.0095  # closed fingertips 2 mm above the table
        up, above = obs.ee_pose + [0, 0, 0.1, 0, 0, 0], side + [0, 0, 0.1, 0, 0, 0]
        open_ = obs.finger_width_m  # up clear of the cup, across, then down with the fingers closed
        for goal, width in ((up, open_), (above, open_), (side, 0.0)):
            for pos in min_jerk(obs.ee_pose[:3], goal[:3], 80):
                obs = robot.step(RobotCommand(pose=np.r_[pos, side[3:]], open_width_m=width))
        sel, wrench = np.array([0, 0, 1, 0, 0, 0.0]), np.array([0, 0, 5.0, 0, 0, 0])
        for _ in range(250):
            obs = robot.step(RobotCommand(pose=side, open_width_m=0.0, force_selection=sel, wrench_n=wrench))
        measured = robot.gripper_wrench
    assert measured[2] == pytest.approx(5.0, rel=0.05)
    assert np.linalg.norm(obs.ee_pose[:2] - side[:2]) < 5e-4
    assert obs.ee_pose[2] < side[2]  # it moved down along the force-controlled direction


def test_1khz_force_samples():
    with make(start="around", physics_hz=1000.0, sensor_1khz=True) as robot:
        robot.reset(cup_task(), seed=0)
        grasp = robot.grasp_pose()
        for _ in range(60):
            obs = robot.step(RobotCommand(pose=grasp, grip_force_n=3.0))
    assert obs.force_samples_n.shape == (10, 2, 3)
    np.testing.assert_allclose(np.diff(obs.force_samples_t_s), 1e-3)
    assert obs.force_samples_t_s[-1] == pytest.approx(obs.t_s)
    assert obs.force_samples_n[:, :, 0].mean() == pytest.approx(3.0, abs=0.15)


def test_pick_and_place_tick_by_tick():
    """Lin et al.'s task through step() alone: reach, descend, grasp, lift, carry, place, release."""
    from robots.control import min_jerk

    task = cup_task(0.2, 0.7)
    with make() as robot:
        obs = robot.reset(task, seed=0)
        grasp = robot.grasp_pose()
        place = grasp + np.array([-0.1, 0.15, 0, 0, 0, 0])
        width = obs.finger_width_m

        def go(goal, seconds, **kw):
            nonlocal obs
            for pos in min_jerk(obs.ee_pose[:3], goal[:3], int(seconds * 100)):
                obs = robot.step(RobotCommand(pose=np.r_[pos, goal[3:]], **kw))

        go(grasp, 1.0, open_width_m=width)
        for _ in range(50):
            obs = robot.step(RobotCommand(pose=grasp, grip_force_n=4.0))
        assert all(c.in_contact for c in obs.contacts)
        go(grasp + [0, 0, 0.08, 0, 0, 0], 1.0, grip_force_n=4.0)
        assert obs.object_lifted
        go(place + [0, 0, 0.08, 0, 0, 0], 1.5, grip_force_n=4.0)
        go(place, 1.0, grip_force_n=4.0)
        for _ in range(50):
            obs = robot.step(RobotCommand(pose=place, open_width_m=width))
        go(place + [0, 0, 0.1, 0, 0, 0], 0.8, open_width_m=width)
    np.testing.assert_allclose(obs.object_pose[:2], place[:2], atol=0.01)
    assert obs.object_pose[2] == pytest.approx(task.object.height_m / 2, abs=0.003)
    assert not any(c.in_contact for c in obs.contacts)


@pytest.mark.parametrize("hand_hz", [50.0, 100.0])
def test_grip_lag_compensation_follows_a_step_faster_without_overshoot(hand_hz):
    """2 N -> 6 N with the actuator lag inverted: within 5 % after 0.05 s (0.25 s allowed without), <= 5 % overshoot."""
    with make(start="around", grip_lag_compensation=True, hand_hz=hand_hz) as robot:
        robot.reset(cup_task(), seed=0)
        grasp = robot.grasp_pose()
        for _ in range(80):
            robot.step(RobotCommand(pose=grasp, grip_force_n=2.0))
        true = []
        for _ in range(50):
            robot.step(RobotCommand(pose=grasp, grip_force_n=6.0))
            true.append(np.mean([c.normal_force_n for c in robot.true_contacts]))
    true = np.array(true)
    assert np.all(np.abs(true[5:] - 6.0) <= 0.05 * 4.0)
    assert (true.max() - 6.0) / 4.0 <= 0.05
