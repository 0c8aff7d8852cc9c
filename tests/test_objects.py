"""The task's objects (conf/task/: cup, bottle, box): each YAML composes and validates, bad values fail naming
the key, the crush limit of a fragile object, and reduced runs of every experiment on them."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hydra.errors import HydraException

from forcelfd.errors import ConfigError
from forcelfd.runner import run_experiment
from forcelfd.task import ObjectConfig, TaskConfig, task_from_config
from helpers import PICKPLACE_SMALL

OBJECTS = ("cup", "bottle", "box")


@pytest.mark.parametrize("name", OBJECTS)
def test_each_object_yaml_composes_validates_and_lists_every_key(compose, name):
    cfg = compose([f"task={name}"])
    task = task_from_config(cfg.task)
    assert task.object.name == name and task.name == name
    # every key of the object section is in the YAML (with its unit in a comment)
    assert set(cfg.task.object) == {f.name for f in ObjectConfig.__dataclass_fields__.values()}
    if name == "cup":  # today's cup, unchanged
        o = task.object
        assert (o.shape, o.mass_kg, o.radius_m, o.height_m, o.lateral_friction, o.crush_force_n) == \
            ("cylinder", 0.2, 0.03, 0.10, 0.7, None)


def test_the_objects_differ_as_described(compose):
    cup, bottle, box = (task_from_config(compose([f"task={n}"]).task) for n in OBJECTS)
    assert bottle.object.mass_kg > cup.object.mass_kg and bottle.object.radius_m < cup.object.radius_m
    assert box.object.shape == "box" and box.object.mass_kg < cup.object.mass_kg
    # a fixed 3 N grip crushes the box; the least force that holds it does not, with room for a margin
    assert box.min_grip_force_n() * 1.5 < box.object.crush_force_n < 3.0
    assert cup.object.crush_force_n is None and bottle.object.crush_force_n is None


@pytest.mark.parametrize("override, key", [
    ("task.object.radius_m=-0.01", "task.object.radius_m"),
    ("task.object.height_m=-0.1", "task.object.height_m"),
    ("task.object.depth_m=-0.05", "task.object.depth_m"),
    ("task.object.shape=sphere", "task.object.shape"),
    ("task.object.crush_force_n=-1", "task.object.crush_force_n"),
    ("task.object.crush_window_s=0", "task.object.crush_window_s"),
    ("task.object.depth_m=0.05", "task.object.depth_m"),  # a cylinder's depth is its diameter
])
def test_bad_object_values_fail_naming_the_key(compose, override, key):
    with pytest.raises(ConfigError, match="^" + re.escape(key) + ": "):
        task_from_config(compose([override]).task)


def test_an_unknown_shape_lists_the_shapes_and_an_unknown_object_the_objects(compose):
    with pytest.raises(ConfigError, match=r"task\.object\.shape: got 'sphere'.*'cylinder' \| 'box'"):
        task_from_config(compose(["task=box", "task.object.shape=sphere"]).task)
    with pytest.raises(ConfigError, match=r"task\.object\.shape: unknown shape 'cone'; choose from cylinder, box"):
        ObjectConfig(shape="cone")
    with pytest.raises(HydraException, match=r"task.*sphere") as info:
        compose(["task=sphere"])
    assert "box" in str(info.value) and "bottle" in str(info.value)  # Hydra lists the objects there are


def test_crush_needs_the_force_above_the_limit_for_the_whole_window():
    task = TaskConfig(object=ObjectConfig(crush_force_n=2.5, crush_window_s=0.1))
    t = np.arange(0.0, 1.0, 0.01)
    short = np.where((t > 0.305) & (t < 0.385), 3.0, 1.0)  # 8 ticks above: a transient
    assert task.crush_metrics(t, short) == {"crushed": False, "crush_t_s": None}
    long = np.where(t > 0.305, 3.0, 1.0)  # above from 0.31 s, the last tick below at 0.30 s
    m = task.crush_metrics(t, long)
    assert m["crushed"] is True and m["crush_t_s"] == pytest.approx(0.40)
    assert TaskConfig().crush_metrics(t, long)["crushed"] is False  # no crush limit: never crushed
    assert "task.object.crush_force_n = 2.5 N" in task.crush_message(m["crush_t_s"])


def test_the_hand_lifts_the_box_by_its_flat_faces(compose):
    from forcelfd import registry

    cfg = compose(["task=box"])
    for yaw in (0.0,):  # the scripted primitive grasps at the nominal orientation
        task = task_from_config(compose(["task=box", f"task.object.yaw_rad={yaw}"]).task)
        robot = registry.build("robot", cfg.robot, path="robot")
        with robot:
            log = robot.grasp_and_lift(task, 0, 2.0 * task.min_grip_force_n(), hold_s=0.5)
            obs = robot.step(robot_hold(robot, yaw))
        assert log.liftoff_t_s is not None and obs.object_lifted, yaw
        # both fingertips on the box, its two gripped faces 2 * radius_m apart; the box stays upright
        assert log.in_contact[-1].all()
        assert obs.finger_width_m == pytest.approx(2 * task.object.radius_m, abs=4e-3)
        assert np.hypot(obs.object_pose[3], obs.object_pose[4]) < 0.05


def robot_hold(robot, yaw):
    from forcelfd.robot import RobotCommand

    pose = np.asarray(robot.grasp_pose(), dtype=float)
    pose[2] += 0.05
    pose[5] += yaw
    return RobotCommand(pose=pose, grip_force_n=1.3)


@pytest.mark.slow
def test_pickplace_lifts_and_places_the_bottle(compose, tmp_path):
    # with the nail camera: the bottle's grip (above 4 N) is the heaviest it estimates end to end
    m = run_experiment(compose([*PICKPLACE_SMALL, "experiment.figures=false", "task=bottle"]), tmp_path,
                       progress=False)
    assert m["lifted"] and m["placed"] and m["success"], m.get("message")
    assert m["crushed"] is False and m["force_limit_hits"] == 0
    # the demonstrator gripped the heavier bottle with its own slip limit: m g / (2 mu) = 4.1 N and a margin
    assert 4.1 < m["peak_desired_grip_n"] < 4.1 * 1.6


@pytest.mark.slow
def test_cup_water_holds_the_box_without_crushing_it(compose, tmp_path):
    """Half the box's mass of water (0.1 kg, more than it weighs, can make the slip reflex squeeze past 2.5 N)."""
    m = run_experiment(compose(["+experiment=cup_water", "task=box", "experiment.max_trials=3", "task.duration_s=6",
                                "task.water.start_s=2", "task.water.mass_kg=0.04", "experiment.figures=false"]),
                       tmp_path, progress=False)
    assert m["lifted"] and not m["dropped"] and m["crushed"] is False and m["crush_t_s"] is None
    assert 1.0 <= m["hold_force_ratio"] <= 1.3, m


