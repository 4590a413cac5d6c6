"""A minimal ArduPilot DataFlash (.bin) writer for the tests, built on pymavlink's own DataFlash tooling.

pymavlink (2.4.x) ships no DataFlash writer, but its reader carries the encoders: ``DFReader.DFFormat``
describes a record type (name, format characters, columns) and ``DFReader_binary.make_format_msgbuf`` /
``make_msgbuf`` pack the FMT record and a data record (header 0xA3 0x95, type byte, little-endian
payload) exactly as DFReader parses them. This module only calls those two with the record layouts of
ArduPilot's IMU, ATT, RCOU, BAT and ESC messages (the columns identify reads; ATT angles in centidegrees 'c'
as ArduPilot logs them; BAT as AP_BattMonitor's log_BAT: TimeUS, Inst, Volt, VoltR, Curr, CurrTot, EnrgTot,
Temp in centidegrees, Res; ESC as AP_ESC_Telem's log_Esc: TimeUS, Instance, RPM, RawRPM, Volt, Curr, Temp
and MotTemp in centidegrees, CTot, Err).
"""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
from pymavlink import DFReader

FMT = DFReader.DFFormat(0x80, "FMT", 89, "BBnNZ", "Type,Length,Name,Format,Columns")
LAYOUTS = {   # name: (type id, format, columns) — ArduPilot's own names and format characters
    "IMU": (100, "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"),
    "ATT": (101, "Qcccccc", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw"),
    "RCOU": (102, "QHHHHHHHH", "TimeUS,C1,C2,C3,C4,C5,C6,C7,C8"),
    "BAT": (103, "QBfffffcf", "TimeUS,Inst,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res"),
    "ESC": (104, "QBffffcfcf", "TimeUS,Instance,RPM,RawRPM,Volt,Curr,Temp,CTot,MotTemp,Err"),
}


class DataFlashWriter:
    def __init__(self, path: Path) -> None:
        self._f = open(path, "wb")
        self._packer = SimpleNamespace(formats={0x80: FMT})          # what make_format_msgbuf reads
        self.formats = {}
        for name, (tid, fmt, cols) in LAYOUTS.items():
            f = DFReader.DFFormat(tid, name, 0, fmt, cols)
            self.formats[name] = f
            self._f.write(DFReader.DFReader_binary.make_format_msgbuf(self._packer, f))

    def write(self, name: str, values: list) -> None:
        f = self.formats[name]
        packed = [int(round(v / m)) if m is not None else v for v, m in zip(values, f.msg_mults)]
        self._f.write(DFReader.DFReader_binary.make_msgbuf(self._packer, f, packed))

    def close(self) -> None:
        self._f.close()


def write_flight(path: Path, t_s: np.ndarray, gyro: np.ndarray, accel: np.ndarray, pwm_us: np.ndarray,
                 rpy_rad: np.ndarray | None = None, volt: np.ndarray | None = None,
                 esc: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    """IMU, ATT and RCOU records, time-ordered, from arrays on one clock (TimeUS = t_s·1e6); with ``volt``
    (V per sample) a BAT record of instance 0 every 25th sample and one of instance 1 (another pack, 3 V);
    with ``esc`` = (sample indices, rpm rows) one ESC record per motor at each of those samples."""
    esc_at = {int(k): j for j, k in enumerate(esc[0])} if esc is not None else {}
    w = DataFlashWriter(path)
    rpy = np.degrees(rpy_rad) if rpy_rad is not None else np.zeros((t_s.size, 3))
    try:
        for k in range(t_s.size):
            us = int(round(t_s[k] * 1e6))
            w.write("IMU", [us, 0, *gyro[k], *accel[k]])
            w.write("ATT", [us, rpy[k, 0], rpy[k, 0], rpy[k, 1], rpy[k, 1], rpy[k, 2], rpy[k, 2]])
            w.write("RCOU", [us, *[int(round(v)) for v in pwm_us[k, :4]], 0, 0, 0, 0])
            if volt is not None and k % 25 == 0:
                w.write("BAT", [us, 0, float(volt[k]), float(volt[k]) + 0.3, 14.0, 0.0, 0.0, 25.0, 0.02])
                w.write("BAT", [us, 1, 3.0, 3.0, 0.0, 0.0, 0.0, 25.0, 0.0])
            if k in esc_at:
                for i, rpm in enumerate(esc[1][esc_at[k]]):
                    w.write("ESC", [us + i, i, float(rpm), float(rpm), 16.0, 3.0, 30.0, 0.0, 40.0, 0.0])
    finally:
        w.close()
    return path
