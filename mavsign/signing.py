"""MAVLink 2 message signing, pure code: no socket, the clock injected.

The one implementation both sides use: sim_vehicle's links (link/mavlink.py, link/autopilot_link.py, their
UdpEndpoint) and gcs_estimator's (link/mavlink.py GcsLink, link/listener.py) import it from here.

Key: the SHA-256 of a passphrase's UTF-8 bytes, as MAVProxy's ``signing setup PASSPHRASE`` derives it;
``--signing-key FILE`` names a file holding that passphrase on one line (:func:`read_key_file`).

A signed frame is an unsigned MAVLink 2 frame with incompat flag 0x01 set (the CRC covers the flag) and a
13-byte block after the CRC: link id (1 byte), timestamp (6 bytes little-endian, 10 µs units since
2015-01-01 00:00 UTC), signature (the first 6 bytes of SHA-256(key + the frame up to the signature)).

What :class:`Signing` accepts (MAVLink spec, "Message signing"), per frame:
  * a CRC that checks (message ids of the dialect; an unknown id cannot be checked), else ``bad_data``;
  * the signature flag set, else ``unsigned`` (MAVLink 1 frames are always unsigned);
  * the signature matching the key, else ``bad_signature``;
  * a timestamp above the last one accepted on its stream (system id, component id, link id), or, for
    the first frame of a stream, at most one minute behind the local timestamp, else ``replayed``.
Only a frame with a good signature changes a stream's timestamp (a forged frame cannot block a stream).
The local timestamp, the one outgoing frames carry, is max(wall clock, last sent + 1, newest accepted).

A link uses one :class:`Signing` per peer link: ``sign_datagram`` (or ``sign``) on what it sends — the
vehicle's UdpEndpoint applies it to every datagram (``endpoint.sign = signing.sign_datagram``) — and
``verify_datagram`` on each datagram received, before parsing: it gives back the accepted frames unsigned
(byte for byte what an unsigned link carries, so fast decoders and parsers stay as they are) and one
reason per rejected frame, which the link counts.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
import time
from pathlib import Path
from typing import Callable

from pymavlink.dialects.v20 import common as _dialect

try:  # what pymavlink itself uses for the checksum when it is installed
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - pymavlink's own (pure Python) CRC
    def _mcrf4xx(data, initial=0xFFFF):
        return _dialect.x25crc(bytes(data)).crc

EPOCH_2015_UNIX_S = 1420070400          # 2015-01-01 00:00:00 UTC
TICKS_PER_S = 100_000                   # the timestamp counts 10 µs ticks
NEW_STREAM_MAX_AGE_TICKS = 60 * TICKS_PER_S   # a new stream may start at most 1 minute behind us
SIGNATURE_BLOCK_LEN = 13                # link id + 6-byte timestamp + 6-byte signature
IFLAG_SIGNED = 0x01
KEY_FILE_MAX_BYTES = 4096

# rejection reasons (the names of the counters the links keep)
UNSIGNED = "unsigned"
BAD_SIGNATURE = "bad_signature"
REPLAYED = "replayed"
BAD_DATA = "bad_data"                   # junk, a bad CRC, an unknown incompat flag
TRUNCATED = "truncated"                 # a datagram that ends inside a frame
OK = "ok"

_CRC_EXTRA = {msg_id: bytes((cls.crc_extra,)) for msg_id, cls in _dialect.mavlink_map.items()}


def _flag_crc_delta(mlen: int) -> int:
    """What setting (or clearing) the signed flag xors into the CRC of a frame with an mlen-byte payload.

    The CRC is affine in its input: crc(x ^ d) = crc(x) ^ crc(d) ^ crc(0...0) for inputs of one length,
    here frame[1:] + crc_extra (10 + mlen bytes) with d = the flag bit. So signing and unsigning need no
    CRC pass, and work for message ids outside the dialect too."""
    n = 10 + mlen
    d = bytearray(n)
    d[1] = IFLAG_SIGNED
    return _mcrf4xx(bytes(d), 0xFFFF) ^ _mcrf4xx(bytes(n), 0xFFFF)


_FLAG_CRC = tuple(_flag_crc_delta(m) for m in range(256))
_CRC = struct.Struct("<H")
_LINK_TS = struct.Struct("<BQ")         # packed, then cut to 7 bytes: link id + 48-bit timestamp
_NO_REJECTS: tuple = ()


class SigningKeyError(ValueError):
    """A --signing-key file that cannot give a key (one line naming the file, never its content)."""


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte secret key: SHA-256 of the passphrase's UTF-8 bytes (MAVProxy ``signing setup``)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def read_key_file(path: str | Path, label: str = "--signing-key") -> bytes:
    """The key from a file holding a passphrase on one line (surrounding white space ignored).
    ``label``: where the file was named (the option, or a config key), at the head of an error."""
    p = Path(path)
    try:
        raw = p.read_bytes()[:KEY_FILE_MAX_BYTES + 1]
    except OSError as exc:
        raise SigningKeyError(f"{label} {p}: cannot read: {exc.strerror or type(exc).__name__}") from None
    if len(raw) > KEY_FILE_MAX_BYTES:
        raise SigningKeyError(f"{label} {p}: larger than {KEY_FILE_MAX_BYTES} bytes; "
                              "expected one line, a passphrase")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SigningKeyError(f"{label} {p}: not UTF-8 text; expected one line, a passphrase") from None
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    if len(lines) != 1:
        raise SigningKeyError(f"{label} {p}: {len(lines)} non-empty lines; expected one line, a passphrase")
    return key_from_passphrase(lines[0])


def timestamp_ticks(unix_s: float) -> int:
    """A signing timestamp: 10 µs ticks since 2015-01-01 00:00 UTC (0 before then)."""
    return max(int((unix_s - EPOCH_2015_UNIX_S) * TICKS_PER_S), 0)


def frame_length(data, i: int = 0) -> int:
    """Length of the frame starting at data[i] from its header (0 when data[i] is not a start byte or
    the header is cut); it may exceed the data (a cut frame)."""
    n = len(data) - i
    if n < 3:
        return 0
    b = data[i]
    if b == 0xFD:
        return 12 + data[i + 1] + (SIGNATURE_BLOCK_LEN if data[i + 2] & IFLAG_SIGNED else 0)
    if b == 0xFE:
        return 8 + data[i + 1]
    return 0


def frame_source(frame) -> tuple[int, int, int]:
    """(system id, component id, message id) from a whole frame's header (MAVLink 2 or 1)."""
    if frame[0] == 0xFD:
        return frame[5], frame[6], frame[7] | (frame[8] << 8) | (frame[9] << 16)
    return frame[3], frame[4], frame[5]


