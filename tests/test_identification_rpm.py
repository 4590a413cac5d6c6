"""The rpm motor model ([motor] model = "rpm", thrust = k·ω²): a synthetic flight with a sagging battery, a
30 ms motor lag and ESC telemetry at 25 Hz with 50 rpm of noise (px4_450's [esc_telemetry]), identified with the
rpm model and compared with the curve model on the same flight (both printed)."""

from __future__ import annotations

import dataclasses

import pytest

from confschema import ConfigError
from gcs_estimator.config.airframe import parse_airframe
from gcs_estimator.identification.pipeline import identify
from simlab.synthetic_flight import EscTelemetry, SagBattery, Vehicle, simulate

V = Vehicle(battery=SagBattery())
ESC = EscTelemetry(rate_hz=25.0, noise_rpm=50.0)
LISTEN_FLOORS = (0.03, 0.03, 0.05)


@pytest.fixture(scope="module")
def flight():
    return simulate(0, V, esc=ESC)


def rel(a, b):
    return abs(a / b - 1.0)


def _line(name, r):
    i = " ".join(f"{100 * (e.value / t - 1):+.2f}%{'' if e.valid else '(invalid)'}"
                 for e, t in zip(r.inertia_kg_m2, V.inertia_kg_m2))
    return f"{name:16s} I {i}  m {100 * (r.mass_kg.value / V.mass_kg - 1):+.2f}%"


def test_rpm_model_identifies_inertia_and_mass_given_k_and_k_given_the_mass(flight):
    k = ESC.k(V.max_thrust_n)
    r = identify(flight, V.rpm_airframe(k))
    for j, tol in enumerate(LISTEN_FLOORS):
        assert r.inertia_kg_m2[j].valid and rel(r.inertia_kg_m2[j].value, V.inertia_kg_m2[j]) < tol, r.inertia_kg_m2[j]
    assert r.mass_kg.valid and rel(r.mass_kg.value, V.mass_kg) < 0.01, r.mass_kg
    assert r.thrust_per_rpm2.source == "given" and not r.max_thrust_per_motor_n.valid
    assert any(n.startswith("rpm motor model (synthetic ESC)") for n in r.notes), r.notes
    assert r.diagnostics["battery"]["applied"]          # the rotor speed carries the battery: nothing corrected
    m = identify(flight, V.rpm_airframe(None, mass=True))
    assert m.thrust_per_rpm2.valid and rel(m.thrust_per_rpm2.value, k) < 0.02, m.thrust_per_rpm2
    for j, tol in enumerate(LISTEN_FLOORS):
        assert m.inertia_kg_m2[j].valid and rel(m.inertia_kg_m2[j].value, V.inertia_kg_m2[j]) < tol
    c = identify(flight, V.airframe(voltage=True))      # the same flight through the thrust curve, sag corrected
    print("\n" + _line("rpm (k given)", r) + "\n" + _line("rpm (m given)", m)
          + f"  k {100 * (m.thrust_per_rpm2.value / k - 1):+.2f}%\n" + _line("curve (+V, τ fit)", c)
          + f"  τ {1e3 * c.motor_time_constant_s.value:.1f} ms")
    assert c.inertia_kg_m2[0].valid and rel(c.inertia_kg_m2[0].value, V.inertia_kg_m2[0]) < 0.01


def test_rpm_model_without_rotor_speed_says_so(flight):
    r = identify(dataclasses.replace(flight, rotor_rpm=None, rotor_ok=None), V.rpm_airframe(1e-7))
    assert not r.inertia_kg_m2[0].valid and any("no rotor speed in LOG" in s for s in r.missing), r.missing


def test_a_late_stamp_biases_the_rpm_inertia_low():
    """Honest limit: ESC telemetry stamped 20 ms after it was measured (not modelled) reads the torque late and
    the inertia comes out several percent low."""
    d = simulate(0, V, esc=dataclasses.replace(ESC, stamp_delay_s=0.02), duration_s=30.0)
    r = identify(d, V.rpm_airframe(ESC.k(V.max_thrust_n)))
    assert r.inertia_kg_m2[0].value < 0.97 * V.inertia_kg_m2[0]


def test_airframe_rpm_keys_are_checked():
    base = {"airframe": {"rotor_positions_m": [[1, 1], [-1, -1], [1, -1], [-1, 1]], "rotor_yaw_sign": [1, 1, -1, -1],
                         "yaw_moment_per_thrust_m": 0.02}, "motor": {"command": "normalized", "model": "rpm"}}
    af = parse_airframe(base)
    assert af.motor.model == "rpm" and af.motor.thrust_curve is None
    bad = {**base, "motor": {**base["motor"], "thrust_curve": [0, 0.5, 0.5]}}
    with pytest.raises(ConfigError, match="model = 'rpm': thrust_curve"):
        parse_airframe(bad)
    with pytest.raises(ConfigError, match="missing key 'thrust_curve'"):
        parse_airframe({**base, "motor": {"command": "normalized"}})
    with pytest.raises(ConfigError, match="max_thrust_per_motor_n"):
        parse_airframe({**base, "airframe": {**base["airframe"], "max_thrust_per_motor_n": 7.0}})


def test_identify_reads_an_rpm_airframe(tmp_path, capsys):
    """The rpm airframe is no longer refused: an empty log fails on what it lacks (its IMU), not the airframe
    (rotor speed is read from logs and live: tests/test_listen_rpm.py, tests/test_identify_rpm_logs.py)."""
    from gcs_estimator.cli import main as cli_main
    import pathlib
    rpm = pathlib.Path(__file__).resolve().parents[1] / "configs" / "airframes" / "sim-px4-450-rpm.toml"
    log = tmp_path / "x.tlog"
    log.write_bytes(b"")
    assert cli_main(["identify", str(log), "--airframe", str(rpm), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no IMU" in err and "model" not in err, err
