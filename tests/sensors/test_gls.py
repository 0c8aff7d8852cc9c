"""GLSForceEstimator: eq. 1 of Lin et al., its covariance, shrinkage, files and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from forcelfd.errors import DataError, FileFormatError
from forcelfd.io import save_arrays
from sensors import GLSForceEstimator
from sensors.gls import compensate_lag, ledoit_wolf_correlation


def linear_gaussian(n, P=24, d=3, seed=0, corr=0.0):
    """Frames of ``h = a + B f + e`` with known a, B and noise covariance (optionally correlated)."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(20, 200, P)
    B = rng.normal(0, 2.0, (P, d))
    sd = rng.uniform(0.3, 1.5, P)
    C = (1 - corr) * np.eye(P) + corr * np.ones((P, P))
    Sigma = C * np.outer(sd, sd)
    F = np.column_stack([rng.uniform(0, 8, n), rng.uniform(-2, 2, (n, d - 1))])
    E = rng.multivariate_normal(np.zeros(P), Sigma, n)
    return a, B, Sigma, F, a + F @ B.T + E


def test_recovers_known_linear_gaussian_model():
    a, B, Sigma, F, H = linear_gaussian(20000)
    est = GLSForceEstimator().fit(H, F)
    # least-squares standard errors of B are about sd / (sqrt(n) * std(f)): allow 5 of them
    se = np.sqrt(np.diag(Sigma))[:, None] / (np.sqrt(len(F)) * F.std(axis=0))
    assert np.all(np.abs(est.B_ - B) < 5 * se)
    assert np.allclose(est.Sigma_, np.diag(Sigma), rtol=0.05)
    assert np.allclose(est.a_, a, atol=0.1)
    info = B.T @ np.diag(1 / np.diag(Sigma)) @ B
    ref = np.linalg.inv(info)
    assert np.allclose(est.cov_, ref, rtol=0.05, atol=0.02 * ref.diagonal().max())
    # eq. 1 literally, for one frame
    h = H[0]
    W = np.diag(1 / est.Sigma_)
    f_eq1 = np.linalg.solve(est.B_.T @ W @ est.B_, est.B_.T @ W @ (h - est.a_))
    assert np.allclose(est.predict(h[None])[0], f_eq1)


@pytest.mark.parametrize("sigma, corr", [("diag", 0.0), ("full", 0.5)])
def test_covariance_matches_empirical_error_covariance(sigma, corr):
    _, _, _, F, H = linear_gaussian(6000, corr=corr, seed=1)
    est = GLSForceEstimator(sigma=sigma).fit(H, F)
    _, _, _, F_test, H_test = linear_gaussian(20000, corr=corr, seed=1)   # same model, new frames
    F_test, H_test = F_test[6000:], H_test[6000:]
    pred, cov = est.predict(H_test, return_cov=True)
    err = pred - F_test
    assert cov.shape == (len(F_test), 3, 3)
    emp = np.cov(err, rowvar=False)
    assert np.allclose(np.diag(emp), np.diag(cov[0]), rtol=0.1)
    assert np.allclose(emp, cov[0], atol=0.1 * np.max(np.diag(emp)))


def test_full_sigma_beats_diag_under_correlated_noise():
    _, _, _, F, H = linear_gaussian(8000, corr=0.6, seed=2)
    diag = GLSForceEstimator(sigma="diag").fit(H[:4000], F[:4000])
    full = GLSForceEstimator(sigma="full").fit(H[:4000], F[:4000])
    assert -full.score(H[4000:], F[4000:]) < 0.8 * -diag.score(H[4000:], F[4000:])


def test_full_sigma_with_shrinkage_handles_more_values_than_frames():
    _, _, _, F, H = linear_gaussian(60, P=120, seed=3)
    est = GLSForceEstimator(sigma="full", shrinkage="auto").fit(H, F)
    assert 0 < est.shrinkage_ <= 1
    assert np.all(np.linalg.eigvalsh(est.Sigma_) > 0)
    assert np.all(np.isfinite(est.predict(H)))
    fixed = GLSForceEstimator(sigma="full", shrinkage=0.3).fit(H, F)
    assert fixed.shrinkage_ == 0.3


def test_fewer_frames_than_unknowns_with_full_sigma_is_a_clear_error():
    _, _, _, F, H = linear_gaussian(60, P=120, seed=3)
    with pytest.raises(DataError, match="more frames than unknowns"):
        GLSForceEstimator(sigma="full", shrinkage=0.0).fit(H, F)


def test_ledoit_wolf_matches_sklearn():
    from sklearn.covariance import ledoit_wolf

    Z = np.random.default_rng(4).standard_normal((50, 80)) @ np.diag(np.linspace(0.5, 2, 80))
    C, lam = ledoit_wolf_correlation(Z)
    C_ref, lam_ref = ledoit_wolf(Z, assume_centered=True)
    assert lam == pytest.approx(lam_ref)
    assert np.allclose(C, C_ref / np.mean(np.diag(C_ref)))


