"""Rotor speed (rpm per motor) from the messages that carry it, one row per ESC sample (the rpm motor model,
identification/rotor.py): shared by the log readers and ``listen``.

- MAVLink RAW_RPM (common.xml): ``index`` (the motor, 0-based, in output order) and ``frequency`` (rpm), one
  message per motor; a row is complete once every motor has been heard since the last row, and takes the
  time of its first message (a motor lost is a gap, not a stale value);
- MAVLink ESC_TELEMETRY_1_TO_4 (ardupilotmega.xml): ``rpm[0..3]`` (rpm), four motors in one message;
- PX4 ULog ``esc_status``: ``esc[i].esc_rpm`` (rpm) at the topic's ``timestamp``;
- ArduPilot DataFlash ``ESC``: ``RPM`` (rpm) per ``Instance`` (0-based), at each record's TimeUS.

Neither MAVLink message carries a time stamp: each sample is stamped when it was heard (the vehicle time of
the last IMU message before it, as the other stamp-less messages are), not when the ESC measured. A stream
asked for faster than the ESC telemetry repeats its latest sample: a row equal to the previous one is that
repetition and is dropped (``dedupe``), so that a sample keeps the time it was first heard.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_estimator.identification.resample import Series

RAW_RPM = "RAW_RPM"
ESC_TELEMETRY = "ESC_TELEMETRY_1_TO_4"
ESC_TELEMETRY_MOTORS = 4


class RotorRows:
    """Assembles rows of ``n`` rotor speeds (rpm) as messages come, in time order."""

    def __init__(self, n: int, dedupe: bool = True) -> None:
        self.n, self.dedupe = n, dedupe
        self._pending: dict[int, float] = {}
        self._pending_t = math.nan
        self._last: tuple | None = None
        self.t: list[float] = []
        self.rows: list[tuple] = []
        self.repeats = 0

    def _emit(self, t: float, row: tuple) -> tuple | None:
        if self.dedupe and row == self._last:
            self.repeats += 1
            return None
        self._last = row
        self.t.append(t)
        self.rows.append(row)
        return row

    def whole(self, t: float, rpm) -> tuple | None:
        """A message with every motor's speed (ESC_TELEMETRY_1_TO_4); the new row, or None (too few motors,
        or a repetition)."""
        if len(rpm) < self.n:
            return None
        return self._emit(t, tuple(float(r) for r in rpm[:self.n]))

    def one(self, t: float, index: int, rpm: float) -> tuple | None:
        """One motor's speed (RAW_RPM, DataFlash ESC); the row it completes, or None."""
        if not 0 <= index < self.n:
            return None
        if index in self._pending:                 # a motor heard twice before the row was complete
            self._pending.clear()
        if not self._pending:
            self._pending_t = t
        self._pending[index] = float(rpm)
        if len(self._pending) < self.n:
            return None
        row = tuple(self._pending[i] for i in range(self.n))
        self._pending.clear()
        return self._emit(self._pending_t, row)

    def series(self) -> Series | None:
        """The rows so far as a (k, n) series (None: fewer than two)."""
        if len(self.t) < 2:
            return None
        return Series(np.array(self.t, dtype=float), np.array(self.rows, dtype=float))


def from_columns(t_s: np.ndarray, rpm: np.ndarray) -> Series | None:
    """A log topic that holds every motor's speed per record (ULog esc_status): rows with a finite value."""
    keep = np.all(np.isfinite(rpm), axis=1)
    if keep.sum() < 2:
        return None
    return Series(np.asarray(t_s, dtype=float)[keep], np.asarray(rpm, dtype=float)[keep])


def source_line(name: str, s: Series) -> str:
    """``RAW_RPM (25 Hz)``: what the rotor speed was read from."""
    d = np.diff(s.t_s)
    d = d[d > 0]
    return f"{name} ({1.0 / float(np.median(d)):.0f} Hz)" if d.size else name
