"""The ``tp_gmm`` learner: a task-parameterised GMM over ``[t, pose, force]`` that adapts to new task frames.

Calinon's task-parameterised Gaussian mixture (TP-GMM; "A tutorial on task-parameterized movement
learning and retrieval", Intelligent Service Robotics 2016) sees every demonstration from several
task frames at once, here ``"object"`` (the object at pick-up) and ``"place"`` (the place target),
and reproduces the task at frames never demonstrated:

1. each trial is reduced to the ``(T, 9)`` signal of :func:`learners.gmm_gmr.trial_signal` (the
   fingertip midpoint and the mean pinch force, or one finger), time runs from the trial's start and
   every trial is resampled to ``trial_samples`` samples, as in ``gmm_gmr``;
2. a sample ``x = [t, x, y, z, roll, pitch, yaw, fn, fsx, fsy]`` (10 columns) is written in frame
   ``j`` (origin ``p_j``, rotation ``yaw_j`` about the vertical, from the trial's ``meta["frames"]``,
   :func:`forcelfd.learner.demo_frames`) as ``x_j = A_j^-1 (x - b_j)`` with
   ``A_j = blockdiag(1, Rz(yaw_j), I2, 1, I3)`` and ``b_j = [0, p_j, 0, 0, yaw_j, 0, 0, 0]``
   (:func:`frame_transform`): positions relative to the frame, yaw relative to the frame's yaw (exact
   for roll-pitch-yaw with ``R = Rz(yaw) Ry(pitch) Rx(roll)``: ``Rz(a) R`` has the same roll and pitch
   and yaw ``+ a``), time, roll, pitch and the grip force unchanged (no rotation applies to them);
3. expectation-maximisation fits one mixture whose component ``k`` has a weight ``pi_k`` and, in each
   frame ``j``, a mean ``mu_kj`` and covariance ``S_kj`` (K x 2 Gaussians). The frames share the
   responsibilities: ``h_nk ~ pi_k prod_j N(x_nj; mu_kj, S_kj)`` (``frame_pooling: product``, Calinon's
   EM; ``geometric`` raises each frame's likelihood to the power ``1 / P``, see below). The M-step is
   the weighted mean and covariance of each frame's local data plus a floor of ``reg_covar`` times
   each local column's variance (EM runs on each frame's standardised data, as ``gmm_gmr``'s does).
   Initialisation cuts time into ``K`` equal segments (equal-count segments if one would hold fewer
   than 2 samples), like ``gmm_gmr``'s ``init: time``;
4. at new frames every component's local Gaussians are mapped into the world
   (``A_j mu_kj + b_j``, ``A_j S_kj A_j^T``) and multiplied: precision ``L_k = sum_j S_kj'^-1``,
   covariance ``S_k = L_k^-1``, mean ``S_k sum_j S_kj'^-1 mu_kj'`` (where one frame is sure, e.g. the
   position relative to the object at grasp, it dominates). Gaussian mixture regression on time
   (:class:`learners.GMMRegressor`) of the resulting world mixture gives the pose ``(T, 6)``, the
   force ``(T, 3)`` and their covariances.

``frame_pooling``. With ``product`` (Calinon) ``P`` frames that agree are counted as ``P`` pieces of
evidence: with both frames at the identity the E-step uses ``N(x; mu_k, S_k)^2`` (sharper
responsibilities than a plain GMM's) and the reproduced components have covariance ``S_k / 2`` (so
narrower GMR gates in time and half the predicted covariance). ``geometric`` pools the frames by the
geometric mean of their likelihoods, ``prod_j N_j^(1/P)``, in EM and at reproduction (precision
``sum_j S_kj'^-1 / P``): the component means are the same precision-weighted means, but frames that
agree are not double-counted, and with both frames at the identity the model *is* ``gmm_gmr``'s
world-frame GMM/GMR (same initialisation, same EM, same regularisation).

Angles. Roll, pitch and yaw are made continuous within each trial (``trial_signal``) and across the
trials (whole turns, relative to the first trial); each frame's local yaw is put on one branch
(whole turns per trial, the first trial's mean within ``[-pi, pi]``), and the frame yaw each trial
then implies is kept (:attr:`TPGMMLearner.frames_`). A reproduction frame's yaw is moved by whole
turns to within ``pi`` of the demonstrations' mean frame yaw, so the frames' predictions of the world
yaw lie on one branch; the generated yaw may therefore differ from a caller's convention by whole
turns. All of it depends on the data only through differences, so the learner is equivariant: moving
the demonstrations and their frames by one rigid motion about the vertical moves the trajectory
generated at the moved frames by that motion (yaw modulo whole turns).

``generate()`` (the :class:`forcelfd.learner.DemonstrationLearner` call, which has no frames)
reproduces the task at the **mean of the demonstrations' frames** (mean origin, mean yaw on the
branch above), :meth:`TPGMMLearner.default_frames`.

``n_components``: an int, ``"bic"`` (the Bayesian information criterion of the frame-pooled
likelihood over ``bic_range``; the frames are views of the same samples, so this is a heuristic, and
like any BIC on trajectory samples it tends to the largest ``K``) or ``"cv"`` (leave one
demonstration out: fit each ``K`` of ``bic_range`` on the others, reproduce the held-out one **at its
own frames**, score the RMS error of the GMR mean with each output divided by its standard deviation,
and take the smallest ``K`` within one paired standard error of the least, the rule of
:class:`learners.GMMRegressor`'s ``cv_score="error"``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from typing import ClassVar, Literal

import numpy as np

from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.io import load_arrays, save_arrays
from forcelfd.learner import Mixture, TaskFrame, demo_frames
from forcelfd.params import describe, param
from forcelfd.registry import register
from forcelfd.types import FORCE_DIM, POSE_DIM, DemonstrationSet, Trajectory
from learners.gmm_gmr import OUTPUT_NAMES, check_components, trial_signal

__all__ = ["TPGMMLearner", "frame_transform", "frames_figure", "FRAME_NAMES"]

FILE_KIND = "tp_gmm_learner"
FRAME_NAMES = ("object", "place")
DIM = 1 + POSE_DIM + FORCE_DIM  # [t, pose (6), force (3)]
POS = slice(1, 4)  # x, y, z (m) in a 10-column sample
ANGLES = slice(4, 7)  # roll, pitch, yaw (rad)
YAW = 6
TWO_PI = 2.0 * math.pi
_INIT_REG_FLOOR = 1e-6  # added to the initial segment covariances even when reg_covar = 0 (as gmm_gmr)


# ------------------------------------------------------------------------------------ frames

def frame_transform(position_m, yaw_rad) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` of frames at ``position_m`` (..., 3) m, ``yaw_rad`` (...) rad: ``A`` (..., 10, 10), ``b`` (..., 10).

    A sample ``x`` (10 columns ``[t, pose, force]``) in the world is ``A x_local + b``: ``A`` rotates
    the position by ``Rz(yaw)`` and is the identity elsewhere, ``b`` holds the origin and the yaw.
    """
    pos = np.asarray(position_m, dtype=np.float64)
    yaw = np.asarray(yaw_rad, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    A = np.broadcast_to(np.eye(DIM), yaw.shape + (DIM, DIM)).copy()
    A[..., 1, 1], A[..., 1, 2], A[..., 2, 1], A[..., 2, 2] = c, -s, s, c
    b = np.zeros(yaw.shape + (DIM,))
    b[..., POS] = pos
    b[..., YAW] = yaw
    return A, b


def _to_local(X: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A^-1 (x - b)`` of the rows of ``X`` (n, 10); ``A`` is orthogonal, so ``A^-1 = A^T``."""
    return (X - b) @ A


def _as_frame(name: str, value, where: str) -> TaskFrame:
    if isinstance(value, TaskFrame):
        return value
    try:
        return demo_frames({"frames": {name: value}})[name]
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise DataError(f"{where}['{name}']: expected a TaskFrame or {{'position_m': [x, y, z], 'yaw_rad': yaw}}, "
                        f"got {value!r} ({type(exc).__name__}: {exc})") from None


def _same_turns(ys: list[np.ndarray]) -> list[np.ndarray]:
    """Trials' orientations moved by whole turns so that their means lie within pi of trial 0's."""
    ref = ys[0][:, 3:POSE_DIM].mean(0)
    out = []
    for y in ys:
        y = y.copy()
        y[:, 3:POSE_DIM] -= TWO_PI * np.round((y[:, 3:POSE_DIM].mean(0) - ref) / TWO_PI)
        out.append(y)
    return out


# ------------------------------------------------------------------------------ the mixture

@dataclasses.dataclass(frozen=True, eq=False)
class _FrameMixture:
    """A fitted TP-GMM in the frames' local units: ``weights`` (K,), ``means`` (P, K, 10),
    ``covariances`` (P, K, 10, 10), and how EM went."""

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    converged: bool = True
    n_iter: int = 0
    log_likelihood: float = float("nan")  # mean per sample, of the standardised data

    def world(self, position_m: np.ndarray, yaw_rad: np.ndarray, pooling: str) -> Mixture:
        """The mixture over world ``[t, pose, force]`` at frames ``position_m`` (P, 3), ``yaw_rad`` (P,)."""
        A, b = frame_transform(position_m, yaw_rad)  # (P, D, D), (P, D)
        mu = np.einsum("pij,pkj->pki", A, self.means) + b[:, None, :]
        cov = np.einsum("pij,pkjl,pml->pkim", A, self.covariances, A)
        prec = _spd_inverse(cov)  # (P, K, D, D)
        lam = prec.sum(axis=0)
        if pooling == "geometric":
            lam = lam / A.shape[0]
        world_cov = _spd_inverse(lam)
        info = np.einsum("pkij,pkj->ki", prec, mu)
        if pooling == "geometric":
            info = info / A.shape[0]
        world_mu = np.einsum("kij,kj->ki", world_cov, info)
        return Mixture(self.weights.copy(), world_mu, world_cov)


def _spd_inverse(S: np.ndarray) -> np.ndarray:
    """Inverses of symmetric positive definite matrices (..., D, D), by Cholesky, symmetrised."""
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise DataError("tp_gmm: a component covariance is not positive definite; refit with a larger "
                        "reg_covar") from None
    Linv = np.linalg.inv(L)  # batched; triangular like L
    inv = np.swapaxes(Linv, -1, -2) @ Linv
    return 0.5 * (inv + np.swapaxes(inv, -1, -2))


def _time_init(Z: np.ndarray, k: int, reg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights (K,), means (P, K, D) and covariances (P, K, D, D) of ``k`` segments of time (column 0).

    ``Z`` (P, N, D): the standardised local data of the P frames (time is the same in each).
    """
    t = Z[0, :, 0]
    edges = np.linspace(t.min(), t.max(), k + 1)
    labels = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, k - 1)
    counts = np.bincount(labels, minlength=k)
    if counts.min() < 2:  # equal-count segments instead
        labels = np.empty(t.size, dtype=np.intp)
        labels[np.argsort(t, kind="stable")] = np.arange(t.size) * k // t.size
        counts = np.bincount(labels, minlength=k)
    onehot = np.eye(k)[labels]  # (N, K)
    n_k = np.maximum(counts, 1).astype(np.float64)
    means = np.einsum("nk,pnd->pkd", onehot, Z) / n_k[:, None]
    dev = Z[:, None, :, :] - means[:, :, None, :]  # (P, K, N, D)
    covs = np.einsum("nk,pkni,pknj->pkij", onehot, dev, dev) / n_k[:, None, None]
    few = counts < 2
    if few.any():
        for p in range(Z.shape[0]):  # frames, not samples
            covs[p, few] = np.cov(Z[p], rowvar=False, bias=True).reshape(Z.shape[2], Z.shape[2])
    covs += reg * np.eye(Z.shape[2])
    weights = np.maximum(counts / counts.sum(), 1e-12)
    return weights / weights.sum(), means, covs


def _e_step(Z: np.ndarray, weights: np.ndarray, means: np.ndarray, covs: np.ndarray,
            power: float) -> tuple[np.ndarray, float]:
    """Log-responsibilities (N, K) and the mean pooled log-likelihood of ``Z`` (P, N, D)."""
    try:
        L = np.linalg.cholesky(covs)  # (P, K, D, D)
    except np.linalg.LinAlgError:
        raise DataError("tp_gmm: a component covariance is not positive definite during EM; refit with a "
                        "larger reg_covar") from None
    D = Z.shape[2]
    Linv = np.linalg.inv(L)  # batched whitening (lower-triangular)
    z = Linv @ (np.swapaxes(Z, 1, 2)[:, None] - means[..., None])  # (P, K, D, N)
    log_det = np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(-1)  # (P, K)
    ll = -0.5 * (z * z).sum(axis=2) - (log_det + 0.5 * D * math.log(2 * math.pi))[:, :, None]
    log_prob = power * ll.sum(axis=0).T + np.log(weights)  # (N, K)
    from scipy.special import logsumexp  # here: scipy.special takes a third of a second to import

    norm = logsumexp(log_prob, axis=1)
    return log_prob - norm[:, None], float(norm.mean())


def _m_step(Z: np.ndarray, resp: np.ndarray, reg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights, per-frame means and covariances (+ ``reg`` on the diagonal) from responsibilities (N, K)."""
    nk = resp.sum(axis=0) + 10 * np.finfo(np.float64).eps
    means = (resp.T @ Z) / nk[:, None]
    dev = Z[:, None, :, :] - means[:, :, None, :]  # (P, K, N, D)
    covs = (np.swapaxes(dev, 2, 3) * resp.T[None, :, None, :]) @ dev / nk[:, None, None]
    covs += reg * np.eye(Z.shape[2])
    return nk / nk.sum(), means, covs


def _fit_em(local: list[np.ndarray], k: int, reg: float, max_iter: int, tol: float,
            pooling: str) -> tuple[_FrameMixture, int]:
    """EM of a K-component TP-GMM on the frames' local data ``local`` (P arrays (N, D)).

    Returns the mixture in local units and the number of free parameters (for BIC).
    """
    X = np.stack(local)  # (P, N, D)
    P, N, D = X.shape
    center = X.mean(axis=1)
    scale = X.std(axis=1)
    scale[scale <= 1e-12 * np.maximum(np.abs(center), 1.0)] = 1.0
    Z = (X - center[:, None, :]) / scale[:, None, :]
    power = 1.0 if pooling == "product" else 1.0 / P
    w, mu, cov = _time_init(Z, k, max(reg, _INIT_REG_FLOOR))
    lower, converged, n_iter = -math.inf, False, 0
    for n_iter in range(1, max_iter + 1):
        prev = lower
        log_resp, lower = _e_step(Z, w, mu, cov, power)
        w, mu, cov = _m_step(Z, np.exp(log_resp), reg)
        if abs(lower - prev) < tol:
            converged = True
            break
    _, final = _e_step(Z, w, mu, cov, power)
    means = center[:, None, :] + mu * scale[:, None, :]
    covs = cov * scale[:, None, :, None] * scale[:, None, None, :]
    covs = 0.5 * (covs + np.swapaxes(covs, -1, -2))
    n_params = (k - 1) + k * P * (D + D * (D + 1) // 2)
    return _FrameMixture(w, means, covs, converged, n_iter, final), n_params


# ------------------------------------------------------------------------------- the learner

@register("learner", "tp_gmm")
@dataclasses.dataclass
class TPGMMLearner:
    """Task-parameterised GMM/GMR (Calinon 2016): pose and force over time, adapted to object and place frames."""

    frame_names: ClassVar[tuple[str, ...]] = FRAME_NAMES

    n_components: int | Literal["bic", "cv"] = param(
        4, ge=1, doc="Gaussians K, or 'bic' or 'cv' (held-out demonstrations reproduced at their frames) to "
        "choose in bic_range")
    bic_range: list[int] = param([1, 10], ge=1, doc="inclusive [lo, hi] range of K tried with n_components=bic "
                                 "or cv")
    frame_pooling: Literal["product", "geometric"] = param(
        "product", doc="how the frames' Gaussians combine in EM and at reproduction: product (Calinon) or "
        "geometric (likelihoods to the power 1/P: agreeing frames are not double-counted)")
    reg_covar: float = param(1e-4, ge=0.0, doc="covariance floor as a fraction of each local column's variance")
    max_iter: int = param(200, ge=1, doc="EM iterations")
    tol: float = param(1e-4, gt=0.0, doc="EM convergence threshold on the mean log-likelihood gain")
    finger: str = param("mean", doc="'mean' (fingertip midpoint, average pinch force) or a finger name")
    trial_samples: int = param(300, ge=2, doc="each trial is resampled to this many samples before fitting")
    n_out: int = param(500, ge=2, doc="samples of the generated trajectory")

    def __post_init__(self) -> None:
        check_components(self.n_components, self.bic_range)
        if self.frame_pooling not in ("product", "geometric"):
            raise ConfigError(f"learner.frame_pooling: got {self.frame_pooling!r}, expected 'product' or "
                              f"'geometric'")
        if not isinstance(self.finger, str):
            raise ConfigError(f"learner.finger: got {self.finger!r}, expected 'mean' or a finger name")
        for info in describe(type(self)):  # the declared ranges, also for direct construction
            if info.name in ("n_components", "bic_range") or (info.ge is None and info.gt is None):
                continue
            v = getattr(self, info.name)
            kind = int if info.type is int else (int, float)
            ok = isinstance(v, kind) and not isinstance(v, bool) and math.isfinite(v)
            ok = ok and (info.ge is None or v >= info.ge) and (info.gt is None or v > info.gt)
            if not ok:
                what = "an int" if info.type is int else "a number"
                raise ConfigError(f"learner.{info.name}: got {v!r}, expected {what} in {info.range_text()}")

    # ------------------------------------------------------------------------------------ fit

    def fit(self, demo_set: DemonstrationSet) -> TPGMMLearner:
        """Fit the TP-GMM on every trial seen from its object and place frames (see the module docstring)."""
        if not isinstance(demo_set, DemonstrationSet):
            raise DataError(f"tp_gmm.fit: expected a forcelfd.types.DemonstrationSet, got {type(demo_set).__name__}")
        frames = np.stack([self._trial_frames(i, demo) for i, demo in enumerate(demo_set)])  # (n, P, 4)
        trials = [self._resampled(demo) for demo in demo_set]
        trials = list(zip([t for t, _ in trials], _same_turns([y for _, y in trials])))
        local, eff_yaw = self._local_data(trials, frames)
        n_samples = sum(t.size for t, _ in trials)
        k = self.n_components
        if isinstance(k, int) and k > n_samples:
            raise DataError(f"tp_gmm: K larger than the number of samples: n_components={k} > n_samples={n_samples}")
        self.__dict__.pop("bic_", None)
        self.__dict__.pop("cv_error_", None)
        everyone = np.arange(len(trials))
        if k == "cv":
            if len(trials) < 2:
                raise DataError(f"tp_gmm: n_components=cv leaves one trial out at a time and needs at least 2 "
                                f"trials, got {len(trials)}")
            k = self._cv_select(trials, frames, local, eff_yaw)
            model = self._fit_subset(local, everyone, k)[0]
        elif k == "bic":
            lo, hi = self.bic_range
            ks = np.arange(lo, min(hi, n_samples) + 1)
            fits = [self._fit_subset(local, everyone, int(kk)) for kk in ks]
            bic = np.array([-2.0 * m.log_likelihood * n_samples + n_par * math.log(n_samples) for m, n_par in fits])
            model = fits[int(np.argmin(bic))][0]
            self.bic_candidates_, self.bic_ = ks, bic
        else:
            model = self._fit_subset(local, everyone, int(k))[0]
        self.model_ = model
        self.trials_ = trials
        self.demo_frames_ = frames
        self.frames_ = frames.copy()
        self.frames_[:, :, 3] = eff_yaw
        self.duration_s_ = float(np.mean([t[-1] for t, _ in trials]))
        self.fingers_ = list(demo_set.fingers)
        return self

    def _trial_frames(self, i: int, demo) -> np.ndarray:
        """``(P, 4)``: each frame's ``[x, y, z, yaw]`` of trial ``i``, with errors naming trial and frame."""
        meta_frames = demo.meta.get("frames")
        if not meta_frames:
            raise DataError(f"tp_gmm: trials[{i}] has no meta['frames']; it needs the frames {list(self.frame_names)} "
                            f"as {{name: {{'position_m': [x, y, z], 'yaw_rad': yaw}}}}")
        if not isinstance(meta_frames, Mapping):
            raise DataError(f"tp_gmm: trials[{i}] meta['frames'] must be a mapping of frame names, got "
                            f"{type(meta_frames).__name__}")
        out = np.empty((len(self.frame_names), 4))
        for j, name in enumerate(self.frame_names):
            if name not in meta_frames:
                raise DataError(f"tp_gmm: trials[{i}] lacks the frame '{name}' in meta['frames'] (it has "
                                f"{sorted(meta_frames)})")
            f = _as_frame(name, meta_frames[name], f"tp_gmm: trials[{i}] meta['frames']")
            out[j, :3], out[j, 3] = f.position_m, f.yaw_rad
        return out

    def _resampled(self, demo) -> tuple[np.ndarray, np.ndarray]:
        """``(t from the trial's start (s), signal (trial_samples, 9))`` of one trial."""
        y = trial_signal(demo.pose, demo.force_n, demo.fingers, self.finger)
        t = demo.t_s - demo.t_s[0]
        tq = np.linspace(0.0, t[-1], self.trial_samples)
        return tq, np.stack([np.interp(tq, t, y[:, j]) for j in range(y.shape[1])], axis=1)

    def _local_data(self, trials, frames: np.ndarray) -> tuple[list[list[np.ndarray]], np.ndarray]:
        """Per frame, per trial, the samples ``[t, y]`` in the frame (yaw on one branch), and the frame
        yaws ``(n, P)`` that branch implies."""
        A, b = frame_transform(frames[:, :, :3], frames[:, :, 3])  # (n, P, D, D), (n, P, D)
        n, P = frames.shape[:2]
        local: list[list[np.ndarray]] = [[] for _ in range(P)]
        eff = frames[:, :, 3].copy()
        for j in range(P):  # frames
            ref = None
            for i, (t, y) in enumerate(trials):  # trials (their samples are vectorised)
                x = _to_local(np.column_stack([t, y]), A[i, j], b[i, j])
                m = x[:, YAW].mean()
                if ref is None:
                    ref = m - TWO_PI * np.round(m / TWO_PI)
                turns = np.round((m - ref) / TWO_PI)
                x[:, YAW] -= TWO_PI * turns
                eff[i, j] += TWO_PI * turns
                local[j].append(x)
        return local, eff

    def _fit_subset(self, local, idx: np.ndarray, k: int) -> tuple[_FrameMixture, int]:
        data = [np.vstack([local[j][i] for i in idx]) for j in range(len(local))]
        if k > data[0].shape[0]:
            raise DataError(f"tp_gmm: K larger than the number of samples: n_components={k} > "
                            f"n_samples={data[0].shape[0]}")
        return _fit_em(data, k, float(self.reg_covar), int(self.max_iter), float(self.tol), self.frame_pooling)

    def _cv_select(self, trials, frames: np.ndarray, local, eff_yaw: np.ndarray) -> int:
        """``K`` by leaving one demonstration out, reproduced at its own frames (see the module docstring)."""
        n = len(trials)
        lo, hi = self.bic_range
        n_train = min(sum(trials[i][0].size for i in range(n) if i != j) for j in range(n))
        if n_train < lo:
            raise DataError(f"tp_gmm: a training fold has {n_train} samples, fewer than bic_range[0] = {lo}")
        ks = np.arange(lo, min(hi, n_train) + 1)
        Y = np.vstack([y for _, y in trials])
        scale = Y.std(axis=0)
        scale[scale <= 1e-12 * np.maximum(np.abs(Y.mean(axis=0)), 1.0)] = 1.0
        err = np.empty((ks.size, n))
        for j in range(n):
            train = np.array([i for i in range(n) if i != j])
            t, y = trials[j]
            for a, k in enumerate(ks):
                model = self._fit_subset(local, train, int(k))[0]
                yaw = _snap(frames[j, :, 3], eff_yaw[train].mean(axis=0))
                mean = _gmr(model.world(frames[j, :, :3], yaw, self.frame_pooling), t)[0]
                d = mean - y
                d[:, 3:POSE_DIM] = (d[:, 3:POSE_DIM] + math.pi) % TWO_PI - math.pi
                err[a, j] = math.sqrt(float(np.mean((d / scale) ** 2)))
        diff = err - err[int(np.argmin(err.mean(axis=1)))]
        se = diff.std(axis=1, ddof=1) / math.sqrt(n)
        self.cv_candidates_, self.cv_error_, self.cv_error_se_, self.cv_fold_error_ = ks, err.mean(1), se, err
        return int(ks[int(np.flatnonzero(diff.mean(axis=1) <= se)[0])])

    # ------------------------------------------------------------------------------- generate

    def default_frames(self) -> dict[str, TaskFrame]:
        """The frames :meth:`generate` reproduces at: the mean of the demonstrations' frames (origin and yaw)."""
        self._fitted()
        mean = self.frames_.mean(axis=0)
        return {name: TaskFrame(mean[j, :3], float(mean[j, 3])) for j, name in enumerate(self.frame_names)}

    def generate(self, t_s=None) -> Trajectory:
        """The trajectory at the mean of the demonstrations' frames (:meth:`default_frames`), as
        :meth:`generate_at`."""
        return self.generate_at(self.default_frames(), t_s)

    def generate_at(self, frames: Mapping[str, TaskFrame], t_s=None) -> Trajectory:
        """The GMR trajectory for the task whose frames are ``frames`` (:class:`forcelfd.learner.FrameConditioned`).

        Parameters
        ----------
        frames : mapping of str to TaskFrame
            At least ``"object"`` and ``"place"`` (TaskFrames, or their ``meta`` form
            ``{"position_m": [x, y, z], "yaw_rad": yaw}``), in the world of the demonstrations' frames;
            other names are ignored.
        t_s : array-like, shape (T,), optional
            Strictly increasing times from the task's start (s); default ``n_out`` samples over the mean
            demonstrated duration.
        """
        self._fitted()
        pos, yaw = self._frame_arrays(frames)
        if t_s is None:
            t_s = np.linspace(0.0, self.duration_s_, self.n_out)
        t = np.asarray(t_s, dtype=np.float64)
        if t.ndim != 1 or t.size == 0 or not np.isfinite(t).all():
            raise DataError(f"tp_gmm.generate: t_s must be a finite 1-D array of times (s), got shape {t.shape}")
        mean, cov = _gmr(self.model_.world(pos, yaw, self.frame_pooling), t)
        p, f = slice(0, POSE_DIM), slice(POSE_DIM, POSE_DIM + FORCE_DIM)
        used = {name: TaskFrame(pos[j], float(yaw[j])).to_meta() for j, name in enumerate(self.frame_names)}
        return Trajectory(t, mean[:, p], mean[:, f], cov[:, p, p], cov[:, f, f], meta={**self._meta(), "frames": used})

    def mixture_at(self, frames: Mapping[str, TaskFrame]) -> Mixture:
        """The world mixture over ``[t, pose, force]`` at ``frames`` (the components GMR conditions on)."""
        self._fitted()
        return self.model_.world(*self._frame_arrays(frames), self.frame_pooling)

    def mixture(self) -> Mixture:
        """The world mixture at :meth:`default_frames` (:class:`forcelfd.learner.MixtureView`)."""
        return self.mixture_at(self.default_frames())

    def frame_mixture(self, name: str) -> Mixture:
        """The components as seen in frame ``name``: local ``[t, pose, force]`` means and covariances."""
        self._fitted()
        j = self._frame_index(name)
        return Mixture(self.model_.weights.copy(), self.model_.means[j].copy(), self.model_.covariances[j].copy())

    def training_trials(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The trials as fitted, in the world (:class:`forcelfd.learner.TrialsView`): ``(t_s (T,), signal (T, 9))``."""
        self._fitted()
        return list(self.trials_)

    def local_trials(self, name: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """The trials as frame ``name`` sees them: ``(t_s (T,), local signal (T, 9))`` each."""
        self._fitted()
        j = self._frame_index(name)
        A, b = frame_transform(self.frames_[:, j, :3], self.frames_[:, j, 3])
        return [(t, _to_local(np.column_stack([t, y]), A[i], b[i])[:, 1:]) for i, (t, y) in enumerate(self.trials_)]

    def _frame_index(self, name: str) -> int:
        if name not in self.frame_names:
            raise DataError(f"tp_gmm: unknown frame {name!r}; the frames are {list(self.frame_names)}")
        return self.frame_names.index(name)

    def _frame_arrays(self, frames) -> tuple[np.ndarray, np.ndarray]:
        """Positions (P, 3) and yaws (P,) of ``frames``, yaws moved onto the demonstrations' branch."""
        if not isinstance(frames, Mapping):
            raise DataError(f"tp_gmm.generate_at: frames must be a mapping of frame names to TaskFrames, got "
                            f"{type(frames).__name__}")
        missing = [n for n in self.frame_names if n not in frames]
        if missing:
            raise DataError(f"tp_gmm.generate_at: missing the frame '{missing[0]}' (needs {list(self.frame_names)}, "
                            f"got {sorted(frames)})")
        fs = [_as_frame(n, frames[n], "tp_gmm.generate_at: frames") for n in self.frame_names]
        pos = np.stack([f.position_m for f in fs])
        yaw = _snap(np.array([f.yaw_rad for f in fs]), self.frames_[:, :, 3].mean(axis=0))
        return pos, yaw

    def _fitted(self) -> _FrameMixture:
        if not hasattr(self, "model_"):
            raise DataError("tp_gmm: call fit(demo_set) before generate(), generate_at() or save()")
        return self.model_

    def _meta(self) -> dict:
        m = self.model_
        return {"learner": "tp_gmm", "n_components": int(m.weights.size), "converged": bool(m.converged),
                "frame_pooling": self.frame_pooling, "finger": self.finger, "fingers": self.fingers_,
                "n_trials": len(self.trials_), "duration_s": self.duration_s_, "time_origin": "trial start",
                "frame_names": list(self.frame_names), "outputs": list(OUTPUT_NAMES)}

    def frames_figure(self, frames: Mapping[str, TaskFrame] | None = None):
        """:func:`frames_figure` of this learner (:class:`forcelfd.learner.FramesFigure`)."""
        return frames_figure(self, frames)

    # ------------------------------------------------------------------------------ save/load

    def save(self, path: str | os.PathLike):
        """Save the fitted learner (mixture, frames, training trials) without pickles."""
        m = self._fitted()
        arrays = {"weights": m.weights, "means": m.means, "covariances": m.covariances,
                  "demo_frames": self.demo_frames_, "frames": self.frames_}
        for i, (t, y) in enumerate(self.trials_):
            arrays[f"trial{i}.t_s"], arrays[f"trial{i}.y"] = t, y
        for name in ("bic_candidates_", "bic_", "cv_candidates_", "cv_error_", "cv_error_se_", "cv_fold_error_"):
            if hasattr(self, name):
                arrays[f"select.{name.rstrip('_')}"] = getattr(self, name)
        meta = {"params": dataclasses.asdict(self), "fitted": self._meta(),
                "em": {"converged": bool(m.converged), "n_iter": int(m.n_iter), "log_likelihood": m.log_likelihood}}
        return save_arrays(path, FILE_KIND, arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike) -> TPGMMLearner:
        """Load a learner saved by :meth:`save`."""
        arrays, meta = load_arrays(path, FILE_KIND)
        try:
            learner = cls(**meta["params"])
            em = meta["em"]
            learner.model_ = _FrameMixture(arrays["weights"], arrays["means"], arrays["covariances"],
                                           bool(em["converged"]), int(em["n_iter"]), float(em["log_likelihood"]))
            fitted = meta["fitted"]
            learner.trials_ = [(arrays[f"trial{i}.t_s"], arrays[f"trial{i}.y"]) for i in range(fitted["n_trials"])]
            learner.demo_frames_, learner.frames_ = arrays["demo_frames"], arrays["frames"]
            learner.duration_s_ = float(fitted["duration_s"])
            learner.fingers_ = list(fitted["fingers"])
            for key, val in arrays.items():
                if key.startswith("select."):
                    setattr(learner, key.removeprefix("select.") + "_", val)
            P, K = len(cls.frame_names), learner.model_.weights.size
            if learner.model_.means.shape != (P, K, DIM) or learner.frames_.shape[1:] != (P, 4):
                raise ValueError(f"means {learner.model_.means.shape}, frames {learner.frames_.shape}")
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: damaged {FILE_KIND} file ({type(exc).__name__}: {exc})") from None
        return learner


def _snap(yaw: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``yaw`` moved by whole turns to within pi of ``ref``."""
    return yaw - TWO_PI * np.round((yaw - ref) / TWO_PI)


def _gmr(mix: Mixture, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """GMR of a world mixture on time: mean (T, 9) and covariance (T, 9, 9) at times ``t`` (T,)."""
    from learners.gmr import GMMRegressor  # here: scikit-learn takes about 1 s to import

    reg = GMMRegressor.from_mixture(mix.weights, mix.means, mix.covariances, 1)
    return reg.predict(t[:, None], return_cov=True)


# ---------------------------------------------------------------------------------- figure

def frames_figure(learner: TPGMMLearner, frames: Mapping[str, TaskFrame] | None = None):
    """The demonstrations in each frame and the trajectory adapted to ``frames`` (a matplotlib Figure).

    One panel per frame: the demonstrations' x-y paths as that frame sees them, with the components'
    1- and 2-sigma ellipses there; and one panel of the world: the demonstrations, their frames, the
    world components at ``frames`` and the reproduced path (default frames: :meth:`TPGMMLearner.default_frames`).
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Ellipse

    learner._fitted()
    frames = learner.default_frames() if frames is None else frames
    traj = learner.generate_at(frames)
    world = learner.mixture_at(frames)
    K = world.weights.size
    colors = matplotlib.colormaps["tab10"](np.arange(K) % 10)
    P = len(learner.frame_names)
    fig = Figure(figsize=(4.6 * (P + 1), 4.6), layout="constrained")  # not registered with pyplot
    FigureCanvasAgg(fig)  # rendered by Agg whatever pyplot's backend
    axes = fig.subplots(1, P + 1, squeeze=True)

    def ellipses(ax, means, covs):
        for k in range(K):
            vals, vecs = np.linalg.eigh(covs[k][POS, POS][:2, :2])
            vals = np.maximum(vals, 0.0)
            angle = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
            for n_sigma, alpha in ((1.0, 0.35), (2.0, 0.15)):
                ax.add_patch(Ellipse(tuple(means[k, 1:3]), 2 * n_sigma * np.sqrt(vals[1]),
                                     2 * n_sigma * np.sqrt(vals[0]), angle=angle, facecolor=colors[k],
                                     edgecolor=colors[k], alpha=alpha, lw=1.0))

    def frame_marker(ax, x, y, yaw, color, label, size):
        ax.plot([x], [y], marker="o", color=color, ms=5, label=label)
        ax.annotate("", xy=(x + size * math.cos(yaw), y + size * math.sin(yaw)), xytext=(x, y),
                    arrowprops=dict(arrowstyle="->", color=color, lw=1.2))

    span = np.ptp(np.vstack([y[:, :2] for _, y in learner.trials_]), axis=0).max()
    arrow = 0.08 * max(span, 1e-3)
    frame_colors = ("tab:red", "tab:green", "tab:purple", "tab:orange")
    for j, name in enumerate(learner.frame_names):
        ax = axes[j]
        for i, (_, y) in enumerate(learner.local_trials(name)):
            ax.plot(y[:, 0], y[:, 1], color="0.55", lw=0.8, label="demonstrations" if i == 0 else None)
        mix = learner.frame_mixture(name)
        ellipses(ax, mix.means, mix.covariances)
        frame_marker(ax, 0.0, 0.0, 0.0, frame_colors[j % 4], f"{name} frame", arrow)
        ax.set_title(f"in the {name} frame")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    ax = axes[P]
    for i, (_, y) in enumerate(learner.trials_):
        ax.plot(y[:, 0], y[:, 1], color="0.75", lw=0.8, label="demonstrations" if i == 0 else None)
    for j, name in enumerate(learner.frame_names):
        f = learner.demo_frames_[:, j]
        ax.scatter(f[:, 0], f[:, 1], s=12, color=frame_colors[j % 4], alpha=0.5, label=f"demonstrated {name}")
    ellipses(ax, world.means, world.covariances)
    ax.plot(traj.pose[:, 0], traj.pose[:, 1], color="k", lw=2.0, label="reproduction")
    for j, name in enumerate(learner.frame_names):
        f = traj.meta["frames"][name]
        frame_marker(ax, f["position_m"][0], f["position_m"][1], f["yaw_rad"], frame_colors[j % 4],
                     f"new {name}", arrow)
    ax.set_title("in the world, at the new frames")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    for ax in axes:
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"TP-GMM: {K} components, frames {', '.join(learner.frame_names)}")
    return fig
