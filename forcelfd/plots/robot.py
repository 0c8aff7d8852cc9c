"""Robot execution figures: grip force, slip and cup height over a lift with water poured mid-hold.

The time courses Tada et al. show in Fig. 9 (the cup picked up with a small force, water poured at
12-14 s, the slip it causes and the force raised to stop it), drawn from a robot backend's own
per-tick record. Functions take numpy arrays and return a matplotlib Figure.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from forcelfd.errors import DataError  # noqa: E402
from forcelfd.task import G_M_S2  # noqa: E402
from forcelfd.types import as_array  # noqa: E402

__all__ = ["lift_with_water_figure"]


def lift_with_water_figure(t_s, grip_force_des_n, grip_force_meas_n, slip_velocity_m_s, cup_z_m, *,
                           object_mass_kg=None, friction: float | None = None, pour_s: tuple[float, float] | None = None,
                           liftoff_t_s: float | None = None, ee_z_m=None, title: str | None = None) -> Figure:
    """Grip force (desired and measured), slip velocity and cup height over time.

    Parameters
    ----------
    t_s : array (T,)
        Time (s), increasing.
    grip_force_des_n, grip_force_meas_n : array (T,)
        Desired and measured grip force per finger (N).
    slip_velocity_m_s : array (T,)
        Slip speed of the cup relative to the fingertips (m/s).
    cup_z_m : array (T,)
        Height of the cup's centre (m).
    object_mass_kg : array (T,), optional
        Cup mass with its water (kg); with ``friction`` it draws the Coulomb limit m·g/(2μ) the grip
        must stay above, and the water mass on a second axis.
    friction : float, optional
        Finger-cup friction coefficient μ.
    pour_s : (start, end), optional
        Pour window (s, same clock as ``t_s``), shaded.
    liftoff_t_s : float, optional
        Lift-off time (s), marked.
    ee_z_m : array (T,), optional
        Gripper height (m), drawn with the cup's for the relative slide.
    title : str, optional
    """
    t = as_array("t_s", t_s, (None,))
    n = t.size
    if n < 2:
        raise DataError(f"lift_with_water_figure: need at least 2 samples, got {n}")
    des = as_array("grip_force_des_n", grip_force_des_n, (n,))
    meas = as_array("grip_force_meas_n", grip_force_meas_n, (n,))
    slip = as_array("slip_velocity_m_s", slip_velocity_m_s, (n,))
    z = as_array("cup_z_m", cup_z_m, (n,))
    fig, (ax_f, ax_s, ax_z) = plt.subplots(3, 1, sharex=True, figsize=(8.0, 7.0), constrained_layout=True)
    ax_f.plot(t, meas, color="tab:blue", lw=1.0, label="measured")
    ax_f.plot(t, des, color="black", lw=1.2, ls="--", label="desired")
    if object_mass_kg is not None and friction is not None:
        m = as_array("object_mass_kg", object_mass_kg, (n,))
        ax_f.plot(t, m * G_M_S2 / (2.0 * friction), color="tab:red", lw=1.0, ls=":",
                  label="slip limit m·g/(2μ)")
        water = m - m[0]
        if np.any(water > 0):
            ax_w = ax_z.twinx()
            ax_w.plot(t, water * 1e3, color="tab:cyan", lw=1.0)
            ax_w.set_ylabel("water (g)", color="tab:cyan")
    ax_f.set_ylabel("grip force (N)")
    ax_f.legend(loc="upper left", fontsize=8)
    ax_s.plot(t, slip * 1e3, color="tab:orange", lw=1.0)
    ax_s.set_ylabel("slip velocity (mm/s)")
    ax_z.plot(t, z * 1e3, color="tab:green", lw=1.2, label="cup")
    if ee_z_m is not None:
        ee = as_array("ee_z_m", ee_z_m, (n,))
        i0 = int(np.searchsorted(t, liftoff_t_s)) if liftoff_t_s is not None else n - 1
        gap = ee - z
        ax_z.plot(t, (ee - gap[min(i0, n - 1)]) * 1e3, color="gray", lw=1.0, ls="--",
                  label="gripper (matched to the cup at lift-off)")
        ax_z.legend(loc="lower right", fontsize=8)
        ax_d = ax_s.twinx()
        slide = np.where(np.arange(n) >= i0, (gap - gap[min(i0, n - 1)]) * 1e3, np.nan)
        ax_d.plot(t, slide, color="tab:purple", lw=1.0)
        ax_d.set_ylabel("slide since lift-off (mm)", color="tab:purple")
    ax_z.set_ylabel("cup height (mm)")
    ax_z.set_xlabel("time (s)")
    for ax in (ax_f, ax_s, ax_z):
        if pour_s is not None:
            ax.axvspan(pour_s[0], pour_s[1], color="tab:cyan", alpha=0.15, lw=0)
        if liftoff_t_s is not None:
            ax.axvline(liftoff_t_s, color="gray", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
    if pour_s is not None:
        ax_f.text(0.5 * (pour_s[0] + pour_s[1]), 0.95, "water", transform=ax_f.get_xaxis_transform(),
                  ha="center", va="top", fontsize=8, color="tab:cyan")
    fig.suptitle(title or "Grasp, lift and hold with water poured mid-hold")
    return fig
