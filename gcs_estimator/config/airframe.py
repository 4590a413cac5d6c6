"""Airframe file (``configs/airframes/*.toml``): what a user knows about a vehicle without a lab.

The keys fixed by the contract (docs/contract.md, "Airframe file") and the ones this project adds
(marked *ours*). Motors are listed in the order of the vehicle's outputs (SERVO_OUTPUT_RAW servo1..,
ACTUATOR_OUTPUT_STATUS actuator[0..], ULog actuator_motors control[0..], DataFlash RCOU C1..)::

    [airframe]
    rotor_positions_m = [[x, y], ...]   # m, FRD body (x forward, y right), each in [-5, 5]; 2..16 rotors
    rotor_yaw_sign = [1, -1, ...]       # +1: the rotor's reaction torque turns the body nose-right (+z FRD)
    yaw_moment_per_thrust_m = 0.016     # m, reaction torque per newton of thrust, (0, 1]
    max_thrust_per_motor_n = 8.0        # N, optional (a test stand), (0, 500]
    mass_kg = 1.4                       # kg, optional (a scale), (0, 100]
    damping_n_m_s_rad = [dx, dy, dz]    # ours, optional: N·m per rad/s about FRD x, y, z, each [0, 10];
                                        # identified when absent
    [motor]
    command = "pwm" | "normalized"
    pwm_min_us = 1000                   # µs, command 0, [0, 3000] (pwm: required)
    pwm_max_us = 2000                   # µs, command 1, (pwm_min_us, 3000] (pwm: required)
    thrust_curve = [c0, c1, c2]         # thrust / max = c0 + c1·x + c2·x², c0 + c1 + c2 = 1,
                                        # c0 in [0, 1), non-decreasing on [0, 1]
    time_constant_s = 0.02              # s, optional first-order motor lag, [0, 1]; identified when absent
    thrust_voltage_v = 12.6             # ours, optional: V, the battery voltage the max thrust and the thrust
                                        # curve were measured at, (0, 100]; with the battery voltage in the
                                        # telemetry, thrust = curve(x)·(V/thrust_voltage_v)²
    actuator_feedback = "commanded"     # ours, optional: "commanded" (the outputs a vehicle reports are
                                        # what it asked for: the motor lag lies between them and the
                                        # thrust) | "applied" (the thrust each motor applies, as our
                                        # simulator's contract reports it: no lag to identify)
    model = "curve"                     # ours, optional: "curve" | "rpm" (thrust = k·ω² of the ESC telemetry's
                                        # rotor speed; thrust_curve and thrust_voltage_v then do not apply)
    thrust_per_rpm2 = 6.4e-8            # ours, optional (model = "rpm"): N/rpm², k; identified when absent
                                        # and the mass is given

Declared with the schema kit (confschema; every key in docs/configuration.md): an unknown section or
key, a wrong type or a value out of range is a :class:`~confschema.ConfigError`, one line naming the file,
the key, the value and the allowed range. The rules that join several keys (one sign per rotor, the pwm
range, the thrust curve's shape, a layout that can produce every torque) are checked after the schema.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from confschema import ConfigError, choice, int_options, number, numbers, parse, read_toml, rows, table

COMMANDS = ("pwm", "normalized")
FEEDBACKS = ("commanded", "applied")
MODELS = ("curve", "rpm")
MAX_ROTORS = 16
_SUM_TOL = 1e-3          # c0 + c1 + c2 = 1 to this (a hand-written curve)


@dataclass(frozen=True)
class AirframeSection:
    """What a user knows of the airframe without a lab; motors in the order of the vehicle's outputs."""
    rotor_positions_m: tuple[tuple[float, float], ...] = rows(
        "m", "rotor (x forward, y right) positions, FRD body, one per output", width=2, n_min=2,
        n_max=MAX_ROTORS, ge=-5, le=5)
    rotor_yaw_sign: tuple[int, ...] = int_options(
        "", "per rotor: +1 if its reaction torque turns the body nose-right (about FRD z), else -1", (1, -1),
        n_min=2, n_max=MAX_ROTORS)
    yaw_moment_per_thrust_m: float = number("m", "reaction torque per newton of thrust", gt=0, le=1)
    max_thrust_per_motor_n: float | None = number(
        "N", "thrust at command 1 (a test stand); identified when absent and the mass is given",
        default=None, gt=0, le=500)
    mass_kg: float | None = number("kg", "take-off mass (a scale); identified when absent and the max thrust "
                                   "is given", default=None, gt=0, le=100)
    damping_n_m_s_rad: tuple[float, float, float] | None = numbers(
        "N·m·s/rad", "ours: rate damping about FRD x, y, z; identified when absent", default=None, ge=0, le=10)


