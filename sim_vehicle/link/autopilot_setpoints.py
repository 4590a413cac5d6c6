"""The personalities' setpoints and stream groups: MANUAL_CONTROL, SET_ATTITUDE_TARGET, REQUEST_DATA_STREAM.

MANUAL_CONTROL: ``target`` 0 or the vehicle's system id; x, y, r in [-1000, 1000] → [-1, 1], z in
[0, 1000] → [0, 1] (32767 = this axis not sent: centre sticks, mid throttle).
SET_ATTITUDE_TARGET: the fields the type_mask does not ignore must be finite; thrust clamped to [0, 1];
the autopilot then takes it or not (its mode: docs/autopilot.md, Modes).
REQUEST_DATA_STREAM (ardupilot only): ArduCopter's stream groups, the messages we have of each.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.link.autopilot_streams import MSG_IDS, is_finite

if TYPE_CHECKING:
    from sim_vehicle.link.autopilot_link import AutopilotLink

M = mavlink2
# ArduCopter's REQUEST_DATA_STREAM groups (GCS_Mavlink.cpp STREAM_* lists), the messages we have
AP_STREAMS = {
    M.MAV_DATA_STREAM_RAW_SENSORS: ("RAW_IMU",),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "EXTENDED_SYS_STATE"),
    M.MAV_DATA_STREAM_RC_CHANNELS: ("SERVO_OUTPUT_RAW",),
    M.MAV_DATA_STREAM_POSITION: ("LOCAL_POSITION_NED",),
    M.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    M.MAV_DATA_STREAM_EXTRA3: ("BATTERY_STATUS", "ESC_TELEMETRY_1_TO_4"),
}


def on_manual_control(link: "AutopilotLink", m) -> None:
    if m.target not in (0, link.system_id):
        link.counters.misaddressed += 1
        return

    def axis(v: int, default: float) -> float:
        return default if v == 32767 else max(-1.0, min(1.0, v / 1000.0))
    link.counters.manual_controls += 1
    link.ap.manual_control(axis(m.x, 0.0), axis(m.y, 0.0), max(0.0, axis(m.z, 0.5)), axis(m.r, 0.0))


def on_attitude_target(link: "AutopilotLink", m) -> None:
    mask = m.type_mask
    q = tuple(m.q)
    rates = (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate)
    ok = (mask & 128 or is_finite(*q)) and (mask & 64 or is_finite(m.thrust)) and all(
        mask & bit or math.isfinite(rates[i]) for i, bit in enumerate((1, 2, 4)))
    thrust = m.thrust if math.isfinite(m.thrust) else 0.0
    if ok and link.ap.attitude_target(mask, q, rates, max(0.0, min(1.0, thrust))):
        link.counters.attitude_targets_accepted += 1
    else:
        link.counters.attitude_targets_rejected += 1


def on_request_data_stream(link: "AutopilotLink", m) -> None:
    sid, hz = m.req_stream_id, float(m.req_message_rate if m.start_stop else 0)
    groups = AP_STREAMS.values() if sid == M.MAV_DATA_STREAM_ALL else [AP_STREAMS.get(sid, ())]
    for names in groups:
        for name in names:
            link.sched.set_rate_hz(MSG_IDS[name], hz, link.world.time_usec)
