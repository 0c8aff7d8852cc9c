"""The papers' figures drawn from given data: Lin et al.'s fig. 9 (the demonstrated dataset, one finger) and Tada
et al.'s fig. 8 (the learning trials, with the motor network's S^m and w^v)."""

import numpy as np
import pytest

from forcelfd.errors import DataError
from forcelfd.plots.gmm import demonstrations_figure
from forcelfd.plots.tactile import learning_figure
from forcelfd.types import Demonstration, DemonstrationSet


def two_finger_demos(n_trials=3):
    """Trials whose index and thumb differ in force (the thumb presses 0.5 N harder) and in height (2 mm lower)."""
    rng = np.random.default_rng(0)
    trials = []
    for i in range(n_trials):
        t = 10.0 + np.arange(0, 6.0 + 0.2 * i, 1 / 30)  # each trial starts at its own time
        pose = np.zeros((2, t.size, 6))
        pose[:, :, 2] = 0.05 + 0.1 * np.sin(np.pi * (t - t[0]) / np.ptp(t)) ** 2
        pose[1, :, 2] -= 0.002
        force = np.zeros((2, t.size, 3))
        force[0, :, 0] = 2 * np.sin(np.pi * (t - t[0]) / np.ptp(t)) + 0.05 * rng.standard_normal(t.size)
        force[1, :, 0] = force[0, :, 0] + 0.5
        trials.append(Demonstration(t, pose, force, ("index", "thumb")))
    return DemonstrationSet(tuple(trials))


def test_demonstrations_figure_draws_the_index_finger_of_every_trial():
    """Lin et al. fig. 9: the index finger's normal force (N) and height (mm) over each trial, not the two
    fingers' mean the learner fits by default."""
    demos = two_finger_demos()
    fig = demonstrations_figure(demos)
    ax_f, ax_z = fig.axes
    assert len(ax_f.lines) == len(ax_z.lines) == len(demos)
    for demo, line_f, line_z in zip(demos, ax_f.lines, ax_z.lines):
        np.testing.assert_allclose(line_f.get_xdata(), demo.t_s - demo.t_s[0])  # time from the trial's start
        np.testing.assert_allclose(line_f.get_ydata(), demo.force_n[0, :, 0])
        np.testing.assert_allclose(line_z.get_ydata(), demo.pose[0, :, 2] * 1e3)
        assert not np.allclose(line_f.get_ydata(), demo.force_n[:, :, 0].mean(axis=0))
    assert ax_f.get_ylabel() == "index normal force (N)" and ax_z.get_ylabel() == "index fingertip height (mm)"
    assert ax_z.get_xlabel() == "time t (s)" and "index finger, 3 trials" in fig._suptitle.get_text()
    thumb = demonstrations_figure(demos, "thumb")
    np.testing.assert_allclose(thumb.axes[0].lines[0].get_ydata(), demos[0].force_n[1, :, 0])
    with pytest.raises(DataError, match="finger 'ring' is not one of"):
        demonstrations_figure(demos, "ring")


def test_learning_figure_draws_the_motor_output_and_weight_of_every_trial():
    """Tada et al. fig. 8: besides vision, nodes and w^s, w^p, the motor network's S^m and w^v over the trials,
    one after the other."""
    rng = np.random.default_rng(1)
    lengths = (120, 90)
    t = [np.arange(n) * 0.01 for n in lengths]
    vision = [np.r_[np.zeros(20), -np.ones(30), np.ones(n - 50)] for n in lengths]
    s_m = [rng.standard_normal(n) for n in lengths]
    w_v = [np.cumsum(rng.random(n)) * 1e-3 for n in lengths]
    fig = learning_figure(t, vision, [rng.random((n, 3)) for n in lengths], [rng.random((n, 1)) for n in lengths],
                          [rng.random((n, 3)) for n in lengths], [rng.random((n, 1)) for n in lengths], s_m, w_v)
    by_label = {ax.get_ylabel(): ax for ax in fig.axes}
    assert list(by_label) == ["vision v", "strain nodes $s_n$", "PVDF nodes $p_k$", "weights $w^s_n$",
                              "weights $w^p_k$", "motor output $S^m$", "motor weight $w^v$"]
    for label, data in (("motor output $S^m$", s_m), ("motor weight $w^v$", w_v)):
        (line,) = by_label[label].lines[:1]
        np.testing.assert_allclose(line.get_ydata(), np.concatenate(data))
        # the second trial follows the first on one time axis, its start marked
        assert line.get_xdata()[lengths[0]] == pytest.approx(1.2)
    assert by_label["motor weight $w^v$"].lines[1].get_xdata()[0] == pytest.approx(1.2)
