"""GIVEN the simulator's realistic px4_450 (configs/vehicles/px4_450.toml: asymmetric rotor-speed lag, battery
sag, inflow, rotor drag, CoM offset, stamp jitter, and its [esc_telemetry]: each rotor's speed sampled at 25 Hz
with 50 rpm of noise) flown by the px4 personality through its SystemID chirps on roll, pitch and yaw rate,
with ``gcs-estimator listen`` and the airframe with the rotor-speed motor model
(configs/airframes/sim-px4-450-rpm.toml: geometry, thrust = k·ω² with k given; no thrust curve, no voltage)
WHEN listen only listens THEN it asks for RAW_RPM, reads the rotor speed (stamped when heard) and every figure
is within issue 10's listen floors and valid: Ixx, Iyy 3 %, Izz 5 %, the mass 1 % (k given); and ``identify``
over listen's own tlog gives the same inertia, and k within 2 % given the mass.
The ardupilot_250 the same through ESC_TELEMETRY_1_TO_4 (configs/airframes/sim-ardupilot-250-rpm.toml).
Without rotor speed in the log (the tlog of a vehicle without [esc_telemetry]) identify says so in one line.
"""
from __future__ import annotations

import json
import re
import signal
import subprocess
from pathlib import Path

import pytest

from simlab.pilot import flight
from simlab.processes import REPO_ROOT, free_udp_port, read_text, stop_process, wait_for
from simlab.realistic import REALISTIC, personality_config
from sim_vehicle.config import load_vehicle_config
from test_listen_realistic import READY, SPEEDUP, gcs_estimator, identify, rel

RPM_AIRFRAMES = {"px4_450": "configs/airframes/sim-px4-450-rpm.toml",
                 "ardupilot_250": "configs/airframes/sim-ardupilot-250-rpm.toml"}
ROTOR_MSG = {"px4_450": "RAW_RPM", "ardupilot_250": "ESC_TELEMETRY_1_TO_4"}
FLOORS = (0.03, 0.03, 0.05)
# longer, larger chirps than the curve model's test (12 s, 40): the rotor speed carries the ESC telemetry's noise
# (50 rpm at 25 Hz, ~1.3 % of the hover thrust per sample), which the commanded outputs do not; with 12 s at 40
# the roll inertia came out +1.9 % with 2σ = 3.5 % (not valid: 2 % is the validity rule)
CHIRP_S, CHIRP_MAGNITUDE = 24.0, 50.0


