"""gcs_estimator.link.mavlink / telemetry / tlog against a fake vehicle on loopback.

The fake vehicle is a raw UDP socket + pymavlink's v2 encoder (system 1/1), written to the
contract only (no sim_vehicle import). GIVEN/WHEN/THEN in each test's comments.
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from gcs_estimator.link import telemetry as tm
from gcs_estimator.config.service import LinkConfig
from gcs_estimator.link.mavlink import (ACCEPTED, LINK_LOST, REJECTED, TIMEOUT, CommandError, GcsLink,
                                LinkStatus)
from gcs_estimator.link.tlog import iter_tlog

pytestmark = pytest.mark.timeout(30)

FAST = LinkConfig(connect="udpin:127.0.0.1:0", link_lost_timeout_s=0.3, heartbeat_hz=1.0,
                  dt_min_s=1e-4, dt_max_s=1.0, ack_timeout_s=0.1, command_retries=2,
                  publish_hz=10.0)


class FakeVehicle:
    """Sends the contract's step datagrams; reads what the GCS sends back."""

    def __init__(self, gcs_addr) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(1.0)
        self.gcs = ("127.0.0.1", gcs_addr[1])
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        self.rx = mavlink2.MAVLink(None)
        self.rx.robust_parsing = True

    def pack(self, msg) -> bytes:
        b = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return b

    def step_msgs(self, t_us: int, roll=0.1, pitch=-0.2, yaw=0.3, motors=(0.4, 0.5, 0.6, 0.7),
                  gyro=(0.01, 0.02, 0.03)) -> list[bytes]:
        m = self.mav
        ms = (t_us // 1000) & 0xFFFFFFFF
        return [
            self.pack(m.attitude_encode(ms, roll, pitch, yaw, 0.4, 0.5, 0.6)),
            self.pack(m.local_position_ned_encode(ms, 1.0, 2.0, -3.0, 0.1, 0.2, -0.3)),
            self.pack(m.actuator_output_status_encode(t_us, 4, list(motors) + [0.0] * 28)),
            self.pack(m.highres_imu_encode(t_us, 0.5, 0.6, -9.8, *gyro, 0, 0, 0, 0, 0, 0, 0,
                                           63, 0)),
        ]

    def send_step(self, t_us: int, **kw) -> None:
        self.sock.sendto(b"".join(self.step_msgs(t_us, **kw)), self.gcs)

    def send(self, *bufs: bytes) -> None:
        self.sock.sendto(b"".join(bufs), self.gcs)

    def recv(self, msg_type: str, timeout_s: float = 1.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                data, _ = self.sock.recvfrom(65535)
            except socket.timeout:
                break
            for m in self.rx.parse_buffer(data) or ():
                if m.get_type() == msg_type:
                    return m
        raise AssertionError(f"no {msg_type} from the GCS within {timeout_s} s")

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def pair(tmp_path):
    link = GcsLink(FAST, tlog_path=tmp_path / "telemetry.tlog")
    veh = FakeVehicle(link.local_address)
    yield link, veh
    link.close(disarm=False)
    veh.close()


def _poll(link, timeout_s=1.0):
    return link.poll(timeout_s)


def test_assembles_multi_message_datagrams_into_samples(pair):
    link, veh = pair
    # GIVEN three steps, each one datagram with HIGHRES_IMU last
    for k in range(3):
        veh.send_step(1_000_000 + 4000 * k, roll=0.1 * k)
    # WHEN polled THEN each yields one accepted sample with the contract's values
    for k in range(3):
        assert _poll(link) == ACCEPTED
        s = link.sample
        assert link.assembler.time_usec == 1_000_000 + 4000 * k
        assert s[tm.T_S] == pytest.approx(1.0 + 0.004 * k, abs=1e-12)
        assert s[tm.DT_S] == pytest.approx(0.0 if k == 0 else 0.004, abs=1e-12)
        assert s[tm.RESTART] == (1.0 if k == 0 else 0.0)
        np.testing.assert_allclose(s[tm.RPY_RAD], [0.1 * k, -0.2, 0.3], atol=1e-7)  # float32 wire
        np.testing.assert_allclose(s[tm.PQR_RAD_S], [0.4, 0.5, 0.6], atol=1e-7)
        np.testing.assert_allclose(s[tm.GYRO_FRD_RAD_S], [0.01, 0.02, 0.03], atol=1e-7)
        np.testing.assert_allclose(s[tm.ACCEL_FRD_M_S2], [0.5, 0.6, -9.8], atol=1e-6)
        np.testing.assert_allclose(s[tm.POS_NED_M], [1.0, 2.0, -3.0], atol=1e-7)
        np.testing.assert_allclose(s[tm.VEL_NED_M_S], [0.1, 0.2, -0.3], atol=1e-7)
        np.testing.assert_allclose(s[tm.MOTOR_FRAC], [0.4, 0.5, 0.6, 0.7], atol=1e-7)
        np.testing.assert_allclose(link.assembler.rpy_rad, s[tm.RPY_RAD])  # named view
    assert link.status is LinkStatus.CONNECTED
    # GIVEN a step sent as four separate datagrams THEN it is assembled too
    for b in veh.step_msgs(1_012_000):
        veh.send(b)
    assert _poll(link) == ACCEPTED and link.assembler.time_usec == 1_012_000
    assert link.assembler.counts["accepted"] == 4
    assert _poll(link, 0.05) == TIMEOUT


def test_rejects_bad_samples_and_counts_each_reason(pair):
    link, veh = pair
    a = link.assembler
    veh.send_step(2_000_000)
    assert _poll(link) == ACCEPTED
    cases = [  # (what the vehicle sends, expected reason or None = accepted)
        (lambda: veh.send_step(2_000_000), "duplicate"),
        (lambda: veh.send_step(2_004_000), None),
        (lambda: veh.send_step(2_002_000), "out_of_order"),
        (lambda: veh.send_step(2_004_050), "stale"),          # dt = 50 µs < dt_min_s
        (lambda: veh.send_step(2_008_000, roll=float("nan")), "non_finite"),
        (lambda: veh.send_step(2_012_000, gyro=(0.0, float("inf"), 0.0)), "non_finite"),
        (lambda: veh.send(veh.step_msgs(2_016_000)[3]), "incomplete"),  # IMU alone
        (lambda: veh.send_step(2_020_000), None),               # dt spans the rejected ones
        (lambda: veh.send_step(4_020_000), "stale"),            # 2 s gap > dt_max_s
        (lambda: veh.send_step(4_024_000), None),               # new chain: restart = 1
    ]
    for send, reason in cases:
        send()
        r = _poll(link)
        if reason is None:
            assert r == ACCEPTED
        else:
            assert (r, a.last_reject) == (REJECTED, reason)
    assert a.counts == {"accepted": 4, "duplicate": 1, "out_of_order": 1, "stale": 2,
                        "non_finite": 2, "incomplete": 1, "out_of_range": 0}
    assert link.sample[tm.RESTART] == 1.0 and link.sample[tm.DT_S] == 0.0
    # the sample from before the gap: dt measured from the last *accepted* step
    assert np.isfinite(link.sample).all()


def test_commands_echo_time_usec_and_gcs_sends_heartbeat(pair):
    link, veh = pair
    veh.send_step(3_000_000)
    assert _poll(link) == ACCEPTED
    hb = veh.recv("HEARTBEAT")     # sent once the vehicle's address is known
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (255, 190)
    assert hb.type == mavlink2.MAV_TYPE_GCS
    link.send_motor_fractions(np.array([0.1, 0.2, 0.3, 0.4]))
    cmd = veh.recv("SET_ACTUATOR_CONTROL_TARGET")
    assert cmd.time_usec == 3_000_000
    assert (cmd.target_system, cmd.target_component, cmd.group_mlx) == (1, 1, 0)
    np.testing.assert_allclose(cmd.controls[:4], [0.1, 0.2, 0.3, 0.4], atol=1e-7)
    # a rejected (duplicate) step is still answered with its time_usec
    veh.send_step(3_000_000)
    assert _poll(link) == REJECTED
    link.send_motor_fractions([0.1, 0.2, 0.3, 0.4])
    assert veh.recv("SET_ACTUATOR_CONTROL_TARGET").time_usec == 3_000_000
    with pytest.raises(ValueError, match="non-finite"):
        link.send_motor_fractions([0.1, float("nan"), 0.3, 0.4])


def _responder(veh: FakeVehicle, drop_first: int, result: int, log: list, stop: threading.Event):
    """ACKs COMMAND_LONG after dropping the first ``drop_first``; streams a step meanwhile."""
    seen = 0
    veh.sock.settimeout(0.02)
    while not stop.is_set():
        try:
            data, _ = veh.sock.recvfrom(65535)
        except socket.timeout:
            continue
        except OSError:
            return
        for m in veh.rx.parse_buffer(data) or ():
            if m.get_type() != "COMMAND_LONG":
                continue
            log.append((m.command, m.param1, m.confirmation))
            seen += 1
            if seen <= drop_first:
                veh.send_step(5_000_000 + 4000 * seen)   # telemetry while the GCS waits
                continue
            veh.send(veh.pack(veh.mav.command_ack_encode(m.command, result, 0, 0, 255, 190)))


def _with_responder(link, veh, drop_first, result, fn):
    log, stop = [], threading.Event()
    th = threading.Thread(target=_responder, args=(veh, drop_first, result, log, stop))
    th.start()
    try:
        return fn(), log
    finally:
        stop.set()
        th.join()


def test_arm_retries_until_ack_and_queues_telemetry(pair):
    link, veh = pair
    veh.send(veh.pack(veh.mav.heartbeat_encode(2, 0, 0, 0, 3)))  # vehicle heard -> address
    assert _poll(link, 0.2) == TIMEOUT and link.status is LinkStatus.CONNECTED
    assert link.vehicle_armed is False
    # GIVEN a vehicle that drops the first arm command WHEN arming THEN the retry is ACKed
    _, log = _with_responder(link, veh, 1, mavlink2.MAV_RESULT_ACCEPTED, link.arm)
    assert log == [(400, 1.0, 0), (400, 1.0, 1)]
    # the step sent while the GCS waited for the ACK is delivered afterwards
    assert _poll(link) == ACCEPTED and link.assembler.time_usec == 5_004_000
    # GIVEN a refusal THEN CommandError carries the result
    with pytest.raises(CommandError, match="DENIED") as ei:
        _with_responder(link, veh, 0, mavlink2.MAV_RESULT_DENIED, link.disarm)
    assert ei.value.result == mavlink2.MAV_RESULT_DENIED
    # GIVEN no answer at all THEN CommandError(result=None) after 1 + retries attempts
    t0 = time.monotonic()
    with pytest.raises(CommandError, match="no COMMAND_ACK") as ei:
        link.arm(timeout_s=0.05, retries=1)
    assert ei.value.result is None and 0.09 < time.monotonic() - t0 < 1.0


def test_lost_link_detected_after_timeout(pair):
    link, veh = pair
    veh.send_step(6_000_000)
    assert _poll(link) == ACCEPTED
    t0 = time.monotonic()
    # WHEN the vehicle goes silent THEN poll reports LINK_LOST after link_lost_timeout_s
    assert link.poll(2.0) == LINK_LOST
    waited = time.monotonic() - t0
    assert 0.25 < waited < 0.8, waited       # 0.3 s timeout; loose for a loaded 2-core box
    assert link.status is LinkStatus.LOST and "no message from the vehicle" in link.status_reason
    assert link.poll(0.05) == TIMEOUT        # reported once
    # the vehicle comes back: CONNECTED again
    veh.send_step(6_004_000)
    assert _poll(link) == ACCEPTED and link.status is LinkStatus.CONNECTED


def test_publish_estimates_rate_limited_named_value_float(pair):
    link, veh = pair
    veh.send_step(7_000_000)
    assert _poll(link) == ACCEPTED
    assert link.publish_estimates({"Iyy": 0.018, "mass": float("nan")})
    assert not link.publish_estimates({"Iyy": 0.02})          # within 1 / publish_hz
    got = {}
    while len(got) < 2:
        m = veh.recv("NAMED_VALUE_FLOAT")
        got[m.name] = m.value
    assert got["Iyy"] == pytest.approx(0.018) and math.isnan(got["mass"])
    with pytest.raises(ValueError, match="chars"):
        link.publish_estimates({"way_too_long_name": 1.0}, force=True)


def test_close_tries_to_disarm(tmp_path):
    link = GcsLink(FAST)
    veh = FakeVehicle(link.local_address)
    try:
        veh.send_step(8_000_000)
        assert _poll(link) == ACCEPTED
        _, log = _with_responder(link, veh, 0, mavlink2.MAV_RESULT_ACCEPTED, link.close)
        assert log == [(400, 0.0, 0)] and link.status is LinkStatus.CLOSED
    finally:
        veh.close()


def test_udpout_sends_heartbeat_first():
    veh_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    veh_sock.bind(("127.0.0.1", 0))
    veh_sock.settimeout(1.0)
    link = GcsLink(LinkConfig(connect=f"udpout:127.0.0.1:{veh_sock.getsockname()[1]}"))
    try:
        assert link.poll(0.01) == TIMEOUT
        data, _ = veh_sock.recvfrom(65535)
        (hb,) = mavlink2.MAVLink(None).parse_buffer(data)
        assert hb.get_type() == "HEARTBEAT" and hb.get_srcSystem() == 255
    finally:
        link.close(disarm=False)
        veh_sock.close()


def test_tlog_records_every_message_and_mavutil_reads_it(tmp_path, monkeypatch):
    path = tmp_path / "telemetry.tlog"
    link = GcsLink(FAST, tlog_path=path)
    veh = FakeVehicle(link.local_address)
    try:
        for k in range(5):
            veh.send_step(9_000_000 + 4000 * k)
            assert _poll(link) == ACCEPTED
            link.send_motor_fractions([0.5] * 4)
    finally:
        link.close(disarm=False)
        veh.close()
    # GIVEN 5 steps in (4 messages each, one datagram) and 1 heartbeat + 5 commands out
    records = list(iter_tlog(path))
    types = [m.get_type() for _, m in records]
    assert types.count("HIGHRES_IMU") == 5 and types.count("ATTITUDE") == 5
    assert types.count("SET_ACTUATOR_CONTROL_TARGET") == 5 and types.count("HEARTBEAT") == 1
    assert len(records) == 26
    t = [ts for ts, _ in records]
    assert t == sorted(t) and abs(t[0] - time.time()) < 60
    imu = [m.time_usec for _, m in records if m.get_type() == "HIGHRES_IMU"]
    assert imu == [9_000_000 + 4000 * k for k in range(5)]
    # THEN pymavlink's own reader sees the same messages
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil
    mlog = mavutil.mavlink_connection(str(path), dialect="common")
    read = []
    while (m := mlog.recv_msg()) is not None:
        if m.get_type() != "BAD_DATA":
            read.append((m.get_type(), m.get_msgbuf()))
    mlog.close()
    assert read == [(m.get_type(), m.get_msgbuf()) for _, m in records]
    # and pymavlink's own mavlogdump.py (installed beside the interpreter with pymavlink) too
    dump = Path(sys.executable).with_name("mavlogdump.py")
    assert dump.exists(), f"{dump}: pymavlink's mavlogdump.py is missing (broken install)"
    env = dict(os.environ, MAVLINK20="1")
    out = subprocess.run([sys.executable, str(dump), "--dialect", "common", "--types",
                          "HIGHRES_IMU", str(path)], capture_output=True, text=True, env=env,
                         timeout=30)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("HIGHRES_IMU") == 5


def test_junk_and_foreign_messages_do_not_break_the_link(pair, tmp_path):
    link, veh = pair
    veh.send(b"\xfd\x09garbage-not-a-frame")                       # bad CRC / truncated
    other = mavlink2.MAVLink(None, srcSystem=42, srcComponent=1)      # not the vehicle
    veh.send(other.heartbeat_encode(6, 8, 0, 0, 4).pack(other))
    veh.send_step(10_000_000)
    assert _poll(link) == ACCEPTED and link.assembler.time_usec == 10_000_000
    assert link.counts["rx_foreign"] == 1 and link.counts["rx_bad"] >= 1


def test_another_component_of_the_vehicle_is_not_its_telemetry(pair):
    """GIVEN the link and the vehicle's system sending from its autopilot (component 1) and from component 2
    (a camera, a companion computer: same system id)
    WHEN component 2 alone sends a whole step, an armed HEARTBEAT and an ARM COMMAND_ACK; then the autopilot
    sends a step whose datagram carries component 2's ATTITUDE (roll 0.9) between its own (roll 0.2) and
    its HIGHRES_IMU; and a GCS component's and MAVProxy's heartbeats come in
    THEN component 2 alone neither connects the link nor makes a step, an armed state or an ACK; the step
    is accepted with the autopilot's roll 0.2; every frame of component 2 is counted rx_other_component
    (MAVProxy's, another system, rx_foreign), and the link keeps answering the vehicle."""
    link, veh = pair
    comp2 = FakeVehicle(link.local_address)
    comp2.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=2)
    try:
        comp2.send_step(1_000_000, roll=0.9)
        comp2.send(comp2.pack(comp2.mav.heartbeat_encode(2, 12, mavlink2.MAV_MODE_FLAG_SAFETY_ARMED, 0, 4)),
                   comp2.pack(comp2.mav.command_ack_encode(400, 0, 0, 0, 255, 190)))
        assert _poll(link, 0.3) == TIMEOUT
        assert link.status is LinkStatus.WAITING and link.vehicle_armed is None and 400 not in link.acks
        assert link.counts["rx_other_component"] == 6 and link.counts["rx_messages"] == 0
        own = veh.step_msgs(1_004_000, roll=0.2)
        veh.send(*own[:3], comp2.pack(comp2.mav.attitude_encode(1004, 0.9, 0.0, 0.0, 0.0, 0.0, 0.0)), own[3])
        assert _poll(link) == ACCEPTED
        assert link.sample[tm.RPY_RAD][0] == pytest.approx(0.2)
        gcs_comp = mavlink2.MAVLink(None, srcSystem=1, srcComponent=190)
        mavproxy = mavlink2.MAVLink(None, srcSystem=255, srcComponent=230)
        veh.send(gcs_comp.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs_comp),
                 mavproxy.heartbeat_encode(6, 8, 0, 0, 4).pack(mavproxy),
                 veh.pack(veh.mav.heartbeat_encode(2, 12, 0, 0, 3)))
        veh.send_step(1_008_000, roll=0.3)
        assert _poll(link) == ACCEPTED and link.sample[tm.RPY_RAD][0] == pytest.approx(0.3)
        assert link.vehicle_armed is False and link.status is LinkStatus.CONNECTED
        assert link.counts["rx_other_component"] == 8 and link.counts["rx_foreign"] == 1
        link.send_motor_fractions([0.1] * 4)
        assert veh.recv("SET_ACTUATOR_CONTROL_TARGET").time_usec == 1_008_000
    finally:
        comp2.close()


