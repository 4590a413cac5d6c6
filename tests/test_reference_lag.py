"""The batch reference's motor model for commanded outputs (sweeplab/reference_lag.py): the recorded commands
replayed at the identifier's spin-up and spin-down lags give the torques the service's own pieces give — the
motor model (laws/motor_response.py), the allocation, W_ηᵀ and the regressor's filter (laws/filtered_regressor.py)
— and the fit on them recovers a rigid body's inertia at the right lags, not at a symmetric given one."""
from __future__ import annotations

import math

import numpy as np

from gcs_estimator.control.mixer import Airframe, FastMixer
from gcs_estimator.laws.filtered_regressor import FilteredRegressor
from gcs_estimator.laws.inertia import tau_eta_from_motor_thrusts_fast
from gcs_estimator.laws.motor_response import MotorResponse
from sweeplab.reference_lag import LagReference

CURVE = (0.0, 0.35, 0.65)
MIX = FastMixer(Airframe(0.25, 6.0, 0.016))
DT = 0.004


def _commands(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    base = 0.45 + 0.15 * np.sin(2 * math.pi * np.outer(t, [0.7, 1.3, 0.9, 1.7]) + rng.uniform(0, 6, 4))
    return np.clip(base + 0.02 * rng.standard_normal((n, 4)), 0.0, 1.0)


def test_replayed_torques_are_the_service_pieces_at_the_given_lags():
    """GIVEN 2 s of recorded commands, attitudes and a 10 V/12 V battery scale WHEN replayed at 20 / 30 ms
    THEN each step's filtered τ_η equals MotorResponse → allocation → W_ηᵀ → FilteredRegressor's τ_f."""
    n = 500
    cmds = _commands(n)
    eta = np.c_[np.zeros(n), 0.1 * np.sin(np.arange(n) * 0.01), 0.2 * np.cos(np.arange(n) * 0.013)]
    lag = LagReference(6.0, CURVE, MIX.allocation_rows, 10.0, 3)
    motors = MotorResponse(6.0, CURVE, [0.020], down_time_constants_s=[0.030])
    reg = FilteredRegressor(10.0)
    expected = []
    for k in range(n):
        lag.record(cmds[k], (10.0 / 12.0) ** 2, eta[k, 1], eta[k, 2], DT)
        f = motors.update(cmds[k], DT, (10.0 / 12.0) ** 2)[0]
        reg.update(eta[k], np.zeros(3), tau_eta_from_motor_thrusts_fast(eta[k], f, MIX.allocation_rows), DT)
        expected.append(reg.tau_f.copy())
    np.testing.assert_allclose(lag.filtered_torques(0.020, 0.030), np.array(expected), rtol=1e-12, atol=1e-15)


def test_the_fit_recovers_the_inertia_at_the_right_lags_only():
    """GIVEN rows whose right side is exactly y · p for the torques at 20 / 30 ms (the held inertia's part as the
    offset) WHEN solved at those lags THEN p to 1e-9; at the symmetric 20 ms a ground station is told, off."""
    n = 3000
    cmds = _commands(n, seed=3)
    first = LagReference(6.0, CURVE, MIX.allocation_rows, 10.0, 2)
    for k in range(n):
        first.record(cmds[k], 1.0, 0.0, 0.0, DT)
    tf = first.filtered_torques(0.020, 0.030)
    p = np.array([0.021, 0.034])
    rng = np.random.default_rng(1)
    lag = LagReference(6.0, CURVE, MIX.allocation_rows, 10.0, 2)
    for k in range(n):
        lag.record(cmds[k], 1.0, 0.0, 0.0, DT)
        if k >= 200:
            for axis in (1, 2):                  # regressors that follow the torque, as Y_f does
                y = 0.2 * rng.standard_normal(2) * np.abs(tf[k, axis]) / p
                y[axis - 1] = tf[k, axis] / p[axis - 1]
                lag.add_row(y, axis, float(tf[k, axis] - y @ p))
    np.testing.assert_allclose(lag.solve(0.020, 0.030), p, rtol=1e-9)
    off = np.abs(lag.solve(0.020, 0.020) / p - 1.0).max()
    assert off > 1e-3, off
