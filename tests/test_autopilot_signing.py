"""MAVLink 2 signing on the autopilot personalities (`sim-vehicle --signing-key FILE` with [autopilot] kind px4).

A raw-socket ground station holding the key sends COMMAND_LONG arm / disarm, SET_ATTITUDE_TARGET and
PARAM_SET signed, unsigned, signed with another key, replayed byte for byte, and replayed with the
timestamp raised; a udpin vehicle is probed by an attacker on another port; MAVProxy arms the signed
vehicle and reads a parameter after `signing setup`. Every test starts its own vehicle on loopback and
stops it.
"""
from __future__ import annotations

import json
import math
import os
import socket
import time
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as m2  # noqa: E402

from mavsign.signing import Signing, key_from_passphrase  # noqa: E402
from simlab.processes import free_udp_port, read_text, start_sim_vehicle, stop_process, wait_for  # noqa: E402
from test_signing_link import assert_no_secret  # noqa: E402

CONFIG = "configs/vehicles/paper_px4.toml"
PASSPHRASE = "px4-personality-signing-passphrase"
KEY = key_from_passphrase(PASSPHRASE)
OTHER_KEY = key_from_passphrase("an attacker's passphrase")
ARM = m2.MAV_CMD_COMPONENT_ARM_DISARM
PARAM = b"MPC_TKO_SPEED"        # m/s, default 1.5, [1, 5]
N = 25                          # copies of each attack per message kind
pytestmark = pytest.mark.timeout(150)


def key_file(tmp_path: Path, passphrase: str = PASSPHRASE) -> Path:
    d = tmp_path / "keys"            # never inside an output directory
    d.mkdir(exist_ok=True)
    p = d / "vehicle.key"
    p.write_text(passphrase + "\n", encoding="utf-8")
    return p


def _counters(log_dir: Path) -> dict:
    return json.loads((log_dir / "truth.json").read_text())["run"]["link_counters"]


def _bumped(frame: bytes) -> bytes:
    """A signed frame with its timestamp raised by 100 s: new enough, but its signature no longer matches."""
    b = bytearray(frame)
    b[-12:-6] = (int.from_bytes(frame[-12:-6], "little") + 10_000_000).to_bytes(6, "little")
    return bytes(b)


