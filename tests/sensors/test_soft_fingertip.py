"""The soft fingertip (Tada et al. section II): receptor model on synthetic contact histories."""

import numpy as np
import pytest
import yaml

from helpers import REPO
from forcelfd import registry
from forcelfd.errors import ConfigError, DataError
from forcelfd.sources import TactileSensor
from forcelfd.types import ContactState
from sensors.soft_fingertip import RECEPTORS_PER_FINGERTIP, SoftFingertip

DT = 0.01


def contact(t, fn, ft=0.0, slip=0.0, point=(0.0, 0.0, 0.0)):
    return ContactState(t, fn, ft, slip, fn > 0, "left", np.asarray(point, float))


def record(sensor, fn, ft=None, slip=None, seed=0):
    """Outputs (T, 24) for per-tick normal force ``fn`` (and tangential force, slip speed)."""
    T = len(fn)
    ft = np.zeros(T) if ft is None else ft
    slip = np.zeros(T) if slip is None else slip
    sensor.reset(seed)
    return np.array([sensor.read([contact(i * DT, fn[i], ft[i], slip[i])]) for i in range(T)])


@pytest.fixture
def sensor():
    return SoftFingertip(placement_seed=3, noise_v=0.0)


def test_registered_tactile_sensor_with_24_receptors_per_fingertip():
    s = registry.build("sensor", {"name": "soft_fingertip"})
    assert isinstance(s, TactileSensor)
    assert s.read([contact(0.0, 1.0)]).shape == (RECEPTORS_PER_FINGERTIP,) == (24,)
    two = registry.build("sensor", {"name": "soft_fingertip", "n_fingertips": 2})
    assert two.read([contact(0.0, 1.0), contact(0.0, 1.0)]).shape == (48,)
    assert s.is_strain.sum() == 12 and len(set(s.receptor_names)) == 24
    assert s.receptor_kind[:12] == ("strain",) * 12 and s.receptor_kind[12:] == ("pvdf",) * 12
    depth = s.receptor_depth_m
    inner = np.r_[0:6, 12:18]
    outer = np.r_[6:12, 18:24]
    assert depth[inner].min() > depth[outer].max()  # the outer layer lies above the inner one


def test_yaml_lists_every_parameter_with_its_default():
    conf = yaml.safe_load((REPO / "conf/sensor/soft_fingertip.yaml").read_text())
    params = {p.name: p.default for p in registry.get("sensor", "soft_fingertip").parameters()}
    assert conf.pop("name") == "soft_fingertip"
    assert conf == params


def test_placement_is_seeded_and_noise_follows_reset_seed():
    fn = np.linspace(0, 3, 50)
    a = record(SoftFingertip(placement_seed=1), fn, seed=5)
    b = record(SoftFingertip(placement_seed=1), fn, seed=5)
    c = record(SoftFingertip(placement_seed=1), fn, seed=6)
    d = record(SoftFingertip(placement_seed=2), fn, seed=5)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c) and np.abs(a - c).max() < 0.05  # noise only
    assert np.abs(a - d).max() > 0.3  # other places, gains and offsets


def test_strain_gauges_follow_static_force_pvdf_films_its_rate(sensor):
    # rest, a step to 0.5 N held, then a slow ramp to 1 N (below the rails)
    fn = np.r_[np.zeros(20), np.full(60, 0.5), np.linspace(0.5, 1.0, 100)]
    v = record(sensor, fn)
    v = v - v[0]
    sg, pv = v[:, sensor.is_strain], v[:, ~sensor.is_strain]
    strong = np.abs(sg[70]).argmax()
    # strain gauges: settled level proportional to the static force (up to noise/quantisation)
    assert abs(sg[70, strong]) > 0.3
    np.testing.assert_allclose(sg[79, strong] / sg[70, strong], 1.0, atol=0.01)
    np.testing.assert_allclose(sg[-1, strong] / sg[75, strong], 2.0, rtol=0.05)
    # PVDF films: a spike at the step, back to ~0 while the force is held, small during the slow ramp
    spike = np.abs(pv[20:23]).max()
    assert spike > 0.5
    assert np.abs(pv[40:80]).max() < 0.02 * spike + 0.01
    assert np.abs(pv[100:180]).max() < 0.2 * spike


def test_deep_gauges_feel_total_force_shallow_ones_the_contact_location():
    s = SoftFingertip(placement_seed=0, n_fingertips=2, noise_v=0.0, gain_spread=0.0, offset_v=0.0)
    strain = np.flatnonzero(s.is_strain)
    depth = s.receptor_depth_m[strain]

    def settled(point):
        s.reset(0)
        touch = [contact(0.0, 2.0, point=(0, 0, 0))] * 2  # the first touch defines the pad centre
        s.read(touch)
        out = [s.read([contact(DT * (i + 1), 2.0, point=point)] * 2) for i in range(30)]
        return out[-1][strain]

    base = settled((0, 0, 0))
    moved = np.abs(settled((0, 0.004, 0.006)) - base)
    shallow, deep = depth < 0.004, depth > 0.005
    assert shallow.sum() >= 4 and deep.sum() >= 4
    sensitivity = moved / np.abs(base).mean()
    assert sensitivity[shallow].max() > 3 * sensitivity[deep].max()


