"""A small pure-numpy multirotor for the identification tests: rigid-body rotation with rotor damping, a
constant disturbance torque, first-order motor lag on the command, a quadratic thrust curve, a rate
controller flying chirps on each axis, and noisy, biased gyro and accelerometer at 250 Hz. Optionally a
battery (:class:`SagBattery`) whose voltage sags with the thrust and drains with time, the thrust scaled by
(V / V_full)² as an ESC on a battery gives it (gcs_estimator/identification/battery.py), the voltage logged;
and optionally ESC telemetry (:class:`EscTelemetry`): rotor speed samples, noisy and slow, on the IMU clock.

Independent of both packages' physics (its own RK4 on ω and the motor states). Timing: at t_k the gyro
and accelerometer are sampled, the controller computes the command u_k, which is held over
[t_k, t_{k+1}); the log row k holds (t_k, gyro_k, accel_k, u_k) — what an autopilot's log holds.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from gcs_estimator.config.airframe import Airframe, MotorSpec
from gcs_estimator.identification.dataset import FlightData, rotor_on_grid
from gcs_estimator.identification.resample import Series
from gcs_estimator.identification.motor import command_for_thrust, thrust_fraction

G = 9.80665


@dataclass(frozen=True)
class SagBattery:
    """V = v_full − sag_v_per_n·Σ thrust − drain_v_per_s·t (+ noise on the logged value)."""
    v_full: float = 12.6
    sag_v_per_n: float = 0.025         # V per N of total thrust: 0.3 V at a 12 N hover (internal resistance)
    drain_v_per_s: float = 0.004       # V/s: 0.17 V over the 42 s flight (charge drawn)
    noise_v: float = 0.005

    def voltage(self, t_s: float, total_thrust_n: float) -> float:
        return self.v_full - self.sag_v_per_n * total_thrust_n - self.drain_v_per_s * t_s


@dataclass(frozen=True)
class EscTelemetry:
    """Rotor speed samples ω = max_rpm·√(T / T_max) (the simulator's law, sim_vehicle/physics/actuators.py) at
    ``rate_hz``, white noise ``noise_rpm``, stamped ``stamp_delay_s`` after they were measured."""
    rate_hz: float = 25.0
    noise_rpm: float = 50.0
    max_rpm: float = 10_000.0
    stamp_delay_s: float = 0.0

    def k(self, max_thrust_n: float) -> float:
        """N/rpm², thrust = k·ω²."""
        return max_thrust_n / self.max_rpm ** 2

    def on_grid(self, t: np.ndarray, thrust_n: np.ndarray, max_thrust_n: float, rng) -> tuple:
        """(rpm (N, 4), valid (N,)) on the IMU clock ``t`` from the true thrusts (N, 4) at t."""
        idx = np.flatnonzero(np.diff(np.floor(t * self.rate_hz + 1e-9), prepend=-1.0) > 0)   # a sample when due
        w = self.max_rpm * np.sqrt(np.maximum(thrust_n[idx], 0.0) / max_thrust_n)
        w = np.maximum(w + self.noise_rpm * rng.standard_normal(w.shape), 0.0)
        return rotor_on_grid(Series(t[idx] + self.stamp_delay_s, w), t)


@dataclass(frozen=True)
class Vehicle:
    inertia_kg_m2: tuple = (0.021, 0.024, 0.040)
    damping_n_m_s_rad: tuple = (0.008, 0.009, 0.004)
    disturbance_n_m: tuple = (0.010, -0.008, 0.004)
    mass_kg: float = 1.25
    max_thrust_n: float = 7.0
    time_constant_s: float = 0.030
    thrust_curve: tuple = (0.0, 0.35, 0.65)
    arm_m: float = 0.20
    yaw_moment_m: float = 0.02
    battery: SagBattery | None = None

    def airframe(self, mass: bool = False, max_thrust: bool = True, tau: bool = False, command: str = "normalized",
                 feedback: str = "commanded", voltage: bool = False) -> Airframe:
        """``voltage``: the airframe gives the battery's full voltage as the thrust's (thrust_voltage_v)."""
        a = self.arm_m / math.sqrt(2.0)
        pos = ((a, a), (-a, -a), (a, -a), (-a, a))        # PX4 Quad-X order: FR, RL, FL, RR
        motor = MotorSpec(command=command, thrust_curve=self.thrust_curve,
                          pwm_min_us=1000.0 if command == "pwm" else None,
                          pwm_max_us=2000.0 if command == "pwm" else None,
                          time_constant_s=self.time_constant_s if tau else None, actuator_feedback=feedback,
                          thrust_voltage_v=self.battery.v_full if voltage and self.battery is not None else None)
        return Airframe(rotor_positions_m=pos, rotor_yaw_sign=(1, 1, -1, -1), yaw_moment_per_thrust_m=self.yaw_moment_m,
                        motor=motor, max_thrust_per_motor_n=self.max_thrust_n if max_thrust else None,
                        mass_kg=self.mass_kg if mass else None, source="synthetic")

    def rpm_airframe(self, k: float | None, mass: bool = False, delay_s: float | None = None) -> Airframe:
        """``[motor] model = "rpm"``: k (N/rpm²) given or not, the mass given or not; ``delay_s``: the telemetry's
        lag given (time_constant_s), else identified."""
        af = self.airframe(mass=mass, max_thrust=False)
        motor = MotorSpec(command="normalized", model="rpm", thrust_per_rpm2=k, time_constant_s=delay_s)
        return dataclasses.replace(af, motor=motor)


def _chirp_phase(t: np.ndarray, f0: float, f1: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exponential chirp f0 → f1 over T: (phase rad, instantaneous frequency Hz)."""
    k = math.log(f1 / f0) / T
    return 2 * math.pi * f0 * (np.exp(k * t) - 1.0) / k, f0 * np.exp(k * t)


def rate_reference(t: float, excite: bool, seg_s: float = 12.0, start_s: float = 3.0) -> np.ndarray:
    """Chirps on roll, then pitch, then yaw (one after the other), amplitude limited in ω̇."""
    out = np.zeros(3)
    if not excite:
        return out
    spec = ((1.2, 25.0, 0.3, 4.0), (1.2, 25.0, 0.3, 4.0), (0.8, 3.0, 0.2, 2.0))   # A0 rad/s, ω̇max, f0, f1
    for j, (a0, acc, f0, f1) in enumerate(spec):
        tl = t - start_s - j * seg_s
        if 0.0 <= tl < seg_s:
            ph, f = _chirp_phase(np.array([tl]), f0, f1, seg_s)
            env = min(1.0, tl / 1.0, (seg_s - tl) / 1.0)
            out[j] = env * min(a0, acc / (2 * math.pi * f[0])) * math.sin(ph[0])
    return out


def simulate(seed: int, vehicle: Vehicle = Vehicle(), duration_s: float = 42.0, rate_hz: float = 250.0,
             substeps: int = 2, excite: bool = True, gyro_noise: float = 0.003, accel_noise: float = 0.05,
             vertical_amp: float = 0.1, applied: bool = False, esc: EscTelemetry | None = None) -> FlightData:
    """Fly the chirps (or hover, ``excite=False``) and return the log on the IMU clock."""
    rng = np.random.default_rng(seed)
    v = vehicle
    af = v.airframe()
    B = af.torque_matrix_m()
    mix = np.linalg.pinv(np.vstack([np.ones(4), B]))          # [Σf, τ/T] → f per motor
    I = np.array(v.inertia_kg_m2)
    D = np.array(v.damping_n_m_s_rad)
    dist = np.array(v.disturbance_n_m)
    gyro_bias = np.array([0.002, -0.003, 0.001])
    accel_bias = np.array([0.02, -0.01, 0.01])
    dt = 1.0 / rate_hz
    n = int(round(duration_s * rate_hz))
    kp = I * np.array([18.0, 18.0, 10.0])                      # rate loop, N·m per rad/s
    I_nom = 1.3 * I                                           # the controller's (wrong) model for feed-forward

    c0, c1, c2 = v.thrust_curve
    BT = B * v.max_thrust_n
    inv_tau = 1.0 / v.time_constant_s

    def deriv(w, x, u, supply):
        tau = supply * (BT @ (c0 + x * (c1 + c2 * x))) + dist - D * w
        Iw = I * w
        tau[0] -= w[1] * Iw[2] - w[2] * Iw[1]
        tau[1] -= w[2] * Iw[0] - w[0] * Iw[2]
        tau[2] -= w[0] * Iw[1] - w[1] * Iw[0]
        return tau / I, (u - x) * inv_tau

    w = np.zeros(3)
    f_hover = v.mass_kg * G / (4 * v.max_thrust_n)
    x = np.full(4, float(command_for_thrust(np.array([f_hover]), v.thrust_curve)[0]))
    t = np.arange(n) * dt
    gyro, accel, cmd = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 4))
    bat, volt, thrusts = v.battery, np.zeros(n), np.zeros((n, 4))
    for k in range(n):
        thrust_now = v.max_thrust_n * thrust_fraction(x, v.thrust_curve)
        supply = 1.0
        if bat is not None:
            vk = bat.voltage(t[k], thrust_now.sum())
            supply = (vk / bat.v_full) ** 2
            thrust_now = thrust_now * supply
            volt[k] = vk + bat.noise_v * rng.standard_normal()
        thrusts[k] = thrust_now
        gyro[k] = w + gyro_bias + gyro_noise * rng.standard_normal(3)
        accel[k] = np.array([0.0, 0.0, -thrust_now.sum() / v.mass_kg]) + accel_bias + accel_noise * rng.standard_normal(3)
        ref = rate_reference(t[k], excite)
        dref = (rate_reference(t[k] + dt, excite) - ref) / dt
        tau_cmd = kp * (ref - gyro[k]) + I_nom * dref
        total = 4 * f_hover * (1.0 + (vertical_amp * math.sin(2 * math.pi * 0.4 * t[k]) if excite else 0.0))
        f = mix @ np.concatenate([[total], tau_cmd / v.max_thrust_n])
        u = command_for_thrust(np.clip(f, 0.0, 1.0), v.thrust_curve)
        cmd[k] = x if applied else u     # applied: the motor state at t_k (what our simulator reports)
        h = dt / substeps
        for _ in range(substeps):                             # RK4, command held
            k1 = deriv(w, x, u, supply)
            k2 = deriv(w + 0.5 * h * k1[0], x + 0.5 * h * k1[1], u, supply)
            k3 = deriv(w + 0.5 * h * k2[0], x + 0.5 * h * k2[1], u, supply)
            k4 = deriv(w + h * k3[0], x + h * k3[1], u, supply)
            w = w + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            x = x + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    ones = np.ones(n, dtype=bool)
    rpm, rpm_ok = esc.on_grid(t, thrusts, v.max_thrust_n, np.random.default_rng(seed + 1000)) if esc else (None, None)
    return FlightData(t_s=t, dt_s=dt, gyro_rad_s=gyro, accel_m_s2=accel, imu_ok=ones, outputs=cmd, outputs_ok=ones,
                      height_m=np.full(n, 1.0), height_ok=ones, attitude_rad=None,
                      voltage_v=volt if bat is not None else None, voltage_source="synthetic" if bat is not None else "",
                      rotor_rpm=rpm, rotor_ok=rpm_ok, rotor_source="synthetic ESC" if esc else "")
