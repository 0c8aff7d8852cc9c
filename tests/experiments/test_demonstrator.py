"""The simulated demonstrator and the demonstrator-to-robot frame mapping."""

import numpy as np
import pytest

from forcelfd.experiments.demonstrator import PHASES, DemonstratorConfig, min_jerk, perform, track_poses
from forcelfd.experiments.frames import demo_to_robot, rot_z, soft_floor
from forcelfd.task import ObjectConfig, TaskConfig
from forcelfd.types import Trajectory


@pytest.mark.parametrize("mass, mu", [(0.2, 0.7), (0.4, 0.4), (0.1, 1.0)])
def test_grip_respects_its_safety_margin_while_loaded(mass, mu):
    task = TaskConfig(object=ObjectConfig(mass_kg=mass, lateral_friction=mu))
    cfg = DemonstratorConfig()
    for seed in range(3):
        d = perform(task, cfg, np.random.default_rng(seed))
        loaded = d.slip_limit_n > 0.02 * d.slip_limit_n.max()
        ratio = d.force_n[:, loaded, 0] / d.slip_limit_n[loaded]
        # per-finger asymmetry (3 % sd) and tremor may eat a little of the margin, never all of it
        assert ratio.min() >= 1.0 + cfg.margin_min - 0.1
        assert cfg.margin_min <= d.margin <= 1.0


def test_grip_rises_before_load_and_is_released_after_placing():
    d = perform(TaskConfig(), DemonstratorConfig(), np.random.default_rng(0))
    grip, load = d.force_n[0, :, 0], d.load_n
    first_grip = d.t_s[np.argmax(grip > 0.3)]
    first_load = d.t_s[np.argmax(load > 0.05)]
    assert first_grip < first_load - 0.1
    release = d.phase == PHASES.index("release")
    assert grip[release][-1] < 0.05 and grip[d.phase == PHASES.index("reach")].max() == 0.0
    lift_z = d.pose[0, d.phase == PHASES.index("transport"), 2]
    assert lift_z.mean() > 0.12  # carried about lift_height above the grasp height


def test_trials_vary_but_are_reproducible():
    task, cfg = TaskConfig(), DemonstratorConfig()
    a = perform(task, cfg, np.random.default_rng(1))
    b = perform(task, cfg, np.random.default_rng(1))
    c = perform(task, cfg, np.random.default_rng(2))
    np.testing.assert_array_equal(a.force_n, b.force_n)
    assert a.t_s.size != c.t_s.size or not np.allclose(a.pose, c.pose)


def test_min_jerk_hits_knots_with_zero_velocity():
    knots = np.array([0.0, 1.0, 3.0])
    values = np.array([[0.0], [1.0], [-1.0]])
    t = np.linspace(0, 3, 3001)
    x = min_jerk(t, knots, values)[:, 0]
    np.testing.assert_allclose(x[[0, 1000, 3000]], [0.0, 1.0, -1.0], atol=1e-12)
    v = np.gradient(x, t)
    assert abs(v[1000]) < 1e-2 and abs(v[0]) < 1e-2


def test_tracking_noise_averages_over_cameras():
    d = perform(TaskConfig(), DemonstratorConfig(), np.random.default_rng(0))
    frames = np.arange(0.0, d.t_s[-1], 1 / 30)
    truth = track_poses(frames, d, np.random.default_rng(0), position_sd_m=0.0, angle_sd_rad=0.0)
    noisy = track_poses(frames, d, np.random.default_rng(0), n_cameras=2, position_sd_m=0.002)
    assert truth.shape == (2, frames.size, 6)
    assert np.std(noisy[..., :3] - truth[..., :3]) == pytest.approx(0.002 / np.sqrt(2), rel=0.1)


def test_frame_mapping_on_known_poses():
    t = np.array([0.0, 1.0, 2.0])
    pose = np.zeros((3, 6))
    pose[:, :3] = [[0.0, 0.0, 0.05], [0.1, 0.0, 0.15], [0.1, 0.02, 0.05]]
    pose[:, 5] = [0.2, 0.3, 0.2]
    force = np.array([[0.0, 0, 0], [2.0, 0.5, 0], [0.0, 0, 0]])
    cov = np.zeros((3, 6, 6))
    cov[:, 0, 0] = 1e-4
    tr = Trajectory(t, pose, force, cov, None)
    out = demo_to_robot(tr, cup_base_m=[0.5, -0.1, 0.62], gripper_rpy_rad=[np.pi, 0.0, 0.0],
                        frame_yaw_rad=np.pi / 2)
    # demo +x (carry direction) maps to robot +y under a 90 degree frame yaw
    np.testing.assert_allclose(out.pose[1, :3], [0.5, 0.0, 0.77], atol=1e-12)
    np.testing.assert_allclose(out.pose[2, :3], [0.48, 0.0, 0.67], atol=1e-12)
    np.testing.assert_allclose(out.pose[:, 3], np.pi)
    np.testing.assert_allclose(out.pose[:, 5], [np.pi / 2, np.pi / 2 + 0.1, np.pi / 2], atol=1e-12)
    np.testing.assert_array_equal(out.force_n, force)
    np.testing.assert_allclose(out.pose_cov[0, 1, 1], 1e-4)  # x variance became y variance
    np.testing.assert_allclose(rot_z(0.3) @ rot_z(-0.3), np.eye(3), atol=1e-15)


def test_soft_floor_is_smooth_monotone_and_above_the_floor():
    z = np.linspace(-0.05, 0.05, 2001)
    f = soft_floor(z, 0.0, 0.005)
    assert np.all(f > 0.0) and np.all(np.diff(f) > 0)
    np.testing.assert_array_equal(f[z >= 0.005], z[z >= 0.005])
    slope = np.gradient(f, z)
    assert np.max(np.abs(np.diff(slope))) < 0.01  # no kink at the band's edge
    np.testing.assert_array_equal(soft_floor(z, 0.0, 0.0), np.maximum(z, 0.0))
