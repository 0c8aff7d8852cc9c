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


# --- the vectorised model against the model as separate passes ----------------------------------------------


class PassReference:
    """The receptor model as it was written before it became one vectorised pass: the load, the contact
    kernel, the static strain, the roughness, the stick-slip, the low-pass and the ADC, each its own numpy
    pass over the receptors of one tick. Reads the sensor's parameters and public layout; the same seeded
    noise stream."""

    def __init__(self, s: SoftFingertip, seed: int) -> None:
        self.s, self.lay = s, s.layout
        lay = self.lay
        lay.update({"1-u": 1.0 - lay["u"], "cos_phi_cos_2theta": np.cos(lay["phi"]) * np.cos(2 * lay["theta"]),
                    "cos_theta": np.cos(lay["theta"]), "sin_theta": np.sin(lay["theta"]), "y_m": s.radius_m * lay["phi"],
                    "h2_m2": lay["h_m"] ** 2 + s.contact_radius_m**2})
        F = s.n_fingertips
        self.rng = np.random.default_rng([int(seed), s.placement_seed, 0x50F7])
        self.t_prev, self.strain_lp, self.slip_lp = None, None, np.zeros((F, 24))
        self.slip_x, self.origin, self.touched, self.phase = np.zeros(F), np.zeros((F, 3)), np.zeros(F, bool), 1.0

    def read(self, contacts):
        s, lay = self.s, self.lay
        used = contacts[: s.n_fingertips]
        on, fn, ft, slip = np.array([(c.in_contact, c.normal_force_n, c.tangential_force_n, c.slip_velocity_m_s)
                                     for c in used], dtype=np.float64).T
        point = np.array([c.contact_point_m for c in used])
        first = on.astype(bool) & ~self.touched
        self.origin[first] = point[first]
        self.touched |= first
        fn, ft, slip = on * fn, on * ft, on * slip
        point = np.where(on[:, None] > 0, point - self.origin, 0.0)
        t = float(used[0].t_s)
        dt = None if self.t_prev is None else t - self.t_prev
        if dt is not None:
            self.slip_x += slip * dt
        dy, dz = lay["y_m"] - point[:, 1:2], lay["z_m"] - point[:, 2:3]
        kernel = (lay["h2_m2"] / (lay["h2_m2"] + dy**2 + dz**2)) ** 2.5
        x = self.slip_x[:, None, None] + lay["z_m"][..., None]
        rough = np.sin(2 * np.pi * x / lay["tex_wavelength_m"] + lay["tex_phase"]).sum(axis=-1) * np.sqrt(2.0 / 6)
        bend = lay["1-u"] * (lay["cos_phi_cos_2theta"] * fn[:, None] + lay["axial"] * ft[:, None])
        local = lay["u"] * kernel * (lay["cos_theta"] * fn[:, None] + lay["sin_theta"] * ft[:, None])
        texture = s.texture_gain * lay["u"] ** 2 * kernel * fn[:, None] * rough
        strain = (bend + local + texture) / lay["modulus"]
        strength = ft * slip / (slip + s.slip_ref_m_s)
        self.phase = -self.phase
        burst = self.phase * (1.0 + 0.3 * self.rng.standard_normal(strength.shape))
        stick_slip = s.stick_slip_gain_v_per_n * (strength * burst)[:, None] * (0.3 + lay["u"] * kernel) / lay["modulus"]
        if dt is None:
            self.strain_lp, rate, self.slip_lp = strain, np.zeros_like(strain), np.zeros_like(stick_slip)
        else:
            a = 1.0 - np.exp(-dt / lay["tau_s"])
            previous = self.strain_lp
            self.strain_lp = previous + a * (strain - previous)
            self.slip_lp = self.slip_lp + a * (stick_slip - self.slip_lp)
            rate = (self.strain_lp - previous) / dt
        self.t_prev = t
        physical = np.where(lay["is_strain"], s.strain_gain_v_per_n * self.strain_lp,
                            s.pvdf_gain_v_s_per_n * rate + self.slip_lp)
        volts = lay["gain"] * physical + lay["offset_v"]
        self.analog = volts.reshape(-1)
        noisy = volts + s.noise_v * self.rng.standard_normal(volts.shape)
        lsb = 2 * s.rail_v / (2**s.adc_bits - 1)
        return (np.rint((np.clip(noisy, -s.rail_v, s.rail_v) + s.rail_v) / lsb) * lsb - s.rail_v).reshape(-1)


