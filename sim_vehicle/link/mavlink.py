"""MAVLink 2 adapter around the simulated world: UDP, lockstep/realtime time, arming, failsafe.

The adapter owns time, the socket and the rejection of bad input; the world (world.py: physics,
scenario, sensors) never sees a socket, a clock or a non-finite command. Contract:
docs/contract.md. Protocol summary (docs/vehicle.md has the long form):

* Every control step: one datagram ATTITUDE, LOCAL_POSITION_NED, ACTUATOR_OUTPUT_STATUS,
  HIGHRES_IMU (last), preceded by HEARTBEAT + SYS_STATUS on each new second of vehicle time.
* COMMAND_LONG / COMMAND_INT to us: ARM_DISARM -> ACK ACCEPTED (DENIED for a param1 that is not
  0 or 1); anything else -> ACK UNSUPPORTED. Disarmed, the applied thrust command is zero.
* SET_ACTUATOR_CONTROL_TARGET to us, group 0: controls[0..3] = motors 1..4 as a fraction of
  max thrust, clamped to [0, 1]; a non-finite controls[0..3] drops the message (controls[4..7]
  are unused and not checked: PX4 uses NaN there for "unused").
* Lockstep: the next step runs only on the command whose time_usec equals the last HIGHRES_IMU
  time_usec; while waiting, the pending step (with a heartbeat) is re-sent every 0.25 s wall.
  A command for the step just advanced past (a ground station repeating its last command because
  our step never reached it) makes us re-send the pending step's datagram at once, at most once
  per LOCKSTEP_NUDGE_MIN_S wall (``lockstep_nudges``); the command itself is still stale.
* Realtime: steps on absolute perf_counter deadlines, the latest command applies; armed and
  no valid command for command_timeout_s (counted from the last command or from arming) ->
  zero thrust + STATUSTEXT "failsafe: no command for X s" until the next valid command.

* Signed (``--signing-key FILE``, mavsign/signing.py): every datagram sent is signed; a received frame is used
  only when signed with our key and newer than the last one of its stream, otherwise it is dropped
  before it is parsed and counted (``unsigned``, ``bad_signature``, ``replayed``; link_signing.py); a
  ``udpin`` endpoint learns its peer only from a datagram holding an authentic frame. SETUP_SIGNING is
  never obeyed (the spec allows it only over a secure channel, which UDP is not).

Everything rejected is counted (``LinkCounters``), logged every 10 s of wall time and at exit.
Addressing: target_system 0 (broadcast), or 1 with target_component 0 (all) or 1.
"""

from __future__ import annotations

import gc
import logging
import math
import signal
import time
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from mavsign.signing import Signing
from sim_vehicle.link import link_signing
from sim_vehicle.link.telemetry import VEHICLE_COMPONENT_ID, VEHICLE_SYSTEM_ID, TelemetryEncoder, _mcrf4xx
from sim_vehicle.truth import TruthWriter
from sim_vehicle.link.udp import UdpEndpoint
from sim_vehicle.world import World

LOCKSTEP_RESEND_S = 0.25        # wall s between re-sends of the pending step while waiting
LOCKSTEP_NUDGE_MIN_S = 0.001    # wall s since the pending step was sent before a repeated
                                # command for the previous step re-sends it (duplicates do not)
COUNTER_LOG_PERIOD_S = 10.0     # wall s between counter lines in the log
REALTIME_MAX_LAG_S = 0.1        # wall s behind schedule before the schedule is reset
_LATENESS_WINDOW = 1 << 16      # realtime: the last 65536 step latenesses are kept for stats

_ID_HEARTBEAT = mavlink2.MAVLINK_MSG_ID_HEARTBEAT
_ID_COMMAND_LONG = mavlink2.MAVLINK_MSG_ID_COMMAND_LONG
_ID_COMMAND_INT = mavlink2.MAVLINK_MSG_ID_COMMAND_INT
_ID_ACT_TARGET = mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET
_ID_BAD_DATA = mavlink2.MAVLINK_MSG_ID_BAD_DATA
_ID_UNKNOWN = mavlink2.MAVLINK_MSG_ID_UNKNOWN
_CMD_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM

