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

__all__ = ["SoftFingertip", "ReceptorNodes", "RECEPTORS_PER_FINGERTIP"]

N_PER_KIND_LAYER = 6
RECEPTORS_PER_FINGERTIP = 4 * N_PER_KIND_LAYER
_N_TEXTURE_WAVES = 6    # sinusoids in the object's roughness profile
_TEXTURE_RMS = np.sqrt(2.0 / _N_TEXTURE_WAVES)  # scales their sum to RMS 1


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
        self._texture_u2 = self.texture_gain * self._layout["u"] ** 2  # the texture term's constant factor (F, 24)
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

    # --- episode --------------------------------------------------------------------------------

    def reset(self, seed: int) -> None:
        """Start an episode: a new noise and stick-slip stream from ``seed``; filters cleared."""
        self._rng = np.random.default_rng([int(seed), self.placement_seed, 0x50F7])
        self._t_prev: float | None = None
        self._strain_lp: np.ndarray | None = None   # low-passed strain (F, 24), force units (N)
        self._slip_lp = np.zeros((self.n_fingertips, RECEPTORS_PER_FINGERTIP))
        self._slip_x_m = np.zeros(self.n_fingertips)
        self._origin_m = np.zeros((self.n_fingertips, 3))  # first contact point per fingertip (F, 3) m, 0 before
        self._untouched: np.ndarray | None = np.ones(self.n_fingertips, bool)  # None once every one has touched
        self._filter_dt_s: float | None = None      # the period (s) the low-pass coefficients _filter_a are for
        self._filter_a: np.ndarray | None = None
        self._phase = 1.0

    def read(self, contacts: Sequence[ContactState]) -> np.ndarray:
        """Receptor voltages (V) for this control tick, shape ``(24 * n_fingertips,)``.

        ``contacts`` are the robot's fingertip contact states of this tick; the first
        ``n_fingertips`` are instrumented. Ticks must come in increasing time.
        """
        load = self._load(contacts)
        t = float(contacts[0].t_s)
        dt = None if self._t_prev is None else t - self._t_prev
        if dt is not None and dt <= 0:
            raise DataError(f"soft_fingertip.read: time must increase between ticks; got t_s={t} after "
                            f"{self._t_prev} (call reset() for a new episode)")
        if dt is not None:
            self._slip_x_m += load["slip"] * dt
        kernel = self._kernel(load["point"])
        strain = self._static_strain(load, kernel)
        stick_slip = self._stick_slip(load, kernel)
        if dt is None:
            self._strain_lp, rate = strain, np.zeros_like(strain)
            self._slip_lp = np.zeros_like(stick_slip)
        else:
            if dt != self._filter_dt_s:  # the low-pass coefficients of this period (the same every tick)
                self._filter_dt_s, self._filter_a = dt, 1.0 - np.exp(-dt / self._layout["tau_s"])
            a = self._filter_a
            previous = self._strain_lp
            self._strain_lp = previous + a * (strain - previous)
            self._slip_lp = self._slip_lp + a * (stick_slip - self._slip_lp)
            rate = (self._strain_lp - previous) / dt
        self._t_prev = t
        lay = self._layout
        physical = np.where(lay["is_strain"],
                            self.strain_gain_v_per_n * self._strain_lp,
                            self.pvdf_gain_v_s_per_n * rate + self._slip_lp)
        return self._digitise(lay["gain"] * physical + lay["offset_v"]).reshape(-1)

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

    def _load(self, contacts: Sequence[ContactState]) -> dict[str, np.ndarray]:
        if len(contacts) < self.n_fingertips:
            raise DataError(f"soft_fingertip.read: {self.n_fingertips} instrumented fingertips need "
                            f"{self.n_fingertips} contact states, got {len(contacts)}")
        used = contacts[: self.n_fingertips]
        for c in used:
            if not isinstance(c, ContactState):
                raise DataError(f"soft_fingertip.read: expected ContactState, got {type(c).__name__}")
        on, fn, ft, slip = np.array([(c.in_contact, c.normal_force_n, c.tangential_force_n, c.slip_velocity_m_s)
                                     for c in used], dtype=np.float64).T
        point = np.array([c.contact_point_m for c in used])
        if self._untouched is not None:  # until every fingertip has touched once
            first = on.astype(bool) & self._untouched
            if first.any():
                self._origin_m[first] = point[first]
                self._untouched = self._untouched & ~first
                if not self._untouched.any():
                    self._untouched = None
        return {"fn": on * fn, "ft": on * ft, "slip": on * slip,
                "point": np.where(on[:, None] > 0, point - self._origin_m, 0.0)}

    def _static_strain(self, load: dict[str, np.ndarray], kernel: np.ndarray) -> np.ndarray:
        """Strain at every receptor, in force units (N), shape (F, 24); ``kernel``: :meth:`_kernel` (F, 24)."""
        lay = self._layout
        fn, ft = load["fn"][:, None], load["ft"][:, None]
        bend = lay["1-u"] * (lay["cos_phi_cos_2theta"] * fn + lay["axial"] * ft)
        local = lay["u"] * kernel * (lay["cos_theta"] * fn + lay["sin_theta"] * ft)
        texture = self._texture_u2 * kernel * fn * self._roughness()
        return (bend + local + texture) / lay["modulus"]

    def _kernel(self, point_m: np.ndarray) -> np.ndarray:
        """Local stress under the contact patch at each receptor, 1 right under it (F, 24).

        Boussinesq-like decay with the distance along the skin, relative to depth plus patch radius:
        deep receptors see a broad, smooth field; shallow ones only what is right above them.
        """
        lay = self._layout
        dy = lay["y_m"] - point_m[:, 1:2]
        dz = lay["z_m"] - point_m[:, 2:3]
        h2 = lay["h2_m2"]
        return (h2 / (h2 + dy**2 + dz**2)) ** 2.5

    def _roughness(self) -> np.ndarray:
        """The object's texture under each receptor after ``slip_x_m`` of sliding, RMS 1 (F, 24)."""
        lay = self._layout
        x = self._slip_x_m[:, None, None] + lay["z_m"][..., None]                     # (F, 24, 1)
        waves = np.sin(2 * np.pi * x / lay["tex_wavelength_m"] + lay["tex_phase"])
        return waves.sum(axis=-1) * _TEXTURE_RMS

    def _stick_slip(self, load: dict[str, np.ndarray], kernel: np.ndarray) -> np.ndarray:
        """PVDF voltage of stick-slip micro-vibration (V), shape (F, 24); ``kernel``: :meth:`_kernel` (F, 24).
        The strain gauges' entries are computed alike and never read (:meth:`read` takes them from the strain)."""
        lay = self._layout
        strength = load["ft"] * load["slip"] / (load["slip"] + self.slip_ref_m_s)      # (F,)
        self._phase = -self._phase  # the vibration is faster than the control rate: it aliases
        burst = self._phase * (1.0 + 0.3 * self._rng.standard_normal(strength.shape))
        coupling = 0.3 + lay["u"] * kernel
        return self.stick_slip_gain_v_per_n * (strength * burst)[:, None] * coupling / lay["modulus"]

    def _digitise(self, volts: np.ndarray) -> np.ndarray:
        noisy = volts + self.noise_v * self._rng.standard_normal(volts.shape)
        clipped = np.minimum(np.maximum(noisy, -self.rail_v), self.rail_v)  # np.clip's values, without its overhead
        lsb = 2 * self.rail_v / (2**self.adc_bits - 1)
        return np.rint((clipped + self.rail_v) / lsb) * lsb - self.rail_v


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
