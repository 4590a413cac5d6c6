"""Rotor speed → thrust (``[motor] model = "rpm"``): thrust per motor T_i = k·ω_i², ω in rpm from the ESC
telemetry.

The measured rotor speed already carries what lies between a command and the thrust — the motor's lag and
the battery's sag (a sagging pack spins the rotor slower at the same command, and the telemetry sees it) —
so neither is modelled: the pipeline is fed x_i = (ω_i / RPM_REF)² as "applied" thrust fractions of a
linear thrust curve, and its thrust scale T_max is k·RPM_REF². What is left between the rotor speed and the
thrust is the telemetry's own timing: samples at 10–50 Hz, interpolated onto the IMU clock, and stamped
when the message was heard, not when the ESC measured (up to one telemetry period late). That lag is
not modelled (no lag is fitted: the rotor speed is taken as applied thrust); a stamp late by d reads the
torque late and biases the inertia low (tests/test_identification_rpm.py), which is why ``listen`` asks for
the rotor-speed stream at the IMU's rate (a sample is then heard within one IMU period of when it was taken).

Saturation is still judged from the commanded outputs when the log has them (a rotor speed near its
maximum is not a limit the model knows).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gcs_estimator.config.airframe import Airframe
from gcs_estimator.identification import results as R
from gcs_estimator.identification.dataset import FlightData
from gcs_estimator.identification.motor import normalized_command, saturated

# rpm, the normalisation of ω² (the pipeline's "max thrust" is k·RPM_REF²): above any rotor's speed, since the
# pipeline clips its outputs to [0, 1] (at 10 000 rpm the ardupilot_250's 11 500 rpm hover was clipped to 1)
RPM_REF = 100_000.0
LINEAR = (0.0, 1.0, 0.0)


def uses_rpm(af: Airframe) -> bool:
    return af.motor.model == "rpm"


def missing_reason(data: FlightData, af: Airframe) -> str:
    if data.rotor_rpm is None or data.rotor_ok is None or not data.rotor_ok.any():
        return "no rotor speed in LOG (RAW_RPM, ESC_TELEMETRY_1_TO_4; ULog esc_status; DataFlash ESC)"
    if data.rotor_rpm.shape[1] < af.n_rotors:
        return f"LOG has the rotor speed of {data.rotor_rpm.shape[1]} motors, the airframe lists {af.n_rotors}"
    return ""


def view_airframe(af: Airframe) -> Airframe:
    """The airframe as the curve pipeline reads an rpm one: outputs (ω/RPM_REF)² "applied", a linear curve,
    T_max = k·RPM_REF², no battery correction."""
    k = af.motor.thrust_per_rpm2
    motor = dataclasses.replace(af.motor, command="normalized", thrust_curve=LINEAR, thrust_voltage_v=None,
                                actuator_feedback="applied", time_constant_s=None)
    return dataclasses.replace(af, motor=motor, max_thrust_per_motor_n=None if k is None else k * RPM_REF ** 2)


def fractions(rpm: np.ndarray) -> np.ndarray:
    """Rotor speeds (rpm) → the view's outputs (ω/RPM_REF)²."""
    return (np.asarray(rpm, dtype=float) / RPM_REF) ** 2


def thrust_view(data: FlightData, af: Airframe) -> tuple[FlightData, Airframe]:
    """The flight and the airframe as the curve pipeline reads them (:func:`view_airframe`); saturation from
    the commanded outputs when logged."""
    n = af.n_rotors
    x = fractions(data.rotor_rpm[:, :n])
    sat = np.zeros(data.n, dtype=bool)
    ok = data.rotor_ok.copy()
    if data.outputs is not None and data.outputs.shape[1] >= n:
        sat = saturated(normalized_command(data.outputs[:, :n], af.motor))
    return dataclasses.replace(data, outputs=x, outputs_ok=ok, saturated=sat, voltage_v=None), view_airframe(af)


def to_rpm_result(res: R.IdentificationResult, af: Airframe, source: str) -> R.IdentificationResult:
    """The pipeline's max thrust (k·RPM_REF²) reported as k (N/rpm²), and the notes the rpm model owes."""
    t = res.max_thrust_per_motor_n
    s = RPM_REF ** 2
    res.thrust_per_rpm2 = R.Estimate(t.value / s, t.std / s if math.isfinite(t.std) else t.std, t.valid,
                                     t.source, t.reason.replace("max_thrust_per_motor_n", "thrust_per_rpm2"),
                                     "N/rpm²")
    res.max_thrust_per_motor_n = R.Estimate(math.nan, math.nan, False, "identified",
                                            "rpm motor model: the thrust scale is thrust_per_rpm2", "N")
    res.motor_time_constant_s = R.Estimate(math.nan, math.nan, False, "identified",
                                           "rpm motor model: no motor lag (it is in the measured rotor speed)", "s")
    res.notes.append(f"rpm motor model ({source or 'rotor speed'}): thrust = k·ω², the motor lag and the battery "
                     "are in the measured rotor speed; its samples are taken at their stamps (when heard)")
    return res
