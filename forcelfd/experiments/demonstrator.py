"""A simulated human demonstrator of pick-and-place (Lin et al. section III-B).

The hand reaches for the cup, grasps it between index finger and thumb, lifts,
carries, places and releases it, with minimum-jerk motion between waypoints and
trial-to-trial variability. The grip force follows the human strategy reported
by Johansson & Westling (1984, 1987): it rises before the load (grip leads load
force), is held with a safety margin of 10-40 % over the slip limit, scales with
the load during vertical acceleration, and is released only after the cup is
back on the table.

The demonstrator's frame: the table top is z = 0; by default the cup's axis stands at the
origin, the fingers close along y (index at +y, thumb at -y) and the cup is carried
``transport_m`` along +x. ``perform(..., object_pose=(x, y, yaw), place_pose=(x, y, yaw))``
puts the cup elsewhere on the table and the target elsewhere: the hand follows the object
(it reaches from the object's -x side, its fingers close along the object's y axis, its yaw
is the object's plus the human's own turn) and carries it on a straight arc to the place,
turning it to the place's yaw. Poses are fingertip centres (m) and roll-pitch-yaw of the hand (rad).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from forcelfd.params import param
from forcelfd.task import G_M_S2, TaskConfig

__all__ = ["DemonstratorConfig", "TrueDemonstration", "perform", "min_jerk", "track_poses", "PHASES"]

PHASES = ("reach", "grasp", "lift", "transport", "place", "release")
FINGERS = ("index", "thumb")


@dataclasses.dataclass(frozen=True)
class DemonstratorConfig:
    """How the simulated human moves and grips."""

    rate_hz: float = param(1000.0, ge=100.0, le=10000.0, unit="Hz", doc="rate of the true motion and force")
    reach_s: float = param(1.0, gt=0.0, unit="s", doc="reach from the start pose to the pre-grasp pose")
    grasp_s: float = param(1.2, gt=0.0, unit="s", doc="close the fingers and load the grip before lift-off")
    lift_s: float = param(1.4, gt=0.0, unit="s", doc="lift the cup")
    transport_s: float = param(0.5, gt=0.0, unit="s", doc="carry the lifted cup on, at the top of its arc")
    place_s: float = param(1.4, gt=0.0, unit="s", doc="lower the cup onto the table")
    release_s: float = param(1.2, gt=0.0, unit="s", doc="unload the grip and open the fingers")
    lift_height_m: float = param(0.10, gt=0.0, le=0.3, unit="m", doc="height of the carry")
    transport_m: float = param(0.15, ge=0.0, le=0.3, unit="m", doc="sideways distance of the carry (+x)")
    grasp_height_m: float = param(0.05, gt=0.0, unit="m", doc="fingertip height on the cup above the table")
    approach_gap_m: float = param(0.025, ge=0.0, unit="m", doc="finger clearance from the cup when open")
    margin_mean: float = param(0.25, ge=0.0, le=1.0, doc="grip safety margin over the slip limit (humans: 0.1-0.4)")
    margin_sd: float = param(0.05, ge=0.0, le=0.5, doc="trial-to-trial spread of the margin")
    margin_min: float = param(0.10, ge=0.0, le=1.0, doc="the margin never falls below this")
    preload_n: float = param(0.6, ge=0.0, unit="N", doc="grip at contact before the load comes on")
    grip_lead_s: float = param(0.15, ge=0.0, le=1.0, unit="s", doc="grip rises this long before the load")
    timing_sd: float = param(0.06, ge=0.0, le=0.3, doc="relative spread of phase durations between trials")
    position_sd_m: float = param(0.004, ge=0.0, le=0.05, unit="m", doc="spread of waypoints between trials")
    tremor_n: float = param(0.02, ge=0.0, unit="N", doc="physiological tremor of the grip (8-12 Hz)")
    record_reach: bool = param(False, doc="record the reach too; by default the cameras, set on the object, "
                                          "see the hand from its arrival at the cup (the grasping process)")
    record_lead_s: float = param(0.2, ge=0.0, le=2.0, unit="s", doc="recording starts this long before arrival")


@dataclasses.dataclass(frozen=True, eq=False)
class TrueDemonstration:
    """The ground truth of one trial at ``rate_hz`` (what no sensor sees directly)."""

    t_s: np.ndarray          # (T,)
    pose: np.ndarray         # (2, T, 6) index, thumb
    force_n: np.ndarray      # (2, T, 3) normal, shear x (vertical load), shear y
    phase: np.ndarray        # (T,) index into PHASES
    load_n: np.ndarray       # (T,) tangential load per finger (N)
    slip_limit_n: np.ndarray  # (T,) normal force per finger at which the cup would slip (N)
    margin: float            # this trial's safety margin


def min_jerk(t: np.ndarray, knots_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Minimum-jerk interpolation through ``values`` (K, d) at ``knots_s`` (K,), held outside; vectorised."""
    t = np.asarray(t, dtype=float)
    k = np.clip(np.searchsorted(knots_s, t, side="right") - 1, 0, len(knots_s) - 2)
    t0, t1 = knots_s[k], knots_s[k + 1]
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    blend = s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
    return values[k] + (values[k + 1] - values[k]) * blend[:, None]


