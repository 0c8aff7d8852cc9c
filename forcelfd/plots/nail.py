"""Figures of Lin et al.'s force imaging, from a run's own data.

- :func:`segmentation_figure` (their fig. 5): one frame through the pipeline: the camera frame
  with the fingertip's outline and axis, the segmentation, the normalised fingertip with its fixed
  regions, and its hue, saturation and value.
- :func:`gls_validation_figure` (fig. 6): GLS estimate against the force sensor over time on the
  held-out calibration set, per finger (axes the force log lacks, e.g. the shear of a normal-only
  model, say "not measured").
- :func:`nail_force_figure` (fig. 7): the normal force of each finger during a demonstration, estimated
  from the nail images (with its 2-sigma band and its invalid frames), one panel per finger (index, thumb).
- :func:`flexiforce_figure` (fig. 8): the same demonstration measured by the FlexiForce thin-film sensors.

Both draw the simulation's true force as a thin grey reference (the paper had none) and print each
reading's RMS error against it, so the two figures compare as the paper compares them.
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from forcelfd.sources import ForceMeasurement  # noqa: E402

__all__ = ["segmentation_figure", "gls_validation_figure", "nail_force_figure", "flexiforce_figure"]

AXIS_NAMES = ("normal", "shear x", "shear y")


def _rgb(bgr: np.ndarray) -> np.ndarray:
    return np.asarray(bgr)[..., ::-1]


def segmentation_figure(steps: Mapping[str, np.ndarray], title: str = "") -> Figure:
    """Segmentation and normalisation of one frame (fig. 5).

    Parameters
    ----------
    steps : mapping
        ``original`` (S, S, 3) BGR uint8, ``skin`` (S, S) brightness, ``mask`` (S, S) 0/1,
        ``aligned`` (n, n, 3) BGR uint8, ``hsv`` (n, n, 3) (H deg, S %, V %), ``regions`` (n, n)
        region index (-1 outside) and ``affine`` (2, 3) camera -> normalised, as returned by
        ``NailPipeline.steps``; optionally ``part`` (S, S) in [0, 1], the registered part of the mask
        (outlined when it is not all of it: the distal part of a finger entering from an edge).
    """
    orig, mask, aligned = steps["original"], np.asarray(steps["mask"]), steps["aligned"]
    hsv, regions = np.asarray(steps["hsv"]), np.asarray(steps["regions"])
    fig, axes = plt.subplots(2, 3, figsize=(9, 6.2))
    ax = axes[0, 0]
    ax.imshow(_rgb(orig))
    ax.contour(mask, levels=[0.5], colors="yellow", linewidths=0.8)
    part = np.asarray(steps.get("part", mask), float)
    distal = not np.allclose(part, mask)
    if distal:
        ax.contour(part, levels=[0.5], colors="magenta", linewidths=0.8, linestyles="--")
    A = np.asarray(steps["affine"], float)
    if np.all(np.isfinite(A)):
        inv = np.linalg.inv(np.vstack([A, [0, 0, 1]]))[:2]
        n = aligned.shape[0]
        c = (n - 1) / 2
        ends = inv @ np.array([[c, c], [c - 0.4 * n, c + 0.4 * n], [1, 1]])   # the finger axis, tip up
        ax.plot(ends[0], ends[1], "c-", lw=1)
        ax.plot(*(inv @ [c, c, 1]), "c+", ms=8)
    ax.set_xlim(-0.5, mask.shape[1] - 0.5)          # the axis may run past a border the finger enters from
    ax.set_ylim(mask.shape[0] - 0.5, -0.5)
    ax.set_title("(A) frame, outline, distal part (--), axis" if distal else "(A) camera frame, outline and axis",
                 fontsize=9)
    axes[0, 1].imshow(steps["skin"], cmap="gray")
    axes[0, 1].contour(mask, levels=[0.5], colors="r", linewidths=0.8)
    axes[0, 1].set_title("(B) brightness, Otsu segmentation", fontsize=9)
    ax = axes[0, 2]
    ax.imshow(_rgb(aligned))
    inside = regions >= 0
    ax.contour(inside.astype(float), levels=[0.5], colors="w", linewidths=0.8)
    edges = np.abs(np.diff(regions, axis=0, prepend=regions[:1])) + np.abs(np.diff(regions, axis=1,
                                                                                  prepend=regions[:, :1]))
    ax.imshow(np.ma.masked_where(~((edges > 0) & inside), edges), cmap="autumn", alpha=0.5)
    ax.set_title(f"(C) normalised, {int(regions.max()) + 1} regions", fontsize=9)
    for k, (name, cmap) in enumerate((("hue (deg, rotated)", "twilight"), ("saturation (%)", "magma"),
                                      ("value (%)", "gray"))):
        ax = axes[1, k]
        im = ax.imshow(np.ma.masked_where(~inside, hsv[..., k]), cmap=cmap)
        fig.colorbar(im, ax=ax, fraction=0.046)
        ax.set_title(f"({'DEF'[k]}) {name}", fontsize=9)
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title or "Fingertip segmentation and normalisation")
    fig.tight_layout()
    return fig


def _rms(err: np.ndarray) -> float:
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err ** 2))) if err.size else float("nan")


def _rms_text(err: np.ndarray) -> str:
    rms = _rms(err)
    return f"RMS {rms:.3f} N" if np.isfinite(rms) else "no valid frame"


def gls_validation_figure(validation: Mapping[str, Mapping[str, np.ndarray]], title: str = "") -> Figure:
    """GLS estimate against the measured force on the held-out calibration set (fig. 6).

    Parameters
    ----------
    validation : mapping finger -> mapping
        ``t_s`` (M,) s, ``true_n`` (M, 3) N (the force sensor; NaN columns for axes it did not
        measure), ``estimated_n`` (M, 3) N (NaN where invalid) and optionally ``valid`` (M,), e.g.
        ``NailGLSSource.calibration_``.
    """
    fingers = list(validation)
    fig, axes = plt.subplots(3, len(fingers), figsize=(5.2 * len(fingers), 6.5), sharex="col", squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1, 1]})
    for j, finger in enumerate(fingers):
        v = validation[finger]
        t = np.asarray(v["t_s"]) - v["t_s"][0]
        true, est = np.asarray(v["true_n"]), np.asarray(v["estimated_n"], float)
        if "valid" in v:
            est = np.where(np.asarray(v["valid"], bool)[:, None], est, np.nan)
        measured = [bool(np.any(np.isfinite(true[:, k]))) for k in range(3)]
        for k in range(3):
            ax = axes[k, j]
            ax.set_ylabel(f"{AXIS_NAMES[k]} (N)")
            if not measured[k]:
                ax.text(0.5, 0.5, "not measured", transform=ax.transAxes, ha="center", va="center", fontsize=9,
                        color="0.4")
                ax.set_yticks([])
                continue
            ax.plot(t, true[:, k], "k-", lw=1.0, label="force sensor")
            ax.plot(t, est[:, k], "-", color="tab:red", lw=0.8, alpha=0.85, label="GLS estimate")
            ax.text(0.01, 0.95, _rms_text(est[:, k] - true[:, k]), transform=ax.transAxes, va="top", fontsize=8)
        names = [AXIS_NAMES[k] for k in range(3) if measured[k]]
        over = "over all axes" if all(measured) else f"{' and '.join(names) or 'no axis'} only"
        cols = np.flatnonzero(measured)
        axes[0, j].set_title(f"({'ABCDEFGH'[j]}) {finger}: {_rms_text(est[:, cols] - true[:, cols])} {over}",
                             fontsize=9)
        axes[0, j].legend(fontsize=8, loc="upper right")
        axes[-1, j].set_xlabel("time (s)")
    fig.suptitle(title or "GLS model on a held-out calibration set")
    fig.tight_layout()
    return fig


def _finger_force_figure(readings: Mapping[str, ForceMeasurement],
                         truth: Mapping[str, tuple[np.ndarray, np.ndarray]] | None, name: str, colour: str,
                         title: str) -> Figure:
    """One panel per finger: ``readings``' normal force (N, its 2-sigma band where it has a covariance, its
    invalid frames marked at 0) over the true force, time from the true trial's start (s)."""
    fingers = list(readings)
    fig, axes = plt.subplots(len(fingers), 1, figsize=(8, 2.8 * len(fingers)), sharex=True, squeeze=False)
    for i, finger in enumerate(fingers):
        ax, m = axes[i, 0], readings[finger]
        t_true, f_true = truth[finger] if truth is not None and finger in truth else (None, None)
        t0 = float(t_true[0]) if t_true is not None else float(m.t_s[0])
        info = ""
        if t_true is not None:
            ax.plot(np.asarray(t_true) - t0, np.asarray(f_true)[:, 0], "-", color="0.45", lw=0.9,
                    label="true (simulated)")
            ref = np.interp(m.t_s, t_true, np.asarray(f_true)[:, 0])
            info = f", {_rms_text(np.where(m.valid, m.force_n[:, 0], np.nan) - ref)} against the true force"
        ax.plot(m.t_s - t0, m.force_n[:, 0], "-", color=colour, lw=1.0, label=name)
        if m.force_cov is not None:
            sd = np.sqrt(np.maximum(m.force_cov[:, 0, 0], 0))
            ax.fill_between(m.t_s - t0, m.force_n[:, 0] - 2 * sd, m.force_n[:, 0] + 2 * sd, color=colour,
                            alpha=0.2, lw=0, label=f"{name} 2σ")
        bad = ~np.asarray(m.valid, bool)
        if np.any(bad):
            ax.plot(m.t_s[bad] - t0, np.zeros(bad.sum()), "x", color=colour, ms=4, label="invalid frame")
        ax.set_ylabel("normal force (N)")
        who = finger if finger == "thumb" else f"{finger} finger"
        ax.set_title(f"({'ABCDEFGH'[i]}) {who}: {int(bad.sum())} of {bad.size} frames invalid{info}", fontsize=9)
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def nail_force_figure(nail: Mapping[str, ForceMeasurement],
                      truth: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None, title: str = "") -> Figure:
    """The force estimated from the fingernail images during a pick-and-place demonstration (fig. 7).

    Parameters
    ----------
    nail : mapping finger -> ForceMeasurement
        The nail-imaging estimate per finger (index, thumb: panels A, B); its covariance, when given, draws a
        2-sigma band, and invalid frames are marked at 0 N.
    truth : mapping finger -> (t_s (T,), force_n (T, 3)), optional
        The true fingertip force (N), drawn as a reference.
    """
    return _finger_force_figure(nail, truth, "nail imaging (GLS)", "tab:red",
                                title or "Estimated force during a pick-and-place from the fingernail images")


def flexiforce_figure(flexiforce: Mapping[str, ForceMeasurement],
                      truth: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None, title: str = "") -> Figure:
    """The force measured by the FlexiForce thin-film sensors on the object during the same demonstration
    (fig. 8): arguments as :func:`nail_force_figure`."""
    return _finger_force_figure(flexiforce, truth, "FlexiForce", "tab:blue",
                                title or "Measured force during a pick-and-place by the FlexiForce sensors")
