"""What a flight log gives the pipeline (:class:`LogTopics`: topics with their own clocks) and the same on
the IMU clock (:class:`FlightData`: one uniform grid, every signal resampled, a validity mask each).

Frames and units at this boundary: body rates rad/s and specific force m/s² in FRD; attitude
(roll, pitch, yaw) rad; position NED m (only its down component is used, as height = −(z − z_ground));
motor outputs in the log's own units (PWM µs or 0..1), one column per output in the vehicle's order;
battery voltage V (the pack's, under load), interpolated like the rates and held at its ends; rotor speed
rpm per motor (ESC telemetry, 10–50 Hz), interpolated, invalid beyond ``ROTOR_MAX_GAP_PERIODS`` of its period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from gcs_estimator.identification.resample import Series, median_period_s, resample, uniform_clock

IMU_MAX_GAP_PERIODS = 5.0       # an IMU gap longer than this many periods is a hole, not jitter
GROUND_WINDOW_S = 1.0           # the height reference: median down-position over the log's first second
LANDED_IN_AIR = 2               # MAV_LANDED_STATE_IN_AIR
ROTOR_MAX_GAP_PERIODS = 3.0     # a rotor-speed gap longer than this many of its periods is a hole


@dataclass
class LogTopics:
    """Topics read from a log, each on its own clock (seconds)."""

    imu: Series | None = None               # values (n, 6): gyro x, y, z rad/s, accel x, y, z m/s² (FRD)
    attitude: Series | None = None          # values (n, 3): roll, pitch, yaw rad
    position: Series | None = None          # values (n, 1): down position m (NED z)
    outputs: Series | None = None           # values (n, m): motor outputs, log units
    output_kind: str = ""                   # "pwm" | "normalized" (what ``outputs`` holds)
    voltage: Series | None = None           # values (n, 1): battery voltage V
    landed: Series | None = None            # values (n, 1): MAV_LANDED_STATE (held)
    voltage_source: str = ""                # e.g. "SYS_STATUS voltage_battery"
    rotor: Series | None = None             # values (n, m): rotor speed rpm per motor (ESC telemetry)
    rotor_source: str = ""                  # e.g. "RAW_RPM"
    source: str = ""                        # e.g. "ULog sensor_combined, actuator_motors, ..."
    missing: list[str] = field(default_factory=list)   # one line per needed message the log lacks
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class FlightData:
    t_s: np.ndarray                    # (N,) s, the IMU clock (uniform)
    dt_s: float
    gyro_rad_s: np.ndarray             # (N, 3)
    accel_m_s2: np.ndarray             # (N, 3)
    imu_ok: np.ndarray                 # (N,)
    outputs: np.ndarray | None         # (N, m) log units
    outputs_ok: np.ndarray | None      # (N,)
    height_m: np.ndarray | None        # (N,) above the ground reference, z up
    height_ok: np.ndarray | None
    attitude_rad: np.ndarray | None    # (N, 3) roll, pitch, yaw (for the traces)
    voltage_v: np.ndarray | None = None   # (N,) battery voltage, V (filled beyond its span: its end values)
    voltage_source: str = ""
    in_air: np.ndarray | None = None      # (N,) the vehicle's own landed state says IN_AIR (None: not logged)
    rotor_rpm: np.ndarray | None = None   # (N, m) rotor speed, rpm (ESC telemetry, interpolated)
    rotor_ok: np.ndarray | None = None
    rotor_source: str = ""
    saturated: np.ndarray | None = None   # (N,) set by a view whose outputs are not commands (rotor.thrust_view)

    @property
    def n(self) -> int:
        return int(self.t_s.shape[0])


def _fill(values: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Invalid rows replaced by the nearest earlier valid row (else the first valid): filters stay finite."""
    if ok.all() or not ok.any():
        return values if ok.any() else np.zeros_like(values)
    idx = np.where(ok, np.arange(ok.size), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.flatnonzero(ok)[0])
    return values[idx]


def _on_grid(series: Series | None, grid: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    if series is None:
        return None, None
    v, ok = resample(series, grid)
    return _fill(v, ok), ok


def rotor_on_grid(rotor: Series | None, grid: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Rotor speed (n, m) rpm on the grid: interpolated, a gap of more than ROTOR_MAX_GAP_PERIODS invalid."""
    if rotor is None or rotor.t_s.size < 2:
        return None, None
    r = rotor.clean()
    v, ok = _on_grid(Series(r.t_s, r.values, r.delay_s, False, ROTOR_MAX_GAP_PERIODS * median_period_s(r.t_s)), grid)
    if r.t_s.size >= 4:      # a cubic spline through the samples: linear interpolation's sinc² loses 8 % at 4 Hz
        t = r.t_s - r.delay_s
        inside = (grid >= t[0]) & (grid <= t[-1])
        v[inside] = CubicSpline(t, r.values, axis=0)(grid[inside])
    return v, ok


def flight_data(topics: LogTopics) -> FlightData | None:
    """All topics on the IMU clock; None when there is no usable IMU."""
    if topics.imu is None:
        return None
    imu = topics.imu.clean()
    grid, dt = uniform_clock(imu.t_s)
    if grid.size < 3:
        return None
    imu = Series(imu.t_s, imu.values, imu.delay_s, False, IMU_MAX_GAP_PERIODS * dt)
    v, ok = resample(imu, grid)
    v = _fill(v, ok)
    out, out_ok = _on_grid(topics.outputs, grid)
    att, _ = _on_grid(topics.attitude, grid)
    height = height_ok = None
    if topics.position is not None:
        z, height_ok = _on_grid(topics.position, grid)
        if height_ok.any():
            t0 = grid[height_ok][0]
            ref = np.median(z[height_ok & (grid <= t0 + GROUND_WINDOW_S), 0])
            height = -(z[:, 0] - ref)
    in_air = None
    defined = topics.landed.values[:, 0] > 0 if topics.landed is not None else None     # 0: UNDEFINED
    if defined is not None and defined.any():
        state, ok_l = resample(Series(topics.landed.t_s[defined], topics.landed.values[defined], hold=True), grid)
        in_air = ok_l & (state[:, 0] == LANDED_IN_AIR)
    rpm, rpm_ok = rotor_on_grid(topics.rotor, grid)
    volt = resample(topics.voltage, grid)[0] if topics.voltage is not None and topics.voltage.t_s.size else None
    return FlightData(t_s=grid, dt_s=float(dt), gyro_rad_s=v[:, :3], accel_m_s2=v[:, 3:6], imu_ok=ok,
                      outputs=out, outputs_ok=out_ok, height_m=height, height_ok=height_ok, attitude_rad=att,
                      voltage_v=volt[:, 0] if volt is not None else None, voltage_source=topics.voltage_source,
                      in_air=in_air, rotor_rpm=rpm, rotor_ok=rpm_ok, rotor_source=topics.rotor_source)


def gyro_noise_std(gyro_rad_s: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(3,) white-noise std per axis from the second difference (robust: MAD): Δ²n has variance 6σ², and
    a smooth rate contributes only ω̈·dt²."""
    d2 = np.diff(gyro_rad_s, n=2, axis=0)
    m = mask[2:] & mask[1:-1] & mask[:-2]
    if m.sum() < 10:
        return np.full(3, math.nan)
    d2 = d2[m]
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return 1.4826 * mad / math.sqrt(6.0)
