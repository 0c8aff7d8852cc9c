"""The tp_gmm learner plugin: frames, identity with gmm_gmr, equivariance, generalisation, files, errors, figure."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest
import yaml
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from helpers import REPO
from forcelfd import registry
from forcelfd.contracts import require
from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.learner import (DemonstrationLearner, FrameConditioned, MixtureView, SavableLearner, TaskFrame,
                              TrialsView)
from forcelfd.types import Demonstration, DemonstrationSet, Trajectory
from learners.gmm_gmr import GMMGMRLearner
from learners.tp_gmm import TPGMMLearner, frame_transform, frames_figure

GRASP_LOCAL = np.array([0.02, 0.0, 0.03])  # where the fingertips close, in the object's frame (m)
RELEASE_LOCAL = np.array([-0.01, 0.0, 0.05])  # where they open, in the place frame (m)
FAST = dict(trial_samples=80, n_out=120)


def rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def minjerk(s):
    s = np.clip(s, 0.0, 1.0)
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def frames_meta(obj, place) -> dict:
    return {"frames": {"object": TaskFrame(obj[:3], obj[3]).to_meta(),
                       "place": TaskFrame(place[:3], place[3]).to_meta()}}


def reach(obj, place, rng, noise=5e-4) -> Demonstration:
    """A pick-and-place at 50 Hz (4 s +/- 5 %): dwell at the grasp point, a minimum-jerk transport with a
    10 cm lift to the release point, dwell; the yaw turns from the object's to the place's; a 6 N grip
    bump from 15 % to 85 % of the trial. ``obj``, ``place``: ``[x, y, z, yaw]`` (m, rad)."""
    T = 4.0 * rng.uniform(0.95, 1.05)
    t = np.arange(0.0, T, 0.02) + 1.0  # a clock that does not start at zero
    u = (t - t[0]) / T
    s = minjerk((u - 0.3) / 0.4)
    g = obj[:3] + rz(obj[3]) @ GRASP_LOCAL
    r = place[:3] + rz(place[3]) @ RELEASE_LOCAL
    p = g + s[:, None] * (r - g)
    p[:, 2] += 0.1 * np.sin(np.pi * s)
    yaw = obj[3] + s * (place[3] - obj[3])
    pose = np.zeros((2, t.size, 6))
    for i, side in enumerate((1.0, -1.0)):  # index and thumb 3 cm either side of the midpoint
        pose[i, :, :3] = p + 0.03 * side * np.stack([-np.sin(yaw), np.cos(yaw), 0 * yaw], axis=1)
        pose[i, :, 5] = yaw
    pose += rng.normal(scale=noise, size=pose.shape)
    force = np.zeros((2, t.size, 3))
    force[:, :, 0] = 6.0 * (minjerk((u - 0.15) / 0.1) - minjerk((u - 0.75) / 0.1))
    force += rng.normal(scale=0.03, size=force.shape)
    return Demonstration(t, pose, force, meta=frames_meta(obj, place))


def random_frames(rng, n):
    """Objects at x 0.3-0.5, y -0.25..-0.05 m; places at y 0.05-0.25 m; yaws within +/-0.6 rad."""
    obj = np.column_stack([rng.uniform(0.3, 0.5, n), rng.uniform(-0.25, -0.05, n), np.full(n, 0.02),
                           rng.uniform(-0.6, 0.6, n)])
    place = np.column_stack([rng.uniform(0.3, 0.5, n), rng.uniform(0.05, 0.25, n), rng.uniform(0.0, 0.05, n),
                             rng.uniform(-0.6, 0.6, n)])
    return obj, place


def reach_demos(n=6, seed=0) -> DemonstrationSet:
    rng = np.random.default_rng(seed)
    obj, place = random_frames(rng, n)
    return DemonstrationSet(tuple(reach(o, p, rng) for o, p in zip(obj, place)))


def at(obj, place) -> dict[str, TaskFrame]:
    return {"object": TaskFrame(obj[:3], obj[3]), "place": TaskFrame(place[:3], place[3])}


def moved(demos: DemonstrationSet, phi: float, d) -> DemonstrationSet:
    """Every demonstration and its frames moved by the rigid motion ``x -> Rz(phi) x + d``, yaw ``+ phi``
    (reported in (-pi, pi], as a tracker would)."""
    R, d = rz(phi), np.asarray(d, dtype=float)
    wrap = lambda a: np.angle(np.exp(1j * a))  # noqa: E731
    out = []
    for demo in demos:
        pose = demo.pose.copy()
        pose[..., :3] = pose[..., :3] @ R.T + d
        pose[..., 5] = wrap(pose[..., 5] + phi)
        frames = {name: TaskFrame(R @ f["position_m"] + d, float(wrap(f["yaw_rad"] + phi))).to_meta()
                  for name, f in demo.meta["frames"].items()}
        out.append(Demonstration(demo.t_s, pose, demo.force_n, meta={"frames": frames}))
    return DemonstrationSet(tuple(out))


# ------------------------------------------------------------------------------------ config

def test_yaml_lists_every_parameter_with_its_default():
    node = yaml.safe_load((REPO / "conf/learner/tp_gmm.yaml").read_text())
    assert node.pop("name") == "tp_gmm"
    defaults = {f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory()
                for f in dataclasses.fields(TPGMMLearner)}
    assert node == defaults


def test_builds_from_hydra_config(compose):
    learner = registry.build("learner", compose(["learner=tp_gmm", "learner.n_components=cv"]).learner)
    assert isinstance(learner, TPGMMLearner) and learner.n_components == "cv"
    assert learner.frame_names == ("object", "place")
    for protocol in (DemonstrationLearner, FrameConditioned, SavableLearner, TrialsView, MixtureView):
        assert isinstance(learner, protocol)
        require(learner, protocol, key="learner", needed_by="a test")


@pytest.mark.parametrize("key,value,match", [
    ("n_components", 0, r"learner\.n_components: got 0, expected a value in \[1, inf\)"),
    ("n_components", "many", r"learner\.n_components: got 'many' \(str\), expected int \| 'bic'"),
    ("reg_covar", -1.0, r"learner\.reg_covar: got -1\.0, expected a value in \[0, inf\)"),
    ("tol", 0.0, r"learner\.tol: got 0\.0, expected a value in \(0, inf\)"),
    ("max_iter", 0, r"learner\.max_iter: got 0, expected a value in \[1, inf\)"),
    ("frame_pooling", "sum", r"learner\.frame_pooling: got 'sum' \(str\), expected 'product' \| 'geometric'"),
])
def test_bad_parameters_fail_naming_key_value_and_range(key, value, match):
    with pytest.raises(ConfigError, match=match):
        registry.build("learner", {"name": "tp_gmm", key: value})
    with pytest.raises(ConfigError, match=rf"learner\.{key}: got"):
        TPGMMLearner(**{key: value})


def test_bad_settings_fail_clearly():
    with pytest.raises(ConfigError, match=r"learner\.bic_range"):
        TPGMMLearner(bic_range=[5, 2])
    with pytest.raises(ConfigError, match=r"learner\.max_iter: got 2\.5, expected an int in \[1, inf\)"):
        TPGMMLearner(max_iter=2.5)
    with pytest.raises(ConfigError, match=r"learner\.finger: got 'pinky'"):
        TPGMMLearner(finger="pinky", **FAST).fit(reach_demos(2))


# --------------------------------------------------------------------------------- errors

def test_errors_name_the_trial_and_the_frame():
    demos = list(reach_demos(3))
    bare = Demonstration(demos[1].t_s, demos[1].pose, demos[1].force_n, meta={"object": "cup"})
    with pytest.raises(DataError, match=r"trials\[1\] has no meta\['frames'\]; it needs the frames \['object', "
                                        r"'place'\]"):
        TPGMMLearner(**FAST).fit(DemonstrationSet((demos[0], bare, demos[2])))
    half = dict(demos[2].meta["frames"])
    del half["place"]
    lacking = Demonstration(demos[2].t_s, demos[2].pose, demos[2].force_n, meta={"frames": half})
    with pytest.raises(DataError, match=r"trials\[2\] lacks the frame 'place' in meta\['frames'\] \(it has "
                                        r"\['object'\]\)"):
        TPGMMLearner(**FAST).fit(DemonstrationSet((demos[0], demos[1], lacking)))
    broken = Demonstration(demos[0].t_s, demos[0].pose, demos[0].force_n,
                           meta={"frames": {"object": {"yaw_rad": 0.1}, "place": half["object"]}})
    with pytest.raises(DataError, match=r"trials\[0\] meta\['frames'\]\['object'\]: expected a TaskFrame"):
        TPGMMLearner(**FAST).fit(DemonstrationSet((broken,)))
    with pytest.raises(DataError, match="DemonstrationSet"):
        TPGMMLearner().fit(demos)
    with pytest.raises(DataError, match="call fit"):
        TPGMMLearner().generate()
    with pytest.raises(DataError, match="call fit"):
        TPGMMLearner().generate_at({})
    learner = TPGMMLearner(n_components=2, **FAST).fit(DemonstrationSet(tuple(demos)))
    with pytest.raises(DataError, match=r"missing the frame 'place' \(needs \['object', 'place'\]"):
        learner.generate_at({"object": TaskFrame(np.zeros(3))})
    with pytest.raises(DataError, match="t_s must be a finite 1-D array"):
        learner.generate(np.array([[0.0, 1.0]]))
    with pytest.raises(DataError, match="n_components=cv .* needs at least 2 trials"):
        TPGMMLearner(n_components="cv", **FAST).fit(DemonstrationSet((demos[0],)))
    with pytest.raises(DataError, match="n_components=4 > n_samples=3"):
        TPGMMLearner(trial_samples=3).fit(DemonstrationSet((demos[0],)))


# ------------------------------------------------------------------------------ the frames

def test_frame_transform_matches_the_rigid_motion():
    rng = np.random.default_rng(3)
    p, yaw = rng.normal(size=3), 2.4
    A, b = frame_transform(p, yaw)
    x = rng.normal(size=10)
    w = A @ x + b
    np.testing.assert_allclose(w[1:4], rz(yaw) @ x[1:4] + p, atol=1e-15)
    assert w[6] == pytest.approx(x[6] + yaw) and w[0] == x[0]
    np.testing.assert_array_equal(w[[4, 5, 7, 8, 9]], x[[4, 5, 7, 8, 9]])  # roll, pitch, force unchanged
    np.testing.assert_allclose(A @ A.T, np.eye(10), atol=1e-15)
    # the yaw column is exact for R = Rz(yaw) Ry(pitch) Rx(roll): Rz(a) R keeps roll and pitch, adds a to yaw
    from scipy.spatial.transform import Rotation
    R = Rotation.from_euler("ZYX", [0.3, 0.2, -0.1])
    ypr = (Rotation.from_euler("Z", yaw) * R).as_euler("ZYX")
    np.testing.assert_allclose(ypr, [np.angle(np.exp(1j * (0.3 + yaw))), 0.2, -0.1], atol=1e-12)


def test_local_trials_see_the_grasp_in_the_object_frame():
    demos = reach_demos(4)
    learner = TPGMMLearner(n_components=3, **FAST).fit(demos)
    mid = GRASP_LOCAL  # the midpoint closes here, whatever the object's pose
    for _, y in learner.local_trials("object"):
        np.testing.assert_allclose(y[0, :3], mid, atol=3e-3)
    for _, y in learner.local_trials("place"):
        np.testing.assert_allclose(y[-1, :3], RELEASE_LOCAL, atol=3e-3)
    trials = learner.training_trials()
    assert len(trials) == 4 and all(y.shape == (80, 9) and t[0] == 0.0 for t, y in trials)
    with pytest.raises(DataError, match="unknown frame 'table'"):
        learner.local_trials("table")


# ------------------------------------------------------------- identity: TP-GMM = GMM/GMR

def identity_demos(n=4, seed=0) -> DemonstrationSet:
    """gmm_gmr-style demonstrations (a 4-phase lift at a fixed place) with both frames at the identity."""
    rng = np.random.default_rng(seed)
    ident = {"position_m": [0.0, 0.0, 0.0], "yaw_rad": 0.0}
    knots_u, knots_z, knots_f = [0, 0.25, 0.5, 0.75, 1], [0.05, 0.05, 0.15, 0.05, 0.05], [0, 6, 6, 6, 0]
    trials = []
    for _ in range(n):
        dur = 8.0 * rng.uniform(0.9, 1.1)
        t = np.arange(0.0, dur, 0.02)
        u = t / dur
        pose = np.zeros((2, t.size, 6))
        pose[:, :, 0], pose[0, :, 1], pose[1, :, 1] = 0.4, 0.03, -0.03
        pose[:, :, 2] = np.interp(u, knots_u, knots_z) + rng.normal(scale=1e-3, size=(2, t.size))
        pose[:, :, 5] = 0.1
        force = np.zeros((2, t.size, 3))
        force[:, :, 0] = np.interp(u, knots_u, knots_f) + rng.normal(scale=0.1, size=(2, t.size))
        trials.append(Demonstration(t, pose, force, meta={"frames": {"object": ident, "place": ident}}))
    return DemonstrationSet(tuple(trials))


@pytest.mark.parametrize("k", [3, 4, 6])
def test_identity_frames_reproduce_gmm_gmr(k):
    """Both frames at the identity, in the demonstrations and at reproduction.

    ``frame_pooling: geometric`` is then the same model as gmm_gmr's (same standardisation, time init,
    regularisation and EM updates; only the summation order differs): means and covariances agree to
    rounding, 1e-9 m / N / m^2 (seen: 1e-13).

    ``product`` (Calinon) multiplies two identical Gaussians: every reproduced covariance is exactly
    half the frame's (checked to 1e-9 relative), and both EM's responsibilities and GMR's gates use the
    squared likelihood, i.e. components of half the variance, so the fit is a slightly different one
    with sharper phase transitions. Its means then agree with gmm_gmr's only to within a fraction of
    what the phases change: RMS < 5 mm on the 10 cm lift (seen 1.2-3.4 mm, the largest for K = 3,
    whose wide components blend the most) and < 0.15 N on the 6 N grip (seen 0.06-0.09 N); exactly
    equal elsewhere (the constant x, y and yaw), with the pose variance about half gmm_gmr's.
    """
    demos = identity_demos()
    ref = GMMGMRLearner(n_components=k, trial_samples=150).fit(demos).generate()
    ident = {name: TaskFrame(np.zeros(3)) for name in ("object", "place")}
    geo = TPGMMLearner(n_components=k, trial_samples=150, frame_pooling="geometric").fit(demos)
    out = geo.generate_at(ident)
    np.testing.assert_allclose(out.pose, ref.pose, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.force_n, ref.force_n, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.pose_cov, ref.pose_cov, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.force_cov, ref.force_cov, rtol=0, atol=1e-9)
    np.testing.assert_allclose(geo.generate().pose, ref.pose, rtol=0, atol=1e-9)  # default frames: the mean

    prod = TPGMMLearner(n_components=k, trial_samples=150).fit(demos)
    mix, local = prod.mixture_at(ident), prod.frame_mixture("object")
    np.testing.assert_allclose(mix.means, local.means, rtol=0, atol=1e-10)  # via two inverses: rounding
    np.testing.assert_allclose(mix.covariances, local.covariances / 2, rtol=1e-9, atol=1e-15)
    out = prod.generate_at(ident)
    rms = lambda a, b: np.sqrt(np.mean((a - b) ** 2, axis=0))  # noqa: E731
    assert rms(out.pose, ref.pose)[2] < 5e-3 and np.all(rms(out.pose, ref.pose)[[0, 1, 5]] < 1e-9)
    assert rms(out.force_n, ref.force_n)[0] < 0.15
    ratio = np.median(np.diagonal(out.pose_cov, axis1=1, axis2=2) / np.diagonal(ref.pose_cov, axis1=1, axis2=2))
    assert 0.4 < ratio < 0.6


# ------------------------------------------------------------------------------ equivariance

@pytest.mark.parametrize("pooling", ["product", "geometric"])
def test_equivariant_under_a_rigid_motion_about_the_vertical(pooling):
    demos = reach_demos(5, seed=1)
    phi, d = 2.9, np.array([0.7, -1.3, 0.05])  # yaws cross +/-pi once moved
    new_obj, new_place = np.array([0.42, -0.12, 0.02, 0.5]), np.array([0.33, 0.18, 0.03, -0.3])
    a = TPGMMLearner(n_components=5, frame_pooling=pooling, **FAST).fit(demos)
    b = TPGMMLearner(n_components=5, frame_pooling=pooling, **FAST).fit(moved(demos, phi, d))
    R = rz(phi)
    move = lambda f: np.r_[R @ f[:3] + d, f[3] + phi]  # noqa: E731
    ta, tb = a.generate_at(at(new_obj, new_place)), b.generate_at(at(move(new_obj), move(new_place)))
    np.testing.assert_allclose(tb.pose[:, :3], ta.pose[:, :3] @ R.T + d, rtol=0, atol=1e-6)
    np.testing.assert_allclose(tb.pose[:, 3:5], ta.pose[:, 3:5], rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.angle(np.exp(1j * (tb.pose[:, 5] - ta.pose[:, 5] - phi))), 0.0, atol=1e-6)
    np.testing.assert_allclose(tb.force_n, ta.force_n, rtol=0, atol=1e-6)
    Rp = np.eye(6)
    Rp[:3, :3] = R
    np.testing.assert_allclose(tb.pose_cov, Rp @ ta.pose_cov @ Rp.T, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tb.force_cov, ta.force_cov, rtol=0, atol=1e-9)
    # the same frames given a whole turn apart are the same frames
    tc = b.generate_at(at(move(new_obj) + [0, 0, 0, 2 * np.pi], move(new_place) - [0, 0, 0, 4 * np.pi]))
    np.testing.assert_allclose(tc.pose, tb.pose, rtol=0, atol=1e-9)


def test_frames_recorded_a_turn_apart_fit_the_same_model():
    demos = list(reach_demos(4, seed=2))
    turned = []
    for i, demo in enumerate(demos):
        frames = {name: {**f, "yaw_rad": f["yaw_rad"] + 2 * np.pi * (i - 1)} for name, f in demo.meta["frames"].items()}
        turned.append(Demonstration(demo.t_s, demo.pose, demo.force_n, meta={"frames": frames}))
    frames = at(np.array([0.4, -0.1, 0.02, 0.2]), np.array([0.4, 0.1, 0.02, -0.2]))
    a = TPGMMLearner(n_components=4, **FAST).fit(DemonstrationSet(tuple(demos))).generate_at(frames)
    b = TPGMMLearner(n_components=4, **FAST).fit(DemonstrationSet(tuple(turned))).generate_at(frames)
    np.testing.assert_allclose(b.pose, a.pose, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------- generalisation

@pytest.mark.parametrize("new_obj,new_place", [
    ([0.42, -0.12, 0.02, 0.3], [0.36, 0.16, 0.03, -0.4]),  # inside the demonstrated range
    ([0.56, -0.30, 0.04, 0.8], [0.26, 0.30, 0.07, -0.8]),  # modest extrapolation: 6 cm and 0.2 rad beyond
])
def test_generalises_to_new_object_and_place(new_obj, new_place):
    demos = reach_demos(6)
    learner = TPGMMLearner(n_components=5, **FAST).fit(demos)
    new_obj, new_place = np.asarray(new_obj), np.asarray(new_place)
    traj = learner.generate_at(at(new_obj, new_place))
    assert isinstance(traj, Trajectory) and len(traj) == 120
    T = learner.duration_s_
    grasp, release = traj.at(0.1 * T), traj.at(0.95 * T)
    np.testing.assert_allclose(grasp[0][:3], new_obj[:3] + rz(new_obj[3]) @ GRASP_LOCAL, atol=0.01)
    np.testing.assert_allclose(release[0][:3], new_place[:3] + rz(new_place[3]) @ RELEASE_LOCAL, atol=0.01)
    assert grasp[0][5] == pytest.approx(new_obj[3], abs=0.02)
    assert release[0][5] == pytest.approx(new_place[3], abs=0.02)
    assert traj.at(0.5 * T)[1][0] == pytest.approx(6.0, abs=0.3)  # the grip, frame-invariant
    assert traj.at(0.5 * T)[0][2] > max(new_obj[2], new_place[2]) + 0.06  # lifted in transit
    # the world-frame learner cannot follow: it reproduces the demonstrations' average
    world = GMMGMRLearner(n_components=5, **FAST).fit(demos).generate()
    assert np.linalg.norm(world.at(0.1 * T)[0][:3] - grasp[0][:3]) > 0.03
    assert traj.meta["frames"]["object"]["position_m"] == pytest.approx(list(new_obj[:3]))
    assert np.all(np.linalg.eigvalsh(traj.pose_cov) > 0) and np.all(np.linalg.eigvalsh(traj.force_cov) > 0)


def test_generate_reproduces_at_the_mean_of_the_demonstrations_frames():
    demos = reach_demos(4)
    learner = TPGMMLearner(n_components=4, **FAST).fit(demos)
    frames = learner.default_frames()
    pos = np.mean([[d.meta["frames"][n]["position_m"] for n in ("object", "place")] for d in demos], axis=0)
    yaw = np.mean([[d.meta["frames"][n]["yaw_rad"] for n in ("object", "place")] for d in demos], axis=0)
    for j, name in enumerate(("object", "place")):
        np.testing.assert_allclose(frames[name].position_m, pos[j])
        assert frames[name].yaw_rad == pytest.approx(yaw[j])
    a, b = learner.generate(), learner.generate_at(frames)
    np.testing.assert_array_equal(a.pose, b.pose)
    assert a.meta["learner"] == "tp_gmm" and a.meta["n_components"] == 4 and a.meta["n_trials"] == 4
    t = np.array([0.5, 2.0, 3.5])
    np.testing.assert_allclose(learner.generate(t).pose, a.at(t)[0], atol=2e-3)
    mix = learner.mixture()
    assert mix.means.shape == (4, 10) and mix.covariances.shape == (4, 10, 10)


def test_choosing_k_by_cv_and_bic():
    demos = reach_demos(5)  # with 3 training trials per fold every K reproduces a held-out trial poorly
    cv = TPGMMLearner(n_components="cv", bic_range=[1, 4], trial_samples=40).fit(demos)
    assert list(cv.cv_candidates_) == [1, 2, 3, 4] and cv.cv_fold_error_.shape == (4, 5)
    k = cv.model_.weights.size
    assert k >= 2 and cv.generate().meta["n_components"] == k  # one Gaussian cannot hold both frames' phases
    assert cv.cv_error_[0] > cv.cv_error_[k - 1]
    bic = TPGMMLearner(n_components="bic", bic_range=[2, 5], trial_samples=50).fit(demos)
    assert list(bic.bic_candidates_) == [2, 3, 4, 5] and bic.model_.weights.size == 2 + int(np.argmin(bic.bic_))


# ---------------------------------------------------------------------------------- files

def test_save_and_load_round_trip(tmp_path):
    learner = TPGMMLearner(n_components="cv", bic_range=[2, 3], trial_samples=50, n_out=60).fit(reach_demos(3))
    path = learner.save(tmp_path / "learner.npz")
    back = TPGMMLearner.load(path)
    assert dataclasses.asdict(back) == dataclasses.asdict(learner)
    frames = at(np.array([0.45, -0.2, 0.02, 0.1]), np.array([0.3, 0.2, 0.0, 0.4]))
    for a, b in ((learner.generate(), back.generate()), (learner.generate_at(frames), back.generate_at(frames))):
        for name in ("t_s", "pose", "force_n", "pose_cov", "force_cov"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert a.meta == b.meta
    np.testing.assert_array_equal(back.cv_error_, learner.cv_error_)
    for (ta, ya), (tb, yb) in zip(learner.training_trials(), back.training_trials()):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(ya, yb)
    GMMGMRLearner(n_components=2, trial_samples=50).fit(reach_demos(2)).save(tmp_path / "gmm.npz")
    with pytest.raises(FileFormatError, match="expected a 'tp_gmm_learner'"):
        TPGMMLearner.load(tmp_path / "gmm.npz")
    with pytest.raises(DataError, match="call fit"):
        TPGMMLearner().save(tmp_path / "none.npz")


# -------------------------------------------------------------------------------- figure

def test_frames_figure():
    learner = TPGMMLearner(n_components=4, **FAST).fit(reach_demos(4))
    new = at(np.array([0.45, -0.15, 0.02, 0.3]), np.array([0.35, 0.2, 0.03, -0.4]))
    fig = frames_figure(learner, new)
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    for ax in fig.axes:  # a 1-sigma and a 2-sigma ellipse per component in each panel
        assert len([p for p in ax.patches if isinstance(p, Ellipse)]) == 2 * 4
    reproduction = [line for line in fig.axes[2].lines if line.get_label() == "reproduction"]
    assert len(reproduction) == 1
    np.testing.assert_allclose(reproduction[0].get_xdata(), learner.generate_at(new).pose[:, 0])
    fig.savefig(io.BytesIO(), format="png")
    assert len(frames_figure(learner).axes) == 3  # default: the mean of the demonstrations' frames
