"""The passive side of ``gcs-estimator listen``: one UDP socket, every MAVLink system heard on it.

Unlike :class:`gcs_estimator.link.mavlink.GcsLink` (one vehicle, system 1, lockstep steps), the listener
takes messages from any system id and keeps, per system (:class:`System`), where it was heard from, what
its HEARTBEAT says (autopilot, type, armed, mode, state), when it was last heard (wall clock: the link-loss
check) and how many messages its sequence numbers say were lost (per component: MAVLink 2's 8-bit ``seq``
counts every message a component sends on the link, so a jump of k means k − 1 lost messages).

Decoding: the high-rate telemetry goes through :class:`FastDecoder` as lean tuples (the fields listed in
:data:`LEAN`), anything else through pymavlink's ``ardupilotmega`` dialect (a superset of ``common``), so
ArduPilot's own messages are understood too. Every frame heard is written to the tlog with its receive
time, and so is every frame sent.

Components: a system's state and telemetry come from its autopilot, component 1 (MAV_COMP_ID_AUTOPILOT1, as
docs/contract.md fixes it). The estimation's messages (:data:`TELEMETRY`) and non-GCS heartbeats from another
component of the system (a camera, a gimbal, a companion computer) are dropped and counted
``rx_other_component`` (their sequence numbers still count, so losses stay right); anything else they send
(STATUSTEXT, a GCS component's heartbeat, ...) goes on as before.

Signing (``signing=``, from ``listen --signing-key FILE`` or ``[link] signing_key_file``; link_signing.py):
what is sent is signed; only frames signed with the key are used, the others dropped before parsing and
counted (``rx_unsigned``, ``rx_bad_signature``, ``rx_replayed``); without a key, signed frames are dropped
(``rx_signed``). The first of those that is a vehicle's telemetry is :attr:`Listener.signing_mismatch`.

Sending: :meth:`Listener.send` packs a message with our ids and sends it to the address the system was last
heard from (``udpin``) or to the URL's address (``udpout``). A HEARTBEAT goes to every such address at
``heartbeat_hz`` from :meth:`Listener.poll`. Its type is ``MAV_TYPE_ONBOARD_CONTROLLER`` while listening
(a passive listener must not keep a vehicle's ground-station-loss failsafe quiet) and ``MAV_TYPE_GCS``
once the caller commands the vehicle (``commanding = True``: ``listen --excite``).
"""

from __future__ import annotations

import math
import os
import select
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as apm  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from gcs_estimator.config.service import parse_connect_url  # noqa: E402
from gcs_estimator.link.codec import decode_datagram  # noqa: E402
from gcs_estimator.link.link_signing import ReceiveSigning  # noqa: E402
from gcs_estimator.link.mavlink import RCVBUF_BYTES, FastDecoder  # noqa: E402
from gcs_estimator.link.tlog import TlogWriter  # noqa: E402
from mavsign.signing import IFLAG_SIGNED, Signing  # noqa: E402

LISTEN_SYSTEM_ID = 255
LISTEN_COMPONENT_ID = 191         # MAV_COMP_ID_ONBOARD_COMPUTER: not the 190 a GCS (and `run`) uses
AUTOPILOT_COMPONENT_ID = 1        # MAV_COMP_ID_AUTOPILOT1: the vehicle's autopilot (docs/contract.md)
SEQ_GAP_MAX = 128                 # a backward or huge jump is a restart or a reorder, not a loss

M = mavlink2
# message id → the fields decoded as a lean tuple (values in this order); see link_topics.py
LEAN = {
    M.MAVLINK_MSG_ID_HIGHRES_IMU: ("time_usec", "xgyro", "ygyro", "zgyro", "xacc", "yacc", "zacc",
                                   "fields_updated"),
    M.MAVLINK_MSG_ID_SCALED_IMU: ("time_boot_ms", "xgyro", "ygyro", "zgyro", "xacc", "yacc", "zacc"),
    M.MAVLINK_MSG_ID_RAW_IMU: ("time_usec", "xgyro", "ygyro", "zgyro", "xacc", "yacc", "zacc"),
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: ("time_usec", "port", *(f"servo{i}_raw" for i in range(1, 17))),
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: ("time_usec", *(f"actuator[{i}]" for i in range(16))),
    M.MAVLINK_MSG_ID_ATTITUDE: ("time_boot_ms", "roll", "pitch", "yaw"),
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: ("time_boot_ms", "z", "vz"),
    M.MAVLINK_MSG_ID_RAW_RPM: ("index", "frequency"),
    apm.MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4: tuple(f"rpm[{i}]" for i in range(4)),
}
# what the estimation (listen_topics.py) and --excite take from a vehicle: only from its autopilot component
TELEMETRY = frozenset(LEAN) | {M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE}
_FAST_TYPES = (M.MAVLink_heartbeat_message, M.MAVLink_sys_status_message, M.MAVLink_attitude_message,
               M.MAVLink_local_position_ned_message, M.MAVLink_highres_imu_message,
               M.MAVLink_actuator_output_status_message, M.MAVLink_command_ack_message,
               M.MAVLink_servo_output_raw_message, M.MAVLink_scaled_imu_message, M.MAVLink_raw_imu_message,
               M.MAVLink_extended_sys_state_message, M.MAVLink_attitude_quaternion_message,
               M.MAVLink_battery_status_message, M.MAVLink_raw_rpm_message, apm.MAVLink_esc_telemetry_1_to_4_message)


