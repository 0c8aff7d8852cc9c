"""Generalized least squares force estimator (Lin et al. eq. 1; Sun, Hollerbach & Mascaro 2008).

The colour vector ``h`` (P values) of a fingertip is modelled as linear in the force ``f``
(d = 3 values: normal, shear x, shear y) with Gaussian residuals::

    h = a + B f + e,    e ~ N(0, Sigma)

Calibration (:meth:`GLSForceEstimator.fit`) estimates ``a`` and ``B`` by least squares and
``Sigma`` from the residuals. The estimate of the force from a new colour vector is eq. 1::

    f_hat = (B' Sigma^-1 B)^-1 B' Sigma^-1 (h - a),    Cov(f_hat) = (B' Sigma^-1 B)^-1

Everything but the product with ``h`` is done at fit time: ``f_hat = H @ M_.T - c_`` with the
``d x P`` projection ``M_`` and offset ``c_ = M_ a``, so a batch of frames costs one matrix
product.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from forcelfd.errors import DataError, FileFormatError
from forcelfd.io import load_arrays, save_arrays

__all__ = ["GLSForceEstimator", "compensate_lag", "ledoit_wolf_correlation", "FILE_KIND"]

FILE_KIND = "gls_estimator"
_MODEL_ARRAYS = ("a", "B", "Sigma")


def _as_matrix(name: str, value: Any, *, finite: bool = True) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{name}: expected numbers, got {type(value).__name__} ({exc})") from None
    if arr.ndim != 2:
        raise DataError(f"{name}: expected a 2-D array (n_frames, n_values), got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise DataError(f"{name}: non-finite value at index {tuple(int(i) for i in bad)}")
    return arr


class GLSForceEstimator:
    """Force from colour vectors by generalized least squares, scikit-learn style.

    Parameters
    ----------
    sigma : {"diag", "full"}
        Residual covariance: per-value variances (the default, as in Lin et al.) or a full
        matrix, shrunk towards its diagonal.
    shrinkage : "auto" or float in [0, 1]
        For ``sigma="full"``: weight of the diagonal target. "auto" is Ledoit-Wolf's estimate on
        the standardised residuals; 0 is the sample covariance (needs more frames than values).
    var_floor : float
        Smallest residual variance, relative to the mean variance (guards constant values).
    lag_tau_s : float
        Coloration time constant (s) to invert in :meth:`predict` when frame times are given:
        ``f + tau df/dt`` (0: no compensation).
    lag_window_s : float
        Width (s) of the centred window of the local-slope estimate of ``df/dt``.

    Attributes
    ----------
    a_ : ndarray (P,)
        Colour at zero force.
    B_ : ndarray (P, d)
        Colour change per newton.
    Sigma_ : ndarray (P,) or (P, P)
        Residual variances (diag) or covariance (full).
    shrinkage_ : float
        Shrinkage used (0 for diag).
    cov_ : ndarray (d, d)
        ``(B' Sigma^-1 B)^-1`` (N^2): covariance of one estimate.
    M_ : ndarray (d, P)
        Precomputed projection; ``c_ = M_ @ a_``.
    n_features_in_, n_outputs_ : int
    residual_rms_ : ndarray (P,)
        RMS calibration residual of each value.
    """

    def __init__(self, sigma: str = "diag", shrinkage: str | float = "auto", var_floor: float = 1e-6,
                 lag_tau_s: float = 0.0, lag_window_s: float = 0.2) -> None:
        self.sigma = sigma
        self.shrinkage = shrinkage
        self.var_floor = var_floor
        self.lag_tau_s = lag_tau_s
        self.lag_window_s = lag_window_s

    # --- sklearn plumbing --------------------------------------------------------------------

    def get_params(self, deep: bool = True) -> dict:
        return {k: getattr(self, k) for k in ("sigma", "shrinkage", "var_floor", "lag_tau_s", "lag_window_s")}

    def set_params(self, **params: Any) -> GLSForceEstimator:
        for k, v in params.items():
            if k not in self.get_params():
                raise ValueError(f"GLSForceEstimator: unknown parameter {k!r}; parameters: {sorted(self.get_params())}")
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"GLSForceEstimator({args})"

    def _check_params(self) -> None:
        if self.sigma not in ("diag", "full"):
            raise DataError(f"GLSForceEstimator: sigma must be 'diag' or 'full', got {self.sigma!r}")
        sh = self.shrinkage
        if not (sh == "auto" or (isinstance(sh, (int, float)) and not isinstance(sh, bool) and 0 <= sh <= 1)):
            raise DataError(f"GLSForceEstimator: shrinkage must be 'auto' or a number in [0, 1], got {sh!r}")
        if not self.var_floor > 0:
            raise DataError(f"GLSForceEstimator: var_floor must be > 0, got {self.var_floor!r}")
        if self.lag_tau_s < 0 or self.lag_window_s <= 0:
            raise DataError(f"GLSForceEstimator: need lag_tau_s >= 0 and lag_window_s > 0, got "
                            f"{self.lag_tau_s!r}, {self.lag_window_s!r}")

    @property
    def fitted(self) -> bool:
        return hasattr(self, "M_")

    def _check_fitted(self) -> None:
        if not self.fitted:
            raise DataError("GLSForceEstimator: not fitted; call fit(H, F) first (or load a saved model)")

    # --- fitting -----------------------------------------------------------------------------

    def fit(self, H: Any, F: Any) -> GLSForceEstimator:
        """Estimate ``a_``, ``B_`` (least squares) and ``Sigma_`` (residuals) from calibration data.

        Parameters
        ----------
        H : array (n, P)
            Colour vectors of the calibration frames (finite: drop invalid frames first).
        F : array (n, d)
            Measured force of each frame (N).
        """
        self._check_params()
        H = _as_matrix("GLSForceEstimator.fit: H", H)
        F = _as_matrix("GLSForceEstimator.fit: F", F)
        n, P = H.shape
        d = F.shape[1]
        if n == 0:
            raise DataError("GLSForceEstimator.fit: empty calibration set (no frames)")
        if F.shape[0] != n:
            raise DataError(f"GLSForceEstimator.fit: H has {n} frames but F has {F.shape[0]}")
        if d < 1 or P < d:
            raise DataError(f"GLSForceEstimator.fit: need at least as many colour values as force axes; "
                            f"got P={P} values for d={d} axes")
        if n < d + 2:
            raise DataError(f"GLSForceEstimator.fit: {n} frames cannot fit a and B ({d + 1} unknowns per colour "
                            f"value) and a residual variance; need at least {d + 2}")
        X = np.hstack([np.ones((n, 1)), F])
        rank = np.linalg.matrix_rank(X)
        if rank < d + 1:
            raise DataError(f"GLSForceEstimator.fit: the calibration forces span only {rank - 1} of {d} axes "
                            f"(a force component is constant or two are proportional); apply a trajectory "
                            f"that covers the force cone")
        coef, *_ = np.linalg.lstsq(X, H, rcond=None)
        R = H - X @ coef
        dof = n - (d + 1)
        var = np.einsum("ij,ij->j", R, R) / dof
        floor = self.var_floor * max(float(var.mean()), np.finfo(float).tiny)
        var = np.maximum(var, floor)
        if self.sigma == "diag":
            Sigma, lam = var, 0.0
        else:
            Sigma, lam = self._full_sigma(R, var, dof)
        self.a_ = coef[0]
        self.B_ = coef[1:].T.copy()
        self.Sigma_ = Sigma
        self.shrinkage_ = lam
        self.residual_rms_ = np.sqrt(np.einsum("ij,ij->j", R, R) / n)
        self.n_samples_fit_ = n
        self._finalise()
        return self

    def _full_sigma(self, R: np.ndarray, var: np.ndarray, dof: int) -> tuple[np.ndarray, float]:
        """Full residual covariance, shrunk towards its diagonal (on the correlation scale)."""
        n, P = R.shape
        sd = np.sqrt(var)
        Z = R / sd
        if self.shrinkage == "auto":
            C, lam = ledoit_wolf_correlation(Z * np.sqrt(n / dof))
        else:
            lam = float(self.shrinkage)
            if lam == 0 and dof < P:
                raise DataError(f"GLSForceEstimator.fit: a full Sigma without shrinkage needs more frames than "
                                f"unknowns: {n} frames leave {dof} residual degrees of freedom for a "
                                f"{P} x {P} covariance; add frames, or use shrinkage='auto' or sigma='diag'")
            C = (Z.T @ Z) / dof
            C = (1 - lam) * C + lam * np.diag(np.diag(C))
        Sigma = C * np.outer(sd, sd)
        return 0.5 * (Sigma + Sigma.T), float(lam)

    def _finalise(self) -> None:
        """Projection ``M_``, offset ``c_`` and ``cov_`` from ``a_``, ``B_``, ``Sigma_``."""
        B, S = self.B_, self.Sigma_
        if S.ndim == 1:
            W = B / S[:, None]
        else:
            try:
                L = np.linalg.cholesky(S)
            except np.linalg.LinAlgError:
                raise DataError("GLSForceEstimator: Sigma is not positive definite; use shrinkage") from None
            W = np.linalg.solve(L.T, np.linalg.solve(L, B))
        info = B.T @ W
        try:
            cov = np.linalg.inv(info)
        except np.linalg.LinAlgError:
            raise DataError("GLSForceEstimator: B' Sigma^-1 B is singular: the colour does not respond to "
                            "every force axis") from None
        self.cov_ = 0.5 * (cov + cov.T)
        self.M_ = np.ascontiguousarray(self.cov_ @ W.T)
        self.c_ = self.M_ @ self.a_
        self.n_features_in_ = int(B.shape[0])
        self.n_outputs_ = int(B.shape[1])

    @classmethod
    def from_model(cls, a: Any, B: Any, Sigma: Any, **params: Any) -> GLSForceEstimator:
        """An estimator with a given model ``h = a + B f + N(0, Sigma)`` (e.g. a simulator's true one)."""
        est = cls(**params)
        est._check_params()
        a = np.asarray(a, dtype=np.float64).ravel()
        B = _as_matrix("GLSForceEstimator.from_model: B", B)
        S = np.asarray(Sigma, dtype=np.float64)
        P = a.size
        if B.shape[0] != P or S.shape not in ((P,), (P, P)) or not np.all(np.isfinite(S)):
            raise DataError(f"GLSForceEstimator.from_model: a {a.shape}, B {B.shape} and Sigma {S.shape} do not "
                            f"fit together (expected (P,), (P, d), (P,) or (P, P) with finite values)")
        if S.ndim == 1 and np.any(S <= 0):
            raise DataError("GLSForceEstimator.from_model: variances in Sigma must be > 0")
        est.sigma = "diag" if S.ndim == 1 else "full"
        est.a_, est.B_, est.Sigma_ = a, B, S
        est.shrinkage_ = 0.0
        est.n_samples_fit_ = 0
        est._finalise()
        return est

    # --- prediction --------------------------------------------------------------------------

    def predict(self, H: Any, return_cov: bool = False, t_s: Any = None):
        """Forces ``(n, d)`` (N) from colour vectors ``H`` ``(n, P)``; rows of NaN give NaN.

        Parameters
        ----------
        H : array (n, P)
        return_cov : bool
            Also return the covariance of each estimate ``(n, d, d)`` (N^2).
        t_s : array (n,), optional
            Frame times (s). With ``lag_tau_s > 0`` the coloration lag is inverted (``f + tau
            df/dt``, slope over ``lag_window_s``) and the covariance grows accordingly.
        """
        self._check_fitted()
        H = np.asarray(H, dtype=np.float64)
        if H.ndim != 2 or H.shape[1] != self.n_features_in_:
            raise DataError(f"GLSForceEstimator.predict: H must have shape (n, {self.n_features_in_}), "
                            f"got {H.shape}")
        F = H @ self.M_.T
        F -= self.c_
        factor = None
        if self.lag_tau_s > 0 and t_s is not None:
            F, factor = compensate_lag(t_s, F, self.lag_tau_s, self.lag_window_s)
        if not return_cov:
            return F
        cov = np.repeat(self.cov_[None], F.shape[0], axis=0)
        if factor is not None:
            cov *= factor[:, None, None]
        return F, cov

    def score(self, H: Any, F: Any) -> float:
        """Negative RMS error (N) over all axes and valid rows (higher is better, as in sklearn)."""
        err = self.predict(H) - _as_matrix("GLSForceEstimator.score: F", F)
        ok = np.all(np.isfinite(err), axis=1)
        return -float(np.sqrt(np.mean(err[ok] ** 2))) if np.any(ok) else float("nan")

    # --- files -------------------------------------------------------------------------------

    def to_arrays(self) -> tuple[dict[str, np.ndarray], dict]:
        """The fitted model as named arrays and JSON-safe metadata."""
        self._check_fitted()
        meta = {"params": self.get_params(), "shrinkage_": self.shrinkage_, "n_samples_fit": self.n_samples_fit_}
        return {"a": self.a_, "B": self.B_, "Sigma": self.Sigma_}, meta

    @classmethod
    def from_arrays(cls, arrays: dict, meta: dict) -> GLSForceEstimator:
        """Rebuild an estimator from :meth:`to_arrays` output."""
        missing = [k for k in _MODEL_ARRAYS if k not in arrays]
        if missing:
            raise DataError(f"GLSForceEstimator: saved model lacks arrays {missing}")
        params = dict(meta.get("params", {}))
        est = cls.from_model(arrays["a"], arrays["B"], arrays["Sigma"], **params)
        est.sigma = params.get("sigma", est.sigma)
        est.shrinkage_ = float(meta.get("shrinkage_", 0.0))
        est.n_samples_fit_ = int(meta.get("n_samples_fit", 0))
        return est

    def save(self, path: str | os.PathLike, extras: dict[str, Any] | None = None,
             meta: dict | None = None) -> Path:
        """Save as a forcelfd file of kind ``gls_estimator`` (atomic, no pickles).

        ``extras`` are more arrays stored alongside (as ``extra.<name>``), ``meta`` more metadata.
        """
        arrays, own = self.to_arrays()
        arrays = dict(arrays)
        for k, v in (extras or {}).items():
            arrays[f"extra.{k}"] = v
        return save_arrays(path, FILE_KIND, arrays, {"estimator": own, "extra": dict(meta or {})})

    @classmethod
    def load(cls, path: str | os.PathLike) -> GLSForceEstimator:
        """Load an estimator saved with :meth:`save`."""
        return cls.load_with_extras(path)[0]

    @classmethod
    def load_with_extras(cls, path: str | os.PathLike) -> tuple[GLSForceEstimator, dict, dict]:
        """``(estimator, extras, meta)`` from a file saved with :meth:`save`."""
        arrays, meta = load_arrays(path, FILE_KIND)
        try:
            est = cls.from_arrays(arrays, meta.get("estimator", {}))
        except (DataError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: damaged {FILE_KIND} file ({exc})") from None
        extras = {k[6:]: v for k, v in arrays.items() if k.startswith("extra.")}
        return est, extras, dict(meta.get("extra", {}))


def ledoit_wolf_correlation(Z: np.ndarray) -> tuple[np.ndarray, float]:
    """Ledoit-Wolf shrinkage of the covariance of standardised, centred rows ``Z`` (n, P).

    Returns ``(C, lam)`` with ``C = (1 - lam) S + lam mu I`` (``S = Z'Z / n``, ``mu = tr S / P``),
    rescaled to a unit mean diagonal, and the shrinkage ``lam`` of Ledoit & Wolf (2004), the same
    estimate as ``sklearn.covariance.ledoit_wolf(Z, assume_centered=True)``.
    """
    n, P = Z.shape
    S = Z.T @ Z / n
    mu = np.trace(S) / P
    delta2 = (np.sum(S ** 2) - 2 * mu * np.trace(S) + P * mu ** 2) / P        # ||S - mu I||^2 / P
    sq = np.einsum("ij,ij->i", Z, Z)
    beta2 = (np.sum(sq ** 2) / n - np.sum(S ** 2)) / (n * P)                # mean ||z z' - S||^2 / (n P)
    lam = float(min(max(beta2, 0.0), delta2) / delta2) if delta2 > 0 else 1.0
    C = (1 - lam) * S
    C[np.diag_indices(P)] += lam * mu
    return C / np.mean(np.diag(C)), lam


def compensate_lag(t_s: Any, F: np.ndarray, tau_s: float, window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Invert a first-order lag on estimates ``F`` (n, d) at times ``t_s``: ``F + tau dF/dt``.

    ``dF/dt`` is the least-squares slope over a centred window of ``window_s`` (s). Frames whose
    window holds a NaN keep their uncompensated value. Returns the compensated forces and, per
    frame, the factor by which the estimate's covariance grows (``sum of squared filter weights``,
    for independent frame errors).
    """
    t = np.asarray(t_s, dtype=np.float64).ravel()
    F = np.asarray(F, dtype=np.float64)
    n = F.shape[0]
    if t.shape != (n,):
        raise DataError(f"compensate_lag: t_s must have shape ({n},), got {t.shape}")
    if n > 1 and np.any(np.diff(t) <= 0):
        raise DataError("compensate_lag: frame times must increase strictly")
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    k = max(1, int(round(0.5 * window_s / dt)))
    if n < 2 * k + 1:
        return F.copy(), np.ones(n)
    from numpy.lib.stride_tricks import sliding_window_view

    tw = sliding_window_view(t, 2 * k + 1)                     # (n - 2k, w)
    fw = sliding_window_view(F, 2 * k + 1, axis=0)             # (n - 2k, d, w)
    tc = tw - tw.mean(axis=1, keepdims=True)
    denom = np.sum(tc ** 2, axis=1)
    weights = tc / denom[:, None]                              # slope weights, (n - 2k, w)
    slope = np.einsum("nw,ndw->nd", weights, fw)
    out = F.copy()
    factor = np.ones(n)
    mid = slice(k, n - k)
    ok = np.all(np.isfinite(slope), axis=1)
    out[mid][ok] = F[mid][ok] + tau_s * slope[ok]
    # F_k + tau sum_j w_j F_j: squared weights (1 + tau w_k)^2 + tau^2 sum_{j != k} w_j^2
    w_mid = weights[:, k]
    grow = 1.0 + 2 * tau_s * w_mid + tau_s ** 2 * np.sum(weights ** 2, axis=1)
    factor[mid] = np.where(ok, grow, 1.0)
    return out, factor