def test_iter_tlog_stops_at_a_truncated_record(tmp_path):
    from gcs_estimator.link.tlog import TlogWriter
    veh = FakeVehicle(("127.0.0.1", 9))
    bufs = veh.step_msgs(11_000_000)
    veh.close()
    path = tmp_path / "cut.tlog"
    with TlogWriter(path) as w:
        w.write_many(bufs, 1_700_000_000.0)
    data = path.read_bytes()
    path.write_bytes(data[:-5])                                      # cut mid-HIGHRES_IMU
    got = [(t, m.get_type()) for t, m in iter_tlog(path)]
    assert got == [(1_700_000_000.0, "ATTITUDE"), (1_700_000_000.0, "LOCAL_POSITION_NED"),
                   (1_700_000_000.0, "ACTUATOR_OUTPUT_STATUS")]


# --- fast paths against pymavlink ---------------------------------------------------------------
def _random_messages(rng, mav):
    """One of each type FastDecoder handles, random field values (some trailing zeros)."""
    f = lambda: float(np.float32(rng.normal(0.0, 3.0)))                  # noqa: E731
    u = lambda lo, hi: float(np.float32(rng.uniform(lo, hi)))            # noqa: E731  (angles, motors in range)
    act = [u(0.0, 1.0) for _ in range(4)] + [0.0] * 28
    return [
        mav.heartbeat_encode(int(rng.integers(0, 30)), 12, int(rng.integers(0, 256)), int(rng.integers(0, 2**32)),
                             4, 3),
        mav.sys_status_encode(*[int(rng.integers(0, 1000)) for _ in range(5)], -1, -1, *[0] * 6),
        mav.attitude_encode(int(rng.integers(0, 2**32)), u(-3.1, 3.1), u(-1.5, 1.5), u(-3.1, 3.1), f(), f(), 0.0),
        mav.local_position_ned_encode(int(rng.integers(0, 2**32)), f(), f(), f(), f(), f(), f()),
        mav.actuator_output_status_encode(int(rng.integers(0, 2**63)), 4, act),
        mav.highres_imu_encode(int(rng.integers(0, 2**63)), f(), f(), f(), f(), f(), f(), 0, 0, 0, 0, 0, 0, 0,
                               63, 0),
        mav.command_ack_encode(400, int(rng.integers(0, 5)), 0, 0, 255, 190),
    ]


