"""Anthropomorphic soft fingertip with randomly placed receptors (Tada, Hosoda & Asada, section II).

Each fingertip is a silicone cylinder (25 mm diameter, 55 mm long in the paper) around a rigid rod,
in two layers, the outer harder than the inner. Each layer holds 6 strain gauges and 6 PVDF films at
random places under the pad (random depth within the layer, angle within +/-90 degrees of the pad
centre, position along the middle half of the length) and random orientations, seeded by
``placement_seed``: 24 uncalibrated receptors per fingertip, with random amplifier gains and offsets.

Receptor model, per control tick, from the :class:`~forcelfd.types.ContactState` of the fingertip:

- a **strain gauge** follows the static strain at its place. Near the rod it feels the rod's bending,
  proportional to the total force on the finger (sign by side: compression or tension); near the
  surface it feels the local stress under the contact (a Boussinesq-like kernel that narrows with
  depth, so it depends on the contact location) and the object's texture while sliding.
- a **PVDF film** follows the strain *rate* at its place (charge amplifier), so it fires at contact,
  at release, at impacts (the pour) and, strongly, during stick-slip, whose micro-vibration grows with
  the tangential force and saturates with the slip speed (half strength at ``slip_ref_m_s``, 5 mm/s:
  sliding over a texture of 0.3-3 mm wavelength vibrates at speed / wavelength, which a rate sensor
  feels in proportion until the rubber's low-pass, tens of Hz; a slow creep of a fraction of a mm/s
  under a heavy load is thus felt weakly, not as a full slip).
- the rubber between the surface and a receptor low-passes what reaches it (first-order lag, longer
  for deeper receptors); softer rubber strains more per unit stress (outer layer harder).
- amplifier (random gain and offset), clipping at the rails, ADC quantisation and white noise.

The model runs as one vectorised pass over the receptors (and, with :meth:`SoftFingertip.read_record`, over
the ticks of a recorded contact history): each tick's loads per fingertip map linearly onto every receptor's
terms (one matrix product, :func:`_model_factors`), the kernel, the texture and the ADC are array expressions on
those, and the rubber's low-pass is a scan over the ticks (:func:`first_order_lag`). ``read`` gives the values
of the model written as separate passes per tick (the load, static strain, stick-slip, roughness, kernel,
low-pass and digitising), within float rounding of the analog values; the ADC's levels are the same unless an
analog value lies within rounding of a level's edge (``tests/sensors/test_soft_fingertip.py`` keeps that model
as its reference). ``python bench/gym.py`` times both against the other peers of a tick.

Receptor order within a fingertip (``receptor_names``): inner strain gauges 0-5, outer strain gauges
6-11, inner PVDF films 12-17, outer PVDF films 18-23. As in the paper (whose A/D converter had too few
channels for both fingertips) only one fingertip is instrumented by default: ``read`` returns the 24
voltages of the first ``n_fingertips`` contacts, fingertip after fingertip, shape ``(24 * n_fingertips,)``.

Contact location: ``ContactState.contact_point_m`` is read in the robot's fingertip frame, with y across
the pad and z along the finger, relative to where the fingertip first touched in the episode (the pad
centre of the receptor layout). Only y and z matter (the receptor's distance to the contact along the
skin), so the contact moving over the pad changes what the shallow receptors feel.

The paper's receptor nodes come with :class:`ReceptorNodes` (:meth:`SoftFingertip.fit_nodes`):
strain-gauge nodes ``s_n`` are the outputs normalised by their maximum over time (-1...1) and PVDF
nodes ``p_k`` are 1 where the normalised output magnitude is above a threshold, else 0.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from forcelfd.errors import ConfigError, DataError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.types import ContactState, as_array

__all__ = ["SoftFingertip", "ReceptorNodes", "RECEPTORS_PER_FINGERTIP", "first_order_lag"]

N_PER_KIND_LAYER = 6
RECEPTORS_PER_FINGERTIP = 4 * N_PER_KIND_LAYER
_N_TEXTURE_WAVES = 6    # sinusoids in the object's roughness profile
_TEXTURE_RMS = np.sqrt(2.0 / _N_TEXTURE_WAVES)  # scales their sum to RMS 1
_N_LOADS = 8            # a tick's loads per fingertip, as the receptor model maps them (_model_factors)


@dataclasses.dataclass(frozen=True, eq=False)
class ReceptorNodes:
    """The paper's receptor nodes from raw voltages: baseline, per-receptor scale, PVDF threshold.

    Attributes
    ----------
    baseline_v : ndarray, shape (R,)
        Output with nothing touching (V), subtracted first.
    scale_v : ndarray, shape (R,)
        Maximum of ``|V - baseline|`` over the fitting record (V), the normaliser.
    is_strain : ndarray of bool, shape (R,)
        True for strain gauges, False for PVDF films.
    pvdf_threshold : float
        Threshold on the normalised PVDF magnitude, in (0, 1).
    """

    baseline_v: np.ndarray
    scale_v: np.ndarray
    is_strain: np.ndarray
    pvdf_threshold: float

    def strain(self, volts: np.ndarray) -> np.ndarray:
        """Strain-gauge nodes ``s_n = (V - baseline) / scale`` (PVDF channels too; use ``is_strain``).

        Within the fitting record they lie in -1...1; larger loads than seen there give values beyond.
        """
        return (np.asarray(volts, dtype=np.float64) - self.baseline_v) / self.scale_v

    def pvdf(self, volts: np.ndarray) -> np.ndarray:
        """PVDF nodes ``p_k`` = 1.0 where ``|V - baseline| / scale`` exceeds the threshold, else 0.0."""
        return (np.abs(self.strain(volts)) > self.pvdf_threshold).astype(np.float64)


@register("sensor", "soft_fingertip")
@dataclasses.dataclass
class SoftFingertip:
    """Soft fingertip: 24 randomly placed strain gauges and PVDF films in two silicone layers (Tada et al.)."""

    placement_seed: int = param(0, ge=0, doc="seed of the receptor placement, gains, offsets and texture")
    n_fingertips: int = param(1, ge=1, le=2, doc="instrumented fingertips (paper: 1, for lack of A/D channels)")
    radius_m: float = param(0.0125, gt=0.002, le=0.05, unit="m", doc="fingertip radius (paper: 25 mm diameter)")
    length_m: float = param(0.055, gt=0.005, le=0.2, unit="m", doc="fingertip length (paper: 55 mm)")
    rod_radius_m: float = param(0.004, gt=0.0, unit="m", doc="radius of the central rod (the bone)")
    layer_boundary_m: float = param(0.009, gt=0.0, unit="m", doc="radius of the inner/outer layer boundary")
    contact_radius_m: float = param(0.004, gt=0.0, le=0.05, unit="m", doc="radius of the contact patch on the "
                                    "soft skin")
    outer_hardness_ratio: float = param(2.0, ge=1.0, le=20.0, doc="Young's modulus outer / inner (outer harder)")
    strain_gain_v_per_n: float = param(8.0, gt=0.0, unit="V/N", doc="nominal strain-gauge sensitivity")
    pvdf_gain_v_s_per_n: float = param(0.04, gt=0.0, unit="V·s/N", doc="nominal PVDF sensitivity to load rate")
    stick_slip_gain_v_per_n: float = param(4.0, ge=0.0, unit="V/N", doc="PVDF stick-slip response per N of "
                                           "tangential force at full slip")
    slip_ref_m_s: float = param(0.005, gt=0.0, unit="m/s", doc="slip speed at which stick-slip is half its "
                                "full strength")
    texture_gain: float = param(0.05, ge=0.0, doc="relative strain of the object's texture under shallow gauges")
    gain_spread: float = param(0.5, ge=0.0, le=2.0, doc="log-normal sigma of the random receptor gains")
    offset_v: float = param(0.05, ge=0.0, unit="V", doc="standard deviation of the amplifier offsets")
    tau_surface_s: float = param(0.002, gt=0.0, unit="s", doc="rubber low-pass time constant at the surface")
    tau_deep_s: float = param(0.015, gt=0.0, unit="s", doc="rubber low-pass time constant at the rod")
    rail_v: float = param(10.0, gt=0.0, le=50.0, unit="V", doc="amplifier clips at +/- rail_v")
    adc_bits: int = param(12, ge=4, le=24, doc="ADC resolution over +/- rail_v")
    noise_v: float = param(0.005, ge=0.0, unit="V", doc="white noise standard deviation at the ADC")
    pvdf_threshold: float = param(0.4, gt=0.0, lt=1.0, doc="PVDF node threshold on the normalised magnitude")

    def __post_init__(self) -> None:
        if not self.rod_radius_m < self.layer_boundary_m < self.radius_m:
            raise ConfigError(f"sensor: need rod_radius_m < layer_boundary_m < radius_m, got "
                              f"{self.rod_radius_m} < {self.layer_boundary_m} < {self.radius_m} m")
        if self.tau_deep_s < self.tau_surface_s:
            raise ConfigError(f"sensor.tau_deep_s: got {self.tau_deep_s} s, expected >= tau_surface_s "
                              f"= {self.tau_surface_s} s (deeper receptors are low-passed more)")
        self._layout = _place_receptors(self)
        self._coef = _model_factors(self, self._layout)
        self.reset(0)

    # --- receptor description -------------------------------------------------------------------

    @property
    def n_receptors(self) -> int:
        """Number of output channels (24 per instrumented fingertip)."""
        return RECEPTORS_PER_FINGERTIP * self.n_fingertips

    @property
    def is_strain(self) -> np.ndarray:
        """Bool mask over the outputs: True for strain gauges, False for PVDF films."""
        return np.tile(self._layout["is_strain"], self.n_fingertips)

    @property
    def receptor_kind(self) -> tuple[str, ...]:
        """``"strain"`` or ``"pvdf"`` per output."""
        return tuple("strain" if s else "pvdf" for s in self.is_strain)

    @property
    def receptor_names(self) -> tuple[str, ...]:
        """Names like ``f0_strain_inner_2`` per output."""
        names = []
        for f in range(self.n_fingertips):
            for kind in ("strain", "pvdf"):
                for layer in ("inner", "outer"):
                    names += [f"f{f}_{kind}_{layer}_{i}" for i in range(N_PER_KIND_LAYER)]
        return tuple(names)

    @property
    def receptor_depth_m(self) -> np.ndarray:
        """Depth of each receptor below the skin (m)."""
        return (self.radius_m - self._layout["r_m"]).reshape(-1)

    @property
    def layout(self) -> dict[str, np.ndarray]:
        """The receptors' random places and amplifiers, arrays of shape (F, 24) (read-only copies).

        ``r_m`` (m from the axis), ``u`` (0 at the rod, 1 at the skin), ``h_m`` (depth, m), ``phi`` (rad around
        the pad centre), ``z_m`` (m along the finger), ``theta`` (rad, orientation), ``axial``, ``modulus`` (1
        inner, ``outer_hardness_ratio`` outer), ``tau_s`` (s, rubber low-pass), ``gain``, ``offset_v`` (V),
        ``tex_wavelength_m`` and ``tex_phase`` (F, 24, 6: the object's texture); ``is_strain`` (24,).
        """
        return {k: v.copy() for k, v in self._layout.items()}

    # --- episode --------------------------------------------------------------------------------

    def reset(self, seed: int) -> None:
        """Start an episode: a new noise and stick-slip stream from ``seed``; filters cleared."""
        F = self.n_fingertips
        self._rng = np.random.default_rng([int(seed), self.placement_seed, 0x50F7])
        self._t_prev: float | None = None
        self._strain_lp = np.zeros((1, F, RECEPTORS_PER_FINGERTIP))   # low-passed strain, in force units (N)
        self._slip_lp = np.zeros((1, F, RECEPTORS_PER_FINGERTIP))     # low-passed stick-slip (V)
        self._slip_x_m = [0.0] * F                                     # distance slid per fingertip (m)
        self._origin_m = [(0.0, 0.0, 0.0)] * F  # first contact point per fingertip (m), 0 before
        self._untouched: list[bool] | None = [True] * F  # None once every one has touched
        self._filter_dt_s: float | None = None      # the period (s) the cached low-pass factors are for
        self._filter_a: np.ndarray | None = None    # (1, F, 24)
        self._rate_w: np.ndarray | None = None      # w_rate / period (1, F, 24)
        self._phase = 1.0

    def read(self, contacts: Sequence[ContactState]) -> np.ndarray:
        """Receptor voltages (V) for this control tick, shape ``(24 * n_fingertips,)``.

        ``contacts`` are the robot's fingertip contact states of this tick; the first
        ``n_fingertips`` are instrumented. Ticks must come in increasing time.
        """
        F = self.n_fingertips
        if len(contacts) < F:
            raise DataError(f"soft_fingertip.read: {F} instrumented fingertips need {F} contact states, got "
                            f"{len(contacts)}")
        used = contacts[:F]
        for c in used:
            if not isinstance(c, ContactState):
                raise DataError(f"soft_fingertip.read: expected ContactState, got {type(c).__name__}")
        t = float(used[0].t_s)
        prev = self._t_prev
        if prev is not None and not t > prev:
            raise DataError(f"soft_fingertip.read: time must increase between ticks; got t_s={t} after {prev} (call "
                            f"reset() for a new episode)")
        dt = None if prev is None else t - prev
        noise = self._rng.standard_normal(F * (1 + RECEPTORS_PER_FINGERTIP))
        self._phase = phase = -self._phase
        loads = []
        for f, (c, z) in enumerate(zip(used, noise[:F].tolist())):  # the one or two fingertips' scalars
            if c.in_contact:
                if self._untouched is not None and self._untouched[f]:
                    self._touched(f, tuple(c.contact_point_m.tolist()))
                _, y0, z0 = self._origin_m[f]
                _, y, zz = c.contact_point_m.tolist()
                y, zz = y - y0, zz - z0
                fn, ft, slip = c.normal_force_n, c.tangential_force_n, c.slip_velocity_m_s
            else:
                y = zz = fn = ft = slip = 0.0
            if dt is not None:
                self._slip_x_m[f] += slip * dt
            burst = phase * (1.0 + 0.3 * z)
            loads.append((1.0, y, zz, y * y + zz * zz, fn, ft, ft * slip / (slip + self.slip_ref_m_s) * burst,
                          self._slip_x_m[f]))
        return self._receptors(np.array([loads]), noise[F:].reshape(1, F, -1), dt, t).reshape(-1)

    def read_record(self, t_s, normal_n, tangential_n, slip_m_s, in_contact, contact_point_m) -> np.ndarray:
        """Receptor voltages (V) of a recorded contact history, shape ``(T, 24 * n_fingertips)``, in one pass.

        The same as :meth:`read` of each tick in turn (within float rounding; the same noise stream), from
        the sensor's state now, which it leaves as those reads would. ``t_s`` (T,) s, increasing;
        ``normal_n``, ``tangential_n`` (N), ``slip_m_s`` (m/s) and ``in_contact`` (bool) of shape (T, F)
        for the ``n_fingertips`` instrumented fingertips; ``contact_point_m`` (T, F, 3) m, in the
        fingertip frame (see the module doc).
        """
        F = self.n_fingertips
        t = as_array("soft_fingertip.read_record t_s", t_s, (None,))
        T = t.shape[0]
        loads = [as_array(f"soft_fingertip.read_record {name}", x, (T, F))
                 for name, x in (("normal_n", normal_n), ("tangential_n", tangential_n), ("slip_m_s", slip_m_s))]
        on = np.asarray(in_contact)
        if on.shape != (T, F) or on.dtype != bool:
            raise DataError(f"soft_fingertip.read_record in_contact: expected bool of shape ({T}, {F}), got "
                            f"{on.dtype} {on.shape}")
        point = as_array("soft_fingertip.read_record contact_point_m", contact_point_m, (T, F, 3))
        if T == 0:
            return np.zeros((0, self.n_receptors))
        return self._run(t, on, *loads, point).reshape(T, -1)

    def fit_nodes(self, volts: np.ndarray, baseline_ticks: int = 5) -> ReceptorNodes:
        """The node transform fitted on a record ``volts`` (T, R) that starts without contact.

        The baseline is the mean of the first ``baseline_ticks`` samples; the scale of each receptor
        is its maximum ``|V - baseline|`` over the record (the paper: "normalized by the maximum value
        over time").
        """
        v = as_array("soft_fingertip.fit_nodes volts", volts, (None, self.n_receptors))
        if not 1 <= baseline_ticks < v.shape[0]:
            raise DataError(f"soft_fingertip.fit_nodes: baseline_ticks={baseline_ticks} must be in "
                            f"[1, {v.shape[0] - 1}] for a record of {v.shape[0]} ticks")
        base = v[:baseline_ticks].mean(axis=0)
        lsb = 2 * self.rail_v / (2**self.adc_bits - 1)
        scale = np.maximum(np.abs(v - base).max(axis=0), lsb)
        return ReceptorNodes(base, scale, self.is_strain.copy(), self.pvdf_threshold)

    def saturated(self, volts: np.ndarray) -> np.ndarray:
        """Bool per output: did the record ``volts`` (T, R) reach the amplifier's rails?"""
        v = as_array("soft_fingertip.saturated volts", volts, (None, self.n_receptors))
        lsb = 2 * self.rail_v / (2**self.adc_bits - 1)
        return np.abs(v).max(axis=0) >= self.rail_v - lsb

    # --- model ----------------------------------------------------------------------------------

    def _run(self, t: np.ndarray, on: np.ndarray, fn: np.ndarray, ft: np.ndarray, slip: np.ndarray,
             point: np.ndarray) -> np.ndarray:
        """The receptor model over T recorded ticks: voltages (T, F, 24) V, the state moved on past the last.

        ``t`` (T,) s; ``on`` (T, F) bool; ``fn``, ``ft`` (N), ``slip`` (m/s) (T, F); ``point`` (T, F, 3) m. The
        episode's first tick (no period yet: the filters start there) is a pass of its own.
        """
        T, F = on.shape
        prev = self._t_prev
        times = t if prev is None else np.concatenate([[prev], t])
        dt = np.diff(times)                           # (T - 1,) from the episode's first tick, else (T,)
        if dt.size and not (dt > 0).all():
            k = int(np.argmin(dt > 0))
            raise DataError(f"soft_fingertip.read: time must increase between ticks; got t_s={times[k + 1]} after "
                            f"{times[k]} (call reset() for a new episode)")
        if self._untouched is not None:  # the pad centre: where each fingertip first touches
            for f in np.flatnonzero(on.any(axis=0) & np.array(self._untouched)):
                self._touched(int(f), tuple(point[on[:, f].argmax(), f].tolist()))
        rel = (point - np.array(self._origin_m)) * on[..., None]  # from the pad centre, 0 without contact
        fn, ft, slip = fn * on, ft * on, slip * on
        moved = slip * (np.r_[0.0, dt] if prev is None else dt)[:, None]   # nothing on the episode's first tick
        slip_x = np.cumsum(np.concatenate([[self._slip_x_m], moved]), axis=0)[1:]  # tick after tick, as read() adds
        self._slip_x_m = slip_x[-1].tolist()
        noise = self._rng.standard_normal((T, F * (1 + RECEPTORS_PER_FINGERTIP)))
        phase = -self._phase * np.where(np.arange(T) % 2 == 0, 1.0, -1.0)[:, None]   # alternating tick by tick
        self._phase = float(phase[-1, 0])
        burst = phase * (1.0 + 0.3 * noise[:, :F])
        yz = rel[..., 1:3]
        loads = np.concatenate([np.ones((T, F, 1)), yz, np.square(yz).sum(axis=-1, keepdims=True),
                                np.stack([fn, ft, ft * slip / (slip + self.slip_ref_m_s) * burst, slip_x], axis=-1)],
                               axis=-1)
        unit_noise = noise[:, F:].reshape(T, F, -1)
        if prev is not None:
            return self._receptors(loads, unit_noise, dt, t[-1])
        head = self._receptors(loads[:1], unit_noise[:1], None, t[0])
        if T == 1:
            return head
        return np.concatenate([head, self._receptors(loads[1:], unit_noise[1:], dt, t[-1])])

    def _touched(self, f: int, point_m: tuple[float, float, float]) -> None:
        """Fingertip ``f`` touches for the first time, at ``point_m`` (its pad centre from now on)."""
        self._origin_m[f] = point_m
        self._untouched[f] = False
        if not any(self._untouched):
            self._untouched = None

    def _receptors(self, loads: np.ndarray, unit_noise: np.ndarray, dt: np.ndarray | float | None,
                   t_last: float) -> np.ndarray:
        """One pass of the receptor model over T ticks: voltages (T, F, 24) V (terms: :func:`_model_factors`).

        ``loads`` (T, F, 8): each tick's loads per fingertip as the model's map takes them; ``unit_noise`` (T, F,
        24): the ADC's noise, standard normal; ``dt``: each tick's period (s), (T,) or a float for one tick, None
        for the episode's first tick (then T = 1). The low-pass filters run as a scan over the ticks
        (:func:`first_order_lag`).
        """
        c = self._coef
        R = RECEPTORS_PER_FINGERTIP
        T = loads.shape[0]
        terms = (c["map"] @ loads[..., None])[..., 0]                                  # (T, F, 288)
        q = c["h2_m2"] / terms[..., :R]
        kernel = q * q * np.sqrt(q)                      # the contact's local stress, 1 right under it (T, F, 24)
        waves = np.sin(terms[..., 6 * R:]) @ c["wave_sum"]                             # the texture (T, F, 24)
        strain = terms[..., R:2 * R] + kernel * (terms[..., 2 * R:3 * R] + terms[..., 3 * R:4 * R] * waves)  # N
        stick_slip = terms[..., 4 * R:5 * R] + kernel * terms[..., 5 * R:6 * R]                              # V
        # the rubber's low-pass and the PVDF's rate, then the amplifier: in ADC steps above -rail_v
        if dt is None:  # the filters start at the strain and at no stick-slip
            strain_lp, slip_lp = strain, np.zeros_like(stick_slip)
            level = c["w_strain"] * strain_lp + c["level0"]
        else:
            a = self._lag_factors(dt)
            previous = self._strain_lp
            strain_lp = first_order_lag(strain, a, previous)
            slip_lp = first_order_lag(stick_slip, a, self._slip_lp)
            before = previous if T == 1 else np.concatenate([previous, strain_lp[:-1]])
            level = (c["w_strain"] * strain_lp + self._rate_weights(dt) * (strain_lp - before)
                     + c["w_slip"] * slip_lp + c["level0"])
        self._strain_lp, self._slip_lp, self._t_prev = strain_lp[-1:], slip_lp[-1:], float(t_last)
        return self._digitise(level, unit_noise)

    def _lag_factors(self, dt: np.ndarray | float) -> np.ndarray:
        """The low-pass factors ``a = 1 - exp(-dt / tau)`` per tick and receptor, (T, F, 24); for one tick (a float
        ``dt``) of the period before, the same array again."""
        tau = self._coef["tau_s"]
        if not isinstance(dt, float):
            return 1.0 - np.exp(-dt[:, None, None] / tau)
        if dt != self._filter_dt_s:  # the factors of this period (the same every tick)
            self._filter_dt_s, self._filter_a = dt, 1.0 - np.exp(-dt / tau)
            self._rate_w = self._coef["w_rate"] / dt
        return self._filter_a

    def _rate_weights(self, dt: np.ndarray | float) -> np.ndarray:
        """The weight of each tick's change of the low-passed strain (V per N): the PVDF's gains over the period."""
        if not isinstance(dt, float):
            return self._coef["w_rate"] / dt[:, None, None]
        return self._rate_w

    def _digitise(self, level: np.ndarray, unit_noise: np.ndarray) -> np.ndarray:
        """White noise, the rails and the ADC's levels on ``level`` (the amplifier's output in ADC steps above
        ``-rail_v``); ``unit_noise``: standard normal, alike. Volts (V)."""
        c = self._coef
        noisy = level + c["noise_steps"] * unit_noise
        clipped = np.minimum(np.maximum(noisy, 0.0), c["top_steps"])  # np.clip's values, without its overhead
        return np.rint(clipped) * c["lsb_v"] - self.rail_v


def first_order_lag(x: np.ndarray, a: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """The first-order low-pass ``y[k] = y[k-1] + a[k] (x[k] - y[k-1])`` over the first axis (ticks), from
    ``y[-1] = y0``, in ``ceil(log2 T)`` array passes (a parallel prefix scan of ``y[k] = b[k] y[k-1] + c[k]``).

    ``x`` (T, ...); ``a`` broadcastable to it, in [0, 1]; ``y0`` broadcastable to ``x[0]``. One tick is the
    recursion itself; longer records equal it within float rounding.
    """
    if x.shape[0] == 1:
        return y0 + a * (x - y0)
    b = np.broadcast_to(1.0 - a, x.shape).copy()
    c = a * x
    s = 1
    while s < x.shape[0]:
        c[s:] = b[s:] * c[:-s] + c[s:]   # the right sides are evaluated before the slices are written
        b[s:] = b[s:] * b[:-s]
        s *= 2
    return b * y0 + c


def _place_receptors(cfg: SoftFingertip) -> dict[str, np.ndarray]:
    """Random receptor places, orientations, gains and offsets, arrays of shape (F, 24)."""
    rng = np.random.default_rng([cfg.placement_seed, 0x7ADA])
    shape = (cfg.n_fingertips, RECEPTORS_PER_FINGERTIP)
    idx = np.arange(RECEPTORS_PER_FINGERTIP)
    is_strain = idx < 2 * N_PER_KIND_LAYER
    outer = (idx // N_PER_KIND_LAYER) % 2 == 1
    skin_gap = min(0.0005, 0.25 * (cfg.radius_m - cfg.layer_boundary_m))
    lo = np.where(outer, cfg.layer_boundary_m, cfg.rod_radius_m)
    hi = np.where(outer, cfg.radius_m - skin_gap, cfg.layer_boundary_m)
    r = lo + (hi - lo) * rng.uniform(size=shape)
    u = (r - cfg.rod_radius_m) / (cfg.radius_m - cfg.rod_radius_m)
    tau = cfg.tau_surface_s + (cfg.tau_deep_s - cfg.tau_surface_s) * (1.0 - u)
    gain = np.exp(cfg.gain_spread * rng.standard_normal(shape))
    layout = {
        "is_strain": is_strain,
        "r_m": r,
        "u": u,
        "h_m": cfg.radius_m - r,
        "phi": rng.uniform(-np.pi / 2, np.pi / 2, shape),
        "z_m": rng.uniform(-0.25, 0.25, shape) * cfg.length_m,
        "theta": rng.uniform(-np.pi / 2, np.pi / 2, shape),
        "axial": rng.uniform(-0.5, 0.5, shape),
        "modulus": np.where(outer, cfg.outer_hardness_ratio, 1.0) * np.ones(shape),
        "tau_s": tau,
        "gain": gain,
        "offset_v": np.where(is_strain, 1.0, 0.2) * cfg.offset_v * rng.standard_normal(shape),
        "tex_wavelength_m": rng.uniform(0.0003, 0.003, (*shape, _N_TEXTURE_WAVES)),
        "tex_phase": rng.uniform(0, 2 * np.pi, (*shape, _N_TEXTURE_WAVES)),
    }
    # the model's constant factors, computed once (the same floats as computed each tick)
    phi, theta = layout["phi"], layout["theta"]
    layout.update({"1-u": 1.0 - u, "cos_phi_cos_2theta": np.cos(phi) * np.cos(2 * theta), "cos_theta": np.cos(theta),
                   "sin_theta": np.sin(theta), "y_m": cfg.radius_m * phi,
                   "h2_m2": layout["h_m"] ** 2 + cfg.contact_radius_m**2})
    return layout


def _model_factors(cfg: SoftFingertip, lay: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The receptor model's constant factors, computed once from the layout: arrays (1, F, 24) and the ``map``.

    Per fingertip, a tick's loads ``v = [1, y, z, y^2 + z^2, fn, ft, s, x]`` (the contact point from the pad centre
    along and across the pad, m; the normal and tangential force, N; the stick-slip strength times its burst, N;
    the distance slid, m) map linearly (``map`` (F, 288, 8)) onto each receptor's terms:

    - ``h2 + d^2``: its depth plus the patch radius, squared, plus its squared distance to the contact along the
      skin (m^2); the contact kernel is ``(h2 / (h2 + d^2))^2.5``, Boussinesq-like: deep receptors see a broad,
      smooth field, shallow ones only what is right above them;
    - the rod's bending (``fn``, ``ft`` by the side and orientation; deep receptors), the local stress under the
      contact and the texture (times the kernel; shallow ones), all over the layer's modulus: the static strain
      (N) = ``bend + kernel * (local + texture * waves)``;
    - the stick-slip's coupling (V) = ``base + kernel * near``;
    - the phases of the object's texture under the receptor after sliding ``x`` (6 per receptor), whose sines
      summed are ``waves``.

    The output before the ADC (``level``, in ADC steps above ``-rail_v``) = ``w_strain * strain_lp + w_rate *
    d(strain_lp) / dt + w_slip * slip_lp + level0``: a strain gauge reads its low-passed strain, a PVDF film its
    rate plus the stick-slip, through its amplifier's gain and offset.
    """
    u, mod, strain = lay["u"], lay["modulus"], lay["is_strain"]
    pvdf = ~strain
    F, R = u.shape
    tex_k = 2 * np.pi / lay["tex_wavelength_m"]
    y, z, h2 = lay["y_m"], lay["z_m"], lay["h2_m2"]
    m = np.zeros((F, 6 * R + R * _N_TEXTURE_WAVES, _N_LOADS))
    rows = [slice(k * R, (k + 1) * R) for k in range(6)]
    m[:, rows[0], 0], m[:, rows[0], 1], m[:, rows[0], 2], m[:, rows[0], 3] = h2 + y**2 + z**2, -2 * y, -2 * z, 1.0
    m[:, rows[1], 4], m[:, rows[1], 5] = (1.0 - u) * lay["cos_phi_cos_2theta"] / mod, (1.0 - u) * lay["axial"] / mod
    m[:, rows[2], 4], m[:, rows[2], 5] = u * lay["cos_theta"] / mod, u * lay["sin_theta"] / mod
    m[:, rows[3], 4] = cfg.texture_gain * u**2 * _TEXTURE_RMS / mod
    m[:, rows[4], 6] = cfg.stick_slip_gain_v_per_n * 0.3 / mod
    m[:, rows[5], 6] = cfg.stick_slip_gain_v_per_n * u / mod
    m[:, 6 * R:, 0] = (tex_k * z[..., None] + lay["tex_phase"]).reshape(F, -1)
    m[:, 6 * R:, 7] = tex_k.reshape(F, -1)
    lsb = 2 * cfg.rail_v / (2**cfg.adc_bits - 1)  # the ADC's step (V); the amplifier's output in steps above -rail_v
    factors = {
        "h2_m2": h2, "tau_s": lay["tau_s"], "level0": (lay["offset_v"] + cfg.rail_v) / lsb,
        "w_strain": lay["gain"] * cfg.strain_gain_v_per_n * strain / lsb,
        "w_rate": lay["gain"] * cfg.pvdf_gain_v_s_per_n * pvdf / lsb, "w_slip": lay["gain"] * pvdf / lsb,
    }
    # (1, F, 24): the shape of one tick's arrays, so a tick's passes broadcast nothing
    out = {k: np.ascontiguousarray(np.broadcast_to(v, (F, R))[None]) for k, v in factors.items()}
    out.update(map=m, wave_sum=np.repeat(np.eye(R), _N_TEXTURE_WAVES, axis=0), lsb_v=lsb, noise_steps=cfg.noise_v / lsb,
               top_steps=2 * cfg.rail_v / lsb)
    return out