def test_pvdf_responds_strongly_to_stick_slip(sensor):
    T = 80
    fn = np.r_[0.0, np.full(T - 1, 1.5)]
    ft = np.r_[0.0, np.full(T - 1, 1.0)]
    still = record(sensor, fn, ft, np.zeros(T))
    sliding = record(sensor, fn, ft, np.r_[np.zeros(20), np.full(T - 20, 0.01)])
    pv = ~sensor.is_strain
    quiet = np.abs(still[30:, pv] - still[0, pv]).max()
    loud = np.abs(sliding[30:, pv] - still[0, pv]).max()
    assert loud > 10 * max(quiet, 0.01)
    sg = sensor.is_strain  # strain gauges barely notice the slide (only texture under shallow ones)
    assert np.abs(sliding[30:, sg] - still[30:, sg]).mean() < 0.1 * np.abs(still[30:, sg] - still[0, sg]).mean()


def test_stick_slip_grows_with_the_slip_speed_half_at_slip_ref(sensor):
    """Sliding vibrates at speed / texture wavelength: a creep of 0.2 mm/s is felt weakly, a slide fully."""
    T = 120
    fn, ft = np.r_[0.0, np.full(T - 1, 1.5)], np.r_[0.0, np.full(T - 1, 1.0)]
    still = record(sensor, fn, ft)
    pv = ~sensor.is_strain

    def felt(speed):
        out = record(sensor, fn, ft, np.r_[np.zeros(20), np.full(T - 20, speed)])
        return np.abs(out[40:, pv] - still[40:, pv]).mean()

    fast, half, creep = felt(0.05), felt(sensor.slip_ref_m_s), felt(0.0002)
    full = 0.05 / (0.05 + sensor.slip_ref_m_s)
    assert half / fast == pytest.approx(0.5 / full, rel=0.15)
    assert creep < 0.1 * fast


def test_amplifier_clips_and_adc_quantises():
    s = SoftFingertip(rail_v=2.0, adc_bits=8, noise_v=0.0)
    v = record(s, np.r_[0.0, np.full(30, 50.0)])
    assert np.abs(v).max() <= 2.0 + 1e-12 and np.isclose(np.abs(v).max(), 2.0)
    lsb = 4.0 / 255
    np.testing.assert_allclose((v + 2.0) / lsb, np.round((v + 2.0) / lsb), atol=1e-9)
    hit = s.saturated(v)
    assert hit.any() and np.array_equal(hit, np.abs(v).max(axis=0) >= 2.0 - lsb)
    assert not s.saturated(record(s, np.r_[0.0, np.full(30, 0.01)])).any()


def test_node_transform_normalises_strain_and_thresholds_pvdf(sensor):
    fn = np.r_[np.zeros(10), np.linspace(0, 3, 60), np.full(30, 3.0)]
    slip = np.r_[np.zeros(40), np.full(20, 0.01), np.zeros(40)]
    v = record(sensor, fn, 0.6 * fn, slip)
    nodes = sensor.fit_nodes(v)
    s, p = nodes.strain(v), nodes.pvdf(v)
    sg = sensor.is_strain
    assert np.abs(s[:, sg]).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(np.abs(s[:, sg]).max(axis=0), 1.0)
    assert set(np.unique(p)) <= {0.0, 1.0}
    fired = p[:, ~sg].any(axis=1)
    assert fired[40:62].mean() > 0.5 and not fired[:10].any()  # fires while slipping, not at rest


def test_bad_config_and_input_fail_clearly():
    with pytest.raises(ConfigError, match=r"sensor\.pvdf_threshold: got 1\.5"):
        registry.build("sensor", {"name": "soft_fingertip", "pvdf_threshold": 1.5})
    with pytest.raises(ConfigError, match="rod_radius_m < layer_boundary_m < radius_m"):
        registry.build("sensor", {"name": "soft_fingertip", "layer_boundary_m": 0.02})
    with pytest.raises(ConfigError, match="outer_hardness_ratio"):
        registry.build("sensor", {"name": "soft_fingertip", "outer_hardness_ratio": 0.5})
    s = SoftFingertip(n_fingertips=2)
    with pytest.raises(DataError, match="2 instrumented fingertips need 2 contact states, got 1"):
        s.read([contact(0.0, 1.0)])
    s = SoftFingertip()
    s.read([contact(0.1, 1.0)])
    with pytest.raises(DataError, match="time must increase"):
        s.read([contact(0.1, 1.0)])
    with pytest.raises(DataError, match="baseline_ticks"):
        s.fit_nodes(np.zeros((3, 24)), baseline_ticks=3)
