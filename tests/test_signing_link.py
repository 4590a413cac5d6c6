"""MAVLink 2 signing end to end: a signed sim-vehicle against forged, replayed and unsigned commands, the
service refusing a vehicle whose signing does not match its own, a signed experiment flying the same flight
as the unsigned one, and no key in any output.

Every test starts the processes it needs on loopback and stops them.
"""
from __future__ import annotations

import base64
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as m2  # noqa: E402

from gcs_estimator.link.mavlink import SIGNING_MISMATCH  # noqa: E402
from gcs_estimator.runtime.experiment import prepare, read_truth  # noqa: E402
from mavsign.signing import BAD_SIGNATURE, UNSIGNED, Signing, key_from_passphrase  # noqa: E402
from gcs_estimator.runtime.service import Service  # noqa: E402
from simlab.processes import REPO_ROOT, free_udp_port, read_text, start_sim_vehicle, stop_process  # noqa: E402
from simlab.flights import short_experiment  # noqa: E402

CONFIG = REPO_ROOT / "configs" / "vehicle.toml"
PASSPHRASE = "tr0ub4dor&3-signing-test"
KEY = key_from_passphrase(PASSPHRASE)
OTHER_KEY = key_from_passphrase("not the vehicle's passphrase")
ARM = m2.MAV_CMD_COMPONENT_ARM_DISARM
pytestmark = pytest.mark.timeout(120)


def key_file(tmp_path: Path, passphrase: str = PASSPHRASE, name: str = "signing.key") -> Path:
    d = tmp_path / "keys"            # never inside an output directory
    d.mkdir(exist_ok=True)
    p = d / name
    p.write_text(passphrase + "\n", encoding="utf-8")
    return p


