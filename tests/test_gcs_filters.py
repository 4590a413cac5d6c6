"""gcs_estimator.estimation.filters against a truth generated here (no sim_vehicle).

Truth: the paper's eq. (22) pitch excitation (10°, 0.5 Hz) at 250 Hz plus a roll sine, a yaw
crossing ±π, and an altitude sine; telemetry = truth + seeded white noise with the
configured std, through the contract's frames (gyro = W_η η̇, accel = specific force).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_estimator.estimation import frames as fr
from gcs_estimator.link import telemetry as tm
from gcs_estimator.config.service import FilterConfig, load_service_config
from gcs_estimator.estimation.filters import (AttitudeFilter, KinematicFilter, StateFilters, VerticalFilter,
                                   _design)

CFG = load_service_config("configs/service.toml").filters
DT = 1.0 / 250.0


def _truth(duration_s=20.0):
    t = np.arange(0.0, duration_s, DT)
    w, a = math.pi, math.radians(10.0)                     # eq. (22): ω_t = π rad/s, C1 = 10°
    wr, ar = 2 * math.pi * 0.3, math.radians(5.0)
    eta = np.column_stack([math.pi - 0.2 + 0.05 * t,         # ψ crosses +π at t = 4 s
                           a * np.sin(w * t), ar * np.sin(wr * t)])
    eta_dot = np.column_stack([np.full_like(t, 0.05), a * w * np.cos(w * t),
                               ar * wr * np.cos(wr * t)])
    eta_ddot = np.column_stack([np.zeros_like(t), -a * w * w * np.sin(w * t),
                                -ar * wr * wr * np.sin(wr * t)])
    wz, az_amp = 2 * math.pi * 0.2, 0.3
    z = np.column_stack([1.0 + az_amp * np.sin(wz * t), az_amp * wz * np.cos(wz * t),
                         -az_amp * wz * wz * np.sin(wz * t)])       # z_up, vz_up, az_up
    return t, eta, eta_dot, eta_ddot, z


def _telemetry(t, eta, eta_dot, z, cfg: FilterConfig, seed=0):
    """Sample rows in the telemetry layout, noisy as configured."""
    rng = np.random.default_rng(seed)
    n = t.size
    s = np.zeros((n, tm.SAMPLE_SIZE))
    s[:, tm.T_S] = t
    s[:, tm.DT_S] = DT
    s[0, tm.RESTART] = 1.0
    rpy = eta[:, ::-1] + rng.normal(0, cfg.attitude_noise_rad, (n, 3))
    s[:, tm.RPY_RAD] = fr.wrap_pi(rpy)                          # MAVLink yaw is wrapped
    for k in range(n):
        s[k, tm.GYRO_FRD_RAD_S] = fr.omega_from_eta_dot(eta[k], eta_dot[k])
        a_ned = np.array([0.0, 0.0, -z[k, 2]])
        s[k, tm.ACCEL_FRD_M_S2] = fr.rotation_ned_from_frd(eta[k]).T @ (a_ned - [0, 0, fr.G_M_S2])
    s[:, tm.GYRO_FRD_RAD_S] += rng.normal(0, cfg.gyro_noise_rad_s, (n, 3))
    s[:, tm.ACCEL_FRD_M_S2] += rng.normal(0, cfg.accel_noise_m_s2, (n, 3))
    s[:, tm.POS_NED_M.start + 2] = -z[:, 0] + rng.normal(0, cfg.position_noise_m, n)
    s[:, tm.VEL_NED_M_S.start + 2] = -z[:, 1] + rng.normal(0, cfg.velocity_noise_m_s, n)
    return s


def _rms(e):
    return float(np.sqrt(np.mean(np.square(e), axis=0)).max())


def _run(filters: StateFilters, samples):
    n = samples.shape[0]
    out_eta, out_rate, out_acc, out_z = (np.zeros((n, 3)) for _ in range(4))
    for k in range(n):
        filters.update(samples[k])
        out_eta[k], out_rate[k] = filters.eta_rad, filters.eta_dot_rad_s
        out_acc[k], out_z[k] = filters.eta_ddot_rad_s2, filters.vertical_state
    return out_eta, out_rate, out_acc, out_z


def test_filtered_state_beats_raw_telemetry():
    # GIVEN the eq. (22) pitch sine with configured noise, WHEN filtered
    t, eta, eta_dot, eta_ddot, z = _truth()
    s = _telemetry(t, eta, eta_dot, z, CFG)
    est_eta, est_rate, est_acc, est_z = _run(StateFilters(CFG, DT), s)
    raw_eta = s[:, tm.RPY_RAD][:, ::-1]
    raw_rate = np.array([fr.eta_dot_from_omega(raw_eta[k], s[k, tm.GYRO_FRD_RAD_S])
                         for k in range(t.size)])
    keep = slice(250, None)                                      # after a 1 s start-up
    err = lambda est, truth: (est - truth)[keep]
    ang_raw = _rms(fr.wrap_pi(err(raw_eta, eta)))
    ang_f = _rms(err(est_eta, eta))                              # unwrapped: no wrap needed
    rate_raw, rate_f = _rms(err(raw_rate, eta_dot)), _rms(err(est_rate, eta_dot))
    z_raw = _rms(err(-s[:, tm.POS_NED_M.start + 2], z[:, 0]))
    vz_raw = _rms(err(-s[:, tm.VEL_NED_M_S.start + 2], z[:, 1]))
    z_f, vz_f = _rms(err(est_z[:, 0], z[:, 0])), _rms(err(est_z[:, 1], z[:, 1]))
    # THEN the filters beat the raw telemetry. Margins: the angle is mostly integrated gyro
    # (measured ~10x better); the rate can only average a few gyro samples before lag costs
    # more than noise (measured ~0.65x); altitude/velocity lean on the accelerometer.
    assert ang_f < 0.3 * ang_raw, (ang_f, ang_raw)
    assert rate_f < 0.85 * rate_raw, (rate_f, rate_raw)
    assert z_f < 0.3 * z_raw, (z_f, z_raw)
    assert vz_f < 0.5 * vz_raw, (vz_f, vz_raw)
    # η̈ has no direct measurement: it tracks the 1.7 rad/s² pitch acceleration to ~10 %
    assert _rms(err(est_acc, eta_ddot)) < 0.15 * math.radians(10) * math.pi ** 2
    # ψ stays continuous across ±π (the innovation is wrapped, not the state)
    assert np.max(np.abs(np.diff(est_eta[:, 0]))) < 0.01 and est_eta[-1, 0] > math.pi


@pytest.mark.parametrize("fuse_accel", [True, False])
def test_compiled_state_step_equals_filter_by_filter_step(fuse_accel):
    # GIVEN the same data with dt jitter and a restart mid-run, WHEN run through StateFilters' compiled step
    # (fast=True: _fuse, both filters and the bias loop in one call) and filter by filter (fast=False)
    # THEN the states and the gyro-bias estimates agree to round-off (the same arithmetic, the same gains)
    cfg = FilterConfig(fuse_accel=fuse_accel)
    t, eta, eta_dot, _, z = _truth(4.0)
    s = _telemetry(t, eta, eta_dot, z, cfg, seed=5)
    s[1::7, tm.DT_S] = 1.08 * DT
    s[500, tm.RESTART] = 1.0
    s[:, tm.GYRO_FRD_RAD_S] += (0.01, -0.02, 0.015)              # a bias for the loop to find
    fast, ref = StateFilters(cfg, DT, fast=True), StateFilters(cfg, DT, fast=False)
    for a, b in zip(_run(fast, s), _run(ref, s)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast.gyro_bias_eta, ref.gyro_bias_eta, rtol=1e-9, atol=1e-15)
    assert np.abs(fast.gyro_bias_eta).max() > 1e-3              # the bias loop moved
    bad = s[10].copy()
    bad[tm.RPY_RAD.start + 1] = math.pi / 2                      # θ = 90°: W_η singular
    with pytest.raises(ValueError):
        fast.update(bad)


def test_steady_state_path_equals_filterpy_path():
    # GIVEN the same data, WHEN run through filterpy's KalmanFilter (started at the
    # steady-state covariance) and through the lean steady-state path THEN the two agree to
    # round-off: at constant dt they are the same filter
    t, eta, eta_dot, _, z = _truth(4.0)
    s = _telemetry(t, eta, eta_dot, z, CFG, seed=3)
    lean = _run(StateFilters(CFG, DT, steady_state=True), s)
    ref = _run(StateFilters(CFG, DT, steady_state=False), s)
    for a, b in zip(lean, ref):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_riccati_gain_is_the_limit_of_filterpy_iterations():
    # GIVEN filterpy iterating its own covariance from a vague prior THEN it converges to the
    # DARE solution the steady-state path uses
    f = KinematicFilter(1, (0, 1), (0.002, 0.003), 10.0, DT)
    g = f.gain(DT)
    kf = _design(DT, 10.0, (0, 1), np.array([0.002, 0.003]))
    kf.P = np.eye(3) * 10.0
    for _ in range(3000):
        kf.predict()
        kf.update(np.zeros(2))
    np.testing.assert_allclose(kf.P, g.P_post, rtol=1e-8)
    np.testing.assert_allclose(kf.K, g.K_T.T, rtol=1e-8)
    assert f.P.shape == (1, 3, 3)


def test_frequency_response_matches_simulation_and_lag_is_small():
    # GIVEN noise-free measurements of a 0.5 Hz sine WHEN filtered THEN the steady output's
    # amplitude/phase equal frequency_response() (fit after the transient)
    att = AttitudeFilter(CFG, DT)
    fhz, w = 0.5, math.pi
    t = np.arange(0.0, 20.0, DT)
    z = np.zeros((3, 2))
    est = np.zeros((t.size, 3))
    for k, tk in enumerate(t):
        z[:, 0], z[:, 1] = math.sin(w * tk), w * math.cos(w * tk)
        att.update(z, DT)
        est[k] = att.x[1]
    keep = t > 10.0
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep])])
    truth_basis = [(1.0, 0.0), (0.0, w), (-w * w, 0.0)]     # sin, derivative, 2nd derivative
    g = att.frequency_response(fhz)
    for i in range(3):
        c, *_ = np.linalg.lstsq(basis, est[keep, i], rcond=None)
        est_c = complex(c[0], c[1])     # a sin ωt + b cos ωt = Im[(a + j b) e^{jωt}]
        tr = complex(*truth_basis[i])
        np.testing.assert_allclose(est_c / tr, g[i], rtol=1e-5)
    lag = att.lag_s(fhz)
    # THEN (the figures the adaptive laws care about, default tuning, 250 Hz): angle and
    # rate lag well under 1 ms, η̈ about 9 ms
    assert abs(lag[0]) < 1e-4 and abs(lag[1]) < 1e-4, lag
    assert 0.0 < lag[2] < 0.015, lag
    vert = VerticalFilter(CFG, DT)
    assert np.all(np.abs(vert.lag_s(0.2)[:2]) < 1e-3)


def test_restart_flag_reinitialises_and_bad_dt_rejected():
    f = StateFilters(CFG, DT)
    s = np.zeros(tm.SAMPLE_SIZE)
    s[tm.RESTART] = 1.0
    s[tm.RPY_RAD] = [0.1, 0.2, 0.3]
    s[tm.POS_NED_M.start + 2] = -4.0
    s[tm.ACCEL_FRD_M_S2] = fr.rotation_ned_from_frd([0.3, 0.2, 0.1]).T @ [0, 0, -fr.G_M_S2]
    f.update(s)
    np.testing.assert_allclose(f.eta_rad, [0.3, 0.2, 0.1])
    assert f.vertical_state[0] == pytest.approx(4.0)
    assert f.vertical_state[2] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError):
        f.attitude.update(np.zeros((3, 2)), 0.0)
    with pytest.raises(ValueError):
        KinematicFilter(1, (0,), (0.0,), 1.0, DT)


def test_jittered_dt_costs_a_bounded_number_of_riccati_solves(monkeypatch):
    """GIVEN the attitude filter fed 10⁴ steps whose dt jitters uniformly ±10 % around 4 ms (µs timestamps,
    as a real vehicle's are)
    THEN at most 50 discrete Riccati equations are solved (dt bins of 0.5 %: ~40), not one per distinct µs
    (~800 with a per-µs cache), and the state stays close to a filter run with exact gains."""
    import gcs_estimator.estimation.filters as filters_mod
    calls = [0]
    real = filters_mod.solve_discrete_are

    def counting(*a, **k):
        calls[0] += 1
        return real(*a, **k)

    monkeypatch.setattr(filters_mod, "solve_discrete_are", counting)
    f = AttitudeFilter(CFG, 0.004)
    rng = np.random.default_rng(3)
    f.update(np.zeros((3, 2)), 0.004)
    t = 0.0
    for _ in range(10_000):
        dt = round(0.004 * (1.0 + rng.uniform(-0.1, 0.1)), 6)
        t += dt
        f.update(np.array([[0.1 * math.sin(t), 0.1 * math.cos(t)]] * 3), dt)
    print(f"\nRiccati solves for 10^4 jittered steps: {calls[0]}")
    assert calls[0] <= 50
    assert abs(f.eta_rad[1] - 0.1 * math.sin(t)) < 0.01


def test_gyro_bias_is_estimated_and_removed_from_eta_dot():
    """GIVEN a gyro biased by (p, q, r) = (0.01, 0.02, −0.01) rad/s (noise as shipped), the vehicle pitching
    0.1 rad at 2 rad/s, ATTITUDE angles unbiased
    WHEN 40 s of samples are filtered
    THEN the bias estimate (in η̇: ψ̇, θ̇, φ̇) is within 1e-3 rad/s of (−0.01, 0.02, 0.01) and η̇ is unbiased:
    the mean θ̇ error over the last 10 s is below 1e-3 rad/s (it was the full 0.02 without the estimate)."""
    f = StateFilters(CFG, 0.004)
    rng = np.random.default_rng(0)
    s = np.zeros(tm.SAMPLE_SIZE)
    s[tm.RESTART], s[tm.DT_S], s[14] = 1.0, 0.004, -9.81
    err = []
    for k in range(10_000):
        t = k * 0.004
        s[3:6] = np.array([0.0, 0.1 * math.sin(2 * t), 0.0]) + rng.normal(0, 0.002, 3)
        s[9:12] = np.array([0.01, 0.2 * math.cos(2 * t) + 0.02, -0.01]) + rng.normal(0, 0.003, 3)
        f.update(s)
        s[tm.RESTART] = 0.0
        if t >= 30.0:
            err.append(f.eta_dot_rad_s[1] - 0.2 * math.cos(2 * t))
    print(f"\nbias estimate (ψ̇, θ̇, φ̇) {np.round(f.gyro_bias_eta, 5)}; mean θ̇ error {np.mean(err):+.2e} rad/s")
    np.testing.assert_allclose(f.gyro_bias_eta, (-0.01, 0.02, 0.01), atol=1e-3)
    assert abs(np.mean(err)) < 1e-3
