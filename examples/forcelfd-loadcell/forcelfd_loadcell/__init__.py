"""A load cell on the object, as a forcelfd force source."""

from dataclasses import dataclass

import numpy as np

from forcelfd import param, register
from forcelfd.sources import ForceMeasurement


@register("sensor", "loadcell")
@dataclass
class LoadCell:
    """Load cell on the object: the true force plus Gaussian noise, at a fixed rate."""

    noise_n: float = param(0.05, ge=0, unit="N", doc="noise standard deviation")
    rate_hz: float = param(100.0, gt=0, unit="Hz", doc="sample rate")

    def calibrate(self, fingers, seed):
        return {"note": "a load cell needs no per-finger calibration"}

    def measure(self, finger, t_s, force_n, seed):
        rng = np.random.default_rng(seed)
        t = np.arange(t_s[0], t_s[-1], 1.0 / self.rate_hz)
        f = np.stack([np.interp(t, t_s, force_n[:, j]) for j in range(3)], axis=1)
        f += rng.normal(0.0, self.noise_n, f.shape)
        return ForceMeasurement(t, f, np.ones(t.size, bool), ("",) * t.size)
