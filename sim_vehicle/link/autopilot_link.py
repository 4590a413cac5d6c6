"""The MAVLink surface of the px4 / ardupilot personalities: the vehicle flies itself.

Unlike the `none` contract (link/mavlink.py), nothing waits for the ground station: each loop the
onboard autopilot (sim_vehicle/autopilot/) reads the world's noisy measurements, commands the
motors, and the world advances one control step (physics_substeps RK4 steps). Time runs on the
vehicle's own clock: real time (``speedup`` 1), N times real time, or as fast as the CPU allows
(``speedup`` 0); telemetry, timeouts and failsafes all count vehicle time.

Per loop, in this order: incoming datagrams are handled (commands take effect at this loop), the
autopilot steps at vehicle time t_k, the messages due at t_k go out in one datagram (each stream
at its own rate, stamped t_k; STATUSTEXTs and a few queued PARAM_VALUEs with them), then the
world advances to t_k+1 and its truth row is written. COMMAND_ACK, PARAM_VALUE replies to
PARAM_SET / READ and requested messages are sent at once.

Accepted: HEARTBEAT (the ground station's, for the link-loss failsafe: PX4 any MAV_TYPE_GCS,
ArduPilot only system SYSID_MYGCS), COMMAND_LONG / COMMAND_INT (autopilot_commands.py),
SET_MODE, PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET (REAL32 values),
SET_ATTITUDE_TARGET, MANUAL_CONTROL, REQUEST_DATA_STREAM (ardupilot: its SRx stream groups),
TIMESYNC (setpoints and stream groups: autopilot_setpoints.py). Addressing as the contract: target
system 0, or 1 with component 0 or 1.

Signed (``set_signing``, ``sim-vehicle --signing-key FILE``; link_signing.py): every datagram sent is
signed; a received frame is used only when signed with the key and newer than the last of its stream,
otherwise it is dropped before it is parsed and counted (``unsigned``, ``bad_signature``, ``replayed``,
all in SYS_STATUS.errors_comm); a ``udpin`` endpoint learns its peer only from authentic datagrams.
SETUP_SIGNING is never obeyed (counted ``other_messages``): the key comes from the command line only.
"""

from __future__ import annotations

import gc
import logging
import math
import signal
import time
from collections import deque
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.autopilot.config import AutopilotConfig
from sim_vehicle.autopilot.flight import Autopilot, Estimate, Result
from sim_vehicle.autopilot.params import ParamStore
from sim_vehicle.autopilot.registry import personality
from mavsign.signing import Signing
from sim_vehicle.link import autopilot_commands as commands
from sim_vehicle.link import autopilot_params as params
from sim_vehicle.link import autopilot_setpoints as setpoints
from sim_vehicle.link import link_signing
from sim_vehicle.link.autopilot_streams import AutopilotTelemetry, StreamScheduler
from sim_vehicle.link.telemetry import VEHICLE_COMPONENT_ID, VEHICLE_SYSTEM_ID
from sim_vehicle.link.udp import UdpEndpoint
from sim_vehicle.world import World

M = mavlink2
PARAMS_PER_LOOP = 8            # PARAM_VALUEs of a PARAM_REQUEST_LIST sent per loop
REALTIME_MAX_LAG_S = 0.1       # wall s behind schedule before the schedule is reset
COUNTER_LOG_PERIOD_S = 10.0    # wall s between counter lines in the log
_LATENESS_WINDOW = 1 << 16
_SEVERITY = {"emergency": M.MAV_SEVERITY_EMERGENCY, "critical": M.MAV_SEVERITY_CRITICAL,
             "warning": M.MAV_SEVERITY_WARNING, "notice": M.MAV_SEVERITY_NOTICE,
             "info": M.MAV_SEVERITY_INFO}


class AutopilotCounters:
    __slots__ = ("rx_datagrams", "rx_messages", "bad_data", "truncated", "unknown_msgid",
                 "misaddressed", "gcs_heartbeats", "commands_accepted", "commands_refused",
                 "commands_unsupported", "param_values_sent", "param_sets_accepted",
                 "param_sets_refused", "attitude_targets_accepted", "attitude_targets_rejected",
                 "manual_controls", "other_messages", "tx_datagrams", "realtime_overruns",
                 "failsafes", "unsigned", "bad_signature", "replayed")   # the last three: signed links only

    def __init__(self) -> None:
        for k in self.__slots__:
            setattr(self, k, 0)

    def as_dict(self) -> dict[str, int]:
        return {k: getattr(self, k) for k in self.__slots__}

    @property
    def rejected(self) -> int:
        return (self.bad_data + self.truncated + self.misaddressed + self.attitude_targets_rejected
                + self.param_sets_refused + self.unsigned + self.bad_signature + self.replayed)

    def line(self) -> str:
        return " ".join(f"{k}={v}" for k, v in self.as_dict().items())


