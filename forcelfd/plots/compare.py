"""Figures comparing grip policies: one episode's grip force per policy, and a sweep's summary.

Functions take numpy arrays or plain row dicts and return a matplotlib Figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from forcelfd.errors import DataError  # noqa: E402

__all__ = ["episode_grip_figure", "compare_figure"]

_COLOURS = {"fixed": "tab:gray", "lfd": "tab:blue", "hebbian": "tab:orange", "combined": "tab:green"}
_HATCHES = ("", "//", "..", "xx", "\\\\", "++")


def episode_grip_figure(curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
                        nominal: tuple[np.ndarray, np.ndarray] | None = None,
                        min_force: tuple[np.ndarray, np.ndarray] | None = None,
                        pour_s: tuple[float, float] | None = None, cap_n: float | None = None,
                        title: str | None = None) -> Figure:
    """True grip force (N per finger) over one episode for each policy.

    Parameters
    ----------
    curves : mapping policy -> (t_s (T,), grip_n (T,))
        The grip force of each policy's episode.
    nominal : (t_s, force_n), optional
        The demonstrated (GMR) force the trajectory asks for.
    min_force : (t_s, force_n), optional
        The analytic minimum m·g/(2μ) with the water in the cup so far.
    pour_s : (start, end), optional
        When the water is poured (s).
    cap_n : float, optional
        The grip command cap (N).
    """
    if not curves:
        raise DataError("episode_grip_figure: no curves to draw")
    fig, ax = plt.subplots(figsize=(8, 4))
    if pour_s is not None:
        ax.axvspan(*pour_s, color="tab:cyan", alpha=0.15, label="water poured")
    if min_force is not None:
        ax.plot(*min_force, color="k", ls=":", lw=1.2, label="minimum m g / (2 mu)")
    if nominal is not None:
        t, f = nominal
        ax.plot(t, np.where(np.asarray(f) > 0, f, np.nan), color="k", ls="--", lw=1.2, label="demonstrated (GMR)")
    for name, (t, f) in curves.items():
        t, f = np.asarray(t, float), np.asarray(f, float)
        if t.shape != f.shape:
            raise DataError(f"episode_grip_figure: {name}: t_s {t.shape} and grip {f.shape} differ in shape")
        ax.plot(t, f, color=_COLOURS.get(name), lw=1.4, label=name)
    top = ax.get_ylim()[1]
    if cap_n is not None and cap_n < 1.3 * top:
        ax.axhline(cap_n, color="tab:red", lw=0.8, alpha=0.5, label="command cap")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("grip force per finger (N)")
    ax.set_title(title or "grip force of each policy over the same episode")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def compare_figure(rows: Sequence[Mapping[str, Any]], policies: Sequence[str] | None = None) -> Figure:
    """Success rate, hold-force ratios (to the analytic minimum) and force tracking per condition and policy.

    Parameters
    ----------
    rows : sequence of mappings
        One per (policy, variant, condition, seed) with ``policy``, ``condition``, ``success``, optionally
        ``variant`` (the values of the sweep's other axes: one bar per policy and variant, hatched by variant), and
        ``hold_force_ratio`` / ``hold_force_after_water_ratio`` (None where not held; a ``dropped`` row draws no bar
        after the water, the count of drops is written at the bar's foot instead) and ``tracking_force_rms_n``.
    policies : sequence of str, optional
        Order of the policies (default: as they first appear).
    """
    if not rows:
        raise DataError("compare_figure: no rows")
    policies = list(policies or dict.fromkeys(r["policy"] for r in rows))
    variants = list(dict.fromkeys(r.get("variant") or "" for r in rows))
    series = [(p, v) for p in policies for v in variants if any(r["policy"] == p and (r.get("variant") or "") == v
                                                               for r in rows)]
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    fig, axes = plt.subplots(1, 4, figsize=(16, 4), sharex=True)
    width = 0.8 / max(len(series), 1)
    x = np.arange(len(conditions))
    panels = [("success", "success rate", _rate), ("hold_force_ratio", "hold force / minimum, before water", _mean),
              ("hold_force_after_water_ratio", "hold force / minimum, after water", _mean),
              ("tracking_force_rms_n", "RMS grip vs demonstrated force (N)", _mean)]
    for ax, (key, label, stat) in zip(axes, panels):
        for i, (pol, var) in enumerate(series):
            vals, errs, dropped = [], [], []
            for c in conditions:
                cell = [r for r in rows if r["policy"] == pol and (r.get("variant") or "") == var and r["condition"] == c]
                if key == "hold_force_after_water_ratio":  # a dropped cup holds nothing: no bar of it, a mark instead
                    dropped.append(sum(bool(r.get("dropped")) for r in cell))
                    cell = [r for r in cell if not r.get("dropped")]
                mean, err = stat([r.get(key) for r in cell])
                vals.append(mean)
                errs.append(err)
            xs = x + (i - (len(series) - 1) / 2) * width
            ax.bar(xs, vals, width, yerr=errs, capsize=2,
                   color=_COLOURS.get(pol), hatch=_HATCHES[variants.index(var) % len(_HATCHES)],
                   edgecolor="white" if var else None, label=f"{pol} {var}".strip())
            for xi, n in zip(xs, dropped):
                if n:
                    ax.text(xi, 0.02, f"{n} dropped", transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                            fontsize=7, color=_COLOURS.get(pol), rotation=90)
        if key.endswith("ratio"):
            ax.axhline(1.0, color="k", lw=0.8, ls=":")
        ax.set_title(label, fontsize=10)
        ax.set_xticks(x, conditions, rotation=30, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylim(0, 1.05)
    fig.tight_layout()
    ncol = min(len(series), 4)
    rows_legend = -(-len(series) // ncol)
    fig.suptitle("grip policies over conditions (bars: mean over seeds; whiskers: spread)", y=1.0 + 0.065 * rows_legend,
                 va="bottom")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.99), ncol=ncol, fontsize=8,
               frameon=False)
    return fig


def _rate(values: list) -> tuple[float, float]:
    v = [bool(x) for x in values]
    return (float(np.mean(v)) if v else np.nan), 0.0


def _mean(values: list) -> tuple[float, float]:
    v = np.array([x for x in values if x is not None], dtype=float)
    return (float(v.mean()), float(v.std())) if v.size else (np.nan, 0.0)
