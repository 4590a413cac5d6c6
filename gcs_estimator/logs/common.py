"""Small conversions shared by the log readers."""

from __future__ import annotations

import numpy as np

from gcs_estimator.identification.resample import Series

MG_TO_M_S2 = 9.80665e-3      # MAVLink SCALED_IMU / RAW_IMU acceleration unit mG
MRAD_TO_RAD = 1e-3           # MAVLink SCALED_IMU / RAW_IMU angular rate unit mrad/s
EPOCH_US = 1e15              # a time_usec above this (2001) is UNIX time, below it time since boot
UINT16_MAX = 65535           # MAVLink's "unknown" / "unused" for uint16 voltages


def sys_status_voltage_v(msg) -> float | None:
    """SYS_STATUS.voltage_battery in V, None when unknown."""
    mv = int(msg.voltage_battery)
    return mv * 1e-3 if 0 < mv < UINT16_MAX else None


def battery_status_voltage_v(msg) -> float | None:
    """BATTERY_STATUS: the pack's voltage (V) as the sum of the cells it reports, None when none is reported."""
    cells = [v for v in msg.voltages if 0 < v < UINT16_MAX]
    cells += [v for v in getattr(msg, "voltages_ext", None) or () if 0 < v < UINT16_MAX]
    return sum(cells) * 1e-3 if cells else None


def unwrap_counter(t: np.ndarray, modulus: float) -> np.ndarray:
    """An unsigned counter that wraps (uint32 ms or µs) made monotonic: add ``modulus`` at each big drop."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return t
    drops = np.diff(t) < -0.5 * modulus
    return t + modulus * np.concatenate([[0], np.cumsum(drops)])


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternions w, x, y, z (body → NED) → (n, 3) roll, pitch, yaw rad (ZYX)."""
    w, x, y, z = (q[:, i] for i in range(4))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.column_stack([roll, pitch, yaw])


def imu_series(t_gyro_s, gyro, t_accel_s, accel, delay_s: float = 0.0) -> Series:
    """Gyro and accelerometer as one (n, 6) series on the gyro's times (accel interpolated to them)."""
    t_gyro_s = np.asarray(t_gyro_s, dtype=float)
    t_accel_s = np.asarray(t_accel_s, dtype=float)
    gyro, accel = np.asarray(gyro, dtype=float), np.asarray(accel, dtype=float)
    if t_accel_s.shape == t_gyro_s.shape and np.array_equal(t_accel_s, t_gyro_s):
        acc = accel
    else:
        order = np.argsort(t_accel_s)
        acc = np.column_stack([np.interp(t_gyro_s, t_accel_s[order], accel[order, j]) for j in range(3)])
    return Series(t_gyro_s, np.hstack([gyro, acc]), delay_s=delay_s)