@dataclass(frozen=True)
class MotorSpec:
    """The motor model: command -> thrust (and its lag)."""
    command: str = choice("what the outputs carry: PWM µs (SERVO_OUTPUT_RAW, ULog actuator_outputs, DataFlash "
                          "RCOU) or 0..1 (ACTUATOR_OUTPUT_STATUS, ULog actuator_motors)", COMMANDS)
    thrust_curve: tuple[float, float, float] | None = numbers(
        "", "thrust / max thrust = c0 + c1·x + c2·x², x = normalized command; c0 + c1 + c2 = 1, c0 in [0, 1), "
        "non-decreasing on [0, 1] (required with model = \"curve\")", default=None, ge=-10, le=10)
    pwm_min_us: float | None = number("µs", "command 0 (required with command = \"pwm\")", default=None,
                                      ge=0, le=3000)
    pwm_max_us: float | None = number("µs", "command 1, above pwm_min_us (required with command = \"pwm\")",
                                      default=None, ge=0, le=3000)
    time_constant_s: float | None = number("s", "first-order motor lag; identified when absent", default=None,
                                           ge=0, le=1)
    thrust_voltage_v: float | None = number(
        "V", "ours: the battery voltage the max thrust and the thrust curve were measured at (a test stand's "
        "supply); with the battery voltage in the telemetry the thrust is scaled by (V / thrust_voltage_v)²",
        default=None, gt=0, le=100)
    actuator_feedback: str = choice(
        "ours: \"commanded\" (the outputs are what the vehicle asked for; the motor lag lies between them and "
        "the thrust) | \"applied\" (each motor's applied thrust, as our simulator's contract reports it)",
        FEEDBACKS, default="commanded")
    model: str = choice(
        "ours: \"curve\" (thrust from the command through the motor lag and the thrust curve) | \"rpm\" (thrust "
        "per motor k·ω² from the ESC telemetry's rotor speed: no motor lag, no battery share to model)", MODELS,
        default="curve")
    thrust_per_rpm2: float | None = number(
        "N/rpm²", "ours: k of thrust = k·ω² (model = \"rpm\", ω in rpm); identified when absent and the mass is "
        "given", default=None, gt=0, le=1e-3)


@dataclass(frozen=True)
class AirframeFile:
    """Airframe file (configs/airframes/*.toml, gcs-estimator identify/listen --airframe)."""
    airframe: AirframeSection = table(AirframeSection)
    motor: MotorSpec = table(MotorSpec)


@dataclass(frozen=True)
class Airframe(AirframeSection):
    """A validated airframe file: the [airframe] keys, its [motor] and where it came from."""
    motor: MotorSpec = dataclasses.field(kw_only=True)
    source: str = dataclasses.field(default="<airframe>", kw_only=True)

    @property
    def n_rotors(self) -> int:
        return len(self.rotor_positions_m)

    def torque_matrix_m(self) -> np.ndarray:
        """B (3, n): body torque (N·m, FRD) per newton of thrust of each rotor.

        A rotor at (x, y) pushing along −z (up) gives r × F = (−y·T, x·T, 0); its reaction torque about z
        is sign·k_m·T."""
        p = np.asarray(self.rotor_positions_m, dtype=float)
        s = np.asarray(self.rotor_yaw_sign, dtype=float)
        return np.vstack([-p[:, 1], p[:, 0], s * self.yaw_moment_per_thrust_m])


