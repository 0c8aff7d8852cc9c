"""Slip-state camera of Tada, Hosoda & Asada (section III): +1 picking-up success, 0 hand stopped, -1 failure.

A camera watching the hand and the cup tracks both positions at its frame rate, with Gaussian
position noise. From the frames it estimates, over a short window, the hand's speed and how much of
the hand's motion the cup follows:

- the hand moves slower than ``hand_moving_m_s``: **0** (hand stopped);
- the cup's velocity along the hand's motion is at least ``follow_ratio`` of the hand's speed:
  **+1** (picking-up success, the cup moves with the hand);
- otherwise **-1** (picking-up failure: the fingers slide along the cup).

A failure is reported once ``failure_frames`` consecutive frames show it (2); success and stop at once.
The tracking noise (``position_noise_m``, 0.05 mm per frame and axis) makes the velocity of two frames
``window_s`` (67 ms) apart uncertain by about 1.1 mm/s per axis. One frame alone then sometimes reads a
failure that is not there: a still hand as moving faster than ``hand_moving_m_s`` (5 mm/s) with the cup left
behind (4 times in 1200 s over 20 seeds), and, far more often, a hand speeding up or slowing down through
5-8 mm/s (the ends of a minimum-jerk lift) as one the cup does not follow, where the follow test's margin (half
the hand's speed) is two to three noise deviations (at the ends of 7 of the 100 lifts of a firmly held cup in
``tests/sensors/test_vision.py``). Such a frame reported -1 for one frame period: the hold after learning showed
it at 1.66 s (the end of its lift) and at 6.22 s (the hand still), seed 0. Consecutive frames' velocities share
no frame (the window spans two frame periods), so a false failure now needs two independent such draws in a row
(none in those lifts nor in the 1200 s); a real failure (the fingers sliding while the hand moves) is reported
one frame period (33 ms) later.

The state a reading returns was computed ``delay_s`` earlier (image processing and transport), and it
changes only at frame times.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from forcelfd.errors import ConfigError, DataError
from forcelfd.noise import NoiseBlocks
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.robot import RobotObservation

__all__ = ["SlipCamera", "slip_state"]

_NOISE_BLOCK = 256  # frames of tracking noise drawn at once (the stream's values in its order)


def slip_state(hand_velocity_m_s: np.ndarray, object_velocity_m_s: np.ndarray, hand_moving_m_s: float,
               follow_ratio: float) -> int:
    """The paper's vision state from hand and object velocities (m/s), shape (3,).

    Returns +1 (object follows the hand), 0 (hand stopped) or -1 (hand moves, object stays behind).
    """
    hx, hy, hz = (float(v) for v in hand_velocity_m_s)
    ox, oy, oz = (float(v) for v in object_velocity_m_s)
    return _slip_state(hx, hy, hz, ox, oy, oz, hand_moving_m_s, follow_ratio)


def _slip_state(hx: float, hy: float, hz: float, ox: float, oy: float, oz: float, hand_moving_m_s: float,
                follow_ratio: float) -> int:
    """:func:`slip_state` on floats (m/s): the norm and the dot product of 3-vectors as sums in order (numpy's, to
    the bit, on the machines this was measured on; within a rounding where a BLAS fuses them)."""
    speed = math.sqrt(hx * hx + hy * hy + hz * hz)
    if speed < hand_moving_m_s:
        return 0
    along = (ox * hx + oy * hy + oz * hz) / speed
    return 1 if along >= follow_ratio * speed else -1


@register("sensor", "vision")
@dataclasses.dataclass
class SlipCamera:
    """Slip-state camera: +1 lift success, 0 hand stopped, -1 failure, from hand and cup motion."""

    frame_rate_hz: float = param(30.0, gt=0.0, le=1000.0, unit="Hz", doc="camera frame rate")
    delay_s: float = param(0.02, ge=0.0, le=1.0, unit="s", doc="processing delay of a frame's state")
    position_noise_m: float = param(0.00005, ge=0.0, le=0.01, unit="m", doc="tracking noise per frame and axis")
    window_s: float = param(0.067, gt=0.0, le=1.0, unit="s", doc="span of frames a velocity is estimated over")
    hand_moving_m_s: float = param(0.005, gt=0.0, unit="m/s", doc="below this hand speed the state is 0")
    follow_ratio: float = param(0.5, gt=0.0, lt=1.0, doc="fraction of the hand's speed the cup must follow for +1")
    failure_frames: int = param(2, ge=1, le=30, doc="a failure (-1) is reported once this many consecutive frames "
                                "show it (1: every frame's own state, one-frame noise flips included)")

    def __post_init__(self) -> None:
        if self.window_s < 1.0 / self.frame_rate_hz:
            raise ConfigError(f"sensor.window_s: got {self.window_s} s, expected at least one frame period "
                              f"1/frame_rate_hz = {1.0 / self.frame_rate_hz:.4g} s")
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Start an episode: new noise stream, frames forgotten."""
        # each frame's tracking noise (m): the hand's and the cup's xyz, drawn in blocks from the stream in order
        self._noise = NoiseBlocks(np.random.default_rng([int(seed), 0x7151]), (2, 3), self.position_noise_m,
                                  _NOISE_BLOCK)
        self._frames: deque[tuple[float, tuple, tuple, int]] = deque()  # (t, hand xyz, cup xyz, state reported)
        self._failing = 0  # consecutive frames, up to the newest, whose own state is a failure (-1)
        self._t0: float | None = None
        self._last_frame = -1
        self._t_prev: float | None = None

    def read(self, observation: RobotObservation) -> int:
        """The state (+1, 0, -1) the camera reports at ``observation.t_s``."""
        t = float(observation.t_s)
        if self._t_prev is not None and t <= self._t_prev:
            raise DataError(f"vision.read: time must increase between ticks; got t_s={t} after "
                            f"{self._t_prev} (call reset() for a new episode)")
        self._t_prev = t
        if self._t0 is None:
            self._t0 = t
        frame = math.floor((t - self._t0) * self.frame_rate_hz + 1e-9)
        if frame > self._last_frame:
            self._last_frame = frame
            self._capture(t, observation)
        return self._state_at(t - self.delay_s)

    def _capture(self, t: float, obs: RobotObservation) -> None:
        """A frame at ``t``: the hand's and cup's tracked positions (m, with noise) and its state. On floats: a few
        3-vectors a frame, where numpy's per-call cost would dominate (the same sums as numpy's adds)."""
        n0, n1, n2, m0, m1, m2 = self._noise.take()
        e0, e1, e2 = np.asarray(obs.ee_pose, dtype=np.float64)[:3].tolist()
        c0, c1, c2 = np.asarray(obs.object_pose, dtype=np.float64)[:3].tolist()
        hand, cup = (e0 + n0, e1 + n1, e2 + n2), (c0 + m0, c1 + m1, c2 + m2)
        raw = self._frame_state(t, hand, cup)
        self._failing = self._failing + 1 if raw == -1 else 0
        reported = self._frames[-1][3] if self._frames else 0
        if raw != -1 or self._failing >= self.failure_frames:
            reported = raw
        self._frames.append((t, hand, cup, reported))
        keep = self.window_s + self.delay_s + 2.0 / self.frame_rate_hz
        while self._frames and self._frames[0][0] < t - keep:
            self._frames.popleft()

    def _frame_state(self, t1: float, hand1: tuple, cup1: tuple) -> int:
        """One frame's own state: from it and the earlier frame about ``window_s`` before it (0 for the first)."""
        if not self._frames:
            return 0
        t0, hand0, cup0, _ = min(self._frames, key=lambda f: abs((t1 - f[0]) - self.window_s))
        span = t1 - t0
        return _slip_state((hand1[0] - hand0[0]) / span, (hand1[1] - hand0[1]) / span, (hand1[2] - hand0[2]) / span,
                           (cup1[0] - cup0[0]) / span, (cup1[1] - cup0[1]) / span, (cup1[2] - cup0[2]) / span,
                           self.hand_moving_m_s, self.follow_ratio)

    def _state_at(self, t: float) -> int:
        """The state reported with the newest frame at or before ``t`` (0 before the first)."""
        for frame in reversed(self._frames):
            if frame[0] <= t + 1e-9:
                return frame[3]
        return 0
