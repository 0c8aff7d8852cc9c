"""The ``gmm_gmr`` learner: demonstrations of ``[t, pose, force]`` -> desired pose and force over time.

Lin et al. (section II-C/D) encode several demonstrations of time, the 6-D fingertip pose and
the 3-D fingertip force in one Gaussian mixture (K = 4 for pick-and-place: grasp, lift,
place, release) and retrieve smooth motion and force trajectories by Gaussian mixture
regression on time. This plugin does that with :class:`learners.GMMRegressor`:

1. each trial is reduced to one signal ``(T, 9)``: the chosen finger, or the mean over the
   tracked fingers (the fingertip midpoint and the average pinch force);
2. time runs from each trial's start, and every trial is resampled to ``trial_samples``
   uniform samples, so each trial weighs the same whatever its length or rate;
3. optionally (``align: dtw``) trials are warped onto a reference trial by dynamic time
   warping, which removes their differences in timing;
4. the mixture is fitted on the stacked ``[t, pose, force]`` samples (with ``n_components="cv"``
   ``K`` is chosen by leaving one trial out at a time, see :class:`learners.GMMRegressor`) and
   :meth:`GMMGMRLearner.generate` returns the GMR mean and covariances as a
   :class:`forcelfd.types.Trajectory`.
"""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING, Literal

import numpy as np

from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.io import load_arrays, save_arrays
from forcelfd.learner import Mixture
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.types import FORCE_DIM, POSE_DIM, DemonstrationSet, Trajectory
if TYPE_CHECKING:  # imported where a mixture is fitted or loaded: scikit-learn takes about 1 s to import
    from learners.gmr import GMMRegressor

__all__ = ["GMMGMRLearner", "check_components", "dtw_path", "dtw_warp", "trial_signal"]

FILE_KIND = "gmm_gmr_learner"
OUTPUT_NAMES = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "normal_n", "shear_x_n", "shear_y_n")


def _same_turns(ys: list[np.ndarray]) -> list[np.ndarray]:
    """Trials' orientations shifted by whole turns so that their means lie within pi of trial 0's."""
    ang = slice(3, POSE_DIM)
    ref = ys[0][:, ang].mean(0)
    out = []
    for y in ys:
        y = y.copy()
        y[:, ang] -= 2 * np.pi * np.round((y[:, ang].mean(0) - ref) / (2 * np.pi))
        out.append(y)
    return out


def check_components(n_components: int | str, bic_range: list[int]) -> None:
    """Fail with a ConfigError naming the key unless ``n_components`` is an int >= 1, 'bic' or 'cv' and
    ``bic_range`` is ``[lo, hi]`` with 1 <= lo <= hi (the choice of K shared by the mixture learners)."""
    k = n_components
    if isinstance(k, bool) or not (k in ("bic", "cv") or (isinstance(k, int) and k >= 1)):
        raise ConfigError(f"learner.n_components: got {k!r}, expected an int in [1, inf), 'bic' or 'cv'")
    r = list(bic_range)
    if len(r) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in r) or not 1 <= r[0] <= r[1]:
        raise ConfigError(f"learner.bic_range: got {bic_range!r}, expected [lo, hi] with 1 <= lo <= hi")


def trial_signal(pose: np.ndarray, force_n: np.ndarray, fingers: tuple[str, ...], finger: str) -> np.ndarray:
    """One trial's ``(T, 9)`` signal ``[pose (m, rad), force (N)]`` for ``finger`` or ``"mean"``.

    ``"mean"``: positions and forces are averaged over the fingers, orientations by their
    circular mean; orientations are unwrapped in time either way.
    """
    if finger == "mean":
        pos = pose[:, :, :3].mean(axis=0)
        ang = np.arctan2(np.sin(pose[:, :, 3:]).mean(axis=0), np.cos(pose[:, :, 3:]).mean(axis=0))
        force = force_n.mean(axis=0)
    else:
        if finger not in fingers:
            raise ConfigError(f"learner.finger: got {finger!r}, expected 'mean' or one of {list(fingers)}")
        i = fingers.index(finger)
        pos, ang, force = pose[i, :, :3], pose[i, :, 3:], force_n[i]
    return np.hstack([pos, np.unwrap(ang, axis=0), force])


