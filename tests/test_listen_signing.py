"""`gcs-estimator listen` on a signed link: it identifies a signed px4 personality flying its SystemID chirp
with the key from the service config's ``[link] signing_key_file``, and refuses at once, with one line, a
vehicle whose signing does not match its own. Every test starts its processes on loopback and stops them.
"""
from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from gcs_estimator.link.link_signing import SIGNING_MISMATCH
from mavsign.signing import BAD_SIGNATURE, UNSIGNED
from simlab.pilot import flight
from simlab.processes import REPO_ROOT, free_udp_port, read_text, start_sim_vehicle, stop_process
from test_listen_e2e import VEHICLE, listen_text, rel, sent_by_listen, start_listen, truth, wait_ready
from test_signing_link import assert_no_secret

PASSPHRASE = "listen-signing-test-passphrase"
pytestmark = pytest.mark.timeout(240)


def _key_file(tmp_path: Path, passphrase: str = PASSPHRASE, name: str = "vehicle.key") -> Path:
    d = tmp_path / "keys"            # never inside an output directory
    d.mkdir(exist_ok=True)
    p = d / name
    p.write_text(passphrase + "\n", encoding="utf-8")
    return p


def _counters(log_dir: Path) -> dict:
    return json.loads((log_dir / "truth.json").read_text())["run"]["link_counters"]


def test_listen_with_the_config_key_identifies_a_signed_px4_flying_its_chirp(tmp_path):
    """GIVEN the px4 personality started with --signing-key FILE, its pilot signing with the same key, and
    `listen --service-config S` where S is configs/service.toml with `[link] signing_key_file =
    "keys/vehicle.key"` (relative to S's folder; no --signing-key)
    WHEN the pilot takes off and flies 12 s roll, pitch and yaw-rate chirps, and listen is stopped by SIGINT
    THEN listen's stream requests are all accepted (the vehicle obeyed listen's signed commands), the inertia
    is valid within listen's floors (3, 3, 5 %) and the mass within 1 %, nothing was lost, the vehicle dropped nothing as unsigned, forged or replayed; listen's stdout
    says signing is on; and no output of listen holds the passphrase or the key."""
    kf = _key_file(tmp_path)
    svc = tmp_path / "service.toml"                      # the shipped one, plus the key file
    svc.write_text((REPO_ROOT / "configs" / "service.toml").read_text().replace(
        "[link]\n", '[link]\nsigning_key_file = "keys/vehicle.key"\n'))
    port = free_udp_port()
    out = tmp_path / "listen"
    ls = start_listen(out, port, "--service-config", str(svc))
    try:
        with flight(tmp_path / "sim", VEHICLE, port, 4.0, signing_key_file=kf) as f:
            wait_ready(ls)
            f.pilot.take_off(5.0)
            for axis in (7, 8, 9):                          # SID_AXIS: roll, pitch, yaw rate
                f.pilot.chirp(axis, magnitude=40.0, seconds=12.0)
            f.pilot.hover(1.0)
            ls.send_signal(signal.SIGINT)
            rc = ls.wait(60)
    finally:
        stop_process(ls)
    text = listen_text(ls)
    assert rc == 0, text
    assert "MAVLink 2 signing on" in text
    doc = json.loads((out / "estimates.json").read_text())
    ident, tr = doc["identified"], truth(VEHICLE)
    inertia = [e["value"] for e in ident["inertia_kg_m2"]]
    print(f"\nsigned listen: inertia {inertia} (truth {list(tr['inertia'])}), mass {ident['mass_kg']['value']}, "
          f"{doc['messages_received']} messages, {doc['messages_lost']} lost")
    for j, floor in enumerate((0.03, 0.03, 0.05)):
        e = ident["inertia_kg_m2"][j]
        assert e["valid"] and rel(e["value"], tr["inertia"][j]) < floor, (j, e)
    assert ident["mass_kg"]["valid"] and rel(ident["mass_kg"]["value"], tr["mass"]) < 0.01
    assert doc["stream_requests"] and all(v == "accepted" for v in doc["stream_requests"].values())
    assert doc["messages_lost"] == 0 and doc["messages_received"] > 20000
    c = _counters(tmp_path / "sim")
    assert c["unsigned"] == c["bad_signature"] == c["replayed"] == 0 and c["commands_accepted"] > 5
    assert json.loads((tmp_path / "sim" / "truth.json").read_text())["signing"] is True
    assert {m.get_type() for m in sent_by_listen(out / "telemetry.tlog")} == {"HEARTBEAT", "COMMAND_LONG",
                                                                              "NAMED_VALUE_FLOAT"}
    assert assert_no_secret([out, ls.stdout_path, tmp_path / "sim"], PASSPHRASE) > 10


@pytest.mark.parametrize("case", ["listen unsigned", "other key", "vehicle unsigned"])
def test_listen_refuses_a_vehicle_whose_signing_does_not_match(tmp_path, case):
    """GIVEN a px4 personality sending to listen, their signing different (the vehicle signs, listen has no
    key; both have keys, different; listen has a key, the vehicle none)
    WHEN listen starts
    THEN it ends within seconds with exit 1 and one line naming the mismatch and the system, having sent the
    vehicle nothing it obeyed (no command accepted)."""
    vehicle_key = {"listen unsigned": _key_file(tmp_path), "other key": _key_file(tmp_path),
                   "vehicle unsigned": None}[case]
    listen_key = {"listen unsigned": None, "other key": _key_file(tmp_path, "another passphrase", "other.key"),
                  "vehicle unsigned": _key_file(tmp_path)}[case]
    reason = {"listen unsigned": "signed", "other key": BAD_SIGNATURE, "vehicle unsigned": UNSIGNED}[case]
    port = free_udp_port()
    out = tmp_path / "listen"
    ls = start_listen(out, port, *(() if listen_key is None else ("--signing-key", str(listen_key))))
    sim = start_sim_vehicle(VEHICLE, port=port, lockstep=False, log_dir=tmp_path / "sim",
                            extra_args=() if vehicle_key is None else ("--signing-key", str(vehicle_key)))
    try:
        t0 = time.monotonic()
        rc = ls.wait(40)
        wall = time.monotonic() - t0
    finally:
        stop_process(ls)
        assert stop_process(sim) == 0, read_text(sim.stderr_path)
    text = listen_text(ls)
    lines = [ln for ln in text.splitlines() if "signing mismatch" in ln]
    assert rc == 1, text
    assert len(lines) == 1 and f"SigningError: {SIGNING_MISMATCH[reason]} (system 1)" in lines[0], text
    assert wall < 15.0, wall                                   # at the first datagram, not the 30 s timeout
    assert _counters(tmp_path / "sim")["commands_accepted"] == 0
