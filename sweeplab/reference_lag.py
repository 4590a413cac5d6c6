"""The batch reference's motor model for commanded outputs (``[airframe] actuator_feedback = "commanded"``):
the rigid-body inertia fit of sweeplab/reference.py on the thrusts of the reported commands through the
service's motor model (laws/motor_response.py: rotor-speed lag up and down, thrust curve, battery) at the
lags the commanded-output inertia identifier identified by the end of the flight (laws/inertia_commanded.py
``tau_up_s`` / ``tau_down_s``), not at the one given lag both ways.

Those lags are known only at the end, so the flight's inputs are kept (per step: commands, supply scale, θ, φ,
dt; per used row: its η axis, the fitted inertias' Y_f entries and the held ones' part) and :meth:`solve`
replays them once: the motor model at (τ_u, τ_d), τ_η = W_ηᵀ A f low-passed as laws/filtered_regressor.py
does (the same H, the same trapezoid, the same start), then batch least squares on the used rows.

Measured on px4_450 free_inertia (60 s, seed 0, replayed on the same rows): at the given 12.5 ms both ways the
fit is Ixx −1.8 %, Iyy +3.6 %, Izz −1.6 %; at the true 12.5 / 25 ms −1.1 / +2.4 / −2.3 % — the rest is the
aerodynamics the rigid-body model leaves out. A lag *fitted* by this model instead runs to the end of the grid
(the rotors' rate damping is a phase lead on the torque: unmodelled, it pulls the lag to 0 and the inertias
off by several %), which is why the reference takes the identifier's.

Pure code (arrays in, arrays out); no I/O.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_estimator.laws.motor_response import MotorResponse

__all__ = ["LagReference"]


class LagReference:
    """Per step :meth:`record` (commands, supply, θ, φ, dt), :meth:`add_row` for each used η row;
    :meth:`solve` (τ_u, τ_d) → the fitted inertias (n_fit,)."""

    def __init__(self, max_thrust_n: float, curve, allocation_rows, bandwidth_rad_s: float, n_fit: int) -> None:
        self._fmax = float(max_thrust_n)
        self._curve = tuple(float(c) for c in curve)
        self._alloc_t = np.asarray(allocation_rows, dtype=float)[1:4].T          # (4, 3): f → τ_b
        self._a = float(bandwidth_rad_s)
        self._n = int(n_fit)
        self._steps: list[tuple] = []            # (commands (4,), supply, θ, φ, dt)
        self._rows: list[tuple] = []             # (step index, axis, y_fit (n,), offset)

    @property
    def n_rows(self) -> int:
        return len(self._rows)

    def record(self, command_0_1, supply: float, theta: float, phi: float, dt_s: float) -> None:
        self._steps.append((np.array(command_0_1, dtype=float), float(supply), float(theta), float(phi),
                            float(dt_s)))

    def add_row(self, y_fit, axis: int, offset: float) -> None:
        """A used row of the last recorded step: the fitted inertias' Y_f entries, the η axis, and the held
        inertias' part Σ_o Y_f,o p_o (subtracted from the right side)."""
        self._rows.append((len(self._steps) - 1, int(axis), [float(y) for y in y_fit], float(offset)))

    def filtered_torques(self, tau_up_s: float, tau_down_s: float) -> np.ndarray:
        """(steps, 3) H(τ_η) of the recorded commands through the motor model at (τ_u, τ_d)."""
        motors = MotorResponse(self._fmax, self._curve, [tau_up_s], down_time_constants_s=[tau_down_s])
        out = np.empty((len(self._steps), 3))
        tf = t_prev = None
        for k, (cmd, supply, theta, phi, dt) in enumerate(self._steps):
            f = motors.update(cmd, dt, supply)[0]
            st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
            tb = f @ self._alloc_t
            tau = np.array([-st * tb[0] + ct * sp * tb[1] + ct * cp * tb[2],   # τ_η = W_ηᵀ τ_b
                            cp * tb[1] - sp * tb[2], tb[0]])
            if tf is None:
                tf = tau
            else:
                alpha = math.exp(-self._a * dt)
                tf = alpha * tf + (0.5 * (1.0 - alpha)) * (tau + t_prev)
            t_prev = tau
            out[k] = tf
        return out

    def solve(self, tau_up_s: float, tau_down_s: float) -> np.ndarray:
        if not self._rows or self._n == 0 or not (math.isfinite(tau_up_s) and math.isfinite(tau_down_s)):
            return np.full(self._n, math.nan)
        tf = self.filtered_torques(tau_up_s, tau_down_s)
        y = np.array([r[2] for r in self._rows])
        t = np.array([tf[k, axis] - off for k, axis, _, off in self._rows])
        return np.linalg.lstsq(y, t, rcond=1e-10)[0]
