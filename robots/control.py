"""Controllers and models of the Panda backends that need no physics engine (pure numpy).

- :class:`GripForceLoop`: the 50 Hz hand force loop (feedforward + PI on the force error,
  the grip-force limit, anti-windup).
- :class:`FirstOrderLag`: the finger actuator's lag (exact zero-order-hold discretisation).
- :func:`substep_schedule`: physics steps per control tick when the rates do not divide.
- :func:`min_jerk`, :func:`hybrid_target`: motion helpers for scripted moves and hybrid control.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from forcelfd.engine import minimum_jerk

__all__ = ["FirstOrderLag", "GripForceLoop", "substep_schedule", "min_jerk", "hybrid_target", "matrix_from_rpy",
           "rpy_from_matrix",
           "rotvec_from_matrix", "matrix_from_rotvec", "admittance_step"]


class FirstOrderLag:
    """First-order lag ``tau · du/dt = u_cmd − u`` advanced in steps of ``dt_s`` (exact for a held input).

    Parameters
    ----------
    tau_s : float
        Time constant (s); 0 means no lag.
    dt_s : float
        Update period (s).
    """

    def __init__(self, tau_s: float, dt_s: float, value: float = 0.0) -> None:
        self.alpha = 1.0 if tau_s <= 0 else 1.0 - math.exp(-dt_s / tau_s)
        self.value = float(value)

    def update(self, target: float) -> float:
        """Advance one period towards ``target`` and return the new output."""
        self.value += self.alpha * (target - self.value)
        return self.value


@dataclasses.dataclass
class GripForceLoop:
    """The hand's 1-D grip force loop, run at the hand rate.

    ``u = clip(F_des + kp·e + ki·∫e dt, 0, limit)`` with ``e = F_ref − F_meas`` (N per finger), where
    ``F_ref`` is the desired force passed through a model of the loop's own response (a first-order
    lag of ``model_tau_s``: the actuator lag plus half a loop period). The feedforward ``F_des`` does
    the tracking; the feedback only corrects what the model does not predict (bias, load changes),
    so a step does not wind the integral up and overshoot. The integral only runs while both
    fingertips touch the object and freezes while the output is clamped (anti-windup); the desired
    force is clamped to ``limit_n`` before anything else.

    With ``actuator_tau_s > 0`` the loop also compensates the finger actuator's first-order lag of
    that time constant: the feedforward is then the reference model itself, and the loop keeps the
    lag's state (exact for an output held over the period) and sends the output that brings it to
    the loop's value by the end of the period (the lag inverted, clamped to ``[0, limit_n]``). The
    force then follows the reference model, whose ``model_tau_s`` can be much shorter than the
    actuator lag (half a loop period, say) instead of the actuator lag plus half a period.

    Attributes
    ----------
    limit_n : float
        Grip-force limit per finger (N); the command never exceeds it.
    kp, ki : float
        Proportional gain (N/N) and integral gain (N/(N·s)) on the force error.
    dt_s : float
        Loop period (s).
    model_tau_s : float
        Time constant of the reference model (s).
    actuator_tau_s : float
        Time constant of the actuator lag to compensate (s); 0: no compensation.
    """

    limit_n: float
    kp: float
    ki: float
    dt_s: float
    model_tau_s: float = 0.0
    actuator_tau_s: float = 0.0
    integral_n: float = 0.0
    reference_n: float = 0.0
    output_n: float = 0.0
    actuator_n: float = 0.0
    limited: bool = False

    def __post_init__(self) -> None:
        self._model = FirstOrderLag(self.model_tau_s, self.dt_s)
        self._decay = math.exp(-self.dt_s / self.actuator_tau_s) if self.actuator_tau_s > 0 else 0.0

    def reset(self) -> None:
        self.integral_n = self.reference_n = self.output_n = self.actuator_n = 0.0
        self._model.value = 0.0
        self.limited = False

    def update(self, desired_n: float, measured_n: float, in_contact: bool) -> float:
        """One loop period: returns the commanded finger force (N), within ``[0, limit_n]``."""
        want = min(desired_n, self.limit_n)
        limited = desired_n > self.limit_n
        # the model runs in free space too: at first contact it holds what the actuator pushes with
        ref = self.reference_n = self._model.update(want)
        ff = ref if self.actuator_tau_s > 0 else want  # compensated: the actuator follows the model
        if not in_contact:  # nothing to feed back yet
            self.integral_n = 0.0
            out = ff
        else:
            err = ref - measured_n
            trial = self.integral_n + self.ki * err * self.dt_s
            raw = ff + self.kp * err + trial
            out = min(max(raw, 0.0), self.limit_n)
            if raw > self.limit_n:
                limited = True
            if raw == out:  # not saturated: accept the integral step
                self.integral_n = trial
        if self.actuator_tau_s > 0:
            out = self._through_lag(out)
        self.output_n = out
        self.limited = limited
        return out

    def _through_lag(self, target_n: float) -> float:
        """The output that brings the actuator lag's state to ``target_n`` within one period (N, clamped)."""
        u = self.actuator_n
        out = min(max(u + (target_n - u) / (1.0 - self._decay), 0.0), self.limit_n)
        self.actuator_n = out + (u - out) * self._decay
        return out


