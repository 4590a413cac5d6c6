"""ArduPilot DataFlash log (``.bin``) via pymavlink's DFReader.

Records (first instance), time from each record's own TimeUS (µs since boot; TimeMS in old logs):
- IMU: GyrX/Y/Z rad/s, AccX/Y/Z m/s² (FRD);
- ATT: Roll, Pitch, Yaw degrees;
- position: XKF1 (core 0) PD m (NED down) — else NKF1 PD — else POS RelHomeAlt m (up);
- outputs: RCOU C1..Cn, PWM µs (command = "pwm"; DataFlash logs no normalized outputs);
- battery voltage: BAT (instance 0: ``Inst``, ``Instance`` in older logs) Volt, V;
- rotor speed (the rpm motor model): ESC RPM (rpm) per ``Instance`` (0-based, motor order), one record per ESC;
  a row of every motor takes the TimeUS of its first record (logs/rotor_speed.py).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from gcs_estimator.identification.dataset import LogTopics
from gcs_estimator.identification.resample import Series, median_period_s
from gcs_estimator.logs import rotor_speed as rs
from gcs_estimator.logs.common import imu_series

WANTED = {"IMU", "ATT", "RCOU", "XKF1", "NKF1", "POS", "BAT", "ESC"}
OUTPUT_GAP_PERIODS = 5.0


def _first_instance(m, field: str) -> bool:
    return not hasattr(m, field) or int(getattr(m, field)) == 0


def _time_s(m) -> float:
    if hasattr(m, "TimeUS"):
        return float(m.TimeUS) * 1e-6
    return float(m.TimeMS) * 1e-3


def _collect(path: Path) -> dict[str, list]:
    from pymavlink import DFReader

    log = DFReader.DFReader_binary(str(path), zero_time_base=False)
    out: dict[str, list] = defaultdict(list)
    while (m := log.recv_msg()) is not None:
        t = m.get_type()
        if t not in WANTED:
            continue
        if t == "IMU" and not _first_instance(m, "I"):
            continue
        if t in ("XKF1", "NKF1") and not _first_instance(m, "C"):
            continue
        if t == "BAT" and not (_first_instance(m, "Inst") and _first_instance(m, "Instance")):
            continue
        out[t].append(m)
    return out


def _rotor(ms: list, out: LogTopics, n: int) -> None:
    rows = rs.RotorRows(n, dedupe=False)
    for m in ms:
        if hasattr(m, "RPM") and hasattr(m, "Instance"):
            rows.one(_time_s(m), int(m.Instance), float(m.RPM))
    s = rows.series()
    if s is not None:
        out.rotor, out.rotor_source = s, "ESC RPM"
        out.source += f", {rs.source_line('ESC', s)}"


def read_dataflash(path: Path, command: str, n_outputs: int) -> LogTopics:
    recs = _collect(path)
    out = LogTopics(source="DataFlash ")
    if recs.get("IMU"):
        ms = recs["IMU"]
        t = np.array([_time_s(m) for m in ms])
        out.imu = imu_series(t, [[m.GyrX, m.GyrY, m.GyrZ] for m in ms], t, [[m.AccX, m.AccY, m.AccZ] for m in ms])
        out.source += "IMU"
    else:
        out.missing.append("no IMU in LOG (DataFlash IMU records)")
    if recs.get("ATT"):
        ms = recs["ATT"]
        out.attitude = Series(np.array([_time_s(m) for m in ms]),
                              np.radians(np.array([[m.Roll, m.Pitch, m.Yaw] for m in ms], dtype=float)))
    for name, get in (("XKF1", lambda m: m.PD), ("NKF1", lambda m: m.PD), ("POS", lambda m: -m.RelHomeAlt)):
        ms = recs.get(name)
        if ms and all(hasattr(ms[0], f) for f in (("PD",) if name != "POS" else ("RelHomeAlt",))):
            out.position = Series(np.array([_time_s(m) for m in ms]), np.array([[get(m)] for m in ms], dtype=float))
            break
    else:
        out.notes.append("no XKF1 / NKF1 / POS: airborne judged from the thrust")
    bats = [m for m in recs.get("BAT", []) if getattr(m, "Volt", 0.0) > 0.0]
    if bats:
        out.voltage = Series(np.array([_time_s(m) for m in bats]), np.array([[m.Volt] for m in bats], dtype=float))
        out.voltage_source = "BAT Volt"
        out.source += ", BAT (battery voltage)"
    _rotor(recs.get("ESC", []), out, n_outputs)
    if command != "pwm":
        out.missing.append("no actuator outputs in LOG: DataFlash logs PWM (RCOU) only, the airframe says "
                           "command = 'normalized' (use command = 'pwm' with pwm_min_us / pwm_max_us)")
        return out
    ms = recs.get("RCOU", [])
    if not ms or not all(hasattr(ms[0], f"C{i + 1}") for i in range(n_outputs)):
        out.missing.append(f"no actuator outputs in LOG: no RCOU records with {n_outputs} channels")
        return out
    t = np.array([_time_s(m) for m in ms])
    vals = np.array([[getattr(m, f"C{i + 1}") for i in range(n_outputs)] for m in ms], dtype=float)
    out.outputs = Series(t, vals, hold=True, max_gap_s=OUTPUT_GAP_PERIODS * median_period_s(t))
    out.output_kind = "pwm"
    out.source += f", RCOU ({1.0 / median_period_s(t):.0f} Hz)"
    return out