def _rot2(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def _second_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    return np.gradient(np.gradient(x, dt), dt)


def perform(task: TaskConfig, cfg: DemonstratorConfig, rng: np.random.Generator, *,
            object_pose=None, place_pose=None) -> TrueDemonstration:
    """One pick-and-place trial of ``task``'s cup, with this trial's variability drawn from ``rng``.

    ``object_pose``: ``(x, y, yaw)`` (m, m, rad) of the cup on the demonstrator's table (default: the
    origin, yaw 0); ``place_pose``: where it is set down (default: ``transport_m`` along the object's
    x axis, the object's yaw). The random draws do not depend on the poses.
    """
    ox, oy, oyaw = (0.0, 0.0, 0.0) if object_pose is None else (float(v) for v in object_pose)
    if place_pose is None:
        px, py, pyaw = None, None, oyaw
    else:
        px, py, pyaw = (float(v) for v in place_pose)
    durations = np.array([cfg.reach_s, cfg.grasp_s, cfg.lift_s, cfg.transport_s, cfg.place_s, cfg.release_s])
    durations = durations * np.exp(rng.normal(0.0, cfg.timing_sd, durations.size))
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    dt = 1.0 / cfg.rate_hz
    t = np.arange(0.0, edges[-1] + 0.5, dt)
    phase = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(PHASES) - 1)

    r = task.object.radius_m
    jitter = rng.normal(0.0, cfg.position_sd_m, (7, 3))
    zg, lift = cfg.grasp_height_m, cfg.lift_height_m
    # the carry in the object's frame (x along its yaw): by default transport_m along +x
    if px is None:
        dx, dy = cfg.transport_m, 0.0
    else:
        c, s = np.cos(oyaw), np.sin(oyaw)
        dx, dy = c * (px - ox) + s * (py - oy), -s * (px - ox) + c * (py - oy)
    # hand midpoint waypoints: start, pre-grasp, (close), lifted (half-way across), carried, placed,
    # (open), retreat: the carry is an arc, so the task has the paper's four stages
    mid = np.array([[-0.15, 0.0, zg + 0.08], [0.0, 0.0, zg], [0.0, 0.0, zg], [0.45 * dx, 0.45 * dy, zg + lift],
                    [0.55 * dx, 0.55 * dy, zg + lift], [dx, dy, zg], [dx, dy, zg], [dx, dy, zg + 0.03]])
    if object_pose is not None:  # the object's frame on the table
        mid[:, :2] = mid[:, :2] @ _rot2(oyaw).T + [ox, oy]
    mid[[0, 3, 4, 6, 7]] += jitter[:5]
    mid[[2, 5]] += jitter[5:7] * [0.3, 0.3, 0.0]  # contact points hug the cup
    knots = np.array([0.0, edges[1], edges[2], edges[3], edges[4], edges[5], edges[6], edges[6] + 0.5])
    p_mid = min_jerk(t, knots, mid)
    # aperture: open on reach, close during the first third of the grasp, open during release
    half_open = r + cfg.approach_gap_m
    ap_knots = np.array([0.0, edges[1], edges[1] + durations[1] / 3, edges[5] + durations[5] / 2, edges[6]])
    aperture = min_jerk(t, ap_knots, np.array([[half_open], [half_open], [r], [r], [half_open]]))[:, 0]
    yaw = min_jerk(t, knots, np.array([[0.0], [0.0], [0.0], [0.05], [0.12], [0.12], [0.1], [0.1]]))[:, 0]
    # the object's yaw, turned from the pick-up's to the place's over the carry (the hand's own turn on top)
    share = np.array([[0.0], [0.0], [0.0], [0.45], [0.55], [1.0], [1.0], [1.0]])
    turn = min_jerk(t, knots, oyaw + share * (pyaw - oyaw))[:, 0]
    rpy = np.stack([np.zeros_like(t), 0.1 * np.ones_like(t), yaw + rng.normal(0, 0.01)], axis=1)
    if object_pose is not None or place_pose is not None:
        rpy[:, 2] += turn

    pose = np.empty((2, t.size, 6))
    across = np.stack([-np.sin(turn), np.cos(turn), np.zeros_like(t)], axis=1)  # the object's y axis
    for i, sign in enumerate((1.0, -1.0)):  # index at +y, thumb at -y of the midpoint
        pose[i, :, :3] = p_mid + sign * aperture[:, None] * across
        pose[i, :, 3:] = rpy

    # load: the cup's weight moves from the table to the fingers between lift start and lift-off,
    # and back during the last part of the place; accelerations add m*a
    m, mu = task.object.mass_kg, task.object.lateral_friction
    z_acc = _second_derivative(p_mid[:, 2], dt)
    on_fingers = min_jerk(t, np.array([edges[2], edges[2] + 0.25 * durations[2], edges[5] - 0.2 * durations[4],
                                       edges[5]]), np.array([[0.0], [1.0], [1.0], [0.0]]))[:, 0]
    load = on_fingers * m * np.maximum(G_M_S2 + z_acc, 0.0) / 2.0
    slip_limit = load / mu
    margin = float(np.clip(rng.normal(cfg.margin_mean, cfg.margin_sd), cfg.margin_min, 1.0))
    # grip leads load: the needed force looked up grip_lead_s ahead, then the preload at contact
    lead = int(round(cfg.grip_lead_s * cfg.rate_hz))
    ahead = np.concatenate([slip_limit[lead:], np.full(lead, slip_limit[-1])])
    needed = (1.0 + margin) * np.maximum(ahead, slip_limit)
    contact = min_jerk(t, np.array([edges[1] + durations[1] / 3, edges[1] + durations[1] / 2,
                                    edges[5] + durations[5] / 3, edges[5] + durations[5] / 2]),
                       np.array([[0.0], [1.0], [1.0], [0.0]]))[:, 0]
    grip = contact * np.maximum(cfg.preload_n, needed)
    grip = np.where(contact > 0, np.maximum(grip, (1.0 + margin) * slip_limit), grip)
    tremor = cfg.tremor_n * np.sin(2 * np.pi * rng.uniform(8, 12) * t + rng.uniform(0, 2 * np.pi))

    force = np.zeros((2, t.size, 3))
    asym = rng.normal(0.0, 0.03, 2)  # thumb and index do not press exactly alike
    for i in range(2):
        force[i, :, 0] = np.maximum(grip * (1.0 + asym[i]) + tremor * contact, 0.0)
        force[i, :, 1] = load * (1.0 + asym[i])
        force[i, :, 2] = 0.05 * load * np.sin(yaw * 4.0)  # humans keep horizontal shear small
    keep = slice(None) if cfg.record_reach else t >= edges[1] - cfg.record_lead_s
    t0 = 0.0 if cfg.record_reach else t[keep][0]
    return TrueDemonstration(t[keep] - t0, pose[:, keep], force[:, keep], phase[keep], load[keep], slip_limit[keep],
                             margin)


def track_poses(t_s: np.ndarray, true: TrueDemonstration, rng: np.random.Generator, *, n_cameras: int = 2,
                position_sd_m: float = 0.001, angle_sd_rad: float = 0.01) -> np.ndarray:
    """Fingertip poses (2, M, 6) at frame times ``t_s`` as ``n_cameras`` noisy trackers averaged see them."""
    out = np.stack([np.stack([np.interp(t_s, true.t_s, true.pose[f, :, j]) for j in range(6)], axis=1)
                    for f in range(true.pose.shape[0])])
    sd = np.array([position_sd_m] * 3 + [angle_sd_rad] * 3) / np.sqrt(n_cameras)
    return out + rng.normal(0.0, 1.0, out.shape) * sd
