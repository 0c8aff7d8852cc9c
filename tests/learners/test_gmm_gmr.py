"""The gmm_gmr learner plugin: config, fitting demonstrations, trajectories, alignment, files, figures."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from helpers import REPO
from forcelfd import registry
from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.plots.gmm import gmm_figure, gmr_figure
from forcelfd.types import Demonstration, DemonstrationSet, Trajectory
from learners import GMMRegressor
from learners.gmm_gmr import GMMGMRLearner, dtw_path, dtw_warp

KNOTS_U = np.array([0.0, 0.25, 0.5, 0.75, 1.0])  # grasp, lift, place, release (fractions of the trial)
KNOTS_Z = np.array([0.05, 0.05, 0.15, 0.05, 0.05])  # fingertip height (m)
KNOTS_F = np.array([0.0, 6.0, 6.0, 6.0, 0.0])  # normal force per finger (N)


def pick_and_place(n_trials=4, seed=0, timing_sd=0.0, yaw=0.1):
    """Demonstrations of a 4-phase pick-and-place at 100 Hz, of different lengths (8 s +/- 10 %).

    With ``timing_sd`` the phase boundaries move between trials. Index at +3 cm, thumb at -3 cm.
    """
    rng = np.random.default_rng(seed)
    trials = []
    for _ in range(n_trials):
        dur = 8.0 * rng.uniform(0.9, 1.1)
        t = np.arange(0.0, dur, 0.01) + 3.0  # a clock that does not start at zero
        knots = KNOTS_U.copy()
        knots[1:-1] += rng.normal(scale=timing_sd, size=3)
        u = (t - t[0]) / dur
        z, f = np.interp(u, knots, KNOTS_Z), np.interp(u, knots, KNOTS_F)
        pose = np.zeros((2, t.size, 6))
        pose[:, :, 0] = 0.4
        pose[0, :, 1], pose[1, :, 1] = 0.03, -0.03
        pose[:, :, 2] = z + rng.normal(scale=1e-3, size=(2, t.size))
        pose[:, :, 5] = yaw
        force = np.zeros((2, t.size, 3))
        force[:, :, 0] = f + rng.normal(scale=0.1, size=(2, t.size))
        trials.append(Demonstration(t, pose, force, meta={"seed": seed}))
    return DemonstrationSet(tuple(trials))


def truth(t_s, duration_s):
    u = t_s / duration_s
    return np.interp(u, KNOTS_U, KNOTS_Z), np.interp(u, KNOTS_U, KNOTS_F)


# ------------------------------------------------------------------------------------ config

def test_yaml_lists_every_parameter_with_its_default():
    node = yaml.safe_load((REPO / "conf/learner/gmm_gmr.yaml").read_text())
    assert node.pop("name") == "gmm_gmr"
    defaults = {f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory()
                for f in dataclasses.fields(GMMGMRLearner)}
    assert node == defaults


def test_builds_from_hydra_config_with_bic_override(compose):
    cfg = compose(["learner.n_components=bic", "learner.align=dtw"])
    learner = registry.build("learner", cfg.learner)
    assert isinstance(learner, GMMGMRLearner)
    assert learner.n_components == "bic" and learner.align == "dtw"
    assert registry.build("learner", compose(["learner.n_components=6"]).learner).n_components == 6


@pytest.mark.parametrize("value,match", [
    (0, r"learner\.n_components: got 0, expected a value in \[1, inf\)"),
    (-3, r"learner\.n_components: got -3, expected a value in \[1, inf\)"),
    ("many", r"learner\.n_components: got 'many' \(str\), expected int \| 'bic'"),
])
def test_bad_n_components_fails_naming_key_value_and_range(value, match):
    with pytest.raises(ConfigError, match=match):
        registry.build("learner", {"name": "gmm_gmr", "n_components": value})
    with pytest.raises(ConfigError, match="learner.n_components"):
        GMMGMRLearner(n_components=value)


def test_bad_settings_fail_clearly():
    with pytest.raises(ConfigError, match=r"learner\.bic_range"):
        GMMGMRLearner(bic_range=[5, 2])
    with pytest.raises(ConfigError, match=r"learner\.align: got 'warp'"):
        registry.build("learner", {"name": "gmm_gmr", "align": "warp"})
    with pytest.raises(ConfigError, match=r"learner\.finger: got 'pinky', expected 'mean' or one of"):
        GMMGMRLearner(finger="pinky").fit(pick_and_place(2))
    with pytest.raises(DataError, match="DemonstrationSet"):
        GMMGMRLearner().fit([np.zeros((3, 10))])
    with pytest.raises(DataError, match="call fit"):
        GMMGMRLearner().generate()
    with pytest.raises(DataError, match="n_components=4 > n_samples=3"):
        GMMGMRLearner(trial_samples=3).fit(pick_and_place(1))


# ------------------------------------------------------------------------------- learning

def test_fits_demonstrations_and_generates_the_trajectory():
    demos = pick_and_place(4)
    learner = GMMGMRLearner(n_out=200).fit(demos)
    assert isinstance(learner.regressor_, GMMRegressor) and learner.regressor_.n_components_ == 4
    assert learner.regressor_.means_.shape == (4, 10)  # [t, pose (6), force (3)]
    traj = learner.generate()
    assert isinstance(traj, Trajectory) and len(traj) == 200
    assert traj.t_s[0] == 0.0 and traj.t_s[-1] == pytest.approx(np.mean([d.duration_s for d in demos]), rel=1e-6)
    assert traj.meta["learner"] == "gmm_gmr" and traj.meta["n_components"] == 4 and traj.meta["n_trials"] == 4
    z, f = truth(traj.t_s, learner.duration_s_)
    inner = (traj.t_s > 0.3) & (traj.t_s < learner.duration_s_ - 0.3)
    assert np.sqrt(np.mean((traj.pose[inner, 2] - z[inner]) ** 2)) < 0.012  # within 12 % of the 0.1 m lift
    assert np.sqrt(np.mean((traj.force_n[inner, 0] - f[inner]) ** 2)) < 0.6  # within 10 % of the 6 N grip
    np.testing.assert_allclose(traj.pose[:, 1], 0.0, atol=1e-3)  # "mean": the fingertip midpoint
    np.testing.assert_allclose(traj.pose[:, 5], 0.1, atol=1e-3)
    assert np.all(np.linalg.eigvalsh(traj.pose_cov) > 0) and np.all(np.linalg.eigvalsh(traj.force_cov) > 0)
    # components follow the phases in time (time-based init)
    assert np.all(np.diff(learner.regressor_.means_[:, 0]) > 0)
    # explicit times, e.g. a controller's clock
    t = np.array([0.5, 2.0, 4.0])
    pose, force = learner.generate(t).pose, learner.generate(t).force_n
    np.testing.assert_allclose(pose, traj.at(t)[0], atol=2e-3)
    np.testing.assert_allclose(force, traj.at(t)[1], atol=0.05)


def test_finger_choice():
    demos = pick_and_place(2)
    index = GMMGMRLearner(finger="index").fit(demos).generate()
    thumb = GMMGMRLearner(finger="thumb").fit(demos).generate()
    np.testing.assert_allclose(index.pose[:, 1], 0.03, atol=1e-3)
    np.testing.assert_allclose(thumb.pose[:, 1], -0.03, atol=1e-3)


def test_mean_orientation_is_circular():
    demos = pick_and_place(2, yaw=np.pi - 0.05)
    flipped = []
    for d in demos:  # the thumb's yaw reported on the other side of the cut: -pi + 0.05
        pose = d.pose.copy()
        pose[1, :, 5] = -np.pi + 0.05
        flipped.append(Demonstration(d.t_s, pose, d.force_n))
    traj = GMMGMRLearner().fit(DemonstrationSet(tuple(flipped))).generate()
    np.testing.assert_allclose(np.abs(traj.pose[:, 5]), np.pi, atol=1e-3)  # not the naive mean 0


def test_bic_choice_from_the_learner():
    learner = GMMGMRLearner(n_components="bic", bic_range=[2, 6], trial_samples=150).fit(pick_and_place(3))
    k = learner.regressor_.n_components_
    assert 2 <= k <= 6 and learner.generate().meta["n_components"] == k
    assert learner.regressor_.bic_[k - 2] == learner.regressor_.bic_.min()


# ------------------------------------------------------------------------------- alignment

def test_dtw_recovers_a_known_warp():
    t = np.linspace(0, 1, 120)
    a = np.column_stack([np.sin(2 * np.pi * t), np.cos(3 * t)])
    warp = t ** 1.6  # b(t) = a(warp(t))
    b = np.column_stack([np.sin(2 * np.pi * warp), np.cos(3 * warp)])
    ia, ib, cost = dtw_path(a, b)
    assert (ia[0], ib[0], ia[-1], ib[-1]) == (0, 0, 119, 119)
    assert np.all(np.diff(ia) >= 0) and np.all(np.diff(ib) >= 0) and np.all(np.diff(ia) + np.diff(ib) >= 1)
    np.testing.assert_allclose(t[ia], warp[ib], atol=0.03)  # matched samples are the same instants
    assert cost < dtw_path(a, b[::-1])[2]
    back = dtw_warp(a, b, a, b)
    assert np.abs(back - a).max() < 0.1


def test_brute_force_dtw_cost_agrees():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(9, 2)), rng.normal(size=(7, 2))
    c = np.linalg.norm(a[:, None] - b[None], axis=-1)
    D = np.full((10, 8), np.inf)
    D[0, 0] = 0
    for i in range(1, 10):
        for j in range(1, 8):
            D[i, j] = c[i - 1, j - 1] + min(D[i - 1, j], D[i, j - 1], D[i - 1, j - 1])
    assert dtw_path(a, b)[2] == pytest.approx(D[-1, -1], rel=1e-12)


def test_dtw_alignment_sharpens_the_model_of_trials_with_different_timing():
    demos = pick_and_place(5, seed=2, timing_sd=0.04)
    plain = GMMGMRLearner(trial_samples=200).fit(demos)
    aligned = GMMGMRLearner(align="dtw", trial_samples=200).fit(demos)
    ref = aligned.reference_trial_
    assert ref is not None and aligned.generate().meta["reference_trial"] == ref
    first = GMMGMRLearner(align="dtw", align_reference="first", trial_samples=200).fit(demos)
    assert first.reference_trial_ == 0
    # after warping, all trials share the reference's time stamps and agree more closely
    spread = [np.std([y[:, 6] for _, y in m.trials_], axis=0).mean() for m in (plain, aligned)]
    assert spread[1] < 0.6 * spread[0], spread
    sd = [np.sqrt(m.generate().force_cov[:, 0, 0]).mean() for m in (plain, aligned)]
    assert sd[1] < sd[0], sd


# ---------------------------------------------------------------------------------- files

def test_save_and_load_round_trip(tmp_path):
    learner = GMMGMRLearner(align="dtw", n_out=50, trial_samples=100).fit(pick_and_place(3))
    path = learner.save(tmp_path / "learner.npz")
    back = GMMGMRLearner.load(path)
    assert dataclasses.asdict(back) == dataclasses.asdict(learner)
    a, b = learner.generate(), back.generate()
    for name in ("t_s", "pose", "force_n", "pose_cov", "force_cov"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.meta == b.meta
    learner.regressor_.save(tmp_path / "reg.npz")
    with pytest.raises(FileFormatError, match="expected a 'gmm_gmr_learner'"):
        GMMGMRLearner.load(tmp_path / "reg.npz")


# -------------------------------------------------------------------------------- figures

def test_figures():
    learner = GMMGMRLearner(n_out=100, trial_samples=100).fit(pick_and_place(3))
    reg = learner.regressor_
    fig = gmm_figure(learner.trials_, reg.weights_, reg.means_, reg.covariances_)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    for ax in fig.axes:  # a 1-sigma and a 2-sigma ellipse per component, centred on its mean
        ellipses = [p for p in ax.patches if isinstance(p, Ellipse)]
        assert len(ellipses) == 2 * reg.n_components_
    centres = sorted(e.center[0] for e in fig.axes[0].patches)
    np.testing.assert_allclose(centres[::2], np.sort(reg.means_[:, 0]))
    fig2 = gmr_figure(learner.trials_, learner.generate(), dims=(0, 2, 6))
    assert len(fig2.axes) == 3 and fig2.axes[2].get_ylabel() == "normal force (N)"
    assert fig2._suptitle.get_text().startswith("GMR trajectory")
    other = dataclasses.replace(learner.generate(), meta={"learner": "promp"})  # the figure names who learned it
    fig3 = gmr_figure(learner.trials_, other, dims=(6,))
    assert fig3._suptitle.get_text().startswith("promp trajectory")
    assert [t.get_text() for t in fig3.axes[0].get_legend().get_texts()][-1] == "promp mean"
    fig2.savefig(__import__("io").BytesIO(), format="png")
    with pytest.raises(DataError, match="dims"):
        gmr_figure(learner.trials_, learner.generate(), dims=(12,))
