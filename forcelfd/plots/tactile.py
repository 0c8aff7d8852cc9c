"""Figures of Tada, Hosoda & Asada from a run's own data: receptor outputs, learning, after learning.

- :func:`receptor_outputs_figure` (their fig. 7): the vision state, strain gauges and PVDF films
  during one lift whose grip force the designer raises.
- :func:`learning_figure` (fig. 8): vision, the selected strain and PVDF nodes, the weights ``w^s``, ``w^p``,
  the motor network's output ``S^m`` and its weight ``w^v`` over the learning trials, one after the other.
- :func:`after_learning_figure` (fig. 9): grip force against the analytic minimum, the receptor nodes,
  ``w^s`` and the (recorded, unused) vision state over the hold, the pour shaded.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["receptor_outputs_figure", "learning_figure", "after_learning_figure"]


def _vision_axis(ax, t_s: np.ndarray, vision: np.ndarray, label: str = "vision v") -> None:
    ax.step(t_s, vision, where="post", color="k", lw=1.0)
    ax.set_yticks([-1, 0, 1])
    ax.set_ylim(-1.3, 1.3)
    ax.set_ylabel(label)


def receptor_outputs_figure(t_s: np.ndarray, volts: np.ndarray, is_strain: np.ndarray, vision: np.ndarray,
                            strain_idx: Sequence[int] = (), pvdf_idx: Sequence[int] = (), n_show: int = 4
                            ) -> Figure:
    """Vision and receptor outputs of one lift (fig. 7).

    Parameters
    ----------
    t_s : (T,) time (s); volts : (T, R) outputs with the no-contact baseline removed (V);
    is_strain : (R,) bool; vision : (T,) states; strain_idx, pvdf_idx : selected receptors (drawn bold);
    n_show : receptors of each kind drawn besides the selected ones (those responding most).
    """
    t = np.asarray(t_s) - t_s[0]
    is_strain = np.asarray(is_strain, bool)
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    _vision_axis(axes[0], t, vision)
    for ax, mask, chosen, name in ((axes[1], is_strain, strain_idx, "strain gauge (V)"),
                                   (axes[2], ~is_strain, pvdf_idx, "PVDF film (V)")):
        channels = np.flatnonzero(mask)
        strongest = channels[np.argsort(-np.abs(volts[:, channels]).max(axis=0))[:n_show]]
        for ch in sorted(set(strongest.tolist()) | set(int(c) for c in chosen)):
            bold = ch in set(int(c) for c in chosen)
            ax.plot(t, volts[:, ch], lw=1.4 if bold else 0.7, alpha=1.0 if bold else 0.6,
                    label=f"#{ch}" + (" (selected)" if bold else ""))
        ax.set_ylabel(name)
        ax.legend(fontsize=7, ncol=3, loc="upper left")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title("Receptor outputs while the grip force rises during a lift")
    fig.tight_layout()
    return fig


def _concat(parts: Sequence[np.ndarray], t_parts: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, list]:
    """Trials one after the other on a common time axis; returns (t, values, trial start times)."""
    t_all, v_all, starts, offset = [], [], [], 0.0
    for t, v in zip(t_parts, parts):
        t = np.asarray(t) - t[0]
        starts.append(offset)
        t_all.append(t + offset)
        v_all.append(np.asarray(v))
        offset += t[-1] + (t[1] - t[0] if t.size > 1 else 0.01)
    return np.concatenate(t_all), np.concatenate(v_all), starts


def learning_figure(t_s: Sequence[np.ndarray], vision: Sequence[np.ndarray], strain_nodes: Sequence[np.ndarray],
                    pvdf_nodes: Sequence[np.ndarray], w_s: Sequence[np.ndarray], w_p: Sequence[np.ndarray],
                    s_m: Sequence[np.ndarray], w_v: Sequence[np.ndarray]) -> Figure:
    """Sensor nodes, weights and the motor network over the learning trials (fig. 8); one list entry per trial.

    ``strain_nodes`` (T, N) and ``pvdf_nodes`` (T, K) are the selected nodes; ``w_s`` (T, N), ``w_p`` (T, K)
    and ``w_v`` (T,) the weights after each tick; ``s_m`` (T,) the motor output ``S^m`` of eq. 6 (with the
    learning's motor command ``m = +1`` in it).
    """
    t, v, starts = _concat(vision, t_s)
    panels = [(_concat(data, t_s)[1], name) for data, name in (
        (strain_nodes, "strain nodes $s_n$"), (pvdf_nodes, "PVDF nodes $p_k$"), (w_s, "weights $w^s_n$"),
        (w_p, "weights $w^p_k$"), (s_m, "motor output $S^m$"), (w_v, "motor weight $w^v$"))]
    fig, axes = plt.subplots(1 + len(panels), 1, figsize=(8, 12), sharex=True)
    _vision_axis(axes[0], t, v)
    for ax, (data, name) in zip(axes[1:], panels):
        if data.ndim == 1 or data.shape[1]:
            ax.plot(t, data, lw=0.8)
        ax.set_ylabel(name)
    for ax in axes:
        for x in starts[1:]:
            ax.axvline(x, color="0.6", lw=0.6, ls="--")
    axes[-1].set_xlabel("time over the learning trials (s)")
    axes[0].set_title(f"Learning: {len(starts)} trials")
    fig.tight_layout()
    return fig


def after_learning_figure(t_s: np.ndarray, grip_n: np.ndarray, grip_cmd_n: np.ndarray, min_force_n: np.ndarray,
                          strain_nodes: np.ndarray, pvdf_nodes: np.ndarray, w_s: np.ndarray, vision: np.ndarray,
                          pour_s: tuple[float, float] | None = None) -> Figure:
    """Grip force, receptor nodes, weights and the recorded vision after learning (fig. 9).

    The networks take ``v = 0`` after learning; the camera is recorded, as in the paper, and reads +1 while the arm
    lifts the cup and 0 while it holds it still.

    ``min_force_n`` (T,) is the analytic minimum m·g/(2μ) with the current mass; ``pour_s`` the pour's
    (start, end) time (s), shaded.
    """
    t = np.asarray(t_s) - t_s[0]
    fig, axes = plt.subplots(5, 1, figsize=(8, 9), sharex=True)
    axes[0].plot(t, grip_n, lw=0.9, label="grip force (true)")
    axes[0].plot(t, grip_cmd_n, lw=0.7, alpha=0.7, label="command")
    axes[0].plot(t, min_force_n, "k--", lw=0.9, label="m g / (2 mu)")
    axes[0].set_ylabel("force per finger (N)")
    axes[0].legend(fontsize=7, loc="upper left")
    for ax, data, name in ((axes[1], strain_nodes, "strain nodes $s_n$"), (axes[2], pvdf_nodes, "PVDF nodes $p_k$"),
                           (axes[3], w_s, "weights $w^s_n$")):
        if data.ndim == 2 and data.shape[1]:
            ax.plot(t, data, lw=0.8)
        ax.set_ylabel(name)
    _vision_axis(axes[4], t, vision, "vision v (unused)")
    if pour_s is not None:
        for ax in axes:
            ax.axvspan(pour_s[0] - t_s[0], pour_s[1] - t_s[0], color="tab:blue", alpha=0.12, lw=0)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title("After learning: hold while water is poured (shaded)")
    fig.tight_layout()
    return fig