class PersonalityGcs:
    """A ground station (255/190) on a raw socket: verifies all it hears with ``key``, keeps every message;
    sends frames signed with any key, unsigned, or replayed byte for byte."""

    def __init__(self, key: bytes, port: int | None = None, peer=None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0 if port is None else port))
        self.signing = Signing(key)
        self.mav = m2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = m2.MAVLink(None)
        self.rx.robust_parsing = True
        self.peer = peer
        self.msgs: list = []
        self.rejects: list = []          # vehicle frames that did not verify with our key
        self.datagrams = 0
        self.beat = False                # poll() sends a signed HEARTBEAT every 0.5 s (to self.peer)
        self._hb_wall = 0.0

    def frame(self, msg) -> bytes:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return buf

    def signed(self, msg, key: bytes | None = None) -> bytes:
        return (self.signing if key is None else Signing(key)).sign(self.frame(msg))

    def send(self, data: bytes) -> bytes:
        self.sock.sendto(data, self.peer)
        return data

    def heartbeat(self) -> bytes:
        return self.send(self.signed(self.mav.heartbeat_encode(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0,
                                                                m2.MAV_STATE_ACTIVE)))

    def poll(self, wall_s: float) -> None:
        end = time.monotonic() + wall_s
        while (left := end - time.monotonic()) > 0.0:
            if self.beat and self.peer is not None and time.monotonic() - self._hb_wall > 0.5:
                self._hb_wall = time.monotonic()
                self.heartbeat()
            self.sock.settimeout(min(left, 0.1))
            try:
                data, addr = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            self.peer = self.peer or addr
            self.datagrams += 1
            kept, rejects = self.signing.verify_datagram(data)
            self.rejects += rejects
            self.msgs += [m for m in self.rx.parse_buffer(kept) or () if m.get_type() != "BAD_DATA"]

    def wait(self, mtype: str, pred=lambda m: True, timeout_s: float = 5.0, since: int = 0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for m in self.msgs[since:]:
                if m.get_type() == mtype and pred(m):
                    return m
            self.poll(0.05)
        return None

    def armed(self) -> bool:
        hb = [m for m in self.msgs if m.get_type() == "HEARTBEAT"]
        return bool(hb[-1].base_mode & m2.MAV_MODE_FLAG_SAFETY_ARMED)

    def acks(self, since: int) -> list:
        return [(m.command, m.result) for m in self.msgs[since:] if m.get_type() == "COMMAND_ACK"]

    def param(self, name: bytes) -> float:
        """The value read back with a signed PARAM_REQUEST_READ."""
        mark = len(self.msgs)
        self.send(self.signed(self.mav.param_request_read_encode(1, 1, name, -1)))
        m = self.wait("PARAM_VALUE", lambda m: m.param_id == name.decode(), since=mark)
        assert m is not None, f"no PARAM_VALUE {name} for a signed PARAM_REQUEST_READ"
        return m.param_value

    def close(self) -> None:
        self.sock.close()


def _attacks(gcs: PersonalityGcs, msg) -> None:
    """msg unsigned and signed with another key, N times each."""
    for _ in range(N):
        gcs.send(gcs.frame(msg))
        gcs.send(gcs.signed(msg, OTHER_KEY))


def _replays(gcs: PersonalityGcs, frame: bytes) -> None:
    """A signed frame already accepted, replayed byte for byte and with its timestamp raised, N times each."""
    for _ in range(N):
        gcs.send(frame)
        gcs.send(_bumped(frame))


def test_signed_px4_obeys_only_signed_commands_setpoints_and_parameter_sets(tmp_path):
    """GIVEN the px4 personality started with --signing-key and a ground station holding the same key
    WHEN it sends COMMAND_LONG ARM, SET_ATTITUDE_TARGET and PARAM_SET (MPC_TKO_SPEED = 1) each 25 times
    unsigned and 25 times signed with another key; then each signed once (25 setpoints); then a signed
    DISARM and PARAM_SET 2.5; then every signed frame replayed 25 times byte for byte and 25 times with
    its timestamp raised
    THEN everything the vehicle sends verifies with the key; no unsigned, forged or replayed frame has an
    effect (no ACK, still disarmed, the parameter unchanged, no setpoint taken) while the signed ones do
    (ARM / DISARM ACKed ACCEPTED and the heartbeat follows, the parameter echoed and read back); and the
    vehicle's counters hold every attack by kind: 100 % rejected, each counted once."""
    port = free_udp_port()
    sim = start_sim_vehicle(CONFIG, port=port, lockstep=False, log_dir=tmp_path / "vehicle",
                            extra_args=("--signing-key", str(key_file(tmp_path))))
    gcs = PersonalityGcs(KEY, port=port)
    gcs.beat = True
    mav = gcs.mav
    arm = mav.command_long_encode(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    disarm = mav.command_long_encode(1, 1, ARM, 0, 0, 0, 0, 0, 0, 0, 0)
    setp = mav.set_attitude_target_encode(0, 1, 1, 7, [math.cos(0.05), math.sin(0.05), 0, 0], 0, 0, 0, 0.6)
    pset = mav.param_set_encode(1, 1, PARAM, 1.0, m2.MAV_PARAM_TYPE_REAL32)
    try:
        assert gcs.wait("HEARTBEAT", timeout_s=15.0) is not None
        default = gcs.param(PARAM)
        assert default == pytest.approx(1.5)
        # --- unsigned and forged: no effect --------------------------------------------------------
        mark = len(gcs.msgs)
        for msg in (arm, setp, pset):
            _attacks(gcs, msg)
        gcs.poll(1.0)
        assert gcs.acks(mark) == [] and not gcs.armed()
        assert not [m for m in gcs.msgs[mark:] if m.get_type() == "PARAM_VALUE"]
        assert gcs.param(PARAM) == default
        # --- signed: obeyed ------------------------------------------------------------------------
        mark = len(gcs.msgs)
        arm_f = gcs.send(gcs.signed(arm))
        assert gcs.wait("COMMAND_ACK", since=mark) is not None
        assert gcs.acks(mark) == [(ARM, m2.MAV_RESULT_ACCEPTED)]
        assert gcs.wait("HEARTBEAT", lambda m: m.base_mode & m2.MAV_MODE_FLAG_SAFETY_ARMED, since=mark)
        setp_f = [gcs.send(gcs.signed(setp)) for _ in range(N)][-1]
        pset_f = gcs.send(gcs.signed(pset))
        assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == PARAM.decode(), since=mark).param_value == 1.0
        mark = len(gcs.msgs)
        gcs.send(gcs.signed(disarm))
        assert gcs.wait("COMMAND_ACK", since=mark) is not None
        assert gcs.acks(mark) == [(ARM, m2.MAV_RESULT_ACCEPTED)]
        assert gcs.wait("HEARTBEAT", lambda m: not m.base_mode & m2.MAV_MODE_FLAG_SAFETY_ARMED, since=mark)
        gcs.send(gcs.signed(mav.param_set_encode(1, 1, PARAM, 2.5, m2.MAV_PARAM_TYPE_REAL32)))
        assert gcs.wait("PARAM_VALUE", lambda m: m.param_value == 2.5, since=mark) is not None
        # --- replayed (as sent, and with a raised timestamp): no effect ----------------------------
        mark = len(gcs.msgs)
        for frame in (arm_f, setp_f, pset_f):
            _replays(gcs, frame)
        gcs.poll(1.0)
        assert gcs.acks(mark) == [] and not gcs.armed()
        assert not [m for m in gcs.msgs[mark:] if m.get_type() == "PARAM_VALUE"]
        assert gcs.param(PARAM) == 2.5
    finally:
        gcs.close()
        assert stop_process(sim) == 0, read_text(sim.stderr_path)
    assert gcs.rejects == [] and len(gcs.msgs) > 200          # all the vehicle's frames signed with the key
    c = _counters(tmp_path / "vehicle")
    print(f"\nsigned px4: accepted commands {c['commands_accepted']}, setpoints {c['attitude_targets_accepted']}, "
          f"parameter sets {c['param_sets_accepted']}; rejected unsigned {c['unsigned']}, "
          f"bad_signature {c['bad_signature']}, replayed {c['replayed']}")
    assert c["unsigned"] == 3 * N
    assert c["bad_signature"] == 3 * N + 3 * N                # another key + raised timestamps
    assert c["replayed"] == 3 * N
    assert c["commands_accepted"] == 2 and c["commands_refused"] == c["commands_unsupported"] == 0
    assert c["attitude_targets_accepted"] == N and c["attitude_targets_rejected"] == 0
    assert c["param_sets_accepted"] == 2 and c["param_sets_refused"] == 0
    assert c["bad_data"] == c["truncated"] == c["misaddressed"] == 0
    assert "MAVLink 2 signing on" in read_text(tmp_path / "vehicle" / "vehicle.log")
    assert assert_no_secret([tmp_path / "vehicle"], PASSPHRASE) >= 4      # vehicle.log, truth.*, stdout/stderr


def test_signed_udpin_px4_learns_its_peer_only_from_authentic_datagrams(tmp_path):
    """GIVEN the signed px4 personality listening (--gcs udpin), an attacker's socket and the ground station's
    WHEN the attacker sends an unsigned and a forged HEARTBEAT; the ground station a signed one; then the
    attacker an unsigned, a forged and a byte-for-byte replay of the ground station's signed HEARTBEAT
    THEN the vehicle sends nothing before the signed heartbeat, and never anything to the attacker; its
    telemetry goes to the ground station and keeps going there after the attacks (all counted)."""
    port = free_udp_port()
    sim = start_sim_vehicle(CONFIG, port=port, lockstep=False, log_dir=tmp_path / "vehicle",
                            extra_args=("--signing-key", str(key_file(tmp_path)),
                                        "--gcs", f"udpin:127.0.0.1:{port}"))   # the last --gcs given wins
    peer = ("127.0.0.1", port)
    gcs, attacker = PersonalityGcs(KEY), PersonalityGcs(OTHER_KEY)
    gcs.peer = attacker.peer = peer
    hb = attacker.mav.heartbeat_encode(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, m2.MAV_STATE_ACTIVE)
    try:
        log = tmp_path / "vehicle" / "vehicle.log"          # up: its socket is bound (no peer: it sends nothing)
        assert wait_for(lambda: "sim-vehicle: config" in read_text(log), 30.0), read_text(sim.stderr_path)
        attacker.send(attacker.frame(hb))
        attacker.send(attacker.signed(hb))                  # signed with another key
        attacker.poll(1.0)
        assert attacker.datagrams == 0
        first = gcs.heartbeat()
        gcs.poll(1.0)
        assert gcs.datagrams > 20 and gcs.rejects == []
        attacker.send(attacker.frame(hb))
        attacker.send(attacker.signed(hb))
        attacker.send(first)                                # a replay of the ground station's own frame
        before = gcs.datagrams
        attacker.poll(1.0)
        gcs.poll(1.0)
        assert attacker.datagrams == 0
        assert gcs.datagrams - before > 20 and gcs.rejects == []
    finally:
        gcs.close()
        attacker.close()
        assert stop_process(sim) == 0, read_text(sim.stderr_path)
    c = _counters(tmp_path / "vehicle")
    assert c["unsigned"] == 2 and c["bad_signature"] == 2 and c["replayed"] == 1
    assert c["gcs_heartbeats"] == 1


def test_mavproxy_arms_a_signed_px4_and_reads_a_parameter_only_with_its_key(tmp_path):
    """GIVEN the px4 personality with --signing-key FILE (FILE: PASSPHRASE) and MAVProxy on its port
    WHEN MAVProxy without the key types `arm throttle` and `param fetch MPC_THR_HOVER`; then
    `signing setup PASSPHRASE` and the same two commands, then `disarm`
    THEN the first two get no answer (no ACK, no value) and the vehicle stays disarmed; after `signing setup`
    the arm is ACCEPTED and MAVProxy sees ARMED, it prints MPC_THR_HOVER = 0.41, the disarm is ACCEPTED;
    the vehicle counted MAVProxy's unsigned traffic."""
    from test_mavproxy import _Console, _mavproxy
    from test_mavproxy_signing import _no_line_with

    port = free_udp_port()
    sim = start_sim_vehicle(CONFIG, port=port, lockstep=False, log_dir=tmp_path / "vehicle",
                            extra_args=("--signing-key", str(key_file(tmp_path))))
    mp = _mavproxy(tmp_path, port, "--cmd=set param_ftp 0", interactive=True)
    con = _Console(mp)
    try:
        con.expect("Detected vehicle 1:1", 20)          # MAVProxy without a key reads signed frames
        con.send("arm throttle")
        _no_line_with(con, "COMPONENT_ARM_DISARM", 3.0)
        con.send("param fetch MPC_THR_HOVER")
        _no_line_with(con, "MPC_THR_HOVER =", 3.0)
        assert "Armed by external command" not in read_text(tmp_path / "vehicle" / "vehicle.log")
        con.send(f"signing setup {PASSPHRASE}")
        con.expect("Sent secret_key")
        con.send("arm throttle")
        con.expect("COMPONENT_ARM_DISARM: ACCEPTED")
        con.expect("ARMED")
        con.send("param fetch MPC_THR_HOVER")
        line = con.expect("MPC_THR_HOVER =")
        assert float(line.split("=")[1]) == pytest.approx(0.41, abs=1e-6)
        con.send("disarm")
        con.expect("COMPONENT_ARM_DISARM: ACCEPTED")
        con.expect("DISARMED")
    finally:
        mp.kill()
        mp.wait(10)
        assert stop_process(sim) == 0, read_text(sim.stderr_path)
    c = _counters(tmp_path / "vehicle")
    print(f"\nsigned px4 with MAVProxy: commands_accepted {c['commands_accepted']}, unsigned {c['unsigned']}, "
          f"bad_signature {c['bad_signature']}, replayed {c['replayed']}")
    assert c["commands_accepted"] == 2 and c["unsigned"] >= 2
    assert read_text(tmp_path / "vehicle" / "vehicle.log").count("Armed by external command") == 1
