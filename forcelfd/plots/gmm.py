"""Figures of the demonstrations and the GMM/GMR learner (Lin et al. figures 9-11); fig. 11 names whichever
learner made the trajectory.

- :func:`demonstrations_figure` (fig. 9): the demonstrated dataset, one finger's normal force and height
  over each trial (the index finger, as the paper draws it).
- :func:`gmm_figure` (fig. 10): the trials as the learner fitted them with the mixture's components drawn
  as 1-sigma and 2-sigma ellipses in ``(t, dimension)`` planes (the normal force and height, and the
  4-component model of grasp, lift, place, release).
- :func:`gmr_figure` (fig. 11): the GMR mean with a +/-2-sigma band over the demonstrations.

They take plain arrays and core types (no learner import): the demonstrations as a
:class:`forcelfd.types.DemonstrationSet` or as the learner's list of ``(t_s (T,), y (T, 9))`` trials whose
columns are ``[pose (6), force (3)]``, the mixture over the joint space ``[t, y]``, and the GMR output as a
:class:`forcelfd.types.Trajectory`.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from forcelfd.errors import DataError  # noqa: E402
from forcelfd.types import DemonstrationSet, Trajectory  # noqa: E402

__all__ = ["demonstrations_figure", "gmm_figure", "gmr_figure", "OUTPUT_LABELS", "DEFAULT_DIMS"]

OUTPUT_LABELS = ("x (m)", "y (m)", "height z (m)", "roll (rad)", "pitch (rad)", "yaw (rad)",
                 "normal force (N)", "shear force x (N)", "shear force y (N)")
DEFAULT_DIMS = (2, 6)  # height and normal force, the pair Lin et al. show
_DEMO_STYLE = dict(color="0.55", lw=0.8, alpha=0.8)


def _check_trials(trials: Sequence[tuple[np.ndarray, np.ndarray]], dims: Sequence[int]) -> None:
    if not trials:
        raise DataError("plot: expected at least one demonstration trial (t_s, y)")
    for i, (t, y) in enumerate(trials):
        t, y = np.asarray(t), np.asarray(y)
        if t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.size:
            raise DataError(f"plot: trial {i} must be (t_s (T,), y (T, d)); got shapes {t.shape}, {y.shape}")
        if max(dims) >= y.shape[1] or min(dims) < 0:
            raise DataError(f"plot: dims {list(dims)} out of range for {y.shape[1]} output columns")


def _axes(n: int, title: str) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(7.0, 2.6 * n))  # not registered with pyplot: nothing to close
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)
    fig.suptitle(title)
    return fig, axes[:, 0]


def _label(dim: int, labels: Sequence[str] | None) -> str:
    names = OUTPUT_LABELS if labels is None else labels
    return names[dim] if dim < len(names) else f"y[{dim}]"


def _ellipse(ax, mean: np.ndarray, cov: np.ndarray, n_sigma: float, color, alpha: float) -> Ellipse:
    """An ``n_sigma`` ellipse of a 2-D Gaussian, added to ``ax``."""
    vals, vecs = np.linalg.eigh(cov)
    vals = np.maximum(vals, 0.0)
    angle = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
    e = Ellipse(tuple(mean), 2 * n_sigma * np.sqrt(vals[1]), 2 * n_sigma * np.sqrt(vals[0]), angle=angle,
                facecolor=color, edgecolor=color, alpha=alpha, lw=1.0)
    ax.add_patch(e)
    return e


def demonstrations_figure(demos: DemonstrationSet, finger: str = "index", title: str = "") -> Figure:
    """The demonstrated dataset of one finger (fig. 9): its normal force (N) and its height (mm) over each
    trial, time from the trial's start (s).

    The force is the one the learner is given (the force source's estimate, e.g. from the nail images); the
    height is the tracked fingertip's. Lin et al. draw the index finger's.
    """
    if not isinstance(demos, DemonstrationSet):
        raise DataError(f"demonstrations_figure: expected a forcelfd.types.DemonstrationSet, got "
                        f"{type(demos).__name__}")
    if finger not in demos.fingers:
        raise DataError(f"demonstrations_figure: finger {finger!r} is not one of {list(demos.fingers)}")
    k = demos.fingers.index(finger)
    fig = Figure(figsize=(7.0, 5.2))
    ax_f, ax_z = fig.subplots(2, 1, sharex=True)
    for i, demo in enumerate(demos):
        t = demo.t_s - demo.t_s[0]
        ax_f.plot(t, demo.force_n[k, :, 0], lw=1.0, color=f"C{i % 10}", label=f"trial {i + 1}")
        ax_z.plot(t, demo.pose[k, :, 2] * 1e3, lw=1.0, color=f"C{i % 10}")
    ax_f.set_ylabel(f"{finger} normal force (N)")
    ax_z.set_ylabel(f"{finger} fingertip height (mm)")
    ax_z.set_xlabel("time t (s)")
    ax_f.legend(loc="upper right", fontsize="small")
    for ax in (ax_f, ax_z):
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"The demonstrated dataset: {finger} finger, {len(demos)} trials")
    fig.tight_layout()
    return fig


def gmm_figure(trials: Sequence[tuple[np.ndarray, np.ndarray]], weights: np.ndarray, means: np.ndarray,
             covariances: np.ndarray, *, dims: Sequence[int] = DEFAULT_DIMS,
             labels: Sequence[str] | None = None, title: str = "Demonstrations and GMM components") -> Figure:
    """Demonstrations with the mixture's components as 1-sigma / 2-sigma ellipses (fig. 10).

    Parameters
    ----------
    trials : list of (t_s (T,), y (T, d))
        The demonstrations as fitted (time from each trial's start, s).
    weights, means, covariances : ndarray
        The mixture over ``[t, y]``: ``(K,)``, ``(K, 1 + d)``, ``(K, 1 + d, 1 + d)``.
    dims : sequence of int
        Output columns to show, one panel each (default height z and normal force).
    labels : sequence of str, optional
        Axis labels of the output columns (default pose then force names with units).
    """
    _check_trials(trials, dims)
    means, covariances = np.asarray(means, dtype=float), np.asarray(covariances, dtype=float)
    K = means.shape[0]
    colors = matplotlib.colormaps["tab10"](np.arange(K) % 10)
    fig, axes = _axes(len(dims), title)
    for ax, d in zip(axes, dims):
        for t, y in trials:
            ax.plot(t, np.asarray(y)[:, d], **_DEMO_STYLE)
        j = np.array([0, 1 + d])
        for k in range(K):
            m, c = means[k, j], covariances[k][np.ix_(j, j)]
            _ellipse(ax, m, c, 2.0, colors[k], 0.15)
            _ellipse(ax, m, c, 1.0, colors[k], 0.35)
            ax.plot(*m, "+", color=colors[k], ms=8, label=f"k={k + 1} (w={weights[k]:.2f})")
        ax.set_ylabel(_label(d, labels))
        ax.autoscale_view()
    axes[0].legend(loc="best", fontsize="small", ncols=min(K, 4))
    axes[-1].set_xlabel("time t (s)")
    fig.tight_layout()
    return fig


def gmr_figure(trials: Sequence[tuple[np.ndarray, np.ndarray]], trajectory: Trajectory, *,
             dims: Sequence[int] = DEFAULT_DIMS, labels: Sequence[str] | None = None,
             title: str | None = None) -> Figure:
    """The learned mean with a +/-2-sigma band over the demonstrations (fig. 11, the GMR of Lin et al. for
    ``gmm_gmr``); titled and labelled with the learner that made ``trajectory`` (its ``meta["learner"]``).

    Parameters
    ----------
    trials : list of (t_s (T,), y (T, 9))
        The demonstrations, columns ``[pose (6), force (3)]``.
    trajectory : Trajectory
        The learner's output: mean pose and force with their covariances.
    dims, labels
        As in :func:`gmm_figure`; columns index ``[pose (6), force (3)]``.
    """
    _check_trials(trials, dims)
    if not isinstance(trajectory, Trajectory):
        raise DataError(f"gmr_figure: expected a forcelfd.types.Trajectory, got {type(trajectory).__name__}")
    who = {"gmm_gmr": "GMR", "tp_gmm": "TP-GMR"}.get(str((trajectory.meta or {}).get("learner")),
                                                     str((trajectory.meta or {}).get("learner") or "learned"))
    title = title or f"{who} trajectory (mean ±2σ) over the demonstrations"
    mean = np.hstack([trajectory.pose, trajectory.force_n])
    var = np.hstack([np.diagonal(trajectory.pose_cov, axis1=1, axis2=2),
                     np.diagonal(trajectory.force_cov, axis1=1, axis2=2)])
    sd = np.sqrt(np.maximum(var, 0.0))
    fig, axes = _axes(len(dims), title)
    for ax, d in zip(axes, dims):
        for i, (t, y) in enumerate(trials):
            ax.plot(t, np.asarray(y)[:, d], **_DEMO_STYLE, label="demonstrations" if i == 0 else None)
        t = trajectory.t_s
        ax.fill_between(t, mean[:, d] - 2 * sd[:, d], mean[:, d] + 2 * sd[:, d], color="C0", alpha=0.25,
                        lw=0, label=f"{who} ±2σ")
        ax.plot(t, mean[:, d], color="C0", lw=2.0, label=f"{who} mean")
        ax.set_ylabel(_label(d, labels))
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time t (s)")
    fig.tight_layout()
    return fig