class SignedGcs:
    """A raw-socket ground station (255/190) that verifies everything it hears with ``key`` and can send
    frames signed with any key, unsigned, or replayed byte for byte."""

    def __init__(self, port: int, key: bytes) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.signing = Signing(key)
        self.mav = m2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = m2.MAVLink(None)
        self.rx.robust_parsing = True
        self.peer = None
        self.rejects: list = []          # vehicle frames that did not verify with our key
        self.frames_heard = 0
        self.last_imu = -1               # time_usec of the newest HIGHRES_IMU
        self.acks: list = []
        self.armed: bool | None = None

    def frame(self, msg) -> bytes:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return buf

    def send(self, data: bytes) -> bytes:
        self.sock.sendto(data, self.peer)
        return data

    def signed(self, msg, key: bytes | None = None) -> bytes:
        s = self.signing if key is None else Signing(key)
        return s.sign(self.frame(msg))

    def poll(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0.0:
            self.sock.settimeout(left)
            try:
                data, self.peer = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            kept, rejects = self.signing.verify_datagram(data)
            self.rejects += rejects
            for m in self.rx.parse_buffer(kept) or ():
                self.frames_heard += 1
                t = m.get_type()
                if t == "HIGHRES_IMU":
                    self.last_imu = max(self.last_imu, m.time_usec)
                elif t == "COMMAND_ACK":
                    self.acks.append(m)
                elif t == "HEARTBEAT":
                    self.armed = bool(m.base_mode & m2.MAV_MODE_FLAG_SAFETY_ARMED)

    def wait_step_after(self, t_us: int, timeout_s: float = 2.0) -> int:
        deadline = time.monotonic() + timeout_s
        while self.last_imu <= t_us and time.monotonic() < deadline:
            self.poll(0.001)
        assert self.last_imu > t_us, f"no step after {t_us}"
        return self.last_imu

    def arm_msg(self, arm: bool):
        return self.mav.command_long_encode(1, 1, ARM, 0, 1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)

    def actuator_msg(self, t_us: int, u: float):
        return self.mav.set_actuator_control_target_encode(t_us, 0, 1, 1, [u] * 4 + [0.0] * 4)

    def close(self) -> None:
        self.sock.close()


def assert_no_secret(paths, passphrase: str, texts=()) -> int:
    """No file of ``paths`` (folders: every file in them) nor text of ``texts`` holds the passphrase or its key
    (raw, hex, base64). Returns how many files were read."""
    key = key_from_passphrase(passphrase)
    secrets = [passphrase.encode(), key, key.hex().encode(), key.hex().upper().encode(),
               base64.b64encode(key), base64.b64encode(key).rstrip(b"=")]
    files = [f for p in map(Path, paths) for f in ([p] if p.is_file() else p.rglob("*")) if f.is_file()]
    for f in files:
        data = f.read_bytes()
        assert all(sec not in data for sec in secrets), f"{f} holds the key or passphrase"
    for t in texts:
        assert all(sec not in t.encode() for sec in secrets), "an output stream holds the key or passphrase"
    return len(files)


def _counters(log_dir: Path) -> dict:
    return json.loads((log_dir / "truth.json").read_text())["run"]["link_counters"]


def test_signed_vehicle_rejects_unsigned_forged_and_replayed_commands(tmp_path):
    """GIVEN a lockstep sim-vehicle started with --signing-key and a ground station holding the same key
    WHEN, before arming, it sends an unsigned and a forged ARM; then a signed ARM; then for each of 200 steps
    an unsigned and a forged full-thrust command for the current step, a replay of the previous step's
    signed command and a copy of it with its timestamp raised (signature no longer matching), then the
    signed command; then a signed DISARM and a replay of the signed ARM
    THEN every frame the vehicle sends verifies with the key; only the signed ARM / DISARM are ACKed and
    the replayed ARM leaves the vehicle disarmed; the vehicle steps exactly on the 200 signed commands
    (none stale: no attack reached the lockstep logic); and its counters hold every attack, by kind:
    100 % rejected, each counted once."""
    n_steps = 200
    port = free_udp_port()
    kf = key_file(tmp_path)
    sim = start_sim_vehicle(CONFIG, port=port, lockstep=True, log_dir=tmp_path / "vehicle",
                            extra_args=("--signing-key", str(kf)))
    gcs = SignedGcs(port, KEY)
    try:
        gcs.wait_step_after(-1, 15.0)
        assert gcs.armed is False
        # not armed by an unsigned or a forged ARM
        gcs.send(gcs.frame(gcs.arm_msg(True)))
        gcs.send(gcs.signed(gcs.arm_msg(True), OTHER_KEY))
        gcs.poll(0.6)                        # the vehicle re-sends its pending step (+ HEARTBEAT) every 0.25 s
        assert gcs.acks == [] and gcs.armed is False
        arm_frame = gcs.send(gcs.signed(gcs.arm_msg(True)))
        gcs.poll(0.3)
        assert [(a.command, a.result) for a in gcs.acks] == [(ARM, m2.MAV_RESULT_ACCEPTED)]

        t = gcs.last_imu
        prev = None
        for _ in range(n_steps):
            gcs.send(gcs.frame(gcs.actuator_msg(t, 1.0)))                   # unsigned
            gcs.send(gcs.signed(gcs.actuator_msg(t, 1.0), OTHER_KEY))       # forged
            if prev is not None:
                gcs.send(prev)                                              # replayed
                bumped = bytearray(prev)
                bumped[-12:-6] = (int.from_bytes(prev[-12:-6], "little") + 10_000_000).to_bytes(6, "little")
                gcs.send(bytes(bumped))                                     # replayed, timestamp raised
            prev = gcs.send(gcs.signed(gcs.actuator_msg(t, 0.3)))
            t = gcs.wait_step_after(t)
        gcs.acks.clear()
        gcs.send(gcs.signed(gcs.arm_msg(False)))
        gcs.poll(0.3)
        assert [(a.command, a.result) for a in gcs.acks] == [(ARM, m2.MAV_RESULT_ACCEPTED)]
        gcs.send(arm_frame)                                                 # replayed ARM
        gcs.poll(0.6)
        assert len(gcs.acks) == 1 and gcs.armed is False
    finally:
        gcs.close()
        assert stop_process(sim) == 0
    assert gcs.rejects == [] and gcs.frames_heard > 4 * n_steps     # all telemetry signed with the key
    c = _counters(tmp_path / "vehicle")
    print(f"\nsigned vehicle: {c['actuator_accepted']} signed commands accepted; rejected "
          f"unsigned {c['unsigned']}, bad_signature {c['bad_signature']}, replayed {c['replayed']}")
    assert c["actuator_accepted"] == n_steps and c["actuator_stale"] == 0
    assert c["commands_accepted"] == 2 and c["commands_denied"] == c["commands_unsupported"] == 0
    assert c["unsigned"] == n_steps + 1                     # + the unsigned ARM
    assert c["bad_signature"] == n_steps + (n_steps - 1) + 1   # forged + raised timestamps + the forged ARM
    assert c["replayed"] == (n_steps - 1) + 1               # + the replayed ARM
    assert c["bad_data"] == c["truncated"] == c["misaddressed"] == 0
    assert c["rx_messages"] == (c["actuator_accepted"] + c["commands_accepted"] + c["unsigned"]
                                + c["bad_signature"] + c["replayed"])
    log = read_text(tmp_path / "vehicle" / "vehicle.log")
    assert "MAVLink 2 signing on" in log and log.count("armed at") == 2       # armed once, disarmed once


def _refused(tmp_path: Path, vehicle_key: Path | None, service_key: bytes | None):
    out = tmp_path / "out"
    exp, svc, veh_path, _ = prepare(short_experiment(tmp_path, "pitch_inertia"), CONFIG, None, None, None, out)
    service = Service(exp, svc, out, progress=None, connect_timeout_s=20.0,
                      signing=None if service_key is None else Signing(service_key))
    extra = () if vehicle_key is None else ("--signing-key", str(vehicle_key))
    sim = start_sim_vehicle(veh_path, port=service.local_address[1], lockstep=True, log_dir=out / "vehicle",
                            extra_args=extra)
    try:
        t0 = time.monotonic()
        summary = service.run()
        wall = time.monotonic() - t0
    finally:
        if service.link.status.value != "closed":
            service.link.close(disarm=False)
        stop_process(sim)
    return summary, out, wall


@pytest.mark.parametrize("case", ["vehicle unsigned", "other key", "service unsigned"])
def test_service_refuses_a_vehicle_whose_signing_does_not_match(tmp_path, case):
    """GIVEN the service and a lockstep vehicle whose signing differs (the service has a key and the vehicle
    none; both have keys, different; the vehicle has a key and the service none)
    WHEN the service runs an experiment
    THEN it ends at once with status error and one line naming the mismatch, written to run.log, and never
    arms the vehicle (the vehicle accepted no command)."""
    vehicle_key = {"vehicle unsigned": None, "other key": key_file(tmp_path), "service unsigned": key_file(tmp_path)}
    service_key = {"vehicle unsigned": KEY, "other key": OTHER_KEY, "service unsigned": None}
    reason = {"vehicle unsigned": UNSIGNED, "other key": BAD_SIGNATURE, "service unsigned": "signed"}
    summary, out, wall = _refused(tmp_path, vehicle_key[case], service_key[case])
    assert summary.status == "error"
    assert summary.reason == f"SigningError: {SIGNING_MISMATCH[reason[case]]}"
    assert wall < 10.0, wall                                   # at the first datagram, not after a timeout
    assert SIGNING_MISMATCH[reason[case]] in read_text(out / "run.log")
    c = _counters(out / "vehicle")
    assert c["commands_accepted"] == 0 and c["actuator_accepted"] == 0
    assert "armed at" not in read_text(out / "vehicle" / "vehicle.log")
    e = json.loads((out / "estimates.json").read_text())
    assert e["status"] == "error"


def test_gcs_estimator_run_refusal_is_one_line_and_exit_1(tmp_path):
    """`gcs-estimator run --signing-key FILE` against an unsigned vehicle: exit 1, the mismatch on one line."""
    port = free_udp_port()
    exp_file = short_experiment(tmp_path, "pitch_inertia")
    sim = start_sim_vehicle(CONFIG, port=port, lockstep=True, log_dir=tmp_path / "vehicle")
    try:
        r = subprocess.run([str(Path(sys.executable).with_name("gcs-estimator")), "run", "--connect",
                            f"udpin:127.0.0.1:{port}", "--experiment", str(exp_file), "--out", str(tmp_path / "out"),
                            "--signing-key", str(key_file(tmp_path))],
                           cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    finally:
        stop_process(sim)
    assert r.returncode == 1, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if "signing mismatch" in ln]
    assert len(lines) == 1 and SIGNING_MISMATCH[UNSIGNED] in lines[0], r.stdout


def _service_config(tmp_path: Path, key_file_value: str) -> Path:
    """configs/service.toml with [link] signing_key_file = key_file_value, written beside tmp_path/keys/."""
    p = tmp_path / "service.toml"
    p.write_text((REPO_ROOT / "configs" / "service.toml").read_text().replace(
        "[link]\n", f'[link]\nsigning_key_file = "{key_file_value}"\n'))
    return p


def _run(tmp_path: Path, port: int, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(Path(sys.executable).with_name("gcs-estimator")), "run", "--connect",
                           f"udpin:127.0.0.1:{port}", "--experiment", str(short_experiment(tmp_path, "pitch_inertia")),
                           "--out", str(tmp_path / "out"), *extra],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("case", ["config key", "option wins"])
def test_run_signs_with_the_service_configs_key_unless_the_option_names_one(tmp_path, case):
    """GIVEN an unsigned vehicle and a service config whose [link] signing_key_file is a relative path (to the
    config's folder): the good key file, or a bad one (two lines) while --signing-key names the good one
    WHEN `gcs-estimator run --service-config S` flies it
    THEN the service signs (it refuses the unsigned vehicle with the one mismatch line, exit 1): from the
    config's key, or from the option's, the config's bad file never read."""
    key_file(tmp_path)
    bad = tmp_path / "keys" / "bad.key"
    bad.write_text("one\ntwo\n")
    svc = _service_config(tmp_path, "keys/signing.key" if case == "config key" else "keys/bad.key")
    extra = ("--signing-key", str(key_file(tmp_path))) if case == "option wins" else ()
    port = free_udp_port()
    sim = start_sim_vehicle(CONFIG, port=port, lockstep=True, log_dir=tmp_path / "vehicle")
    try:
        r = _run(tmp_path, port, "--service-config", str(svc), *extra)
    finally:
        stop_process(sim)
    assert r.returncode == 1, r.stdout + r.stderr
    lines = [ln for ln in r.stdout.splitlines() if "signing mismatch" in ln]
    assert len(lines) == 1 and SIGNING_MISMATCH[UNSIGNED] in lines[0], r.stdout
    assert PASSPHRASE not in r.stdout + r.stderr


def test_a_bad_key_file_in_the_service_config_is_one_line_naming_the_key_exit_2(tmp_path):
    bad = tmp_path / "keys" / "bad.key"
    bad.parent.mkdir()
    bad.write_text(f"{PASSPHRASE}\nsecond\n")
    r = _run(tmp_path, free_udp_port(), "--service-config", str(_service_config(tmp_path, "keys/bad.key")))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "[link] signing_key_file" in r.stderr and "2 non-empty lines" in r.stderr
    assert str(bad) in r.stderr and PASSPHRASE not in r.stderr + r.stdout


def test_experiment_takes_the_key_from_the_service_config(tmp_path):
    """GIVEN a service config naming the key file ([link] signing_key_file), no --signing-key
    WHEN `gcs-estimator experiment` flies the shortened pitch_inertia
    THEN the vehicle was started signed with the same key (truth.json signing) and the flight completes with
    nothing rejected on either side."""
    key_file(tmp_path)
    svc = _service_config(tmp_path, "keys/signing.key")
    r = _experiment(tmp_path, short_experiment(tmp_path, "pitch_inertia"), tmp_path / "out",
                    "--service-config", str(svc))
    assert assert_no_secret([tmp_path / "out"], PASSPHRASE, (r.stdout, r.stderr)) > 10
    e = json.loads((tmp_path / "out" / "estimates.json").read_text())
    assert e["status"] == "completed" and e["link"]["rejected"]["accepted"] > 2000
    assert e["link"]["rx_unsigned"] == e["link"]["rx_bad_signature"] == e["link"]["rx_signed"] == 0
    assert json.loads((tmp_path / "out" / "vehicle" / "truth.json").read_text())["signing"] is True
    c = _counters(tmp_path / "out" / "vehicle")
    assert c["unsigned"] == c["bad_signature"] == c["replayed"] == 0 and c["actuator_accepted"] > 2000


@pytest.mark.parametrize("prog", ["sim-vehicle", "gcs-estimator"])
def test_bad_key_file_is_one_line_exit_2(tmp_path, prog):
    bad = tmp_path / "two_lines.key"
    bad.write_text(f"{PASSPHRASE}\nsecond\n")
    exe = str(Path(sys.executable).with_name(prog))
    args = ([exe, "--config", str(CONFIG), "--signing-key", str(bad)] if prog == "sim-vehicle" else
            [exe, "experiment", "pitch_inertia", "--out", str(tmp_path / "out"), "--signing-key", str(bad)])
    r = subprocess.run(args, cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "--signing-key" in r.stderr and "2 non-empty lines" in r.stderr
    assert PASSPHRASE not in r.stderr + r.stdout


def _experiment(tmp_path: Path, exp_file: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    r = subprocess.run([str(Path(sys.executable).with_name("gcs-estimator")), "experiment", str(exp_file),
                        "--out", str(out), *extra], cwd=REPO_ROOT, capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def test_signed_experiment_flies_the_unsigned_flight_and_leaks_no_key(tmp_path):
    """GIVEN the shortened pitch_inertia experiment
    WHEN `gcs-estimator experiment` flies it unsigned and then with --signing-key (service and vehicle signed)
    THEN the signed run completes with Iyy valid and within 2 % of the truth, with the very estimates of the
    unsigned run (lockstep: the same flight), no frame rejected on either side; and no output file of the
    signed run (the vehicle's included), nor its stdout / stderr, holds the passphrase or the key (raw,
    hex, base64)."""
    exp_file = short_experiment(tmp_path, "pitch_inertia")
    plain = _experiment(tmp_path, exp_file, tmp_path / "unsigned")
    signed = _experiment(tmp_path, exp_file, tmp_path / "signed", "--signing-key", str(key_file(tmp_path)))
    e0 = json.loads((tmp_path / "unsigned" / "estimates.json").read_text())
    e1 = json.loads((tmp_path / "signed" / "estimates.json").read_text())
    truth = read_truth(tmp_path / "signed" / "vehicle" / "truth.json")
    print(f"\nsigned Iyy {e1['inertia_kg_m2'][1]:.6f}, unsigned {e0['inertia_kg_m2'][1]:.6f}, "
          f"truth {truth['inertia_kg_m2'][1]:.6f}")
    assert e1["status"] == "completed" and e1["valid"]["inertia_kg_m2"][1] is True
    assert abs(e1["inertia_kg_m2"][1] / truth["inertia_kg_m2"][1] - 1) < 0.02
    assert e1["inertia_kg_m2"] == e0["inertia_kg_m2"] and e1["valid"] == e0["valid"]
    link = e1["link"]
    assert link["rx_unsigned"] == link["rx_bad_signature"] == link["rx_replayed"] == link["rx_signed"] == 0
    assert link["rejected"]["accepted"] > 2000
    c = _counters(tmp_path / "signed" / "vehicle")
    assert c["unsigned"] == c["bad_signature"] == c["replayed"] == c["bad_data"] == 0
    assert json.loads((tmp_path / "signed" / "vehicle" / "truth.json").read_text())["signing"] is True
    # no key anywhere
    files = [p for p in (tmp_path / "signed").rglob("*") if p.is_file()]
    assert any(p.suffix == ".tlog" for p in files) and any(p.suffix == ".rrd" for p in files)
    assert assert_no_secret([tmp_path / "signed"], PASSPHRASE, (signed.stdout, signed.stderr)) > 10