def listen_flight(tmp_path: Path, name: str, airframe: Path, config: Path) -> tuple[dict, str]:
    """listen on ``config`` flown through its chirps; (estimates.json, listen's output)."""
    spec = REALISTIC[name]
    port = free_udp_port()
    out = tmp_path / "listen"
    log = tmp_path / "listen.stdout"
    with open(log, "wb") as f:
        ls = subprocess.Popen([*gcs_estimator(), "listen", "--connect", f"udpin:127.0.0.1:{port}", "--airframe",
                               str(airframe), "--out", str(out), "--imu-rate-hz", spec.imu_hz], cwd=REPO_ROOT,
                              stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        with flight(tmp_path / "sim", config, port, SPEEDUP, kind=spec.kind) as fl:
            assert wait_for(lambda: READY in read_text(log) or ls.poll() is not None, 60), read_text(log)
            fl.pilot.take_off(5.0)
            for axis in (7, 8, 9):                                  # SID_AXIS: roll, pitch, yaw rate
                fl.pilot.chirp(axis, magnitude=CHIRP_MAGNITUDE, seconds=CHIRP_S)
            fl.pilot.hover(1.0)
            ls.send_signal(signal.SIGINT)
            rc = ls.wait(120)
    finally:
        stop_process(ls)
    text = read_text(log)
    assert rc == 0, text[-3000:]
    return json.loads((out / "estimates.json").read_text()), text


def _figures(ident: dict, truth) -> str:
    return " ".join(f"{100 * (ident['inertia_kg_m2'][j]['value'] / truth.inertia_kg_m2[j] - 1):+.2f}%"
                    for j in range(3)) + f" m {100 * (ident['mass_kg']['value'] / truth.mass_kg - 1):+.2f}%"


@pytest.mark.parametrize("name", ["px4_450", "ardupilot_250"])
def test_listen_reads_rotor_speed_within_the_floors(tmp_path, name):
    config = personality_config(name, tmp_path)
    airframe = REPO_ROOT / RPM_AIRFRAMES[name]
    doc, text = listen_flight(tmp_path, name, airframe, config)
    v = load_vehicle_config(config).vehicle
    ident = doc["identified"]
    print(f"\n{name} listen (k given): {_figures(ident, v)}")
    assert doc["stream_requests"][ROTOR_MSG[name]] == "accepted", doc["stream_requests"]
    assert doc["rates_hz"][ROTOR_MSG[name]] > 15.0, doc["rates_hz"]      # one row per ESC sample (25 Hz)
    assert any(n.startswith(f"rpm motor model ({ROTOR_MSG[name]})") for n in doc["notes"]), doc["notes"]
    for j, floor in enumerate(FLOORS):
        e = ident["inertia_kg_m2"][j]
        assert e["valid"] and rel(e["value"], v.inertia_kg_m2[j]) < floor, (j, e)
    assert ident["mass_kg"]["valid"] and rel(ident["mass_kg"]["value"], v.mass_kg) < 0.01, ident["mass_kg"]
    assert doc["messages_lost"] == 0
    # the same from listen's own tlog, and k given the mass instead
    tlog = tmp_path / "listen" / "telemetry.tlog"
    same = identify(tlog, airframe, tmp_path / "id")["identified"]
    print(f"{name} identify over the tlog (k given): {_figures(same, v)}")
    for j, floor in enumerate(FLOORS):
        e = same["inertia_kg_m2"][j]
        assert e["valid"] and rel(e["value"], v.inertia_kg_m2[j]) < floor, (j, e)
    assert same["mass_kg"]["valid"] and rel(same["mass_kg"]["value"], v.mass_kg) < 0.01, same["mass_kg"]
    k_given = float(re.search(r"thrust_per_rpm2 = ([\d.e-]+)", airframe.read_text()).group(1))
    af_m = tmp_path / "mass_given.toml"
    af_m.write_text(re.sub(r"thrust_per_rpm2 = [\d.e-]+", "", airframe.read_text())
                    .replace("[motor]", f"mass_kg = {v.mass_kg}\n\n[motor]"))
    k = identify(tlog, af_m, tmp_path / "id-mass")["identified"]["thrust_per_rpm2"]
    print(f"{name} identify over the tlog (mass given): k {100 * (k['value'] / k_given - 1):+.2f}%")
    assert k["valid"] and rel(k["value"], k_given) < 0.02, k


def test_identify_without_rotor_speed_says_what_is_missing(tmp_path):
    """A tlog of the same vehicle with its ESC telemetry off: one line naming the rotor speed it lacks."""
    config = personality_config("px4_450", tmp_path)
    text = re.sub(r"(\[esc_telemetry\]\s*\nenabled = )true", r"\1false", config.read_text())
    assert text != config.read_text()
    config.write_text(text)
    airframe = REPO_ROOT / RPM_AIRFRAMES["px4_450"]
    port = free_udp_port()
    out = tmp_path / "listen"
    log = tmp_path / "listen.stdout"
    with open(log, "wb") as f:
        ls = subprocess.Popen([*gcs_estimator(), "listen", "--connect", f"udpin:127.0.0.1:{port}", "--airframe",
                               str(airframe), "--out", str(out), "--imu-rate-hz", "250"], cwd=REPO_ROOT,
                              stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        with flight(tmp_path / "sim", config, port, SPEEDUP, kind="px4") as fl:
            assert wait_for(lambda: READY in read_text(log) or ls.poll() is not None, 60), read_text(log)
            fl.pilot.take_off(3.0)
            ls.send_signal(signal.SIGINT)
            rc = ls.wait(60)
    finally:
        stop_process(ls)
    assert rc == 0, read_text(log)[-2000:]
    doc = json.loads((out / "estimates.json").read_text())
    assert doc["missing"] == ["no rotor speed heard (RAW_RPM or ESC_TELEMETRY_1_TO_4): cannot identify inertia, "
                              "mass, max thrust, motor time constant"], doc["missing"]
    r = identify(out / "telemetry.tlog", airframe, tmp_path / "id")
    assert len(r["missing"]) == 1 and r["missing"][0].startswith("no rotor speed in LOG (RAW_RPM"), r["missing"]
    assert not any(e["valid"] for e in r["identified"]["inertia_kg_m2"])
