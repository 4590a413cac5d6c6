"""A minimal PX4 ULog (.ulg) writer for the tests, read back with pyulog.

pyulog (1.3) writes a ULog only from one it has parsed (``ULog.write_ulog``), so this packs the file format
itself (the ULog file-format spec: 16-byte header ``ULog\\x01\\x12\\x35`` + version + start time µs; a flag-bits
message 'B'; format messages 'F' ``name:type field;...`` (nested types allowed); subscriptions 'A' multi_id,
msg_id, name; data 'D' msg_id + the fields packed little-endian, no padding). Topics and fields as PX4 logs
them, only those the reader takes: sensor_combined (gyro_rad[3], accelerometer_timestamp_relative,
accelerometer_m_s2[3]), actuator_motors (control[12]), esc_status (esc_count, esc[8] of esc_report: esc_rpm).
"""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

FORMATS = {
    "sensor_combined": "uint64_t timestamp;float[3] gyro_rad;uint32_t gyro_integral_dt;"
                       "int32_t accelerometer_timestamp_relative;float[3] accelerometer_m_s2;",
    "actuator_motors": "uint64_t timestamp;uint64_t timestamp_sample;float[12] control;",
    "esc_report": "uint64_t timestamp;uint32_t esc_errorcount;int32_t esc_rpm;float esc_voltage;",
    "esc_status": "uint64_t timestamp;uint16_t counter;uint8_t esc_count;esc_report[8] esc;",
}
TOPICS = ("sensor_combined", "actuator_motors", "esc_status")       # msg_id = index


def _msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(path: Path, t_s: np.ndarray, gyro: np.ndarray, accel: np.ndarray, motors: np.ndarray,
               esc_idx: np.ndarray, esc_rpm: np.ndarray) -> Path:
    """sensor_combined and actuator_motors at every sample of ``t_s`` (s), esc_status at the samples
    ``esc_idx`` with rows ``esc_rpm`` (rpm, 4 motors)."""
    us = np.round(np.asarray(t_s) * 1e6).astype(np.int64)
    out = [b"ULog\x01\x12\x35" + struct.pack("<BQ", 1, int(us[0])),
           _msg(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))]
    out += [_msg(b"F", f"{name}:{fmt}".encode()) for name, fmt in FORMATS.items()]
    out += [_msg(b"A", struct.pack("<BH", 0, i) + name.encode()) for i, name in enumerate(TOPICS)]
    esc_at = {int(k): j for j, k in enumerate(esc_idx)}
    for k, u in enumerate(us):
        u = int(u)
        out.append(_msg(b"D", struct.pack("<HQ3fIi3f", 0, u, *gyro[k], 4000, 0, *accel[k])))
        out.append(_msg(b"D", struct.pack("<HQQ12f", 1, u, u, *motors[k, :4], *([0.0] * 8))))
        if k in esc_at:
            reports = b"".join(struct.pack("<QIif", u, 0, int(round(r)), 16.0) for r in esc_rpm[esc_at[k]])
            reports += bytes(struct.calcsize("<QIif") * (8 - esc_rpm.shape[1]))
            out.append(_msg(b"D", struct.pack("<HQHB", 2, u, k & 0xFFFF, esc_rpm.shape[1]) + reports))
    Path(path).write_bytes(b"".join(out))
    return Path(path)
