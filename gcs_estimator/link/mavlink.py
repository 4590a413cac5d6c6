"""Ground-station MAVLink 2 link (contract: docs/contract.md).

pymavlink's ``dialects.v20.common`` encoder/parser over a raw, non-blocking UDP socket
(SO_RCVBUF 4 MiB). We are system 255, component 190; the vehicle is system 1, component 1.
``udpin:HOST:PORT`` listens and replies to the address the vehicle was last heard from;
``udpout:HOST:PORT`` sends to that address from an ephemeral port.

The link owns wall-clock time (heartbeat, lost link, ACK timeouts, publish rate); vehicle time
comes only from telemetry (telemetry.py). Nothing happens in the background: heartbeats go out,
datagrams are read and the lost-link check runs inside :meth:`GcsLink.poll` and the blocking
commands, so poll at least every ``1 / heartbeat_hz`` seconds.

Typical lockstep loop::

    with GcsLink(cfg.link, tlog_path=out / "telemetry.tlog") as link:   # close() disarms
        while link.status is LinkStatus.WAITING:
            link.poll(0.1)                     # until the vehicle is heard (add a deadline)
        link.arm()                             # CommandError if refused / no ACK
        while True:
            ev = link.poll(timeout_s)
            if ev == ACCEPTED:   u = control(link.sample); link.send_motor_fractions(u)
            elif ev == REJECTED: link.send_motor_fractions(u_last)   # keep lockstep going
            elif ev == LINK_LOST: break                              # link.status_reason says why

Lockstep keep-alive (bad links): after a motor command, if no new step (accepted, or rejected as
unusable but new) arrives within ``cfg.lockstep_keepalive_s``, poll() re-sends the same command
(same time_usec and fractions, new sequence number; ``counts["tx_keepalive"]``) and again every
period until one does, at most KEEPALIVE_MAX_REPEATS times. A lost command is then answered at once; a lost telemetry datagram is
recovered because the vehicle re-sends its pending step when it sees the command for the step it
has already advanced past (sim_vehicle/link/mavlink.py). Duplicate / out-of-order steps (re-sent or
duplicated datagrams) are not new: answer them with :meth:`repeat_command` (rate-limited), never
with a new command.

Only the vehicle's autopilot (system 1, component 1) is listened to: another system's frames are counted
``rx_foreign``, another component's of the vehicle's system (a camera, a companion computer, a GCS
component) ``rx_other_component``; neither is used nor keeps the link alive (both are in the tlog).

MAVLink 2 signing (``signing=`` a mavsign.signing.Signing, from ``--signing-key FILE`` or ``[link]
signing_key_file``; link_signing.py): every frame sent is signed; a frame received is used only when
signed with the key and newer than the last one of its stream (the others are dropped before parsing,
counted ``rx_unsigned`` / ``rx_bad_signature`` / ``rx_replayed``). Without a key, signed frames are
dropped (``rx_signed``): the service uses only telemetry whose signing matches its own. While no vehicle
has been heard, a vehicle frame whose signing does not match makes :meth:`GcsLink.poll` raise
:class:`SigningError` (one line: what does not match), so the service never arms a vehicle it cannot
authenticate or that cannot authenticate it. The telemetry log holds the frames as an unsigned link
carries them (signatures checked on receipt, added on sending), so it replays without the key and never
holds anything derived from it. Estimates go back as NAMED_VALUE_FLOAT (publish.py).
"""

from __future__ import annotations

import collections
import enum
import errno
import math
import select
import socket
import time
from pathlib import Path
from typing import Callable, Mapping

from pymavlink.dialects.v20 import common as mavlink2

from gcs_estimator.config.service import LinkConfig, parse_connect_url
from gcs_estimator.link.codec import (  # noqa: F401 — FastDecoder, FastFramer, LEAN_STEP_FIELDS re-exported
    _SET_ACTUATOR_CONTROL_TARGET,
    LEAN_STEP_FIELDS,
    FastDecoder,
    FastFramer,
    decode_datagram,
)
from gcs_estimator.link.commands import (  # noqa: F401 — the errors and mav_result_name re-exported
    VEHICLE_COMPONENT_ID,
    VEHICLE_SYSTEM_ID,
    CommandError,
    LinkError,
    VehicleCommands,
    mav_result_name,
)
from gcs_estimator.link.link_signing import SIGNING_MISMATCH, ReceiveSigning, SigningError  # noqa: F401
from gcs_estimator.link.publish import NAME_MAX_CHARS, EstimatePublisher  # noqa: F401
from gcs_estimator.link.telemetry import ACCEPTED, NOT_A_STEP, REJECTED, TelemetryAssembler
from gcs_estimator.link.tlog import TlogWriter
from mavsign.signing import IFLAG_SIGNED, Signing

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190
RCVBUF_BYTES = 4 * 1024 * 1024
KEEPALIVE_MAX_REPEATS = 8      # keep-alive copies of one command at most (then the vehicle's own re-send;
                               # and a realtime vehicle's failsafe is not held off by a stale command)