def _check_motor(source: str, m: MotorSpec) -> None:
    """The [motor] rules that join keys."""
    w = f"{source}: [motor]"
    if m.command == "pwm":
        for k in ("pwm_min_us", "pwm_max_us"):
            if getattr(m, k) is None:
                raise ConfigError(f"{w} missing key {k!r} (required with command = 'pwm')")
    if m.pwm_min_us is not None and m.pwm_max_us is not None and m.pwm_max_us <= m.pwm_min_us:
        raise ConfigError(f"{w} pwm_max_us = {m.pwm_max_us:g}: must be above pwm_min_us = {m.pwm_min_us:g}")
    if m.model == "rpm":
        if m.thrust_curve is not None or m.thrust_voltage_v is not None:
            raise ConfigError(f"{w} model = 'rpm': thrust_curve and thrust_voltage_v do not apply (the thrust is "
                              "k·ω² of the measured rotor speed)")
        return
    if m.thrust_per_rpm2 is not None:
        raise ConfigError(f"{w} thrust_per_rpm2 = {m.thrust_per_rpm2:g}: applies only with model = 'rpm'")
    if m.thrust_curve is None:
        raise ConfigError(f"{w} missing key 'thrust_curve' (required with model = 'curve')")
    check_thrust_curve(m.thrust_curve, f"{w} thrust_curve")


def check_thrust_curve(c, where: str) -> None:
    """The shape a thrust curve c0 + c1·x + c2·x² must have (this file's [motor] and the service's
    [airframe]): c0 + c1 + c2 = 1, c0 in [0, 1), non-decreasing on [0, 1]; ConfigError naming ``where``."""
    curve = f"{where} = {list(c)!r}"
    if abs(sum(c) - 1.0) > _SUM_TOL:
        raise ConfigError(f"{curve}: c0 + c1 + c2 = {sum(c):g}, must be 1 (max thrust is the thrust at x = 1)")
    if not 0.0 <= c[0] < 1.0:
        raise ConfigError(f"{curve}: c0 = {c[0]:g} (thrust at x = 0) out of range [0, 1)")
    if c[1] < 0.0 or c[1] + 2.0 * c[2] < 0.0:
        raise ConfigError(f"{curve}: thrust must not decrease on x in [0, 1] (need c1 >= 0 and c1 + 2·c2 >= 0)")


def parse_airframe(data: Mapping[str, Any], source: str = "<airframe>") -> Airframe:
    """Validate a parsed TOML mapping into an :class:`Airframe`."""
    f = parse(AirframeFile, data, source)
    sec = f.airframe
    if len(sec.rotor_yaw_sign) != len(sec.rotor_positions_m):
        raise ConfigError(f"{source}: [airframe] rotor_yaw_sign = {list(sec.rotor_yaw_sign)!r}: expected "
                          f"{len(sec.rotor_positions_m)} values (one per rotor of rotor_positions_m), each 1 or -1")
    _check_motor(source, f.motor)
    if f.motor.model == "rpm" and sec.max_thrust_per_motor_n is not None:
        raise ConfigError(f"{source}: [airframe] max_thrust_per_motor_n = {sec.max_thrust_per_motor_n:g}: does not "
                          "apply with [motor] model = 'rpm' (the thrust scale is thrust_per_rpm2)")
    af = Airframe(**{k.name: getattr(sec, k.name) for k in dataclasses.fields(AirframeSection)},
                  motor=f.motor, source=source)
    # thrust + three torques must be independent, else an axis cannot be excited (or identified) alone
    if np.linalg.matrix_rank(np.vstack([np.ones(af.n_rotors), af.torque_matrix_m()]), tol=1e-9) < 4:
        raise ConfigError(f"{source}: [airframe] rotor_positions_m / rotor_yaw_sign: this layout cannot produce "
                          "roll, pitch and yaw torques independently of the thrust (rank of [1; B] < 4)")
    return af


def load_airframe(path: str | Path) -> Airframe:
    """Read and validate an airframe TOML file."""
    return parse_airframe(read_toml(path, "airframe"), str(Path(path)))

