"""The ground station's fast MAVLink 2 codec: the per-step telemetry decoded and the commands framed
without pymavlink's per-message interpretation (checked against pymavlink, tests/test_gcs_link.py).

It pays: ~150 µs per lockstep step at 500 Hz against pymavlink's public parse_buffer / encode + pack
(bench/bench_service_lockstep.py --pymavlink-api; bench/bench_link_pingpong.py). To hand out pymavlink's
own message objects it fills their private attributes (``_msgbuf``, ``_payload``, ``_crc``, ``_header``,
``_instance_field`` …), and GcsLink resets the parser's private buffer (``buf``, ``buf_index``,
``expected_length``): hence the exact pymavlink pin in pyproject.toml and tests/test_pymavlink_internals.py,
which names the first internal that moved when another pymavlink is tried.
"""
from __future__ import annotations

import operator
import struct
from typing import Mapping

from pymavlink.dialects.v20 import common as mavlink2

try:  # the CRC pymavlink itself uses when fastcrc is installed
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - pymavlink's own (pure Python) CRC
    def _mcrf4xx(data, initial=0xFFFF):
        return mavlink2.x25crc(bytes(data)).crc


__all__ = ["FastDecoder", "FastFramer", "LEAN_STEP_FIELDS"]

_V2_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


# --- fast paths (checked against pymavlink, tests/test_gcs_link.py) ------------------------------
class _DecodeSpec:
    """What pymavlink's ``MAVLink.decode`` needs for one message type, precomputed."""

    __slots__ = ("cls", "unpack", "size", "crc_extra", "fields", "template", "has_str", "lean")

    def __init__(self, cls, lean_fields: tuple[str, ...] | None = None) -> None:
        self.cls = cls
        self.unpack = cls.unpacker.unpack
        self.size = cls.unpacker.size
        self.crc_extra = bytes((cls.crc_extra,))
        # (name, first index in the wire tuple, length) in declared (fieldnames) order, as decode() does
        lens = cls.lengths
        self.fields = tuple((name, sum(lens[:order]), lens[order]) for name, order in zip(cls.fieldnames, cls.orders))
        self.has_str = "s" in cls.unpacker.format
        proto = cls.__new__(cls)                   # what the generated __init__ sets besides the fields
        mavlink2.MAVLink_message.__init__(proto, cls.id, cls.msgname)
        proto._fieldnames = cls.fieldnames
        proto._instance_field = cls.instance_field
        proto._instance_offset = cls.instance_offset
        proto._signed = False
        self.template = {k: v for k, v in proto.__dict__.items() if k != "_header"}
        # lean items: the wire-tuple values of ``lean_fields`` ("name" or "name[i]"), in that order
        self.lean = None
        if lean_fields is not None:
            tips = {name: (tip, length) for name, tip, length in self.fields}
            idx = []
            for f in lean_fields:
                name, _, k = f.partition("[")
                tip, length = tips[name]
                j = int(k[:-1]) if k else 0
                assert j < length, f
                idx.append(tip + j)
            self.lean = operator.itemgetter(*idx)