def _to_us(target_system: int, target_component: int, system_id: int = VEHICLE_SYSTEM_ID) -> bool:
    return target_system == 0 or (target_system == system_id and target_component in (0, VEHICLE_COMPONENT_ID))


def estimate(world: World) -> Estimate:
    """What the autopilot senses: the world's noisy measurements (sensors.py), never its truth."""
    a, pv, ag = world.att, world.pos_vel, world.accel_gyro
    return Estimate(a[0], a[1], a[2], a[3], a[4], a[5], pv[0], pv[1], pv[2], pv[3], pv[4], pv[5],
                    ag[0], ag[1], ag[2])


class AutopilotLink:
    """Runs the world under its own autopilot behind a MAVLink endpoint."""

    def __init__(self, world: World, endpoint: UdpEndpoint, truth, log: logging.Logger,
                 autopilot: AutopilotConfig, *, duration_s: float | None, speedup: float = 1.0,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        """`autopilot`: the config's [autopilot] (kind, parameters and stream rates at power-on)."""
        self.world, self.ep, self.truth, self.log = world, endpoint, truth, log
        self.kind = kind = autopilot.kind
        self.pers = personality(kind)
        self.params = ParamStore(self.pers.specs(world.rate_hz), autopilot.params_dict)
        self.ap = Autopilot(self.pers, self.params, world.rate_hz)
        self.duration_us = None if duration_s is None else int(round(duration_s * 1e6))
        self.speedup = float(speedup)
        self.clock = clock
        self.system_id = VEHICLE_SYSTEM_ID   # MAVLink system id: set_system_id (sim-vehicle --sysid)
        self.signing: Signing | None = None   # MAVLink 2 signing: set_signing (sim-vehicle --signing-key)
        self.mav = M.MAVLink(file=None, srcSystem=self.system_id, srcComponent=VEHICLE_COMPONENT_ID)
        self.rx = M.MAVLink(file=None, srcSystem=self.system_id, srcComponent=VEHICLE_COMPONENT_ID)
        self.rx.robust_parsing = True
        self.tel = AutopilotTelemetry(kind, self.mav, world, self.ap)
        rates = {**self.pers.default_rates_hz, **autopilot.stream_rates_dict}
        self.sched = StreamScheduler(rates, int(round(world.dt_s * 1e6)))
        self.counters = AutopilotCounters()
        self._param_queue: deque[int] = deque()
        self._fmax = world.max_thrust_n
        self._gcs_seen: set[tuple[int, int]] = set()
        self._unsupported_seen: set[tuple[int, float]] = set()
        self.stop_reason: str | None = None
        self.lateness_s = np.zeros(_LATENESS_WINDOW)
        self.max_lateness_s = 0.0
        self.wall_start = self.wall_end = 0.0
        self._next_counter_log = 0.0
        self._next_lag_warning = 0.0
        self._was_failsafe = False
        self._world_armed = None
        self._sync_armed()

    # --- lifecycle ---------------------------------------------------------------------
    def set_system_id(self, system_id: int) -> None:
        """The vehicle's MAVLink system id (sim-vehicle --sysid): several vehicles on one ground station."""
        self.system_id = self.mav.srcSystem = self.rx.srcSystem = int(system_id)

    def set_signing(self, signing: Signing) -> None:
        """Sign every datagram sent; use only frames signed with the key (link_signing.py)."""
        self.signing = signing
        link_signing.attach(signing, self.ep)

    def request_stop(self, reason: str) -> None:
        self.stop_reason = reason

    def install_signal_handlers(self) -> None:
        def handler(signum, _frame):
            self.request_stop(signal.Signals(signum).name)
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)

    def _done(self) -> bool:
        if self.duration_us is not None and self.world.time_usec >= self.duration_us:
            self.stop_reason = self.stop_reason or "duration"
        return self.stop_reason is not None

    def run(self) -> None:
        gc.collect()
        gc.freeze()     # see link/mavlink.py: keep full collections from stalling a loop
        self.wall_start = self.clock()
        self._next_counter_log = self.wall_start + COUNTER_LOG_PERIOD_S
        self._record_truth()
        try:
            if self.speedup > 0.0:
                self._run_paced()
            else:
                self._run_free()
        finally:
            self.wall_end = self.clock()
            self.truth.flush()

    def _run_free(self) -> None:
        ep = self.ep
        ep.set_nonblocking()
        while not self._done():
            self._drain()
            self._loop()
            if self.world.k & 255 == 0:
                now = self.clock()
                if now >= self._next_counter_log:
                    self._log_counters(now)

    def _run_paced(self) -> None:
        from sim_vehicle.link.mavlink import _reduce_timer_slack
        _reduce_timer_slack()
        ep = self.ep
        ep.set_nonblocking()
        clock = self.clock
        period = self.world.dt_s / self.speedup
        t0, k = self.wall_start, 0
        lat, mask = self.lateness_s, _LATENESS_WINDOW - 1
        while not self._done():
            deadline = t0 + k * period
            while True:
                now = clock()
                remaining = deadline - now
                if remaining <= 0.0:
                    break
                if ep.wait(remaining):
                    self._drain()
                if self.stop_reason is not None:
                    return
            self._drain()
            late = now - deadline
            lat[self.world.k & mask] = late
            self.max_lateness_s = max(self.max_lateness_s, late)
            self._loop()
            k += 1
            if late > REALTIME_MAX_LAG_S:     # paused, starved, or N times real time is too fast
                self.counters.realtime_overruns += 1
                if now >= self._next_lag_warning:
                    self._next_lag_warning = now + COUNTER_LOG_PERIOD_S
                    self.log.warning("%.3f s behind schedule at t = %.3f s; schedule reset (%d so "
                                     "far)", late, self.world.t_s, self.counters.realtime_overruns)
                t0, k = clock(), 1
            if now >= self._next_counter_log:
                self._log_counters(now)

    # --- one loop ----------------------------------------------------------------------
    def _loop(self) -> None:
        w, ap = self.world, self.ap
        cmd = ap.step(w.t_s, estimate(w))
        if ap.armed != self._world_armed:
            self._sync_armed()
        if ap.gcs_fs.active and not self._was_failsafe:
            self.counters.failsafes += 1
            self.log.warning("t = %.3f s: ground-station link lost: failsafe", w.t_s)
        self._was_failsafe = ap.gcs_fs.active
        self._emit()
        f = self._fmax
        # The command is the normalized ESC input x; the world takes x · max_thrust_per_motor_n (N),
        # as in the `none` contract, and maps it through its actuator model when it has one.
        w.advance((cmd[0] * f, cmd[1] * f, cmd[2] * f, cmd[3] * f))
        self._record_truth()
        if w.k % w.steps_per_s == 0:
            self.truth.flush()

    def _sync_armed(self) -> None:
        """Tell a world with an actuator model (its ``set_armed``) whether the motors may idle."""
        self._world_armed = self.ap.armed
        set_armed = getattr(self.world, "set_armed", None)
        if set_armed is not None:
            set_armed(self.ap.armed)

    def _record_truth(self) -> None:
        w = self.world
        self.truth.row(w.t_s, w.state_list, w.euler_rpy, w.mass_kg, w.wind_list, self.ap.armed)
        if w.mass_changed:
            self.log.info("t = %.3f s: mass now %.6g kg (scenario event)", w.t_s, w.mass_kg)

    def _emit(self) -> None:
        parts = []
        tel = self.tel
        tel.errors_comm = self.counters.rejected
        for sev, text in self.ap.events:
            self.log.info("t = %.3f s: %s", self.world.t_s, text)
            parts.append(tel.pack(self.mav.statustext_encode(_SEVERITY[sev], text.encode()[:50])))
        self.ap.events.clear()
        for mid in self.sched.due(self.world.time_usec):
            data = tel.encode(mid)
            if data is not None:
                parts.extend(tel.take_extra())
                parts.append(data)
        for _ in range(min(PARAMS_PER_LOOP, len(self._param_queue))):
            parts.append(params.param_value(self, self._param_queue.popleft()))
        if parts:
            self.send_now(b"".join(parts))

    def send_now(self, data: bytes) -> None:
        self.ep.send(data)
        self.counters.tx_datagrams += 1

    def note_unsupported(self, cmd: int, param1: float) -> None:
        """Log each unsupported (command, param1) once: what ground stations ask that we lack."""
        key = (cmd, param1 if math.isfinite(param1) else -1.0)
        if key not in self._unsupported_seen:
            self._unsupported_seen.add(key)
            name = M.enums["MAV_CMD"][cmd].name if cmd in M.enums["MAV_CMD"] else str(cmd)
            self.log.info("unsupported command %s (param1 %g): MAV_RESULT_UNSUPPORTED", name, key[1])

    def count_command(self, r: Result) -> None:
        c = self.counters
        if r.ok:
            c.commands_accepted += 1
        elif r.result == "unsupported":
            c.commands_unsupported += 1
        else:
            c.commands_refused += 1

    # --- input -------------------------------------------------------------------------
    def _drain(self) -> None:
        while True:
            data = self.ep.recv_nowait()
            if data is None:
                return
            self._handle_datagram(data)

    def _handle_datagram(self, data) -> None:
        c = self.counters
        c.rx_datagrams += 1
        if self.signing is not None:   # only the frames our key signed go on, unsigned again
            data = link_signing.verified(self.signing, self.ep, data, c)
            if not data:
                return
        rx = self.rx
        msgs = rx.parse_buffer(data)
        if rx.buf_len() != 0:       # a datagram ends mid-frame: drop the tail
            c.truncated += 1
            rx.buf = bytearray()
            rx.buf_index = 0
            rx.expected_length = M.HEADER_LEN_V1 + 2
        for m in msgs or ():
            c.rx_messages += 1
            self._dispatch(m)

    def _dispatch(self, m) -> None:
        c = self.counters
        mid = m.get_msgId()
        if mid == M.MAVLINK_MSG_ID_BAD_DATA:
            c.bad_data += 1
        elif mid == M.MAVLINK_MSG_ID_UNKNOWN:
            c.unknown_msgid += 1
        elif mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            self._on_heartbeat(m)
        elif mid == M.MAVLINK_MSG_ID_TIMESYNC:
            if m.tc1 == 0:
                self.send_now(self.tel.pack(self.mav.timesync_encode(
                    self.world.time_usec * 1000, m.ts1)))
        elif mid == M.MAVLINK_MSG_ID_MANUAL_CONTROL:
            setpoints.on_manual_control(self, m)
        elif hasattr(m, "target_system") and not _to_us(
                m.target_system, getattr(m, "target_component", 0), self.system_id):
            c.misaddressed += 1
        elif mid in (M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT):
            commands.handle_command(self, m, mid == M.MAVLINK_MSG_ID_COMMAND_INT)
        elif mid == M.MAVLINK_MSG_ID_SET_MODE:
            commands.handle_set_mode(self, m)
        elif mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            self._param_queue = deque(range(len(self.params)))
        elif mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            params.on_param_read(self, m)
        elif mid == M.MAVLINK_MSG_ID_PARAM_SET:
            params.on_param_set(self, m)
        elif mid == M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
            setpoints.on_attitude_target(self, m)
        elif mid == M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM and self.kind == "ardupilot":
            setpoints.on_request_data_stream(self, m)
        else:
            c.other_messages += 1

    def _on_heartbeat(self, m) -> None:
        src = (m.get_srcSystem(), m.get_srcComponent())
        if src[0] == self.system_id:
            return
        if src not in self._gcs_seen:
            self._gcs_seen.add(src)
            self.log.info("heard heartbeat from system %d component %d (type %d)", *src, m.type)
        g = self.ap.g
        if (src[0] == g.gcs_sysid) if g.gcs_sysid else (m.type == M.MAV_TYPE_GCS):
            self.counters.gcs_heartbeats += 1
            self.ap.gcs_heartbeat()

    # --- reporting ---------------------------------------------------------------------
    def _log_counters(self, now: float) -> None:
        self._next_counter_log = now + COUNTER_LOG_PERIOD_S
        self.log.info("t = %.3f s steps = %d mode %s armed %s link: %s", self.world.t_s,
                      self.world.k, self.ap.mode.name, self.ap.armed, self.counters.line())

    def timing_summary(self) -> dict[str, float]:
        n = min(self.world.k, _LATENESS_WINDOW)
        if self.speedup <= 0.0 or n == 0:
            return {}
        lat = self.lateness_s[:n] if self.world.k <= _LATENESS_WINDOW else self.lateness_s
        return {"steps": int(n), "p50_s": float(np.percentile(lat, 50)),
                "p99_s": float(np.percentile(lat, 99)), "max_s": float(self.max_lateness_s)}