def _same_message(a, b) -> bool:
    da, db = dict(a.__dict__), dict(b.__dict__)
    ha, hb = da.pop("_header"), db.pop("_header")
    return type(a) is type(b) and da == db and ha.__dict__ == hb.__dict__


def test_fast_decoder_gives_pymavlinks_messages():
    """GIVEN random datagrams of the vehicle's message types (several frames each)
    WHEN decoded by FastDecoder and by pymavlink's parse_buffer
    THEN the message objects are identical (class, every field, header, raw frame, payload, crc);
    and anything unusual (bad CRC, cut frame, junk, unknown type, signed, MAVLink 1) gives None."""
    from gcs_estimator.link.mavlink import FastDecoder

    rng = np.random.default_rng(5)
    tx = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    dec = FastDecoder()
    for _ in range(300):
        frames = []
        for m in _random_messages(rng, tx):
            frames.append(m.pack(tx))
            tx.seq = (tx.seq + 1) & 0xFF
        order = rng.permutation(len(frames))[: int(rng.integers(1, len(frames) + 1))]
        data = b"".join(frames[i] for i in order)
        rx = mavlink2.MAVLink(None)
        rx.robust_parsing = True
        want = rx.parse_buffer(data)
        got = dec.decode(data)
        assert got is not None and len(got) == len(want)
        assert all(_same_message(g, w) for g, w in zip(got, want))
    good = b"".join(m.pack(tx) for m in _random_messages(rng, tx)[2:4])
    bad_crc = good[:-1] + bytes([good[-1] ^ 1])
    unknown = tx.named_value_float_encode(1, b"x", 1.0).pack(tx)
    assert dec.decode(bad_crc) is None
    assert dec.decode(good[:-3]) is None
    assert dec.decode(good + b"\x00junk") is None
    assert dec.decode(unknown) is None
    assert dec.decode(bytes([good[0], good[1], 1]) + good[3:]) is None          # signed flag
    v1 = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    assert dec.decode(v1.attitude_encode(1, 0, 0, 0, 0, 0, 0).pack(v1, force_mavlink1=True)) is None


