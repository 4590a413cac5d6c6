"""End to end over UDP: `run`'s service against `sim-vehicle` flying the realistic PX4-like quad
(configs/vehicles/px4_450.toml: aerodynamics, IMU bias walk, timestamp jitter, a sagging battery, a thrust
curve, rotor lag 12.5 ms up / 25 ms down, `[autopilot] kind = "none"`), whose ACTUATOR_OUTPUT_STATUS carries
the *commanded* outputs (`[actuators] output_status = "commanded"`).

What the service is told comes from the vehicle file as `gcs-estimator experiment --vehicle-config` tells it
(gcs_estimator/config/vehicle_file.py): the geometry, the thrust curve, `actuator_feedback = "commanded"`,
the full-pack voltage; never the mass, the inertia or the motor lag's spin-down (it is told 12.5 ms and
identifies both; the mass identifier's motor model then takes the identified lags). The free_inertia experiment, shortened (excitation from 6 s, 20 s of it: ~30 s of wall
time here), must reach issue 10's active-mode floors: Ixx, Iyy within 1 %, Izz within 2 %, all valid; and
its telemetry log, replayed, gives the same estimates (SYS_STATUS's voltage goes through the same assembler).
"""
from __future__ import annotations

import json

import pytest

from gcs_estimator.cli import main as cli_main
from simlab.flights import fly, short_experiment
from simlab.processes import REPO_ROOT

PX4_450 = REPO_ROOT / "configs" / "vehicles" / "px4_450.toml"


@pytest.mark.timeout(180)
def test_free_inertia_on_the_px4_450_with_commanded_outputs_reaches_the_floors(tmp_path):
    summary, out, truth, code = fly(tmp_path, short_experiment(tmp_path, "free_inertia",
                                                               {"experiment.duration_s": 26.0}), PX4_450, seed=0)
    assert summary.status == "completed" and code == 0
    est = json.loads((out / "estimates.json").read_text())
    service = (out / "service.toml").read_text()
    assert 'actuator_feedback = "commanded"' in service and "thrust_voltage_v = 12.6" in service
    errors = [abs(e / t - 1.0) for e, t in zip(est["inertia_kg_m2"], truth["inertia_kg_m2"])]
    assert errors[0] < 0.01 and errors[1] < 0.01 and errors[2] < 0.02, errors
    assert est["valid"]["inertia_kg_m2"] == [True, True, True]
    motor = est["motor_response"]
    assert motor["actuator_feedback"] == "commanded"
    assert motor["tau_up_s"] == pytest.approx(0.0125, rel=0.15) and motor["tau_down_s"] == pytest.approx(0.025, rel=0.15)
    assert motor["mass_model_lag_s"] == [motor["tau_up_s"], motor["tau_down_s"]]   # the mass identifier's thrusts
    rep = tmp_path / "replay"
    assert cli_main(["replay", str(out / "telemetry.tlog"), "--experiment", str(out / "experiment.toml"),
                     "--out", str(rep), "--quiet"]) == 0
    again = json.loads((rep / "estimates.json").read_text())
    assert again["inertia_kg_m2"] == pytest.approx(est["inertia_kg_m2"], rel=1e-9)
    assert again["motor_response"]["tau_up_s"] == pytest.approx(motor["tau_up_s"], rel=1e-9)