@pytest.mark.parametrize("H, F, match", [
    (np.zeros((0, 10)), np.zeros((0, 3)), "empty calibration set"),
    (np.ones((20, 10)), np.ones((19, 3)), "20 frames but F has 19"),
    (np.ones((20, 10)), np.ones(20), "2-D array"),
    (np.full((20, 10), np.nan), np.ones((20, 3)), "non-finite"),
    (np.ones((4, 10)), np.ones((4, 3)), "need at least 5"),
])
def test_bad_calibration_input_is_a_clear_error(H, F, match):
    with pytest.raises(DataError, match=match):
        GLSForceEstimator().fit(H, F)


def test_degenerate_calibration_forces_are_refused():
    rng = np.random.default_rng(5)
    F = np.column_stack([rng.uniform(0, 8, 50), np.zeros(50), rng.uniform(-1, 1, 50)])   # no shear x
    with pytest.raises(DataError, match="span only 2 of 3 axes"):
        GLSForceEstimator().fit(rng.normal(size=(50, 12)), F)


def test_bad_parameters_and_unfitted_use_fail_clearly():
    with pytest.raises(DataError, match="sigma must be"):
        GLSForceEstimator(sigma="tridiag").fit(np.ones((9, 4)), np.ones((9, 3)))
    with pytest.raises(DataError, match="shrinkage must be"):
        GLSForceEstimator(sigma="full", shrinkage=1.5).fit(np.ones((9, 4)), np.ones((9, 3)))
    with pytest.raises(DataError, match="not fitted"):
        GLSForceEstimator().predict(np.ones((1, 4)))


def test_predict_checks_shape_and_passes_invalid_rows_as_nan():
    _, _, _, F, H = linear_gaussian(500, seed=6)
    est = GLSForceEstimator().fit(H, F)
    with pytest.raises(DataError, match=r"shape \(n, 24\)"):
        est.predict(H[:, :10])
    H2 = H[:5].copy()
    H2[2] = np.nan
    out = est.predict(H2)
    assert np.all(np.isnan(out[2])) and np.all(np.isfinite(np.delete(out, 2, axis=0)))


def test_save_load_round_trip_and_foreign_file(tmp_path):
    _, _, _, F, H = linear_gaussian(400, seed=7)
    est = GLSForceEstimator(sigma="full", lag_tau_s=0.2).fit(H, F)
    path = est.save(tmp_path / "m.npz", extras={"cells": np.arange(5)}, meta={"finger": "index"})
    back, extras, meta = GLSForceEstimator.load_with_extras(path)
    assert np.array_equal(back.predict(H), est.predict(H))
    assert back.sigma == "full" and back.lag_tau_s == 0.2
    assert np.array_equal(extras["cells"], np.arange(5)) and meta == {"finger": "index"}
    save_arrays(tmp_path / "other.npz", "trajectory", {"x": np.zeros(3)})
    with pytest.raises(FileFormatError, match="expected a 'gls_estimator'"):
        GLSForceEstimator.load(tmp_path / "other.npz")


def test_from_model_matches_fit_on_exact_model():
    a, B, Sigma, F, H = linear_gaussian(300, seed=8)
    oracle = GLSForceEstimator.from_model(a, B, Sigma)
    h = a + np.array([4.0, 1.0, -1.0]) @ B.T
    assert np.allclose(oracle.predict(h[None])[0], [4.0, 1.0, -1.0])
    with pytest.raises(DataError, match="do not fit together"):
        GLSForceEstimator.from_model(a, B[:-1], Sigma)


def test_lag_compensation_inverts_a_first_order_lag():
    fps, tau = 30.0, 0.2
    t = np.arange(0, 6, 1 / fps)
    f = np.column_stack([4 + 3 * np.sin(2 * np.pi * 0.4 * t), np.zeros_like(t), np.zeros_like(t)])
    # exact first-order lag of the sinusoid (steady state): gain 1/sqrt(1+(w tau)^2), phase -atan(w tau)
    w = 2 * np.pi * 0.4
    lagged = f.copy()
    lagged[:, 0] = 4 + 3 / np.hypot(1, w * tau) * np.sin(w * t - np.arctan(w * tau))
    comp, factor = compensate_lag(t, lagged, tau, 0.3)
    inner = slice(10, -10)
    before = np.sqrt(np.mean((lagged[inner, 0] - f[inner, 0]) ** 2))
    after = np.sqrt(np.mean((comp[inner, 0] - f[inner, 0]) ** 2))
    assert after < 0.2 * before
    assert np.all(factor[inner] > 1)       # differentiating costs variance
    *_, F_cal, H_cal = linear_gaussian(200, seed=9)
    est = GLSForceEstimator(lag_tau_s=tau, lag_window_s=0.3).fit(H_cal, F_cal)
    H_t = est.a_ + lagged @ est.B_.T
    assert np.allclose(est.predict(H_t, t_s=t)[inner], comp[inner])
    assert np.allclose(est.predict(H_t)[inner], lagged[inner])      # no times, no compensation
