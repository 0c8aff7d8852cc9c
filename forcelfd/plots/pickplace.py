"""Figures of the robot's execution in the pick-and-place experiment (Lin et al. figure 12)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["execution_figure"]


def execution_figure(run, title: str = "Robot execution of the GMR trajectory") -> Figure:
    """Desired vs measured grip force, gripper and cup height, and the path seen from above.

    Parameters
    ----------
    run : ExecutionLog-like
        Attributes ``t_s`` (T,), ``desired_pose``/``ee_pose``/``cup_pose`` (T, 6), ``desired_grip_n``,
        ``measured_grip_n``, ``true_grip_n`` (T,) in N, ``force_mode`` (T,) bool.
    """
    t = np.asarray(run.t_s)
    fig = plt.figure(figsize=(11, 6.5))
    grid = fig.add_gridspec(2, 2, width_ratios=[2.2, 1])
    ax_f = fig.add_subplot(grid[0, 0])
    ax_z = fig.add_subplot(grid[1, 0], sharex=ax_f)
    ax_xy = fig.add_subplot(grid[:, 1])
    mode = np.asarray(run.force_mode, bool)
    ax_f.fill_between(t, 0, 1, where=mode, transform=ax_f.get_xaxis_transform(), color="0.9", lw=0,
                      label="grip force-controlled")
    ax_f.plot(t, run.measured_grip_n, color="tab:orange", lw=0.6, alpha=0.7, label="measured (sensor)")
    ax_f.plot(t, run.true_grip_n, color="tab:red", lw=1.2, label="applied (true)")
    ax_f.plot(t, run.desired_grip_n, "k--", lw=1.2, label="desired (GMR)")
    ax_f.set_ylabel("grip force per finger (N)")
    ax_f.legend(fontsize=8, loc="upper right")
    ax_z.plot(t, run.desired_pose[:, 2], "k--", lw=1.0, label="gripper desired")
    ax_z.plot(t, run.ee_pose[:, 2], color="tab:blue", lw=1.2, label="gripper")
    ax_z.plot(t, run.cup_pose[:, 2], color="tab:green", lw=1.2, label="cup centre")
    ax_z.set_ylabel("height (m)")
    ax_z.set_xlabel("time (s)")
    ax_z.legend(fontsize=8, loc="upper right")
    ax_xy.plot(run.desired_pose[:, 0], run.desired_pose[:, 1], "k--", lw=1.0, label="gripper desired")
    ax_xy.plot(run.ee_pose[:, 0], run.ee_pose[:, 1], color="tab:blue", lw=1.2, label="gripper")
    ax_xy.plot(run.cup_pose[:, 0], run.cup_pose[:, 1], color="tab:green", lw=1.5, label="cup")
    ax_xy.plot(*run.cup_pose[0, :2], "o", color="tab:green", ms=6)
    ax_xy.plot(*run.cup_pose[-1, :2], "s", color="tab:green", ms=6)
    ax_xy.set_xlabel("x (m)")
    ax_xy.set_ylabel("y (m)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_title("path from above (o start, □ end)", fontsize=9)
    ax_xy.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
