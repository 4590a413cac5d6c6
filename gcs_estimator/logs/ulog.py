"""PX4 ULog (``.ulg``) via pyulog.

Topics (instance 0), times in µs since boot from each message's own ``timestamp`` (``timestamp_sample``
where the topic has one: when the sample was taken):
- IMU: ``sensor_combined`` gyro_rad[3] (at ``timestamp``), accelerometer_m_s2[3] (at ``timestamp`` +
  ``accelerometer_timestamp_relative``); without it ``vehicle_angular_velocity`` xyz + ``vehicle_acceleration`` xyz;
- attitude: ``vehicle_attitude`` q[4] (w, x, y, z);
- position: ``vehicle_local_position`` z (NED, m);
- outputs: ``actuator_motors`` control[i] (normalized thrust, after PX4's allocation) for command =
  "normalized", ``actuator_outputs`` output[i] (PWM µs, after PX4's thrust model THR_MDL_FAC) for "pwm";
- battery voltage: ``battery_status`` voltage_v (V; else voltage_filtered_v, which older PX4 logs; samples
  at 0 V, a battery not connected, left out);
- rotor speed (the rpm motor model): ``esc_status`` esc[i].esc_rpm (rpm, motor i in output order) at the topic's
  ``timestamp`` (when it was published: it has no ``timestamp_sample``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gcs_estimator.identification.dataset import LogTopics
from gcs_estimator.identification.resample import Series, median_period_s
from gcs_estimator.logs import rotor_speed as rs
from gcs_estimator.logs.common import imu_series, quat_to_rpy

_REL_INVALID = 2147483647    # sensor_combined.accelerometer_timestamp_relative "invalid"
OUTPUT_GAP_PERIODS = 5.0


def _topic(ulog, name: str):
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0:
            return d.data
    return None


def _t_s(d: dict) -> np.ndarray:
    t = d["timestamp_sample"] if "timestamp_sample" in d and np.any(d["timestamp_sample"]) else d["timestamp"]
    return np.asarray(t, dtype=float) * 1e-6


def _cols(d: dict, fmt: str, n: int) -> np.ndarray | None:
    names = [fmt.format(i) for i in range(n)]
    if not all(k in d for k in names):
        return None
    return np.column_stack([np.asarray(d[k], dtype=float) for k in names])


def _imu(ulog, out: LogTopics) -> None:
    sc = _topic(ulog, "sensor_combined")
    if sc is not None:
        t = np.asarray(sc["timestamp"], dtype=float)
        rel = np.asarray(sc["accelerometer_timestamp_relative"], dtype=float)
        rel = np.where(rel == _REL_INVALID, 0.0, rel)
        out.imu = imu_series(t * 1e-6, _cols(sc, "gyro_rad[{}]", 3), (t + rel) * 1e-6,
                             _cols(sc, "accelerometer_m_s2[{}]", 3))
        out.source += "sensor_combined"
        return
    av, ac = _topic(ulog, "vehicle_angular_velocity"), _topic(ulog, "vehicle_acceleration")
    if av is not None and ac is not None:
        out.imu = imu_series(_t_s(av), _cols(av, "xyz[{}]", 3), _t_s(ac), _cols(ac, "xyz[{}]", 3))
        out.source += "vehicle_angular_velocity + vehicle_acceleration"
        return
    out.missing.append("no IMU in LOG (sensor_combined, or vehicle_angular_velocity + vehicle_acceleration)")


def _outputs(ulog, out: LogTopics, command: str, n: int) -> None:
    name, fmt, other = (("actuator_motors", "control[{}]", "actuator_outputs") if command == "normalized"
                        else ("actuator_outputs", "output[{}]", "actuator_motors"))
    d = _topic(ulog, name)
    vals = _cols(d, fmt, n) if d is not None else None
    if vals is None:
        hint = (f" (the log has {other}: use command = '{'pwm' if command == 'normalized' else 'normalized'}')"
                if _topic(ulog, other) is not None else "")
        out.missing.append(f"no actuator outputs in LOG: no {name} with {n} outputs{hint}")
        return
    t = np.asarray(d["timestamp"], dtype=float) * 1e-6      # a command acts from when it was published
    out.outputs = Series(t, vals, hold=True, max_gap_s=OUTPUT_GAP_PERIODS * median_period_s(t))
    out.output_kind = command
    out.source += f", {name} ({1.0 / median_period_s(t):.0f} Hz)"


def _voltage(ulog, out: LogTopics) -> None:
    d = _topic(ulog, "battery_status")
    field = next((f for f in ("voltage_v", "voltage_filtered_v") if d is not None and f in d), None)
    if field is None:
        return
    t, v = np.asarray(d["timestamp"], dtype=float) * 1e-6, np.asarray(d[field], dtype=float)
    keep = v > 0.0
    if keep.any():
        out.voltage = Series(t[keep], v[keep, None])
        out.voltage_source = f"battery_status {field}"
        out.source += f", battery_status ({field})"


def _rotor(ulog, out: LogTopics, n: int) -> None:
    d = _topic(ulog, "esc_status")
    rpm = _cols(d, "esc[{}].esc_rpm", n) if d is not None else None
    s = rs.from_columns(np.asarray(d["timestamp"], dtype=float) * 1e-6, rpm) if rpm is not None else None
    if s is not None:
        out.rotor, out.rotor_source = s, "esc_status esc_rpm"
        out.source += f", {rs.source_line('esc_status', s)}"


def read_ulog(path: Path, command: str, n_outputs: int) -> LogTopics:
    from pyulog import ULog

    ulog = ULog(str(path))
    out = LogTopics(source="ULog ")
    _imu(ulog, out)
    att = _topic(ulog, "vehicle_attitude")
    if att is not None and (q := _cols(att, "q[{}]", 4)) is not None:
        out.attitude = Series(_t_s(att), quat_to_rpy(q))
    pos = _topic(ulog, "vehicle_local_position")
    if pos is not None and "z" in pos:
        out.position = Series(_t_s(pos), np.asarray(pos["z"], dtype=float)[:, None])
    else:
        out.notes.append("no vehicle_local_position: airborne judged from the thrust")
    _outputs(ulog, out, command, n_outputs)
    _voltage(ulog, out)
    _rotor(ulog, out, n_outputs)
    ver = ulog.msg_info_dict.get("ver_hw", "")
    if ver:
        out.notes.append(f"PX4 hardware {ver}, SYS_AUTOSTART {ulog.initial_parameters.get('SYS_AUTOSTART', '?')}")
    return out
