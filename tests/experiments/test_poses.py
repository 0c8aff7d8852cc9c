"""Poses in the task: the cup where task.object stands, the target task.place, demonstrations at several poses."""

import math

import numpy as np
import pytest

from forcelfd import io, registry
from forcelfd.errors import ConfigError
from forcelfd.experiments.demonstrator import DemonstratorConfig, perform
from forcelfd.experiments.pickplace import mean_frames
from forcelfd.learner import demo_frames
from forcelfd.task import task_from_config
from helpers import config_runner

# the demonstrations measured by the thin-film sensor, the cheaper force source (no camera to calibrate or image): the
# frames and the generalisation do not depend on it (the nail camera's pickplace: tests/experiments/test_pickplace.py)
SMALL = ["+experiment=pickplace", "sensor=flexiforce"]


# --- the task's poses -------------------------------------------------------------------------------


def test_the_default_target_is_the_demonstrated_carry_from_where_the_object_stands():
    task = task_from_config({})
    xy, yaw = task.place_pose(0.15)
    assert task.object.xy_m == [0.5, 0.0] and np.allclose(xy, [0.65, 0.0]) and yaw == 0.0
    turned = task_from_config({"object": {"xy_m": [0.45, 0.08], "yaw_rad": 0.5}})
    xy, yaw = turned.place_pose(0.1)
    assert np.allclose(xy, [0.45 + 0.1 * math.cos(0.5), 0.08 + 0.1 * math.sin(0.5)]) and yaw == 0.5
    given = task_from_config({"place": {"xy_m": [0.6, -0.05], "yaw_rad": -0.2}})
    xy, yaw = given.place_pose(0.15)
    assert np.allclose(xy, [0.6, -0.05]) and yaw == -0.2


@pytest.mark.parametrize("node, needle", [
    ({"object": {"xy_m": [0.5]}}, "task.object.xy_m: expected [x, y]"),
    ({"object": {"xy_m": [1.5, 0.0]}}, "task.object.xy_m: got [1.5, 0.0] m, expected a value in [-1, 1] m"),
    ({"object": {"yaw_rad": 4.0}}, "task.object.yaw_rad: got 4.0 rad"),
    ({"place": {"xy_m": [0.6, 0.0, 0.1]}}, "task.place.xy_m: expected [x, y]"),
    ({"place": {"yaw_rad": "left"}}, "task.place.yaw_rad: got 'left'"),
])
def test_bad_task_poses_fail_naming_the_key(node, needle):
    with pytest.raises(ConfigError) as info:
        task_from_config(node)
    assert needle in str(info.value)


def test_the_panda_says_which_poses_it_reaches():
    robot = registry.build("robot", {"name": "panda"}, path="robot")
    robot.check_reach([0.5, 0.0], 0.0, key="task.object.xy_m")
    robot.check_reach([0.75, 0.0], 1.0, key="task.object.xy_m")
    for xy, yaw, needle in [([0.9, 0.0], 0.0, "task.object.xy_m: got [0.9, 0] m (0.900 m from the base"),
                            ([0.2, 0.0], 0.0, "0.35-0.75 m of its base"),
                            ([0.3, 0.5], 0.0, "bearing 59 deg"),
                            ([0.5, 0.0], 1.5, "task.object.yaw_rad: got 1.5 rad")]:
        with pytest.raises(ConfigError) as info:
            robot.check_reach(xy, yaw, key="task.object.xy_m")
        assert needle in str(info.value), str(info.value)
    with pytest.raises(ConfigError, match="robot.cup_xy_m: got .*set task.object.xy_m"):
        registry.build("robot", {"name": "panda", "cup_xy_m": [0.4, 0.0]}, path="robot")


def test_the_robot_puts_its_cup_where_the_task_says():
    task = task_from_config({"object": {"xy_m": [0.45, 0.08]}})
    with registry.build("robot", {"name": "panda"}, path="robot") as robot:
        obs = robot.reset(task, seed=0)
        assert np.allclose(obs.object_pose[:2], [0.45, 0.08], atol=1e-3)
        assert np.allclose(robot.grasp_pose()[:2], [0.45, 0.08], atol=1e-3)
        with pytest.raises(ConfigError, match="task.object.xy_m: got"):
            robot.reset(task_from_config({"object": {"xy_m": [0.1, 0.0]}}), seed=0)


