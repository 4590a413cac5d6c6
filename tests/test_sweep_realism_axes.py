"""The sweep's realism axes (sweeplab/setup.py, spec.py): each reaches the simulated vehicle's realism section."""
from __future__ import annotations

import pytest

from gcs_estimator.config.service import ConfigError
from sweeplab.setup import build_setup
from sweeplab.spec import load_spec

PX4 = "vehicles/px4_450.toml"


def _realism(run: dict):
    return build_setup({"experiment": "free_inertia", **run}).vehicle.realism


def test_thrust_expo_switches_the_actuator_model_on_with_the_expo_curve():
    r = _realism({"vehicle": "vehicle.toml", "thrust_expo": 0.65})
    assert r.actuators.enabled and r.actuators.thrust_curve == pytest.approx((0.0, 0.35, 0.65))
    assert not _realism({"vehicle": "vehicle.toml"}).actuators.enabled     # unset: the file's (off)


def test_aero_scale_multiplies_every_coefficient_and_zero_turns_the_section_off():
    base = _realism({"vehicle": PX4}).aerodynamics
    doubled = _realism({"vehicle": PX4, "aero_scale": 2.0}).aerodynamics
    assert doubled.enabled and doubled.rotor_drag_n_s_m == pytest.approx(2 * base.rotor_drag_n_s_m)
    assert doubled.body_drag_n_s2_m2 == pytest.approx([2 * c for c in base.body_drag_n_s2_m2])
    assert doubled.inflow_n_s_m == pytest.approx(2 * base.inflow_n_s_m)
    assert doubled.com_offset_m == base.com_offset_m          # geometry is not a coefficient
    assert not _realism({"vehicle": PX4, "aero_scale": 0.0}).aerodynamics.enabled


def test_bias_walk_and_jitter_axes():
    r = _realism({"vehicle": PX4, "bias_walk_scale": 3.0, "jitter_s": 0.0002})
    base = _realism({"vehicle": PX4})
    assert r.imu_drift.gyro_bias_walk_rad_s_sqrt_s == pytest.approx(3 * base.imu_drift.gyro_bias_walk_rad_s_sqrt_s)
    assert r.clock.enabled and r.clock.timestamp_jitter_s == 0.0002
    assert not _realism({"vehicle": PX4, "jitter_s": 0.0}).clock.enabled


def test_a_realism_axis_out_of_range_or_on_a_vehicle_without_the_section_is_one_line(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[sweep]\nexperiments = ["free_inertia"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\n'
                 '[grid]\nthrust_expo = [0.5, 1.5]\n')
    with pytest.raises(ConfigError, match=r"thrust_expo.*out of range") as e:
        load_spec(p)
    assert "\n" not in str(e.value)
    doc = {"vehicle": {"mass_kg": 1.0, "inertia_kg_m2": [0.02, 0.02, 0.04], "arm_length_m": 0.2,
                       "max_thrust_per_motor_n": 5.0, "yaw_moment_per_thrust_m": 0.02, "motor_time_constant_s": 0.02},
           "rig": {"mode": "free"}}
    import tomli_w
    v = tmp_path / "bare.toml"
    v.write_text(tomli_w.dumps(doc))
    with pytest.raises(ConfigError, match=r"aero_scale: the vehicle file has no \[aerodynamics\] section"):
        build_setup({"experiment": "free_inertia", "vehicle": str(v), "aero_scale": 2.0})


def test_the_shipped_realism_spec_loads_with_its_axes():
    from pathlib import Path
    spec = load_spec(Path(__file__).resolve().parents[1] / "configs" / "sweeps" / "realism.toml")
    assert len(spec.runs) == 36 and set(spec.axes) == {"aero_scale", "thrust_expo"}
