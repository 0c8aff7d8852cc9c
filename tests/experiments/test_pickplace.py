"""A reduced-size pickplace run end to end (Lin et al.): metrics, figures, data files, determinism."""

import dataclasses
import json

import numpy as np
import pytest

from forcelfd import io
from helpers import PICKPLACE_SMALL, config_runner


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """``run(overrides, name)``: the reduced run with ``overrides``, each named run made once per test process
    (the two tests below share ``"pp"``; their xdist group keeps them in one worker)."""
    return config_runner(tmp_path_factory, PICKPLACE_SMALL, reuse=True)


@pytest.mark.slow
@pytest.mark.xdist_group("pickplace_small")
def test_reduced_pickplace_lifts_places_and_leaves_its_files(small_run):
    metrics, out = small_run([], "pp")
    assert metrics["learner"] == "gmm_gmr" and metrics["learned_force_rms_n"] == metrics["gmr_force_rms_n"]  # alias
    for key in ("experiment", "seed", "success", "wall_s", "gls_rms_n", "gmr_force_rms_n", "tracking_force_rms_n",
                "lifted", "placed"):
        assert key in metrics, key
    assert metrics["lifted"] and metrics["placed"] and metrics["success"]
    assert metrics["force_limit_hits"] == 0
    assert 0 < metrics["gls_rms_n"] < 0.6
    assert json.loads((out / "metrics.json").read_text()) == metrics
    figures = {p.stem for p in (out / "figures").glob("*.png")}
    assert {"fig05_segmentation", "fig06_gls_validation", "fig07_nail_force", "fig08_flexiforce",
            "fig09_demonstrations", "fig10_gmm", "fig11_gmr", "fig12_robot_execution"} <= figures
    demos = io.load(out / "data" / "demonstrations.npz", "demonstration_set")
    assert len(demos) == 2 and demos.fingers == ("index", "thumb")
    # the learner saw the estimated force, not the true one
    d = demos[0]
    assert not np.allclose(d.force_n[0, :, 0], d.extras["true_force_n"][:, 0, 0])
    traj = io.load(out / "data" / "trajectory_robot_frame.npz", "trajectory")
    assert traj.meta["frame"] == "robot_world" and traj.force_n[:, 0].max() > 1.0
    assert sorted(p.name for p in (out / "data" / "calibration").glob("*.npz")) == ["gls_index.npz", "gls_thumb.npz"]


@pytest.mark.slow
@pytest.mark.xdist_group("pickplace_small")
def test_fig9_is_the_index_finger_of_the_saved_demonstrations(small_run, tmp_path):
    """Lin et al. fig. 9 as the paper draws it: the index finger's force and height over each demonstration (the
    run's saved ones), not the thumb's nor the two fingers' mean the learner fits."""
    from matplotlib.image import imread

    from forcelfd.plots.gmm import demonstrations_figure
    from forcelfd.runner import RunContext
    from forcelfd.types import DemonstrationSet

    _, out = small_run([], "pp")
    demos = io.load(out / "data" / "demonstrations.npz", "demonstration_set")
    ctx = RunContext(None, tmp_path, 0)

    def drawn(name, figure):
        return imread(ctx.save_figure(figure, name))

    run_fig = imread(out / "figures" / "fig09_demonstrations.png")
    np.testing.assert_array_equal(run_fig, drawn("index", demonstrations_figure(demos, "index")))
    mean = DemonstrationSet(tuple(dataclasses.replace(d, force_n=np.repeat(d.force_n.mean(0, keepdims=True), 2, 0))
                                  for d in demos))
    for name, other in (("thumb", demonstrations_figure(demos, "thumb")), ("mean", demonstrations_figure(mean))):
        img = drawn(name, other)
        assert img.shape != run_fig.shape or not np.array_equal(img, run_fig), name


@pytest.mark.slow
@pytest.mark.xdist_group("pickplace_small")
def test_same_seed_same_metrics_and_a_heavy_cup_fails_cleanly(small_run):
    """The reduced run above again, without its figures and with the simulator's truth hidden from every controller
    (helpers.truth_hidden): the same metrics (drawing them changes nothing, and no controller reads the truth)."""
    a, _ = small_run([], "pp")
    b, _ = small_run(["experiment.figures=false"], "b", hide_truth=True)

    def timeless(m):
        return {k: v for k, v in m.items() if not k.endswith("wall_s") and k != "config_sha256"}

    assert timeless(a) == timeless(b)
    # a cup the hand cannot hold within its force limit: success false, no crash
    heavy, _ = small_run(["task.object.mass_kg=3.0", "robot.grip_force_limit_n=5", "experiment.figures=false"], "h")
    assert heavy["success"] is False and not heavy["placed"]
    # Lin et al.'s force-gated lift: the arm never lifts a cup the grip cannot reach the learned force on
    assert heavy["lift_gate_timed_out"] is True and not heavy["lifted"]
    assert heavy["lift_gate_force_n"] < 0.9 * heavy["lift_gate_target_n"]
    assert "did not lift" in heavy["message"] and f"{heavy['lift_gate_target_n']:.2f} N" in heavy["message"]
