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
those, and the rubber's low-pass is a scan over the ticks (:func:`low_pass_scan`). ``read`` gives the values
of the model written as separate passes per tick (the load, static strain, stick-slip, roughness, kernel,
low-pass and digitising), within float rounding of the analog values; the ADC's levels are the same unless an
analog value lies within rounding of a level's edge (``tests/sensors/test_soft_fingertip.py`` keeps that model
as its reference). Where numba is installed (``sensor.kernel``: auto, numba or numpy), a read tick after the
episode's first runs instead as one compiled loop over the receptors (:mod:`sensors.receptor_kernel`): the same
arithmetic, within float rounding, and the same ADC levels. ``python bench/gym.py`` times them against the other
peers of a tick.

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
from typing import Literal

import numpy as np

from forcelfd.errors import ConfigError, DataError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.types import ContactState, as_array
from sensors import receptor_kernel

__all__ = ["SoftFingertip", "ReceptorNodes", "RECEPTORS_PER_FINGERTIP", "low_pass_scan"]

N_PER_KIND_LAYER = 6
RECEPTORS_PER_FINGERTIP = 4 * N_PER_KIND_LAYER
_N_TEXTURE_WAVES = 6    # sinusoids in the object's roughness profile
_TEXTURE_RMS = np.sqrt(2.0 / _N_TEXTURE_WAVES)  # scales their sum to RMS 1
# the rows of the model's terms per receptor (_model_factors) and of the filters' state
_HD2, _BEND, _SLIP_BASE, _LOCAL, _SLIP_NEAR, _TEXTURE, _WAVES = 0, 1, 2, 3, 4, 5, 6
_TERM_ROWS = _WAVES + _N_TEXTURE_WAVES
_LP, _RATE, _ONE, _NOISE, _STATE_ROWS = 0, 2, 4, 5, 6
_PERIODS_KEPT = 64      # tick periods whose low-pass factors a sensor keeps (a simulation has a few)
_N_LOADS = 8            # a tick's loads per fingertip, as the receptor model maps them (_model_factors)
_DRAW_BLOCK = 64        # ticks of noise a sensor draws ahead (SoftFingertip._next_draws)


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
    kernel: Literal["auto", "numba", "numpy"] = param("auto", doc="a read tick's model: compiled (numba, "
                                                      "pip install '.[fast]'), numpy, or numba where installed")

    def __post_init__(self) -> None:
        if not self.rod_radius_m < self.layer_boundary_m < self.radius_m:
            raise ConfigError(f"sensor: need rod_radius_m < layer_boundary_m < radius_m, got "
                              f"{self.rod_radius_m} < {self.layer_boundary_m} < {self.radius_m} m")
        if self.tau_deep_s < self.tau_surface_s:
            raise ConfigError(f"sensor.tau_deep_s: got {self.tau_deep_s} s, expected >= tau_surface_s "
                              f"= {self.tau_surface_s} s (deeper receptors are low-passed more)")
        if self.kernel not in ("auto", "numba", "numpy"):
            raise ConfigError(f"sensor.kernel: got {self.kernel!r}, expected auto, numba or numpy")
        if self.kernel == "numba" and not receptor_kernel.available():
            raise ConfigError("sensor.kernel=numba: numba is not installed (pip install '.[fast]'); use kernel=auto "
                              "or numpy")
        self._compiled = self.kernel == "numba" or (self.kernel == "auto" and receptor_kernel.available())
        if self._compiled:  # compiled now, once per process (tick_kernel): a process forked from this one inherits it
            receptor_kernel.tick_kernel()
        self._layout = _place_receptors(self)
        self._coef = _model_factors(self, self._layout)
        self._tick_buffers: dict[str, np.ndarray] | None = None
        self._by_period: dict[float, tuple] = {}  # period (s) -> low-pass, output weights, the compiled loop's inputs
        F = self.n_fingertips
        # the filters' state per fingertip and receptor: the low-passed strain (N) and stick-slip (V), this tick's
        # change of each, a row of ones (the amplifier's offset) and the tick's ADC noise; rows of one buffer,
        # (1, F, 6, 24), set again in place at each reset (the compiled loop's inputs hold its view)
        self._state = np.zeros((1, F, _STATE_ROWS, RECEPTORS_PER_FINGERTIP))
        self._state_tick = self._state[0]  # (F, 6, 24): the compiled loop's view
        self._loads_buf = np.empty((F, _N_LOADS))  # a read tick's loads, for the compiled loop
        self.reset(0)

    # --- receptor description -------------------------------------------------------------------

    @property
    def compiled(self) -> bool:
        """Whether a read tick of a period runs the compiled loop (``kernel``: numba, or auto with numba installed)."""
        return self._compiled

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
        self._state[...] = 0.0  # the filters at rest
        self._state[:, :, _ONE] = 1.0
        self._draws = np.empty((0, F * (1 + RECEPTORS_PER_FINGERTIP)))  # a block of the next ticks' draws (_next_draws)
        self._draw_i = 0
        self._slip_x_m = [0.0] * F                                     # distance slid per fingertip (m)
        self._origin_m = [(0.0, 0.0, 0.0)] * F  # first contact point per fingertip (m), 0 before
        self._untouched: list[bool] | None = [True] * F  # None once every one has touched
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
        i = self._draw_i  # the next tick's draws (_next_draws's common case, written out: a call a tick less)
        if i < self._draws.shape[0]:
            self._draw_i = i + 1
            draws = self._draws[i]
        else:
            draws = self._next_draws(1)[0]
        bursts = draws[:F].tolist()
        self._phase = phase = -self._phase
        loads = []
        for f, (c, z) in enumerate(zip(used, bursts)):  # the one or two fingertips' scalars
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
        if dt is not None and self._compiled:
            return self._compiled_tick(loads, draws, dt, t)
        return self._receptors(np.array([loads]), draws[F:].reshape(1, F, -1), dt, t).reshape(-1)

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
        noise = self._next_draws(T)
        phase = -self._phase * np.where(np.arange(T) % 2 == 0, 1.0, -1.0)[:, None]   # alternating tick by tick
        self._phase = float(phase[-1, 0])
        burst = phase * (1.0 + 0.3 * noise[:, :F])
        yz = rel[..., 1:3]
        loads = np.concatenate([np.ones((T, F, 1)), yz, np.square(yz).sum(axis=-1, keepdims=True),
                                np.stack([fn, ft, ft * slip / (slip + self.slip_ref_m_s) * burst, slip_x], axis=-1)],
                               axis=-1)
        unit_noise = noise[:, F:].reshape(T, F, -1)
        if dt.size == 1:  # a pass of one tick takes its period as a float (the one-tick branch of _receptors)
            dt = float(dt[0])
        if prev is not None:
            return self._receptors(loads, unit_noise, dt, t[-1])
        head = self._receptors(loads[:1], unit_noise[:1], None, t[0])
        if T == 1:
            return head
        return np.concatenate([head, self._receptors(loads[1:], unit_noise[1:], dt, t[-1])])

    def _next_draws(self, n_ticks: int) -> np.ndarray:
        """The next ``n_ticks`` ticks' standard-normal draws (n_ticks, F * 25): each tick's stick-slip bursts (F), then
        its ADC noise (F * 24). Served from a block drawn ahead, so a tick of :meth:`read` costs no draw of its own; the
        values are the noise stream's in its order, however the ticks are read."""
        i, block = self._draw_i, self._draws
        if i + n_ticks <= block.shape[0]:
            self._draw_i = i + n_ticks
            return block[i:i + n_ticks]
        rest = block[i:]
        if n_ticks == 1:  # a new block for the next reads
            self._draws = self._rng.standard_normal((_DRAW_BLOCK, block.shape[1]))
            self._draw_i = 1
            return self._draws[:1]
        self._draws, self._draw_i = block[:0], 0  # a record: the rest of the block, then its own draws
        return np.concatenate([rest, self._rng.standard_normal((n_ticks - rest.shape[0], block.shape[1]))])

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
        24): the ADC's noise, standard normal; ``dt``: each tick's period (s), (T,) or a float for one tick, None for
        the episode's first tick (then T = 1). Every stage writes into the buffers of :meth:`_buffers`
        (one tick's are kept), so a tick is a fixed sequence of array operations; the low-pass filters of a
        longer record run as a scan over its ticks (:func:`low_pass_scan`).
        """
        c = self._coef
        T = loads.shape[0]
        b = self._buffers(T)
        terms = b["terms"]                                         # (T, F, 12, 24): the rows of _model_factors
        np.matmul(c["map"], loads[..., None], out=b["terms_col"])
        kernel = b["kernel"]                                       # (T, F, 1, 24)
        np.power(terms[:, :, _HD2:_HD2 + 1], -2.5, out=kernel)     # the contact's local stress, 1 right under it
        waves = b["waves"]
        np.sin(terms[:, :, _WAVES:], out=b["sines"])
        np.add.reduce(b["sines"], axis=2, out=waves)               # the texture under each receptor (T, F, 24)
        np.multiply(terms[:, :, _TEXTURE], waves, out=waves)
        near = terms[:, :, _LOCAL:_LOCAL + 2]                      # the local stress and texture; the stick-slip's
        np.add(near[:, :, 0], waves, out=near[:, :, 0])
        np.multiply(near, kernel, out=near)
        inputs = b["inputs"]                                       # (T, F, 2, 24): static strain (N), stick-slip (V)
        np.add(terms[:, :, _BEND:_BEND + 2], near, out=inputs)
        if T == 1:
            state = self._state
            state[:, :, _NOISE] = unit_noise
            if dt is None:  # the episode's first tick: the filters start at the strain and at no stick-slip
                state[:, :, _LP] = inputs[:, :, 0]
                state[:, :, _LP + 1] = 0.0
                state[:, :, _RATE:_RATE + 2] = 0.0
                weights = c["w_first"]
            else:
                a, weights, _ = self._period(dt)
                change = state[:, :, _RATE:_RATE + 2]
                np.subtract(inputs, state[:, :, _LP:_LP + 2], out=change)
                np.multiply(change, a, out=change)
                np.add(state[:, :, _LP:_LP + 2], change, out=state[:, :, _LP:_LP + 2])
            rows = state
        else:  # the filters over the record's ticks as a scan, from the state before it
            rows = np.empty((T, *self._state.shape[1:]))
            a = 1.0 - np.exp(-dt[:, None, None, None] / c["tau_s"])
            lp = rows[:, :, _LP:_LP + 2]
            lp[:] = low_pass_scan(inputs, a, self._state[:, :, _LP:_LP + 2])
            rows[:, :, _RATE:_RATE + 2] = lp - np.concatenate([self._state[:, :, _LP:_LP + 2], lp[:-1]])
            rows[:, :, _ONE] = 1.0
            rows[:, :, _NOISE] = unit_noise
            weights = np.broadcast_to(c["w_first"], rows.shape).copy()
            weights[:, :, _RATE] = c["w_rate"][:, :, 0] / dt[:, None, None]
            self._state[:, :, :_ONE] = rows[-1:, :, :_ONE]
        self._t_prev = float(t_last)
        # the amplifier (in ADC steps above -rail_v), its noise, the rails and the ADC's levels
        level = b["level"]
        np.multiply(rows, weights, out=b["products"])
        np.add.reduce(b["products"], axis=2, out=level)
        np.maximum(level, 0.0, out=level)
        np.minimum(level, c["top_steps"], out=level)              # np.clip's values, without its overhead
        np.rint(level, out=level)
        out = level * c["lsb_v"]
        out -= self.rail_v
        return out

    def _compiled_tick(self, loads: list[tuple[float, ...]], draws: np.ndarray, dt: float, t_last: float) -> np.ndarray:
        """A read tick of a period through the compiled loop (:mod:`sensors.receptor_kernel`): the same state and
        voltages (F * 24,) V as the numpy pass of :meth:`_receptors`. ``loads``: the tick's loads per fingertip (F
        tuples of 8); ``draws`` (F * 25,): the tick's bursts, then its ADC noise."""
        kernel, inputs = self._period(dt)[2]
        self._loads_buf[:] = loads  # the loop reads the loads from there (one assignment, no new array)
        out = np.empty(self.n_fingertips * RECEPTORS_PER_FINGERTIP)
        kernel(*inputs, draws, out)
        self._t_prev = t_last
        return out

    def _buffers(self, T: int) -> dict[str, np.ndarray]:
        """The arrays a pass over T ticks writes into (those of one tick made once, a longer record's each time)."""
        if T == 1 and self._tick_buffers is not None:
            return self._tick_buffers
        F, R = self.n_fingertips, RECEPTORS_PER_FINGERTIP
        col = np.empty((T, F, _TERM_ROWS * R, 1))
        b = {"terms_col": col, "terms": col.reshape(T, F, _TERM_ROWS, R), "kernel": np.empty((T, F, 1, R)),
             "sines": np.empty((T, F, _N_TEXTURE_WAVES, R)), "waves": np.empty((T, F, R)),
             "inputs": np.empty((T, F, 2, R)), "products": np.empty((T, F, _STATE_ROWS, R)),
             "level": np.empty((T, F, R))}
        if T == 1:
            self._tick_buffers = b
        return b

    def _period(self, dt: float) -> tuple:
        """The low-pass factors ``a = 1 - exp(-dt / tau)`` (1, F, 1, 24), the output weights of the state's rows
        (1, F, 6, 24; the PVDF's rate over ``dt``) and, where the compiled loop runs, the loop and its inputs before
        a tick's draws (the period's model as :func:`sensors.receptor_kernel.pack` lays it out, the loads buffer, the
        state, the ADC's constants; else None) of a tick of ``dt`` (s), computed once per period: a simulation's
        ticks have a few periods, equal to the last bit."""
        factors = self._by_period.get(dt)
        if factors is None:
            if len(self._by_period) >= _PERIODS_KEPT:
                self._by_period.clear()
            c = self._coef
            weights = c["w_first"].copy()
            weights[:, :, _RATE] = c["w_rate"][:, :, 0] / dt
            a = 1.0 - np.exp(-dt / c["tau_s"])
            compiled = None
            if self._compiled:
                compiled = (receptor_kernel.tick_kernel(), (*receptor_kernel.pack(c["map"], a[0, :, 0], weights[0]),
                                                            self._loads_buf, self._state_tick, c["top_steps"],
                                                            c["lsb_v"], self.rail_v))
            factors = self._by_period[dt] = (a, weights, compiled)
        return factors


