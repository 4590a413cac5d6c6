"""Asking one vehicle for the telemetry rates ``listen`` needs, and following the answers.

MAV_CMD_SET_MESSAGE_INTERVAL (param1 the message id, param2 the interval in µs), one message at a time (a
COMMAND_ACK names the command, not the message), each re-sent after ``ack_timeout_s`` without an answer,
``tries`` times in all. Each message ends ``accepted``, ``refused: MAV_RESULT_…`` or ``no answer``.

Fallbacks: an IMU message that is refused is replaced by the next kind (HIGHRES_IMU → SCALED_IMU →
RAW_IMU); on an ArduPilot vehicle, messages refused or unanswered are asked for with REQUEST_DATA_STREAM
(ArduCopter's groups: RAW_SENSORS has RAW_IMU, RC_CHANNELS SERVO_OUTPUT_RAW, POSITION LOCAL_POSITION_NED,
EXTRA1 ATTITUDE, EXTENDED_STATUS SYS_STATUS and EXTENDED_SYS_STATE, EXTRA3 ESC_TELEMETRY_1_TO_4), which has no
answer: whether it worked shows in the measured rates. SYS_STATUS carries the battery voltage (the thrust's
scale, battery.py): 10 Hz. With the rpm motor model, the rotor speed (RAW_RPM; ESC_TELEMETRY_1_TO_4 from
ArduPilot) at the IMU's rate: the ESC samples at 10–50 Hz, a faster stream repeats each sample until the next
one (the repetitions are dropped, logs/rotor_speed.py), so a sample is heard within one IMU period of when the
vehicle had it, and its time stamp (when heard) is that late at most.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gcs_estimator.link.listener import M, apm

CMD = M.MAV_CMD_SET_MESSAGE_INTERVAL
ESC_TELEMETRY_ID = apm.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4      # ardupilotmega.xml
IMU_FALLBACK = {M.MAVLINK_MSG_ID_HIGHRES_IMU: M.MAVLINK_MSG_ID_SCALED_IMU,
                M.MAVLINK_MSG_ID_SCALED_IMU: M.MAVLINK_MSG_ID_RAW_IMU}
DATA_STREAM = {M.MAVLINK_MSG_ID_RAW_IMU: M.MAV_DATA_STREAM_RAW_SENSORS,
               M.MAVLINK_MSG_ID_SCALED_IMU: M.MAV_DATA_STREAM_RAW_SENSORS,
               M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: M.MAV_DATA_STREAM_RC_CHANNELS,
               M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: M.MAV_DATA_STREAM_POSITION,
               M.MAVLINK_MSG_ID_ATTITUDE: M.MAV_DATA_STREAM_EXTRA1,
               M.MAVLINK_MSG_ID_SYS_STATUS: M.MAV_DATA_STREAM_EXTENDED_STATUS,
               M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: M.MAV_DATA_STREAM_EXTENDED_STATUS,
               ESC_TELEMETRY_ID: M.MAV_DATA_STREAM_EXTRA3}


def msg_name(msg_id: int) -> str:
    cls = M.mavlink_map.get(msg_id) or apm.mavlink_map.get(msg_id)
    return cls.msgname if cls is not None else str(msg_id)


VOLTAGE_HZ = 10.0


def wanted_streams(autopilot: int | None, command: str, imu_hz: float, slow_hz: float = 50.0,
                   rotor: bool = False) -> dict[int, float]:
    """Message id → rate (Hz) for a vehicle whose HEARTBEAT says ``autopilot`` and an airframe whose outputs
    are ``command`` ("pwm" | "normalized"); ``rotor``: the airframe's thrust is the rotor speed (rpm model)."""
    ardupilot = autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    imu = M.MAVLINK_MSG_ID_RAW_IMU if ardupilot else M.MAVLINK_MSG_ID_HIGHRES_IMU
    out = M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW if command == "pwm" else M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
    want = {imu: imu_hz, out: imu_hz, M.MAVLINK_MSG_ID_ATTITUDE: slow_hz,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: slow_hz, M.MAVLINK_MSG_ID_SYS_STATUS: VOLTAGE_HZ,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0}
    if rotor:
        want[ESC_TELEMETRY_ID if ardupilot else M.MAVLINK_MSG_ID_RAW_RPM] = imu_hz
    return want


@dataclass
class _Request:
    msg_id: int
    hz: float
    state: str = "waiting"        # waiting | sent | accepted | refused: … | no answer
    attempts: int = 0
    deadline: float = math.inf


class StreamRequests:
    """The requests of one vehicle. ``send(msg)`` sends a pymavlink message to it; ``say(text)`` reports."""

    def __init__(self, mav, target: tuple[int, int], autopilot: int | None, wanted: dict[int, float], send, say,
                 ack_timeout_s: float = 1.0, tries: int = 3) -> None:
        self.mav, self.target, self.autopilot = mav, target, autopilot
        self.send, self.say = send, say
        self.ack_timeout_s, self.tries = ack_timeout_s, tries
        self.queue = [_Request(k, v) for k, v in wanted.items()]
        self.done: list[_Request] = []
        self.data_streams_sent = False

    @property
    def finished(self) -> bool:
        return not self.queue

    def poll(self, now: float) -> None:
        if not self.queue:
            self._data_stream_fallback()
            return
        r = self.queue[0]
        if r.state == "sent" and now < r.deadline:
            return
        if r.attempts >= self.tries:
            self._close(r, "no answer")
            return self.poll(now)
        interval_us = 1e6 / r.hz if r.hz > 0 else -1.0
        self.send(self.mav.command_long_encode(self.target[0], self.target[1], CMD, min(r.attempts, 255),
                                               float(r.msg_id), interval_us, 0, 0, 0, 0, 0))
        r.attempts += 1
        r.state = "sent"
        r.deadline = now + self.ack_timeout_s

    def on_ack(self, command: int, result: int, now: float) -> None:
        if command != CMD or not self.queue or self.queue[0].state != "sent":
            return
        r = self.queue[0]
        if result == M.MAV_RESULT_IN_PROGRESS:
            r.deadline = now + self.ack_timeout_s
            return
        if result == M.MAV_RESULT_ACCEPTED:
            self._close(r, "accepted")
            return
        e = M.enums["MAV_RESULT"].get(result)
        self._close(r, f"refused: {e.name if e else result}")
        nxt = IMU_FALLBACK.get(r.msg_id)
        if nxt is not None:
            self.queue.insert(0, _Request(nxt, r.hz))
        self.poll(now)

    def _close(self, r: _Request, state: str) -> None:
        r.state = state
        self.queue.pop(0)
        self.done.append(r)
        self.say(f"{msg_name(r.msg_id)} at {r.hz:g} Hz: {state}")

    def _data_stream_fallback(self) -> None:
        if self.data_streams_sent or self.autopilot != M.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return
        self.data_streams_sent = True
        groups: dict[int, float] = {}
        for r in self.done:
            if r.state != "accepted" and r.msg_id in DATA_STREAM:
                g = DATA_STREAM[r.msg_id]
                groups[g] = max(groups.get(g, 0.0), r.hz)
        for g, hz in groups.items():
            self.send(self.mav.request_data_stream_encode(self.target[0], self.target[1], g,
                                                          int(round(min(hz, 65535))), 1))
            self.say(f"REQUEST_DATA_STREAM group {g} at {hz:g} Hz (SET_MESSAGE_INTERVAL not accepted)")

    def states(self) -> dict[str, str]:
        return {msg_name(r.msg_id): r.state for r in self.done + self.queue}