def _crc_ok_v2(frame, mlen: int, extra: bytes) -> bool:
    end = 10 + mlen
    return _mcrf4xx(bytes(frame[1:end]) + extra, 0xFFFF) == frame[end] | (frame[end + 1] << 8)


class Signing:
    """One link's signing state: the key, our link id and timestamp, the streams heard.

    ``clock``: seconds since the Unix epoch (time.time); injected for tests."""

    def __init__(self, key: bytes, link_id: int = 0, clock: Callable[[], float] = time.time) -> None:
        if len(key) != 32:
            raise ValueError("a MAVLink signing key is 32 bytes")
        if not 0 <= link_id <= 255:
            raise ValueError(f"link id {link_id!r} outside [0, 255]")
        self._key = bytes(key)
        self.link_id = link_id
        self._clock = clock
        self.timestamp = 0                                  # the last timestamp sent or accepted
        self.streams: dict[tuple[int, int, int], int] = {}  # (sysid, compid, link id) -> last accepted

    def __repr__(self) -> str:   # never the key
        return f"Signing(link_id={self.link_id}, streams={len(self.streams)})"

    def now(self) -> int:
        """The local timestamp: the wall clock, never below the last one sent or accepted."""
        t = timestamp_ticks(self._clock())
        return t if t > self.timestamp else self.timestamp

    # --- sending ----------------------------------------------------------------------------------
    def sign(self, frame) -> bytes:
        """One unsigned MAVLink 2 frame -> the same frame signed (flag set, its CRC adjusted, the 13-byte
        block added). ValueError for anything else (a signed frame, MAVLink 1, a cut frame)."""
        n = len(frame)
        if n < 12 or frame[0] != 0xFD or frame[2] != 0 or n != 12 + frame[1]:
            raise ValueError("sign(): not one unsigned MAVLink 2 frame")
        mlen = frame[1]
        crc = (frame[n - 2] | (frame[n - 1] << 8)) ^ _FLAG_CRC[mlen]
        t = timestamp_ticks(self._clock())
        if t <= self.timestamp:
            t = self.timestamp + 1
        self.timestamp = t
        body = (b"\xfd" + bytes((mlen, IFLAG_SIGNED)) + bytes(frame[3:n - 2]) + _CRC.pack(crc)
                + _LINK_TS.pack(self.link_id, t)[:7])
        return body + hashlib.sha256(self._key + body).digest()[:6]

    def sign_datagram(self, data) -> bytes:
        """Every frame of a datagram of unsigned MAVLink 2 frames (what the links build), signed."""
        n = len(data)
        if n and 12 + data[1] == n:
            return self.sign(data)
        out = []
        i = 0
        while i < n:
            end = i + frame_length(data, i)
            if end <= i or end > n:
                raise ValueError("sign_datagram(): not a sequence of whole MAVLink 2 frames")
            out.append(self.sign(data[i:end]))
            i = end
        return b"".join(out)

    # --- receiving --------------------------------------------------------------------------------
    def check(self, frame) -> str:
        """OK, BAD_SIGNATURE or REPLAYED for one whole signed MAVLink 2 frame (CRC already checked);
        an accepted frame advances its stream's timestamp and ours."""
        expect = hashlib.sha256(self._key + bytes(frame[:-6])).digest()[:6]
        if not hmac.compare_digest(expect, bytes(frame[-6:])):
            return BAD_SIGNATURE
        t = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[5], frame[6], frame[-13])
        last = self.streams.get(stream)
        if last is None:
            if t + NEW_STREAM_MAX_AGE_TICKS < self.now():
                return REPLAYED
        elif t <= last:
            return REPLAYED
        self.streams[stream] = t
        if t > self.timestamp:
            self.timestamp = t
        return OK

    def verify_datagram(self, data, *, sources: bool = False) -> tuple[bytes, tuple]:
        """Split a datagram into frames the way pymavlink frames them; keep the frames this key signed,
        in order, unsigned again (flag cleared, CRC redone, block dropped: what an unsigned link would
        have carried), and say why each other one was dropped.

        Returns (kept frames joined, rejections): rejections is a tuple of (reason, system id or -1),
        one per dropped frame, junk run or cut tail; () when every frame was accepted. With ``sources``
        each rejection is (reason, system id, component id, message id), -1 for what a junk run or a cut
        tail cannot tell (so a link can tell a vehicle's telemetry from a ground station's traffic)."""
        out = []
        rejects = None
        i, n = 0, len(data)
        while i < n:
            b = data[i]
            if b != 0xFD and b != 0xFE:
                j = i + 1
                while j < n and data[j] != 0xFD and data[j] != 0xFE:
                    j += 1
                rejects = (rejects or []) + [(BAD_DATA, -1, -1, -1) if sources else (BAD_DATA, -1)]
                i = j
                continue
            end = i + frame_length(data, i)
            if end <= i or end > n:
                rejects = (rejects or []) + [(TRUNCATED, -1, -1, -1) if sources else (TRUNCATED, -1)]
                break
            frame = data[i:end]
            i = end
            reason, kept = self._frame(frame)
            if kept is not None:
                out.append(kept)
            elif sources:
                rejects = (rejects or []) + [(reason, *frame_source(frame))]
            else:
                rejects = (rejects or []) + [(reason, frame[5] if frame[0] == 0xFD else frame[3])]
        kept = out[0] if len(out) == 1 else b"".join(out)
        return kept, (_NO_REJECTS if rejects is None else tuple(rejects))

    def _frame(self, frame) -> tuple[str, bytes | None]:
        mlen = frame[1]
        if frame[0] == 0xFE:      # MAVLink 1: never signed
            extra = _CRC_EXTRA.get(frame[5])
            if extra is not None and (_mcrf4xx(bytes(frame[1:6 + mlen]) + extra, 0xFFFF)
                                      != frame[6 + mlen] | (frame[7 + mlen] << 8)):
                return BAD_DATA, None
            return UNSIGNED, None
        flags = frame[2]
        if flags & ~IFLAG_SIGNED:
            return BAD_DATA, None
        extra = _CRC_EXTRA.get(frame[7] | (frame[8] << 8) | (frame[9] << 16))
        if extra is not None and not _crc_ok_v2(frame, mlen, extra):
            return BAD_DATA, None
        if not flags & IFLAG_SIGNED:
            return UNSIGNED, None
        r = self.check(frame)
        if r is not OK:
            return r, None
        end = 10 + mlen
        crc = (frame[end] | (frame[end + 1] << 8)) ^ _FLAG_CRC[mlen]
        return OK, b"\xfd" + bytes((mlen, 0)) + bytes(frame[3:end]) + _CRC.pack(crc)
