"""One vehicle's messages → the identification's topics, on the vehicle's own clock (``listen``).

The same messages, units and rules as the tlog reader (gcs_estimator/logs/tlog.py), one message at a time:

- IMU: HIGHRES_IMU (time_usec; rad/s, m/s²; only samples with gyro and accel updated, once one was) — else
  SCALED_IMU (time_boot_ms; mG, mrad/s) — else RAW_IMU (time_usec; mG, mrad/s). The first kind heard is
  used, and replaced by a better one heard before 50 samples of it;
- outputs: SERVO_OUTPUT_RAW servo1.. of port 0 (µs; time_usec is a uint32) for an airframe with
  ``command = "pwm"``, ACTUATOR_OUTPUT_STATUS actuator[0..] for ``"normalized"``;
- ATTITUDE (time_boot_ms; rad), LOCAL_POSITION_NED z (time_boot_ms; m, NED);
- battery voltage: SYS_STATUS voltage_battery (mV; UINT16_MAX unknown) — else, while no SYS_STATUS has
  carried one, BATTERY_STATUS id 0: the sum of its cells ``voltages`` (mV; UINT16_MAX unused, as PX4 sends
  the pack's voltage in cell 0) and ``voltages_ext`` (0 unused);
- rotor speed (``rotor``, for an airframe with the rpm motor model): RAW_RPM index/frequency (one message per
  motor), else ESC_TELEMETRY_1_TO_4 rpm (logs/rotor_speed.py: one row per ESC sample, repetitions dropped);
- the landed state (EXTENDED_SYS_STATE), armed flag (HEARTBEAT), the battery voltage and the rotor speed carry no
  time stamp: they are put at the vehicle time of the last stamped message heard before them.

Time is each message's own stamp, never the arrival time: uint32 counters are unwrapped; a uint32 µs clock
that wrapped before listening began is shifted by whole periods onto the IMU's; a topic stamped in UNIX time
while the IMU is stamped since boot (or the reverse) is put on the IMU's clock through the arrival times of
its first samples (noted).
"""

from __future__ import annotations

import collections
import math

from gcs_estimator.link.listener import Item, M, apm
from gcs_estimator.logs import rotor_speed as rs
from gcs_estimator.logs.common import (EPOCH_US, MG_TO_M_S2, MRAD_TO_RAD, battery_status_voltage_v,
                                       sys_status_voltage_v)

IMU_KINDS = {M.MAVLINK_MSG_ID_HIGHRES_IMU: "HIGHRES_IMU", M.MAVLINK_MSG_ID_SCALED_IMU: "SCALED_IMU",
             M.MAVLINK_MSG_ID_RAW_IMU: "RAW_IMU"}
_PRIORITY = {M.MAVLINK_MSG_ID_HIGHRES_IMU: 0, M.MAVLINK_MSG_ID_SCALED_IMU: 1, M.MAVLINK_MSG_ID_RAW_IMU: 2}
_IMU_SWITCH_BEFORE = 50
_FULL = 0b111111
U32 = 2.0 ** 32
ALIGN_SAMPLES = 20


class _Unwrap:
    """A uint32 counter made monotonic (a wrap is a drop of more than half the range)."""

    def __init__(self) -> None:
        self.prev = None
        self.wraps = 0

    def __call__(self, raw: float) -> float:
        if self.prev is not None and raw < self.prev - U32 / 2:
            self.wraps += 1
        self.prev = raw
        return raw + self.wraps * U32


class RateMeter:
    """Samples per second of vehicle time over the last ``window_s``."""

    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self.t: collections.deque = collections.deque()
        self.count = 0

    def add(self, t: float) -> None:
        self.count += 1
        q = self.t
        q.append(t)
        while q and q[0] < t - self.window_s:
            q.popleft()

    @property
    def hz(self) -> float:
        q = self.t
        return (len(q) - 1) / (q[-1] - q[0]) if len(q) > 2 and q[-1] > q[0] else 0.0


