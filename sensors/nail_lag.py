"""The fingernail's coloration time constant, learnt from calibration data (Lin et al. II-B).

The nail's colour follows the fingertip force through a lag of a few tenths of a second. The
GLS model is fitted to the force seen through a first-order lag of time constant ``tau`` and its
estimates are lag-inverted (``f + tau df/dt``, :func:`sensors.gls.compensate_lag`). ``tau`` is
a property of the finger, so it is estimated from the same calibration sets as the model:
:func:`fit_lagged_gls` takes only what a calibration station records (per set the colour
vectors and time stamps of the frames, and the force sensor's log) and picks the ``tau`` whose
lag-inverted GLS predicts held-out calibration frames best:

* every fit set is cut into ``n_blocks`` contiguous blocks; each block in turn is held out, the
  GLS is fitted (with the candidate ``tau``) on the rest and the held-out block's force is
  estimated and compared with its force label (the log averaged over each exposure);
* the pooled held-out RMS (N) is minimised over ``tau``: a grid from ``tau_bounds[0]`` to
  ``tau_bounds[1]`` (geometric, and ``tau = 0``), then a bounded scalar search between the best
  grid point's neighbours.

The final validation set of a calibration is not seen, so its RMS stays an honest held-out
figure. A fixed ``lag_tau_s`` (a number; 0: no compensation) skips the search.

Usage::

    fit = fit_lagged_gls(h_sets, frame_t_sets, force_t_sets, force_sets, exposure_s=0.01)
    fit.estimator.predict(h, t_s=t)        # lag-inverted estimates; fit.lag_tau_s the time constant
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from forcelfd.errors import DataError
from sensors.gls import GLSForceEstimator
from sensors.nail_camera import ltv_lag, exposure_average

__all__ = ["LagFit", "first_order_lag", "lagged_labels", "fit_lagged_gls", "TAU_BOUNDS_S"]

#: Default search range of the coloration time constant (s).
TAU_BOUNDS_S = (0.02, 1.0)


@dataclasses.dataclass
class LagFit:
    """What :func:`fit_lagged_gls` returns.

    ``estimator`` is fitted on every fit frame with ``lag_tau_s``; ``lag_tau_source`` is
    ``"fitted"`` (the search), ``"fixed"`` (given) or ``"none"`` (0: no compensation);
    ``cv_rms_n`` the held-out-block RMS (N) at the chosen ``tau`` and ``cv_rms_uncompensated_n``
    at ``tau = 0`` (``None`` when no search ran); ``curve`` the ``(tau, cv_rms_n)`` pairs tried.
    """

    estimator: GLSForceEstimator
    lag_tau_s: float
    lag_tau_source: str
    cv_rms_n: float | None = None
    cv_rms_uncompensated_n: float | None = None
    curve: list[tuple[float, float]] = dataclasses.field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """JSON-safe report entries: ``lag_tau_s``, ``lag_tau_source`` and the search's RMS."""
        return {"lag_tau_s": float(self.lag_tau_s), "lag_tau_source": self.lag_tau_source,
                "lag_cv_rms_n": self.cv_rms_n, "lag_cv_rms_uncompensated_n": self.cv_rms_uncompensated_n}