def test_fast_framer_and_sent_commands_are_pymavlinks_bytes(pair):
    """GIVEN random motor fractions and time stamps WHEN the link sends SET_ACTUATOR_CONTROL_TARGET and
    NAMED_VALUE_FLOAT (struct-packed) THEN the bytes are exactly pymavlink's encode + pack with the
    same sequence numbers."""
    from gcs_estimator.link.mavlink import FastFramer

    rng = np.random.default_rng(6)
    ref = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    mine = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    fr = FastFramer(mavlink2.MAVLink_set_actuator_control_target_message)
    for k in range(2000):
        c = [float(x) for x in rng.uniform(0.0, 1.0, 4)] + [0.0] * 4
        if k % 50 == 0:
            c = [0.0] * 8                                   # all-zero payload tail: at least one byte kept
        t = int(rng.integers(0, 2**63)) if k % 3 else 0
        want = ref.set_actuator_control_target_encode(t, 0, 1, 1, c).pack(ref)
        ref.seq = (ref.seq + 1) & 0xFF
        got = fr.frame(mine, fr.pack_payload(t, *c, 0, 1, 1))
        assert got == want
        assert mine.seq == ref.seq
    # through the link, as the vehicle receives them
    link, veh = pair
    veh.send_step(1_000_000)
    assert link.poll(1.0) == ACCEPTED
    rx = mavlink2.MAVLink(None)
    tx_ref = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    link.mav.seq = tx_ref.seq = 17
    u = [0.1, 0.2, 0.3, 0.4]
    link.send_motor_fractions(u)
    want = tx_ref.set_actuator_control_target_encode(1_000_000, 0, 1, 1, u + [0.0] * 4).pack(tx_ref)
    tx_ref.seq += 1
    link.publish_estimates({"est_ixx": 0.0181, "est_mass": math.nan}, force=True)
    t_ms = None
    got = []
    deadline = time.monotonic() + 2.0
    while len(got) < 3 and time.monotonic() < deadline:
        try:
            data, _ = veh.sock.recvfrom(65535)
        except (BlockingIOError, socket.timeout):
            continue
        for m in rx.parse_buffer(data) or ():
            if m.get_type() in ("SET_ACTUATOR_CONTROL_TARGET", "NAMED_VALUE_FLOAT"):
                got.append(m)
    assert bytes(got[0].get_msgbuf()) == want
    t_ms = got[1].time_boot_ms
    for m, (name, value) in zip(got[1:], (("est_ixx", 0.0181), ("est_mass", math.nan))):
        w = tx_ref.named_value_float_encode(t_ms, name.encode(), value).pack(tx_ref)
        tx_ref.seq += 1
        assert bytes(m.get_msgbuf()) == w


