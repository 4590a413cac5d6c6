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

Pure class; no I/O.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_estimator.model import C as _C
from gcs_estimator.model import W_eta as _W_eta

__all__ = ["FilteredRegressor", "momentum_basis", "coriolis_transpose_basis"]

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


class FilteredRegressor:
    """Streams (η, η̇, τ_η) samples into (Y_f, τ_f) with Y_f p = τ_f."""

    def __init__(self, bandwidth_rad_s: float) -> None:
        if not (math.isfinite(bandwidth_rad_s) and bandwidth_rad_s > 0.0):
            raise ValueError(f"bandwidth_rad_s = {bandwidth_rad_s!r} must be finite and > 0")
        self.bandwidth_rad_s = float(bandwidth_rad_s)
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

    def update(self, eta, eta_dot, tau_eta_n_m, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Add the sample at t_k; return (Y_f (3×3), τ_f (3,)) at t_k."""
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