def first_order_lag(t_s: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """``x`` (T, d) at times ``t_s`` through a first-order lag of time constant ``tau_s`` (s), from rest at ``x[0]``."""
    x = np.asarray(x, dtype=np.float64)
    if tau_s <= 0 or x.shape[0] < 2:
        return x.copy()
    dt = np.diff(t_s)
    if np.ptp(dt) <= 1e-9 * max(float(dt.mean()), 1e-12):          # uniform sampling: a linear filter
        from scipy.signal import lfilter

        a = float(np.exp(-dt[0] / tau_s))
        return lfilter([1 - a], [1, -a], x, axis=0, zi=x[:1] * a)[0]
    return ltv_lag(np.asarray(t_s, dtype=np.float64), x, np.full_like(x, tau_s), x[0])


def lagged_labels(force_t_s: np.ndarray, force_n: np.ndarray, frame_t_s: np.ndarray, exposure_s: float,
                  tau_s: float) -> np.ndarray:
    """Per frame ``(M, d)``: the force log through a lag of ``tau_s`` (s), averaged over each exposure."""
    return exposure_average(force_t_s, first_order_lag(force_t_s, force_n, tau_s), frame_t_s, exposure_s)


def _check_sets(h, t_s, force_t_s, force_n, valid) -> list[dict[str, np.ndarray]]:
    seqs = {"h": h, "t_s": t_s, "force_t_s": force_t_s, "force_n": force_n}
    n = {k: len(v) for k, v in seqs.items()}
    if len(set(n.values())) != 1 or n["h"] == 0:
        raise DataError(f"fit_lagged_gls: expected one entry per calibration set in h, t_s, force_t_s and "
                        f"force_n, got {n}")
    if valid is not None and len(valid) != n["h"]:
        raise DataError(f"fit_lagged_gls: valid has {len(valid)} entries for {n['h']} sets")
    out = []
    for k in range(n["h"]):
        H = np.asarray(h[k], dtype=np.float64)
        t = np.asarray(t_s[k], dtype=np.float64).ravel()
        ft = np.asarray(force_t_s[k], dtype=np.float64).ravel()
        F = np.asarray(force_n[k], dtype=np.float64)
        F = F[:, None] if F.ndim == 1 else F
        ok = np.ones(t.size, bool) if valid is None else np.asarray(valid[k], bool).ravel()
        if H.ndim != 2 or H.shape[0] != t.size or ok.shape != t.shape:
            raise DataError(f"fit_lagged_gls: set {k}: h {H.shape}, t_s {t.shape} and valid {ok.shape} disagree")
        if F.shape[0] != ft.size or ft.size < 2 or np.any(np.diff(ft) <= 0):
            raise DataError(f"fit_lagged_gls: set {k}: force log of {F.shape} at {ft.shape} times (strictly "
                            f"increasing, at least 2)")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise DataError(f"fit_lagged_gls: set {k}: frame times must increase strictly")
        ok = ok & np.all(np.isfinite(H), axis=1)
        out.append({"h": H, "t_s": t, "force_t_s": ft, "force_n": F, "valid": ok})
    if len({s["force_n"].shape[1] for s in out}) != 1:
        raise DataError("fit_lagged_gls: the force logs have different numbers of axes")
    return out


def fit_lagged_gls(h: Sequence[np.ndarray], t_s: Sequence[np.ndarray], force_t_s: Sequence[np.ndarray],
                   force_n: Sequence[np.ndarray], *, exposure_s: float, valid: Sequence[np.ndarray] | None = None,
                   lag_tau_s: float | str = "auto", sigma: str = "full", shrinkage: str | float = "auto",
                   lag_window_s: float = 0.3, tau_bounds: tuple[float, float] = TAU_BOUNDS_S,
                   n_grid: int = 9, n_blocks: int = 2, xatol_s: float = 0.005) -> LagFit:
    """A lag-inverted GLS model and its coloration time constant from calibration sets (arrays only).

    Parameters
    ----------
    h, t_s : sequences of ndarray (M_k, P), (M_k,)
        Per fit set: the frames' colour vectors and mid-exposure times (s).
    force_t_s, force_n : sequences of ndarray (T_k,), (T_k, d)
        Per fit set: the force sensor's log, times (s, the frames' clock) and force (N).
    exposure_s : float
        Exposure (s): a frame's label is the log's mean over it.
    valid : sequence of bool ndarray (M_k,), optional
        Frames to use (rows of ``h`` that are not finite are left out anyway).
    lag_tau_s : "auto" or float
        ``"auto"``: estimate ``tau`` (module docstring); a number > 0: use it; 0: no lag compensation.
    sigma, shrinkage, lag_window_s
        The :class:`GLSForceEstimator`'s parameters.
    tau_bounds, n_grid, n_blocks, xatol_s
        The search: range (s), grid points, held-out blocks per set, tolerance (s).
    """
    sets = _check_sets(h, t_s, force_t_s, force_n, valid)
    params = {"sigma": sigma, "shrinkage": shrinkage, "lag_window_s": lag_window_s}

    def labels(tau: float) -> list[np.ndarray]:
        return [lagged_labels(s["force_t_s"], s["force_n"], s["t_s"], exposure_s, tau) for s in sets]

    def fit(tau: float, lab: list[np.ndarray], masks: list[np.ndarray]) -> GLSForceEstimator:
        H = np.concatenate([s["h"][m] for s, m in zip(sets, masks)])
        F = np.concatenate([f[m] for f, m in zip(lab, masks)])
        if H.shape[0] == 0:
            raise DataError("fit_lagged_gls: no valid frame in the fit sets")
        return GLSForceEstimator(lag_tau_s=tau, **params).fit(H, F)

    def final(tau: float, source: str, **info: Any) -> LagFit:
        return LagFit(fit(tau, labels(tau), [s["valid"] for s in sets]), float(tau), source, **info)

    if lag_tau_s != "auto":
        try:
            tau = float(lag_tau_s)
        except (TypeError, ValueError):
            raise DataError(f"fit_lagged_gls: lag_tau_s must be 'auto' or a number >= 0, got {lag_tau_s!r}") from None
        if not tau >= 0:
            raise DataError(f"fit_lagged_gls: lag_tau_s must be >= 0, got {tau}")
        return final(tau, "fixed" if tau > 0 else "none")

    lo, hi = float(tau_bounds[0]), float(tau_bounds[1])
    if not 0 < lo < hi:
        raise DataError(f"fit_lagged_gls: tau_bounds must be 0 < low < high, got {tau_bounds}")
    truth = labels(0.0)                                              # what the held-out estimates should be
    blocks = []
    for k, s in enumerate(sets):
        edges = np.linspace(0, s["t_s"].size, max(1, int(n_blocks)) + 1).astype(int)
        blocks += [(k, slice(a, b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]
    if len(blocks) < 2:
        raise DataError("fit_lagged_gls: too few frames to hold any out for the time-constant search")
    cache: dict[float, float] = {}

    def cv_rms(tau: float) -> float:
        tau = float(tau)
        if tau in cache:
            return cache[tau]
        lab = labels(tau)
        sq, n = 0.0, 0
        for k, part in blocks:
            masks = [s["valid"].copy() for s in sets]
            masks[k][part] = False
            try:
                est = fit(tau, lab, masks)
            except DataError:                  # a block too large to leave out: skip it
                continue
            s = sets[k]
            pred = est.predict(s["h"][part], t_s=s["t_s"][part])
            err = (pred - truth[k][part])[s["valid"][part]]
            err = err[np.all(np.isfinite(err), axis=1)]
            sq, n = sq + float(np.sum(err ** 2)), n + err.size
        cache[tau] = float(np.sqrt(sq / n)) if n else float("inf")
        return cache[tau]

    grid = np.geomspace(lo, hi, max(3, int(n_grid)))
    scores = np.array([cv_rms(t) for t in grid])
    none_rms = cv_rms(0.0)
    if not np.isfinite(scores).any():
        raise DataError("fit_lagged_gls: no held-out block could be estimated for the time-constant search")
    i = int(np.argmin(scores))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    from scipy.optimize import minimize_scalar

    best = minimize_scalar(cv_rms, bounds=(a, b), method="bounded", options={"xatol": xatol_s})
    tau, rms = (float(best.x), float(best.fun)) if best.fun <= scores[i] else (float(grid[i]), float(scores[i]))
    if none_rms <= rms:                       # no lag the data can tell: do not compensate
        tau, rms = 0.0, none_rms
    curve = sorted(cache.items())
    return final(tau, "fitted", cv_rms_n=rms, cv_rms_uncompensated_n=none_rms, curve=curve)
