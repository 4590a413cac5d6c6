"""The per-step terms of laws/inertia.py's eq. (6), (10) and (11): readable numpy functions and compiled twins.

Readable (``fast=False``): :func:`tracking_terms` (the signals of eq. 6 and the regressor Y) and
:func:`paper_torque` (eq. 10); ``GradientInertiaLaw.update`` (eq. 11) is in laws/inertia.py. Compiled (numba,
no fastmath; ``fast=True``, the per-step path): :func:`tracking_compiled` (the generated model's ``Y``
compiled as it is), :func:`paper_torque_compiled`, :func:`gradient_step` (eq. 11 with σ-modification, dead
zone, the composite term and the projection). tests/test_law_fastpath.py holds the twins equal to rounding.
Pure functions on arrays and dt; the compiled code is cached beside this file (``__pycache__``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from gcs_estimator.model import euler_lagrange

_Y = njit(cache=True)(euler_lagrange.Y)


@dataclass(frozen=True)
class TrackingTerms:
    eta_err: np.ndarray       # η̃ = η_d − η, rad
    eta_dot_err: np.ndarray   # η̃̇, rad/s
    u: np.ndarray             # η̈_d + Λ η̃̇, rad/s²
    v: np.ndarray             # η̇_d + Λ η̃, rad/s
    s: np.ndarray             # η̃̇ + Λ η̃, rad/s
    y: np.ndarray             # Y(η, u, v, η̇), (3×3), N m per kg m²


def tracking_terms(gains, eta, eta_dot, eta_d, eta_dot_d, eta_ddot_d) -> TrackingTerms:
    """The signals of eq. (6) and the regressor Y(η, u, v, w = η̇)."""
    eta = np.asarray(eta, dtype=float)
    eta_dot = np.asarray(eta_dot, dtype=float)
    lam = gains.lam_1_s
    e = np.asarray(eta_d, dtype=float) - eta
    de = np.asarray(eta_dot_d, dtype=float) - eta_dot
    u = np.asarray(eta_ddot_d, dtype=float) + lam * de
    v = np.asarray(eta_dot_d, dtype=float) + lam * e
    return TrackingTerms(e, de, u, v, de + lam * e, euler_lagrange.Y(eta, u, v, eta_dot))


def paper_torque(gains, terms: TrackingTerms, p_hat) -> np.ndarray:
    """τ_η = Kp η̃ + Kd η̃̇ + Y p̂  (eq. 10), N m in (ψ, θ, φ)."""
    return (np.asarray(gains.kp_n_m_per_rad) * terms.eta_err
            + np.asarray(gains.kd_n_m_s_per_rad) * terms.eta_dot_err
            + terms.y @ np.asarray(p_hat, dtype=float))


@njit(cache=True)
def tracking_compiled(eta, eta_dot, eta_d, eta_dot_d, eta_ddot_d, lam, out, y) -> None:
    """:func:`tracking_terms` into `out` (5, 3) = rows (η̃, η̃̇, u, v, s) and `y` (3, 3) = Y, from η, η̇, the
    reference (η_d, η̇_d, η̈_d) and Λ (3,)."""
    for i in range(3):
        e = eta_d[i] - eta[i]
        de = eta_dot_d[i] - eta_dot[i]
        out[0, i], out[1, i] = e, de
        out[2, i] = eta_ddot_d[i] + lam[i] * de
        out[3, i] = eta_dot_d[i] + lam[i] * e
        out[4, i] = de + lam[i] * e
    y[:, :] = _Y(eta, out[2], out[3], eta_dot)


@njit(cache=True)
def paper_torque_compiled(gains, terms, y, p_hat, out) -> None:
    """τ_η = Kp η̃ + Kd η̃̇ + Y p̂ (eq. 10) into `out` (3,); gains = rows (Kp, Kd), terms = rows (η̃, η̃̇, ...)."""
    for i in range(3):
        out[i] = (gains[0, i] * terms[0, i] + gains[1, i] * terms[1, i]
                  + (y[i, 0] * p_hat[0] + y[i, 1] * p_hat[1] + y[i, 2] * p_hat[2]))


@njit(cache=True)
def gradient_step(vec, s_in, y, yf, tau_f, masks, scal) -> None:
    """One Euler step of eq. (11), p̂ ← clip(p̂ + dt Proj(ṗ)) in vec[0]. vec (6, 3) = rows (p̂, p̂₀, Γ, Γ_f,
    lower, upper); s, Y of eq. (6); Y_f, τ_f of the filtered regressor; masks (2, 3) = rows (rows of Yᵀ s, rows
    of the composite term); scal = (σ, dead zone, composite on (1/0), dt)."""
    p_hat, p0, gamma, gamma_f, lo, hi = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5]
    rows, m = masks[0], masks[1]
    sigma, dead, use_f, dt = scal[0], scal[1], scal[2], scal[3]
    s = np.zeros(3)
    for j in range(3):
        if rows[j]:
            s[j] = s_in[j]
    p_dot = np.zeros(3)
    if math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) >= dead:
        for a in range(3):
            p_dot[a] += gamma[a] * (y[0, a] * s[0] + y[1, a] * s[1] + y[2, a] * s[2])
    if sigma > 0.0:
        for a in range(3):
            p_dot[a] -= sigma * (p_hat[a] - p0[a])
    if use_f != 0.0:
        r = np.zeros(3)
        for j in range(3):
            if m[j]:
                r[j] = tau_f[j] - (yf[j, 0] * p_hat[0] + yf[j, 1] * p_hat[1] + yf[j, 2] * p_hat[2])
        for a in range(3):
            acc = 0.0
            for j in range(3):
                if m[j]:
                    acc += yf[j, a] * r[j]
            p_dot[a] += gamma_f[a] * acc
    for a in range(3):
        d = p_dot[a]
        if (p_hat[a] <= lo[a] and d < 0.0) or (p_hat[a] >= hi[a] and d > 0.0):
            d = 0.0
        p_hat[a] = min(max(p_hat[a] + dt * d, lo[a]), hi[a])
