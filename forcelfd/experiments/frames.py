"""Mapping a learned trajectory from the demonstrator's frame to the robot's (Lin et al. II-D).

The demonstration is recorded on the demonstrator's table (table top z = 0); the robot
executes it in its world, the demonstrator's coordinates turned about the vertical and
offset by ``cup_base_m`` (``pickplace``: no horizontal offset, the tables share their
coordinates; heights anchored at the grasp). The fingertip midpoint becomes the gripper's
tool centre point, the demonstrated hand yaw (its change from the trajectory's start, plus
``start_yaw_rad``) is applied about the vertical on top of the gripper's nominal
orientation, and the thumb/index normal force becomes the grip force per finger.
"""

from __future__ import annotations

import numpy as np

from forcelfd.types import Trajectory, as_array

__all__ = ["rot_z", "demo_to_robot", "soft_floor"]


def rot_z(yaw_rad: float) -> np.ndarray:
    """Rotation matrix (3, 3) about +z."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def soft_floor(z: np.ndarray, floor: float, band: float) -> np.ndarray:
    """``z`` kept above ``floor``: unchanged above ``floor + band``, below it an exponential approach.

    ``f(z) = floor + band * exp((z - floor - band) / band)`` there, which joins ``z`` with equal
    value and slope at ``floor + band`` and never reaches ``floor``: a smooth, monotone landing.
    """
    if band <= 0:
        return np.maximum(z, floor)
    top = floor + band
    return np.where(z >= top, z, floor + band * np.exp((np.minimum(z, top) - top) / band))


def demo_to_robot(traj: Trajectory, *, cup_base_m, gripper_rpy_rad, frame_yaw_rad: float = 0.0,
                  z_min_m: float | None = None, landing_m: float = 0.005, start_yaw_rad: float = 0.0) -> Trajectory:
    """``traj`` (demonstrator frame) in the robot's world frame: ``R(frame_yaw_rad) p + cup_base_m``.

    Parameters
    ----------
    traj : Trajectory
        Desired fingertip-midpoint pose and finger force in the demonstrator's frame.
    cup_base_m : array (3,)
        Where the demonstrator's origin lands in the robot's world (m): the cup's base when the
        demonstration is recorded relative to the cup.
    gripper_rpy_rad : array (3,)
        Nominal gripper orientation for a side grasp of an upright cup (rad).
    frame_yaw_rad : float
        Rotation of the demonstrator's frame about the vertical in the robot's world (rad).
    z_min_m : float, optional
        Lowest gripper height (m): the table is a hard constraint of the robot's world, so a
        regression that dips below the grasp height (GMR blends components) would push the cup
        into the table. Heights within ``landing_m`` of it are bent smoothly onto it
        (:func:`soft_floor`), so the cup sets down gently instead of hitting a clamp at speed.
    landing_m : float
        Width of that landing band (m).
    start_yaw_rad : float
        Yaw (rad, demonstrator's frame) the trajectory's first pose stands for, e.g. the yaw of the
        object it grasps: the gripper's yaw is its nominal one plus the trajectory's change of yaw since
        its start plus this (plus ``frame_yaw_rad``).

    Returns
    -------
    Trajectory
        Gripper pose (TCP) and grip force per finger (N) in the robot's world frame, with the
        covariances rotated accordingly.
    """
    base = as_array("cup_base_m", cup_base_m, (3,))
    rpy0 = as_array("gripper_rpy_rad", gripper_rpy_rad, (3,))
    R = rot_z(frame_yaw_rad)
    pose = np.empty_like(traj.pose)
    pose[:, :3] = traj.pose[:, :3] @ R.T + base
    pose[:, 3:] = rpy0
    pose[:, 5] += traj.pose[:, 5] - traj.pose[0, 5] + frame_yaw_rad
    if start_yaw_rad:
        pose[:, 5] += start_yaw_rad
    if z_min_m is not None:
        pose[:, 2] = soft_floor(pose[:, 2], z_min_m, landing_m)
    # position covariance rotates with the frame; orientation covariance keeps its yaw variance
    Rp = np.eye(6)
    Rp[:3, :3] = R
    pose_cov = Rp @ traj.pose_cov @ Rp.T
    return Trajectory(traj.t_s, pose, traj.force_n, pose_cov, traj.force_cov,
                      meta={**traj.meta, "frame": "robot_world"})
