"""Excitation measure and validity flags (gcs_estimator/laws/excitation.py).

The closed-loop identifiability checks (pitch-only → only Iyy valid, roll-only → only Ixx, rig
multi-sine → all three) are in tests/test_law_inertia.py; here the monitor is checked on synthetic
linear-regression data where the truth about the covariance is known.
"""
import math

import numpy as np
import pytest

from gcs_estimator.laws.excitation import ExcitationConfig, ExcitationMonitor


def _feed(mon, y_of_k, noise_std, n, rng, dt=0.004, ar=0.0):
    e_prev = 0.0
    for k in range(n):
        y = y_of_k(k)
        e = ar * e_prev + math.sqrt(1 - ar * ar) * rng.normal(0.0, noise_std, y.shape[0])
        e_prev = e
        mon.update(y, e, dt)


def test_unexcited_column_is_invalid_and_excited_ones_valid():
    """GIVEN rows exciting only parameter 1 (a pitch-only-like regressor, others ~1e-6 noise)
    WHEN 2000 samples are added THEN only parameter 1 is valid and the min eigenvalue is ~0."""
    rng = np.random.default_rng(0)
    mon = ExcitationMonitor(ExcitationConfig(rel_std_threshold=0.01))
    p = np.array([0.02, 0.02, 0.04])
    _feed(mon, lambda k: np.array([[1e-6 * rng.normal(), math.sin(0.02 * k) + 1.0, 1e-6 * rng.normal()]]),
          1e-4, 2000, rng)
    assert mon.valid(p).tolist() == [False, True, False]
    assert mon.min_eigenvalue() < 1e-6 * np.linalg.eigvalsh(mon.information_matrix())[-1]


def test_relative_std_is_calibrated_for_white_residuals():
    """GIVEN 200 independent seeded regressions p̂ = LS estimate with white noise
    THEN the monitor's std matches the empirical spread of p̂ within 20 % (sampling of 200 runs: ~10 %)."""
    p = np.array([0.02, 0.03, 0.05])
    est, stds = [], []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        mon = ExcitationMonitor(ExcitationConfig(residual_window_s=1e6))
        ys, ts = [], []
        for k in range(300):
            y = rng.normal(size=(2, 3))
            tau = y @ p + rng.normal(0.0, 1e-3, 2)
            ys.append(y)
            ts.append(tau)
        y_all, t_all = np.vstack(ys), np.concatenate(ts)
        p_ls = np.linalg.lstsq(y_all, t_all, rcond=None)[0]
        for y, tau in zip(ys, ts):
            mon.update(y, tau - y @ p_ls, 0.004)
        est.append(p_ls)
        stds.append(mon.std())
    ratio = np.std(est, axis=0) / np.mean(stds, axis=0)
    np.testing.assert_allclose(ratio, 1.0, atol=0.2)


def test_correlated_residuals_inflate_the_std():
    """GIVEN AR(1) residuals with ρ = 0.9 (long-run variance 19× the variance)
    THEN the correlation inflation κ is close to (1 + ρ)/(1 − ρ) = 19 (within 30 %), and 1 for white."""
    rng = np.random.default_rng(1)
    white = ExcitationMonitor(ExcitationConfig(residual_window_s=100.0))
    _feed(white, lambda k: np.ones((1, 3)), 1.0, 20000, rng)
    assert white.correlation_inflation() == pytest.approx(1.0, abs=0.15)
    corr = ExcitationMonitor(ExcitationConfig(residual_window_s=100.0))
    _feed(corr, lambda k: np.ones((1, 3)), 1.0, 20000, rng, ar=0.9)
    assert corr.correlation_inflation() == pytest.approx(19.0, rel=0.3)


def test_forgetting_window_forgets_old_excitation():
    """GIVEN excitation of parameter 0, then 10 window lengths of excitation of parameter 1 only
    THEN the windowed information of parameter 0 has decayed below 1e-4 of its peak."""
    mon = ExcitationMonitor(ExcitationConfig(window_s=1.0))
    for _ in range(500):
        mon.update(np.array([[1.0, 0.0, 0.0]]), [0.0], 0.004)
    peak = mon.information_matrix()[0, 0]
    for _ in range(2500):
        mon.update(np.array([[0.0, 1.0, 0.0]]), [0.0], 0.004)
    assert mon.information_matrix()[0, 0] < 1e-4 * peak


def test_nothing_is_valid_before_min_samples_or_with_bad_config():
    """GIVEN fewer than min_samples THEN nothing is valid; GIVEN a bad threshold THEN ValueError."""
    mon = ExcitationMonitor(ExcitationConfig(min_samples=10))
    for _ in range(5):
        mon.update(np.eye(3), np.zeros(3), 0.004)
    assert not mon.valid([1.0, 1.0, 1.0]).any()
    with pytest.raises(ValueError):
        ExcitationConfig(rel_std_threshold=0.0)
    with pytest.raises(ValueError):
        ExcitationConfig(window_s=-1.0)
