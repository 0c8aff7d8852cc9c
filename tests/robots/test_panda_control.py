"""The panda backend's engine-free pieces: grip force loop, actuator lag, motion helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots.control import (FirstOrderLag, GripForceLoop, admittance_step, hybrid_target,
                                    matrix_from_rotvec, min_jerk, rotvec_from_matrix, substep_schedule)


def test_first_order_lag_is_exact_for_a_held_step():
    lag = FirstOrderLag(0.025, 0.01)
    out = [lag.update(1.0) for _ in range(10)]
    t = 0.01 * np.arange(1, 11)
    np.testing.assert_allclose(out, 1.0 - np.exp(-t / 0.025), rtol=1e-12)
    assert FirstOrderLag(0.0, 0.01).update(3.0) == 3.0


def test_grip_loop_clamps_to_the_limit_and_reports_it():
    loop = GripForceLoop(limit_n=5.0, kp=0.5, ki=10.0, dt_s=0.02, model_tau_s=0.035)
    for _ in range(200):
        out = loop.update(30.0, measured_n=1.0, in_contact=True)  # a big error that would wind up
        assert 0.0 <= out <= 5.0
    assert out == 5.0 and loop.limited
    # anti-windup: the integral did not grow while clamped, so the loop recovers at once
    out = loop.update(2.0, measured_n=2.0, in_contact=True)
    assert out < 5.0 and not loop.limited


def test_grip_loop_feedforward_and_integral_remove_a_bias():
    loop = GripForceLoop(limit_n=20.0, kp=0.2, ki=4.0, dt_s=0.02, model_tau_s=0.035)
    u, measured = 0.0, 0.0
    for _ in range(500):  # plant: the contact force is 80 % of the command (a lossy finger)
        u = loop.update(4.0, measured, in_contact=True)
        measured = 0.8 * u
    assert measured == pytest.approx(4.0, abs=0.01)
    # without contact there is nothing to feed back: the command is the (clamped) desired force
    loop.reset()
    assert loop.update(4.0, 0.0, in_contact=False) == 4.0 and loop.integral_n == 0.0
    assert loop.update(25.0, 0.0, in_contact=False) == 20.0 and loop.limited


def test_grip_loop_with_the_actuator_lag_inverted_follows_its_fast_reference_model():
    """With the actuator lag compensated, the lagged force follows the loop's reference model (exactly by the
    feedforward alone, for an ideal plant), not the actuator's time constant; the kick stays within the limit."""
    tau, period, ticks, model = 0.025, 0.02, 2, 0.01  # the panda: 25 ms actuator, 50 Hz loop, 100 Hz ticks

    def response(loop):
        lag, out = FirstOrderLag(tau, period / ticks), []
        for _ in range(10):
            u = loop.update(2.0, measured_n=lag.value, in_contact=True)
            out += [lag.update(u) for _ in range(ticks)]
        return np.array(out)[ticks - 1::ticks]  # at the end of each period

    plain = response(GripForceLoop(limit_n=20.0, kp=0.0, ki=0.0, dt_s=period, model_tau_s=tau + period / 2))
    fast = response(GripForceLoop(limit_n=20.0, kp=0.0, ki=0.0, dt_s=period, model_tau_s=model, actuator_tau_s=tau))
    periods = np.arange(1, 11)
    np.testing.assert_allclose(fast, 2.0 * (1.0 - np.exp(-periods * period / model)), rtol=1e-9)
    assert fast[0] > 1.5 * plain[0]
    with_feedback = response(GripForceLoop(limit_n=20.0, kp=0.1, ki=2.0, dt_s=period, model_tau_s=model,
                                           actuator_tau_s=tau))
    assert with_feedback.max() <= 2.0 * 1.05 and with_feedback[-1] == pytest.approx(2.0, rel=0.05)
    capped = GripForceLoop(limit_n=3.0, kp=0.1, ki=2.0, dt_s=period, model_tau_s=model, actuator_tau_s=tau)
    assert capped.update(2.9, 0.0, in_contact=False) == 3.0 and not capped.limited


def test_substep_schedule_keeps_the_control_clock():
    n = substep_schedule(240.0, 100.0, 100)
    assert set(n.tolist()) == {2, 3}
    assert np.all(np.abs(np.cumsum(n) - 2.4 * np.arange(1, 101)) <= 0.5)
    assert substep_schedule(300.0, 100.0, 7).tolist() == [3] * 7


def test_min_jerk_ends_at_rest_on_the_goal():
    path = min_jerk(np.zeros(3), np.array([0.0, 0.0, 0.05]), 100)
    assert path.shape == (100, 3)
    np.testing.assert_allclose(path[-1], [0, 0, 0.05])
    v = np.diff(path[:, 2])
    assert v[0] < 0.01 * v.mean() and v[-1] < 0.01 * v.mean() and np.all(v >= 0)


@pytest.mark.parametrize("vec", [[0.0, 0.0, 0.0], [0.1, -0.2, 0.3], [math.pi - 1e-7, 0.0, 0.0], [0.0, 2.0, 1.0]])
def test_rotvec_round_trip(vec):
    R = matrix_from_rotvec(np.array(vec))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(matrix_from_rotvec(rotvec_from_matrix(R)), R, atol=1e-6)


def test_hybrid_target_takes_each_direction_from_its_own_subspace():
    R = matrix_from_rotvec(np.array([math.pi, 0.0, 0.0]))  # gripper pointing down: its z is world -z
    p = np.array([0.5, 0.0, 0.1])
    p_des, p_ref = np.array([0.6, 0.1, 0.3]), np.array([0.45, -0.1, 0.05])
    sel = np.array([0, 0, 1, 0, 0, 0.0])  # gripper z (world -z) force-controlled
    p_cmd, R_cmd = hybrid_target(p, R, p_des, R, p_ref, R, sel)
    np.testing.assert_allclose(p_cmd, [0.6, 0.1, 0.05])  # x, y from the motion target, z from the force loop
    np.testing.assert_allclose(R_cmd, R, atol=1e-12)
    p_cmd, _ = hybrid_target(p, R, p_des, R, p_ref, R, np.zeros(6))
    np.testing.assert_allclose(p_cmd, p_des)


def test_admittance_reference_integrates_the_wrench_error_and_cannot_wind_up():
    R, p = np.eye(3), np.zeros(3)
    sel = np.array([0, 0, 1, 0, 0, 0.0])
    gains = np.full(6, 1e-3)
    p_ref, R_ref = admittance_step(p, R, p, R, np.array([5.0, 5.0, 5.0, 0, 0, 0]), gains, 0.01, sel, (0.005, 0.05))
    np.testing.assert_allclose(p_ref, [0.0, 0.0, 5e-5])  # only the selected direction moves
    for _ in range(10_000):
        p_ref, R_ref = admittance_step(p_ref, R_ref, p, R, np.array([0, 0, 5.0, 0, 0, 0]), gains, 0.01, sel,
                                       (0.005, 0.05))
    assert p_ref[2] == pytest.approx(0.005)
