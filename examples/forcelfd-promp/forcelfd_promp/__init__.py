"""Probabilistic movement primitives (Paraschos et al. 2013), as a forcelfd demonstration learner.

1. Each demonstration becomes a signal ``(T, 9)``: the fingertip midpoint's pose (m, rad) and the
   fingers' mean force (N), over the phase ``z = t / duration`` in [0, 1] from the trial's start.
2. On normalised Gaussian basis functions ``Phi`` of the phase, ridge regression gives each
   demonstration one weight vector, all 9 outputs stacked (so pose and force co-vary).
3. The weights' mean ``mu_w`` and covariance ``Sigma_w`` are the model: the trajectory is
   ``Phi mu_w`` with covariance ``Phi Sigma_w Phi^T`` at each time.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.io import load_arrays, save_arrays
from forcelfd.params import param
from forcelfd.registry import register
from forcelfd.types import DemonstrationSet, Trajectory

FILE_KIND = "promp_learner"
N_OUT = 9  # x, y, z (m), roll, pitch, yaw (rad), normal, shear x, shear y (N)


def trial_signal(demo) -> np.ndarray:
    """``(T, 9)``: the fingertip midpoint's pose (orientations by circular mean, unwrapped), mean force."""
    pos = demo.pose[:, :, :3].mean(axis=0)
    ang = np.arctan2(np.sin(demo.pose[:, :, 3:]).mean(axis=0), np.cos(demo.pose[:, :, 3:]).mean(axis=0))
    return np.hstack([pos, np.unwrap(ang, axis=0), demo.force_n.mean(axis=0)])


