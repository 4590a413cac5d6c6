"""Seeded sensor models producing the contract's telemetry values from the true state.

Each measurement = truth + constant bias (from config) + white Gaussian noise of the
configured std, drawn from the `numpy.random.Generator` passed in (seeded from config /
--seed by the caller). Pure apart from advancing that generator.

* HIGHRES_IMU: gyro = ω_b + b_g + n (gyro_noise_rad_s), accel = f_b + b_a + n (accel_noise_m_s2).
* ATTITUDE: roll, pitch, yaw + n (attitude_noise_rad), yaw wrapped to (−π, π];
  body rates = ω_b + n (gyro_noise_rad_s), *without* gyro bias (an autopilot publishes
  bias-corrected rates there), drawn independently of the IMU sample.
* LOCAL_POSITION_NED: pos + n (position_noise_m), vel + n (velocity_noise_m_s).
"""

from __future__ import annotations

import math

import numpy as np

from .config import SensorConfig
from .physics import OMEGA, POS, QUAT, VEL, quat_to_euler_zyx


def _wrap_pi(a: float) -> float:
    a = math.remainder(a, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


class Sensors:
    def __init__(self, cfg: SensorConfig, rng: np.random.Generator):
        self.cfg = cfg
        self._rng = rng
        self._gyro_bias = np.asarray(cfg.gyro_bias_rad_s, dtype=float)
        self._accel_bias = np.asarray(cfg.accel_bias_m_s2, dtype=float)

    def imu(self, state, specific_force_b) -> tuple[np.ndarray, np.ndarray]:
        """(gyro_b rad/s (3), accel_b m/s² (3)), FRD body."""
        s = np.asarray(state, dtype=float)
        n = self._rng.standard_normal(6)
        gyro = s[OMEGA] + self._gyro_bias + self.cfg.gyro_noise_rad_s * n[:3]
        accel = (np.asarray(specific_force_b, dtype=float) + self._accel_bias
                 + self.cfg.accel_noise_m_s2 * n[3:])
        return gyro, accel

    def attitude(self, state) -> tuple[float, float, float, float, float, float]:
        """(roll, pitch, yaw rad, p, q, r rad/s)."""
        s = np.asarray(state, dtype=float)
        roll, pitch, yaw = quat_to_euler_zyx(s[QUAT])
        n = self._rng.standard_normal(6)
        a = self.cfg.attitude_noise_rad
        g = self.cfg.gyro_noise_rad_s
        p, q, r = s[OMEGA]
        return (roll + a * n[0], pitch + a * n[1], _wrap_pi(yaw + a * n[2]),
                float(p + g * n[3]), float(q + g * n[4]), float(r + g * n[5]))

    def local_position(self, state) -> tuple[np.ndarray, np.ndarray]:
        """(pos_ned m (3), vel_ned m/s (3))."""
        s = np.asarray(state, dtype=float)
        n = self._rng.standard_normal(6)
        return (s[POS] + self.cfg.position_noise_m * n[:3],
                s[VEL] + self.cfg.velocity_noise_m_s * n[3:])
