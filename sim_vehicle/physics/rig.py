"""The educational rig: a stand that holds world x and yaw, leaving roll, pitch, y and z free.

The rig is modelled with real constraint forces (d'Alembert / Lagrange multipliers), not by
zeroing states:

* **x held**: the rig pushes along world x with f_x = -m * a_x,free, so ẍ = 0.
* **yaw held**: the rig applies a body torque τ_c = λ · W_η⁻ᵀ e_ψ. Its generalized force on
  η = (ψ, θ, φ) is W_ηᵀ τ_c = (λ, 0, 0): it does work only on ψ, never on pitch or roll.
  With a = W_η⁻ᵀ e_ψ = (0, sφ/cθ, cφ/cθ) (the first row of W_η⁻¹, since ψ̇ = a·ω),
  ψ̈ = a·ω̇ + ȧ·ω and ω̇ = ω̇_free + λ I⁻¹ a, so ψ̈ = 0 gives

      λ = -(a·ω̇_free + ȧ·ω) / (aᵀ I⁻¹ a),     ȧ·ω = θ̇ (φ̇ / cθ + ψ̇ tθ).

  aᵀ I⁻¹ a = (sφ²/Iyy + cφ²/Izz)/cθ² > 0, so λ exists away from θ = ±90° (gimbal lock of the
  ZYX angles — the rig cannot reach it in practice).

After every integrator step :func:`project_list` removes the numerical drift: x back to the
held value, ẋ = 0, yaw back by a world-z rotation (leaves roll and pitch untouched), and the
ψ̇ component of ω removed in the inertia metric (the minimum-kinetic-energy correction, i.e.
what a constraint impulse along a would do).

The attitude terms are written with the rotation matrix elements R31 = -sθ, R32 = cθ sφ,
R33 = cθ cφ so no trigonometric calls are needed in the integrator's inner loop.
Pure functions on floats (the physics inner loop) plus a numpy-facing :func:`constraint_wrench`.
The integrator (integrator.py) applies :func:`constrain_derivative` at every RK4 stage and
:func:`project_list` after every step.
"""

from __future__ import annotations

import math

import numpy as np

from sim_vehicle.physics.motors import motor_torques_matrix
from sim_vehicle.physics.rigid_body import MOTORS, OMEGA, QUAT, rigid_body_omega_dot

EDUCATIONAL = "educational"
FREE = "free"

# cos²θ below which the yaw lock is declared singular (|θ| within ~0.06° of 90°).
_MIN_COS2_PITCH = 1e-6


class RigSingularError(ValueError):
    """The educational rig reached pitch ±90°, where holding yaw is undefined (gimbal lock)."""


def singular_error(c2: float) -> RigSingularError:
    """The error for cos²θ = c2 below _MIN_COS2_PITCH (yaw_lambda and the fused path raise it)."""
    return RigSingularError(f"educational rig: pitch reached ±90° (cos²θ = {c2:.3g}); "
                            "the yaw lock is singular there")


def yaw_lambda(r3, omega, omega_dot_free, iyy: float, izz: float) -> tuple[float, float, float]:
    """Return (λ, a2, a3): the yaw-constraint multiplier and the non-zero entries of a.

    `r3` = (R31, R32, R33), the third row of R; `omega` = (p, q, r); `omega_dot_free` = ω̇ of
    the free body. The constraint torque in body FRD is λ·(0, a2, a3); the corrected ω̇ is
    ω̇_free + λ·(0, a2/Iyy, a3/Izz).
    """
    r31, r32, r33 = r3
    p, q, r = omega
    _, dq_free, dr_free = omega_dot_free
    c2 = r32 * r32 + r33 * r33          # cos²θ
    if c2 < _MIN_COS2_PITCH:
        raise singular_error(c2)
    cth = math.sqrt(c2)
    a2 = r32 / c2                       # sφ / cθ
    a3 = r33 / c2                       # cφ / cθ
    sth = -r31
    psi_dot = a2 * q + a3 * r
    theta_dot = (r33 * q - r32 * r) / cth     # cφ q - sφ r
    phi_dot = p + sth * psi_dot               # p + (q sφ + r cφ) tθ
    adot_w = theta_dot * (phi_dot / cth + psi_dot * sth / cth)
    lam = -(a2 * dq_free + a3 * dr_free + adot_w) / (a2 * a2 / iyy + a3 * a3 / izz)
    return lam, a2, a3


