"""GIVEN the simulator's realistic vehicles (configs/vehicles/px4_450.toml, ardupilot_250.toml: thrust curve,
asymmetric rotor-speed lag, ESC idle, battery sag, inflow, rotor drag, body drag, CoM offset, IMU bias walk,
50–100 µs stamp jitter) flown by their own autopilot personality (simlab/realistic.py) through their
SystemID chirps on roll, pitch and yaw rate, with ``gcs-estimator listen`` on another port of a fan-out and
the airframe their owner would write (configs/airframes/sim-px4-450.toml, sim-ardupilot-250.toml: geometry,
thrust curve, max thrust at the pack's full voltage) WHEN listen only listens THEN every figure is within
issue 10's listen-mode floors and valid: Ixx, Iyy 3 %, Izz 5 %, the mass 1 % (max thrust given), the max
thrust 2 % (mass given: ``identify`` over listen's own tlog), the motor time constant 15 % of the lag's
first-order equivalent (τ_up + τ_down)/2 (bench/bench_listen.py explains it).

Measured (bench/bench_listen.py, 3 seeds, 4x real time; docs/listen.md): px4_450 Ixx +0.28…+0.47 %, Iyy
+0.50…+0.65 %, Izz +0.21…+0.25 %, mass −0.60…0.00 %, max thrust 0.00…+0.60 %, τ −4.7…−5.0 %; ardupilot_250
+0.23…+0.44, +0.37…+0.49, +0.03…+0.08, −0.01…+0.58, −0.59…0.00, −2.0…−2.2 %.
Before the battery voltage entered the thrust the px4_450 gave +6.3, +6.5, +6.1, +4.6 % — all flagged valid;
the same tlog through the airframe without ``thrust_voltage_v`` must now say the scale is not known.
"""
from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from simlab.pilot import flight
from simlab.processes import REPO_ROOT, free_udp_port, read_text, stop_process, wait_for
from simlab.realistic import REALISTIC, personality_config
from sim_vehicle.config import load_vehicle_config

SPEEDUP = 4.0
READY = "EXTENDED_SYS_STATE at"


def gcs_estimator() -> list[str]:
    exe = Path(sys.executable).with_name("gcs-estimator")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "gcs_estimator.cli"]


def identify(tlog: Path, airframe: Path, out: Path) -> dict:
    r = subprocess.run([*gcs_estimator(), "identify", str(tlog), "--airframe", str(airframe), "--out", str(out),
                        "--quiet"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "estimates.json").read_text())


def rel(a: float, b: float) -> float:
    return abs(a / b - 1.0)


@pytest.mark.parametrize("name", ["px4_450", "ardupilot_250"])
def test_listen_on_a_realistic_vehicle_within_the_floors(tmp_path, name):
    spec = REALISTIC[name]
    config = personality_config(name, tmp_path)
    airframe = REPO_ROOT / spec.airframe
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
                fl.pilot.chirp(axis, magnitude=40.0, seconds=12.0)
            fl.pilot.hover(1.0)
            ls.send_signal(signal.SIGINT)
            rc = ls.wait(120)
    finally:
        stop_process(ls)
    text = read_text(log)
    assert rc == 0, text[-3000:]
    doc = json.loads((out / "estimates.json").read_text())
    cfg = load_vehicle_config(config)
    v, act = cfg.vehicle, cfg.realism.actuators
    ident = doc["identified"]
    for j, floor in enumerate((0.03, 0.03, 0.05)):
        e = ident["inertia_kg_m2"][j]
        assert e["valid"] and rel(e["value"], v.inertia_kg_m2[j]) < floor, (j, e)
    assert ident["mass_kg"]["valid"] and rel(ident["mass_kg"]["value"], v.mass_kg) < 0.01, ident["mass_kg"]
    tau = ident["motor_time_constant_s"]
    tau_eq = 0.5 * (act.spin_up_time_constant_s + act.spin_down_time_constant_s)
    assert tau["valid"] and rel(tau["value"], tau_eq) < 0.15, tau
    # the battery: SYS_STATUS asked for and heard, the thrust scaled by it
    assert doc["stream_requests"]["SYS_STATUS"] == "accepted" and doc["rates_hz"]["SYS_STATUS"] > 5.0
    bat = doc["diagnostics"]["battery"]
    assert bat["corrected"] and bat["source"] == "SYS_STATUS voltage_battery" and bat["thrust_factor"] < 0.99
    assert doc["messages_lost"] == 0
    # the mass given instead of the max thrust: identify over listen's own tlog gives the max thrust (at 12.6 V)
    af_m = tmp_path / "mass_given.toml"
    af_m.write_text(re.sub(r"max_thrust_per_motor_n = [\d.]+", f"mass_kg = {v.mass_kg}", airframe.read_text()))
    t_max = identify(out / "telemetry.tlog", af_m, tmp_path / "id-mass")["identified"]["max_thrust_per_motor_n"]
    assert t_max["valid"] and rel(t_max["value"], v.max_thrust_per_motor_n) < 0.02, t_max
    # the same tlog through an airframe that does not say at which voltage its max thrust holds: the sag is
    # not corrected and the figures the given max thrust scales are not valid — no confident wrong value
    af_n = tmp_path / "no_voltage.toml"
    af_n.write_text(re.sub(r"thrust_voltage_v = [\d.]+", "", airframe.read_text()))
    n = identify(out / "telemetry.tlog", af_n, tmp_path / "id-nov")["identified"]
    assert not n["mass_kg"]["valid"] and "thrust_voltage_v" in n["mass_kg"]["reason"]
    assert not any(e["valid"] for e in n["inertia_kg_m2"])