def grasp_history(n_fingertips=1, T=300, seed=0, dt=DT):
    """A grasp's contact history: closing, a squeeze with tangential load, a slide over the pad, release."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * dt + 0.37
    ramp = np.clip((np.arange(T) - 20) / 60, 0, 1) * (np.arange(T) < T - 30)
    fn = np.abs(3.0 * ramp[:, None] + 0.05 * rng.standard_normal((T, n_fingertips)) * ramp[:, None])
    ft = np.abs(0.6 * fn + 0.02 * rng.standard_normal((T, n_fingertips)))
    slip = np.where((np.arange(T) > 120) & (np.arange(T) < 200), 0.004 + 0.01 * rng.uniform(size=T), 0.0)
    slip = np.repeat(slip[:, None], n_fingertips, axis=1)
    on = fn > 0.01
    point = 0.002 * np.cumsum(rng.standard_normal((T, n_fingertips, 3)), axis=0) * 0.05 + 0.003
    on[25:27, -1] = False  # a finger loses touch for two ticks
    return t, fn, ft, slip, on, point


def contacts_at(k, t, fn, ft, slip, on, point):
    return [ContactState(t[k], fn[k, f] if on[k, f] else 0.0, ft[k, f], slip[k, f], bool(on[k, f]), "left",
                         point[k, f]) for f in range(fn.shape[1])]


@pytest.mark.parametrize("n_fingertips, kernel", [(1, "numpy"), (2, "numpy"), (1, "auto"), (2, "auto")])
def test_one_pass_model_equals_the_pass_by_pass_model(n_fingertips, kernel):
    s = SoftFingertip(placement_seed=4, n_fingertips=n_fingertips, kernel=kernel)
    hist = grasp_history(n_fingertips)
    s.reset(7)
    ref = PassReference(s, 7)
    lsb = 2 * s.rail_v / (2**s.adc_bits - 1)
    got, want, analog = [], [], []
    for k in range(hist[0].size):
        c = contacts_at(k, *hist)
        got.append(s.read(c))
        want.append(ref.read(c))
        analog.append(ref.analog)
    got, want, analog = np.array(got), np.array(want), np.array(analog)
    assert np.ptp(analog[:, ~s.is_strain]) > 1.0 and np.ptp(analog[:, s.is_strain]) > 1.0  # the history moves both kinds
    # the ADC's levels: the same unless the analog value sits within rounding of a level's edge
    edge = np.abs(((analog + s.rail_v) / lsb) % 1.0 - 0.5) < 1e-6
    np.testing.assert_array_equal(got[~edge], want[~edge])
    assert np.abs(got - want).max() <= lsb * 1.000001
    assert edge.mean() < 1e-3


@pytest.mark.parametrize("n_fingertips", [1, 2])
def test_a_recorded_history_in_one_call_equals_reading_it_tick_by_tick(n_fingertips):
    s = SoftFingertip(placement_seed=2, n_fingertips=n_fingertips)
    t, fn, ft, slip, on, point = grasp_history(n_fingertips, T=257, seed=3)
    s.reset(11)
    ticks = np.array([s.read(contacts_at(k, t, fn, ft, slip, on, point)) for k in range(t.size)])
    lsb = 2 * s.rail_v / (2**s.adc_bits - 1)
    fn_on = np.where(on, fn, 0.0)
    s.reset(11)
    whole = s.read_record(t, fn_on, ft, slip, on, point)
    assert whole.shape == ticks.shape == (t.size, 24 * n_fingertips)
    assert np.abs(whole - ticks).max() <= lsb * 1.000001 and (whole != ticks).mean() < 1e-3
    # in pieces, the state carries over: the first 100 ticks, then the rest, then one more tick by read()
    s.reset(11)
    head = s.read_record(t[:100], fn_on[:100], ft[:100], slip[:100], on[:100], point[:100])
    tail = s.read_record(t[100:-1], fn_on[100:-1], ft[100:-1], slip[100:-1], on[100:-1], point[100:-1])
    last = s.read(contacts_at(t.size - 1, t, fn, ft, slip, on, point))
    pieces = np.vstack([head, tail, last[None]])
    assert np.abs(pieces - ticks).max() <= lsb * 1.000001 and (pieces != ticks).mean() < 1e-3
    with pytest.raises(DataError, match="time must increase"):
        s.read_record(t[:3], fn_on[:3], ft[:3], slip[:3], on[:3], point[:3])
    with pytest.raises(DataError, match=r"normal_n.*shape"):
        s.read_record(t[:3], fn_on[:2], ft[:3], slip[:3], on[:3], point[:3])


def test_a_record_of_one_tick_after_the_first_reads_as_read_does():
    """read_record of 2 ticks from a reset (the first tick's pass, then one of one tick) and of 1 tick after them
    (a one-tick pass with a period)."""
    s = SoftFingertip(placement_seed=2)
    t, fn, ft, slip, on, point = grasp_history(1, T=40, seed=3)
    s.reset(11)
    ticks = np.array([s.read(contacts_at(k, t, fn, ft, slip, on, point)) for k in range(3)])
    fn_on = np.where(on, fn, 0.0)
    s.reset(11)
    got = np.vstack([s.read_record(t[k:j], fn_on[k:j], ft[k:j], slip[k:j], on[k:j], point[k:j])
                     for k, j in ((0, 2), (2, 3))])
    lsb = 2 * s.rail_v / (2**s.adc_bits - 1)
    assert got.shape == ticks.shape and np.abs(got - ticks).max() <= lsb * 1.000001


def test_the_scan_low_pass_equals_its_recursion():
    from sensors.soft_fingertip import low_pass_scan

    rng = np.random.default_rng(0)
    x = rng.standard_normal((1000, 2, 5))
    a = rng.uniform(0.01, 1.0, (1000, 1, 5))
    y0 = rng.standard_normal((1, 2, 5))
    want, y = [], y0[0]
    for k in range(x.shape[0]):
        y = y + a[k] * (x[k] - y)
        want.append(y)
    np.testing.assert_allclose(low_pass_scan(x, a, y0), np.array(want), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(low_pass_scan(x[:1], a[:1], y0), y0 + a[:1] * (x[:1] - y0))


@pytest.mark.parametrize("n_fingertips", [1, 2])
def test_the_compiled_tick_reads_as_the_numpy_pass(n_fingertips):
    """sensor.kernel=numba (sensors/receptor_kernel.py) against kernel=numpy on one grasp: the same voltages, the
    same state after it (a record read next continues alike)."""
    pytest.importorskip("numba")
    hist = grasp_history(n_fingertips, T=300, seed=5)
    sensors = [SoftFingertip(placement_seed=4, n_fingertips=n_fingertips, kernel=k) for k in ("numba", "numpy")]
    out = []
    for s in sensors:
        s.reset(9)
        ticks = np.array([s.read(contacts_at(k, *hist)) for k in range(200)])
        t, fn, ft, slip, on, point = (x[200:] for x in hist)
        out.append(np.vstack([ticks, s.read_record(t, np.where(on, fn, 0.0), ft, slip, on, point)]))
    fast, ref = out
    lsb = 2 * sensors[0].rail_v / (2**sensors[0].adc_bits - 1)
    assert np.ptp(ref[:, ~sensors[1].is_strain]) > 1.0  # the grasp moves the PVDF films
    assert np.abs(fast - ref).max() <= lsb * 1.000001 and (fast != ref).mean() < 1e-3
    # compiled when the first sensor was built, for the argument types its reads pass: none compiled another (a
    # vector env's worker forked after its parent built its env inherits that one)
    from sensors import receptor_kernel

    assert len(receptor_kernel.tick_kernel().signatures) == 1


def test_the_kernel_option_is_checked(monkeypatch):
    with pytest.raises(ConfigError, match="sensor.kernel"):
        SoftFingertip(kernel="cuda")
    from sensors import receptor_kernel

    monkeypatch.setattr(receptor_kernel, "available", lambda: False)  # an install without numba
    with pytest.raises(ConfigError, match="numba is not installed"):
        SoftFingertip(kernel="numba")
    assert not SoftFingertip(kernel="auto").compiled  # auto falls back to the numpy pass