# Fast path for the lockstep hot message: a datagram that is exactly one unsigned MAVLink 2
# SET_ACTUATOR_CONTROL_TARGET frame is checked (length, CRC) and unpacked with struct; anything
# else goes through pymavlink's parser. Both give the same fields and the same counters.
_SACT = mavlink2.MAVLink_set_actuator_control_target_message
_SACT_UNPACK = _SACT.unpacker.unpack
_SACT_SIZE = _SACT.unpacker.size
_SACT_CRC_EXTRA = bytes((_SACT.crc_extra,))
_SACT_ID = (_ID_ACT_TARGET & 0xFF, (_ID_ACT_TARGET >> 8) & 0xFF, _ID_ACT_TARGET >> 16)
assert _SACT.unpacker.format == "<Q8fBBB"


class _ActuatorTarget:
    """The fields of a SET_ACTUATOR_CONTROL_TARGET that _on_actuator_target reads."""

    __slots__ = ("time_usec", "controls", "group_mlx", "target_system", "target_component")

    def __init__(self, payload: bytes) -> None:
        t = _SACT_UNPACK(payload)
        self.time_usec = t[0]
        self.controls = list(t[1:9])
        self.group_mlx, self.target_system, self.target_component = t[9], t[10], t[11]


def _fast_actuator_target(data) -> _ActuatorTarget | None:
    n = len(data)
    if n < 13 or data[0] != 0xFD or data[2] != 0 or data[3] != 0:
        return None
    mlen = data[1]
    if (n != mlen + 12 or mlen > _SACT_SIZE or data[7] != _SACT_ID[0] or data[8] != _SACT_ID[1]
            or data[9] != _SACT_ID[2]):
        return None
    if data[n - 2] | (data[n - 1] << 8) != _mcrf4xx(bytes(data[1:n - 2]) + _SACT_CRC_EXTRA,
                                                    0xFFFF):
        return None   # pymavlink counts it as bad data
    return _ActuatorTarget(bytes(data[10:n - 2]) + bytes(_SACT_SIZE - mlen))


class LinkCounters:
    """What came in and what was refused (plain ints: incremented on the hot path)."""

    __slots__ = ("rx_datagrams", "rx_messages", "bad_data", "truncated", "unknown_msgid",
                 "misaddressed", "actuator_nonfinite", "actuator_wrong_group",
                 "actuator_stale", "actuator_accepted", "commands_unsupported",
                 "commands_denied", "commands_accepted", "other_messages", "tx_datagrams",
                 "lockstep_resends", "lockstep_nudges", "realtime_overruns", "failsafes",
                 "unsigned", "bad_signature", "replayed",   # signed links only
                 "heartbeats")

    # every message received ends in exactly one of these (their sum is rx_messages); a datagram's cut
    # tail is counted in ``truncated``
    OUTCOMES = ("bad_data", "unknown_msgid", "misaddressed", "actuator_nonfinite", "actuator_wrong_group",
                "actuator_stale", "actuator_accepted", "commands_unsupported", "commands_denied",
                "commands_accepted", "other_messages", "heartbeats", "unsigned", "bad_signature", "replayed")

    def __init__(self) -> None:
        for k in self.__slots__:
            setattr(self, k, 0)

    def as_dict(self) -> dict[str, int]:
        return {k: getattr(self, k) for k in self.__slots__}

    @property
    def rejected(self) -> int:
        """Malformed or refused input (SYS_STATUS.errors_comm reports this)."""
        return (self.bad_data + self.truncated + self.misaddressed + self.actuator_nonfinite
                + self.actuator_wrong_group + self.unsigned + self.bad_signature + self.replayed)

    def line(self) -> str:
        return " ".join(f"{k}={v}" for k, v in self.as_dict().items())


def _reduce_timer_slack() -> None:
    """Linux: wake from select() within ~1 µs of the deadline, not the default 50 µs slack.

    Process-local and best effort (halves the median step lateness); other systems ignore it.
    """
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(29, 1000, 0, 0, 0)  # PR_SET_TIMERSLACK, in ns
    except (OSError, AttributeError):
        pass


def _to_us(target_system: int, target_component: int) -> bool:
    if target_system == 0:
        return True
    return target_system == VEHICLE_SYSTEM_ID and target_component in (0, VEHICLE_COMPONENT_ID)