def _lean_getter(fields: tuple[str, ...]):
    """A message object → the same values tuple FastDecoder's lean items hold (fields "name" or "name[i]")."""
    parts = [(f.partition("[")[0], int(f.partition("[")[2][:-1]) if "[" in f else None) for f in fields]

    def get(m) -> tuple:
        return tuple(getattr(m, n) if i is None else getattr(m, n)[i] for n, i in parts)
    return get


_LEAN_GET = {k: _lean_getter(v) for k, v in LEAN.items()}


@dataclass
class Item:
    """One message heard: lean (``values`` a tuple in :data:`LEAN` order) or a pymavlink message (``msg``)."""

    sysid: int
    compid: int
    msg_id: int
    values: tuple | None
    msg: object | None
    t_rx: float                 # wall clock (monotonic) when its datagram was read


@dataclass
class System:
    """What the listener knows about one MAVLink system."""

    sysid: int
    address: tuple[str, int] | None = None
    first_rx: float = math.nan
    last_rx: float = math.nan
    heartbeat: object | None = None           # the last HEARTBEAT (pymavlink message)
    autopilot_compid: int | None = None
    received: int = 0
    lost: int = 0                             # from sequence gaps
    _seq: dict[int, int] = field(default_factory=dict)

    @property
    def is_vehicle(self) -> bool:
        hb = self.heartbeat
        return hb is not None and hb.type != M.MAV_TYPE_GCS and hb.autopilot != M.MAV_AUTOPILOT_INVALID

    @property
    def armed(self) -> bool | None:
        hb = self.heartbeat
        return None if hb is None else bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    def count_seq(self, compid: int, seq: int) -> None:
        prev = self._seq.get(compid)
        self._seq[compid] = seq
        self.received += 1
        if prev is not None:
            gap = (seq - prev - 1) & 0xFF
            if gap < SEQ_GAP_MAX:
                self.lost += gap


