"""``water_pour``: water poured into the held object, its mass and the falling stream's push (``task.water``)."""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.scene import NO_LOAD, Disturbance, ObjectLoad, WorldState
from forcelfd.task import TaskConfig

__all__ = ["WaterPour"]


@register("disturbance", "water_pour")
@dataclasses.dataclass
class WaterPour(Disturbance):
    """Water poured into the held object: its mass and the falling stream's downward push.

    On ``clock`` (time since lift-off, or since the trial's start; an object never lifted gets no water either
    way) the mass rises linearly from 0 to ``mass_kg`` over ``[start_s, start_s + duration_s]``. The stream
    pushes down on the object's top: ``impact_n`` when it first hits, decaying to half of that (the steady
    momentum flux) with time constant ``splash_s``, fluctuating by ``jitter`` (relative, seeded white noise per
    tick), until the pour ends. The scene adds it for ``task.water`` (its keys are this plugin's parameters).
    """

    mass_kg: float = param(0.0, ge=0.0, le=5.0, unit="kg", doc="water mass; 0 means no water")
    start_s: float = param(12.0, ge=0.0, unit="s", doc="pour start on ``clock``")
    duration_s: float = param(2.0, gt=0.0, unit="s", doc="pour duration")
    clock: Literal["liftoff", "trial"] = param("liftoff", doc="time since lift-off or since the trial's start")
    impact_n: float = param(0.3, ge=0.0, le=20.0, unit="N", doc="peak downward force of the falling water")
    splash_s: float = param(0.2, gt=0.0, le=5.0, unit="s", doc="decay of the first impact to half its peak")
    jitter: float = param(0.3, ge=0.0, le=1.0, doc="relative fluctuation of the impact force")

    def reset(self, task: TaskConfig, seed: int) -> None:
        self._rng = np.random.default_rng([int(seed), 2])
        self._top_m = 0.5 * task.object.height_m

    def mass_at(self, t_s: float) -> float:
        """Water in the object (kg) at ``t_s`` on the pour's clock."""
        if self.mass_kg <= 0 or t_s <= self.start_s:
            return 0.0
        return self.mass_kg * min((t_s - self.start_s) / self.duration_s, 1.0)

    def impact_at(self, t_s: float, noise: float = 0.0) -> float:
        """Downward push of the stream (N) at ``t_s`` on the pour's clock; ``noise`` is a standard normal draw."""
        if self.mass_kg <= 0 or self.impact_n <= 0:
            return 0.0
        tau = t_s - self.start_s
        if tau < 0 or tau > self.duration_s:
            return 0.0
        envelope = 0.5 + 0.5 * math.exp(-tau / self.splash_s)
        return max(0.0, self.impact_n * envelope * (1.0 + self.jitter * noise))

    def load(self, world: WorldState) -> ObjectLoad:
        if world.hold_t_s is None or self.mass_kg <= 0:
            return NO_LOAD
        t = world.hold_t_s if self.clock == "liftoff" else world.t_s
        f = self.impact_at(t, float(self._rng.standard_normal()))
        if f <= 0:
            return ObjectLoad(self.mass_at(t))
        pos = world.object_pose
        top = (float(pos[0]), float(pos[1]), float(pos[2]) + self._top_m)
        return ObjectLoad(self.mass_at(t), (((0.0, 0.0, -f), top),))
