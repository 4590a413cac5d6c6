"""``gcs-estimator identify`` with the rotor-speed motor model on the log formats that carry rotor speed besides
the tlog (tests/test_listen_rpm.py): an ArduPilot DataFlash log with ESC records (tests/dataflash_writer.py) and
a PX4 ULog with esc_status (tests/ulog_writer.py), both written from the synthetic multirotor of
tests/test_identification_rpm.py (sagging battery, 30 ms motor lag, ESC telemetry at 25 Hz with 50 rpm of noise).
Asserted: the inertia within issue 10's listen floors (3 %, 3 %, 5 %) and the mass within 1 % given k, valid;
k within 2 % given the mass; the rotor speed named in the log topics; without the ESC records, one line naming
what is missing.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcs_estimator.cli import main as cli_main
from simlab.synthetic_flight import EscTelemetry, SagBattery, Vehicle, simulate

V = Vehicle(battery=SagBattery())
ESC = EscTelemetry(rate_hz=25.0, noise_rpm=50.0)
FLOORS = (0.03, 0.03, 0.05)
T0_S = 5.0                      # the log's clock starts after boot


@pytest.fixture(scope="module")
def flight():
    d = simulate(0, V, esc=ESC)
    idx = np.flatnonzero(np.diff(np.floor(d.t_s * ESC.rate_hz + 1e-9), prepend=-1.0) > 0)   # the ESC's samples
    return d, idx, d.rotor_rpm[idx]          # the spline passes through its samples: these are they


def _airframe(path: Path, command: str, k: float | None, mass: bool) -> Path:
    a = V.arm_m / np.sqrt(2.0)
    pwm = "pwm_min_us = 1000\npwm_max_us = 2000\n" if command == "pwm" else ""
    path.write_text(f"[airframe]\nrotor_positions_m = [[{a}, {a}], [{-a}, {-a}], [{a}, {-a}], [{-a}, {a}]]\n"
                    f"rotor_yaw_sign = [1, 1, -1, -1]\nyaw_moment_per_thrust_m = {V.yaw_moment_m}\n"
                    + (f"mass_kg = {V.mass_kg}\n" if mass else "")
                    + f'[motor]\ncommand = "{command}"\n{pwm}model = "rpm"\n'
                    + (f"thrust_per_rpm2 = {k!r}\n" if k is not None else ""))
    return path


def _identify(log: Path, af: Path, out: Path) -> dict:
    assert cli_main(["identify", str(log), "--airframe", str(af), "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "estimates.json").read_text())


def _check(tmp_path: Path, log: Path, command: str, source: str) -> None:
    k = ESC.k(V.max_thrust_n)
    doc = _identify(log, _airframe(tmp_path / "k.toml", command, k, False), tmp_path / "out-k")
    assert source in doc["log_topics"], doc["log_topics"]
    ident = doc["identified"]
    for j, floor in enumerate(FLOORS):
        e = ident["inertia_kg_m2"][j]
        assert e["valid"] and abs(e["value"] / V.inertia_kg_m2[j] - 1) < floor, (j, e)
    assert ident["mass_kg"]["valid"] and abs(ident["mass_kg"]["value"] / V.mass_kg - 1) < 0.01, ident["mass_kg"]
    m = _identify(log, _airframe(tmp_path / "m.toml", command, None, True), tmp_path / "out-m")["identified"]
    assert m["thrust_per_rpm2"]["valid"] and abs(m["thrust_per_rpm2"]["value"] / k - 1) < 0.02, m["thrust_per_rpm2"]
    print(f"\n{source}: I " + " ".join(f"{100 * (e['value'] / t - 1):+.2f}%" for e, t in
                                     zip(ident["inertia_kg_m2"], V.inertia_kg_m2))
          + f" m {100 * (ident['mass_kg']['value'] / V.mass_kg - 1):+.2f}%"
          + f" k {100 * (m['thrust_per_rpm2']['value'] / k - 1):+.2f}%")


def test_dataflash_esc_records_identified_with_the_rpm_model(tmp_path, flight):
    from dataflash_writer import write_flight

    d, idx, rpm = flight
    log = write_flight(tmp_path / "flight.bin", d.t_s + T0_S, d.gyro_rad_s, d.accel_m_s2, 1000.0 + 1000.0 * d.outputs,
                       esc=(idx, rpm))
    _check(tmp_path, log, "pwm", "ESC (25 Hz)")
    bare = write_flight(tmp_path / "bare.bin", d.t_s + T0_S, d.gyro_rad_s, d.accel_m_s2, 1000.0 + 1000.0 * d.outputs)
    doc = _identify(bare, _airframe(tmp_path / "k.toml", "pwm", 1e-7, False), tmp_path / "out-bare")
    assert len(doc["missing"]) == 1 and doc["missing"][0].startswith("no rotor speed in LOG (RAW_RPM, "
                                                                     "ESC_TELEMETRY_1_TO_4; ULog esc_status; "
                                                                     "DataFlash ESC): cannot identify"), doc["missing"]
    assert not any(doc["valid"]["inertia_kg_m2"])


def test_ulog_esc_status_identified_with_the_rpm_model(tmp_path, flight):
    from pyulog import ULog
    from ulog_writer import write_ulog

    d, idx, rpm = flight
    log = write_ulog(tmp_path / "flight.ulg", d.t_s + T0_S, d.gyro_rad_s, d.accel_m_s2, d.outputs, idx, rpm)
    esc = next(x.data for x in ULog(str(log), ["esc_status"]).data_list)       # the writer, read by pyulog
    assert esc["esc[2].esc_rpm"].size == idx.size and abs(esc["esc[2].esc_rpm"][7] - rpm[7, 2]) <= 0.5
    _check(tmp_path, log, "normalized", "esc_status (25 Hz)")