def constrain_derivative(y, k: tuple, iyy: float, izz: float) -> tuple:
    """The free-body derivative `k` of y = (p, v, q, ω) (rigid_body.derivative) with the rig's
    constraint forces added: ẍ = 0 (world x force) and ψ̈ = 0 (yaw torque λ a)."""
    w, x, y_, z = y[6], y[7], y[8], y[9]
    n = 1.0 / (w * w + x * x + y_ * y_ + z * z)
    r31 = 2.0 * (x * z - w * y_) * n
    r32 = 2.0 * (y_ * z + w * x) * n
    r33 = (w * w - x * x - y_ * y_ + z * z) * n
    lam, a2, a3 = yaw_lambda((r31, r32, r33), y[10:13], k[10:13], iyy, izz)
    return k[:3] + (0.0,) + k[4:11] + (k[11] + lam * a2 / iyy, k[12] + lam * a3 / izz)


def project_list(s: list, x_hold_m: float, psi_hold_rad: float,
                 iyy: float, izz: float) -> None:
    """In place on a 17-float state list: x = x_hold, ẋ = 0, ψ = ψ_hold, ψ̇ = 0."""
    s[0] = x_hold_m
    s[3] = 0.0
    w, x, y, z = s[6], s[7], s[8], s[9]
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    d = psi - psi_hold_rad
    if d != 0.0:
        # q <- q_z(-d) ⊗ q : rotate about world z, which changes only ψ of the ZYX angles.
        c = math.cos(0.5 * d)
        sn = -math.sin(0.5 * d)
        s[6], s[7], s[8], s[9] = (c * w - sn * z, c * x - sn * y, c * y + sn * x, c * z + sn * w)
        w, x, y, z = s[6], s[7], s[8], s[9]
    r32 = 2.0 * (y * z + w * x)
    r33 = w * w - x * x - y * y + z * z
    c2 = r32 * r32 + r33 * r33
    a2 = r32 / c2
    a3 = r33 / c2
    psi_dot = a2 * s[11] + a3 * s[12]
    if psi_dot != 0.0:
        k = psi_dot / (a2 * a2 / iyy + a3 * a3 / izz)
        s[11] -= k * a2 / iyy
        s[12] -= k * a3 / izz


def constraint_wrench(state: np.ndarray, params, mass_kg: float,
                      wind_torque_b_n_m=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """The rig's constraint wrench at `state`: (force_ned_n (3), torque_b_n_m (3)).

    Uses the applied motor thrusts in the state, the wind torque, and the free-flight
    dynamics; the force is along world x only and the torque does work on ψ only.
    Ground contact is not included (see specific_force.specific_force_b).
    """
    s = np.asarray(state, dtype=float)
    w, x, y, z = s[QUAT]
    n = 1.0 / (w * w + x * x + y * y + z * z)
    r13 = 2.0 * (x * z + w * y) * n
    r31 = 2.0 * (x * z - w * y) * n
    r32 = 2.0 * (y * z + w * x) * n
    r33 = (w * w - x * x - y * y + z * z) * n
    wrench = motor_torques_matrix(params) @ s[MOTORS]
    thrust = wrench[0]
    tau = wrench[1:] + np.asarray(wind_torque_b_n_m, dtype=float)
    omega = s[OMEGA]
    dw = rigid_body_omega_dot(omega, tau, params.inertia_kg_m2)
    ixx, iyy, izz = params.inertia_kg_m2
    lam, a2, a3 = yaw_lambda((r31, r32, r33), omega, dw, iyy, izz)
    # a_x,free = -T r13 / m, so the rig's x force is +T r13 (mass cancels).
    # (mass_kg is accepted for symmetry with the other wrench functions; it cancels here.)
    force = np.array([thrust * r13, 0.0, 0.0])
    return force, np.array([0.0, lam * a2, lam * a3])


def is_educational(rig_mode: str) -> bool:
    """True for the educational rig, False for free flight; anything else raises ValueError."""
    if rig_mode == EDUCATIONAL:
        return True
    if rig_mode == FREE:
        return False
    raise ValueError(f"rig_mode = {rig_mode!r} is not 'educational' or 'free'")