class FastDecoder:
    """Decodes one datagram of unsigned MAVLink 2 frames into the same message objects as
    pymavlink's ``parse_buffer`` (same class, fields, ``_header``, ``_msgbuf``, ``_payload``, ``_crc``)
    with far less interpretation per frame, or returns None when anything is unusual (another
    protocol version, signing, an unknown type, a bad CRC, a cut frame, junk): the caller then hands
    the datagram to pymavlink, which reports those cases as it always has.

    ``lean``: {message id: field names} decoded as lean items instead of message objects — the tuple
    ``(msg_id, src_system, values, frame)`` with ``values`` those fields' values in that order (what
    pymavlink's object would hold) and ``frame`` the frame's bytes (= ``get_msgbuf()``); GcsLink uses
    it for the four per-step telemetry messages (telemetry.TelemetryAssembler.on_values)."""

    TYPES = (mavlink2.MAVLink_heartbeat_message, mavlink2.MAVLink_sys_status_message,
             mavlink2.MAVLink_attitude_message, mavlink2.MAVLink_local_position_ned_message,
             mavlink2.MAVLink_highres_imu_message, mavlink2.MAVLink_actuator_output_status_message,
             mavlink2.MAVLink_command_ack_message)

    def __init__(self, types=TYPES, lean: Mapping[int, tuple[str, ...]] | None = None) -> None:
        lean = lean or {}
        self._specs = {cls.id: _DecodeSpec(cls, lean.get(cls.id)) for cls in types}

    def decode(self, data: bytes) -> list | None:
        specs = self._specs
        header = mavlink2.MAVLink_header
        n = len(data)
        i = 0
        out = []
        while i < n:
            if n - i < 12 or data[i] != 0xFD or data[i + 2] != 0:
                return None                        # not an unsigned MAVLink 2 frame: pymavlink decides
            mlen = data[i + 1]
            end = i + 12 + mlen
            if end > n:
                return None
            msg_id = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
            spec = specs.get(msg_id)
            if spec is None:
                return None
            crc = data[end - 2] | (data[end - 1] << 8)
            if _mcrf4xx(data[i + 1:end - 2] + spec.crc_extra, 0xFFFF) != crc:
                return None
            payload = data[i + 10:end - 2]
            size = spec.size
            if mlen < size:
                payload += bytes(size - mlen)      # MAVLink 2 trailing-zero truncation
            t = spec.unpack(payload[:size])
            if spec.lean is not None:
                out.append((msg_id, data[i + 5], spec.lean(t), data[i:end]))
                i = end
                continue
            m = spec.cls.__new__(spec.cls)
            d = m.__dict__
            d.update(spec.template)
            for name, tip, length in spec.fields:
                if length == 1:
                    d[name] = t[tip]
                else:
                    d[name] = list(t[tip:tip + length])
            if spec.has_str:
                for name, _tip, _length in spec.fields:
                    v = d[name]
                    if isinstance(v, bytes):
                        d[name] = v.rstrip(b"\x00")
            msgbuf = bytearray(data[i:end])
            d["_msgbuf"] = msgbuf
            d["_payload"] = msgbuf[6:-2]           # sic: pymavlink's decode slices from 6
            d["_crc"] = crc
            d["_header"] = header(msg_id, 0, data[i + 3], mlen, data[i + 4], data[i + 5], data[i + 6])
            out.append(m)
            i = end
        return out


class FastFramer:
    """MAVLink 2 framing of one message type, byte for byte what pymavlink's
    ``MAVLink_message.pack`` produces on an unsigned link (trailing payload zeros stripped, at least
    one byte kept; CRC-16/MCRF4XX over header[1:] + payload + crc_extra), without building a message
    object. Advances ``mav.seq`` like GcsLink._send does after pymavlink's pack."""

    __slots__ = ("pack_payload", "msgid", "crc_extra")

    def __init__(self, msg_cls) -> None:
        self.pack_payload = msg_cls.unpacker.pack
        self.msgid = msg_cls.id
        self.crc_extra = bytes((msg_cls.crc_extra,))

    def frame(self, mav, payload: bytes) -> bytes:
        payload = payload.rstrip(b"\x00") or payload[:1]
        msgid = self.msgid
        body = _V2_HEADER.pack(253, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                               msgid & 0xFFFF, msgid >> 16)[1:] + payload
        mav.seq = (mav.seq + 1) & 0xFF
        return b"\xfd" + body + _CRC.pack(_mcrf4xx(body + self.crc_extra, 0xFFFF))


# the per-step telemetry decoded as lean items (the fields TelemetryAssembler.on_message reads)
LEAN_STEP_FIELDS = {
    mavlink2.MAVLINK_MSG_ID_ATTITUDE: ("roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"),
    mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: ("x", "y", "z", "vx", "vy", "vz"),
    mavlink2.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: ("actuator[0]", "actuator[1]", "actuator[2]", "actuator[3]"),
    mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU: ("time_usec", "xgyro", "ygyro", "zgyro", "xacc", "yacc", "zacc"),
}

_SET_ACTUATOR_CONTROL_TARGET = FastFramer(mavlink2.MAVLink_set_actuator_control_target_message)
_NAMED_VALUE_FLOAT = FastFramer(mavlink2.MAVLink_named_value_float_message)
assert mavlink2.MAVLink_set_actuator_control_target_message.unpacker.format == "<Q8fBBB"
assert mavlink2.MAVLink_named_value_float_message.unpacker.format == "<If10s"


def decode_datagram(fast: FastDecoder, mav, data) -> tuple[list, int]:
    """One datagram's messages and how many malformed or cut-off parts it held: ``fast`` for the usual
    datagrams, pymavlink's ``mav`` (its parser state reset after the datagram: a datagram is
    self-contained, never completed with the next one) for anything unusual."""
    msgs = fast.decode(data)
    if msgs is not None:
        mav.total_bytes_received += len(data)
        mav.total_packets_received += len(msgs)
        return msgs, 0
    bad = 0
    try:
        msgs = mav.parse_buffer(data) or []
    except Exception:               # a malformed frame must not stop the receiver
        msgs = []
        bad += 1
        mav.buf_index = len(mav.buf)
    if mav.buf_index != len(mav.buf):
        bad += 1
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
    return msgs, bad
