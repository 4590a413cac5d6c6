"""MAVLink telemetry log (``.tlog``) via pymavlink mavutil.

The vehicle is the system id that sends the most IMU messages. Messages and units (MAVLink common set):
- IMU: HIGHRES_IMU (time_usec; rad/s, m/s²) — else SCALED_IMU (time_boot_ms; mG, mrad/s) — else RAW_IMU
  (time_usec; mG, mrad/s as common.xml gives them);
- ATTITUDE (time_boot_ms; rad), LOCAL_POSITION_NED (time_boot_ms; z m, NED);
- outputs: ACTUATOR_OUTPUT_STATUS actuator[0..] (time_usec; normalized) for command = "normalized",
  SERVO_OUTPUT_RAW servo1_raw.. (time_usec, uint32; µs; port 0 = outputs 1–8, port 1 = 9–16) for "pwm";
- battery voltage: SYS_STATUS voltage_battery (mV) — else BATTERY_STATUS id 0, the sum of its cells (mV);
- landed state: EXTENDED_SYS_STATE landed_state (airborne only while IN_AIR, as ``listen`` judges it);
- rotor speed (the rpm motor model): RAW_RPM index/frequency, else ESC_TELEMETRY_1_TO_4 rpm (logs/rotor_speed.py).
  None of these carries a stamp: each sample takes the stamp of the last IMU message before it in the log
  (as ``listen`` does live).
Time comes from those fields, never from the log's record stamps — except to put a topic stamped in UNIX
time on the same clock as one stamped since boot (the median offset of the record stamps), which is noted.
Counters that wrap (uint32 ms and µs) are unwrapped.
"""

from __future__ import annotations

import os
from collections import defaultdict
from pathlib import Path

import numpy as np

from gcs_estimator.identification.dataset import LogTopics
from gcs_estimator.identification.resample import Series, median_period_s
from gcs_estimator.logs import rotor_speed as rs
from gcs_estimator.logs.common import (EPOCH_US, MG_TO_M_S2, MRAD_TO_RAD, battery_status_voltage_v, imu_series,
                                       sys_status_voltage_v, unwrap_counter)

IMU_TYPES = ("HIGHRES_IMU", "SCALED_IMU", "RAW_IMU")
VOLTAGE_TYPES = {"SYS_STATUS": sys_status_voltage_v, "BATTERY_STATUS": battery_status_voltage_v}
UNSTAMPED = set(VOLTAGE_TYPES) | {"EXTENDED_SYS_STATE", rs.RAW_RPM, rs.ESC_TELEMETRY}
WANTED = UNSTAMPED | set(IMU_TYPES) | {"ATTITUDE", "LOCAL_POSITION_NED", "ACTUATOR_OUTPUT_STATUS",
                                                "SERVO_OUTPUT_RAW", "HEARTBEAT"}
HIGHRES_ACCEL_GYRO = 0b111111
OUTPUT_GAP_PERIODS = 5.0