# --- the demonstrator at several poses ----------------------------------------------------------------


def test_the_hand_follows_the_object_and_carries_it_to_the_place():
    task, cfg = task_from_config({}), DemonstratorConfig()
    home = perform(task, cfg, np.random.default_rng(4))
    moved = perform(task, cfg, np.random.default_rng(4), object_pose=(0.5, 0.0, 0.0), place_pose=(0.65, 0.0, 0.0))
    # the same trial, shifted onto the object: the random draws do not depend on the poses
    assert np.allclose(moved.pose[:, :, 0] - 0.5, home.pose[:, :, 0], atol=1e-12)
    assert np.allclose(moved.pose[:, :, 1:], home.pose[:, :, 1:], atol=1e-12)
    assert np.array_equal(moved.force_n, home.force_n)
    obj, place = (0.42, 0.1, 0.6), (0.62, -0.05, 0.3)
    turned = perform(task, cfg, np.random.default_rng(4), object_pose=obj, place_pose=place)
    mid = turned.pose[:, :, :3].mean(axis=0)
    grasp = int(np.argmax(turned.phase == 1))  # the hand closes on the object where it stands
    release = int(np.argmax(turned.phase == 5))
    assert np.linalg.norm(mid[grasp, :2] - obj[:2]) < 0.02
    assert np.linalg.norm(mid[release, :2] - place[:2]) < 0.02
    across = turned.pose[0, grasp, :2] - turned.pose[1, grasp, :2]  # index minus thumb: the object's y axis
    assert abs(math.atan2(-across[0], across[1]) - obj[2]) < 0.01
    assert abs(turned.pose[0, grasp, 5] - obj[2]) < 0.05 and abs(turned.pose[0, release, 5] - place[2]) < 0.2


def _exp(**over):
    return registry.build("experiment", {"name": "pickplace", **over}, path="experiment")


def test_demonstration_poses_are_seeded_and_spread_within_the_radius():
    one = _exp(n_demos=6)
    poses = one.demo_poses(np.random.default_rng(0))
    assert all(np.allclose(p["object"].position_m, [0.5, 0.0, 0.0]) and np.allclose(p["place"].position_m,
                                                                                     [0.65, 0.0, 0.0])
               for p in poses)
    spread = _exp(n_demos=6, demo_spread_m=0.08)
    a = spread.demo_poses(np.random.default_rng(0))
    b = spread.demo_poses(np.random.default_rng(0))
    c = spread.demo_poses(np.random.default_rng(1))
    objects = np.array([p["object"].position_m for p in a])
    places = np.array([p["place"].position_m for p in a])
    assert np.array_equal(objects, [p["object"].position_m for p in b])  # seeded
    assert not np.allclose(objects, [p["object"].position_m for p in c])
    assert len({tuple(np.round(o, 6)) for o in objects}) == 6  # every demonstration elsewhere
    assert np.all(np.linalg.norm(objects[:, :2] - [0.5, 0.0], axis=1) <= 0.08 + 1e-12)
    assert np.all(np.linalg.norm(places[:, :2] - [0.65, 0.0], axis=1) <= 0.08 + 1e-12)
    assert np.allclose(mean_frames_of(a)["object"].position_m[:2], objects[:, :2].mean(0))


def mean_frames_of(poses):
    from forcelfd.types import Demonstration, DemonstrationSet

    demos = [Demonstration(np.linspace(0, 1, 10), np.zeros((2, 10, 6)), np.zeros((2, 10, 3)),
                           meta={"frames": {n: f.to_meta() for n, f in p.items()}}) for p in poses]
    return mean_frames(DemonstrationSet(tuple(demos)))


