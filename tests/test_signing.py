"""MAVLink 2 signing, the pure part (mavsign/signing.py, the one module both sides import).

Checked against pymavlink's own signing (MAVLink_message.sign_packet / MAVLink.check_signature) and
MAVProxy's key derivation, and against the spec's rules: 10 µs ticks since 2015-01-01, one timestamp per
(system, component, link id) stream that must increase, a new stream at most one minute behind.
"""
from __future__ import annotations

import hashlib
import os
import struct

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as m2  # noqa: E402

from mavsign import signing as sg  # noqa: E402

T0 = 1.75e9                      # a wall clock (Unix s) in 2025
KEY = sg.key_from_passphrase("correct horse battery staple")
OTHER = sg.key_from_passphrase("another passphrase")


class Clock:
    def __init__(self, t: float = T0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _gcs_mav() -> m2.MAVLink:
    return m2.MAVLink(None, srcSystem=255, srcComponent=190)


def _frames(mav: m2.MAVLink) -> list[bytes]:
    """One unsigned frame of every message the two links send (pymavlink's packing)."""
    msgs = [
        mav.heartbeat_encode(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, m2.MAV_STATE_ACTIVE),
        mav.command_long_encode(1, 1, m2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
        mav.set_actuator_control_target_encode(123456, 0, 1, 1, [0.5, 0.25, 0.0, 1.0, 0, 0, 0, 0]),
        mav.named_value_float_encode(99, b"est_iyy", 0.018),
        mav.sys_status_encode(0, 0, 0, 0, 65535, -1, -1, 0, 3, 0, 0, 0, 0),
        mav.statustext_encode(m2.MAV_SEVERITY_INFO, b"failsafe cleared"),
        mav.command_ack_encode(400, 0, 0, 0, 255, 190),
        mav.attitude_encode(5, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03),
        mav.local_position_ned_encode(5, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3),
        mav.actuator_output_status_encode(5000, 4, [0.5] * 4 + [0.0] * 28),
        mav.highres_imu_encode(5000, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0, 0, 0b111111, 0),
    ]
    out = []
    for m in msgs:
        out.append(m.pack(mav))
        mav.seq = (mav.seq + 1) & 0xFF
    return out


def test_key_is_mavproxys_signing_setup_key():
    from MAVProxy.modules.mavproxy_signing import SigningModule
    for phrase in ("hello", "correct horse battery staple", "x" * 200):
        assert sg.key_from_passphrase(phrase) == SigningModule.passphrase_to_key(None, phrase)
    assert sg.key_from_passphrase("ünïcode") == hashlib.sha256("ünïcode".encode("utf-8")).digest()


@pytest.mark.parametrize("text", ["secret\n", "secret", "  secret  \r\n", "\nsecret\n\n"])
def test_key_file_one_line(tmp_path, text):
    p = tmp_path / "key"
    p.write_bytes(text.encode())
    assert sg.read_key_file(p) == sg.key_from_passphrase("secret")


@pytest.mark.parametrize("content, words", [
    (b"", "0 non-empty lines"), (b"  \n\n", "0 non-empty lines"), (b"secret\nsecond secret\n", "2 non-empty lines"),
    (b"\xff\xfesecret", "not UTF-8"), (b"s" * 5000, "larger than"),
])
def test_bad_key_file_is_one_line_naming_the_file_never_its_content(tmp_path, content, words):
    p = tmp_path / "key"
    p.write_bytes(content)
    with pytest.raises(sg.SigningKeyError) as e:
        sg.read_key_file(p)
    msg = str(e.value)
    assert "\n" not in msg and str(p) in msg and words in msg
    assert "secret" not in msg.replace(str(p), "")


def test_missing_key_file(tmp_path):
    with pytest.raises(sg.SigningKeyError, match="cannot read"):
        sg.read_key_file(tmp_path / "nope")


def test_timestamp_units_are_10_us_since_2015():
    assert sg.timestamp_ticks(1420070400.0) == 0
    assert sg.timestamp_ticks(1420070400.0 + 1.5) == 150_000
    assert sg.timestamp_ticks(0.0) == 0                   # a clock before 2015 never goes negative
    s = sg.Signing(KEY, clock=Clock())
    f = s.sign(_frames(_gcs_mav())[0])
    assert int.from_bytes(f[-12:-6], "little") == sg.timestamp_ticks(T0)


def test_sign_is_pymavlinks_sign_packet_byte_for_byte():
    """Every message type both links send: same flag, CRC, link id, timestamp and signature."""
    ours = sg.Signing(KEY, link_id=7, clock=Clock())
    ref = _gcs_mav()
    ref.signing.secret_key, ref.signing.sign_outgoing, ref.signing.link_id = KEY, True, 7
    ref.signing.timestamp = sg.timestamp_ticks(T0)
    mav = _gcs_mav()
    for frame in _frames(mav):
        signed = ours.sign(frame)
        msg = m2.MAVLink(None).parse_buffer(frame)[0]
        msg._header = m2.MAVLink_header(msg._header.msgId, seq=frame[4], srcSystem=frame[5], srcComponent=frame[6])
        ref.seq = frame[4]
        expected = msg.pack(ref)
        assert signed == expected, msg.get_type()
        assert signed[2] == sg.IFLAG_SIGNED and len(signed) == len(frame) + sg.SIGNATURE_BLOCK_LEN
    # pymavlink's pack advanced its timestamp by one per frame, as ours did (the clock stood still)
    assert ours.timestamp == ref.signing.timestamp - 1


def test_pymavlink_accepts_ours_and_we_accept_pymavlinks():
    ours = sg.Signing(KEY, clock=Clock())
    rx = m2.MAVLink(None)
    rx.signing.secret_key, rx.signing.timestamp = KEY, sg.timestamp_ticks(T0)
    for frame in _frames(_gcs_mav()):
        (m,) = rx.parse_buffer(ours.sign(frame))
        assert m.get_type() != "BAD_DATA" and m._signed
    tx = _gcs_mav()
    tx.signing.secret_key, tx.signing.sign_outgoing = KEY, True
    tx.signing.timestamp = sg.timestamp_ticks(T0)
    verifier = sg.Signing(KEY, clock=Clock())
    for frame in _frames(tx):
        kept, rejects = verifier.verify_datagram(frame)
        assert rejects == () and kept[2] == 0


def test_verify_keeps_the_unsigned_frame_byte_for_byte():
    frames = _frames(_gcs_mav())
    tx, rx = sg.Signing(KEY, clock=Clock()), sg.Signing(KEY, clock=Clock())
    kept, rejects = rx.verify_datagram(tx.sign_datagram(b"".join(frames)))
    assert rejects == () and kept == b"".join(frames)


def test_unsigned_forged_replayed():
    clock = Clock()
    tx, rx = sg.Signing(KEY, clock=clock), sg.Signing(KEY, clock=clock)
    forger = sg.Signing(OTHER, clock=clock)
    frame = _frames(_gcs_mav())[2]                      # SET_ACTUATOR_CONTROL_TARGET from 255/190
    good = tx.sign(frame)
    assert rx.verify_datagram(frame)[1] == ((sg.UNSIGNED, 255),)
    assert rx.verify_datagram(forger.sign(frame))[1] == ((sg.BAD_SIGNATURE, 255),)
    assert rx.verify_datagram(good)[1] == ()
    assert rx.verify_datagram(good)[1] == ((sg.REPLAYED, 255),)          # the same frame again
    # a flipped signature bit, a flipped timestamp bit: both break the signature
    for k in (-1, -8):
        bad = bytearray(tx.sign(frame))
        bad[k] ^= 0x01
        assert rx.verify_datagram(bytes(bad))[1] == ((sg.BAD_SIGNATURE, 255),)
    assert rx.verify_datagram(good)[1] == ((sg.REPLAYED, 255),)


def test_a_forged_frame_does_not_advance_the_stream():
    """pymavlink stores a stream's timestamp before checking the signature (a forged frame far in the future
    would block the real sender); here only a good signature moves it."""
    clock = Clock()
    tx, rx = sg.Signing(KEY, clock=clock), sg.Signing(KEY, clock=clock)
    frame = _frames(_gcs_mav())[2]
    assert rx.verify_datagram(tx.sign(frame))[1] == ()
    future = sg.Signing(OTHER, clock=Clock(T0 + 3600))
    assert rx.verify_datagram(future.sign(frame))[1] == ((sg.BAD_SIGNATURE, 255),)
    assert rx.verify_datagram(tx.sign(frame))[1] == ()


def test_timestamps_must_increase_per_stream():
    clock = Clock()
    rx = sg.Signing(KEY, clock=clock)
    frame = _frames(_gcs_mav())[2]
    late = sg.Signing(KEY, clock=Clock(T0 - 1.0)).sign(frame)     # signed first, carries an older time
    early = sg.Signing(KEY, clock=Clock(T0)).sign(frame)
    assert rx.verify_datagram(early)[1] == ()
    assert rx.verify_datagram(late)[1] == ((sg.REPLAYED, 255),)     # older than the stream's last
    # the same timestamp on another link id or from another component is another stream
    other_link = sg.Signing(KEY, link_id=1, clock=Clock(T0 - 1.0)).sign(frame)
    assert rx.verify_datagram(other_link)[1] == ()
    f2 = bytearray(frame)
    f2[6] = 191                                                     # component 191
    f2[-2:] = struct.pack("<H", m2.x25crc(bytes(f2[1:-2]) + bytes((m2.MAVLink_set_actuator_control_target_message
                                                                  .crc_extra,))).crc)
    assert rx.verify_datagram(sg.Signing(KEY, clock=Clock(T0 - 1.0)).sign(bytes(f2)))[1] == ()
    assert set(rx.streams) == {(255, 190, 0), (255, 190, 1), (255, 191, 0)}


def test_a_new_stream_may_start_at_most_one_minute_behind():
    rx = sg.Signing(KEY, clock=Clock())
    frame = _frames(_gcs_mav())[2]
    assert rx.verify_datagram(sg.Signing(KEY, clock=Clock(T0 - 61.0)).sign(frame))[1] == ((sg.REPLAYED, 255),)
    assert rx.verify_datagram(sg.Signing(KEY, clock=Clock(T0 - 59.0)).sign(frame))[1] == ()


def test_local_timestamp_is_monotonic_and_follows_accepted_frames():
    clock = Clock()
    s = sg.Signing(KEY, clock=clock)
    frame = _frames(_gcs_mav())[0]
    t = [int.from_bytes(s.sign(frame)[-12:-6], "little") for _ in range(3)]
    assert t[1] == t[0] + 1 and t[2] == t[0] + 2                     # the clock stood still
    clock.t -= 100.0                                                  # the wall clock steps back
    assert int.from_bytes(s.sign(frame)[-12:-6], "little") == t[2] + 1
    ahead = sg.Signing(KEY, clock=Clock(T0 + 30.0)).sign(frame)       # a peer 30 s ahead, authentic
    assert s.verify_datagram(ahead)[1] == ()
    assert int.from_bytes(s.sign(frame)[-12:-6], "little") == sg.timestamp_ticks(T0 + 30.0) + 1


def test_framing_rejects_match_pymavlinks_framing():
    """Junk, a bad CRC, a cut tail, MAVLink 1 and unknown incompat flags, each counted once."""
    tx, rx = sg.Signing(KEY, clock=Clock()), sg.Signing(KEY, clock=Clock())
    frames = _frames(_gcs_mav())
    good = tx.sign(frames[0])
    bad_crc = bytearray(tx.sign(frames[1]))
    bad_crc[10] ^= 0xFF                                               # a payload byte: the CRC fails
    v1 = m2.MAVLink(None, 255, 190)
    v1_frame = v1.heartbeat_encode(6, 8, 0, 0, 4).pack(v1, force_mavlink1=True)
    flags = bytearray(frames[2])
    flags[2] = 0x02
    data = b"junk" + good + bytes(bad_crc) + v1_frame + bytes(flags) + tx.sign(frames[3])[:-5]
    kept, rejects = rx.verify_datagram(data)
    assert kept == frames[0]
    assert [r for r, _ in rejects] == [sg.BAD_DATA, sg.BAD_DATA, sg.UNSIGNED, sg.BAD_DATA, sg.TRUNCATED]


def test_rejections_can_name_each_frames_source():
    """verify_datagram(sources=True): each rejection carries the frame's system, component and message id
    (what a link needs to tell a vehicle's telemetry from a ground station's traffic); junk carries -1s."""
    rx = sg.Signing(KEY, clock=Clock())
    veh = m2.MAVLink(None, srcSystem=1, srcComponent=2)
    att = veh.attitude_encode(5, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0).pack(veh)
    forged = sg.Signing(OTHER, clock=Clock()).sign(_frames(_gcs_mav())[0])
    kept, rejects = rx.verify_datagram(att + forged + b"junk", sources=True)
    assert kept == b""
    assert rejects == ((sg.UNSIGNED, 1, 2, m2.MAVLINK_MSG_ID_ATTITUDE), (sg.BAD_SIGNATURE, 255, 190, 0),
                       (sg.BAD_DATA, -1, -1, -1))
    assert rx.verify_datagram(att + forged + b"junk")[1] == ((sg.UNSIGNED, 1), (sg.BAD_SIGNATURE, 255),
                                                             (sg.BAD_DATA, -1))
    assert sg.frame_source(att) == (1, 2, m2.MAVLINK_MSG_ID_ATTITUDE)


def test_sign_refuses_what_is_not_one_unsigned_frame():
    s = sg.Signing(KEY, clock=Clock())
    f = _frames(_gcs_mav())[0]
    for bad in (b"", f[:-1], f + b"\x00", s.sign(f)):
        with pytest.raises(ValueError):
            s.sign(bad)
    with pytest.raises(ValueError):
        s.sign_datagram(f + f[:5])


def test_the_key_is_not_in_repr():
    s = sg.Signing(KEY)
    assert KEY.hex() not in repr(s) and repr(KEY) not in repr(s)
