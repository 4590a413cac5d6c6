"""Telemetry assembly: the contract's per-step messages -> one lean sample, with rejection.

A step is complete when HIGHRES_IMU arrives (the vehicle sends it last). The assembler
keeps one preallocated float64 vector, overwritten in place at each accepted step (no
per-sample objects); read it through the index constants below or the named views.

Sample layout (``SAMPLE_SIZE`` float64; MAVLink frames, NED/FRD — convert with frames.py):

    [0]      t_s             HIGHRES_IMU.time_usec / 1e6 (vehicle time)
    [1]      dt_s            t_s − t_s of the previous *accepted* sample (0 when restart)
    [2]      restart         1.0 on the first sample of a chain (first ever, after a time
                             gap/reset): filters must re-initialise, dt_s is meaningless
    [3:6]    rpy_rad         ATTITUDE roll, pitch, yaw
    [6:9]    pqr_rad_s       ATTITUDE rollspeed, pitchspeed, yawspeed (FRD)
    [9:12]   gyro_frd_rad_s  HIGHRES_IMU x/y/zgyro
    [12:15]  accel_frd_m_s2  HIGHRES_IMU x/y/zacc (specific force)
    [15:18]  pos_ned_m       LOCAL_POSITION_NED x, y, z
    [18:21]  vel_ned_m_s     LOCAL_POSITION_NED vx, vy, vz
    [21:25]  motor_frac      ACTUATOR_OUTPUT_STATUS actuator[0..3] (applied thrust / max, or the commanded
                             output: the service's [airframe] actuator_feedback says which)
    [25]     battery_v       SYS_STATUS voltage_battery / 1000, the last one heard (sent about once a
                             second); 0.0 while none has said anything but "unknown" (UINT16_MAX)

Rejections (never reach the math), counted per reason in ``counts``:
  duplicate    time_usec equal to the last accepted or last heard HIGHRES_IMU
  out_of_order time_usec earlier than the last accepted, by at most dt_max_s
  stale        dt outside [dt_min_s, dt_max_s] (a jump of more than dt_max_s either way
               also restarts the chain: the next good sample comes with restart = 1)
  non_finite   any NaN/inf in the assembled sample
  out_of_range an angle or a motor output outside the contract's range: roll and yaw beyond ±π, pitch
               beyond ±π/2 (each with ANGLE_MARGIN_RAD for sensor noise), motor outputs outside [0, 1]
  incomplete   ATTITUDE, LOCAL_POSITION_NED or ACTUATOR_OUTPUT_STATUS missing since the
               previous HIGHRES_IMU
A part that arrives a second time before a HIGHRES_IMU means the step it began lost its IMU
(a lost or corrupt frame): the partial step is dropped (``partial_discarded``) and assembly starts
again with that part, so a sample never mixes two steps' messages.
"""

from __future__ import annotations

import math

import numpy as np

T_S = 0
DT_S = 1
RESTART = 2
RPY_RAD = slice(3, 6)
PQR_RAD_S = slice(6, 9)
GYRO_FRD_RAD_S = slice(9, 12)
ACCEL_FRD_M_S2 = slice(12, 15)
POS_NED_M = slice(15, 18)
VEL_NED_M_S = slice(18, 21)
MOTOR_FRAC = slice(21, 25)
BATTERY_V = 25
SAMPLE_SIZE = 26
N_MOTORS = 4

MSG_ID_SYS_STATUS = 1
MSG_ID_ATTITUDE = 30
MSG_ID_LOCAL_POSITION_NED = 32
MSG_ID_HIGHRES_IMU = 105
MSG_ID_ACTUATOR_OUTPUT_STATUS = 375

# poll results
NOT_A_STEP = 0      # the message did not end a step
ACCEPTED = 1        # a new sample is in ``sample``
REJECTED = 2        # a HIGHRES_IMU ended a step that was rejected (see ``last_reject``)

REJECT_REASONS = ("duplicate", "out_of_order", "stale", "non_finite", "incomplete", "out_of_range")
ANGLE_MARGIN_RAD = 0.01     # noise beyond the Euler ranges a measured angle may show (sensor noise ~0.002 rad)
_ROLL_YAW_MAX = math.pi + ANGLE_MARGIN_RAD
_PITCH_MAX = 0.5 * math.pi + ANGLE_MARGIN_RAD

_VOLTAGE_UNKNOWN = 0xFFFF    # SYS_STATUS voltage_battery: UINT16_MAX = not sent by the autopilot
_HAVE_ATT, _HAVE_POS, _HAVE_ACT = 1, 2, 4
_HAVE_ALL = _HAVE_ATT | _HAVE_POS | _HAVE_ACT


