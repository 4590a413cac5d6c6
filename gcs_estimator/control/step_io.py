"""What one control step (control/flight.py ``Flight.step``) reads and returns, and the run's estimates.

Plain records, no behaviour beyond formatting: the step processor builds a :class:`Measurement` from each
accepted sample, ``Flight.step`` returns a :class:`StepResult`, and outputs/records.py ``fill_step_row``
turns the two into a record row; :class:`Estimates` is what ``Flight.estimates()`` reports.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

__all__ = ["Measurement", "StepResult", "Estimates", "NAN3", "WIND_SPREAD_S", "WIND_VALID_SPREAD_FRAC",
           "WIND_AT_BOUND_FRAC"]

NAN3 = (math.nan, math.nan, math.nan)
# s, the time constant of the running mean and spread of the wind estimate (its ±2σ band): an MRAC has
# no covariance, so the band is how much Ŵ itself still moves — wide while converging, the noise after
WIND_SPREAD_S = 2.0
# Wind validity (Flight.estimates): a body component is valid when it is observable, Ŵ has adapted at least
# [mrac] valid_after_s airborne, its spread over ~WIND_SPREAD_S is below WIND_VALID_SPREAD_FRAC of the box
# bound w_max_n_m (it has stopped moving), and no Ŵ_η component sits at the bound (≥ WIND_AT_BOUND_FRAC of
# it: a pinned estimate says only that the true value is at or beyond the box).
WIND_VALID_SPREAD_FRAC = 0.01
WIND_AT_BOUND_FRAC = 0.99


class Measurement(NamedTuple):
    """What one control step reads: the filtered state in the paper's frame and, from the sample, the
    position/velocity (NED, for the position hold), the motor outputs the vehicle reports (applied thrusts or
    commands: the service's [airframe] actuator_feedback) and its battery voltage."""
    eta: np.ndarray               # η = (ψ, θ, φ), rad (filtered)
    eta_dot: np.ndarray           # η̇, rad/s (filtered)
    z_up_m: float                 # altitude, z up (filtered)
    vz_up_m_s: float              # vertical velocity, z up (filtered)
    pos_ned_m: Sequence[float]    # LOCAL_POSITION_NED x, y, z
    vel_ned_m_s: Sequence[float]  # LOCAL_POSITION_NED vx, vy, vz
    motor_frac: np.ndarray        # (4,) ACTUATOR_OUTPUT_STATUS: applied thrusts / max, or the commanded outputs
    battery_v: float = 0.0        # SYS_STATUS voltage_battery (V), 0 = unknown


class StepResult(NamedTuple):
    """What one control step produced. Arrays are views the next step overwrites (copy to keep them).

    Estimates: "ours" are the identifiers' (mass: the control's m̂ when ours flies); the paper's columns
    are the gradient laws' estimates only while the paper's law flies that loop, NaN otherwise; the
    inertia std is refreshed every few steps (flight.py _STD_EVERY_STEPS); NaN where a law is not in the experiment."""
    cmd_frac: np.ndarray          # (4,) commanded thrusts, fractions of max
    eta_d: np.ndarray             # (3,) desired attitude (ψ, θ, φ), rad
    z_d_m: float                  # desired altitude, z up
    saturated: bool               # the mixer gave way (attitude priority)
    adapting: bool                # the estimators adapted on this step
    gap: bool                     # this step followed lost telemetry (dt > gap_s)
    mass_kg: float
    mass_std_kg: float
    mass_paper_kg: float
    inertia_kg_m2: Sequence[float]
    inertia_std_kg_m2: Sequence[float]
    inertia_paper_kg_m2: Sequence[float]
    wind_body_n_m: Sequence[float]      # FRD body axes at this step's attitude
    wind_std_n_m: Sequence[float]       # spread of Ŵ over ~WIND_SPREAD_S


@dataclass(frozen=True)
class Estimates:
    """The run's current estimates and which of them the excitation determined (FRD body axes)."""
    inertia_kg_m2: tuple[float, float, float]
    inertia_std_kg_m2: tuple[float, float, float]
    mass_kg: float
    mass_std_kg: float
    wind_torque_n_m: tuple[float, float, float]
    wind_std_n_m: tuple[float, float, float]      # spread of Ŵ over ~WIND_SPREAD_S (NaN before adapting)
    valid_inertia: tuple[bool, bool, bool]
    valid_mass: bool
    valid_wind: tuple[bool, bool, bool]
    inertia_paper_kg_m2: tuple[float, float, float]
    mass_paper_kg: float

    def valid_dict(self) -> dict:
        return {"inertia_kg_m2": list(self.valid_inertia), "mass_kg": self.valid_mass,
                "wind_torque_n_m": list(self.valid_wind)}

    def named_values(self) -> dict[str, float]:
        """NAMED_VALUE_FLOAT names (≤ 10 chars) → value, NaN where not valid."""
        def v(x: float, ok: bool) -> float:
            return float(x) if ok else math.nan
        i, w = self.inertia_kg_m2, self.wind_torque_n_m
        vi, vw = self.valid_inertia, self.valid_wind
        return {"est_ixx": v(i[0], vi[0]), "est_iyy": v(i[1], vi[1]), "est_izz": v(i[2], vi[2]),
                "est_mass": v(self.mass_kg, self.valid_mass),
                "est_wind_x": v(w[0], vw[0]), "est_wind_y": v(w[1], vw[1]), "est_wind_z": v(w[2], vw[2])}
