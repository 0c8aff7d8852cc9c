"""Figures 5-7 of Lin et al. from a (reduced) calibrated nail_gls source and a FlexiForce."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from forcelfd import registry
from forcelfd.plots.nail import gls_validation_figure, nail_vs_flexiforce_figure, segmentation_figure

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


def test_nail_vs_flexiforce_figure(sources, tmp_path):
    nail, flexi = sources
    t = np.arange(0, 4, 0.001)
    f = np.zeros((t.size, 3))
    f[:, 0] = 4 * np.sin(np.pi * t / 4) ** 2
    truth = {k: (t, f) for k in ("index", "thumb")}
    fig = nail_vs_flexiforce_figure(truth, {k: nail.measure(k, t, f, 0) for k in truth},
                                    {k: flexi.measure(k, t, f, 0) for k in truth})
    assert len(fig.axes) == 2
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"true", "nail imaging (GLS)", "FlexiForce"} <= labels
    fig.savefig(tmp_path / "fig7.png")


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