def dtw_path(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Dynamic time warping of sequences ``a`` (n, d) and ``b`` (m, d) (Euclidean local cost).

    Each row of the accumulated cost is one vectorised min-plus scan:
    ``D[i, j] = S_j + min_{k <= j}(D'_k - S_k)`` with ``S`` the row's cumulative cost and
    ``D'`` the best entry from the row above; only the rows are looped.

    Returns
    -------
    ia, ib : ndarray of int
        The warping path (monotone, from (0, 0) to (n - 1, m - 1)).
    cost : float
        Accumulated cost of the path.
    """
    from scipy.spatial.distance import cdist  # here: scipy.spatial takes a quarter second to import

    cost = cdist(a, b)
    n, m = cost.shape
    D = np.empty((n, m))
    D[0] = np.cumsum(cost[0])
    for i in range(1, n):
        prev = D[i - 1]
        best = np.minimum(prev, np.concatenate([[np.inf], prev[:-1]]))  # from above or diagonal
        S = np.cumsum(cost[i])
        D[i] = S + np.minimum.accumulate(best + cost[i] - S)
    ia, ib = [n - 1], [m - 1]
    i, j = n - 1, m - 1
    while i > 0 or j > 0:  # backtrack: at most n + m steps
        if i == 0:
            j -= 1
        elif j == 0:
            i -= 1
        else:
            step = int(np.argmin((D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])))
            i, j = (i - 1, j - 1) if step == 0 else (i - 1, j) if step == 1 else (i, j - 1)
        ia.append(i)
        ib.append(j)
    return np.array(ia[::-1]), np.array(ib[::-1]), float(D[-1, -1])


def dtw_warp(ref: np.ndarray, seq: np.ndarray, ref_feat: np.ndarray, seq_feat: np.ndarray) -> np.ndarray:
    """``seq`` (m, d) warped onto the samples of ``ref``: per reference sample, the mean of the
    samples of ``seq`` that DTW on the features matches to it."""
    ia, ib, _ = dtw_path(ref_feat, seq_feat)
    counts = np.bincount(ia, minlength=len(ref)).astype(np.float64)
    out = np.stack([np.bincount(ia, weights=seq[ib, j], minlength=len(ref)) for j in range(seq.shape[1])], 1)
    return out / counts[:, None]


@register("learner", "gmm_gmr")
@dataclasses.dataclass
class GMMGMRLearner:
    """GMM/GMR learner: desired fingertip pose and force over time from demonstrations (Lin et al. II-C)."""

    n_components: int | Literal["bic", "cv"] = param(
        4, ge=1, doc="Gaussians K (Lin et al.: 4 = grasp, lift, place, release), or 'bic' or 'cv' (held-out "
        "trials) to choose in bic_range")
    bic_range: list[int] = param([1, 10], ge=1, doc="inclusive [lo, hi] range of K tried with n_components=bic "
                                 "or cv")
    cv_score: Literal["error", "likelihood"] = param(
        "error", doc="n_components=cv scores a held-out trial by the GMR mean's reproduction error or by the "
        "GMR likelihood (needs more trials)")
    init: Literal["time", "kmeans", "random"] = param(
        "time", doc="EM init: equal time segments (components follow the phases), kmeans or random")
    align: Literal["none", "dtw"] = param("none", doc="time alignment of the trials before fitting")
    align_reference: Literal["medoid", "first"] = param(
        "medoid", doc="trial the others are warped onto with align=dtw (medoid: least total DTW cost)")
    reg_covar: float = param(1e-4, ge=0.0, doc="covariance floor as a fraction of each column's variance")
    max_iter: int = param(200, ge=1, doc="EM iterations")
    tol: float = param(1e-4, gt=0.0, doc="EM convergence threshold on the mean log-likelihood gain")
    n_init: int = param(1, ge=1, doc="EM restarts (kmeans/random init)")
    seed: int = param(0, ge=0, doc="seed of the kmeans/random initialisation")
    finger: str = param("mean", doc="'mean' (fingertip midpoint, average pinch force) or a finger name")
    trial_samples: int = param(300, ge=2, doc="each trial is resampled to this many samples before fitting")
    n_out: int = param(500, ge=2, doc="samples of the generated trajectory")

    def __post_init__(self) -> None:
        check_components(self.n_components, self.bic_range)

    # ------------------------------------------------------------------------------------ fit

    def regressor(self) -> GMMRegressor:
        """An unfitted :class:`GMMRegressor` with this learner's settings."""
        from learners.gmr import GMMRegressor

        return GMMRegressor(n_components=self.n_components, init=self.init, bic_range=tuple(self.bic_range),
                            cv_score=self.cv_score, reg_covar=self.reg_covar, max_iter=self.max_iter, tol=self.tol,
                            n_init=self.n_init, random_state=self.seed)

    def fit(self, demo_set: DemonstrationSet) -> GMMGMRLearner:
        """Fit the mixture on ``[t, pose, force]`` of every trial (see the module docstring)."""
        if not isinstance(demo_set, DemonstrationSet):
            raise DataError(f"gmm_gmr.fit: expected a forcelfd.types.DemonstrationSet, got "
                            f"{type(demo_set).__name__}")
        trials = [self._resampled(tr) for tr in demo_set]
        trials = list(zip([t for t, _ in trials], _same_turns([y for _, y in trials])))
        reference = None
        if self.align == "dtw" and len(trials) > 1:
            trials, reference = self._aligned(trials)
        X = np.concatenate([t for t, _ in trials])[:, None]
        Y = np.vstack([y for _, y in trials])
        groups = np.repeat(np.arange(len(trials)), [t.size for t, _ in trials])
        if self.n_components == "cv" and len(trials) < 2:
            raise DataError(f"gmm_gmr: n_components=cv leaves one trial out at a time and needs at least 2 "
                            f"trials, got {len(trials)}")
        self.regressor_ = self.regressor().fit(X, Y, groups=groups)
        self.trials_ = trials
        self.duration_s_ = float(np.mean([t[-1] for t, _ in trials]))
        self.fingers_ = list(demo_set.fingers)
        self.reference_trial_ = reference
        return self

    def _resampled(self, demo) -> tuple[np.ndarray, np.ndarray]:
        """``(t from the trial's start (s), signal (trial_samples, 9))`` of one trial."""
        y = trial_signal(demo.pose, demo.force_n, demo.fingers, self.finger)
        t = demo.t_s - demo.t_s[0]
        tq = np.linspace(0.0, t[-1], self.trial_samples)
        return tq, np.stack([np.interp(tq, t, y[:, j]) for j in range(y.shape[1])], axis=1)

    def _aligned(self, trials: list[tuple[np.ndarray, np.ndarray]]) -> tuple[list, int]:
        """Trials warped by DTW onto the reference trial's time stamps."""
        ys = [y for _, y in trials]
        allys = np.vstack(ys)
        scale = allys.std(0)
        scale[scale <= 1e-12] = 1.0
        feats = [(y - allys.mean(0)) / scale for y in ys]
        if self.align_reference == "first":
            ref = 0
        else:
            n = len(ys)
            cost = np.zeros((n, n))
            for i in range(n):
                for j in range(i + 1, n):
                    cost[i, j] = cost[j, i] = dtw_path(feats[i], feats[j])[2]
            ref = int(np.argmin(cost.sum(1)))
        t_ref = trials[ref][0]
        out = [(t_ref, ys[ref] if i == ref else dtw_warp(ys[ref], y, feats[ref], feats[i]))
               for i, y in enumerate(ys)]
        return out, ref

    # ------------------------------------------------------------------------------- generate

    def generate(self, t_s=None) -> Trajectory:
        """The GMR trajectory: desired pose and force with their covariances at times ``t_s``.

        Parameters
        ----------
        t_s : array-like, shape (T,), optional
            Strictly increasing times from the task's start (s); default ``n_out`` samples over
            the mean demonstrated duration.
        """
        reg = self._fitted()
        if t_s is None:
            t_s = np.linspace(0.0, self.duration_s_, self.n_out)
        t = np.asarray(t_s, dtype=np.float64)
        if t.ndim != 1 or t.size == 0 or not np.isfinite(t).all():
            raise DataError(f"gmm_gmr.generate: t_s must be a finite 1-D array of times (s), got shape {t.shape}")
        mean, cov = reg.predict(t[:, None], return_cov=True)
        p, f = slice(0, POSE_DIM), slice(POSE_DIM, POSE_DIM + FORCE_DIM)
        return Trajectory(t, mean[:, p], mean[:, f], cov[:, p, p], cov[:, f, f], meta=self._meta())

    def training_trials(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The trials as fitted (:class:`forcelfd.learner.TrialsView`): ``(t_s (T,), signal (T, 9))`` each,
        resampled and, with ``align=dtw``, warped onto the reference trial."""
        self._fitted()
        return list(self.trials_)

    def mixture(self) -> Mixture:
        """The fitted components over ``[t, pose, force]`` (:class:`forcelfd.learner.MixtureView`)."""
        reg = self._fitted()
        return Mixture(reg.weights_, reg.means_, reg.covariances_)

    def _fitted(self) -> GMMRegressor:
        if not hasattr(self, "regressor_"):
            raise DataError("gmm_gmr: call fit(demo_set) before generate() or save()")
        return self.regressor_

    def _meta(self) -> dict:
        reg = self.regressor_
        return {"learner": "gmm_gmr", "n_components": reg.n_components_, "converged": reg.converged_,
                "init": self.init, "align": self.align, "finger": self.finger, "fingers": self.fingers_,
                "n_trials": len(self.trials_), "reference_trial": self.reference_trial_,
                "duration_s": self.duration_s_, "time_origin": "trial start", "outputs": list(OUTPUT_NAMES)}

    # ------------------------------------------------------------------------------ save/load

    def save(self, path: str | os.PathLike):
        """Save the fitted learner (mixture, settings, training trials) without pickles."""
        arrays, reg_meta = self._fitted().to_arrays()
        for i, (t, y) in enumerate(self.trials_):
            arrays[f"trial{i}.t_s"], arrays[f"trial{i}.y"] = t, y
        meta = {"params": dataclasses.asdict(self), "regressor": reg_meta, "fitted": self._meta()}
        return save_arrays(path, FILE_KIND, arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike) -> GMMGMRLearner:
        """Load a learner saved by :meth:`save`."""
        from learners.gmr import GMMRegressor

        arrays, meta = load_arrays(path, FILE_KIND)
        try:
            learner = cls(**meta["params"])
            learner.regressor_ = GMMRegressor.from_arrays(arrays, meta["regressor"])
            fitted = meta["fitted"]
            learner.trials_ = [(arrays[f"trial{i}.t_s"], arrays[f"trial{i}.y"]) for i in range(fitted["n_trials"])]
            learner.duration_s_ = float(fitted["duration_s"])
            learner.fingers_ = list(fitted["fingers"])
            learner.reference_trial_ = fitted["reference_trial"]
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: damaged {FILE_KIND} file ({type(exc).__name__}: {exc})") from None
        return learner