class Listener:
    """The socket, the systems heard on it, heartbeats, the tlog (see the module docstring)."""

    def __init__(self, connect: str, tlog_path: str | Path | None = None, heartbeat_hz: float = 1.0,
                 source_system: int = LISTEN_SYSTEM_ID, source_component: int = LISTEN_COMPONENT_ID,
                 clock: Callable[[], float] = time.monotonic, signing: Signing | None = None) -> None:
        self.mode, host, port = parse_connect_url(connect)
        self.clock = clock
        self.mav = apm.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        self.systems: dict[int, System] = {}
        self.commanding = False
        self.counts = {"rx_datagrams": 0, "rx_messages": 0, "rx_bad": 0, "rx_other_component": 0,
                       "tx_messages": 0, "tx_errors": 0}
        self.signing = signing
        self._rx_signing = ReceiveSigning(signing, self.counts, self._is_vehicle_frame)
        self._fast = FastDecoder(types=_FAST_TYPES, lean=LEAN)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
            self.rcvbuf_bytes = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
            if self.mode == "udpin":
                self._sock.bind((host, port))
                self._peer = None
            else:
                self._sock.bind(("0.0.0.0", 0))
                self._peer = (socket.gethostbyname(host), port)
            self._sock.setblocking(False)
        except OSError:
            self._sock.close()
            raise
        self._poller = select.poll()
        self._poller.register(self._sock.fileno(), select.POLLIN)
        self._tlog = TlogWriter(tlog_path) if tlog_path is not None else None
        self._hb_period = 1.0 / heartbeat_hz
        self._next_hb = clock()
        self.closed = False

    @property
    def local_address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    @property
    def signing_mismatch(self) -> tuple[str, int] | None:
        """(the SIGNING_MISMATCH line, system id) of the first vehicle telemetry frame whose signing did not
        match ours (link_signing.py), or None."""
        return self._rx_signing.mismatch

    def _is_vehicle_frame(self, system: int, component: int, msg_id: int) -> bool:
        return component == AUTOPILOT_COMPONENT_ID and msg_id in TELEMETRY and system != self.mav.srcSystem

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._sock.close()
        if self._tlog is not None:
            self._tlog.close()

    # --- receive ---------------------------------------------------------------------------
    def poll(self, timeout_s: float) -> list[Item]:
        """Every message that arrives within ``timeout_s`` (returns as soon as one datagram was read)."""
        now = self.clock()
        if now >= self._next_hb:
            self._heartbeats(now)
        items: list[Item] = []
        wait = max(0.0, min(timeout_s, self._next_hb - now))
        while True:
            try:
                data, addr = self._sock.recvfrom(65535)
            except BlockingIOError:
                if items or wait <= 0.0:
                    return items
                self._poller.poll(math.ceil(wait * 1000.0))
                wait = 0.0
                continue
            except ConnectionRefusedError:
                continue
            self._datagram(data, addr, items)

    def _datagram(self, data: bytes, addr, items: list[Item]) -> None:
        c = self.counts
        c["rx_datagrams"] += 1
        t_rx = self.clock()
        if self.signing is not None:   # only the frames our key signed go on, unsigned again
            data = self._rx_signing.verify(data)
            if not data:
                return
        decoded, bad = decode_datagram(self._fast, self.mav, data)
        c["rx_bad"] += bad
        frames: list[bytes] = []
        for m in decoded:
            if type(m) is tuple:
                msg_id, frame = m[0], m[3]
                sysid, seq, compid = frame[5], frame[4], frame[6]
                item = Item(sysid, compid, msg_id, m[2], None, t_rx)
            else:
                if m._header.msgId < 0:
                    c["rx_bad"] += 1
                    continue
                if m._header.incompat_flags & IFLAG_SIGNED:   # signed, and we have no key: not used
                    self._rx_signing.signed_without_key(m.get_msgbuf())
                    continue
                frame = m.get_msgbuf()
                sysid, seq, compid = m._header.srcSystem, m._header.seq, m._header.srcComponent
                mid = m._header.msgId
                get = _LEAN_GET.get(mid)
                item = Item(sysid, compid, mid, get(m) if get is not None else None, m, t_rx)
            frames.append(bytes(frame))
            if sysid == self.mav.srcSystem and compid == self.mav.srcComponent:
                continue                       # our own, echoed by a router
            s = self.systems.get(sysid)
            if s is None:
                s = self.systems[sysid] = System(sysid, first_rx=t_rx)
            s.count_seq(compid, seq)
            s.last_rx = t_rx
            s.address = addr if self.mode == "udpin" else self._peer
            if compid != AUTOPILOT_COMPONENT_ID and (item.msg_id in TELEMETRY or (
                    item.msg_id == M.MAVLINK_MSG_ID_HEARTBEAT and item.msg.type != M.MAV_TYPE_GCS)):
                c["rx_other_component"] += 1       # not the vehicle's autopilot: not its state or telemetry
                continue
            if item.msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
                hb = item.msg
                if hb.type != M.MAV_TYPE_GCS and hb.autopilot != M.MAV_AUTOPILOT_INVALID:
                    s.heartbeat = hb
                    s.autopilot_compid = s.autopilot_compid or compid
                elif s.heartbeat is None:
                    s.heartbeat = hb
            c["rx_messages"] += 1
            items.append(item)
        if self._tlog is not None and frames:
            self._tlog.write_many(frames, time.time())

    # --- send ------------------------------------------------------------------------------
    def _addresses(self) -> set[tuple[str, int]]:
        out = {s.address for s in self.systems.values() if s.address is not None and s.is_vehicle}
        if self._peer is not None:
            out.add(self._peer)
        return out

    def _send_to(self, buf: bytes, addr) -> None:
        """Send one packed frame (signed here on a signed link; logged unsigned)."""
        try:
            self._sock.sendto(buf if self.signing is None else self.signing.sign(buf), addr)
        except OSError:
            self.counts["tx_errors"] += 1
            return
        self.counts["tx_messages"] += 1
        if self._tlog is not None:
            self._tlog.write(buf)

    def _pack(self, msg) -> bytes:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return buf

    def _heartbeats(self, now: float) -> None:
        self._next_hb = max(self._next_hb + self._hb_period, now)
        addrs = self._addresses()
        if not addrs:
            return
        kind = M.MAV_TYPE_GCS if self.commanding else M.MAV_TYPE_ONBOARD_CONTROLLER
        buf = self._pack(self.mav.heartbeat_encode(kind, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE))
        for a in addrs:
            self._send_to(buf, a)
        if self._tlog is not None:
            self._tlog.maybe_flush()

    def send(self, sysid: int, msg) -> bool:
        """Pack ``msg`` (a pymavlink message built with :attr:`mav`'s encoders) and send it to system
        ``sysid``'s address. False when that system has no address yet."""
        s = self.systems.get(sysid)
        addr = s.address if s is not None and s.address is not None else self._peer
        if addr is None:
            return False
        self._send_to(self._pack(msg), addr)
        return True

    def seconds_since_rx(self, sysid: int) -> float:
        s = self.systems.get(sysid)
        return math.inf if s is None or not math.isfinite(s.last_rx) else self.clock() - s.last_rx
