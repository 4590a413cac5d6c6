"""Filtered regressor for the rotational model (5) that needs no angular acceleration η̈.

Model (5): M(η, p) η̈ + C(η, η̇, p) η̇ = τ_η, linear in p = (Ixx, Iyy, Izz). Because Ṁ = C + Cᵀ for
the Christoffel C of :mod:`gcs_estimator.model` (tested in tests/test_law_inertia.py),

    M η̈ + C η̇ = d/dt(M η̇) − Ṁ η̇ + C η̇ = d/dt(M η̇) − Cᵀ η̇.

Filter both sides with H(s) = a / (s + a). For the derivative term H(s)·s = a (1 − H(s)), so with
z_k = M(η, e_k) η̇ (column k of ∂(M η̇)/∂p) and c_k = C(η, η̇, e_k)ᵀ η̇:

    Y_f[:, k] = a (z_k − H z_k) − H c_k,      τ_f = H τ_η,      Y_f p = τ_f

exactly for constant p, up to the filters' initial-condition transient (which decays as e^{−a t}).
M(η, e_k) = W_kᵀ W_k (W_k = row k of W_η), so z_k = W_kᵀ ω_k with ω = W_η η̇: Z = W_ηᵀ diag(ω).

Discretization (sample period dt, ZOH-matched): H is y_k = α y_{k−1} + (1 − α) x_k, α = e^{−a dt}.
Then H applied to the backward difference (z_k − z_{k−1})/dt equals a_d (z_k − H z_k) with
a_d = (1 − α)/(α dt) (≈ a), an exact discrete identity, so the derivative is never formed. The
right-hand side of the integrated model over [t_{k−1}, t_k] is the interval mean of τ + Cᵀη̇; it is
taken as the trapezoid (x_k + x_{k−1})/2 (the applied motor thrusts are continuous, so this is
second-order accurate), keeping both sides aligned to the same half-sample.

Fast path (default, ``FilteredRegressor(..., fast=True)``): the same recursion on plain floats, with
Z and Cc in closed form from one set of sines/cosines (:func:`bases_fast`). Cc needs no Christoffel
symbols: since Σ_j C_ji η̇_j = ½ η̇ᵀ (∂M/∂η_i) η̇ and η̇ᵀ M(p) η̇ = Σ_k p_k ω_k²,
Cc[i, k] = ω_k ∂ω_k/∂η_i (ψ does not enter W_η: row 0 is zero; ∂ω_1/∂φ = ω_2, ∂ω_2/∂φ = −ω_1).
``fast=False`` runs the reference (generated-model) path; tests/test_law_fastpath.py checks the two agree.

Pure class; no I/O.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from gcs_estimator.model import C as _C
from gcs_estimator.model import W_eta as _W_eta

__all__ = ["FilteredRegressor", "momentum_basis", "coriolis_transpose_basis", "bases_fast"]

_E = np.eye(3)


def momentum_basis(eta, eta_dot) -> np.ndarray:
    """Z (3×3) with Z p = M(η, p) η̇: column k is M(η, e_k) η̇ = W_kᵀ ω_k."""
    w = _W_eta(eta)
    omega = w @ np.asarray(eta_dot, dtype=float)
    return w.T * omega[None, :]


def coriolis_transpose_basis(eta, eta_dot) -> np.ndarray:
    """Cc (3×3) with Cc p = C(η, η̇, p)ᵀ η̇: column k is C(η, η̇, e_k)ᵀ η̇."""
    ed = np.asarray(eta_dot, dtype=float)
    return np.column_stack([_C(eta, ed, _E[k]).T @ ed for k in range(3)])


def bases_fast(eta, eta_dot) -> tuple[list[float], list[float]]:
    """(Z, Cc) of :func:`momentum_basis` / :func:`coriolis_transpose_basis` as row-major lists of 9
    floats, in closed form (see the module docstring). Not another W_η: Z = W_ηᵀ diag(ω) and Cc written
    out entry by entry from one set of sines/cosines, checked against the generated W_eta and C
    (tests/test_law_fastpath.py)."""
    z, c = _bases(float(eta[1]), float(eta[2]), float(eta_dot[0]), float(eta_dot[1]), float(eta_dot[2]))
    return list(z), list(c)


@njit(cache=True)
def _bases(theta, phi, psi_d, theta_d, phi_d):
    """:func:`bases_fast` compiled, as two 9-tuples."""
    st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
    ctsp, ctcp = ct * sp, ct * cp
    w0 = -st * psi_d + phi_d
    w1 = ctsp * psi_d + cp * theta_d
    w2 = ctcp * psi_d - sp * theta_d
    w12 = w1 * w2
    stpd = st * psi_d
    z = (-st * w0, ctsp * w1, ctcp * w2,
         0.0, cp * w1, -sp * w2,
         w0, 0.0, 0.0)
    c = (0.0, 0.0, 0.0,
         -ct * psi_d * w0, -sp * stpd * w1, -cp * stpd * w2,
         0.0, w12, -w12)
    return z, c


@njit(cache=True)
def _recursion(st, eta, eta_dot, tau, k, yf, tf) -> None:
    """One step of the fast recursion in place on `st` (33: H z (9), H ½(c + c₋) (9), H ½(τ + τ₋) (3),
    c₋ (9), τ₋ (3)); `k` = (α, β, β/2, a_d). Y_f into `yf` (3, 3), τ_f into `tf` (3,)."""
    alpha, beta, hb, a_d = k
    z, c = _bases(eta[1], eta[2], eta_dot[0], eta_dot[1], eta_dot[2])
    for i in range(9):
        zf = alpha * st[i] + beta * z[i]
        gf = alpha * st[9 + i] + hb * (c[i] + st[21 + i])
        st[i], st[9 + i], st[21 + i] = zf, gf, c[i]
        yf[i // 3, i % 3] = a_d * (z[i] - zf) - gf
    for i in range(3):
        tf[i] = st[18 + i] = alpha * st[18 + i] + hb * (tau[i] + st[30 + i])
        st[30 + i] = tau[i]


class FilteredRegressor:
    """Streams (η, η̇, τ_η) samples into (Y_f, τ_f) with Y_f p = τ_f.

    ``y_f`` / ``tau_f`` are new arrays each step; ``y_f_list`` (row-major 9) / ``tau_f_list`` (3) give them
    as plain floats for callers that compute on floats."""

    def __init__(self, bandwidth_rad_s: float, fast: bool = True) -> None:
        if not (math.isfinite(bandwidth_rad_s) and bandwidth_rad_s > 0.0):
            raise ValueError(f"bandwidth_rad_s = {bandwidth_rad_s!r} must be finite and > 0")
        self.bandwidth_rad_s = float(bandwidth_rad_s)
        self.fast = bool(fast)
        self.reset()

    def reset(self) -> None:
        self._zf = None          # H z   (3×3)
        self._gf = None          # H ½(c_k + c_{k−1})  (3×3)
        self._tf = None          # H ½(τ_k + τ_{k−1})  (3,)
        self._c_prev = None
        self._t_prev = None
        self.y_f = np.zeros((3, 3))
        self.tau_f = np.zeros(3)
        self.age_s = 0.0         # time since the first sample (transient decays as e^{−a·age})
        self._dt_key = None      # (dt, alpha, beta·½, a_d) of the last dt (constant in practice)

    @property
    def y_f_list(self) -> list[float]:
        """Y_f as plain floats, row-major 9."""
        return self.y_f.ravel().tolist()

    @property
    def tau_f_list(self) -> list[float]:
        """τ_f as plain floats (3)."""
        return self.tau_f.tolist()

    def update(self, eta, eta_dot, tau_eta_n_m, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Add the sample at t_k; return (Y_f (3×3), τ_f (3,)) at t_k."""
        if self.fast:
            return self._update_fast(eta, eta_dot, tau_eta_n_m, dt_s)
        z = momentum_basis(eta, eta_dot)
        c = coriolis_transpose_basis(eta, eta_dot)
        tau = np.asarray(tau_eta_n_m, dtype=float).reshape(3)
        if self._zf is None:
            # Start as if the past were constant at this sample: a(z − Hz) = 0, Hc = c, Hτ = τ.
            self._zf, self._gf, self._tf = z.copy(), c.copy(), tau.copy()
            self._c_prev, self._t_prev = c, tau
            self.y_f = -self._gf.copy()
            self.tau_f = self._tf.copy()
            return self.y_f, self.tau_f
        a = self.bandwidth_rad_s
        alpha = math.exp(-a * dt_s)
        beta = 1.0 - alpha
        a_d = beta / (alpha * dt_s)
        self._zf = alpha * self._zf + beta * z
        self._gf = alpha * self._gf + beta * 0.5 * (c + self._c_prev)
        self._tf = alpha * self._tf + beta * 0.5 * (tau + self._t_prev)
        self._c_prev, self._t_prev = c, tau
        self.y_f = a_d * (z - self._zf) - self._gf
        self.tau_f = self._tf.copy()
        self.age_s += dt_s
        return self.y_f, self.tau_f

    def _update_fast(self, eta, eta_dot, tau_eta_n_m, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`update` on plain floats, compiled (same recursion, same operation order)."""
        tau = np.asarray(tau_eta_n_m, dtype=float)
        if tau.shape != (3,):
            raise ValueError(f"tau_eta_n_m must hold 3 values, got {tau.size}")
        if self._zf is None:
            z, c = bases_fast(eta, eta_dot)
            self._zf = np.concatenate([z, c, tau, c, tau])     # the state of _recursion
            self.y_f = -np.array(c).reshape(3, 3)
            self.tau_f = tau.copy()
            return self.y_f, self.tau_f
        key = self._dt_key
        if key is None or key[0] != dt_s:
            alpha = math.exp(-self.bandwidth_rad_s * dt_s)
            beta = 1.0 - alpha
            key = self._dt_key = (dt_s, (alpha, beta, beta * 0.5, beta / (alpha * dt_s)))
        self.y_f, self.tau_f = yf, tf = np.empty((3, 3)), np.empty(3)
        _recursion(self._zf, np.asarray(eta, dtype=float), np.asarray(eta_dot, dtype=float), tau, key[1], yf, tf)
        self.age_s += dt_s
        return self.y_f, self.tau_f