def substep_schedule(physics_hz: float, control_hz: float, n_ticks: int) -> np.ndarray:
    """Physics steps in each of ``n_ticks`` control ticks, so tick ``k`` ends at step ``round((k+1)·r)``.

    With ``r = physics_hz / control_hz`` not an integer (240 / 100) the ticks alternate between
    ``floor(r)`` and ``ceil(r)`` steps and never drift from the control clock by more than half
    a physics step.
    """
    ends = np.round(np.arange(1, n_ticks + 1) * (physics_hz / control_hz)).astype(np.int64)
    return np.diff(np.concatenate([[0], ends]))


def min_jerk(start: np.ndarray, goal: np.ndarray, n: int) -> np.ndarray:
    """``n`` way-points (n, d) from ``start`` (exclusive) to ``goal`` (inclusive) along a minimum-jerk profile."""
    w = minimum_jerk(np.arange(1, n + 1) / n)
    start = np.asarray(start, dtype=np.float64)
    return start + w[:, None] * (np.asarray(goal, dtype=np.float64) - start)


def rotvec_from_matrix(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis · angle, rad) of a rotation matrix."""
    cos = min(max((np.trace(R) - 1.0) / 2.0, -1.0), 1.0)
    angle = math.acos(cos)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-9:
        return 0.5 * w
    if math.pi - angle < 1e-6:  # near pi: axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(R) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(axis))
        axis = (R[:, i] + np.eye(3)[i]) / (2 * axis[i]) if axis[i] > 0 else axis
        return angle * axis / np.linalg.norm(axis)
    return angle / (2 * math.sin(angle)) * w


def matrix_from_rotvec(v: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues)."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.eye(3)
    k = v / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def hybrid_target(p: np.ndarray, R: np.ndarray, p_des: np.ndarray, R_des: np.ndarray, p_ref: np.ndarray,
                  R_ref: np.ndarray, selection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose target of one hybrid motion/force tick.

    Errors from the current pose ``(p, R)`` are expressed in the gripper frame; along the
    position-controlled directions (``selection == 0``) the target is the commanded pose
    ``(p_des, R_des)``, along the force-controlled ones the force loop's reference pose
    ``(p_ref, R_ref)``. Inverse kinematics of the combined target then gives joint angles for both
    subspaces at once, so motion along a force-controlled direction is never commanded by the
    motion error (the kinematically consistent form, not the naive ``J⁻¹S`` mapping).

    Returns
    -------
    p_cmd : ndarray, shape (3,)
        Target position (m, world).
    R_cmd : ndarray, shape (3, 3)
        Target orientation (world).
    """
    e_des = np.concatenate([R.T @ (p_des - p), R.T @ rotvec_from_matrix(R_des @ R.T)])
    e_ref = np.concatenate([R.T @ (p_ref - p), R.T @ rotvec_from_matrix(R_ref @ R.T)])
    e = np.where(selection > 0, e_ref, e_des)
    return p + R @ e[:3], matrix_from_rotvec(R @ e[3:]) @ R


def admittance_step(p_ref: np.ndarray, R_ref: np.ndarray, p: np.ndarray, R: np.ndarray, wrench_error: np.ndarray,
                    gains: np.ndarray, dt_s: float, selection: np.ndarray, max_lead: tuple[float, float]
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the force loop's reference pose along the force-controlled directions.

    The reference moves by ``gains · dt · wrench_error`` (gripper frame: m/(N·s) for forces,
    rad/(N·m·s) for torques) and is kept within ``max_lead`` (m, rad) of the current pose, so it
    cannot wind up while the arm is blocked or in free space. At rest the wrench error is zero:
    the force is exact at steady state (integral action).
    """
    step = selection * gains * dt_s * wrench_error
    lead_p = R.T @ (p_ref - p) + step[:3]
    lead_o = R.T @ rotvec_from_matrix(R_ref @ R.T) + step[3:]
    lead_p = np.clip(lead_p, -max_lead[0], max_lead[0])
    lead_o = np.clip(lead_o, -max_lead[1], max_lead[1])
    return p + R @ lead_p, matrix_from_rotvec(R @ lead_o) @ R


def matrix_from_rpy(rpy) -> np.ndarray:
    """Rotation matrix (3, 3) of roll-pitch-yaw angles (rad): ``Rz(yaw) · Ry(pitch) · Rx(roll)``, PyBullet's
    convention."""
    r, p_, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p_), math.sin(p_), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw (rad) of a rotation matrix, the inverse of :func:`matrix_from_rpy` (pitch in [-π/2, π/2])."""
    pitch = math.asin(max(-1.0, min(1.0, -float(R[2, 0]))))
    return math.atan2(float(R[2, 1]), float(R[2, 2])), pitch, math.atan2(float(R[1, 0]), float(R[0, 0]))