class TelemetryAssembler:
    """Feeds on decoded MAVLink messages; produces one sample per accepted step."""

    def __init__(self, dt_min_s: float = 1e-4, dt_max_s: float = 1.0) -> None:
        if not 0.0 < dt_min_s < dt_max_s:
            raise ValueError(f"need 0 < dt_min_s < dt_max_s, got {dt_min_s!r}, {dt_max_s!r}")
        self._dt_min_us = dt_min_s * 1e6
        self._dt_max_us = dt_max_s * 1e6
        self.sample = np.zeros(SAMPLE_SIZE)       # the last accepted sample (overwritten)
        self._work = np.zeros(SAMPLE_SIZE)        # being assembled
        # named views into ``sample`` (valid for the assembler's lifetime)
        s = self.sample
        self.rpy_rad = s[RPY_RAD]
        self.pqr_rad_s = s[PQR_RAD_S]
        self.gyro_frd_rad_s = s[GYRO_FRD_RAD_S]
        self.accel_frd_m_s2 = s[ACCEL_FRD_M_S2]
        self.pos_ned_m = s[POS_NED_M]
        self.vel_ned_m_s = s[VEL_NED_M_S]
        self.motor_frac = s[MOTOR_FRAC]
        self.time_usec: int = -1                  # of ``sample`` (-1: none yet)
        self.last_imu_time_usec: int = -1         # last HIGHRES_IMU heard, accepted or not
        self.counts: dict[str, int] = {"accepted": 0, **{r: 0 for r in REJECT_REASONS}}
        self.last_reject: str = ""
        self.partial_discarded = 0                # partial steps dropped (a part repeated before an IMU)
        self._ref_usec: int | None = None         # chain reference (last accepted)
        self._have = 0
        self._bad = 0                             # parts of the step being assembled that are out of range

    def reset_chain(self) -> None:
        """Forget the time reference: the next good sample starts a new chain (restart = 1)."""
        self._ref_usec = None

    def on_message(self, msg) -> int:
        """Consume one decoded message; return NOT_A_STEP, ACCEPTED or REJECTED."""
        mid = msg._header.msgId   # not msg.id: HIGHRES_IMU has a field named "id"
        if mid == MSG_ID_HIGHRES_IMU:
            return self._end_step(msg.time_usec, (msg.xgyro, msg.ygyro, msg.zgyro, msg.xacc, msg.yacc, msg.zacc))
        if mid == MSG_ID_ATTITUDE:
            return self.on_values(mid, (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed))
        if mid == MSG_ID_LOCAL_POSITION_NED:
            return self._part(_HAVE_POS, 15, 21, (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))
        if mid == MSG_ID_ACTUATOR_OUTPUT_STATUS:
            return self.on_values(mid, msg.actuator[:N_MOTORS])
        if mid == MSG_ID_SYS_STATUS:
            mv = msg.voltage_battery
            if mv != _VOLTAGE_UNKNOWN:     # held until the next report (not a part of the step)
                self._work[BATTERY_V] = mv * 1e-3
        return NOT_A_STEP

    def on_values(self, mid: int, v: tuple) -> int:
        """:meth:`on_message` from the message's values alone (link.FastDecoder's lean items):
        ``v`` = the fields :meth:`on_message` reads, in its order — ATTITUDE (roll, pitch, yaw,
        rollspeed, pitchspeed, yawspeed), LOCAL_POSITION_NED (x, y, z, vx, vy, vz),
        ACTUATOR_OUTPUT_STATUS (actuator[0..3]), HIGHRES_IMU (time_usec, x/y/zgyro, x/y/zacc)."""
        if mid == MSG_ID_HIGHRES_IMU:
            return self._end_step(v[0], v[1:])
        if mid == MSG_ID_ATTITUDE:   # (NaN fails these too; non_finite is checked first)
            a, b, c = v[0], v[1], v[2]
            ok = -_ROLL_YAW_MAX <= a <= _ROLL_YAW_MAX and -_PITCH_MAX <= b <= _PITCH_MAX and -_ROLL_YAW_MAX <= c <= _ROLL_YAW_MAX
            return self._part(_HAVE_ATT, 3, 9, v, ok)
        if mid == MSG_ID_LOCAL_POSITION_NED:
            return self._part(_HAVE_POS, 15, 21, v)
        if mid == MSG_ID_ACTUATOR_OUTPUT_STATUS:
            ok = 0.0 <= v[0] <= 1.0 and 0.0 <= v[1] <= 1.0 and 0.0 <= v[2] <= 1.0 and 0.0 <= v[3] <= 1.0
            return self._part(_HAVE_ACT, 21, 25, v, ok)
        return NOT_A_STEP

    def _part(self, bit: int, lo: int, hi: int, values, ok: bool = True) -> int:
        self._work[lo:hi] = values
        if self._have & bit:
            # A part seen twice before a HIGHRES_IMU: the previous step's IMU was lost (or
            # corrupt). Its other parts belong to another step: start this step afresh.
            self._have = bit
            self._bad = 0
            self.partial_discarded += 1
        else:
            self._have |= bit
        if not ok:
            self._bad |= bit
        return NOT_A_STEP

    def _reject(self, reason: str) -> int:
        self.counts[reason] += 1
        self.last_reject = reason
        return REJECTED

    def _end_step(self, t_us: int, gyro_acc) -> int:
        have, self._have = self._have, 0
        bad, self._bad = self._bad, 0
        prev_heard, self.last_imu_time_usec = self.last_imu_time_usec, t_us
        ref = self._ref_usec
        if t_us == prev_heard or t_us == self.time_usec:
            return self._reject("duplicate")
        if ref is not None:
            dt_us = t_us - ref
            if abs(dt_us) > self._dt_max_us:
                self._ref_usec = None      # a time gap or a vehicle restart: new chain
                return self._reject("stale")
            if dt_us < 0:
                return self._reject("out_of_order")
            if dt_us < self._dt_min_us:
                return self._reject("stale")
        if have != _HAVE_ALL:
            return self._reject("incomplete")
        w = self._work
        w[9:15] = gyro_acc
        w[0] = t_us * 1e-6
        if ref is None:
            w[1] = 0.0
            w[2] = 1.0
        else:
            w[1] = (t_us - ref) * 1e-6
            w[2] = 0.0
        total = float(w.sum())  # NaN/inf anywhere makes the sum non-finite
        if not math.isfinite(total) and not np.isfinite(w).all():
            return self._reject("non_finite")
        if bad:
            return self._reject("out_of_range")
        self.sample[:] = w
        self.time_usec = t_us
        self._ref_usec = t_us
        self.counts["accepted"] += 1
        return ACCEPTED