# poll() results (ACCEPTED / REJECTED re-exported from telemetry)
TIMEOUT = NOT_A_STEP           # nothing completed a step before the timeout
LINK_LOST = 3                  # the link just went LOST (see status_reason)

_MSG_ID_HEARTBEAT = 0
_MSG_ID_COMMAND_ACK = 77
_OLD_STEP = ("duplicate", "out_of_order")    # rejections of a step already heard (not a new one)


def _is_vehicle(system: int, component: int, _msg_id: int) -> bool:
    """A frame of the vehicle's autopilot (the contract's 1/1): its signing must match ours."""
    return system == VEHICLE_SYSTEM_ID and component == VEHICLE_COMPONENT_ID


__all__ = ["GcsLink", "LinkStatus", "LinkError", "CommandError", "SigningError", "TIMEOUT", "ACCEPTED",
           "REJECTED", "LINK_LOST", "FastDecoder", "FastFramer"]


class LinkStatus(enum.Enum):
    WAITING = "waiting"        # open, the vehicle not heard yet
    CONNECTED = "connected"    # the vehicle heard within link_lost_timeout_s
    LOST = "lost"              # nothing from the vehicle for link_lost_timeout_s
    CLOSED = "closed"


class GcsLink(VehicleCommands):
    """The service's side of the contract: telemetry in (as samples), commands out (commands.py)."""

    def __init__(self, cfg: LinkConfig, tlog_path: str | Path | None = None,
                 clock: Callable[[], float] = time.monotonic, signing: Signing | None = None) -> None:
        self.cfg = cfg
        self.signing = signing
        self._mode, host, port = parse_connect_url(cfg.connect)
        self._clock = clock
        self.mav = mavlink2.MAVLink(None, srcSystem=GCS_SYSTEM_ID, srcComponent=GCS_COMPONENT_ID)
        self.mav.robust_parsing = True
        self.assembler = TelemetryAssembler(cfg.dt_min_s, cfg.dt_max_s)
        self.sample = self.assembler.sample           # view of the last accepted sample
        self.status = LinkStatus.WAITING
        self.status_reason = "vehicle not heard yet"
        self.vehicle_address: tuple[str, int] | None = None
        self.vehicle_armed: bool | None = None        # from the vehicle's HEARTBEAT base_mode
        self.acks: dict[int, int] = {}                # command -> MAV_RESULT of its last COMMAND_ACK to us
        self.counts = {"rx_datagrams": 0, "rx_messages": 0, "rx_bad": 0, "rx_foreign": 0, "rx_other_component": 0,
                       "tx_messages": 0, "tx_errors": 0, "tx_keepalive": 0, "tx_repeat": 0,
                       "rx_unsigned": 0, "rx_bad_signature": 0, "rx_replayed": 0, "rx_signed": 0}
        self._rx_signing = ReceiveSigning(signing, self.counts, _is_vehicle)
        self._pending: collections.deque = collections.deque()
        self._rxbuf_size = 65535
        self._controls = [0.0] * 8
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
            self.rcvbuf_bytes = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
            if self._mode == "udpin":
                self._sock.bind((host, port))
            else:
                self._sock.bind(("0.0.0.0", 0))
                self.vehicle_address = (socket.gethostbyname(host), port)
            self._sock.setblocking(False)
        except OSError:
            self._sock.close()
            raise
        self._poller = select.poll()
        self._poller.register(self._sock.fileno(), select.POLLIN)
        self._tlog = TlogWriter(tlog_path) if tlog_path is not None else None
        self._fast_rx = FastDecoder(lean=LEAN_STEP_FIELDS)
        now = clock()
        self._t_open = now
        self._last_rx = now
        self._hb_period = 1.0 / cfg.heartbeat_hz
        self._next_hb = now
        self._publisher = EstimatePublisher(self, 1.0 / cfg.publish_hz, clock)
        # lockstep keep-alive: the last motor command (time_usec, c0..c3), when it was last sent,
        # and when to re-send it (inf: a new step arrived since, or keep-alive off)
        self._ka_period = cfg.lockstep_keepalive_s
        self._ka_due = math.inf
        self._ka_left = 0
        self._last_cmd: tuple | None = None
        self._last_cmd_sent = -math.inf

    # --- lifecycle -------------------------------------------------------------------------
    @property
    def local_address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    def fileno(self) -> int:
        """The UDP socket's file descriptor (to wait for readability, e.g. with select.poll)."""
        return self._sock.fileno()

    def has_pending(self) -> bool:
        """True when parsed messages are already queued: the next poll() will not need the socket."""
        return bool(self._pending)

    @property
    def last_imu_time_usec(self) -> int:
        """time_usec of the last HIGHRES_IMU heard (accepted or not): what commands echo."""
        return self.assembler.last_imu_time_usec

    @property
    def signing_problem(self) -> str | None:
        """Why the vehicle's signing does not match ours (SIGNING_MISMATCH), while no vehicle frame has been
        accepted (status WAITING); None otherwise."""
        m = self._rx_signing.mismatch
        return m[0] if m is not None and self.status is LinkStatus.WAITING else None

    def seconds_since_rx(self) -> float:
        return self._clock() - self._last_rx

    def keepalive_wait_s(self) -> float:
        """Seconds until poll() re-sends the last motor command (0 when due; inf when no keep-alive
        is pending): a caller that waits on :meth:`fileno` itself should not wait longer."""
        due = self._ka_due
        if due == math.inf:
            return math.inf
        return max(due - self._clock(), 0.0)

    def close(self, disarm: bool = True) -> None:
        """Try once to disarm (if a vehicle was heard), then close the socket and the tlog."""
        if self.status is LinkStatus.CLOSED:
            return
        if disarm and self.vehicle_address is not None and self.status is not LinkStatus.WAITING:
            try:
                self.disarm(retries=0)
            except (LinkError, OSError):
                pass
        self._sock.close()
        if self._tlog is not None:
            self._tlog.close()
        self.status = LinkStatus.CLOSED
        self.status_reason = "closed by the service"

    def __enter__(self) -> "GcsLink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- receive ---------------------------------------------------------------------------
    def poll(self, timeout_s: float) -> int:
        """Process telemetry until a step completes or ``timeout_s`` passes.

        Returns ACCEPTED (a new sample in ``self.sample``), REJECTED (a step was rejected:
        ``assembler.last_reject``; still answer it in lockstep), LINK_LOST (the link just went
        lost) or TIMEOUT. Handles heartbeats and the lost-link check on the way. SigningError while no
        vehicle has been heard and a vehicle frame's signing does not match ours.
        """
        if self.status is LinkStatus.CLOSED:
            raise LinkError("poll() on a closed link")
        if self.signing_problem is not None:
            raise SigningError(self.signing_problem)
        rx_signing = self._rx_signing
        clock = self._clock
        deadline = clock() + timeout_s
        pending = self._pending
        while True:
            while pending:
                r = self._handle(pending.popleft())
                if r != NOT_A_STEP:
                    return r
            if rx_signing.mismatch is not None and self.status is LinkStatus.WAITING:
                raise SigningError(rx_signing.mismatch[0])
            now = clock()
            if self._housekeeping(now):
                return LINK_LOST
            if now >= self._ka_due:
                self._keepalive(now)
            remaining = deadline - now
            if remaining <= 0.0:
                return TIMEOUT
            wait = self._next_event(now)
            ka = self._ka_due - now
            self._receive(min(remaining, wait, ka if ka > 0.0 else 0.0))

    def _next_event(self, now: float) -> float:
        """Seconds until housekeeping has something to do (heartbeat due, link-lost check)."""
        wait = self._next_hb - now if self.vehicle_address is not None else 1.0
        if self.status is LinkStatus.CONNECTED:
            wait = min(wait, self._last_rx + self.cfg.link_lost_timeout_s - now)
        return max(wait, 0.0) + 1e-4

    def _keepalive(self, now: float) -> None:
        """No new step since the last command for lockstep_keepalive_s: send it again."""
        self._ka_left -= 1
        self._ka_due = now + self._ka_period if self._ka_left > 0 else math.inf
        if self._last_cmd is None or self.vehicle_address is None or self.status is not LinkStatus.CONNECTED:
            return
        self.counts["tx_keepalive"] += 1
        self._send_command(*self._last_cmd)

    def repeat_command(self) -> bool:
        """Answer a duplicate / out-of-order step: re-send the last motor command (its own time_usec)
        unless it went out less than ``lockstep_keepalive_s`` ago (then the keep-alive covers it, and a
        duplicated datagram does not start a chain of duplicates). With the keep-alive off, always.
        Returns True when sent."""
        if self._last_cmd is None or self.vehicle_address is None:
            return False
        if self._clock() - self._last_cmd_sent < self._ka_period:
            return False
        self.counts["tx_repeat"] += 1
        self._send_command(*self._last_cmd)
        return True

    def _handle(self, msg) -> int:
        if type(msg) is tuple:    # a lean item (FastDecoder): (msg_id, src_system, values, frame)
            r = self.assembler.on_values(msg[0], msg[2])
        else:
            mid = msg._header.msgId   # not msg.id: HIGHRES_IMU has a field named "id"
            if mid == _MSG_ID_HEARTBEAT:
                self.vehicle_armed = bool(msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
                return NOT_A_STEP
            if mid == _MSG_ID_COMMAND_ACK:
                # ours (or broadcast): another ground station's commands are ACKed on the same link
                mav = self.mav
                if msg.target_system in (0, mav.srcSystem) and msg.target_component in (0, mav.srcComponent):
                    self.acks[msg.command] = int(msg.result)
                return NOT_A_STEP
            r = self.assembler.on_message(msg)
        if r != NOT_A_STEP and (r == ACCEPTED or self.assembler.last_reject not in _OLD_STEP):
            self._ka_due = math.inf      # a new step: the vehicle has our command; the caller answers it
        return r

    def _receive(self, wait_s: float, sink: Callable | None = None) -> int:
        """Read every datagram available (waiting up to wait_s for the first one); parsed
        vehicle messages go to ``sink`` (default: the pending queue). Returns datagrams read."""
        sock = self._sock
        n = 0
        while True:
            try:
                data, addr = sock.recvfrom(self._rxbuf_size)
            except BlockingIOError:
                if n or wait_s <= 0.0:
                    return n
                self._poller.poll(math.ceil(wait_s * 1000.0))
                wait_s = 0.0
                continue
            except ConnectionRefusedError:   # ICMP from an earlier send: harmless for UDP
                continue
            n += 1
            self._on_datagram(data, addr, sink)

    def _on_datagram(self, data: bytes, addr, sink) -> None:
        c = self.counts
        c["rx_datagrams"] += 1
        if self.signing is not None:   # only the frames our key signed go on, unsigned again
            data = self._rx_signing.verify(data)
            if not data:
                return
        msgs, bad = decode_datagram(self._fast_rx, self.mav, data)
        if bad:
            c["rx_bad"] += bad
        if not msgs:
            return
        t_unix = time.time()
        logged = []
        vehicle_heard = False
        push = self._pending.append if sink is None else sink
        for m in msgs:
            if type(m) is tuple:         # a lean item (FastDecoder): (msg_id, src_system, values, frame)
                logged.append(m[3])
                src, comp = m[1], m[3][6]
            else:
                h = m._header
                if h.msgId < 0:          # BAD_DATA / UNKNOWN: counted, never logged (a tlog record is a frame)
                    c["rx_bad"] += 1
                    continue
                if h.incompat_flags & IFLAG_SIGNED:   # signed, and we have no key (else verified and
                    self._rx_signing.signed_without_key(m.get_msgbuf())   # unsigned again above): not used
                    continue
                logged.append(m.get_msgbuf())
                src, comp = h.srcSystem, h.srcComponent
            if src != VEHICLE_SYSTEM_ID:
                c["rx_foreign"] += 1
                continue
            if comp != VEHICLE_COMPONENT_ID:      # another component of the vehicle's system: not its autopilot
                c["rx_other_component"] += 1
                continue
            c["rx_messages"] += 1
            vehicle_heard = True
            push(m)
        if self._tlog is not None and logged:
            self._tlog.write_many(logged, t_unix)
        if vehicle_heard:
            self._last_rx = self._clock()
            if self._mode == "udpin":
                self.vehicle_address = addr
            if self.status is not LinkStatus.CONNECTED:
                first = self.status is LinkStatus.WAITING
                self.status = LinkStatus.CONNECTED
                self.status_reason = f"vehicle heard from {addr[0]}:{addr[1]}"
                if first:   # greet at once rather than at the next poll
                    self._housekeeping(self._clock())

    def _housekeeping(self, now: float) -> bool:
        """Heartbeat, tlog flush, lost-link check. True when the link just went lost."""
        if now >= self._next_hb and self.vehicle_address is not None:  # due at once when heard
            self._send(self.mav.heartbeat_encode(
                mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink2.MAV_STATE_ACTIVE))
            self._next_hb = max(self._next_hb + self._hb_period, now)
            if self._tlog is not None:
                self._tlog.maybe_flush()
        if self.status is LinkStatus.CONNECTED:
            silent = now - self._last_rx
            if silent > self.cfg.link_lost_timeout_s:
                self.status = LinkStatus.LOST
                self.status_reason = (f"no message from the vehicle for {silent:.2f} s "
                                      f"(link_lost_timeout_s = {self.cfg.link_lost_timeout_s:g}); "
                                      f"last step time_usec = {self.assembler.last_imu_time_usec}")
                return True
        return False

    # --- send ------------------------------------------------------------------------------
    def _send(self, msg) -> None:
        if self.vehicle_address is None:
            raise LinkError("no vehicle address yet (nothing heard from the vehicle)")
        mav = self.mav
        buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF    # pack() alone does not advance the sequence
        self._send_frame(buf)

    def _send_frame(self, buf: bytes) -> None:
        """Send one packed frame (the sequence number already advanced; signed here on a signed link) and
        log it (unsigned)."""
        if self.vehicle_address is None:
            raise LinkError("no vehicle address yet (nothing heard from the vehicle)")
        try:
            self._sock.sendto(buf if self.signing is None else self.signing.sign(buf), self.vehicle_address)
        except OSError as exc:
            if exc.errno not in (errno.ECONNREFUSED, errno.ENOBUFS, errno.EAGAIN):
                raise
            self.counts["tx_errors"] += 1
        self.counts["tx_messages"] += 1
        if self._tlog is not None:
            self._tlog.write(buf)

    def send_motor_fractions(self, fractions, time_usec: int | None = None) -> None:
        """SET_ACTUATOR_CONTROL_TARGET (target 1/1, group 0), controls[0..3] = motors 1..4 as
        fractions of max thrust. ``time_usec`` defaults to the last HIGHRES_IMU heard (lockstep
        echo). ValueError on a non-finite fraction (the vehicle would ignore the message)."""
        c = self._controls
        c[0], c[1], c[2], c[3] = (float(f) for f in fractions)
        if not math.isfinite(c[0] + c[1] + c[2] + c[3]):
            raise ValueError(f"non-finite motor fraction in {c[:4]}")
        t = self.assembler.last_imu_time_usec if time_usec is None else time_usec
        if self.vehicle_address is None:
            raise LinkError("no vehicle address yet (nothing heard from the vehicle)")
        cmd = (max(t, 0), c[0], c[1], c[2], c[3])
        self._last_cmd = cmd
        self._send_command(*cmd)
        if self._ka_period > 0.0:
            self._ka_due = self._last_cmd_sent + self._ka_period
            self._ka_left = KEEPALIVE_MAX_REPEATS

    def _send_command(self, t: int, c0: float, c1: float, c2: float, c3: float) -> None:
        if self.mav.signing.sign_outgoing:
            self._send(self.mav.set_actuator_control_target_encode(
                t, 0, VEHICLE_SYSTEM_ID, VEHICLE_COMPONENT_ID, [c0, c1, c2, c3, 0.0, 0.0, 0.0, 0.0]))
        else:
            # = set_actuator_control_target_encode(...).pack(mav), struct-packed (tests/test_gcs_link.py)
            fr = _SET_ACTUATOR_CONTROL_TARGET
            self._send_frame(fr.frame(self.mav, fr.pack_payload(t, c0, c1, c2, c3, 0.0, 0.0, 0.0, 0.0,
                                                                0, VEHICLE_SYSTEM_ID, VEHICLE_COMPONENT_ID)))
        self._last_cmd_sent = self._clock()

    def publish_estimates(self, values: Mapping[str, float], force: bool = False) -> bool:
        """NAMED_VALUE_FLOAT per entry (name <= 10 ASCII chars; NaN = not valid), at most
        ``publish_hz`` (unless ``force``). Returns True when sent (publish.py)."""
        return self._publisher.publish(values, force)