def test_the_task_frames_are_the_robots_poses_in_the_demonstrators_coordinates():
    task = task_from_config({"object": {"xy_m": [0.45, 0.08], "yaw_rad": 0.2}, "place": {"xy_m": [0.6, -0.05]}})
    frames = _exp().task_frames(task)
    assert np.allclose(frames["object"].position_m, [0.45, 0.08, 0.0]) and frames["object"].yaw_rad == 0.2
    assert np.allclose(frames["place"].position_m, [0.6, -0.05, 0.0]) and frames["place"].yaw_rad == 0.2
    turned = _exp(frame_yaw_rad=math.pi / 2).task_frames(task)  # the demonstrator's table turned by 90 deg
    assert np.allclose(turned["object"].position_m, [0.08, -0.45, 0.0])
    assert math.isclose(turned["object"].yaw_rad, 0.2 - math.pi / 2)


def test_a_spread_beyond_the_robots_reach_stops_before_any_stage():
    robot = registry.build("robot", {"name": "panda"}, path="robot")
    with pytest.raises(ConfigError, match=r"experiment.demo_spread_m = 0.2 m around experiment.demo_object_xy_m: got"):
        _exp(demo_spread_m=0.2).check_reach(robot, task_from_config({}))
    with pytest.raises(ConfigError, match=r"experiment.demo_spread_m = 0.15 m around its target: got \[0.8, 0\] m"):
        _exp(demo_spread_m=0.15).check_reach(robot, task_from_config({}))
    with pytest.raises(ConfigError, match="task.place.xy_m: got"):
        _exp().check_reach(robot, task_from_config({"place": {"xy_m": [0.2, 0.0]}}))
    with pytest.raises(ConfigError, match=r"task.place.xy_m \(null: task.object.xy_m \+ the demonstrated carry"):
        _exp().check_reach(robot, task_from_config({"object": {"xy_m": [0.7, 0.0]}}))


# --- end to end ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return config_runner(tmp_path_factory, SMALL)


MOVED = ["experiment.n_demos=6", "experiment.demo_spread_m=0.08", "task.object.xy_m=[0.45,0.08]",
         "task.place.xy_m=[0.6,-0.05]"]


@pytest.mark.slow
def test_tp_gmm_picks_the_cup_where_it_stands_and_sets_it_down_at_the_new_target(run):
    m, out = run(["learner=tp_gmm", *MOVED], "tp")
    assert m["lifted"] and m["placed"] and m["success"], m.get("message")
    assert m["place_error_m"] < 0.02 and m["place_target_xy_m"] == [0.6, -0.05]
    assert (out / "figures" / "tp_gmm_frames.png").is_file()
    demos = io.load(out / "data" / "demonstrations.npz", "demonstration_set")
    frames = [demo_frames(d.meta) for d in demos]
    objects = np.array([f["object"].position_m for f in frames])
    assert len(frames) == 6 and {"object", "place"} <= set(frames[0])
    assert np.all(np.linalg.norm(objects[:, :2] - [0.5, 0.0], axis=1) <= 0.08) and np.ptp(objects[:, 0]) > 0.01
    # the demonstrator's hand went where each demonstration's object stood
    for d, f in zip(demos, frames):
        mid = d.pose[:, :, :2].mean(axis=0)
        assert np.min(np.linalg.norm(mid - f["object"].position_m[:2], axis=1)) < 0.01
    traj = io.load(out / "data" / "trajectory_robot_frame.npz", "trajectory")
    assert np.allclose(traj.meta["frames"]["object"]["position_m"], [0.45, 0.08, 0.0])


@pytest.mark.slow
def test_the_world_frame_model_replays_the_demonstrated_poses_and_misses_a_moved_target(run):
    m, _ = run(["experiment.figures=false", "experiment.n_demos=2", "task.place.xy_m=[0.62,0.06]"], "gmm")
    # gmm_gmr carries the cup where it was demonstrated (0.65, 0): judged at the task's target it misses
    assert m["lifted"] and not m["placed"] and m["place_target_xy_m"] == [0.62, 0.06]
    assert 0.05 < m["place_error_m"] < 0.09
    assert "task.place [0.620, 0.060] m" in m["message"]
