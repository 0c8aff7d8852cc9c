"""The flexiforce source: 1-D normal force, repeatability 75-91 % worst at low force, hysteresis, drift."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forcelfd import registry
from forcelfd.errors import ConfigError, DataError
from forcelfd.sources import ForceSource
from sensors.nail_gls import NotCalibratedError

pytestmark = pytest.mark.xdist_group("test_flexiforce")  # one xdist worker: its module fixtures are made once


@pytest.fixture(scope="module")
def flexi():
    src = registry.build("sensor", {"name": "flexiforce"})
    src.report = src.calibrate(("index", "thumb"), seed=1)
    return src


def hold(force_n, duration_s=3.0):
    t = np.arange(0, duration_s, 0.001)
    f = np.zeros((t.size, 3))
    f[:, 0] = force_n * np.clip(t / 0.3, 0, 1)
    f[:, 1] = 0.7                                   # shear is there but not measured
    return t, f


def test_config_and_protocol(compose):
    src = registry.build("sensor", compose(["sensor=flexiforce"]).sensor)
    assert isinstance(src, ForceSource) and src.rate_hz == 100.0
    assert src.repeatability(1.0) == pytest.approx(0.75) and src.repeatability(8.0) == pytest.approx(0.91)
    with pytest.raises(ConfigError, match="sensor.low_force_n"):
        registry.build("sensor", {"name": "flexiforce", "low_force_n": 9.0})
    with pytest.raises(ConfigError, match="sensor.repeatability_low"):
        registry.build("sensor", {"name": "flexiforce", "repeatability_low": 0.95})


def test_calibration_report(flexi):
    json.dumps(flexi.report, allow_nan=False)
    for m in flexi.report["fingers"].values():
        assert 0 < m["rms_n"] < 1.0
        rep = m["repeatability"]
        assert rep["0.5_n"] < rep["8_n"]            # worst at low force
    again = registry.build("sensor", {"name": "flexiforce"}).calibrate(("index", "thumb"), seed=1)
    assert again == flexi.report


def test_repeatability_across_loadings_is_75_to_91_percent(flexi):
    def spread(force):
        reads = []
        for seed in range(150):
            m = flexi.measure("index", *hold(force), seed=seed)
            reads.append(m.force_n[(m.t_s > 1.5) & (m.t_s < 2.0), 0].mean())
        reads = np.array(reads)
        return 1 - reads.std() / force, reads.mean()

    rep_low, mean_low = spread(1.0)
    rep_high, mean_high = spread(8.0)
    assert 0.68 < rep_low < 0.82 and 0.87 < rep_high < 0.94          # Park (1999) via Lin et al.: 75-91 %
    assert mean_high == pytest.approx(8.0, rel=0.08)                   # calibrated: unbiased on average


def test_normal_only_with_shear_unmeasured(flexi):
    m = flexi.measure("thumb", *hold(4.0), seed=0)
    assert np.allclose(np.diff(m.t_s), 0.01) and m.valid.all()
    assert np.all(m.force_n[:, 1:] == 0) and np.all(np.isinf(m.force_cov[:, 1, 1]))
    assert np.all(np.isfinite(m.force_cov[:, 0, 0])) and np.all(m.force_cov[:, 0, 0] > 0)


def test_hysteresis_and_drift():
    src = registry.build("sensor", {"name": "flexiforce", "noise_n": 0.0, "repeatability_low": 0.90,
                                    "repeatability_high": 0.995, "hysteresis": 0.05, "creep_per_decade": 0.05})
    src.calibrate(("index",), seed=0)
    t = np.arange(0, 8, 0.001)
    f = np.zeros((t.size, 3))
    f[:, 0] = 8 * np.sin(np.pi * t / 8)                                # load then unload
    m = src.measure("index", t, f, seed=0)
    up = m.force_n[(m.t_s > 1.5) & (m.t_s < 2.5), 0].mean()            # same true force on the way
    down = m.force_n[(m.t_s > 5.5) & (m.t_s < 6.5), 0].mean()          # up and on the way down
    assert down - up > 0.3
    t = np.arange(0, 100, 0.001)
    f = np.zeros((t.size, 3))
    f[:, 0] = 4.0
    m = src.measure("index", t, f, seed=0)
    assert m.force_n[m.t_s > 90, 0].mean() > m.force_n[(m.t_s > 2) & (m.t_s < 5), 0].mean() * 1.03


def test_bad_use(flexi):
    with pytest.raises(NotCalibratedError, match="'ring' has no calibrated"):
        flexi.measure("ring", *hold(1.0), seed=0)
    t, f = hold(1.0)
    with pytest.raises(DataError, match="force_n"):
        flexi.measure("index", t, f[:-1], seed=0)
    with pytest.raises(DataError, match="distinct finger names"):
        flexi.calibrate(("index", "index"), seed=0)
    over = flexi.measure("index", *hold(40.0), seed=0)
    assert not over.valid.all() and "saturated" in over.reason and np.isnan(over.force_n[~over.valid]).all()