class VehicleLink:
    """Runs the world behind a MAVLink endpoint until the duration, a signal, or stop()."""

    def __init__(self, world: World, endpoint: UdpEndpoint, truth: TruthWriter,
                 log: logging.Logger, *, lockstep: bool, duration_s: float | None,
                 command_timeout_s: float, clock: Callable[[], float] = time.perf_counter,
                 signing: Signing | None = None) -> None:
        self.world = world
        self.ep = endpoint
        # signed link: every datagram sent is signed (UdpEndpoint.sign), every frame received verified
        self.signing = signing
        if signing is not None:
            link_signing.attach(signing, endpoint)
        self.truth = truth
        self.log = log
        self.lockstep = lockstep
        self.duration_us = None if duration_s is None else int(round(duration_s * 1e6))
        self.command_timeout_s = command_timeout_s
        self.clock = clock
        self.enc = TelemetryEncoder()
        self.rx = mavlink2.MAVLink(file=None, srcSystem=VEHICLE_SYSTEM_ID,
                                   srcComponent=VEHICLE_COMPONENT_ID)
        self.rx.robust_parsing = True  # bad CRC / garbage -> MAVLink_bad_data, never raises
        self.counters = LinkCounters()
        self.armed = False
        world.set_armed(False)
        self.cmd_frac = [0.0, 0.0, 0.0, 0.0]     # latest accepted command, fraction of max
        self._zero = [0.0, 0.0, 0.0, 0.0]
        self._fmax = world.max_thrust_n
        self._go = False                         # lockstep: the pending step's command arrived
        self._prev_time_usec = -1                # lockstep: time_usec of the step before the pending one
        self._last_step_dgram = b""              # the pending step's datagram, as sent
        self._last_cmd_wall = None               # realtime failsafe reference
        self.failsafe = False
        self._last_hb_sec = -1
        self._last_tx_wall = 0.0
        self._next_counter_log = 0.0
        self._gcs_seen: set[tuple[int, int]] = set()
        self.stop_reason: str | None = None
        self.lateness_s = np.zeros(_LATENESS_WINDOW)
        self.max_lateness_s = 0.0
        self.wall_start = 0.0
        self.wall_end = 0.0

    # --- lifecycle ---------------------------------------------------------------------
    def request_stop(self, reason: str) -> None:
        self.stop_reason = reason

    def install_signal_handlers(self) -> None:
        def handler(signum, _frame):
            self.request_stop(signal.Signals(signum).name)
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)

    def run(self) -> None:
        # Everything allocated so far (pymavlink's dialect, numpy, config) lives for the whole
        # run: move it out of the collector's sight, so a full collection scans only the few
        # objects of the loop instead of stalling a realtime step by 10-30 ms.
        gc.collect()
        gc.freeze()
        self.wall_start = self.clock()
        self._next_counter_log = self.wall_start + COUNTER_LOG_PERIOD_S
        self._record_truth()
        self._emit_step()
        try:
            if self.lockstep:
                self._run_lockstep()
            else:
                self._run_realtime()
        finally:
            self.wall_end = self.clock()
            self.truth.flush()

    def _done(self) -> bool:
        if self.duration_us is not None and self.world.time_usec >= self.duration_us:
            self.stop_reason = self.stop_reason or "duration"
        return self.stop_reason is not None

    # --- the two time bases ------------------------------------------------------------
    def _run_lockstep(self) -> None:
        ep = self.ep
        ep.set_blocking_timeout(LOCKSTEP_RESEND_S)
        clock = self.clock
        while not self._done():
            data = ep.recv_blocking()
            if data is not None:
                self._handle_datagram(data)
                if self._go:
                    self._go = False
                    self._advance()
                    continue
            now = clock()
            if now - self._last_tx_wall >= LOCKSTEP_RESEND_S:
                self.counters.lockstep_resends += 1
                self._emit_step(force_heartbeat=True)
            if now >= self._next_counter_log:
                self._log_counters(now)

    def _run_realtime(self) -> None:
        _reduce_timer_slack()
        ep = self.ep
        ep.set_nonblocking()
        clock = self.clock
        dt = self.world.dt_s
        t0 = self.wall_start
        self._last_cmd_wall = None
        k = 0  # steps since the schedule's origin t0
        lat = self.lateness_s
        mask = _LATENESS_WINDOW - 1
        while not self._done():
            deadline = t0 + (k + 1) * dt
            while True:
                now = clock()
                remaining = deadline - now
                if remaining <= 0.0:
                    break
                if ep.wait(remaining):
                    while True:
                        data = ep.recv_nowait()
                        if data is None:
                            break
                        self._handle_datagram(data)
                if self.stop_reason is not None:
                    return
            late = now - deadline
            lat[self.world.k & mask] = late
            if late > self.max_lateness_s:
                self.max_lateness_s = late
            self._check_failsafe(now)
            self._advance()
            k += 1
            if late > REALTIME_MAX_LAG_S:  # paused or overloaded: do not burst to catch up
                self.counters.realtime_overruns += 1
                self.log.warning("realtime: %.3f s behind schedule at t = %.3f s; "
                                 "schedule reset", late, self.world.t_s)
                t0, k = clock(), 0
            if now >= self._next_counter_log:
                self._log_counters(now)

    def _check_failsafe(self, now: float) -> None:
        if not self.armed or self.failsafe:
            return
        ref = self._last_cmd_wall
        if ref is not None and now - ref > self.command_timeout_s:
            self.failsafe = True
            self.counters.failsafes += 1
            self.cmd_frac = [0.0, 0.0, 0.0, 0.0]
            text = f"failsafe: no command for {self.command_timeout_s:g} s"
            self.log.warning("%s (t = %.3f s): zero thrust", text, self.world.t_s)
            self.ep.send(self.enc.statustext(mavlink2.MAV_SEVERITY_CRITICAL, text))

    # --- one control step --------------------------------------------------------------
    def _advance(self) -> None:
        w = self.world
        self._prev_time_usec = w.stamp_usec
        if self.armed and not self.failsafe:
            f = self._fmax
            c = self.cmd_frac
            w.advance((c[0] * f, c[1] * f, c[2] * f, c[3] * f))
        else:
            w.advance(self._zero)
        self._record_truth()
        if w.k % w.steps_per_s == 0:
            self.truth.flush()  # at least once per simulated second
        self._emit_step()

    def _record_truth(self) -> None:
        w = self.world
        self.truth.row(w.t_s, w.state_list, w.euler_rpy, w.mass_kg, w.wind_list, self.armed)
        if w.mass_changed:
            self.log.info("t = %.3f s: mass now %.6g kg (scenario event)", w.t_s, w.mass_kg)

    def _emit_step(self, force_heartbeat: bool = False) -> None:
        w = self.world
        enc = self.enc
        sec = w.time_usec // 1_000_000
        parts = []
        if force_heartbeat or sec != self._last_hb_sec:
            self._last_hb_sec = sec
            parts.append(enc.heartbeat(self.armed))
            parts.append(enc.sys_status(self.counters.rejected, w.battery))
            if w.battery is not None:
                parts.append(enc.battery_status(w.battery, w.cfg.realism.battery.cells))
            if self.failsafe:
                parts.append(enc.statustext(
                    mavlink2.MAV_SEVERITY_CRITICAL,
                    f"failsafe: no command for {self.command_timeout_s:g} s"))
        parts.append(enc.step(w.stamp_usec, w.att, w.pos_vel, w.actuator_0_1, w.accel_gyro))
        data = b"".join(parts) if len(parts) > 1 else parts[0]
        self._last_step_dgram = data
        self.ep.send(data)
        self.counters.tx_datagrams += 1
        self._last_tx_wall = self.clock()

    def _nudge(self) -> None:
        """Lockstep: the ground station answered the previous step again, so it has not heard the
        pending one: send the pending step's datagram again, byte for byte (the receiver drops it as
        a duplicate if it did hear it after all)."""
        now = self.clock()
        if now - self._last_tx_wall < LOCKSTEP_NUDGE_MIN_S:
            return              # it has just gone out: a duplicated / late command, not a request
        self.counters.lockstep_nudges += 1
        self.ep.send(self._last_step_dgram)
        self.counters.tx_datagrams += 1
        self._last_tx_wall = now

    # --- input -------------------------------------------------------------------------
    def _handle_datagram(self, data) -> None:
        c = self.counters
        c.rx_datagrams += 1
        if self.signing is not None:   # only the frames our key signed go on, unsigned again
            data = link_signing.verified(self.signing, self.ep, data, c)
            if not data:
                return
        rx = self.rx
        m = _fast_actuator_target(data)
        if m is not None:
            c.rx_messages += 1
            self._on_actuator_target(m)
            return
        msgs = rx.parse_buffer(data)
        if rx.buf_len() != 0:
            # A datagram ends mid-frame: drop the tail, never glue it to the next datagram.
            c.truncated += 1
            rx.buf = bytearray()
            rx.buf_index = 0
            rx.expected_length = mavlink2.HEADER_LEN_V1 + 2
        if not msgs:
            return
        for m in msgs:
            c.rx_messages += 1
            mid = m.get_msgId()
            if mid == _ID_ACT_TARGET:
                self._on_actuator_target(m)
            elif mid == _ID_COMMAND_LONG or mid == _ID_COMMAND_INT:
                self._on_command(m, mid)
            elif mid == _ID_BAD_DATA:
                c.bad_data += 1
            elif mid == _ID_UNKNOWN:
                c.unknown_msgid += 1
            elif mid == _ID_HEARTBEAT:
                c.heartbeats += 1
                key = (m.get_srcSystem(), m.get_srcComponent())
                if key not in self._gcs_seen:
                    self._gcs_seen.add(key)
                    self.log.info("heard heartbeat from system %d component %d", *key)
            else:
                c.other_messages += 1

    def _on_actuator_target(self, m) -> None:
        c = self.counters
        if not _to_us(m.target_system, m.target_component):
            c.misaddressed += 1
            return
        if m.group_mlx != 0:
            c.actuator_wrong_group += 1
            return
        u = m.controls
        u0, u1, u2, u3 = u[0], u[1], u[2], u[3]
        if not (math.isfinite(u0) and math.isfinite(u1) and math.isfinite(u2)
                and math.isfinite(u3)):
            c.actuator_nonfinite += 1
            return
        if self.lockstep:
            if m.time_usec != self.world.stamp_usec or self._go:
                c.actuator_stale += 1
                if m.time_usec == self._prev_time_usec and not self._go:
                    self._nudge()
                return
            self._go = True
        else:
            self._last_cmd_wall = self.clock()
            if self.failsafe:
                self.failsafe = False
                self.log.info("failsafe cleared at t = %.3f s: command received", self.world.t_s)
                self.ep.send(self.enc.statustext(mavlink2.MAV_SEVERITY_INFO, "failsafe cleared"))
        c.actuator_accepted += 1
        f = self.cmd_frac
        f[0] = 0.0 if u0 < 0.0 else (1.0 if u0 > 1.0 else u0)
        f[1] = 0.0 if u1 < 0.0 else (1.0 if u1 > 1.0 else u1)
        f[2] = 0.0 if u2 < 0.0 else (1.0 if u2 > 1.0 else u2)
        f[3] = 0.0 if u3 < 0.0 else (1.0 if u3 > 1.0 else u3)

    def _on_command(self, m, mid: int) -> None:
        c = self.counters
        if not _to_us(m.target_system, m.target_component):
            c.misaddressed += 1
            return
        if m.command == _CMD_ARM_DISARM:
            p1 = m.param1
            if p1 == 1.0 or p1 == 0.0:
                self._set_armed(p1 == 1.0)
                result = mavlink2.MAV_RESULT_ACCEPTED
                c.commands_accepted += 1
            else:
                result = mavlink2.MAV_RESULT_DENIED
                c.commands_denied += 1
        else:
            result = mavlink2.MAV_RESULT_UNSUPPORTED
            c.commands_unsupported += 1
        self.ep.send(self.enc.command_ack(m.command, result, m.get_srcSystem(),
                                          m.get_srcComponent()))

    def _set_armed(self, armed: bool) -> None:
        if armed == self.armed:
            return
        self.armed = armed
        self.world.set_armed(armed)
        # a stale command must not spin the motors up on arming
        self.cmd_frac = [0.0, 0.0, 0.0, 0.0]
        self.failsafe = False
        self._last_cmd_wall = self.clock() if armed else None
        self.log.info("%s at t = %.3f s", "armed" if armed else "disarmed", self.world.t_s)
        self._last_hb_sec = -1  # announce the new state with the next step's heartbeat

    # --- reporting ---------------------------------------------------------------------
    def _log_counters(self, now: float) -> None:
        self._next_counter_log = now + COUNTER_LOG_PERIOD_S
        self.log.info("t = %.3f s steps = %d link: %s", self.world.t_s, self.world.k,
                      self.counters.line())

    def timing_summary(self) -> dict[str, float]:
        """Realtime step lateness vs the ideal schedule (last 65536 steps), in seconds."""
        n = min(self.world.k, _LATENESS_WINDOW)
        if self.lockstep or n == 0:
            return {}
        lat = self.lateness_s[:n] if self.world.k <= _LATENESS_WINDOW else self.lateness_s
        return {"steps": int(n), "p50_s": float(np.percentile(lat, 50)),
                "p99_s": float(np.percentile(lat, 99)), "max_s": float(self.max_lateness_s)}
