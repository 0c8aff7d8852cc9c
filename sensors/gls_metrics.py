"""Error of force estimates against reference forces: RMS (N) and % of range, per axis and overall.

Forces are ``(n, 3)`` arrays over :data:`AXES` (normal, shear x, shear y; N) or ``(n, 1)``
(normal only), the layout :class:`sensors.GLSForceEstimator` estimates.
"""

from __future__ import annotations

import numpy as np

__all__ = ["AXES", "force_metrics", "pad_axes"]

AXES = ("normal", "shear_x", "shear_y")


def force_metrics(true_n: np.ndarray, est_n: np.ndarray, valid: np.ndarray | None = None) -> dict:
    """RMS error (N), error as % of each axis' range, per axis and overall, over valid frames.

    Forces are ``(n, 3)`` (normal, shear x, shear y) or ``(n, 1)`` (normal only: the shear keys
    are None and ``rms_n`` is the normal RMS).
    """
    true_n, est_n = np.asarray(true_n, float), np.asarray(est_n, float)
    ok = np.all(np.isfinite(est_n), axis=1) if valid is None else np.asarray(valid, bool)
    if not np.any(ok):
        return {"rms_n": None, "n_frames": 0}
    d = true_n.shape[1]
    true_n, est_n = pad_axes(true_n, 0.0), pad_axes(est_n, 0.0)
    err = est_n[ok] - true_n[ok]
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    span = np.ptp(true_n[ok], axis=0)
    out = {"rms_n": float(np.sqrt(np.mean(err ** 2))), "n_frames": int(ok.sum()),
           "n_invalid": int((~ok).sum())}
    for j, ax in enumerate(AXES):
        out[f"rms_{ax}_n"] = float(rms[j]) if j < d else None
        out[f"range_{ax}_n"] = float(span[j]) if j < d else None
        out[f"rms_{ax}_pct_range"] = float(100 * rms[j] / span[j]) if j < d and span[j] > 0 else None
    if d < len(AXES):
        out["rms_n"] = out["rms_normal_n"]
    out["rms_pct_range"] = float(100 * out["rms_n"] / max(span[0], 1e-12))
    return out


def pad_axes(force_n: np.ndarray, fill: float) -> np.ndarray:
    """Forces ``(n, d)`` N as ``(n, 3)``: missing shear columns (a normal-only model) set to ``fill``."""
    force_n = np.asarray(force_n, dtype=float)
    if force_n.shape[1] == len(AXES):
        return force_n.copy()
    out = np.full((force_n.shape[0], len(AXES)), fill)
    out[:, :force_n.shape[1]] = force_n
    return out
