"""Mixer: (τ_η, total thrust) → motor thrusts f1..f4, with attitude priority under saturation.

Contract numbering (docs/contract.md, docs/architecture.md), Quad-X, FRD body:
1 front-left, 2 rear-left, 3 rear-right, 4 front-right, each at L = ``arm_length_m`` on a diagonal,
so the moment arm about x and y is d = L/√2; k_m = ``yaw_moment_per_thrust_m``::

    [T ]   [ 1   1   1   1 ] [f1]
    [τx] = [ d   d  -d  -d ] [f2]        T along −z_b (up when level)
    [τy]   [ d  -d  -d   d ] [f3]
    [τz]   [-k   k  -k   k ] [f4]

The laws work in the paper's generalized coordinates η = (ψ, θ, φ); their torque τ_η is mapped to the
body by τ_b = W_η⁻ᵀ τ_η (τ_η = W_ηᵀ τ_b is the virtual-work dual of ω = W_η η̇, paper eqs. 3–4).

The rows of A are mutually orthogonal, so f = T/4·1 + (roll/pitch part) + (yaw part) splits exactly, and
adding a constant to every motor changes T only. Saturation (each f_i ∈ [0, f_max]) is resolved in
priority order:

1. roll/pitch torque is kept exactly (scaled down, direction kept, only if even it alone does not fit);
2. yaw torque shrinks by the largest factor α ∈ [0, 1] that keeps the motor spread ≤ f_max;
3. the collective (thrust) is shifted as little as possible to bring all motors into [0, f_max];
4. a final clamp removes rounding only.

Pure functions; no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from gcs_estimator.model.rotations import (COS_THETA_MIN, check_cos_theta, tau_body_from_tau_eta,
                                           tau_body_from_tau_eta_floats)

__all__ = [
    "Airframe",
    "FastMixer",
    "MixResult",
    "allocation_matrix",
    "wrench_from_thrusts",
    "mix_body",
    "mix_body_info",
    "mix",
    "mix_info",
    "to_fractions",
]


@dataclass(frozen=True)
class Airframe:
    """The geometry the mixer needs (the service config or a VehicleParams provides these)."""

    arm_length_m: float             # m, centre to each motor along the diagonal, > 0
    max_thrust_per_motor_n: float   # N, f_max, > 0
    yaw_moment_per_thrust_m: float  # m, k_m: yaw torque per newton of thrust, ≥ 0

    def __post_init__(self) -> None:
        for name in ("arm_length_m", "max_thrust_per_motor_n"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"Airframe.{name} = {v!r} must be finite and > 0")
        k = self.yaw_moment_per_thrust_m
        if not (math.isfinite(k) and k >= 0.0):
            raise ValueError(f"Airframe.yaw_moment_per_thrust_m = {k!r} must be finite and >= 0")

    @classmethod
    def from_params(cls, params) -> "Airframe":
        """Build from any object with the three attributes (e.g. sim_vehicle VehicleParams)."""
        return cls(float(params.arm_length_m), float(params.max_thrust_per_motor_n),
                   float(params.yaw_moment_per_thrust_m))


@dataclass(frozen=True)
class MixResult:
    motor_thrust_n: np.ndarray   # (4,) N, each in [0, f_max]
    wrench: np.ndarray           # (4,) achieved [T N, τx, τy, τz N m] = A f (body FRD)
    yaw_scale: float             # α ∈ [0, 1] applied to the yaw torque (1 = unsaturated)
    roll_pitch_scale: float      # ∈ (0, 1]; < 1 only when roll/pitch alone exceed the motor range
    saturated: bool              # True if anything (rp, yaw or thrust) gave way


def _geometry(airframe) -> tuple[float, float, float]:
    d = float(airframe.arm_length_m) / math.sqrt(2.0)
    return d, float(airframe.yaw_moment_per_thrust_m), float(airframe.max_thrust_per_motor_n)


def allocation_matrix(airframe) -> np.ndarray:
    """A (4×4) with [T, τx, τy, τz] = A f (contract numbering)."""
    d, k, _ = _geometry(airframe)
    return np.array([
        [1.0, 1.0, 1.0, 1.0],
        [d, d, -d, -d],
        [d, -d, -d, d],
        [-k, k, -k, k],
    ])


def wrench_from_thrusts(motor_thrust_n, airframe) -> np.ndarray:
    """[T, τx, τy, τz] = A f."""
    return allocation_matrix(airframe) @ np.asarray(motor_thrust_n, dtype=float)


_E_RP_X = np.array([1.0, 1.0, -1.0, -1.0])
_E_RP_Y = np.array([1.0, -1.0, -1.0, 1.0])
_E_YAW = np.array([-1.0, 1.0, -1.0, 1.0])


def _max_alpha(a: np.ndarray, b: np.ndarray, span: float) -> float:
    """Largest α ∈ [0, 1] with max(a + α b) − min(a + α b) ≤ span (given spread(a) ≤ span)."""
    alpha = 1.0
    for i in range(4):
        for j in range(4):
            db = b[i] - b[j]
            if db > 0.0:
                alpha = min(alpha, (span - (a[i] - a[j])) / db)
    return max(0.0, alpha)


def mix_body_info(tau_b_n_m, thrust_n: float, airframe) -> MixResult:
    """Body torques (FRD, N m) and total thrust demand (N) → motor thrusts, with details."""
    tau_b = np.asarray(tau_b_n_m, dtype=float).reshape(3)
    thrust = float(thrust_n)
    if not (np.all(np.isfinite(tau_b)) and math.isfinite(thrust)):
        raise ValueError(f"mixer input must be finite: tau_b={tau_b.tolist()}, thrust={thrust}")
    d, k, fmax = _geometry(airframe)

    # A⁻¹ = Aᵀ diag(1/4, 1/(4d²), 1/(4d²), 1/(4k²)) since A's rows are orthogonal.
    f_rp = (tau_b[0] / (4.0 * d)) * _E_RP_X + (tau_b[1] / (4.0 * d)) * _E_RP_Y
    f_yaw = (tau_b[2] / (4.0 * k)) * _E_YAW if k > 0.0 else np.zeros(4)

    # 1. roll/pitch: kept unless its spread alone exceeds the motor range.
    spread = float(f_rp.max() - f_rp.min())
    rp_scale = 1.0 if spread <= fmax else fmax / spread
    f_rp = rp_scale * f_rp
    # 2. yaw gives way.
    alpha = _max_alpha(f_rp, f_yaw, fmax)
    g = f_rp + alpha * f_yaw
    # 3. collective: closest shift to T/4 that keeps every motor in [0, fmax].
    lo, hi = -float(g.min()), fmax - float(g.max())
    c_des = thrust / 4.0
    c = min(max(c_des, lo), hi) if lo <= hi else 0.5 * (lo + hi)
    f = g + c
    # 4. rounding only.
    f = np.clip(f, 0.0, fmax)

    saturated = rp_scale < 1.0 or alpha < 1.0 or abs(c - c_des) > 1e-12 * max(1.0, abs(c_des))
    return MixResult(motor_thrust_n=f, wrench=allocation_matrix(airframe) @ f,
                     yaw_scale=float(alpha), roll_pitch_scale=float(rp_scale), saturated=bool(saturated))


def mix_body(tau_b_n_m, thrust_n: float, airframe) -> np.ndarray:
    """Body torques (FRD, N m) and total thrust (N) → f (4,) N in [0, f_max]."""
    return mix_body_info(tau_b_n_m, thrust_n, airframe).motor_thrust_n


def mix_info(tau_eta_n_m, thrust_n: float, eta, airframe) -> MixResult:
    """τ_η (ψ, θ, φ order, N m), total thrust (N), attitude η (rad) → motor thrusts, with details."""
    tau_b = tau_body_from_tau_eta(eta, tau_eta_n_m)   # τ_b = W_η⁻ᵀ τ_η
    return mix_body_info(tau_b, thrust_n, airframe)


def mix(tau_eta_n_m, thrust_n: float, eta, airframe) -> np.ndarray:
    """τ_η (ψ, θ, φ order, N m), total thrust (N), attitude η (rad) → f (4,) N in [0, f_max]."""
    return mix_info(tau_eta_n_m, thrust_n, eta, airframe).motor_thrust_n


def to_fractions(motor_thrust_n, airframe) -> np.ndarray:
    """f / f_max: the SET_ACTUATOR_CONTROL_TARGET controls[0..3] values."""
    return np.asarray(motor_thrust_n, dtype=float) / float(airframe.max_thrust_per_motor_n)


class FastMixer:
    """:func:`mix_info` for one airframe on plain floats (the per-step path of flight.py).

    The allocation's inverse is closed-form and computed once: A⁻¹ = Aᵀ diag(1/4, 1/(4d²), 1/(4d²),
    1/(4k²)) (the rows of A are orthogonal), i.e. f_rp = (τx/4d)(1, 1, −1, −1) + (τy/4d)(1, −1, −1, 1),
    f_yaw = (τz/4k)(−1, 1, −1, 1), f_T = T/4. Same priority steps and the same floating-point operations
    as :func:`mix_body_info`, after τ_b = W_η⁻ᵀ τ_η; tests/test_mixer.py checks it against
    :func:`mix_info` on random inputs, saturated and not.
    """

    __slots__ = ("airframe", "allocation", "allocation_rows", "allocation_inverse", "_d4", "_k4", "_fmax", "_inv_fmax",
                 "_geo")

    def __init__(self, airframe) -> None:
        d, k, fmax = _geometry(airframe)
        self.airframe = airframe
        self.allocation = allocation_matrix(airframe)
        self.allocation_rows = self.allocation.tolist()
        scale = np.array([0.25, 0.25 / (d * d), 0.25 / (d * d), 0.25 / (k * k) if k > 0.0 else 0.0])
        self.allocation_inverse = self.allocation.T * scale[None, :]
        self._d4 = 4.0 * d
        self._k4 = 4.0 * k
        self._fmax = fmax
        self._inv_fmax = 1.0 / fmax
        # _mix_into's (4d, 4k, f_max, scale): thrusts (N) and fractions of f_max
        self._geo = {1.0: np.array([self._d4, self._k4, fmax, 1.0]),
                     self._inv_fmax: np.array([self._d4, self._k4, fmax, self._inv_fmax])}

    def mix(self, tau_eta_n_m, thrust_n: float, eta) -> tuple[list[float], bool]:
        """(motor thrusts f1..f4 N, saturated) — :func:`mix_info`'s motor_thrust_n and saturated."""
        f = np.empty(4)
        saturated = self._run(tau_eta_n_m, thrust_n, eta, 1.0, f)
        return f.tolist(), saturated

    def mix_fractions(self, tau_eta_n_m, thrust_n: float, eta, out: np.ndarray) -> bool:
        """Motor thrusts as fractions of f_max into ``out`` (4,); returns saturated."""
        return self._run(tau_eta_n_m, thrust_n, eta, self._inv_fmax, out)

    def _run(self, tau_eta_n_m, thrust_n: float, eta, scale: float, out: np.ndarray) -> bool:
        tau, eta = np.asarray(tau_eta_n_m, dtype=float), np.asarray(eta, dtype=float)
        status, saturated = _mix_into(tau, float(thrust_n), eta, self._geo[scale], out)
        if status == _SINGULAR:
            check_cos_theta(math.cos(float(eta[1])), float(eta[1]))      # raises the gimbal-lock error
        if status != _OK:
            t_b = list(tau_body_from_tau_eta_floats(float(eta[1]), float(eta[2]), *(float(x) for x in tau)))
            raise ValueError(f"mixer input must be finite: tau_b={t_b}, thrust={float(thrust_n)}")
        return saturated


