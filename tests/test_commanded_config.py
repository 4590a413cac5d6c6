"""The service's knowledge of a vehicle that reports commanded outputs: the `[airframe]` keys
(actuator_feedback, thrust_curve, motor_lag, thrust_voltage_v), what `experiment --vehicle-config`
reads of a realistic vehicle file, and the battery voltage the telemetry assembler takes from SYS_STATUS."""
from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from gcs_estimator.config.service import ConfigError, load_service_config, parse_service_config
from gcs_estimator.config.vehicle_file import read_vehicle_file
from gcs_estimator.link import telemetry as tm

ROOT = Path(__file__).resolve().parents[1]
SERVICE = ROOT / "configs" / "service.toml"


def _service(**airframe):
    with SERVICE.open("rb") as f:
        data = tomllib.load(f)
    data["airframe"].update(airframe)
    return parse_service_config(data, "svc.toml")


def test_defaults_are_the_contract():
    """GIVEN configs/service.toml THEN applied outputs, a linear curve, no battery compensation."""
    af = load_service_config(SERVICE).airframe
    assert (af.actuator_feedback, af.thrust_curve, af.motor_lag, af.thrust_voltage_v) == \
        ("applied", (0.0, 1.0, 0.0), "identified", 0.0)


def test_commanded_keys_parse_and_bad_values_are_one_line_errors():
    af = _service(actuator_feedback="commanded", thrust_curve=[0.0, 0.35, 0.65], motor_lag="given",
                  thrust_voltage_v=16.8).airframe
    assert af.actuator_feedback == "commanded" and af.thrust_curve == (0.0, 0.35, 0.65) and af.motor_lag == "given"
    for key, value, words in (("actuator_feedback", "measured", "actuator_feedback"),
                              ("thrust_curve", [0.0, 0.5, 0.4], "c0 + c1 + c2 = 0.9, must be 1"),
                              ("thrust_curve", [0.0, -0.2, 1.2], "must not decrease"),
                              ("motor_lag", "guessed", "motor_lag"),
                              ("thrust_voltage_v", -1.0, "thrust_voltage_v")):
        with pytest.raises(ConfigError) as e:
            _service(**{key: value})
        msg = str(e.value)
        assert "\n" not in msg and "svc.toml" in msg and words in msg, msg


@pytest.mark.parametrize("name, feedback, curve, volts", [
    ("vehicle.toml", "applied", (0.0, 1.0, 0.0), 0.0),
    ("vehicles/px4_450.toml", "commanded", (0.00826446, 0.16528926, 0.82644628), 12.6),
    ("vehicles/ardupilot_250.toml", "commanded", (0.0, 0.35, 0.65), 16.8)])
def test_a_vehicle_file_tells_its_motor_model_and_battery(name, feedback, curve, volts):
    """GIVEN a vehicle file WHEN `experiment --vehicle-config` reads it THEN the service is told the thrust
    curve of an enabled [actuators], its output_status, cells × cell_full_v of an enabled [battery] — and
    still never the mass or the inertia."""
    af = read_vehicle_file(ROOT / "configs" / name).airframe
    assert af.actuator_feedback == feedback and af.thrust_curve == curve
    assert af.thrust_voltage_v == pytest.approx(volts)
    assert not any(hasattr(af, k) for k in ("mass_kg", "inertia_kg_m2"))


def _sys_status(mv: int):
    return mavlink2.MAVLink_sys_status_message(0, 0, 0, 0, mv, -1, -1, 0, 0, 0, 0, 0, 0)


def _step(asm: tm.TelemetryAssembler, t_us: int) -> int:
    asm.on_values(tm.MSG_ID_ATTITUDE, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    asm.on_values(tm.MSG_ID_LOCAL_POSITION_NED, (0.0, 0.0, -1.0, 0.0, 0.0, 0.0))
    asm.on_values(tm.MSG_ID_ACTUATOR_OUTPUT_STATUS, (0.5, 0.5, 0.5, 0.5))
    return asm.on_values(tm.MSG_ID_HIGHRES_IMU, (t_us, 0.0, 0.0, 0.0, 0.0, 0.0, -9.8))


def test_the_battery_voltage_is_held_from_sys_status_into_every_sample():
    """GIVEN SYS_STATUS once a second (as the vehicle sends it, before a step's parts) THEN each accepted
    sample carries the last voltage heard (V), 0 before any and while it says "unknown" (UINT16_MAX)."""
    asm = tm.TelemetryAssembler()
    asm.on_message(_sys_status(0xFFFF))
    assert _step(asm, 1_000_000) == tm.ACCEPTED and asm.sample[tm.BATTERY_V] == 0.0
    asm.on_message(_sys_status(12_290))
    for k in range(1, 4):
        assert _step(asm, 1_000_000 + 4000 * k) == tm.ACCEPTED
        assert asm.sample[tm.BATTERY_V] == pytest.approx(12.29)
    asm.on_message(_sys_status(0xFFFF))
    assert _step(asm, 1_020_000) == tm.ACCEPTED and asm.sample[tm.BATTERY_V] == pytest.approx(12.29)
