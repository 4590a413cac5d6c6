"""Between the laws and the motors: what the reported outputs say the motors did, and what to send them.

The service's ``[airframe]`` decides (docs/service.md):

- ``actuator_feedback = "applied"`` (the contract): ACTUATOR_OUTPUT_STATUS is each motor's applied thrust /
  max thrust, so thrust = fraction × max thrust, the identifiers' input as it always was.
- ``"commanded"`` (PX4, ArduPilot): it is the command x each motor was sent. The thrust is then modelled
  (laws/motor_response.py): x through the first-order motor lag (``motor_time_constant_s``), the thrust
  curve and the battery's (V/V_ref)². The mass identifier takes that thrust; the inertia identifier takes the
  *drive* — the commands, the supply scale and the velocity — and applies the motor model itself, with its time constant
  identified (laws/inertia_commanded.py). Once it has identified the spin-up and spin-down lags
  (``lag_resolved``), the mass identifier's motor model runs at them (:meth:`Actuation.set_lag`); until then, and
  in an experiment without that identifier, at ``motor_time_constant_s`` both ways.
- ``thrust_curve`` (not linear) and ``thrust_voltage_v`` (> 0) make the mixer's thrust fractions
  into the commands that give them (F⁻¹(fraction / (V/V_ref)²)), as PX4's THR_MDL_FAC and ArduPilot's
  MOT_THST_EXPO / battery compensation do. With the shipped defaults (linear, no reference voltage) nothing
  is mapped: the contract's behaviour to the last bit.

Pure code; no I/O.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_estimator.config.service import AirframeConfig
from gcs_estimator.control.step_io import Measurement
from gcs_estimator.laws.motor_response import MotorResponse, commands_for_fractions, is_linear_curve, supply_scale

__all__ = ["Actuation", "motor_report"]


class Actuation:
    """The reported outputs → thrusts (N) and the identifiers' drive; the mixer's fractions → commands."""

    def __init__(self, airframe: AirframeConfig) -> None:
        self.fmax = float(airframe.max_thrust_per_motor_n)
        self.commanded = airframe.actuator_feedback == "commanded"
        self.curve = tuple(float(c) for c in airframe.thrust_curve)
        self.reference_v = float(airframe.thrust_voltage_v)
        self._map = not is_linear_curve(self.curve) or self.reference_v > 0.0
        self._motor = (MotorResponse(self.fmax, self.curve, [airframe.motor_time_constant_s])
                       if self.commanded else None)
        self.supply = 1.0            # (V/V_ref)² of the last sample
        self.drive = None            # (commands (4,), supply) of the last sample (commanded feedback)

    def thrusts(self, m: Measurement, dt_s: float, out: np.ndarray, gap: bool) -> None:
        """The sample's thrusts (N) into ``out`` (4,), and with commanded feedback the inertia identifier's drive
        (commands, supply scale, NED velocity). ``gap``: the step follows lost telemetry (the modelled lags
        restart settled at this command: what happened in between is not known)."""
        motor_frac, battery_v = m.motor_frac, m.battery_v
        if not self.commanded:
            np.multiply(motor_frac, self.fmax, out=out)
            if self.reference_v > 0.0:
                self.supply = supply_scale(battery_v, self.reference_v)
            return
        self.supply = s = supply_scale(battery_v, self.reference_v)
        self.drive = (np.array(motor_frac, dtype=float), s, m.vel_ned_m_s)
        if gap:
            self._motor.reset()
        out[:] = self._motor.update(motor_frac, dt_s, s)[0]

    def set_lag(self, tau_up_s: float, tau_down_s: float) -> None:
        """The modelled thrusts' lag (s) from now on, up and down (commanded feedback; a no-op otherwise)."""
        m = self._motor
        if m is not None and (m.time_constants_s[0] != tau_up_s or m.down_time_constants_s[0] != tau_down_s):
            m.set_time_constants([tau_up_s], [tau_down_s])

    @property
    def lag_s(self) -> tuple[float, float]:
        """(spin-up, spin-down) s of the modelled thrusts (NaN with applied feedback)."""
        m = self._motor
        return (float(m.time_constants_s[0]), float(m.down_time_constants_s[0])) if m else (math.nan, math.nan)

    def commands(self, fractions: np.ndarray) -> None:
        """The mixer's thrust fractions → the commands that give them, in place (a no-op for the contract's
        linear actuator without a reference voltage)."""
        if self._map:
            fractions[:] = commands_for_fractions(fractions, self.curve, self.supply)


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def motor_report(actuation: Actuation, airframe: AirframeConfig, identifier=None) -> dict | None:
    """estimates.json ``motor_response`` with commanded feedback (None with applied): the motor model used and
    what the inertia identifier (laws/inertia_commanded.py, when the experiment has one) identified of it —
    ``mass_model_lag_s``: the (spin-up, spin-down) lag the mass identifier's thrusts were modelled with last;
    the lag up / down (with std; ``lag`` says "identified" or "given"), the rate damping and the constant body
    torque (FRD)."""
    if not actuation.commanded:
        return None
    out = {"actuator_feedback": "commanded", "thrust_curve": list(actuation.curve),
           "thrust_voltage_v": actuation.reference_v or None, "supply_scale": _num(actuation.supply),
           "lag": "given", "tau_up_s": float(airframe.motor_time_constant_s), "tau_down_s": None,
           "mass_model_lag_s": list(actuation.lag_s)}
    if identifier is not None and hasattr(identifier, "tau_up_s"):
        out.update(lag=airframe.motor_lag, tau_up_s=_num(identifier.tau_up_s), tau_down_s=_num(identifier.tau_down_s),
                   tau_up_std_s=_num(identifier.tau_up_std_s), tau_down_std_s=_num(identifier.tau_down_std_s),
                   tau_at_bound=bool(identifier.tau_at_bound),
                   damping_n_m_s_rad=[_num(x) for x in identifier.damping_n_m_s_rad],
                   constant_torque_n_m=[_num(x) for x in identifier.torque_n_m])
    return out