_OK, _SINGULAR, _NOT_FINITE = 0, 1, 2


@njit(cache=True)
def _mix_into(tau, thrust, eta, geo, out):
    """FastMixer's step, compiled (numba, no fastmath): τ_b = W_η⁻ᵀ τ_η, then mix_body_info's priorities
    on floats; f · scale into `out` (4,). geo = (4d, 4k, f_max, scale). Returns (status, saturated):
    _SINGULAR at gimbal lock (|cos θ| < COS_THETA_MIN), _NOT_FINITE for a non-finite τ_b or thrust."""
    d4, k4, fmax, scale = geo
    theta, phi = eta[1], eta[2]
    ct = math.cos(theta)
    if not abs(ct) >= COS_THETA_MIN:
        return _SINGULAR, False
    st, sp, cp = math.sin(theta), math.sin(phi), math.cos(phi)
    k = (tau[0] + st * tau[2]) / ct
    tx, ty, tz = tau[2], sp * k + cp * tau[1], cp * k - sp * tau[1]
    if not math.isfinite(tx + ty + tz + thrust):
        return _NOT_FINITE, False
    a, b = tx / d4, ty / d4
    rp = np.array([a + b, a - b, -a - b, -a + b])
    c = tz / k4 if k4 > 0.0 else 0.0
    yaw = np.array([-c, c, -c, c]) if k4 > 0.0 else np.zeros(4)
    # 1. roll/pitch: kept unless its spread alone exceeds the motor range.
    spread = rp.max() - rp.min()
    rp_scale = 1.0 if spread <= fmax else fmax / spread
    rp = rp_scale * rp
    # 2. yaw gives way: the largest α ∈ [0, 1] with spread(rp + α yaw) ≤ fmax (the pairs of mix_body_info's
    #    loop where yaw[i] − yaw[j] > 0: i ∈ {1, 3}, j ∈ {0, 2} for c > 0, the other way round for c < 0).
    alpha = 1.0
    if c != 0.0:
        db, hi0, lo0 = (c - (-c), 1, 0) if c > 0.0 else (-c - c, 0, 1)
        for i in (hi0, hi0 + 2):
            for j in (lo0, lo0 + 2):
                alpha = min(alpha, (fmax - (rp[i] - rp[j])) / db)
    alpha = max(0.0, alpha)
    g = rp + alpha * yaw
    # 3. collective: closest shift to T/4 that keeps every motor in [0, fmax].
    lo, hi = -g.min(), fmax - g.max()
    c_des = thrust / 4.0
    cc = min(max(c_des, lo), hi) if lo <= hi else 0.5 * (lo + hi)
    # 4. rounding only.
    for i in range(4):
        out[i] = min(max(g[i] + cc, 0.0), fmax) * scale
    return _OK, rp_scale < 1.0 or alpha < 1.0 or abs(cc - c_des) > 1e-12 * max(1.0, abs(c_des))
