"""Choosing K by held-out demonstrations: GMMRegressor(n_components="cv") and the gmm_gmr learner."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal
from threadpoolctl import threadpool_limits

from forcelfd import registry
from forcelfd.errors import ConfigError, DataError
from forcelfd.types import Demonstration, DemonstrationSet
from learners import GMMRegressor
from learners.gmm_gmr import GMMGMRLearner

K_TRUE = 4  # linear segments of the task below


@pytest.fixture(autouse=True)
def one_thread():
    """Small EM fits: BLAS threads only add contention on a shared machine."""
    with threadpool_limits(1):
        yield


def smooth_demos(seed: int, n_demos: int = 5, T: int = 120, amplitude: float = 0.05, noise: float = 0.01):
    """Demonstrations of a 4-segment piecewise-linear 2-D path over 10 s, each with its own smooth
    deviation (low-frequency sinusoids: consecutive samples strongly correlated) and white noise.

    Returns ``X`` (t, s), ``Y`` (n, 2) and ``groups`` (the demonstration of each sample).
    """
    rng = np.random.default_rng(seed)
    knots_t = np.linspace(0.0, 10.0, K_TRUE + 1)
    knots_y = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    t = np.linspace(0.0, 10.0, T)
    X, Y, G = [], [], []
    for d in range(n_demos):
        y = np.column_stack([np.interp(t, knots_t, knots_y[:, j]) for j in range(2)])
        freq, phase = np.array([0.15, 0.3, 0.5]), rng.uniform(0, 2 * np.pi, size=(2, 3))
        y += amplitude * np.einsum("jf,tjf->tj", rng.normal(size=(2, 3)),
                                   np.sin(2 * np.pi * freq * t[:, None, None] + phase))
        y += noise * rng.normal(size=y.shape)
        X.append(t)
        Y.append(y)
        G.append(np.full(T, d))
    return np.concatenate(X)[:, None], np.vstack(Y), np.concatenate(G)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cv_picks_the_true_k_where_bic_over_picks(seed):
    X, Y, groups = smooth_demos(seed)
    bic = GMMRegressor("bic", bic_range=(1, 7)).fit(X, Y)
    assert bic.n_components_ > K_TRUE  # 600 correlated samples look like far more evidence than they are
    cv = GMMRegressor("cv", bic_range=(1, 7)).fit(X, Y, groups=groups)
    assert_cv_picks_the_true_k(cv)
    # cv_score="likelihood" picks the K of the best held-out likelihood of the same folds (the folds and the rule:
    # test_cv_attributes_and_file_round_trip), the true one too
    assert cv.cv_candidates_[np.argmax(cv.cv_log_likelihood_)] == K_TRUE


def assert_cv_picks_the_true_k(cv):
    """The choice, the held-out scores around it and the refit of one cross-validated fit."""
    assert cv.n_components_ == K_TRUE
    err = dict(zip(cv.cv_candidates_.tolist(), cv.cv_error_))
    ll = dict(zip(cv.cv_candidates_.tolist(), cv.cv_log_likelihood_))
    # one component fewer than the segments reproduces a held-out demonstration clearly worse ...
    assert err[K_TRUE - 1] > 1.3 * err[K_TRUE] and ll[K_TRUE] > ll[K_TRUE - 1] + 0.2
    # ... more are no better: within 3 % in error, and the held-out likelihood falls
    assert min(err.values()) > 0.97 * err[K_TRUE] and ll[K_TRUE] > max(ll[k] for k in range(K_TRUE + 1, 8))
    # the refit on all demonstrations reproduces the path
    t = np.linspace(0, 10, 41)[:, None]
    truth = np.column_stack([np.interp(t[:, 0], np.linspace(0, 10, 5), v) for v in ([0, 0, 1, 1, 0], [0, 1, 1, 0, 0])])
    assert np.sqrt(np.mean((cv.predict(t) - truth) ** 2)) < 0.08


def test_cv_attributes_and_file_round_trip(tmp_path):
    X, Y, groups = smooth_demos(3, n_demos=4, T=60)
    est = GMMRegressor("cv", bic_range=(2, 6)).fit(X, Y, groups=groups)
    np.testing.assert_array_equal(est.cv_candidates_, np.arange(2, 7))
    assert est.cv_fold_error_.shape == est.cv_fold_log_likelihood_.shape == (5, 4)
    np.testing.assert_allclose(est.cv_error_, est.cv_fold_error_.mean(axis=1))
    np.testing.assert_allclose(est.cv_log_likelihood_, est.cv_fold_log_likelihood_.mean(axis=1))
    # error: the smallest K within one paired standard error of the least error
    diff = est.cv_fold_error_ - est.cv_fold_error_[np.argmin(est.cv_error_)]
    np.testing.assert_allclose(est.cv_error_se_, diff.std(axis=1, ddof=1) / 2.0)
    assert est.n_components_ == est.cv_candidates_[np.flatnonzero(diff.mean(axis=1) <= est.cv_error_se_)[0]]
    assert est.weights_.size == est.n_components_
    like = GMMRegressor("cv", bic_range=(2, 6), cv_score="likelihood").fit(X, Y, groups=groups)
    np.testing.assert_allclose(like.cv_fold_log_likelihood_, est.cv_fold_log_likelihood_)
    assert like.n_components_ == like.cv_candidates_[np.argmax(like.cv_log_likelihood_)]
    # each entry is the held-out demonstration's mean log p(y | x) under a fit on the others
    k, g = 3, 2
    h = groups == g
    alone = GMMRegressor(k).fit(X[~h], Y[~h])
    assert est.cv_fold_log_likelihood_[k - 2, g] == pytest.approx(alone.conditional_log_likelihood(X[h], Y[h]).mean())
    est.save(tmp_path / "cv.npz")
    back = GMMRegressor.load(tmp_path / "cv.npz")
    assert back.get_params()["n_components"] == "cv"
    for name in ("cv_candidates_", "cv_error_", "cv_error_se_", "cv_fold_error_", "cv_log_likelihood_",
                 "cv_fold_log_likelihood_"):
        np.testing.assert_array_equal(getattr(back, name), getattr(est, name))
    np.testing.assert_allclose(back.predict(X[:7]), est.predict(X[:7]))
    # a later fit with a fixed K forgets the search
    est.set_params(n_components=2).fit(X, Y)
    assert not hasattr(est, "cv_error_") and not hasattr(est, "cv_log_likelihood_") and est.n_components_ == 2


@pytest.mark.parametrize("d_in", [1, 2])
def test_conditional_log_likelihood_is_the_joint_over_the_marginal_density(d_in):
    rng = np.random.default_rng(d_in)
    K, D = 3, 5
    w = rng.dirichlet(np.ones(K))
    mu = rng.normal(size=(K, D))
    A = rng.normal(size=(K, D, D))
    cov = A @ np.swapaxes(A, 1, 2) + 0.5 * np.eye(D)
    est = GMMRegressor.from_mixture(w, mu, cov, d_in)
    Z = rng.normal(size=(20, D))
    joint = np.log(sum(w[k] * multivariate_normal(mu[k], cov[k]).pdf(Z) for k in range(K)))
    marg = np.log(sum(w[k] * multivariate_normal(mu[k, :d_in], cov[k, :d_in, :d_in]).pdf(Z[:, :d_in])
                      for k in range(K)))
    np.testing.assert_allclose(est.conditional_log_likelihood(Z[:, :d_in], Z[:, d_in:]), joint - marg, rtol=1e-10)
    with pytest.raises(DataError, match="expected shape"):
        est.conditional_log_likelihood(Z[:, :d_in], Z[:, d_in:-1])


def test_groups_label_types_do_not_matter():
    X, Y, groups = smooth_demos(4, n_demos=3, T=40)
    a = GMMRegressor("cv", bic_range=(1, 4)).fit(X, Y, groups=groups)
    b = GMMRegressor("cv", bic_range=(1, 4)).fit(X, Y, groups=np.array(["abc"[g] for g in groups]))
    np.testing.assert_allclose(a.cv_fold_error_, b.cv_fold_error_)
    assert a.n_components_ == b.n_components_


def test_cv_without_usable_groups_fails_clearly():
    X, Y, groups = smooth_demos(0, n_demos=2, T=20)
    with pytest.raises(DataError, match=r"needs fit\(X, Y, groups=\.\.\.\)"):
        GMMRegressor("cv").fit(X, Y)
    with pytest.raises(DataError, match=r"groups must have shape \(40,\)"):
        GMMRegressor("cv").fit(X, Y, groups=groups[:-1])
    with pytest.raises(DataError, match="at least 2 demonstrations in groups, got 1"):
        GMMRegressor("cv").fit(X, Y, groups=np.zeros(40))
    with pytest.raises(DataError, match="fewer than bic_range"):
        GMMRegressor("cv", bic_range=(25, 30)).fit(X, Y, groups=groups)
    with pytest.raises(ConfigError, match="cv_score='median', expected one of"):
        GMMRegressor("cv", cv_score="median").fit(X, Y, groups=groups)
    # other modes ignore groups
    assert GMMRegressor(2).fit(X, Y, groups=groups).n_components_ == 2


def demonstration_set(seed: int, n_trials: int) -> DemonstrationSet:
    """Trials of one finger: the 4-segment path as x, z (m) and a grip force (N) following the lift."""
    trials = []
    for d in range(n_trials):
        X, Y, _ = smooth_demos(seed * 100 + d, n_demos=1, T=150)
        t = X[:, 0]
        pose = np.zeros((1, t.size, 6))
        pose[0, :, 0], pose[0, :, 2] = 0.1 * Y[:, 0], 0.1 * Y[:, 1]
        force = np.zeros((1, t.size, 3))
        force[0, :, 0] = 5.0 * Y[:, 1]
        trials.append(Demonstration(t, pose, force, ("index",), meta={"trial": d}))
    return DemonstrationSet(tuple(trials))


@pytest.mark.parametrize("score", ["error", "likelihood"])
def test_gmm_gmr_learner_chooses_k_by_held_out_trials(compose, score):
    cfg = compose(["learner.n_components=cv", "learner.bic_range=[2,6]", "learner.trial_samples=100",
                   f"learner.cv_score={score}"])
    learner = registry.build("learner", cfg.learner)
    assert learner.n_components == "cv" and learner.regressor().cv_score == score
    learner.fit(demonstration_set(0, 5))
    reg = learner.regressor_
    assert reg.cv_fold_log_likelihood_.shape == (5, 5)  # K = 2..6, each trial held out once
    assert reg.n_components_ == K_TRUE
    traj = learner.generate()
    assert traj.meta["n_components"] == K_TRUE
    with pytest.raises(DataError, match="needs at least 2 trials, got 1"):
        GMMGMRLearner(n_components="cv").fit(demonstration_set(0, 1))