def _collect(path: Path) -> dict[int, dict[str, list]]:
    """sysid → message type → [(record time s, message)]."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    mlog = mavutil.mavlink_connection(str(path), robust_parsing=True)
    out: dict[int, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    last_imu: dict[int, float] = {}          # sysid → its latest IMU stamp, s (the stamp-less messages' time)
    try:
        while (m := mlog.recv_msg()) is not None:
            t = m.get_type()
            if t not in WANTED:
                continue
            sysid = m.get_srcSystem()
            if t in IMU_TYPES:
                last_imu[sysid] = m.time_boot_ms * 1e-3 if t == "SCALED_IMU" else m.time_usec * 1e-6
            if t in UNSTAMPED:
                if sysid in last_imu:
                    out[sysid][t].append((last_imu[sysid], m))
                continue
            out[sysid][t].append((float(getattr(m, "_timestamp", 0.0)), m))
    finally:
        mlog.close()
    return out


UINT32_US_S = 2.0 ** 32 * 1e-6     # s, period of a uint32 µs counter (about 71.6 min)


def _times(recs: list, field: str) -> tuple[np.ndarray, np.ndarray]:
    """(message time s, record time s): the message's own stamp, unwrapped, and the log's."""
    raw = np.array([float(getattr(m, field)) for _, m in recs])
    rec = np.array([r for r, _ in recs])
    if field == "time_boot_ms":
        return unwrap_counter(raw, 2.0 ** 32) * 1e-3, rec
    if raw.size and np.nanmedian(raw) < 2.0 ** 32:                 # uint32 µs (SERVO_OUTPUT_RAW) or small
        raw = unwrap_counter(raw, 2.0 ** 32)
    return raw * 1e-6, rec


def align_wraps(t_s: np.ndarray, t_ref_s: np.ndarray, period_s: float = UINT32_US_S) -> np.ndarray:
    """A uint32 µs clock that wrapped before the log began (a vehicle up for more than 71.6 min) lags the
    IMU's by whole periods: shift it by the number of periods that brings it onto the IMU's span."""
    if t_s.size == 0 or t_ref_s.size == 0:
        return t_s
    n = round((float(np.median(t_ref_s)) - float(np.median(t_s))) / period_s)
    return t_s + n * period_s


class _Clock:
    """Puts every topic on the IMU's time base (boot or UNIX) through the record stamps when they differ."""

    def __init__(self, t_imu: np.ndarray, rec_imu: np.ndarray, out: LogTopics) -> None:
        self.epoch = bool(np.median(t_imu) * 1e6 > EPOCH_US)
        self.offset = float(np.median(rec_imu - t_imu))
        self.t_imu = t_imu
        self.out = out

    def __call__(self, name: str, t: np.ndarray, rec: np.ndarray) -> np.ndarray:
        if t.size == 0 or bool(np.median(t) * 1e6 > EPOCH_US) == self.epoch:
            return t
        self.out.notes.append(f"{name} is stamped on another time base than the IMU: aligned through the log's "
                              "record stamps (their jitter adds to its delay)")
        return t + float(np.median(rec - t)) - self.offset


def _imu(msgs: dict, out: LogTopics):
    for kind in IMU_TYPES:
        recs = msgs.get(kind, [])
        if kind == "HIGHRES_IMU":
            full = [r for r in recs if (r[1].fields_updated & HIGHRES_ACCEL_GYRO) == HIGHRES_ACCEL_GYRO]
            recs = full or recs
        if not recs:
            continue
        t, rec = _times(recs, "time_boot_ms" if kind == "SCALED_IMU" else "time_usec")
        ms = [m for _, m in recs]
        g = np.array([[m.xgyro, m.ygyro, m.zgyro] for m in ms], dtype=float)
        a = np.array([[m.xacc, m.yacc, m.zacc] for m in ms], dtype=float)
        if kind != "HIGHRES_IMU":
            g, a = g * MRAD_TO_RAD, a * MG_TO_M_S2
        out.imu = imu_series(t, g, t, a)
        out.source += kind
        return t, rec
    out.missing.append("no IMU in LOG (HIGHRES_IMU, SCALED_IMU or RAW_IMU)")
    return None


