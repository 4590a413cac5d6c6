"""Euler-rate and torque maps between the paper's η-coordinates and the body frame (paper eqs. 3–4).

η = (ψ, θ, φ) yaw, pitch, roll (ZYX, rad); ω = (p, q, r) body FRD rad/s; ω = W_η η̇ with
W_η = [[-sθ, 0, 1], [cθ sφ, cφ, 0], [cθ cφ, -sφ, 0]] (eq. 4 corrected), det W_η = −cθ.
Generalized torques are τ_η = W_ηᵀ τ_b (virtual work: τ_ηᵀ η̇ = τ_bᵀ ω).

The inverse maps divide by cθ and raise ``ValueError`` within ``COS_THETA_MIN`` of gimbal lock
(θ = ±90°), where η-coordinates cannot represent the motion. All functions accept (..., 3) arrays.
"""
from __future__ import annotations

import numpy as np

COS_THETA_MIN = 1e-3  # |cos θ| below this (|θ| > 89.94°) is treated as gimbal lock: 1/cθ amplifies noise > 1000x

__all__ = [
    "COS_THETA_MIN",
    "omega_from_eta_dot",
    "eta_dot_from_omega",
    "tau_eta_from_tau_body",
    "tau_body_from_tau_eta",
]


def _angles(eta):
    eta = np.asarray(eta, dtype=float)
    if eta.shape[-1:] != (3,):
        raise ValueError(f"eta must have shape (..., 3) = (psi, theta, phi), got {eta.shape}")
    return np.sin(eta[..., 1]), np.cos(eta[..., 1]), np.sin(eta[..., 2]), np.cos(eta[..., 2])


def _vec(x, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (..., 3), got {x.shape}")
    return x


def _check_gimbal(ct, eta) -> None:
    if np.any(np.abs(ct) < COS_THETA_MIN):
        theta_deg = np.degrees(np.asarray(eta, dtype=float)[..., 1])
        raise ValueError(
            f"pitch theta = {np.max(np.abs(theta_deg)):.4f} deg is within gimbal lock "
            f"(|cos theta| < {COS_THETA_MIN}); W_eta is singular there"
        )


def omega_from_eta_dot(eta, eta_dot_rad_s) -> np.ndarray:
    """ω = W_η η̇ (body rates p, q, r in rad/s)."""
    st, ct, sp, cp = _angles(eta)
    d = _vec(eta_dot_rad_s, "eta_dot_rad_s")
    psi_d, theta_d, phi_d = d[..., 0], d[..., 1], d[..., 2]
    return np.stack(
        [-st * psi_d + phi_d, ct * sp * psi_d + cp * theta_d, ct * cp * psi_d - sp * theta_d], axis=-1
    )


def eta_dot_from_omega(eta, omega_b_rad_s) -> np.ndarray:
    """η̇ = W_η⁻¹ ω; raises ValueError near θ = ±90°."""
    st, ct, sp, cp = _angles(eta)
    _check_gimbal(ct, eta)
    w = _vec(omega_b_rad_s, "omega_b_rad_s")
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    psi_d = (sp * q + cp * r) / ct
    return np.stack([psi_d, cp * q - sp * r, p + st * psi_d], axis=-1)


def tau_eta_from_tau_body(eta, tau_b_n_m) -> np.ndarray:
    """τ_η = W_ηᵀ τ_b (N m)."""
    st, ct, sp, cp = _angles(eta)
    t = _vec(tau_b_n_m, "tau_b_n_m")
    tx, ty, tz = t[..., 0], t[..., 1], t[..., 2]
    return np.stack([-st * tx + ct * sp * ty + ct * cp * tz, cp * ty - sp * tz, tx], axis=-1)


def tau_body_from_tau_eta(eta, tau_eta_n_m) -> np.ndarray:
    """τ_b = W_η⁻ᵀ τ_η (N m); raises ValueError near θ = ±90°."""
    st, ct, sp, cp = _angles(eta)
    _check_gimbal(ct, eta)
    t = _vec(tau_eta_n_m, "tau_eta_n_m")
    t_psi, t_theta, t_phi = t[..., 0], t[..., 1], t[..., 2]
    # (W_η⁻¹)ᵀ: W_η⁻¹ rows are [0, sφ/cθ, cφ/cθ], [0, cφ, −sφ], [1, sθ sφ/cθ, sθ cφ/cθ].
    k = (t_psi + st * t_phi) / ct
    return np.stack([t_phi, sp * k + cp * t_theta, cp * k - sp * t_theta], axis=-1)
