"""The slip-state camera: +1 success, 0 hand stopped, -1 failure, with frame rate, delay and noise."""

import numpy as np
import pytest
import yaml

from helpers import REPO
from forcelfd import registry
from forcelfd.errors import ConfigError, DataError
from forcelfd.robot import RobotObservation
from forcelfd.sources import VisionSensor
from sensors.vision import slip_state

DT = 0.01


def obs(t, hand_z, cup_z):
    return RobotObservation(t, (), np.array([0.5, 0, hand_z, np.pi, 0, 0]), np.array([0.5, 0, cup_z, 0, 0, 0]),
                            np.zeros(3), 0.0)


def run(camera, hand_z, cup_z, seed=0):
    camera.reset(seed)
    return np.array([camera.read(obs(i * DT, hand_z[i], cup_z[i])) for i in range(len(hand_z))])


@pytest.fixture
def camera():
    return registry.build("sensor", {"name": "vision"})


def test_registered_vision_sensor_and_yaml_defaults():
    cam = registry.build("sensor", {"name": "vision"})
    assert isinstance(cam, VisionSensor)
    conf = yaml.safe_load((REPO / "conf/sensor/vision.yaml").read_text())
    assert conf.pop("name") == "vision"
    assert conf == {p.name: p.default for p in registry.get("sensor", "vision").parameters()}


def test_slip_state_rule():
    up = np.array([0, 0, 0.02])
    assert slip_state(np.zeros(3), np.zeros(3), 0.005, 0.5) == 0
    assert slip_state(up, up, 0.005, 0.5) == 1
    assert slip_state(up, 0.3 * up, 0.005, 0.5) == -1
    assert slip_state(up, np.zeros(3), 0.005, 0.5) == -1


def test_stopped_failure_success_sequence_with_delay(camera):
    # 1 s stopped, 1 s lifting with the cup left behind, 1 s lifting with the cup
    speed = 0.015
    hand = np.r_[np.zeros(100), speed * DT * np.arange(1, 201)] + 0.07
    cup = np.r_[np.zeros(200), speed * DT * np.arange(1, 101)] + 0.05
    v = run(camera, hand, cup)
    assert set(v[:100]) == {0}
    assert set(v[150:200]) == {-1}
    assert set(v[250:]) == {1}
    # success is reported later than it happens: frame period, velocity window and processing delay
    first = int(np.flatnonzero(v == 1)[0])
    lag_s = (first - 200) * DT
    assert camera.delay_s <= lag_s <= camera.delay_s + camera.window_s + 2 / camera.frame_rate_hz
    # the state only changes at frame times (30 fps): runs of equal states last >= 3 ticks
    changes = np.flatnonzero(np.diff(v) != 0)
    assert np.diff(changes).min() >= 3


def test_noise_is_seeded_and_does_not_flip_a_stopped_hand(camera):
    hand, cup = np.full(300, 0.07), np.full(300, 0.05)
    assert set(run(camera, hand, cup, seed=1)) == {0}
    noisy = registry.build("sensor", {"name": "vision", "position_noise_m": 0.002})
    a, b, c = run(noisy, hand, cup, 3), run(noisy, hand, cup, 3), run(noisy, hand, cup, 4)
    np.testing.assert_array_equal(a, b)
    assert (a != 0).any() and not np.array_equal(a, c)  # mm-level tracking noise does flip it: it is modelled


def test_bad_config_and_input_fail_clearly(camera):
    with pytest.raises(ConfigError, match="window_s"):
        registry.build("sensor", {"name": "vision", "window_s": 0.01})
    with pytest.raises(ConfigError, match=r"sensor\.follow_ratio: got 1\.5"):
        registry.build("sensor", {"name": "vision", "follow_ratio": 1.5})
    camera.read(obs(0.1, 0.07, 0.05))
    with pytest.raises(DataError, match="time must increase"):
        camera.read(obs(0.05, 0.07, 0.05))


def lift_profile(n_ticks=250, start_s=0.5, lift_s=1.0, height_m=0.05, z0_m=0.07):
    """A minimum-jerk lift of the hand (the hold's lift after learning): still, ``height_m`` in ``lift_s``, still."""
    s = np.clip((np.arange(n_ticks) * DT - start_s) / lift_s, 0.0, 1.0)
    return z0_m + height_m * (10 * s**3 - 15 * s**4 + 6 * s**5)


def failures(v):
    """How many times ``v`` turns to -1."""
    return int((np.diff(np.r_[0, (v == -1).astype(int)]) == 1).sum())


def test_a_one_frame_noise_failure_is_not_reported():
    """A hand that lifts a firmly held cup, or holds it still: nothing fails. The tracking noise (0.05 mm per frame
    and axis, about 1.1 mm/s per axis over the two-frame window) made single frames read failure where the hand
    passes 5-8 mm/s at the lift's ends (the follow test's margin, half the hand's speed, is two to three noise
    deviations there) and, rarely, a still hand as moving; the hold after learning showed it (1.66 s and 6.22 s at
    seed 0). A failure is now reported once two frames in a row show it."""
    hand = lift_profile()
    cup = hand - 0.02
    per_frame = registry.build("sensor", {"name": "vision", "failure_frames": 1})
    confirmed = registry.build("sensor", {"name": "vision"})
    assert confirmed.failure_frames == 2
    old = [failures(run(per_frame, hand, cup, seed)) for seed in range(100)]
    new = [failures(run(confirmed, hand, cup, seed)) for seed in range(100)]
    assert sum(old) >= 3 and sum(new) == 0  # 7 of these 100 lifts had one
    v = run(confirmed, hand, cup, 0)
    assert set(v[:50]) == {0} and (v == 1).sum() > 50  # still, then the lift seen as a success
    still = np.full(6000, 0.07)
    assert sum(failures(run(confirmed, still, still - 0.02, seed)) for seed in range(5)) == 0


def test_a_real_failure_is_reported_one_frame_later(camera):
    """The fingers slide along the cup (the hand lifts, the cup stays): reported as before, one frame period
    (33 ms) later than a single frame would have."""
    speed = 0.01
    hand = np.r_[np.zeros(100), speed * DT * np.arange(1, 101)] + 0.07
    cup = np.full(200, 0.05)
    per_frame = run(registry.build("sensor", {"name": "vision", "failure_frames": 1}), hand, cup)
    confirmed = run(camera, hand, cup)
    first_old, first_new = (int(np.flatnonzero(v == -1)[0]) for v in (per_frame, confirmed))
    assert 0 < (first_new - first_old) * DT <= 1 / camera.frame_rate_hz + DT
    assert set(confirmed[first_new:]) == {-1}
