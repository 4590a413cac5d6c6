"""The inertia identifier of commanded outputs (gcs_estimator/laws/inertia_commanded.py, lag_fit.py,
lag_profile.py) on a synthetic rotating multirotor whose truth is known exactly.

The body: I ω̇ + ω × I ω = τ_b(f) − D ω + w_b (rotation only), four contract-layout rotors whose speed
(√thrust) lags its command 20 ms up / 30 ms down behind the ArduPilot thrust curve F(x) = 0.35 x + 0.65 x²,
flown by a PD on a three-axis multi-sine; integrated with RK4 at 1 kHz, the rotor lag exactly. The
identifier sees only what a ground station would: the attitude η, η̇ (exact here) and the commanded x.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_estimator.control.mixer import Airframe, FastMixer
from gcs_estimator.laws.inertia import ALL_ROWS, PITCH_ROWS, IdentifierConfig
from gcs_estimator.laws.inertia_commanded import CommandedInertiaIdentifier, MotorModel
from gcs_estimator.laws.lag_profile import LagGrid, best_lag
from gcs_estimator.laws.motor_response import MotorResponse, commands_for_fractions
from gcs_estimator.laws.projection import inertia_box_around
from gcs_estimator.model.rotations import eta_dot_from_omega, omega_from_eta_dot

I_TRUE = np.array([0.020, 0.025, 0.040])
D_TRUE = np.array([0.030, 0.030, 0.020])
W_TRUE = np.array([0.004, -0.003, 0.001])
CURVE = (0.0, 0.35, 0.65)
UP, DOWN = 0.020, 0.030
AF = Airframe(0.25, 6.0, 0.016)
MIX = FastMixer(AF)
DT = 0.004
SUB = 4


def fly(duration_s: float, peaks_deg=(15.0, 8.0, 10.0), seed: int = 0):
    """Yield (η, η̇, commands reported, learn) per 4 ms sample of the synthetic flight."""
    rng = np.random.default_rng(seed)
    alloc = np.array(MIX.allocation_rows)
    eta, omega = np.zeros(3), np.zeros(3)
    f0 = 2.5
    speed = np.full(4, math.sqrt(f0 / AF.max_thrust_per_motor_n))
    x = commands_for_fractions(np.full(4, f0 / 6.0), CURVE)
    freqs = np.array([[0.31, 0.83], [0.47, 1.13], [0.23, 0.71]])          # Hz per (ψ, θ, φ)
    phase = rng.uniform(0, 2 * math.pi, (3, 2))
    kp, kd = np.array([1.2, 1.0, 1.0]), np.array([0.12, 0.1, 0.1])
    for k in range(int(duration_s / DT)):
        t = k * DT
        w = 2 * math.pi * freqs
        ref = np.radians(peaks_deg) * 0.5 * np.sum(np.sin(w * t + phase), axis=1)
        dref = np.radians(peaks_deg) * 0.5 * np.sum(w * np.cos(w * t + phase), axis=1)
        eta_dot = eta_dot_from_omega(eta, omega)
        yield eta.copy(), eta_dot, x.copy(), t > 2.0
        tau_eta = kp * (ref - eta) + kd * (dref - eta_dot)
        f, _ = MIX.mix(tau_eta, 4 * f0, eta)
        x = commands_for_fractions(np.array(f) / 6.0, CURVE)
        target = np.sqrt(CURVE[1] * x + CURVE[2] * x * x)
        for _ in range(SUB):               # the rotor speed: exact first-order lag, faster up than down
            h = DT / SUB
            a = np.where(target > speed, math.exp(-h / UP), math.exp(-h / DOWN))
            s0, speed = speed, target + (speed - target) * a
            eta, omega = _rk4(eta, omega, 0.5 * (s0 + speed), h, alloc)


def _rk4(eta, omega, speed, h, alloc):
    thrust = 6.0 * speed * speed
    tau_b = alloc[1:4] @ thrust

    def deriv(e, o):
        od = (tau_b - D_TRUE * o + W_TRUE - np.cross(o, I_TRUE * o)) / I_TRUE
        return eta_dot_from_omega(e, o), od
    k1 = deriv(eta, omega)
    k2 = deriv(eta + 0.5 * h * k1[0], omega + 0.5 * h * k1[1])
    k3 = deriv(eta + 0.5 * h * k2[0], omega + 0.5 * h * k2[1])
    k4 = deriv(eta + h * k3[0], omega + h * k3[1])
    return (eta + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            omega + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))


def identifier(rows=ALL_ROWS, fit_lag=True, up=0.012, down=None):
    guess = (0.03, 0.03, 0.05)
    motor = MotorModel(6.0, CURVE, tuple(map(tuple, MIX.allocation_rows)), up, fit_lag, down)
    return CommandedInertiaIdentifier(IdentifierConfig(rows=rows), motor, guess, inertia_box_around(guess, 5.0))


def run(ident, duration_s, **kw):
    for eta, eta_dot, cmd, learn in fly(duration_s, **kw):
        ident.update(eta, eta_dot, (cmd, 1.0, np.zeros(3)), DT, learn)
    ident.solve()
    return ident


def test_identifies_inertia_damping_and_an_asymmetric_motor_lag_from_commands_alone():
    """GIVEN 18 s of three-axis excitation and a spin-up lag told as 12 ms (it is 20 ms, 30 ms down)
    WHEN identified from the commands alone THEN each inertia is within 0.3 % and flagged valid, the lag
    within 5 % both ways (the search's, then a fit on it alone: ``retargets`` ≥ 1), the damping within 5 %,
    and the constant torque (split between the constant and the thrust-proportional columns, which a
    steady total thrust cannot tell apart) within 5 % of its largest component."""
    ident = run(identifier(), 20.0)
    assert np.abs(ident.p_hat / I_TRUE - 1.0).max() < 0.003, ident.p_hat
    assert ident.valid().all() and np.all(ident.std_kg_m2 / I_TRUE < 0.01)
    assert ident.tau_up_s == pytest.approx(UP, rel=0.05) and ident.tau_down_s == pytest.approx(DOWN, rel=0.05)
    assert not ident.tau_at_bound and ident.retargets >= 1
    assert ident.damping_n_m_s_rad == pytest.approx(D_TRUE, rel=0.05)
    total = ident.torque_n_m[:2] - ident.thrust_offset_m * 4 * 2.5
    assert np.abs(total - W_TRUE[:2]).max() < 0.05 * np.abs(W_TRUE).max() + 2e-4


def test_a_given_lag_is_used_as_is_and_a_wrong_one_biases():
    """GIVEN ``motor_lag = "given"``: the right lag gives the inertia within 0.3 %; a symmetric 12 ms one
    (the spin-up figure a ground station is often told) leaves errors over 0.5 % — why it is identified."""
    right = run(identifier(fit_lag=False, up=UP, down=DOWN), 12.0)
    assert np.abs(right.p_hat / I_TRUE - 1.0).max() < 0.003
    assert right.tau_up_s == UP and right.tau_down_s == DOWN
    wrong = run(identifier(fit_lag=False, up=0.012), 12.0)
    assert np.abs(wrong.p_hat / I_TRUE - 1.0).max() > 0.005


def test_the_fit_on_the_found_lag_learns_from_every_row_since_the_start():
    """GIVEN the identified lag (the search finds it after some seconds; a fit on it alone starts then)
    WHEN the flight ends THEN that fit holds as many rows as the search — the samples before it started,
    replayed from the identifier's input log (laws/commanded_columns.py) — and its θ is what a fit on that
    lag fed live from the first sample gives (``motor_lag = "given"`` at the same lag), to round-off."""
    found = run(identifier(), 20.0)
    assert found.retargets >= 1 and found.fit is not found._search
    assert found.fit.samples == found._search.samples
    live = run(identifier(fit_lag=False, up=found.fit.grid.tau_up_s[0], down=found.fit.grid.tau_down_s[0]), 20.0)
    assert live.fit.samples == found.fit.samples
    nominal = found.config.residual_std_n_m
    np.testing.assert_allclose(found.fit.solve(nominal).theta, live.fit.solve(nominal).theta, rtol=1e-9, atol=1e-12)


def test_pitch_only_rows_leave_the_unexcited_inertias_invalid():
    """GIVEN only the θ row fitted and a pitch-only excitation THEN Iyy is within 0.5 % and valid; Ixx and
    Izz, which the motion does not determine (wherever the fit leaves them), are flagged invalid."""
    ident = run(identifier(rows=PITCH_ROWS), 14.0, peaks_deg=(0.0, 10.0, 0.0))
    assert ident.p_hat[1] == pytest.approx(I_TRUE[1], rel=0.005)
    assert ident.valid().tolist() == [False, True, False]


def test_best_lag_finds_the_lag_of_a_lagged_signal_and_flags_a_bound():
    """GIVEN a measured 2·lag(u) of a random staircase u (20 ms up, 30 ms down) as the one parameter column
    and 2·lag_k(u) of every grid candidate as the right sides WHEN profiled THEN (τ_u, τ_d) within 3 %; a
    lag beyond the grid (300 ms) is "at a bound"."""
    rng = np.random.default_rng(1)
    u = np.repeat(rng.uniform(0.2, 0.8, 400), 5)
    for (up, down), at_bound in (((0.02, 0.03), False), ((0.3, 0.3), True)):
        true = MotorResponse(1.0, (0.0, 1.0, 0.0), [up], n_motors=1, down_time_constants_s=[down])
        grid = LagGrid.identified()
        cand = MotorResponse(1.0, (0.0, 1.0, 0.0), grid.tau_up_s, n_motors=1, down_time_constants_s=grid.tau_down_s)
        rows = []
        for v in u:
            c = cand.update([v], DT)[:, 0]
            y = true.update([v], DT)[0, 0]
            rows.append(np.concatenate([[2.0 * y], 2.0 * c]))      # θ · (the measured 2 lag(u)) = 2 lag_k(u)
        z = np.array(rows)[50:]
        choice = best_lag(z.T @ z, np.array([0]), 1, grid)
        assert choice.at_bound is at_bound
        if not at_bound:
            assert choice.tau_up_s == pytest.approx(up, rel=0.03)
            assert choice.tau_down_s == pytest.approx(down, rel=0.03)
