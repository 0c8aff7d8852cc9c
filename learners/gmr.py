"""Gaussian mixture regression (GMR) as a scikit-learn estimator.

A Gaussian mixture over the joint space ``[X, Y]`` is fitted by expectation-maximisation
(:class:`sklearn.mixture.GaussianMixture`); prediction conditions the mixture on ``X``
(Calinon et al., "On learning, representing and generalizing a task in a humanoid robot",
2007; Lin et al. section II-C/D use it with time as the input and a 6-D pose plus a 3-D
force as the output).

Conditioning a mixture on an input split is done once per split and cached: per component
``k`` the marginal of the input columns gives the log-likelihood coefficients (a triangular
whitening from the Cholesky factor of the input block, no inverse of the block itself), the
conditional mean is affine in the input (slope ``A_k`` and intercept ``b_k`` from Cholesky
solves) and the conditional covariance is constant. A batch of queries then costs a few
passes over ``(K, n)`` arrays and one small matrix product: whitening, responsibilities
(normalised densities; log-sum-exp where they under- or overflow), and the features
``[h_k x, h_k]`` times the stacked slopes and intercepts. The GMR covariance adds to
``sum_k h_k cov_k`` the spread of the component means written by pairs,
``sum_{k<j} h_k h_j (mu_k - mu_j)(mu_k - mu_j)^T``: positive semi-definite terms only, so
nothing cancels, even far from the data (for a 1-D input it is one more matrix product).
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import linalg as sla
from sklearn.base import BaseEstimator, MultiOutputMixin, RegressorMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted, validate_data

from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.io import load_arrays, save_arrays

__all__ = ["GMMRegressor", "INITS", "CV_SCORES"]

INITS = ("time", "kmeans", "random")
FILE_KIND = "gmm_regressor"
_CHUNK = 8192  # queries per block: keeps the (K, chunk) temporaries in cache
_SCALAR_FAR = 1e100  # |x - x_mean| beyond which a single query takes the guarded batch path
_DENSITY_FLOOR = 1e-280  # below it, responsibilities are normalised by log-sum-exp (no denormals)
_INIT_REG_FLOOR = 1e-6  # added to the initial segment covariances even when reg_covar = 0
_CV_ATTRIBUTES = ("cv_candidates_", "cv_error_", "cv_error_se_", "cv_fold_error_", "cv_log_likelihood_",
                  "cv_fold_log_likelihood_")
CV_SCORES = ("error", "likelihood")


@dataclass(frozen=True)
class _Conditioner:
    """Precomputed GMR of one input/output split (all in the mixture's own units).

    With ``x' = x - x_mean``: the whitened input of component ``k`` is ``z_k = W_k x' - c_k``,
    its marginal log-likelihood is ``log_norm_k - |z_k|^2 / 2``, its conditional mean is
    ``A_k x' + b_k + y_mean`` and its conditional covariance ``cov_k``.
    """

    in_idx: tuple[int, ...]
    out_idx: tuple[int, ...]
    x_mean: np.ndarray  # (d_in,)
    y_mean: np.ndarray  # (d_out,)
    W: np.ndarray  # (K, d_in, d_in), lower-triangular inverse Cholesky factors
    c: np.ndarray  # (K, d_in)
    log_norm: np.ndarray  # (K,)
    A: np.ndarray  # (K, d_out, d_in)
    b: np.ndarray  # (K, d_out), centred on y_mean
    cov: np.ndarray  # (K, d_out, d_out)
    theta: np.ndarray  # (K * d_in + K, d_out): rows A_k[:, j] then b_k + y_mean
    # d_in == 1 only: whitening scaled by sqrt(1/2), so that ll_k = log_norm_k - (w_k x' - v_k)^2,
    # and the covariance as sum_k h_k cov_k + sum_{k<j} h_k h_j (q2 x'^2 + q1 x' + q0)_kj
    # with rows [q2 of each pair, q1 of each pair, q0 of each pair, cov_k]
    w_half: np.ndarray | None = None
    v_half: np.ndarray | None = None
    pairs: tuple[np.ndarray, np.ndarray] | None = None  # (k, j) with k < j
    quad: np.ndarray | None = None  # (3P + K, d_out * d_out)
    scalars: tuple | None = None  # Python floats and small arrays for the single-query path

    @property
    def n_components(self) -> int:
        return int(self.log_norm.size)


def solve_lower(L: np.ndarray, B: np.ndarray, trans: str = "N") -> np.ndarray:
    """``L[k]⁻¹ B[k]`` (``trans="T"``: ``L[k]⁻ᵀ B[k]``) for a stack (K, d, d) of lower-triangular factors, ``B``
    broadcast to (K, d, m): one LAPACK call per component, since ``scipy.linalg.solve_triangular`` takes
    stacks only from scipy 1.16, which needs Python 3.11 (the results are the same to the bit)."""
    B = np.broadcast_to(B, (L.shape[0], *B.shape[-2:]))
    return np.stack([sla.solve_triangular(Lk, Bk, lower=True, trans=trans) for Lk, Bk in zip(L, B)])


def _conditioner(weights: np.ndarray, means: np.ndarray, covariances: np.ndarray,
                 in_idx: tuple[int, ...]) -> _Conditioner:
    """Precompute GMR of a mixture for input columns ``in_idx`` (batched over components)."""
    n_features = means.shape[1]
    out_idx = tuple(j for j in range(n_features) if j not in set(in_idx))
    i, o = np.asarray(in_idx), np.asarray(out_idx)
    K, d_in, d_out = means.shape[0], i.size, o.size
    s_ii = covariances[:, i[:, None], i[None, :]]
    s_io = covariances[:, i[:, None], o[None, :]]
    s_oo = covariances[:, o[:, None], o[None, :]]
    try:
        L = np.linalg.cholesky(s_ii)
    except np.linalg.LinAlgError:
        raise DataError("the input block of a mixture component is not positive definite; "
                        "refit with a larger reg_covar") from None
    W = solve_lower(L, np.eye(d_in))
    V = solve_lower(L, s_io)  # L^-1 S_io
    A = np.swapaxes(solve_lower(L, V, trans="T"), 1, 2)  # S_oi S_ii^-1
    cov = s_oo - np.swapaxes(V, 1, 2) @ V  # Schur complement, symmetric by construction
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    x_mean = weights @ means[:, i]
    y_mean = weights @ means[:, o]
    dx = means[:, i] - x_mean
    c = np.einsum("kij,kj->ki", W, dx)
    b = means[:, o] - y_mean - np.einsum("kij,kj->ki", A, dx)
    with np.errstate(divide="ignore"):
        log_w = np.log(weights)
    log_norm = log_w - 0.5 * d_in * math.log(2 * math.pi) - np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1)
    theta = np.concatenate([np.swapaxes(A, 1, 2).reshape(K * d_in, d_out), b + y_mean])
    extra: dict[str, Any] = {}
    if d_in == 1:
        r = math.sqrt(0.5)
        w_half, v_half = W[:, 0, 0] * r, c[:, 0] * r
        pk, pj = np.triu_indices(K, 1)
        da, db = A[pk, :, 0] - A[pj, :, 0], b[pk] - b[pj]  # (P, d_out): mu_k(x) - mu_j(x) = da x' + db
        dab = da[:, :, None] * db[:, None, :]
        dd = d_out * d_out
        quad = np.concatenate([(da[:, :, None] * da[:, None, :]).reshape(pk.size, dd),
                               (dab + np.swapaxes(dab, 1, 2)).reshape(pk.size, dd),
                               (db[:, :, None] * db[:, None, :]).reshape(pk.size, dd), cov.reshape(K, dd)])
        comps = tuple(zip(log_norm.tolist(), w_half.tolist(), v_half.tolist()))
        extra = dict(w_half=w_half, v_half=v_half, pairs=(pk, pj), quad=quad,
                     scalars=(float(x_mean[0]), comps, theta.copy(), quad.copy(),
                              tuple(zip(pk.tolist(), pj.tolist()))))
    return _Conditioner(tuple(int(j) for j in in_idx), out_idx, x_mean, y_mean, W, c, log_norm, A, b, cov,
                        theta, **extra)


def _log_likelihoods(cond: _Conditioner, xc: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``log(w_k N(x; mu_k, S_k))`` of centred queries ``xc`` ``(n, d_in)``, into ``out`` ``(K, n)``."""
    K = cond.n_components
    if cond.w_half is not None:
        np.multiply(cond.w_half[:, None], xc[:, 0], out=out)
        out -= cond.v_half[:, None]
        out *= out
        return np.subtract(cond.log_norm[:, None], out, out=out)
    d_in = cond.c.shape[1]
    z = (cond.W.reshape(K * d_in, d_in) @ xc.T).reshape(K, d_in, -1)
    z -= cond.c[:, :, None]
    z *= z
    np.sum(z, axis=1, out=out)
    out *= -0.5
    return np.add(out, cond.log_norm[:, None], out=out)


def _responsibilities(cond: _Conditioner, xc: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Posterior component weights ``(K, n)`` of centred queries ``xc`` ``(n, d_in)``.

    Component-major layout: every step is a pass over contiguous rows or a reduction across
    the K rows, which keeps the batch path memory-friendly. Where the densities are neither
    tiny nor huge (sum in [1e-280, inf): near the data, nearly always) they are normalised
    directly; the other queries take :func:`_responsibilities_lse`.
    """
    e = np.empty((cond.n_components, xc.shape[0])) if out is None else out
    np.exp(_log_likelihoods(cond, xc, e), out=e)
    total = e.sum(axis=0)
    if not (total.min() >= _DENSITY_FLOOR and total.max() < math.inf):
        bad = ~((total >= _DENSITY_FLOOR) & (total < math.inf))
        e[:, bad] = _responsibilities_lse(cond, xc[bad])
        total[bad] = 1.0
    np.divide(1.0, total, out=total)
    e *= total
    return e


def _responsibilities_lse(cond: _Conditioner, xc: np.ndarray) -> np.ndarray:
    """Responsibilities ``(K, n)`` by log-sum-exp; a query so far away that every log-likelihood
    overflows goes to the nearest component (:func:`_nearest_one_hot`)."""
    ll = _log_likelihoods(cond, xc, np.empty((cond.n_components, xc.shape[0])))
    top = ll.max(axis=0)
    ll -= top
    np.exp(ll, out=ll)
    ll /= ll.sum(axis=0)
    if not math.isfinite(top.min()):
        bad = ~np.isfinite(top)
        ll[:, bad] = _nearest_one_hot(cond, xc[bad]).T
    return ll


def _nearest_one_hot(cond: _Conditioner, xc: np.ndarray) -> np.ndarray:
    """One-hot weights ``(n, K)`` on the component with the least Mahalanobis growth along ``xc``."""
    u = xc / np.abs(xc).max(axis=1, keepdims=True)
    d2 = np.einsum("kij,nj->nki", cond.W, u)
    d2 = np.einsum("nki,nki->nk", d2, d2)
    return np.eye(cond.n_components)[np.argmin(d2, axis=1)]


def _gmr_block(cond: _Conditioner, X: np.ndarray, mean_t: np.ndarray, h_out: np.ndarray | None,
               cov_t: np.ndarray | None) -> None:
    """GMR of one block of queries ``X``, written into ``mean_t`` ``(d_out, n)`` and, when
    given, ``h_out`` ``(K, n)`` and ``cov_t`` ``(d_out, d_out, n)``."""
    xc = X - cond.x_mean
    n, d_in = xc.shape
    K, d_out = cond.n_components, mean_t.shape[0]
    phi = np.empty((K * d_in + K, n))  # features [h_k x'_j, h_k], one per row
    h = _responsibilities(cond, xc, out=phi[K * d_in:])
    if d_in == 1:
        np.multiply(h, xc[:, 0], out=phi[:K])
    else:
        np.multiply(h[:, None, :], xc.T[None, :, :], out=phi[:K * d_in].reshape(K, d_in, n))
    np.matmul(cond.theta.T, phi, out=mean_t)
    if h_out is not None:
        h_out[:] = h
    if cov_t is None:
        return
    if cond.quad is not None:
        # The spread of the component means by pairs, sum_{k<j} h_k h_j (mu_k - mu_j)(mu_k - mu_j)^T,
        # a sum of positive semi-definite terms (no cancellation, even far out), quadratic in x':
        # one product of the features [g x'^2, g x', g, h], g = h_k h_j, with precomputed rows.
        pk, pj = cond.pairs
        P = pk.size
        psi = np.empty((3 * P + K, n))
        g = np.multiply(h[pk], h[pj], out=psi[2 * P:3 * P])
        np.multiply(g, xc[:, 0], out=psi[P:2 * P])
        np.multiply(psi[P:2 * P], xc[:, 0], out=psi[:P])
        psi[3 * P:] = h
        np.matmul(cond.quad.T, psi, out=cov_t.reshape(d_out * d_out, n))
        return
    # general split: sum_k h_k (cov_k + d_k d_k^T), d_k = mu_k(x) - mu(x), sqrt-weighted
    dm = mean_t - cond.y_mean[:, None]  # (d_out, n)
    comp = np.einsum("koi,in->kon", cond.A, xc.T) + cond.b[:, :, None]  # (K, d_out, n)
    comp -= dm
    comp *= np.sqrt(h)[:, None, :]
    cov_t.reshape(d_out * d_out, n)[:] = cond.cov.reshape(K, -1).T @ h
    cov_t += np.einsum("kin,kjn->ijn", comp, comp)


def _gmr_numpy(cond: _Conditioner, X: np.ndarray, return_cov: bool = False,
               return_h: bool = False) -> tuple[np.ndarray | None, ...]:
    """GMR of a batch in cache-sized blocks: ``(mean (n, d_out), cov or None, h (n, K) or None)``.

    The results are transposed views of query-last buffers (no copies).
    """
    n, d_out, K = X.shape[0], len(cond.out_idx), cond.n_components
    mean_t = np.empty((d_out, n))
    h = np.empty((K, n)) if return_h else None
    cov_t = np.empty((d_out, d_out, n)) if return_cov else None
    with np.errstate(over="ignore", invalid="ignore"):  # overflow far out is caught and handled
        for s in range(0, n, _CHUNK):
            sl = slice(s, s + _CHUNK)
            _gmr_block(cond, X[sl], mean_t[:, sl], None if h is None else h[:, sl],
                       None if cov_t is None else cov_t[:, :, sl])
    return (mean_t.T, None if cov_t is None else cov_t.transpose(2, 0, 1),
            None if h is None else h.T)


def _gmr_scalar(cond: _Conditioner, x: float, return_cov: bool) -> tuple[np.ndarray, np.ndarray | None] | None:
    """Conditional mean ``(d_out,)`` [and covariance] for one scalar input, on Python floats.

    Returns None for a query too far out for this shortcut (the batch path handles it).
    """
    x_mean, comps, theta, quad, pairs = cond.scalars
    xc = x - x_mean
    if abs(xc) > _SCALAR_FAR:
        return None
    ll = [o - (w * xc - v) ** 2 for o, w, v in comps]
    top = max(ll)
    e = [math.exp(v - top) for v in ll]
    s = sum(e)
    h = [v / s for v in e]
    hx = [v * xc for v in h]
    mean = np.dot(hx + h, theta)
    if not return_cov:
        return mean, None
    g = [h[k] * h[j] for k, j in pairs]
    gx = [v * xc for v in g]
    cov = np.dot([v * xc for v in gx] + gx + g + h, quad).reshape(mean.size, mean.size)
    return mean, cov


def _torch_params(cond: _Conditioner, device, dtype) -> dict:
    """The conditioner's arrays as torch tensors on ``device``."""
    import torch

    names = ("x_mean", "y_mean", "W", "c", "log_norm", "A", "b", "cov", "theta", "w_half", "v_half", "quad")
    return {k: torch.as_tensor(getattr(cond, k), device=device, dtype=dtype)
            for k in names if getattr(cond, k) is not None}


def _gmr_torch(cond: _Conditioner, p: dict, X, return_cov: bool) -> tuple:
    """The torch twin of :func:`_gmr_block`, for a whole batch: ``(mean (n, d_out)[, cov])``."""
    import torch

    xc = (X - p["x_mean"]).T  # (d_in, n)
    d_in, n = xc.shape
    K = cond.n_components
    if "w_half" in p:
        z = p["w_half"][:, None] * xc - p["v_half"][:, None]
        ll = p["log_norm"][:, None] - z * z
    else:
        z = (p["W"].reshape(K * d_in, d_in) @ xc).reshape(K, d_in, n) - p["c"][:, :, None]
        ll = p["log_norm"][:, None] - 0.5 * (z * z).sum(1)
    bad = ~torch.isfinite(ll.amax(dim=0))
    h = torch.softmax(ll, dim=0)
    if bool(bad.any()):
        rows = _nearest_one_hot(cond, xc[:, bad].T.cpu().numpy().astype(np.float64))
        h[:, bad] = torch.as_tensor(rows.T, device=h.device, dtype=h.dtype)
    hx = (h[:, None, :] * xc[None, :, :]).reshape(K * d_in, n)
    mean_t = p["theta"].T @ torch.cat([hx, h])
    if not return_cov:
        return (mean_t.T,)
    d_out = mean_t.shape[0]
    if "quad" in p:
        pk, pj = (torch.as_tensor(i, device=h.device) for i in cond.pairs)
        g = h[pk] * h[pj]
        cov_t = (p["quad"].T @ torch.cat([g * xc * xc, g * xc, g, h])).reshape(d_out, d_out, n)
    else:
        dm = mean_t - p["y_mean"][:, None]
        comp = torch.einsum("koi,in->kon", p["A"], xc) + p["b"][:, :, None]
        comp = (comp - dm) * h.sqrt()[:, None, :]
        cov_t = (p["cov"].reshape(K, -1).T @ h).reshape(d_out, d_out, n)
        cov_t = cov_t + torch.einsum("kin,kjn->ijn", comp, comp)
    return mean_t.T, cov_t.permute(2, 0, 1)


def _check_finite_output(X, mean, cov=None) -> None:
    """Raise if a query is so far out that its mean or covariance overflows float64."""
    for name, arr in (("mean", mean), ("covariance", cov)):
        if arr is None or np.isfinite(arr).all():
            continue
        ok = np.isfinite(arr).reshape(arr.shape[0], -1).all(axis=1) if arr.ndim > 1 else np.isfinite(arr)
        if not ok.all():
            row = int(np.argmin(ok))
            raise DataError(f"GMR query X[{row}] = {np.asarray(X)[row].tolist()} lies so far from the data "
                            f"that its conditional {name} overflows float64")


class GMMRegressor(MultiOutputMixin, RegressorMixin, BaseEstimator):
    """Gaussian mixture regression: a GMM over ``[X, Y]`` conditioned on ``X``.

    Parameters
    ----------
    n_components : int, "bic" or "cv", default=4
        Number of Gaussians ``K`` (Lin et al. use 4 for pick-and-place: grasp, lift, place,
        release), or ``"bic"`` to choose ``K`` in ``bic_range`` by the Bayesian information
        criterion, or ``"cv"`` to choose it by how well GMR predicts a held-out demonstration
        (``cv_score``; needs ``groups`` in :meth:`fit`; see Notes).
    init : {"time", "kmeans", "random"}, default="time"
        Initialisation of EM. ``"time"``: the range of the first input column is cut into
        ``K`` equal-width segments and each component starts at the mean and covariance of
        its segment (Calinon's time-based init, so components follow the task's phases; if a
        segment holds fewer than 2 samples, equal-count segments are used instead).
        ``"kmeans"`` and ``"random"``: those of :class:`~sklearn.mixture.GaussianMixture`.
    bic_range : tuple of int, default=(1, 10)
        Inclusive range of ``K`` searched when ``n_components="bic"`` or ``"cv"`` (capped at
        the number of samples, with ``"cv"`` at the smallest training fold).
    cv_score : {"error", "likelihood"}, default="error"
        What ``n_components="cv"`` scores a held-out demonstration by: the reproduction error of
        the GMR mean (the smallest ``K`` within one paired standard error of the least) or the
        GMR predictive log-likelihood of its outputs (the ``K`` of the highest); see Notes.
    reg_covar : float, default=1e-4
        Added to the diagonal of each covariance of the *standardised* data (every column of
        ``[X, Y]`` is scaled to zero mean and unit variance before EM; constant columns are
        only centred). In the original units that is ``reg_covar * var_j`` for column ``j``:
        the regularisation follows each column's unit (m, rad, N) and spread, a noise floor
        of 1 % of the column's standard deviation by default (``reg_covar`` in the column's
        unit squared for a constant column).
    max_iter : int, default=200
        EM iterations per initialisation.
    tol : float, default=1e-4
        EM convergence threshold on the mean log-likelihood gain.
    n_init : int, default=1
        Number of EM runs (the best is kept); with ``init="time"`` every run starts alike.
    random_state : int, RandomState or None, default=None
        Seed of the ``"kmeans"``/``"random"`` initialisations.

    Attributes
    ----------
    weights_ : ndarray, shape (K,)
    means_ : ndarray, shape (K, n_features_in_ + n_outputs_)
        Component means over the joint space ``[X, Y]``, in the units of the data.
    covariances_ : ndarray, shape (K, n_features_in_ + n_outputs_, n_features_in_ + n_outputs_)
    n_components_ : int
        ``K`` as fitted (the chosen one with ``"bic"``).
    converged_ : bool
        Whether EM converged (of the kept run).
    n_iter_ : int
    n_features_in_ : int
    n_outputs_ : int
    bic_candidates_, bic_ : ndarray
        The ``K`` tried and their BIC (only with ``n_components="bic"``).
    cv_candidates_ : ndarray
        With ``n_components="cv"``: the ``K`` tried. Both scores are kept whichever chose ``K``:
    cv_error_, cv_error_se_ : ndarray
        The held-out reproduction error of each ``K`` (RMS over a demonstration's samples of the
        GMR mean's error, each output divided by its standard deviation; mean over the held-out
        demonstrations) and the standard error of its difference from the least, paired by
        demonstration.
    cv_log_likelihood_ : ndarray
        The held-out conditional log-likelihood of each ``K`` (nats per sample, the mean over the
        held-out demonstrations).
    cv_fold_error_, cv_fold_log_likelihood_ : ndarray, shape (len(cv_candidates_), n_groups)
        Each ``K`` on each held-out demonstration (groups in sorted order).

    Notes
    -----
    All of scikit-learn's estimator checks (``parametrize_with_checks``) pass, so
    ``expected_failed_checks`` is empty (``tests/learners/test_gmr.py``). The checks about
    ``sample_weight`` do not apply and are not run: ``fit`` takes no sample weights, as EM
    of scikit-learn's ``GaussianMixture`` has none. Following scikit-learn, a fitted 1-D
    ``y`` gives 1-D predictions; covariances are then of shape ``(n, 1, 1)``. Predictions
    are returned as (transposed) views of query-last buffers, so they need not be
    C-contiguous.

    ``n_components="cv"``: samples of one demonstration are strongly correlated, so BIC, which
    counts every sample as independent evidence, keeps rewarding more components on trajectory
    data (``bench/choose_k.py``: on 23 of the 26 single-pattern LASA handwriting shapes it picks the
    largest ``K`` of 1-10; offered 1-20, 20 on each shape tried). ``"cv"`` holds out one
    demonstration (one value of ``groups``) at a time, fits each ``K`` of ``bic_range`` on the
    others, scores how well GMR predicts the held-out demonstration from its inputs, and refits the
    chosen ``K`` on all demonstrations. Two scores, both kept:

    - ``cv_score="error"``: the reproduction error of the GMR mean, what the robot executes, with
      the outputs standardised so that m, rad and N weigh alike. It falls steeply until ``K``
      covers the task's phases and then slowly (curved paths keep gaining from more linear
      pieces), so ``K`` is the smallest whose error exceeds the least by no more than one
      standard error of that difference, paired over the same held-out demonstrations (the
      demonstrations' own spread, common to every ``K``, cancels). On LASA it reproduces held-out
      demonstrations as well as BIC's choice (median ratio 1.000) with 8.2 components on average
      against 9.9. On the pick-and-place demonstrations it picks 3-4 against BIC's 9-10, whose
      mean reproduces a held-out trial better (7 trials: 8.7 against 11.7 mm, 0.18 against
      0.20 N): there the standardised error is dominated by outputs that are mostly noise
      (orientations, shear forces), which more components do not improve.
    - ``cv_score="likelihood"``: the GMR predictive density of the outputs, ``log p(y | x)``
      (:meth:`conditional_log_likelihood`), which also judges the covariances: it has a maximum
      where extra components stop generalising, and weighs each output by its predicted spread.
      It needs more demonstrations: with 2-3 training demonstrations every extra component's
      covariance fits their particular differences, and ``K = 1`` can win (on 3 pick-and-place
      demonstrations it does, on 7 it picks Lin et al.'s 4).

    Queries far outside the data never give NaN or inf: where the component densities
    underflow (below 1e-280 in total) or overflow, responsibilities are computed by
    log-sum-exp, so far queries fall back to the component most likely there (the nearest
    in Mahalanobis distance), and the covariance is assembled from positive semi-definite
    terms only. A query so far out that the conditional mean itself overflows float64
    raises a :class:`~forcelfd.errors.DataError`.
    """

    def __init__(self, n_components=4, *, init="time", bic_range=(1, 10), cv_score="error", reg_covar=1e-4,
                 max_iter=200, tol=1e-4, n_init=1, random_state=None):
        self.n_components = n_components
        self.init = init
        self.bic_range = bic_range
        self.cv_score = cv_score
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.tol = tol
        self.n_init = n_init
        self.random_state = random_state

    # ---------------------------------------------------------------------------------- fit

    def fit(self, X, Y, groups=None):
        """Fit the joint mixture on ``[X, Y]``.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features_in)
            Inputs (the first column drives ``init="time"``).
        Y : array-like, shape (n_samples, n_outputs) or (n_samples,)
        groups : array-like, shape (n_samples,), optional
            The demonstration (trial) each sample belongs to; needed by ``n_components="cv"``
            (at least two demonstrations), ignored otherwise.

        Returns
        -------
        self
        """
        self._check_params()
        for name in _CV_ATTRIBUTES:  # from an earlier fit with n_components="cv"
            self.__dict__.pop(name, None)
        X, Y = validate_data(self, X, Y, multi_output=True, y_numeric=True, dtype=np.float64)
        y_1d = Y.ndim == 1
        Y = Y.reshape(len(Y), -1)
        n = X.shape[0]
        if isinstance(self.n_components, numbers.Integral) and self.n_components > n:
            raise DataError(f"GMMRegressor: K larger than the number of samples: n_components="
                            f"{self.n_components} > n_samples={n}")
        D = np.hstack([X, Y])
        center = D.mean(axis=0)
        scale = D.std(axis=0)
        scale[scale <= 1e-12 * np.maximum(np.abs(center), 1.0)] = 1.0
        Z = (D - center) / scale
        if self.n_components == "cv":
            k = self._cv_select(X, Y, self._check_groups(groups, n))
            gm = self._em(Z, k)
        elif self.n_components == "bic":
            lo, hi = (int(v) for v in self.bic_range)
            ks = np.arange(lo, min(hi, n) + 1)
            fits = [self._em(Z, int(k)) for k in ks]
            bic = np.array([g.bic(Z) for g in fits])
            gm = fits[int(np.argmin(bic))]
            self.bic_candidates_, self.bic_ = ks, bic
        else:
            gm = self._em(Z, int(self.n_components))
        cov = gm.covariances_ * np.outer(scale, scale)
        self._set_mixture(gm.weights_, center + gm.means_ * scale, 0.5 * (cov + np.swapaxes(cov, 1, 2)),
                          X.shape[1], Y.shape[1], y_1d)
        self.converged_ = bool(gm.converged_)
        self.n_iter_ = int(gm.n_iter_)
        return self

    def _check_params(self) -> None:
        k = self.n_components
        if not (k in ("bic", "cv") or (isinstance(k, numbers.Integral) and not isinstance(k, bool) and k >= 1)):
            raise ConfigError(f"GMMRegressor: n_components={k!r}, expected an int >= 1 or 'bic' or 'cv'")
        if self.init not in INITS:
            raise ConfigError(f"GMMRegressor: init={self.init!r}, expected one of {list(INITS)}")
        if self.cv_score not in CV_SCORES:
            raise ConfigError(f"GMMRegressor: cv_score={self.cv_score!r}, expected one of {list(CV_SCORES)}")
        r = self.bic_range
        if not (isinstance(r, (tuple, list)) and len(r) == 2
                and all(isinstance(v, numbers.Integral) and not isinstance(v, bool) for v in r)
                and 1 <= r[0] <= r[1]):
            raise ConfigError(f"GMMRegressor: bic_range={r!r}, expected two ints (lo, hi) with 1 <= lo <= hi")
        checks = [("reg_covar", self.reg_covar, 0.0, numbers.Real), ("tol", self.tol, 0.0, numbers.Real),
                  ("max_iter", self.max_iter, 1, numbers.Integral), ("n_init", self.n_init, 1, numbers.Integral)]
        for name, v, lo, kind in checks:
            if isinstance(v, bool) or not isinstance(v, kind) or not math.isfinite(v) or v < lo:
                raise ConfigError(f"GMMRegressor: {name}={v!r}, expected a finite {kind.__name__.lower()} "
                                  f">= {lo}")

    @staticmethod
    def _check_groups(groups, n: int) -> np.ndarray:
        """``groups`` as an (n,) array of labels with at least two distinct values."""
        if groups is None:
            raise DataError("GMMRegressor: n_components='cv' holds out one demonstration at a time and needs "
                            "fit(X, Y, groups=...) with the demonstration of each sample")
        g = np.asarray(groups)
        if g.shape != (n,):
            raise DataError(f"GMMRegressor: groups must have shape ({n},) (one label per sample), got {g.shape}")
        if g.dtype.kind == "f" and not np.isfinite(g).all():
            raise DataError("GMMRegressor: groups must be finite labels")
        if np.unique(g).size < 2:
            raise DataError(f"GMMRegressor: n_components='cv' needs at least 2 demonstrations in groups, got "
                            f"{np.unique(g).size}")
        return g

    def _cv_select(self, X: np.ndarray, Y: np.ndarray, groups: np.ndarray) -> int:
        """``K`` by leave-one-demonstration-out scores (see the class Notes)."""
        labels, inverse = np.unique(groups, return_inverse=True)
        held = [inverse == i for i in range(labels.size)]
        lo, hi = (int(v) for v in self.bic_range)
        n_train = min(int((~h).sum()) for h in held)
        if n_train < lo:
            raise DataError(f"GMMRegressor: a training fold has {n_train} samples, fewer than bic_range[0] = {lo}")
        ks = np.arange(lo, min(hi, n_train) + 1)
        scale = Y.std(axis=0)
        scale[scale <= 1e-12 * np.maximum(np.abs(Y.mean(axis=0)), 1.0)] = 1.0
        params = {**self.get_params(), "n_components": 1}
        err, ll = np.empty((ks.size, labels.size)), np.empty((ks.size, labels.size))
        for j, h in enumerate(held):
            for i, k in enumerate(ks):
                params["n_components"] = int(k)
                model = type(self)(**params).fit(X[~h], Y[~h])
                mean = model.predict(X[h]).reshape(int(h.sum()), -1)
                err[i, j] = math.sqrt(float(np.mean(((mean - Y[h]) / scale) ** 2)))
                ll[i, j] = float(np.mean(model._conditional_ll(X[h], Y[h])))
        diff = err - err[int(np.argmin(err.mean(axis=1)))]
        se = diff.std(axis=1, ddof=1) / math.sqrt(labels.size)
        self.cv_candidates_ = ks
        self.cv_error_, self.cv_error_se_, self.cv_fold_error_ = err.mean(axis=1), se, err
        self.cv_log_likelihood_, self.cv_fold_log_likelihood_ = ll.mean(axis=1), ll
        if self.cv_score == "likelihood":
            return int(ks[int(np.argmax(self.cv_log_likelihood_))])
        return int(ks[int(np.flatnonzero(diff.mean(axis=1) <= se)[0])])

    def _em(self, Z: np.ndarray, k: int):
        """EM on standardised data ``Z`` with ``k`` components."""
        from sklearn.mixture import GaussianMixture

        kw: dict[str, Any] = dict(n_components=k, covariance_type="full", reg_covar=float(self.reg_covar),
                                  max_iter=int(self.max_iter), tol=float(self.tol), n_init=int(self.n_init),
                                  random_state=self.random_state)
        if self.init == "time":
            w, mu, prec = _time_init(Z, k, max(float(self.reg_covar), _INIT_REG_FLOOR))
            kw.update(weights_init=w, means_init=mu, precisions_init=prec, n_init=1)
        else:
            kw["init_params"] = self.init
        return GaussianMixture(**kw).fit(Z)

    def _set_mixture(self, weights, means, covariances, n_in: int, n_out: int, y_1d: bool) -> None:
        self.weights_ = np.asarray(weights, dtype=np.float64)
        self.means_ = np.asarray(means, dtype=np.float64)
        self.covariances_ = np.asarray(covariances, dtype=np.float64)
        self.n_components_ = int(self.weights_.size)
        self.n_features_in_ = int(n_in)
        self.n_outputs_ = int(n_out)
        self._y_1d = bool(y_1d)
        default = tuple(range(n_in))
        self._cache = {default: _conditioner(self.weights_, self.means_, self.covariances_, default)}
        self._torch_cache = {}

    @classmethod
    def from_mixture(cls, weights, means, covariances, n_features_in: int, **params) -> GMMRegressor:
        """A fitted regressor from given mixture parameters over ``[X, Y]``.

        Parameters
        ----------
        weights : array-like, shape (K,)
            Positive, summing to 1.
        means : array-like, shape (K, D)
        covariances : array-like, shape (K, D, D)
            Symmetric positive definite.
        n_features_in : int
            The first ``n_features_in`` of the ``D`` columns are the inputs of ``predict``.
        **params
            Estimator parameters (as for ``__init__``), for refitting.
        """
        w = np.asarray(weights, dtype=np.float64)
        mu = np.asarray(means, dtype=np.float64)
        cov = np.asarray(covariances, dtype=np.float64)
        if w.ndim != 1 or mu.shape[:1] != w.shape or mu.ndim != 2 or cov.shape != mu.shape + mu.shape[1:]:
            raise DataError(f"from_mixture: expected weights (K,), means (K, D), covariances (K, D, D); got "
                            f"{w.shape}, {mu.shape}, {cov.shape}")
        if not (np.isfinite(w).all() and np.isfinite(mu).all() and np.isfinite(cov).all()):
            raise DataError("from_mixture: weights, means and covariances must be finite")
        if np.any(w <= 0) or not math.isclose(w.sum(), 1.0, rel_tol=1e-9):
            raise DataError(f"from_mixture: weights must be positive and sum to 1, got {w.tolist()}")
        diag = np.sqrt(np.abs(np.diagonal(cov, axis1=1, axis2=2)))
        if np.any(np.abs(cov - np.swapaxes(cov, 1, 2)) > 1e-10 * diag[:, :, None] * diag[:, None, :]):
            raise DataError("from_mixture: covariances must be symmetric")
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise DataError("from_mixture: covariances must be positive definite") from None
        D = mu.shape[1]
        if not (isinstance(n_features_in, numbers.Integral) and 1 <= n_features_in < D):
            raise DataError(f"from_mixture: n_features_in={n_features_in!r}, expected an int in [1, {D - 1}]")
        est = cls(n_components=int(w.size), **params)
        est._set_mixture(w, mu, cov, int(n_features_in), D - int(n_features_in), False)
        est.converged_ = True
        est.n_iter_ = 0
        return est

    # ------------------------------------------------------------------------------ predict

    def __sklearn_is_fitted__(self) -> bool:
        return "_cache" in self.__dict__

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.single_output = True
        tags.target_tags.multi_output = True
        return tags

    def __getstate__(self):
        state = super().__getstate__()
        if "_torch_cache" in state:
            state = dict(state, _torch_cache={})
        return state

    def predict(self, X, return_cov: bool = False):
        """Conditional mean of ``Y`` given ``X`` (and its covariance).

        Parameters
        ----------
        X : array-like, shape (n, n_features_in_)
        return_cov : bool
            Also return the conditional covariance.

        Returns
        -------
        mean : ndarray, shape (n, n_outputs_) (or (n,) if fitted on a 1-D ``y``)
        cov : ndarray, shape (n, n_outputs_, n_outputs_), only if ``return_cov``
        """
        cache = self.__dict__.get("_cache")
        if cache is None:
            raise NotFittedError(f"This {type(self).__name__} instance is not fitted yet. Call 'fit' with "
                                 f"appropriate arguments before using this estimator.")
        cond = cache[tuple(range(self.n_features_in_))]
        if (type(X) is np.ndarray and X.shape == (1, 1) and X.dtype == np.float64
                and cond.scalars is not None and math.isfinite(X[0, 0])):  # control-loop shortcut
            out = _gmr_scalar(cond, float(X[0, 0]), return_cov)
            if out is not None:
                mean = out[0] if self._y_1d else out[0].reshape(1, -1)
                return (mean, out[1][None]) if return_cov else mean
        X = self._check_X(X)
        mean, cov, _ = _gmr_numpy(cond, X, return_cov)
        _check_finite_output(X, mean, cov)
        mean = mean.ravel() if self._y_1d else mean
        return (mean, cov) if return_cov else mean

    def conditional_log_likelihood(self, X, Y) -> np.ndarray:
        """GMR's predictive log-density ``log p(y | x)`` of each sample (nats, in the data's units).

        Parameters
        ----------
        X : array-like, shape (n, n_features_in_)
        Y : array-like, shape (n, n_outputs_) (or (n,) for one output)

        Returns
        -------
        ndarray, shape (n,)
        """
        check_is_fitted(self)
        X = self._check_X(X)
        Y = self._check_X_split(np.asarray(Y, dtype=np.float64).reshape(X.shape[0], -1) if np.ndim(Y) == 1
                                else Y, self.n_outputs_)
        if Y.shape[0] != X.shape[0]:
            raise DataError(f"Y: expected {X.shape[0]} rows like X, got {Y.shape[0]}")
        return self._conditional_ll(X, Y)

    def _conditional_ll(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """``log p(y | x)`` ``(n,)`` of validated ``X`` (n, d_in) and ``Y`` (n, d_out)."""
        cond = self._cache[tuple(range(self.n_features_in_))]
        xc = X - cond.x_mean
        K, n, d_out = cond.n_components, X.shape[0], Y.shape[1]
        ll_x = _log_likelihoods(cond, xc, np.empty((K, n)))  # log w_k N(x; mu_k, S_k)
        mean = np.einsum("koi,ni->kon", cond.A, xc) + (cond.b + cond.y_mean)[:, :, None]  # (K, d_out, n)
        try:
            L = np.linalg.cholesky(cond.cov)
        except np.linalg.LinAlgError:
            raise DataError("a conditional covariance of the mixture is not positive definite; refit with a "
                            "larger reg_covar") from None
        z = solve_lower(L, Y.T[None] - mean)  # (K, d_out, n)
        log_det = np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
        ll_y = -0.5 * np.einsum("kon,kon->kn", z, z) - (log_det + 0.5 * d_out * math.log(2 * math.pi))[:, None]
        from scipy.special import logsumexp  # here: scipy.special takes a third of a second to import

        return logsumexp(ll_x + ll_y, axis=0) - logsumexp(ll_x, axis=0)

    def _check_X(self, X) -> np.ndarray:
        """``X`` as a finite float64 (n, n_features_in_) array; cheap for such arrays already."""
        if (type(X) is np.ndarray and X.dtype == np.float64 and X.ndim == 2 and X.shape[0] > 0
                and X.shape[1] == self.n_features_in_ and np.isfinite(X).all()):
            return X
        return validate_data(self, X, reset=False, dtype=np.float64)

    def condition(self, input_indices, X, *, return_cov: bool = False, return_responsibilities: bool = False):
        """GMR for any split: the distribution of the other columns given columns ``input_indices``.

        Parameters
        ----------
        input_indices : sequence of int
            Columns of the joint space ``[X, Y]`` that are given (in the order of ``X``'s
            columns); the remaining columns, in increasing order, are predicted.
        X : array-like, shape (n, len(input_indices))
        return_cov, return_responsibilities : bool
            Also return the conditional covariance ``(n, d_out, d_out)`` and the posterior
            component weights ``(n, K)``.

        Returns
        -------
        mean : ndarray, shape (n, d_out)
            Followed by ``cov`` and ``responsibilities`` when asked.
        """
        check_is_fitted(self)
        cond = self._conditioner_for(input_indices)
        X = self._check_X_split(X, len(cond.in_idx))
        mean, cov, h = _gmr_numpy(cond, X, return_cov, return_responsibilities)
        _check_finite_output(X, mean, cov)
        res = [mean] + ([cov] if return_cov else []) + ([h] if return_responsibilities else [])
        return res[0] if len(res) == 1 else tuple(res)

    def _conditioner_for(self, input_indices) -> _Conditioner:
        idx = self._check_indices(input_indices)
        cond = self._cache.get(idx)
        if cond is None:
            cond = self._cache[idx] = _conditioner(self.weights_, self.means_, self.covariances_, idx)
        return cond

    def _check_indices(self, input_indices) -> tuple[int, ...]:
        D = self.means_.shape[1]
        try:
            idx = tuple(int(i) for i in np.atleast_1d(np.asarray(input_indices)))
            ok = all(float(a) == b for a, b in zip(np.atleast_1d(np.asarray(input_indices)), idx))
        except (TypeError, ValueError):
            ok = False
        if not ok or not idx or len(set(idx)) != len(idx) or not all(0 <= i < D for i in idx) or len(idx) >= D:
            raise DataError(f"input_indices={input_indices!r}: expected distinct column indices in [0, {D - 1}], "
                            f"at least one and fewer than the {D} columns of the joint space")
        return idx

    def _check_X_split(self, X, d_in: int) -> np.ndarray:
        try:
            X = np.asarray(X, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise DataError(f"X: expected numbers ({exc})") from None
        if X.ndim != 2 or X.shape[1] != d_in or X.shape[0] == 0:
            raise DataError(f"X: expected shape (n >= 1, {d_in}) for {d_in} input column(s), got {X.shape}")
        if not np.isfinite(X).all():
            row = int(np.argwhere(~np.isfinite(X))[0, 0])
            raise DataError(f"X: non-finite value in row {row}: {X[row].tolist()}")
        return X

    # -------------------------------------------------------------------------------- torch

    def predict_torch(self, X, *, return_cov: bool = False, input_indices=None, device=None, dtype=None):
        """GMR on torch tensors (large batches, GPU); the same numbers as :meth:`condition`.

        Parameters
        ----------
        X : torch.Tensor or array-like, shape (n, d_in)
        return_cov : bool
        input_indices : sequence of int, optional
            As in :meth:`condition`; default the first ``n_features_in_`` columns.
        device : torch device or str, optional
            Default: ``X``'s device if it is a tensor, else ``"cpu"``.
        dtype : torch dtype, optional
            Default ``torch.float64``.

        Returns
        -------
        mean : torch.Tensor, shape (n, d_out)
        cov : torch.Tensor, shape (n, d_out, d_out), only if ``return_cov``
        """
        import torch  # lazily: importing this module must stay fast

        check_is_fitted(self)
        idx = tuple(range(self.n_features_in_)) if input_indices is None else self._check_indices(input_indices)
        cond = self._conditioner_for(idx)
        if device is None:
            device = X.device if isinstance(X, torch.Tensor) else "cpu"
        device, dtype = torch.device(device), torch.float64 if dtype is None else dtype
        key = (idx, str(device), str(dtype))
        params = self._torch_cache.get(key)
        if params is None:
            params = self._torch_cache[key] = _torch_params(cond, device, dtype)
        X = torch.as_tensor(X, device=device, dtype=dtype)
        if X.ndim != 2 or X.shape[1] != len(idx) or X.shape[0] == 0:
            raise DataError(f"X: expected shape (n >= 1, {len(idx)}) for {len(idx)} input column(s), "
                            f"got {tuple(X.shape)}")
        if not bool(torch.isfinite(X).all()):
            raise DataError("X: non-finite value (NaN or inf) in the queries")
        out = _gmr_torch(cond, params, X, return_cov)
        if not all(bool(torch.isfinite(o).all()) for o in out):
            _check_finite_output(X.cpu().numpy(), *(o.cpu().numpy() for o in out))
        return out if return_cov else out[0]

    # ---------------------------------------------------------------------------- save/load

    def to_arrays(self) -> tuple[dict[str, np.ndarray], dict]:
        """The fitted mixture as ``(arrays, meta)`` for :func:`forcelfd.io.save_arrays`."""
        check_is_fitted(self)
        params = self.get_params()
        rs = params["random_state"]
        params["random_state"] = rs if rs is None or isinstance(rs, numbers.Integral) else None
        params["bic_range"] = [int(v) for v in params["bic_range"]]
        arrays = {"weights": self.weights_, "means": self.means_, "covariances": self.covariances_}
        if hasattr(self, "bic_"):
            arrays.update(bic_candidates=self.bic_candidates_, bic=self.bic_)
        if hasattr(self, "cv_candidates_"):
            arrays.update({name.rstrip("_"): getattr(self, name) for name in _CV_ATTRIBUTES})
        meta = {"params": params, "n_features_in": self.n_features_in_, "y_1d": self._y_1d,
                "converged": self.converged_, "n_iter": self.n_iter_}
        return arrays, meta

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], meta: dict) -> GMMRegressor:
        """Inverse of :meth:`to_arrays`; raises ``KeyError``/``TypeError``/``ValueError`` if damaged."""
        params = dict(meta["params"])
        if isinstance(params.get("bic_range"), list):
            params["bic_range"] = tuple(params["bic_range"])
        n_components = params.pop("n_components")
        est = cls.from_mixture(arrays["weights"], arrays["means"], arrays["covariances"],
                               int(meta["n_features_in"]), **params)
        est.set_params(n_components=n_components)
        est._y_1d = bool(meta["y_1d"])
        est.converged_ = bool(meta["converged"])
        est.n_iter_ = int(meta["n_iter"])
        if "bic" in arrays:
            est.bic_candidates_, est.bic_ = arrays["bic_candidates"], arrays["bic"]
        if "cv_candidates" in arrays:
            for name in _CV_ATTRIBUTES:
                setattr(est, name, arrays[name.rstrip("_")])
        return est

    def save(self, path: str | os.PathLike):
        """Save the fitted mixture to a forcelfd file (kind ``"gmm_regressor"``, no pickle)."""
        return save_arrays(path, FILE_KIND, *self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike) -> GMMRegressor:
        """Load a regressor saved by :meth:`save`."""
        arrays, meta = load_arrays(path, FILE_KIND)
        try:
            return cls.from_arrays(arrays, meta)
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: damaged gmm_regressor file ({type(exc).__name__}: {exc})") from None


def _time_init(Z: np.ndarray, k: int, reg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights, means and precisions of ``k`` segments of the first column of ``Z``."""
    t = Z[:, 0]
    edges = np.linspace(t.min(), t.max(), k + 1)
    labels = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, k - 1)
    counts = np.bincount(labels, minlength=k)
    if counts.min() < 2:  # equal-count segments along the first column instead
        labels = np.empty(t.size, dtype=np.intp)
        labels[np.argsort(t, kind="stable")] = np.arange(t.size) * k // t.size
        counts = np.bincount(labels, minlength=k)
    onehot = np.eye(k)[labels]  # (n, k)
    n_k = np.maximum(counts, 1).astype(np.float64)
    means = (onehot.T @ Z) / n_k[:, None]
    dev = Z[None, :, :] - means[:, None, :]  # (k, n, D)
    covs = np.einsum("nk,kni,knj->kij", onehot, dev, dev) / n_k[:, None, None]
    few = counts < 2
    if few.any():
        covs[few] = np.cov(Z, rowvar=False, bias=True).reshape(Z.shape[1], Z.shape[1])
    covs += reg * np.eye(Z.shape[1])
    L = np.linalg.cholesky(covs)
    Linv = solve_lower(L, np.eye(Z.shape[1]))
    precisions = np.swapaxes(Linv, 1, 2) @ Linv
    weights = counts / counts.sum()
    weights = np.maximum(weights, 1e-12)
    return weights / weights.sum(), means, precisions