@register("learner", "promp")
@dataclasses.dataclass
class ProMP:
    """ProMP learner: a Gaussian over basis-function weights of the demonstrated pose and force."""

    n_basis: int = param(20, ge=2, doc="Gaussian basis functions over the phase, per output")
    width: float = param(1.0, gt=0, doc="basis width (standard deviation) relative to the centre spacing")
    ridge: float = param(1e-6, ge=0, doc="ridge penalty of each demonstration's weight fit (per sample)")
    cov_reg: float = param(1e-6, gt=0, doc="added to the weight covariance's diagonal (squared output units)")
    trial_samples: int = param(300, ge=2, doc="each trial is resampled to this many phase samples")
    n_out: int = param(500, ge=2, doc="samples of the generated trajectory")

    def __post_init__(self) -> None:
        if self.trial_samples < self.n_basis:
            raise ConfigError(f"learner.trial_samples: got {self.trial_samples}, expected at least n_basis "
                              f"({self.n_basis}) samples to fit {self.n_basis} weights per output")

    def basis(self, z: np.ndarray) -> np.ndarray:
        """Normalised Gaussian basis functions ``(T, n_basis)`` at phases ``z`` (T,) in [0, 1]."""
        centres = np.linspace(0.0, 1.0, self.n_basis)
        h = self.width * (centres[1] - centres[0])
        phi = np.exp(-0.5 * ((np.asarray(z)[:, None] - centres) / h) ** 2)
        return phi / phi.sum(axis=1, keepdims=True)

    # ------------------------------------------------------------------------------------ fit

    def fit(self, demos: DemonstrationSet) -> ProMP:
        """One weight vector per demonstration by ridge regression, then their mean and covariance."""
        if not isinstance(demos, DemonstrationSet):
            raise DataError(f"promp.fit: expected a forcelfd.types.DemonstrationSet, got {type(demos).__name__}")
        z = np.linspace(0.0, 1.0, self.trial_samples)
        trials = []
        for demo in demos:  # every trial on the same phase grid, from its own start
            t, y = demo.t_s - demo.t_s[0], trial_signal(demo)
            tq = z * t[-1]
            trials.append((tq, np.stack([np.interp(tq, t, col) for col in y.T], axis=1)))
        ref = trials[0][1][:, 3:6].mean(axis=0)
        for _, y in trials:  # orientations shifted by whole turns to lie within half a turn of trial 0's
            y[:, 3:6] -= 2 * np.pi * np.round((y[:, 3:6].mean(axis=0) - ref) / (2 * np.pi))

        n, S, B = len(trials), z.size, self.n_basis
        Y = np.stack([y for _, y in trials], axis=1).reshape(S, n * N_OUT)  # (S, trials x outputs)
        phi = self.basis(z)
        W = np.linalg.solve(phi.T @ phi / S + self.ridge * np.eye(B), phi.T @ Y / S)  # (B, n * 9)
        w = W.reshape(B, n, N_OUT).transpose(1, 2, 0).reshape(n, N_OUT * B)  # per trial: output by output
        cov = np.cov(w, rowvar=False) if n > 1 else np.zeros((N_OUT * B, N_OUT * B))
        self.mean_w_ = w.mean(axis=0)
        self.cov_w_ = cov + self.cov_reg * np.eye(N_OUT * B)
        self.trials_ = trials
        self.duration_s_ = float(np.mean([t[-1] for t, _ in trials]))
        return self

    def _check_fitted(self, what: str) -> None:
        if not hasattr(self, "mean_w_"):
            raise DataError(f"promp: call fit(demos) before {what}")

    # ------------------------------------------------------------------------------- generate

    def generate(self, t_s=None) -> Trajectory:
        """Mean ``Phi mu_w`` and covariance ``Phi Sigma_w Phi^T`` at times ``t_s`` (s from the task's start;
        default ``n_out`` samples over the mean demonstrated duration)."""
        self._check_fitted("generate()")
        t = np.linspace(0.0, self.duration_s_, self.n_out) if t_s is None else np.asarray(t_s, dtype=np.float64)
        if t.ndim != 1 or t.size == 0 or not np.isfinite(t).all():
            raise DataError(f"promp.generate: t_s must be a finite 1-D array of times (s), got shape {t.shape}")
        B = self.n_basis
        phi = self.basis(np.clip(t / self.duration_s_, 0.0, 1.0))  # (T, B)
        mean = phi @ self.mean_w_.reshape(N_OUT, B).T  # (T, 9)
        sigma = self.cov_w_.reshape(N_OUT, B, N_OUT, B)
        cov = np.einsum("tb,ibjc,tc->tij", phi, sigma, phi, optimize=True)  # (T, 9, 9)
        meta = {"learner": "promp", "n_basis": B, "n_trials": len(self.trials_), "duration_s": self.duration_s_,
                "time_origin": "trial start"}
        return Trajectory(t, mean[:, :6], mean[:, 6:], cov[:, :6, :6], cov[:, 6:, 6:], meta=meta)

    def training_trials(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The resampled trials ``(t_s (S,) s from the trial's start, signal (S, 9))`` as fitted."""
        self._check_fitted("training_trials()")
        return [(t.copy(), y.copy()) for t, y in self.trials_]

    # ------------------------------------------------------------------------------ save/load

    def save(self, path):
        """Write the fitted learner (the weights' mean and covariance, the trials) to a pickle-free ``.npz``."""
        self._check_fitted("save()")
        arrays = {"mean_w": self.mean_w_, "cov_w": self.cov_w_}
        for i, (t, y) in enumerate(self.trials_):
            arrays[f"trial{i}.t_s"], arrays[f"trial{i}.y"] = t, y
        meta = {"params": dataclasses.asdict(self), "n_trials": len(self.trials_), "duration_s": self.duration_s_}
        return save_arrays(path, FILE_KIND, arrays, meta)

    @classmethod
    def load(cls, path) -> ProMP:
        """A learner fitted as the one that saved ``path``."""
        arrays, meta = load_arrays(path, FILE_KIND)
        try:
            learner = cls(**meta["params"])
            learner.mean_w_, learner.cov_w_ = arrays["mean_w"], arrays["cov_w"]
            learner.trials_ = [(arrays[f"trial{i}.t_s"], arrays[f"trial{i}.y"]) for i in range(meta["n_trials"])]
            learner.duration_s_ = float(meta["duration_s"])
            if learner.mean_w_.shape != (N_OUT * learner.n_basis,):
                raise ValueError(f"mean_w has shape {learner.mean_w_.shape}, n_basis is {learner.n_basis}")
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: damaged {FILE_KIND} file ({type(exc).__name__}: {exc})") from None
        return learner