def test_link_public_fileno_and_has_pending(pair):
    link, veh = pair
    assert link.fileno() == link._sock.fileno()
    assert not link.has_pending()
    veh.send_step(1_000_000)
    veh.send_step(1_004_000)
    time.sleep(0.05)
    assert link.poll(1.0) == ACCEPTED
    assert link.has_pending() or link.poll(0.0) == ACCEPTED


@pytest.mark.parametrize("spin_s", [0.0, 0.0005, 0.05])
def test_service_wait_spins_then_blocks_and_returns_on_data(pair, spin_s):
    # GIVEN the service's wait (busy-poll for spin_s, then block in poll())
    from gcs_estimator.runtime.service import _LinkAdapter
    link, veh = pair
    adapter = _LinkAdapter(link, spin_s=spin_s)
    # WHEN nothing arrives THEN it returns after about the timeout (spin included, not added)
    t0 = time.perf_counter()
    adapter.wait_readable(0.03)
    assert 0.02 <= time.perf_counter() - t0 < 0.5
    # WHEN a step is already waiting THEN it returns at once, and the step is there to poll
    veh.send_step(1_000_000)
    time.sleep(0.01)
    t0 = time.perf_counter()
    adapter.wait_readable(1.0)
    assert time.perf_counter() - t0 < 0.5      # not the 1 s timeout (loose: the machine may pause us)
    assert _poll(link) == ACCEPTED
    # WHEN a step arrives during the wait THEN it returns soon after (spinning or blocked)
    threading.Timer(0.02, veh.send_step, args=(1_004_000,)).start()
    t0 = time.perf_counter()
    adapter.wait_readable(2.0)
    assert time.perf_counter() - t0 < 1.0
    assert _poll(link) == ACCEPTED


