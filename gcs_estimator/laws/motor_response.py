"""From the commanded motor outputs to the thrust they give, for the active identifiers: what they need when
ACTUATOR_OUTPUT_STATUS carries the command (the service's ``[airframe] actuator_feedback = "commanded"``,
as PX4 and ArduPilot report it) instead of each motor's applied thrust (the contract's "applied").

    w_ss = √F(u_k),  F(x) = c0 + c1 x + c2 x²          the settled rotor speed / max (identification/motor.py curve)
    w_k = α w_{k−1} + (1 − α) w_ss,  α = e^{−dt/τ}      first-order lag of the rotor speed over the interval
    f   = T_max · s_V · w²                              thrust ∝ rotor speed²
    s_V = (V / V_ref)²                                  battery: rotor speed ∝ voltage

The motor model of the passive pipeline (identification/motor.py ``thrust_fraction``, the lag of
identification/filters.py ``MotorLag``) with the lag on the rotor speed, which is what a motor and its ESC
lag (the Gazebo motor model, the simulator's [actuators]); for a curve whose √F is affine in x (PX4's
Gazebo rotors: ω = k x + ω_idle) it is the same as lagging the command, and to first order it is for any
curve. Streamed one sample at a time: the command reported at sample k is the one held over [t_{k−1}, t_k]
(the vehicle reports what it applied over the step it just flew), so w_k is the lag's state *at* t_k: the
thrust stands where the contract's applied thrust stands, and each identifier's interval rule (the
trapezoid of two sample values) applies unchanged.

:class:`MotorResponse` runs K time constants side by side (the inertia identifier's τ profile,
laws/inertia_commanded.py); K = 1 is the plain model (the mass identifier). :func:`commands_for_fractions` is
the curve's inverse, what the mixer sends for a wanted fraction of max thrust (identification/motor.py
``command_for_thrust``), with the battery compensated.

Pure code: arrays and dt in, arrays out; no I/O.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_estimator.identification.motor import command_for_thrust, thrust_fraction

__all__ = ["MotorResponse", "supply_scale", "commands_for_fractions", "is_linear_curve"]

LINEAR_CURVE = (0.0, 1.0, 0.0)


def is_linear_curve(curve) -> bool:
    """F(x) = x exactly (the contract's actuator: nothing to map)."""
    return tuple(float(c) for c in curve) == LINEAR_CURVE


def supply_scale(battery_v: float, reference_v: float) -> float:
    """(V / V_ref)²; 1 when either is unknown (0) or not finite."""
    if reference_v > 0.0 and battery_v > 0.0 and math.isfinite(battery_v):
        r = battery_v / reference_v
        return r * r
    return 1.0


def commands_for_fractions(fractions: np.ndarray, curve, supply: float = 1.0) -> np.ndarray:
    """The commands x ∈ [0, 1] whose settled thrust is ``fractions`` × max thrust at the supply scale ``supply``
    (F⁻¹(fraction / supply), clamped)."""
    return command_for_thrust(np.asarray(fractions, dtype=float) / supply, curve)


class MotorResponse:
    """Commanded outputs u (n_motors,) per sample → the modelled thrusts (K, n_motors) N at the sample instant,
    for each of K motor lags (0 = none). A lag may be slower down than up (``down_time_constants_s``: an ESC
    without active braking): the state moves toward its command with the spin-up time constant when the
    command is above it, with the spin-down one otherwise (the simulator's rotor and the Gazebo motor model,
    docs/vehicle-realism.md). The first sample starts every lag settled at its command."""

    def __init__(self, max_thrust_n: float, curve, time_constants_s, n_motors: int = 4,
                 down_time_constants_s=None) -> None:
        if not (math.isfinite(max_thrust_n) and max_thrust_n > 0.0):
            raise ValueError(f"MotorResponse: max thrust {max_thrust_n!r} N must be > 0")
        self.max_thrust_n = float(max_thrust_n)
        self.curve = tuple(float(c) for c in curve)
        self.n_motors = int(n_motors)
        self.reset()
        self.set_time_constants(time_constants_s, down_time_constants_s)

    def set_time_constants(self, time_constants_s, down_time_constants_s=None) -> None:
        """New lags (as the constructor takes them), the lag states kept: the thrust goes on from where the
        rotors are (the mass identifier's model once the inertia identifier has identified the lag)."""
        up = np.atleast_1d(np.asarray(time_constants_s, dtype=float))
        down = up if down_time_constants_s is None else np.atleast_1d(np.asarray(down_time_constants_s, float))
        for taus in (up, down):
            if taus.ndim != 1 or taus.size == 0 or not np.all(np.isfinite(taus)) or np.any(taus < 0.0):
                raise ValueError(f"MotorResponse: time constants {taus.tolist()} must be finite and >= 0")
        if down.shape != up.shape:
            raise ValueError(f"MotorResponse: {down.size} spin-down time constants for {up.size} spin-up ones")
        if self.x is not None and self.x.shape[0] != up.size:
            raise ValueError(f"MotorResponse: {up.size} time constants for {self.x.shape[0]} lag states")
        self.time_constants_s = up
        self.down_time_constants_s = down
        self._symmetric = bool(np.array_equal(up, down))
        self._dt_key = None
        self._inv = None

    def reset(self) -> None:
        """Forget the lag states: the next sample starts settled at its command."""
        self.x = None                       # (K, n) lagged rotor speeds / max at the last sample
        self._dt_key: tuple | None = None
        self._inv: tuple | None = None

    @staticmethod
    def _rates(taus: np.ndarray) -> np.ndarray:
        """(K, 1) 1/τ, inf for τ = 0 (no lag: e^{−dt/τ} = 0)."""
        out = np.full(taus.shape, np.inf)
        np.divide(1.0, taus, out=out, where=taus > 0.0)
        return out[:, None]

    def _alphas(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        key = self._dt_key
        if key is None or key[0] != dt_s:
            if self._inv is None:
                self._inv = (self._rates(self.time_constants_s), self._rates(self.down_time_constants_s))
            a_up = np.exp(-dt_s * self._inv[0])
            key = self._dt_key = (dt_s, a_up, a_up if self._symmetric else np.exp(-dt_s * self._inv[1]))
        return key[1], key[2]

    def update(self, command_0_1, dt_s: float, supply: float = 1.0) -> np.ndarray:
        """The sample's reported commands (held over the interval just flown, length ``dt_s``) → thrusts
        (K, n) N. ``supply``: the battery's (V / V_ref)² (:func:`supply_scale`)."""
        u = np.asarray(command_0_1, dtype=float).reshape(1, self.n_motors)
        speed = np.sqrt(np.maximum(thrust_fraction(u, self.curve), 0.0))     # settled ϖ / ϖ_max
        if self.x is None or not dt_s > 0.0:
            self.x = np.repeat(speed, self.time_constants_s.size, axis=0)
        else:
            a_up, a_down = self._alphas(float(dt_s))
            a = a_up if self._symmetric else np.where(speed > self.x, a_up, a_down)
            self.x = a * self.x + (1.0 - a) * speed
        return (self.max_thrust_n * supply) * (self.x * self.x)
