"""Hebbian sensor and motor networks of Tada, Hosoda & Asada (section III, eqs. 1-7).

Sensor network, from the strain-gauge nodes ``s_n`` (-1...1), the PVDF nodes ``p_k`` (0/1) and the
vision node ``v`` (+1 success, 0 hand stopped, -1 failure)::

    S^p = sum_k p_k w^p_k + v                      (1)  PVDF-vision node
    S^s = sum_n s_n w^s_n + S^p                    (2)  strain-vision node
    S^a = sum_n s^a_n w^s_n                        (3)  s^a: strain nodes at the instant of picking up
    dw^p_k = alpha p_k v                           (4)
    dw^s_n = beta s_n S^p (1 - S^a)                (5)

Motor network, with the desired value ``d = 1`` and the motor command ``m`` (+1 increase, -1 decrease
the grip; given while learning only)::

    S^m = (d - S^s) w^v + m                        (6)
    dw^v = gamma S^s m                             (7)

All weights start at zero. Each tick the outputs are computed from the current weights, then every
weight is updated from those same values.

Grip increments (:meth:`HebbianGraspLearner.grip_force`): the paper increases or decreases the grip
"discretely by a sign of the controller output" without giving the increment. ``grip_rule = "sign"``
is that rule: ``+-sign_step_n`` per tick by ``sign(S^m)``, up and down alike. The paper gives neither
the increment nor its hand's force resolution, so the step is sized for its timing: in its fig. 7 the
fingertip touches at 0.9 s and holds the cup from 1.8 s, about 1 s of rise; at the 100 Hz control
tick that is 100 steps, and the heaviest empty cup of bench/cup_water_grid.py (0.3 kg, friction 0.4)
needs m g / (2 mu) = 3.68 N per finger from the 0.3 N the fingers close with: (3.68 - 0.3) / 100 =
0.034 N, rounded to ``sign_step_n = 0.035`` N. The default ``grip_rule = "relative"`` departs from the
paper: the increase per tick is ``grip_step_n + grip_step_frac * F`` (mostly relative, so the same rule serves a cup that
needs 0.5 N and one that needs 6 N) and the decrease is ``grip_down_ratio`` times that (a slow
release). A fixed increment with a sign rule is a relay: in a loop with a few ticks of lag (hand loop,
actuator, rubber) it limit-cycles with an amplitude of about the increment times the lag. A fixed
0.04 N was 8 % of a light cup's hold force per tick, so the grip chattered by about +-20 % and dipped
below the slip limit; relative to the force, the cycle is the same few per cent for every cup. The
slow release keeps what a slip reflex added (eq. 5 adds to the set point only while the PVDF fires)
instead of dropping back to the old set point within a few ticks and slipping again.

Learning (section IV-B): the robot lifts with a grip force that increases regardless of ``S^m``;
after each trial :meth:`HebbianGraspLearner.partial_fit` replays it tick by tick with its vision
signal and ``m = +1``. ``s^a`` holds the strain nodes of the latest instant of picking up (the first
tick a trial's camera reports success): until a trial's pick-up it is the previous trial's, so once
``S^a`` is near 1 the failing part of a lift barely moves ``w^s`` (the paper's argument for
convergence), and it is zero before the first pick-up ever.
After learning (section IV-C, :meth:`HebbianGraspLearner.start_hold`): :meth:`HebbianGraspLearner.step`
with ``v = 0`` and ``m = 0`` gives the grip command from the tactile receptors alone, while eqs. 4 and
5 keep updating the weights. The paper does not say what ``s^a`` is then, when no camera reports a
pick-up; ``hold_pickup = "unseen"`` (default) takes the ``s^a`` nodes as silent (``S^a = 0``), so a
slip (``S^p < 0``) lowers ``w^s`` along the current strain nodes and the force at which ``S^s = d``
rises: the slip raises the held grip for good, as in the paper's fig. 9. ``"learned"`` keeps the last
learning trial's ``s^a``; after convergence ``1 - S^a`` is then about 0 and the hold only reacts to a
slip while it lasts: the PVDF vote can then raise the grip only while ``S^s = w^s s + w^p < d``, i.e.
up to ``1 + |w^p|`` times the learned force, which a cup tripled by its water outgrows (it drops).
With ``"unseen"`` each slipping tick raises the held set point by about ``beta |s|^2 |w^p|`` of
itself (``|s|^2`` grows with the square of the force as water comes in): too little and the set
point lags the water until the PVDF vote runs out as above, too much and one long slip overshoots.
The default rates are set once for the whole grid of bench/cup_water_grid.py (0.1-0.3 kg cups,
friction 0.4-1.0, 0.05-0.2 kg of water).

Receptors are chosen before learning by :meth:`HebbianGraspLearner.select_receptors`: ``designer``
is the paper's rule (the strain gauges whose maximum output exceeds a threshold, 1.5 V in the paper;
the PVDF film that responds most while the camera sees the fingers slide), ``auto`` lets the robot
choose from its learning trial by correlation with the vision signal (the paper's future work).
``receptors`` keeps both kinds or ablates to strain gauges only or PVDF films only. Two choices of the
designer rule here: the threshold defaults to 0.8 V, because with the simulated amplifiers a 0.1 kg
cup drives only two gauges above 1.5 V while a 0.3 kg cup drives six, and the rates of eq. 5 act per
gauge (the network learns, and adapts in the hold, about three times slower with two); at 0.8 V every
cup of the grid gets five to seven. And the PVDF film is the one whose *node* (its output over its
own maximum, what the network sees) is largest while sliding, not the one with the most volts: a
film with a large gain whose maximum comes from the touch answers the grip's own force changes, and
in the hold its node then fires when the grip rises quickly, which raises the grip further (a
runaway seen with some receptor placements). That film is the paper's criterion itself: its film #3
"largely responds to slippage", i.e. while the camera sees the pick-up fail (``v = -1``).

The volt scale. The paper's 1.5 V is an output of its amplifiers into its A/D converter; the project's
volts are those of the simulated chain (sensors/soft_fingertip.py: 8 V/N nominal strain sensitivity
times a random log-normal gain and the receptor's geometry over the rubber's modulus, clipped at
+-10 V, 12 bits). Two scales map by the ratio of what the strongest gauge outputs at the same typical
grip, the pick-up of a learning lift: ``k = V_project / V_paper``, and 1.5 V on the paper's scale is
``1.5 k`` project volts. On the project side that gauge gives 4.6 V at the default cup's pick-up
(0.2 kg, friction 0.7, 1.55 N; 6.0 V at the lift's peak), 1.5-3 V per newton of grip over the grid.
The paper prints no volts for its gauges (nor its gain, A/D range or grip in newtons), so ``k`` rests
on one assumption: its chain, like the project's, puts the strongest gauge a few volts into a +-10 V
range at pick-up, ``k = 1``, and 1.5 paper volts are 1.5 project volts (15 % of the rail), which
conf/learner/hebbian_paper.yaml uses. The project's 0.8 V is then the paper's rule at about half its
threshold. At 1.5 V the designer keeps 4 (0.1 kg cup, friction 1.0) to 9 (0.3 kg, friction 0.4) of
the 12 gauges on the default placement, at 0.8 V 6 to 9; with another reading of the paper's scale,
set ``strain_threshold_v = 1.5 * 4.6 / V_paper`` with ``V_paper`` its strongest gauge at pick-up.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Literal

import numpy as np

from forcelfd.errors import DataError
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.types import as_array

__all__ = ["HebbianGraspLearner", "DESIRED"]

DESIRED = 1.0
"""The desired value ``d`` of the motor network (eq. 6): the strain-vision node at a successful pick-up."""


@register("learner", "hebbian")
@dataclasses.dataclass
class HebbianGraspLearner:
    """Hebbian sensor and motor networks (Tada et al. eqs. 1-7): minimum grip force from vision and touch."""

    alpha: float = param(0.01, ge=0.0, le=10.0, doc="learning rate of the PVDF-vision weights w^p (eq. 4)")
    beta: float = param(0.002, ge=0.0, le=10.0, doc="learning rate of the strain-vision weights w^s (eq. 5)")
    gamma: float = param(0.01, ge=0.0, le=10.0, doc="learning rate of the motor weight w^v (eq. 7)")
    selection: Literal["designer", "auto"] = param("designer", doc="receptor choice: the paper's designer "
                                                   "rule or by correlation with vision")
    receptors: Literal["both", "strain", "pvdf"] = param("both", doc="ablation: both kinds, strain gauges "
                                                         "only or PVDF films only")
    strain_threshold_v: float = param(0.8, gt=0.0, le=50.0, unit="V", doc="designer: keep strain gauges "
                                      "whose maximum output exceeds this (paper: 1.5 V with its amplifiers)")
    n_strain: int = param(4, ge=1, le=96, doc="auto: number of strain gauges kept")
    n_pvdf: int = param(1, ge=1, le=96, doc="PVDF films kept (paper: 1, film #3)")
    grip_step_n: float = param(0.005, ge=0.0, le=5.0, unit="N", doc="grip-force increase per tick when S^m > 0: "
                               "this plus grip_step_frac of the current force")
    grip_step_frac: float = param(0.09, ge=0.0, le=0.5, doc="relative part of the increase per tick (fraction of "
                                  "the current grip force)")
    grip_down_ratio: float = param(0.06, gt=0.0, le=1.0, doc="decrease per tick when S^m < 0, as a fraction of the "
                                   "increase (a slow release)")
    grip_rule: Literal["relative", "sign"] = param("relative", doc="grip step per tick: relative (grip_step_n + "
                                                   "grip_step_frac of the force up, grip_down_ratio of that down) "
                                                   "or sign (the paper: +-sign_step_n by the sign of S^m)")
    sign_step_n: float = param(0.035, gt=0.0, le=5.0, unit="N", doc="grip_rule sign: the fixed step per tick, up "
                               "or down (0.035 N: 0.3 N to the 3.68 N of a 0.3 kg cup at friction 0.4 in 1 s "
                               "at 100 Hz)")
    converge_tol: float = param(0.05, gt=0.0, lt=1.0, doc="converged when a trial changes w^s by less than "
                                "this fraction of its norm")
    hold_pickup: Literal["unseen", "learned"] = param("unseen", doc="after learning (v = 0) the instant of "
                                                      "picking up is unseen, s^a = 0; or keep the learned s^a")

    def __post_init__(self) -> None:
        self.strain_idx_: np.ndarray | None = None
        self.pvdf_idx_: np.ndarray | None = None
        self.n_receptors_: int | None = None
        self.last_: dict[str, float] = dict.fromkeys(("S_p", "S_s", "S_a", "S_m"), 0.0)  # the last step()'s outputs
        self.reset_weights()

    # --- receptors ------------------------------------------------------------------------------

    def select_receptors(self, volts: np.ndarray, is_strain: np.ndarray, vision: np.ndarray,
                         exclude: np.ndarray | None = None) -> HebbianGraspLearner:
        """Choose the receptors the networks use, from one recorded lift.

        Parameters
        ----------
        volts : ndarray, shape (T, R)
            Receptor outputs with their no-contact baseline removed (V).
        is_strain : ndarray of bool, shape (R,)
            True for strain gauges, False for PVDF films.
        vision : ndarray, shape (T,)
            The vision node over the lift (+1, 0, -1).
        exclude : ndarray of bool, shape (R,), optional
            Receptors never to select, e.g. those that hit the amplifier's rails during the lift (a
            designer does not pick a saturated gauge: its node stops following the force).
        """
        is_strain = np.asarray(is_strain, dtype=bool)
        volts = as_array("hebbian.select_receptors volts", volts, (None, is_strain.size))
        v = _check_states("hebbian.select_receptors vision", vision, volts.shape[0])
        mag = np.abs(volts)
        strain_ch, pvdf_ch = np.flatnonzero(is_strain), np.flatnonzero(~is_strain)
        if exclude is not None:
            keep = ~np.asarray(exclude, dtype=bool).reshape(is_strain.shape)
            strain_ch, pvdf_ch = strain_ch[keep[strain_ch]], pvdf_ch[keep[pvdf_ch]]
        if self.selection == "designer":
            strain = strain_ch[mag[:, strain_ch].max(axis=0) > self.strain_threshold_v]
            if strain.size == 0 and self.receptors != "pvdf":
                raise DataError(f"hebbian: no strain gauge's maximum output exceeds strain_threshold_v = "
                                f"{self.strain_threshold_v} V (the largest is "
                                f"{mag[:, strain_ch].max():.3g} V); lower learner.strain_threshold_v")
            pvdf = pvdf_ch[_top(_mean_where(_normalised(mag[:, pvdf_ch]), v == -1), self.n_pvdf)]
        else:
            strain = strain_ch[_top_positive(_correlation(mag[:, strain_ch], v), self.n_strain)]
            pvdf = pvdf_ch[_top_positive(_correlation(mag[:, pvdf_ch], (v == -1).astype(float)), self.n_pvdf)]
            if (strain.size == 0 and self.receptors != "pvdf") or (pvdf.size == 0 and self.receptors != "strain"):
                raise DataError("hebbian: auto selection found no receptor correlated with the vision "
                                "signal (strain with success, PVDF with failure); was the lift recorded?")
        self.strain_idx_ = strain if self.receptors != "pvdf" else strain[:0]
        self.pvdf_idx_ = pvdf if self.receptors != "strain" else pvdf[:0]
        self.n_receptors_ = is_strain.size
        self.reset_weights()
        return self

    def reset_weights(self) -> None:
        """All weights to zero (the paper's initial values); history and convergence forgotten."""
        n_s = 0 if self.strain_idx_ is None else self.strain_idx_.size
        n_p = 0 if self.pvdf_idx_ is None else self.pvdf_idx_.size
        self.w_s_ = np.zeros(n_s)
        self.w_p_ = np.zeros(n_p)
        self.w_v_ = 0.0
        self.s_a_ = np.zeros(n_s)
        self.n_trials_ = 0
        self.converged_ = False
        self.trials_to_converge_: int | None = None
        self.weight_change_: list[float] = []
        self.history_: list[dict[str, np.ndarray]] = []
        self.holding_ = False
        self._latched = False

    # --- the networks ---------------------------------------------------------------------------

    def forward(self, s: np.ndarray, p: np.ndarray, v: float = 0.0, m: float = 0.0
                ) -> tuple[float, float, float, float]:
        """``(S^p, S^s, S^a, S^m)`` of eqs. 1, 2, 3, 6 for selected nodes ``s`` (N,) and ``p`` (K,)."""
        s_p = float(p @ self.w_p_) + v
        s_s = float(s @ self.w_s_) + s_p
        s_a = 0.0 if self.holding_ and self.hold_pickup == "unseen" else float(self.s_a_ @ self.w_s_)
        s_m = (DESIRED - s_s) * self.w_v_ + m
        return s_p, s_s, s_a, s_m

    def _update(self, s: np.ndarray, p: np.ndarray, v: float, m: float) -> tuple[float, float, float, float]:
        """One tick of eqs. 1-7 on selected nodes: outputs from the current weights, then all updates."""
        s_p, s_s, s_a, s_m = self.forward(s, p, v, m)
        self.w_p_ = self.w_p_ + self.alpha * p * v
        self.w_s_ = self.w_s_ + self.beta * s * s_p * (1.0 - s_a)
        self.w_v_ = self.w_v_ + self.gamma * s_s * m
        return s_p, s_s, s_a, s_m

    def partial_fit(self, s: np.ndarray, p: np.ndarray, v: np.ndarray, m: np.ndarray | float = 1.0
                    ) -> HebbianGraspLearner:
        """Learn from one recorded lift, tick by tick (eqs. 1-7).

        Parameters
        ----------
        s, p : ndarray, shape (T, R)
            Strain-gauge and PVDF nodes of all R receptors (the selected ones are used).
        v : ndarray, shape (T,)
            Vision node per tick (+1, 0, -1).
        m : float or ndarray, shape (T,)
            Motor command per tick (+1 while the grip force is increased, the paper's learning phase).
        """
        s_sel, p_sel = self._selected(s, p)
        T = s_sel.shape[0]
        v = _check_states("hebbian.partial_fit v", v, T)
        m = _check_states("hebbian.partial_fit m", np.broadcast_to(np.asarray(m, dtype=float), (T,)), T)
        picked = np.flatnonzero(v == 1)
        w_before = self.w_s_.copy()
        rec = {k: np.empty(T) for k in ("S_p", "S_s", "S_a", "S_m", "w_v")}
        rec["w_s"] = np.empty((T, self.w_s_.size))
        rec["w_p"] = np.empty((T, self.w_p_.size))
        with np.errstate(over="ignore", invalid="ignore"):  # divergence is reported below, as an error
            for i in range(T):  # a recurrence: each tick's weights depend on the previous tick's
                if picked.size and i == picked[0]:
                    self.s_a_ = s_sel[i].copy()  # the instant of picking up (eq. 3), as it happens
                rec["S_p"][i], rec["S_s"][i], rec["S_a"][i], rec["S_m"][i] = self._update(s_sel[i], p_sel[i], v[i],
                                                                                            m[i])
                rec["w_s"][i], rec["w_p"][i], rec["w_v"][i] = self.w_s_, self.w_p_, self.w_v_
        rec["pickup_tick"] = np.array(picked[0] if picked.size else -1)
        self._check_finite()
        self.history_.append(rec)
        self.n_trials_ += 1
        change = float(np.linalg.norm(self.w_s_ - w_before) / max(np.linalg.norm(self.w_s_), 1e-12))
        self.weight_change_.append(change if self.w_s_.size else 0.0)
        self.converged_ = self.n_trials_ >= 2 and self.weight_change_[-1] < self.converge_tol
        if self.converged_ and self.trials_to_converge_ is None:
            self.trials_to_converge_ = self.n_trials_
        return self

    def fit(self, trials: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> HebbianGraspLearner:
        """Weights from zero, then :meth:`partial_fit` on each ``(s, p, v)`` trial in order."""
        self.reset_weights()
        for s, p, v in trials:
            self.partial_fit(s, p, v)
        return self

    def begin_trial(self) -> None:
        """Online learning: the next tick with ``v = +1`` latches ``s^a`` (the instant of picking up)."""
        self.holding_ = False
        self._latched = False

    def start_hold(self) -> None:
        """Enter the after-learning mode (section IV-C): :meth:`step` takes ``v = 0`` and ``m = 0`` only.

        The camera no longer tells when the object is picked up, so with ``hold_pickup = "unseen"`` the
        ``s^a`` nodes are silent and ``S^a = 0`` in eq. 5: a slip (``S^p < 0``) then lowers the
        strain-vision weights along the current strain nodes, and the grip force that satisfies
        ``S^s = d`` rises. With ``"learned"`` the last learning trial's ``s^a`` is kept; ``S^a`` is then
        close to 1 after convergence and eq. 5 barely changes the weights.
        """
        self.holding_ = True

    def step(self, s: np.ndarray, p: np.ndarray, v: float = 0.0, m: float = 0.0) -> float:
        """One tick online (eqs. 1-7); returns the motor output ``S^m``.

        After learning (:meth:`start_hold`, section IV-C) ``v = 0`` and ``m = 0``: the grip is driven
        by the tactile receptors alone, and eqs. 4-5 keep updating the weights. ``s`` and ``p`` are
        the nodes of all R receptors, shape (R,).
        """
        s_sel, p_sel = self._selected(np.asarray(s, dtype=float)[None], np.asarray(p, dtype=float)[None])
        v_i, m_i = _state("hebbian.step v", v), _state("hebbian.step m", m)
        if self.holding_ and (v_i != 0 or m_i != 0):
            raise DataError(f"hebbian.step: after learning v and m are 0 (Tada et al. IV-C); got v={v_i:g}, "
                            f"m={m_i:g} (call begin_trial() to learn online again)")
        if v_i == 1 and not self._latched:
            self.s_a_, self._latched = s_sel[0].copy(), True
        with np.errstate(over="ignore", invalid="ignore"):
            self.last_ = dict(zip(("S_p", "S_s", "S_a", "S_m"), self._update(s_sel[0], p_sel[0], v_i, m_i)))
        self._check_finite()
        return self.last_["S_m"]

    def grip_force(self, current_n: float, s_m: float) -> float:
        """The next grip-force command (N): one increment in the direction of ``sign(S^m)``, never below 0.

        ``grip_rule = "relative"``: up by ``grip_step_n + grip_step_frac * current_n``, down by
        ``grip_down_ratio`` times that. ``"sign"`` (the paper's rule): up or down by ``sign_step_n``.
        """
        if self.grip_rule == "sign":
            return max(0.0, float(current_n) + self.sign_step_n * float(np.sign(s_m)))
        step = self.grip_step_n + self.grip_step_frac * max(float(current_n), 0.0)
        if s_m < 0:
            step = -step * self.grip_down_ratio
        elif s_m == 0:
            step = 0.0
        return max(0.0, float(current_n) + step)

    # --- helpers --------------------------------------------------------------------------------

    def _selected(self, s: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.strain_idx_ is None:
            raise DataError("hebbian: call select_receptors() on a recorded lift before learning")
        R = self.n_receptors_
        s = as_array("hebbian strain nodes s", s, (None, R))
        p = as_array("hebbian PVDF nodes p", p, (s.shape[0], R))
        p_sel = p[:, self.pvdf_idx_]
        bad = (p_sel != 0.0) & (p_sel != 1.0)  # np.isin's answer, without its overhead on every tick
        if bad.any():
            raise DataError(f"hebbian PVDF nodes p: expected 0 or 1, got {float(p_sel[bad][0])!r}")
        return s[:, self.strain_idx_], p_sel

    def _check_finite(self) -> None:
        if not (np.isfinite(self.w_s_).all() and np.isfinite(self.w_p_).all() and np.isfinite(self.w_v_)):
            raise DataError(f"hebbian: the weights diverged (w^s={self.w_s_}, w^p={self.w_p_}, w^v={self.w_v_}); "
                            f"lower the learning rates alpha, beta, gamma")


def _state(name: str, value) -> float:
    """One tick's node ``value`` as a float in {-1, 0, 1}: a plain int or float of those directly (the online
    loop's case, every tick), anything else through :func:`_check_states` and its errors."""
    if type(value) in (int, float) and value in (-1, 0, 1):
        return float(value)
    return float(_check_states(name, [value], 1)[0])


def _check_states(name: str, values, T: int) -> np.ndarray:
    """``values`` as floats in {-1, 0, 1} of length ``T``."""
    arr = as_array(name, values, (T,))
    bad = (arr != -1.0) & (arr != 0.0) & (arr != 1.0)
    if bad.any():
        raise DataError(f"{name}: expected -1, 0 or +1 per tick, got {float(arr[bad][0])!r}")
    return arr


def _normalised(mag: np.ndarray) -> np.ndarray:
    """Each column of ``mag`` (T, C) over its maximum (the receptor node's scale); zero columns stay zero."""
    peak = mag.max(axis=0)
    return np.divide(mag, peak, out=np.zeros_like(mag), where=peak > 0)


def _mean_where(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    if not mask.any():
        raise DataError("hebbian: the recorded lift has no tick where the camera saw the fingers slide (v = -1)")
    return x[mask].mean(axis=0)


def _correlation(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pearson correlation of each column of ``x`` (T, C) with ``y`` (T,); 0 where either is constant."""
    xc, yc = x - x.mean(axis=0), y - y.mean()
    denom = np.sqrt((xc**2).sum(axis=0) * (yc**2).sum())
    return np.divide(xc.T @ yc, denom, out=np.zeros(x.shape[1]), where=denom > 0)


def _top(score: np.ndarray, n: int) -> np.ndarray:
    return np.sort(np.argsort(-score, kind="stable")[:n])


def _top_positive(score: np.ndarray, n: int) -> np.ndarray:
    top = _top(score, n)
    return top[score[top] > 0]