def test_fast_decoder_lean_items_equal_pymavlinks_messages():
    """GIVEN random datagrams of the vehicle's message types (random order and subsets, some from
    another system id) WHEN decoded with the link's lean step items (link.LEAN_STEP_FIELDS) and by
    pymavlink THEN each step message is the tuple (msg id, src system, values, frame) with exactly
    pymavlink's field values and get_msgbuf(); the other types stay pymavlink's objects; and a
    TelemetryAssembler fed the lean items (on_values) and one fed pymavlink's messages (on_message)
    give bit-identical samples, results and counts."""
    from gcs_estimator.link.mavlink import LEAN_STEP_FIELDS, FastDecoder

    rng = np.random.default_rng(11)
    dec = FastDecoder(lean=LEAN_STEP_FIELDS)
    asm_lean, asm_ref = tm.TelemetryAssembler(), tm.TelemetryAssembler()
    n_lean = n_acc = 0
    t_us = 1_000_000
    for k in range(600):
        tx = mavlink2.MAVLink(None, srcSystem=1 if k % 7 else 2, srcComponent=1)
        msgs = _random_messages(rng, tx)
        t_us += int(rng.choice([0, 2000, 2000, 2000, 4000, -2000]))        # duplicates, gaps, out of order
        msgs[4].time_usec = msgs[5].time_usec = t_us
        frames = []
        for m in msgs:
            frames.append(m.pack(tx))
            tx.seq = (tx.seq + 1) & 0xFF
        keep = sorted(rng.permutation(len(frames))[: int(rng.integers(1, len(frames) + 1))]) if k % 3 else range(7)
        data = b"".join(frames[i] for i in keep)
        rx = mavlink2.MAVLink(None)
        rx.robust_parsing = True
        want = rx.parse_buffer(data)
        got = dec.decode(data)
        assert got is not None and len(got) == len(want)
        for g, w in zip(got, want):
            mid = w._header.msgId
            if mid in LEAN_STEP_FIELDS:
                n_lean += 1
                vals = tuple(getattr(w, f.partition("[")[0])[int(f[f.index("[") + 1:-1])] if "[" in f
                             else getattr(w, f) for f in LEAN_STEP_FIELDS[mid])
                assert g[0] == mid and g[1] == w._header.srcSystem and g[3] == bytes(w.get_msgbuf())
                assert g[2] == vals and all(type(a) is type(b) for a, b in zip(g[2], vals))
                r_lean, r_ref = asm_lean.on_values(g[0], g[2]), asm_ref.on_message(w)
            else:
                assert _same_message(g, w)
                r_lean, r_ref = asm_lean.on_message(g), asm_ref.on_message(w)
            assert r_lean == r_ref
            n_acc += r_ref == tm.ACCEPTED
            assert asm_lean.sample.tobytes() == asm_ref.sample.tobytes()
    assert asm_lean.counts == asm_ref.counts and asm_lean.partial_discarded == asm_ref.partial_discarded
    assert n_lean > 1000 and n_acc > 50 and asm_ref.counts["incomplete"] > 0 and asm_ref.counts["duplicate"] > 0
