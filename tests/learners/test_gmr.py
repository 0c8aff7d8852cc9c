"""GMMRegressor: scikit-learn conventions, exact GMR, numerical robustness, files, errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import multivariate_normal
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import parametrize_with_checks

from forcelfd.errors import ConfigError, DataError, FileFormatError
from forcelfd.io import save_arrays
from learners import GMMRegressor


# ------------------------------------------------------------------------------------ helpers

def random_mixture(seed: int, K: int = 3, D: int = 6):
    """A random well-conditioned mixture: weights, means, covariances (eigenvalues in [0.3, 2])."""
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.full(K, 2.0))
    mu = rng.normal(scale=2.0, size=(K, D))
    Q = np.linalg.qr(rng.normal(size=(K, D, D)))[0]
    cov = Q @ (rng.uniform(0.3, 2.0, size=(K, D))[:, :, None] * np.swapaxes(Q, 1, 2))
    return w, mu, 0.5 * (cov + np.swapaxes(cov, 1, 2))


def reference_gmr(w, mu, cov, inputs, X):
    """GMR written out directly, query by query and component by component."""
    D = mu.shape[1]
    outs = [j for j in range(D) if j not in inputs]
    ii, oi, oo = np.ix_(inputs, inputs), np.ix_(outs, inputs), np.ix_(outs, outs)
    means, covs = [], []
    for x in X:
        logp = np.array([np.log(w[k]) + multivariate_normal(mu[k, inputs], cov[k][ii]).logpdf(x)
                         for k in range(len(w))])
        h = np.exp(logp - logp.max())
        h /= h.sum()
        mk = [mu[k, outs] + cov[k][oi] @ np.linalg.solve(cov[k][ii], x - mu[k, inputs]) for k in range(len(w))]
        ck = [cov[k][oo] - cov[k][oi] @ np.linalg.solve(cov[k][ii], cov[k][oi].T) for k in range(len(w))]
        m = sum(h[k] * mk[k] for k in range(len(w)))
        means.append(m)
        covs.append(sum(h[k] * (ck[k] + np.outer(mk[k] - m, mk[k] - m)) for k in range(len(w))))
    return np.array(means), np.array(covs)


def four_phase_task(n_demos=4, n=400, noise=0.02, seed=0):
    """Demos of (t, height, normal force) through 4 phases of 2.5 s: grasp, lift, place, release.

    Each phase is linear in time; returns X (t, s), Y (height m, force N) and the phases'
    true (start, end) values per output.
    """
    rng = np.random.default_rng(seed)
    knots_t = np.array([0.0, 2.5, 5.0, 7.5, 10.0])
    knots_z = np.array([0.00, 0.00, 0.15, 0.15, 0.00])  # height: rest, up, hold, down... (m)
    knots_f = np.array([0.0, 6.0, 6.0, 6.0, 0.0])  # normal force (N)
    t = np.tile(np.linspace(0, 10, n), n_demos)
    Y = np.column_stack([np.interp(t, knots_t, knots_z), np.interp(t, knots_t, knots_f)])
    Y += rng.normal(size=Y.shape) * np.array([noise * 0.15, noise * 6.0])
    return t[:, None], Y, knots_t, np.column_stack([knots_z, knots_f])


# --------------------------------------------------------------------- scikit-learn checks

def expected_failed_checks(estimator):
    """None: every check scikit-learn runs on a multi-output regressor passes (see the docstring)."""
    return {}


@parametrize_with_checks([GMMRegressor(), GMMRegressor(n_components=2, init="kmeans")],
                         expected_failed_checks=expected_failed_checks)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


def test_init_only_stores_and_clone_round_trips():
    est = GMMRegressor(n_components="bic", init="random", bic_range=[2, 3], reg_covar=-1.0)
    assert est.get_params()["bic_range"] == [2, 3] and est.reg_covar == -1.0  # stored untouched
    c = clone(est.set_params(n_components=5))
    assert c.get_params() == est.get_params() and c is not est
    with pytest.raises(NotFittedError):
        GMMRegressor().predict(np.zeros((1, 1)))


# ----------------------------------------------------------------------------- exactness

def test_one_component_is_the_closed_form_conditional_gaussian():
    rng = np.random.default_rng(0)
    R = np.array([[1.0, 0.6, -0.3], [0.6, 1.0, 0.4], [-0.3, 0.4, 1.0]])  # correlations
    scale = np.array([1.0, 0.1, 10.0])  # mixed units: s, m, N
    C = scale[:, None] * R * scale[None, :]
    D = rng.multivariate_normal([1.0, -2.0, 30.0], C, size=500)
    X, Y = D[:, :1], D[:, 1:]
    reg = 1e-3
    est = GMMRegressor(1, reg_covar=reg).fit(X, Y)
    m, S = D.mean(0), np.cov(D, rowvar=False, bias=True)
    S_reg = S + reg * np.diag(D.var(0))  # the documented per-column regularisation
    np.testing.assert_allclose(est.means_[0], m, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(est.covariances_[0], S_reg, rtol=1e-8, atol=1e-10)
    xq = np.linspace(-3, 4, 7)[:, None]
    mean, cov = est.predict(xq, return_cov=True)
    slope = S_reg[1:, :1] / S_reg[0, 0]
    want = m[1:] + (xq - m[0]) @ slope.T
    np.testing.assert_allclose(mean, want, rtol=1e-9, atol=1e-12)
    schur = S_reg[1:, 1:] - slope @ S_reg[:1, 1:]
    np.testing.assert_allclose(cov, np.broadcast_to(schur, cov.shape), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed,inputs", [(0, [0]), (1, [0]), (2, [3]), (3, [1, 4]), (4, [0, 2, 5])])
def test_matches_reference_gmr_on_random_mixtures(seed, inputs):
    w, mu, cov = random_mixture(seed)
    est = GMMRegressor.from_mixture(w, mu, cov, n_features_in=1)
    rng = np.random.default_rng(100 + seed)
    X = mu[rng.integers(len(w), size=60)][:, inputs] + rng.normal(scale=1.5, size=(60, len(inputs)))
    X[-6:] *= 80.0  # densities below 1e-280: the log-sum-exp path
    want_m, want_c = reference_gmr(w, mu, cov, inputs, X)
    got_m, got_c, h = est.condition(inputs, X, return_cov=True, return_responsibilities=True)
    np.testing.assert_allclose(got_m, want_m, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(got_c, want_c, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(h.sum(1), 1.0, rtol=1e-12)
    if inputs == [0]:  # predict is condition on the first column; so is the single-query path
        np.testing.assert_allclose(est.predict(X), want_m, rtol=1e-10, atol=1e-10)
        m1, c1 = est.predict(X[:1], return_cov=True)
        np.testing.assert_allclose(m1, want_m[:1], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(c1, want_c[:1], rtol=1e-10, atol=1e-10)


def test_matches_the_gmr_package():
    gmr = pytest.importorskip("gmr")
    w, mu, cov = random_mixture(7, K=4, D=10)
    est = GMMRegressor.from_mixture(w, mu, cov, n_features_in=1)
    X = np.linspace(mu[:, 0].min() - 2, mu[:, 0].max() + 2, 200)[:, None]
    ref = gmr.GMM(n_components=4, priors=w, means=mu, covariances=cov).predict([0], X)
    np.testing.assert_allclose(est.predict(X), ref, rtol=1e-10, atol=1e-10)


def test_batch_blocks_and_single_queries_agree():
    w, mu, cov = random_mixture(5, K=4, D=4)
    est = GMMRegressor.from_mixture(w, mu, cov, n_features_in=1)
    X = np.random.default_rng(0).normal(scale=3, size=(20_000, 1))  # several blocks
    mean, c = est.predict(X, return_cov=True)
    for i in (0, 8191, 8192, 19_999):
        m1, c1 = est.predict(X[i:i + 1], return_cov=True)
        np.testing.assert_allclose(m1[0], mean[i], rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(c1[0], c[i], rtol=1e-10, atol=1e-12)


# ------------------------------------------------------------------------------- learning

def test_recovers_a_four_phase_task():
    X, Y, knots_t, knots_y = four_phase_task()
    est = GMMRegressor(4, random_state=0).fit(X, Y)
    assert est.converged_ and est.n_components_ == 4
    # one component per phase, centred on it, in time order
    np.testing.assert_allclose(est.means_[:, 0], (knots_t[:-1] + knots_t[1:]) / 2, atol=0.4)
    tq = np.linspace(0.5, 9.5, 200)
    truth = np.column_stack([np.interp(tq, knots_t, knots_y[:, j]) for j in range(2)])
    mean, cov = est.predict(tq[:, None], return_cov=True)
    rms = np.sqrt(((mean - truth) ** 2).mean(0))
    assert rms[0] < 0.012 and rms[1] < 0.5, rms  # 8 % of the 0.15 m lift, of the 6 N grip
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_bic_picks_the_true_number_of_components():
    rng = np.random.default_rng(1)
    centres = np.array([[0.0, 0.0, 5.0], [4.0, 3.0, -2.0], [8.0, -3.0, 1.0]])
    D = np.vstack([c + 0.3 * rng.normal(size=(150, 3)) for c in centres])
    est = GMMRegressor("bic", bic_range=(1, 6), random_state=0).fit(D[:, :1], D[:, 1:])
    assert est.n_components_ == 3
    np.testing.assert_array_equal(est.bic_candidates_, np.arange(1, 7))
    assert est.bic_[2] == est.bic_.min()
    np.testing.assert_allclose(np.sort(est.means_[:, 0]), centres[:, 0], atol=0.2)


def test_time_init_orders_components_in_time():
    X, Y, *_ = four_phase_task(seed=3)
    for k in (2, 3, 4, 6):
        est = GMMRegressor(k, random_state=0).fit(X, Y)
        assert np.all(np.diff(est.means_[:, 0]) > 0), (k, est.means_[:, 0])
    # a deterministic init: the same fit without a seed
    a, b = GMMRegressor(4).fit(X, Y), GMMRegressor(4).fit(X, Y)
    np.testing.assert_array_equal(a.means_, b.means_)


@pytest.mark.parametrize("init", ["kmeans", "random"])
def test_other_inits_are_seeded(init):
    X, Y, *_ = four_phase_task(n_demos=2, n=200)
    a = GMMRegressor(4, init=init, random_state=3).fit(X, Y)
    b = GMMRegressor(4, init=init, random_state=3).fit(X, Y)
    np.testing.assert_array_equal(a.means_, b.means_)


# ---------------------------------------------------------------------------- robustness

@pytest.mark.xdist_group("torch")  # one xdist worker imports torch (about 1.5 s)
def test_torch_path_equals_numpy_path():
    torch = pytest.importorskip("torch")
    w, mu, cov = random_mixture(11, K=4, D=7)
    est = GMMRegressor.from_mixture(w, mu, cov, n_features_in=1)
    X = np.random.default_rng(2).normal(scale=3, size=(3000, 1))
    mean, c = est.predict(X, return_cov=True)
    tm, tc = est.predict_torch(torch.as_tensor(X), return_cov=True)
    assert tm.dtype == torch.float64 and tm.shape == mean.shape and tc.shape == c.shape
    np.testing.assert_allclose(tm.numpy(), mean, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(tc.numpy(), c, rtol=1e-10, atol=1e-10)
    X2 = np.random.default_rng(3).normal(scale=2, size=(500, 2))
    m2, c2 = est.condition([2, 5], X2, return_cov=True)
    tm2, tc2 = est.predict_torch(X2, return_cov=True, input_indices=[2, 5], device="cpu")
    np.testing.assert_allclose(tm2.numpy(), m2, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(tc2.numpy(), c2, rtol=1e-10, atol=1e-10)
    t32 = est.predict_torch(X, dtype=torch.float32)
    assert t32.dtype == torch.float32
    np.testing.assert_allclose(t32.numpy(), mean, rtol=1e-3, atol=1e-3)


@pytest.mark.xdist_group("torch")  # one xdist worker imports torch (about 1.5 s)
def test_far_queries_fall_back_to_the_nearest_component():
    X, Y, *_ = four_phase_task()
    est = GMMRegressor(4, random_state=0).fit(X, Y)
    far = np.array([[-1e3], [1e3], [1e8], [-1e12], [5e150], [-1e300]])
    for predict in (lambda q: est.predict(q, return_cov=True),
                    lambda q: tuple(t.numpy() for t in est.predict_torch(q, return_cov=True))):
        mean, cov = predict(far)
        assert np.isfinite(mean).all() and np.isfinite(cov).all()
    mean, cov, h = est.condition([0], far, return_cov=True, return_responsibilities=True)
    assert np.isfinite(h).all()
    np.testing.assert_allclose(h.max(1), 1.0)  # one component takes a far query
    for i in range(len(far)):  # ... and GMR there is that component's conditional Gaussian
        k = int(h[i].argmax())
        one = GMMRegressor.from_mixture([1.0], est.means_[k:k + 1], est.covariances_[k:k + 1], 1)
        m1, c1 = one.predict(far[i:i + 1], return_cov=True)
        np.testing.assert_allclose(mean[i], m1[0], rtol=1e-9)
        np.testing.assert_allclose(cov[i], c1[0], rtol=1e-6, atol=1e-9)
    for q in far:  # single-query path too
        assert np.isfinite(est.predict(q[None])).all()
    steep = GMMRegressor.from_mixture([1.0], [[0.0, 0.0]], [[[1.0, 2.0], [2.0, 5.0]]], 1)
    with pytest.raises(DataError, match="so far from the data"):  # overflow is an error, not inf
        steep.predict(np.array([[1.7e308]]))


def test_save_and_load_round_trip(tmp_path):
    X, Y, *_ = four_phase_task(n_demos=2)
    est = GMMRegressor("bic", bic_range=(2, 5), reg_covar=1e-3, random_state=4).fit(X, Y)
    path = est.save(tmp_path / "gmm.npz")
    back = GMMRegressor.load(path)
    assert back.get_params() == est.get_params()
    assert (back.n_components_, back.n_features_in_, back.converged_) == (est.n_components_, 1, est.converged_)
    np.testing.assert_array_equal(back.bic_, est.bic_)
    q = np.linspace(0, 10, 50)[:, None]
    for a, b in zip(back.predict(q, return_cov=True), est.predict(q, return_cov=True)):
        np.testing.assert_array_equal(a, b)
    save_arrays(tmp_path / "other.npz", "trajectory", {"t_s": np.zeros(2)})
    with pytest.raises(FileFormatError, match="expected a 'gmm_regressor'"):
        GMMRegressor.load(tmp_path / "other.npz")


def test_one_dimensional_y_gives_one_dimensional_predictions():
    X, Y, *_ = four_phase_task(n_demos=2)
    est = GMMRegressor(4).fit(X, Y[:, 1])
    assert est.predict(X[:5]).shape == (5,) and est.predict(X[:1]).shape == (1,)
    assert est.predict(X[:5], return_cov=True)[1].shape == (5, 1, 1)


# -------------------------------------------------------------------------------- errors

@pytest.mark.parametrize("make,error,match", [
    (lambda X, Y: (np.where(np.arange(len(X))[:, None] == 3, np.nan, X), Y), ValueError, "NaN"),
    (lambda X, Y: (X, np.where(np.arange(len(Y))[:, None] == 5, np.inf, Y)), ValueError, "infinity"),
    (lambda X, Y: (X, Y[:-1]), ValueError, "inconsistent numbers of samples"),
    (lambda X, Y: (X[:3], Y[:3]), DataError, "n_components=4 > n_samples=3"),
])
def test_bad_fit_input_fails_clearly(make, error, match):
    X, Y, *_ = four_phase_task(n_demos=1, n=50)
    with pytest.raises(error, match=match):
        GMMRegressor(4).fit(*make(X, Y))


@pytest.mark.parametrize("params,match", [
    ({"n_components": 0}, "n_components=0, expected an int >= 1 or 'bic'"),
    ({"n_components": "many"}, "n_components='many'"),
    ({"init": "time-based"}, "init='time-based', expected one of"),
    ({"bic_range": (3, 2)}, "bic_range=\\(3, 2\\)"),
    ({"reg_covar": -1e-3}, "reg_covar=-0.001"),
])
def test_bad_parameters_fail_at_fit(params, match):
    X, Y, *_ = four_phase_task(n_demos=1, n=50)
    with pytest.raises(ConfigError, match=match):
        GMMRegressor(**params).fit(X, Y)


@pytest.mark.xdist_group("torch")  # one xdist worker imports torch (about 1.5 s)
def test_bad_predict_input_fails_clearly():
    X, Y, *_ = four_phase_task(n_demos=1, n=100)
    est = GMMRegressor(4).fit(X, Y)
    with pytest.raises(ValueError, match="X has 2 features, but GMMRegressor is expecting 1 features"):
        est.predict(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN"):
        est.predict(np.array([[np.nan]]))
    with pytest.raises(DataError, match=r"expected shape \(n >= 1, 2\)"):
        est.condition([0, 1], np.zeros((3, 1)))
    with pytest.raises(DataError, match="input_indices=\\[0, 1, 2\\]"):
        est.condition([0, 1, 2], np.zeros((3, 3)))  # nothing left to predict
    with pytest.raises(DataError, match="input_indices=\\[7\\]"):
        est.condition([7], np.zeros((3, 1)))
    with pytest.raises(DataError, match="non-finite"):
        est.predict_torch(np.array([[np.inf]]))


def test_importing_learners_imports_neither_torch_nor_scikit_learn_until_a_mixture_is_used():
    """Registering the learners stays fast (scikit-learn alone takes about a second to import, scipy.special a
    third of one); the mixture regressor brings scikit-learn in on first use."""
    code = ("import sys, learners\n"
            "early = {'torch', 'sklearn', 'scipy.special'} & set(sys.modules)\n"
            "assert not early, f'imported too early: {early}'\n"
            "from learners import GMMRegressor\n"
            "assert 'sklearn' in sys.modules and 'torch' not in sys.modules\n"
            "print('ok', GMMRegressor.__module__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "ok learners.gmr" in out.stdout, out.stderr


def test_solve_lower_solves_each_triangular_factor_of_a_stack():
    """The per-component triangular solve behind conditioning and the time-based start (scipy < 1.16, the
    newest on Python 3.10, has no stacked ``solve_triangular``): ``L⁻¹B`` and ``L⁻ᵀB`` per component,
    with a shared right-hand side broadcast over the stack."""
    from learners.gmr import solve_lower

    rng = np.random.default_rng(0)
    A = rng.standard_normal((3, 5, 5))
    L = np.linalg.cholesky(A @ np.swapaxes(A, 1, 2) + 5 * np.eye(5))
    B = rng.standard_normal((3, 5, 2))
    np.testing.assert_allclose(solve_lower(L, B), np.linalg.solve(L, B), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solve_lower(L, B, trans="T"), np.linalg.solve(np.swapaxes(L, 1, 2), B),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solve_lower(L, np.eye(5)), np.linalg.inv(L), rtol=1e-12, atol=1e-12)