def _outputs(msgs: dict, out: LogTopics, clock: _Clock, command: str, n: int) -> None:
    if command == "normalized":
        recs = msgs.get("ACTUATOR_OUTPUT_STATUS", [])
        recs = [r for r in recs if len(r[1].actuator) >= n]
        name, field = "ACTUATOR_OUTPUT_STATUS", "time_usec"
        vals = np.array([list(m.actuator[:n]) for _, m in recs], dtype=float).reshape(-1, n)
    else:
        recs = [r for r in msgs.get("SERVO_OUTPUT_RAW", []) if getattr(r[1], "port", 0) == 0]
        name, field = "SERVO_OUTPUT_RAW", "time_usec"
        vals = np.array([[getattr(m, f"servo{i + 1}_raw") for i in range(n)] for _, m in recs],
                        dtype=float).reshape(-1, n)
    if not recs:
        other = "SERVO_OUTPUT_RAW" if command == "normalized" else "ACTUATOR_OUTPUT_STATUS"
        hint = f" (the log has {other}: use command = '{'pwm' if command == 'normalized' else 'normalized'}')" \
            if msgs.get(other) else ""
        out.missing.append(f"no actuator outputs in LOG: no {name}{hint}")
        return
    t, rec = _times(recs, field)
    t = clock(name, t, rec)
    if command == "pwm" and not clock.epoch:            # SERVO_OUTPUT_RAW.time_usec is a uint32
        t = align_wraps(t, clock.t_imu)
    out.outputs = Series(t, vals, hold=True, max_gap_s=OUTPUT_GAP_PERIODS * median_period_s(t))
    out.output_kind = command
    out.source += f", {name} ({1.0 / median_period_s(t):.0f} Hz)"


def read_tlog(path: Path, command: str, n_outputs: int) -> LogTopics:
    systems = _collect(path)
    out = LogTopics(source="tlog ")
    if not systems:
        out.missing.append("no IMU in LOG (no MAVLink message the identification uses)")
        return out
    sysid = max(systems, key=lambda s: sum(len(systems[s].get(k, [])) for k in IMU_TYPES))
    msgs = systems[sysid]
    if len(systems) > 1:
        out.notes.append(f"systems {sorted(systems)} in the log: identifying system {sysid}")
    imu = _imu(msgs, out)
    if imu is None:
        return out
    clock = _Clock(imu[0], imu[1], out)
    if msgs.get("ATTITUDE"):
        t, rec = _times(msgs["ATTITUDE"], "time_boot_ms")
        out.attitude = Series(clock("ATTITUDE", t, rec),
                              np.array([[m.roll, m.pitch, m.yaw] for _, m in msgs["ATTITUDE"]], dtype=float))
    if msgs.get("LOCAL_POSITION_NED"):
        t, rec = _times(msgs["LOCAL_POSITION_NED"], "time_boot_ms")
        out.position = Series(clock("LOCAL_POSITION_NED", t, rec),
                              np.array([[m.z] for _, m in msgs["LOCAL_POSITION_NED"]], dtype=float))
    else:
        out.notes.append("no LOCAL_POSITION_NED: airborne judged from the thrust")
    _outputs(msgs, out, clock, command, n_outputs)
    _voltage(msgs, out)
    _rotor(msgs, out, n_outputs)
    if msgs.get("EXTENDED_SYS_STATE"):
        recs = msgs["EXTENDED_SYS_STATE"]
        out.landed = Series(np.array([t for t, _ in recs]), np.array([[m.landed_state] for _, m in recs], dtype=float),
                            hold=True)
    return out


def _voltage(msgs: dict, out: LogTopics) -> None:
    for name, get in VOLTAGE_TYPES.items():
        recs = [(t, get(m)) for t, m in msgs.get(name, []) if name == "SYS_STATUS" or m.id == 0]
        recs = [(t, v) for t, v in recs if v is not None]
        if recs:
            t = np.array([r[0] for r in recs])
            out.voltage = Series(t, np.array([[r[1]] for r in recs]))
            out.voltage_source = f"{name} {'voltage_battery' if name == 'SYS_STATUS' else 'voltages'}"
            out.source += f", {name} (battery voltage)"
            return


def _rotor(msgs: dict, out: LogTopics, n: int) -> None:
    """Rotor speed, stamped like the other stamp-less messages (the last IMU stamp before each)."""
    for name in (rs.RAW_RPM, rs.ESC_TELEMETRY):
        rows = rs.RotorRows(n)
        for t, m in msgs.get(name, []):
            if name == rs.RAW_RPM:
                rows.one(t, int(m.index), float(m.frequency))
            else:
                rows.whole(t, list(m.rpm))
        s = rows.series()
        if s is not None:
            out.rotor, out.rotor_source = s, name
            out.source += f", {rs.source_line(name, s)}"
            return