class TopicDecoder:
    """Feeds ``sink(topic, t_s, values)`` from one vehicle's :class:`~gcs_estimator.link.listener.Item` s."""

    def __init__(self, sink, command: str, n_outputs: int, rotor: bool = False) -> None:
        self.sink, self.command, self.n = sink, command, n_outputs
        self.rotor = {rs.RAW_RPM: rs.RotorRows(n_outputs), rs.ESC_TELEMETRY: rs.RotorRows(n_outputs)} if rotor else {}
        self.rotor_source = ""
        self.imu_id: int | None = None
        self.imu_count = 0
        self.vehicle_time_s = math.nan           # the IMU clock's latest (what the stop rules count)
        self._latest_stamp = math.nan            # any stamped message's latest (for stamp-less ones)
        self._boot_epoch: bool | None = None     # the IMU's time base: True UNIX, False since boot
        self._unwrap = collections.defaultdict(_Unwrap)
        self._shift: dict[str, float] = {}
        self._wrap_shift: float | None = None
        self._align: dict[str, list] = collections.defaultdict(list)
        self._full_seen = False
        self.rates = collections.defaultdict(RateMeter)
        self.notes: list[str] = []
        self.output_kind = "SERVO_OUTPUT_RAW" if command == "pwm" else "ACTUATOR_OUTPUT_STATUS"
        self.outputs_other_seen = False
        self.voltage_source = ""
        self._voltage_t = -math.inf

    # --- clocks -------------------------------------------------------------------------------
    def _stamp_ms(self, key: str, raw: float) -> float:
        return self._unwrap[key](raw) * 1e-3

    def _on_base(self, name: str, t: float, t_rx: float) -> float | None:
        """t on the IMU's time base; None while a foreign-based topic is being aligned."""
        epoch = t * 1e6 > EPOCH_US
        if self._boot_epoch is None or epoch == self._boot_epoch:
            return t
        if name not in self._shift:
            samples = self._align[name]
            samples.append(t_rx - t)
            if len(samples) < ALIGN_SAMPLES or not math.isfinite(self._imu_rx_offset):
                return None
            samples.sort()
            self._shift[name] = samples[len(samples) // 2] - self._imu_rx_offset
            self.notes.append(f"{name} is stamped on another time base than the IMU: aligned through the "
                              "arrival times (their jitter adds to its delay)")
        return t + self._shift[name]

    _imu_rx_offset = math.nan

    def _emit(self, topic: str, name: str, t: float, t_rx: float, values) -> None:
        t = self._on_base(name, t, t_rx)
        if t is None:
            return
        self._latest_stamp = t if not math.isfinite(self._latest_stamp) else max(self._latest_stamp, t)
        self.rates[name].add(t)
        self.sink(topic, t, values)

    # --- messages -----------------------------------------------------------------------------
    def on_item(self, it: Item) -> None:
        mid = it.msg_id
        v = it.values
        if mid in IMU_KINDS:
            self._imu(it)
        elif mid == M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
            if self.command != "pwm":
                self.outputs_other_seen = True
                return
            if v[1] != 0 or self.n > 16:
                return
            t = self._unwrap["SERVO_OUTPUT_RAW"](float(v[0])) * 1e-6
            t = self._wrap_align(t)
            self._emit("outputs", "SERVO_OUTPUT_RAW", t, it.t_rx, [float(x) for x in v[2:2 + self.n]])
        elif mid == M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS:
            if self.command != "normalized":
                self.outputs_other_seen = True
                return
            self._emit("outputs", "ACTUATOR_OUTPUT_STATUS", float(v[0]) * 1e-6, it.t_rx,
                       [float(x) for x in v[1:1 + self.n]])
        elif mid == M.MAVLINK_MSG_ID_ATTITUDE:
            self._emit("attitude", "ATTITUDE", self._stamp_ms("ATTITUDE", float(v[0])), it.t_rx, v[1:4])
        elif mid == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            self._emit("position", "LOCAL_POSITION_NED", self._stamp_ms("LOCAL_POSITION_NED", float(v[0])),
                       it.t_rx, (v[1],))
        elif mid == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            if math.isfinite(self._latest_stamp):
                self.sink("landed", self._latest_stamp, (float(it.msg.landed_state),))
        elif mid in (M.MAVLINK_MSG_ID_RAW_RPM, apm.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4):
            self._rotor(it)
        elif mid in (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_BATTERY_STATUS):
            self._voltage(it)
        elif mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            hb = it.msg
            if math.isfinite(self._latest_stamp) and hb.type != M.MAV_TYPE_GCS:
                self.sink("armed", self._latest_stamp, (float(bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)),))

    def _voltage(self, it: Item) -> None:
        if not math.isfinite(self._latest_stamp):
            return
        if it.msg_id == M.MAVLINK_MSG_ID_SYS_STATUS:
            v, name = sys_status_voltage_v(it.msg), "SYS_STATUS voltage_battery"
        elif self.voltage_source.startswith("SYS_STATUS") or it.msg.id != 0:
            return
        else:
            v, name = battery_status_voltage_v(it.msg), "BATTERY_STATUS voltages"
        if v is None or self._latest_stamp <= self._voltage_t:
            return                     # one sample per stamp (both messages may follow the same IMU sample)
        self._voltage_t = self._latest_stamp
        self.voltage_source = name
        self.rates[name.split()[0]].add(self._latest_stamp)
        self.sink("voltage", self._latest_stamp, (v,))

    def _rotor(self, it: Item) -> None:
        """RAW_RPM is used when heard (ESC_TELEMETRY_1_TO_4 then ignored); each row at the time it was heard."""
        name = rs.RAW_RPM if it.msg_id == M.MAVLINK_MSG_ID_RAW_RPM else rs.ESC_TELEMETRY
        if not self.rotor or not math.isfinite(self._latest_stamp) or self.rotor_source not in ("", name):
            return
        t, v = self._latest_stamp, it.values
        rows = self.rotor[name]
        row = rows.one(t, int(v[0]), float(v[1])) if name == rs.RAW_RPM else rows.whole(t, v)
        if row is not None:
            self.rotor_source = name
            self.rates[name].add(t)
            self.sink("rotor", t, row)

    def _wrap_align(self, t: float) -> float:
        """A uint32 µs clock that wrapped before listening began: whole periods onto the IMU's (since boot)."""
        if self._wrap_shift is None and math.isfinite(self.vehicle_time_s):
            period = U32 * 1e-6
            self._wrap_shift = 0.0 if self._boot_epoch else round((self.vehicle_time_s - t) / period) * period
        return t + (self._wrap_shift or 0.0)

    def _imu(self, it: Item) -> None:
        mid, v = it.msg_id, it.values
        if self.imu_id != mid:
            if self.imu_id is not None and not (_PRIORITY[mid] < _PRIORITY[self.imu_id]
                                                and self.imu_count < _IMU_SWITCH_BEFORE):
                return
            self.imu_id, self.imu_count = mid, 0
        if mid == M.MAVLINK_MSG_ID_HIGHRES_IMU:
            full = (int(v[7]) & _FULL) == _FULL
            self._full_seen |= full
            if self._full_seen and not full:
                return
            t = float(v[0]) * 1e-6
            g, a = v[1:4], v[4:7]
        else:
            t = self._stamp_ms("SCALED_IMU", float(v[0])) if mid == M.MAVLINK_MSG_ID_SCALED_IMU else float(v[0]) * 1e-6
            g = [x * MRAD_TO_RAD for x in v[1:4]]
            a = [x * MG_TO_M_S2 for x in v[4:7]]
        if self._boot_epoch is None:
            self._boot_epoch = t * 1e6 > EPOCH_US
        if not math.isfinite(self._imu_rx_offset):
            self._imu_rx_offset = it.t_rx - t
        self.imu_count += 1
        self.vehicle_time_s = t if not math.isfinite(self.vehicle_time_s) else max(self.vehicle_time_s, t)
        self._emit("imu", IMU_KINDS[mid], t, it.t_rx, (*g, *a))

    @property
    def imu_kind(self) -> str:
        return IMU_KINDS.get(self.imu_id, "")
