"""Airframe files (gcs_estimator/config/airframe.py): the shipped ones load, the contract's example loads, and
every bad value is one line naming the file, the key, the value and the allowed range."""
from __future__ import annotations

import numpy as np
import pytest

from gcs_estimator.config.airframe import load_airframe, parse_airframe
from gcs_estimator.config.service import ConfigError
from simlab.processes import REPO_ROOT

AIRFRAMES = REPO_ROOT / "configs" / "airframes"

CONTRACT_EXAMPLE = """
[airframe]
rotor_positions_m = [[0.159, 0.159], [-0.159, -0.159], [0.159, -0.159], [-0.159, 0.159]]
rotor_yaw_sign = [1, 1, -1, -1]
yaw_moment_per_thrust_m = 0.016
max_thrust_per_motor_n = 8.0
mass_kg = 1.4
[motor]
command = "pwm"
pwm_min_us = 1000
pwm_max_us = 2000
thrust_curve = [0.0, 0.0, 1.0]
time_constant_s = 0.02
"""


def _parse(text: str):
    import tomllib
    return parse_airframe(tomllib.loads(text), "af.toml")


@pytest.mark.parametrize("path", sorted(AIRFRAMES.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_airframes_load(path):
    af = load_airframe(path)
    assert af.n_rotors == 4 and len(af.rotor_yaw_sign) == 4
    if af.motor.model == "rpm":
        assert af.motor.thrust_curve is None and af.motor.thrust_per_rpm2 > 0
    else:
        assert abs(sum(af.motor.thrust_curve) - 1.0) < 1e-9


def test_contract_example_loads_with_its_values():
    af = _parse(CONTRACT_EXAMPLE)
    assert af.motor.command == "pwm" and af.motor.pwm_min_us == 1000 and af.motor.pwm_max_us == 2000
    assert af.mass_kg == 1.4 and af.max_thrust_per_motor_n == 8.0 and af.motor.time_constant_s == 0.02
    assert af.motor.actuator_feedback == "commanded" and af.damping_n_m_s_rad is None


def test_torque_matrix_matches_the_contract_numbering():
    """The simulator's contract: roll ∝ (f1 + f2) − (f3 + f4), pitch ∝ (f1 + f4) − (f2 + f3),
    yaw = k_m·(−f1 + f2 − f3 + f4)."""
    af = load_airframe(AIRFRAMES / "sim-contract.toml")
    b = af.torque_matrix_m()
    a = 0.25 / np.sqrt(2.0)
    np.testing.assert_allclose(b[0], a * np.array([1, 1, -1, -1]), rtol=1e-6)
    np.testing.assert_allclose(b[1], a * np.array([1, -1, -1, 1]), rtol=1e-6)
    np.testing.assert_allclose(b[2], 0.016 * np.array([-1, 1, -1, 1]), rtol=1e-12)


@pytest.mark.parametrize("old, new, words", [
    ("mass_kg = 1.4", "mass_kg = 1.4\nmass_kgg = 2", ["unknown key", "mass_kgg"]),
    ("mass_kg = 1.4", "mass_kg = -1.4", ["mass_kg", "-1.4", "(0, 100]"]),
    ("mass_kg = 1.4", 'mass_kg = "heavy"', ["mass_kg", "heavy", "expected a number"]),
    ("rotor_yaw_sign = [1, 1, -1, -1]", "rotor_yaw_sign = [1, 1, -1, 0]", ["rotor_yaw_sign[3]", "1 or -1"]),
    ("rotor_yaw_sign = [1, 1, -1, -1]", "rotor_yaw_sign = [1, 1, -1]", ["rotor_yaw_sign", "4 values"]),
    ("rotor_yaw_sign = [1, 1, -1, -1]", "rotor_yaw_sign = [1, 1, 1, 1]", ["rank", "yaw"]),
    ("thrust_curve = [0.0, 0.0, 1.0]", "thrust_curve = [0.0, 0.5, 0.4]", ["thrust_curve", "must be 1"]),
    ("thrust_curve = [0.0, 0.0, 1.0]", "thrust_curve = [0.0, -0.5, 1.5]", ["thrust_curve", "decrease"]),
    ("pwm_max_us = 2000", "pwm_max_us = 900", ["pwm_max_us", "900", "pwm_min_us"]),
    ("pwm_max_us = 2000", "", ["missing key", "pwm_max_us", "pwm"]),
    ('command = "pwm"', 'command = "dshot"', ["command", "dshot", "'pwm'"]),
    ("time_constant_s = 0.02", "time_constant_s = 2.0", ["time_constant_s", "[0, 1]"]),
    ("[motor]", "[motors]", ["unknown section", "motors"]),
    ("max_thrust_per_motor_n = 8.0", "max_thrust_per_motor_n = 8.0\ndamping_n_m_s_rad = [0.1, 0.1]",
     ["damping_n_m_s_rad", "3 numbers"]),
])
def test_bad_values_are_one_line_errors(old, new, words):
    assert old in CONTRACT_EXAMPLE
    with pytest.raises(ConfigError) as exc:
        _parse(CONTRACT_EXAMPLE.replace(old, new, 1))
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("af.toml:")
    for w in words:
        assert w in msg, (w, msg)


def test_unreadable_file_names_it(tmp_path):
    with pytest.raises(ConfigError, match="nope.toml"):
        load_airframe(tmp_path / "nope.toml")