@pytest.mark.slow
def test_a_fixed_3_n_grip_crushes_the_box_in_the_compare_episode(compose, tmp_path):
    m = run_experiment(compose(["+experiment=compare", "experiment.cache_dir=null", "experiment.policy=fixed",
                                "experiment.condition=dry", "task=box", "task.duration_s=3",
                                "experiment.pickplace.n_demos=2", "sensor=flexiforce"]), tmp_path, progress=False)
    assert m["object"] == "box" and m["crushed"] is True and m["success"] is False
    assert m["crush_t_s"] is not None and "box was crushed" in m["message"] and "2.5 N" in m["message"]
    assert m["lifted"]  # 3 N holds it, it just breaks it


def test_the_gym_env_takes_an_object_and_ends_an_episode_that_crushes_it():
    pytest.importorskip("gymnasium")
    import forcelfd.gym as fgym

    env = fgym.CupGraspEnv(overrides=["task=box", "task.duration_s=3", "task.water.start_s=1",
                                      "task.water.duration_s=1"], mass_kg=None, lateral_friction=None, water_kg=0.0)
    try:
        obs, info = env.reset(seed=0)
        assert info["task"]["mass_kg"] == pytest.approx(0.08) and env.base_task.object.shape == "box"
        for _ in range(5):
            obs, reward, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
            assert not (terminated or truncated)
        for _ in range(200):  # squeeze: the grip climbs past the box's 2.5 N crush limit
            obs, reward, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
            if terminated or truncated:
                break
        assert terminated and info["outcome"] == "crushed" and info["episode"]["crushed"] is True
    finally:
        env.close()
