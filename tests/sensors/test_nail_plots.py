"""Figures 5-8 of Lin et al. from a (reduced) calibrated nail_gls source and a FlexiForce."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from forcelfd import registry
from forcelfd.plots.nail import flexiforce_figure, gls_validation_figure, nail_force_figure, segmentation_figure

pytestmark = pytest.mark.xdist_group("test_nail_plots")  # one xdist worker: its module fixtures are made once

FAST = {"name": "nail_gls", "image_size_px": 48, "calib_duration_s": 6.0, "norm_size_px": 36, "region_grid": 9,
        "oracle": False}


@pytest.fixture(scope="module")
def sources():
    nail = registry.build("sensor", FAST)
    nail.calibrate(("index", "thumb"), seed=2)
    flexi = registry.build("sensor", {"name": "flexiforce"})
    flexi.calibrate(("index", "thumb"), seed=2)
    return nail, flexi


def test_segmentation_figure(sources, tmp_path):
    fig = segmentation_figure(sources[0].segmentation_steps("index"))
    assert isinstance(fig, Figure) and len(fig.axes) == 6 + 3          # six panels, three colour bars
    fig.savefig(tmp_path / "fig5.png")
    assert (tmp_path / "fig5.png").stat().st_size > 10_000


def test_gls_validation_figure_draws_the_held_out_set(sources):
    cal = sources[0].calibration_
    fig = gls_validation_figure(cal)
    assert len(fig.axes) == 6
    est_line = fig.axes[0].lines[1]
    assert np.allclose(est_line.get_ydata(), cal["index"]["estimated_n"][:, 0], equal_nan=True)


def test_nail_force_and_flexiforce_figures_draw_each_finger_s_own_reading(sources, tmp_path):
    """Fig. 7 (nail imaging) and fig. 8 (FlexiForce) apart, as the paper draws them: panel (A) the index finger,
    (B) the thumb, each the finger's own reading over the true force, with its RMS error in the title."""
    nail, flexi = sources
    t = np.arange(0, 4, 0.001)
    f = np.zeros((t.size, 3))
    f[:, 0] = 4 * np.sin(np.pi * t / 4) ** 2
    truth = {"index": (t, f), "thumb": (t, 0.5 * f)}
    for source, draw, label in ((nail, nail_force_figure, "nail imaging (GLS)"),
                                (flexi, flexiforce_figure, "FlexiForce")):
        readings = {k: source.measure(k, t, truth[k][1], 0) for k in truth}
        fig = draw(readings, truth)
        assert len(fig.axes) == 2
        for ax, finger in zip(fig.axes, ("index", "thumb")):
            lines = {line.get_label(): line for line in ax.lines}
            assert set(lines) >= {"true (simulated)", label} and "FlexiForce" not in set(lines) - {label}
            m = readings[finger]
            np.testing.assert_allclose(lines[label].get_ydata(), m.force_n[:, 0], equal_nan=True)
            np.testing.assert_allclose(lines["true (simulated)"].get_ydata(), truth[finger][1][:, 0])
            err = np.where(m.valid, m.force_n[:, 0], np.nan) - np.interp(m.t_s, t, truth[finger][1][:, 0])
            rms = np.sqrt(np.nanmean(err ** 2))
            assert ax.get_title().startswith("(A) index finger" if finger == "index" else "(B) thumb")
            assert f"RMS {rms:.3f} N against the true force" in ax.get_title()
        fig.savefig(tmp_path / f"{label}.png")
    assert not nail_force_figure({"index": readings["index"]}).axes[0].get_title().endswith("force")  # no truth


def test_gls_validation_figure_of_a_normal_only_model():
    """A force log of the normal force alone: the shear panels say so instead of "RMS nan N"."""
    t = np.arange(60) / 30.0
    true = np.full((60, 3), np.nan)
    true[:, 0] = 4 * np.sin(np.pi * t / 2) ** 2
    est = np.full((60, 3), np.nan)
    est[:, 0] = true[:, 0] + 0.2
    valid = np.ones(60, bool)
    valid[:5] = False
    fig = gls_validation_figure({"index": {"t_s": t, "true_n": true, "estimated_n": est, "valid": valid}})
    texts = [x.get_text() for ax in fig.axes for x in ax.texts] + [ax.get_title() for ax in fig.axes]
    assert not any("nan" in x.lower() for x in texts)
    assert [x.get_text() for x in fig.axes[1].texts] == ["not measured"] == [x.get_text() for x in fig.axes[2].texts]
    assert fig.axes[0].get_title().endswith("RMS 0.200 N normal only") and not fig.axes[1].lines
    assert fig.axes[0].texts[0].get_text() == "RMS 0.200 N"