def low_pass_scan(x: np.ndarray, a: np.ndarray, y0: np.ndarray) -> np.ndarray:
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
    layout.update({"cos_phi_cos_2theta": np.cos(phi) * np.cos(2 * theta), "cos_theta": np.cos(theta),
                   "sin_theta": np.sin(theta), "y_m": cfg.radius_m * phi,
                   "h2_m2": layout["h_m"] ** 2 + cfg.contact_radius_m**2})
    return layout


def _model_factors(cfg: SoftFingertip, lay: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The receptor model's constant factors, computed once from the layout.

    Per fingertip, a tick's loads ``v = [1, y, z, y^2 + z^2, fn, ft, s, x]`` (the contact point from the pad centre
    along and across the pad, m; the normal and tangential force, N; the stick-slip strength times its burst, N;
    the distance slid, m) map linearly (``map`` (F, 12 * 24, 8)) onto each receptor's terms, rows of 24:

    - ``h2 + d^2`` (m^2): its depth plus the patch radius, squared, plus its squared distance to the contact along
      the skin; the contact kernel is ``(h2 / (h2 + d^2))^2.5``, Boussinesq-like: deep receptors see a broad,
      smooth field, shallow ones only what is right above them;
    - the rod's bending (``fn``, ``ft`` by the side and orientation; deep receptors) and the stick-slip's base
      coupling; the local stress under the contact (shallow ones) and the stick-slip's near coupling, both times
      the kernel; the texture's depth, times the kernel and ``waves``: all over the layer's modulus, so the static
      strain (N) = ``bend + kernel * (local + texture * waves)`` and the stick-slip (V) = ``base + kernel * near``;
    - the phases of the object's texture under the receptor after sliding ``x`` (6 rows), whose sines summed are
      ``waves``.

    The output before the ADC (in ADC steps above ``-rail_v``) weighs the filters' state (``w_first``, per row:
    the low-passed strain and stick-slip, their change over the tick, the offset): a strain gauge reads its
    low-passed strain, a PVDF film its rate (``w_rate`` / dt) plus the stick-slip, through its amplifier.
    """
    u, mod, strain = lay["u"], lay["modulus"], lay["is_strain"]
    pvdf = ~strain
    F, R = u.shape
    tex_k = 2 * np.pi / lay["tex_wavelength_m"]                  # (F, 24, 6) rad/m
    y, z, h2 = lay["y_m"], lay["z_m"], lay["h2_m2"]
    m = np.zeros((F, _TERM_ROWS, R, _N_LOADS))
    m[:, _HD2, :, 0], m[:, _HD2, :, 1], m[:, _HD2, :, 2], m[:, _HD2, :, 3] = 1.0 + (y**2 + z**2) / h2, -2 * y / h2, \
        -2 * z / h2, 1.0 / h2
    m[:, _BEND, :, 4], m[:, _BEND, :, 5] = (1.0 - u) * lay["cos_phi_cos_2theta"] / mod, (1.0 - u) * lay["axial"] / mod
    m[:, _LOCAL, :, 4], m[:, _LOCAL, :, 5] = u * lay["cos_theta"] / mod, u * lay["sin_theta"] / mod
    m[:, _TEXTURE, :, 4] = cfg.texture_gain * u**2 * _TEXTURE_RMS / mod
    m[:, _SLIP_BASE, :, 6] = cfg.stick_slip_gain_v_per_n * 0.3 / mod
    m[:, _SLIP_NEAR, :, 6] = cfg.stick_slip_gain_v_per_n * u / mod
    m[:, _WAVES:, :, 0] = np.moveaxis(tex_k * z[..., None] + lay["tex_phase"], -1, 1)
    m[:, _WAVES:, :, 7] = np.moveaxis(tex_k, -1, 1)
    lsb = 2 * cfg.rail_v / (2**cfg.adc_bits - 1)  # the ADC's step (V)
    w = np.zeros((1, F, _STATE_ROWS, R))
    w[0, :, _LP] = lay["gain"] * cfg.strain_gain_v_per_n * strain / lsb
    w[0, :, _LP + 1] = lay["gain"] * pvdf / lsb
    w[0, :, _ONE] = (lay["offset_v"] + cfg.rail_v) / lsb
    w[0, :, _NOISE] = cfg.noise_v / lsb
    return {"map": m.reshape(F, _TERM_ROWS * R, _N_LOADS), "tau_s": lay["tau_s"][None, :, None],
            "w_first": w, "w_rate": (lay["gain"] * cfg.pvdf_gain_v_s_per_n * pvdf / lsb)[None, :, None],
            "lsb_v": lsb, "top_steps": 2 * cfg.rail_v / lsb}
