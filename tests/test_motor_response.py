"""The ground station's model of a motor behind commanded outputs (gcs_estimator/laws/motor_response.py) and
the thrust-curve / battery mapping between the laws and the motors (gcs_estimator/control/actuation.py).

The simulator's realistic actuator (docs/vehicle-realism.md: a rotor-speed lag with separate spin-up and
spin-down time constants behind a thrust curve) is the reference: the model must reproduce the thrust it
applies from nothing but the commands it reports, to rounding.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from gcs_estimator.config.service import load_service_config
from gcs_estimator.control.actuation import Actuation
from gcs_estimator.control.step_io import Measurement
from gcs_estimator.laws.motor_response import (MotorResponse, commands_for_fractions, is_linear_curve,
                                               supply_scale)
from sim_vehicle.config import read_toml, vehicle_config_from_dict
from sim_vehicle.scenario import Scenario
from sim_vehicle.world import World

ROOT = Path(__file__).resolve().parents[1]


def _world(curve, up_s, down_s):
    doc = copy.deepcopy(read_toml(ROOT / "configs/vehicle.toml"))
    doc["actuators"].update(enabled=True, thrust_curve=list(curve), spin_up_time_constant_s=up_s,
                            spin_down_time_constant_s=down_s, idle_command=0.0, output_status="commanded")
    return World(vehicle_config_from_dict(doc, "<test>"), Scenario.calm(), 0)


@pytest.mark.parametrize("curve", [(0.0, 0.35, 0.65), (0.00826446, 0.16528926, 0.82644628)],
                         ids=["ardupilot_expo", "gazebo_iris"])
def test_model_reproduces_the_simulated_rotor_from_its_reported_commands(curve):
    """GIVEN the simulator's actuator (a thrust curve, rotor speed lagging 20 ms up / 30 ms down) driven by
    a random staircase of commands (a, b, a, b: no roll or pitch torque; the educational rig holds yaw)
    WHEN MotorResponse sees only the commands ACTUATOR_OUTPUT_STATUS reports
    THEN its thrust equals the applied thrust at every control step to 1e-9 N, once the rotor that started
    at rest has caught up with the model that starts settled."""
    world = _world(curve, 0.02, 0.03)
    fmax = world.max_thrust_n
    model = MotorResponse(fmax, curve, [0.02], down_time_constants_s=[0.03])
    rng = np.random.default_rng(3)
    x = np.full(4, 0.5)
    worst = 0.0
    for k in range(600):
        if k % 7 == 0:
            a, b = np.clip(x[:2] + rng.normal(0.0, 0.15, 2), 0.05, 0.95)
            x = np.array([a, b, a, b])
        world.advance_normalized(x.tolist())
        f = model.update(world.actuator_0_1, world.dt_s)[0]
        if k > 250:    # the model starts settled at the first command, the rotor at rest: 250 steps = 33 τ_down
            worst = max(worst, float(np.max(np.abs(f - np.array(world.state_list[13:17])))))
    assert worst < 1e-9


def test_symmetric_lag_step_response_and_zero_lag():
    """GIVEN τ = 15 ms on both ways WHEN the command steps THEN the rotor speed (√(f/f_max), linear curve)
    moves as 1 − e^{−t/τ}; τ = 0 follows the command at once; several τ side by side are independent."""
    m = MotorResponse(6.0, (0.0, 1.0, 0.0), [0.015, 0.0])
    m.update([0.25] * 4, 0.004)
    for k in range(1, 6):
        f = m.update([0.64] * 4, 0.004)
        speed = 0.5 + (0.8 - 0.5) * (1.0 - math.exp(-0.004 * k / 0.015))
        assert f[0, 0] == pytest.approx(6.0 * speed * speed, rel=1e-12)
        assert f[1, 0] == pytest.approx(6.0 * 0.64, rel=1e-12)


def test_supply_scale_and_the_curve_inverse():
    """(V/V_ref)², 1 when either is unknown; commands_for_fractions inverts the curve at the supply scale."""
    assert supply_scale(12.0, 12.6) == pytest.approx((12.0 / 12.6) ** 2)
    assert supply_scale(0.0, 12.6) == 1.0 and supply_scale(12.0, 0.0) == 1.0 and supply_scale(math.nan, 12.6) == 1.0
    curve = (0.0, 0.35, 0.65)
    frac = np.array([0.1, 0.3, 0.5, 0.7])
    x = commands_for_fractions(frac, curve, 0.9)
    assert 0.9 * (0.35 * x + 0.65 * x * x) == pytest.approx(frac, rel=1e-12)
    assert is_linear_curve((0.0, 1.0, 0.0)) and not is_linear_curve(curve)


def test_bad_time_constants_are_one_line_errors():
    with pytest.raises(ValueError, match="must be finite and >= 0"):
        MotorResponse(6.0, (0.0, 1.0, 0.0), [-0.01])
    with pytest.raises(ValueError, match="spin-down"):
        MotorResponse(6.0, (0.0, 1.0, 0.0), [0.01, 0.02], down_time_constants_s=[0.01])


def _meas(frac, battery_v=0.0):
    z = np.zeros(3)
    return Measurement(z, z, 1.0, 0.0, z, z, np.asarray(frac, float), battery_v)


def test_actuation_is_the_identity_for_the_shipped_service_config():
    """GIVEN configs/service.toml (applied feedback, linear curve, no reference voltage) THEN thrust =
    fraction × max thrust and the mixer's fractions go out unchanged, bit for bit (the contract)."""
    act = Actuation(load_service_config(ROOT / "configs/service.toml").airframe)
    frac = np.array([0.123456789, 0.4, 0.55, 0.987654321])
    out = np.zeros(4)
    act.thrusts(_meas(frac, 11.9), 0.004, out, gap=False)
    assert out.tolist() == (frac * 6.0).tolist()
    cmd = frac.copy()
    act.commands(cmd)
    assert cmd.tolist() == frac.tolist() and act.drive is None


def test_actuation_with_commanded_feedback_models_the_thrust_and_linearizes():
    """GIVEN commanded feedback, a quadratic curve and a 16.8 V reference WHEN the battery reports 16.0 V
    THEN the reported command x gives thrust f_max (16/16.8)² F(x) once settled, and the mixer's fraction
    φ goes out as the x with (16/16.8)² F(x) = φ."""
    import dataclasses
    af = dataclasses.replace(load_service_config(ROOT / "configs/service.toml").airframe,
                             actuator_feedback="commanded", thrust_curve=(0.0, 0.35, 0.65),
                             thrust_voltage_v=16.8, motor_time_constant_s=0.02)
    act = Actuation(af)
    out = np.zeros(4)
    x = np.array([0.3, 0.4, 0.5, 0.6])
    for _ in range(200):
        act.thrusts(_meas(x, 16.0), 0.004, out, gap=False)
    s = (16.0 / 16.8) ** 2
    assert out == pytest.approx(6.0 * s * (0.35 * x + 0.65 * x * x), rel=1e-9)
    assert act.drive[1] == pytest.approx(s)
    phi = np.array([0.2, 0.3, 0.4, 0.5])
    cmd = phi.copy()
    act.commands(cmd)
    assert s * (0.35 * cmd + 0.65 * cmd * cmd) == pytest.approx(phi, rel=1e-12)


def test_new_time_constants_keep_the_lag_state():
    """GIVEN a motor model running at 10 ms up / 20 ms down WHEN its lags are set to 30 / 50 ms (the mass
    identifier's model once the inertia identifier has identified them: control/actuation.py ``set_lag``)
    THEN the rotor speed goes on from where it was, at the new lags: the next thrust is the exact first-order
    step from the kept state (slower up after the change), and a bad lag is refused in one line."""
    m = MotorResponse(7.0, (0.0, 0.35, 0.65), [0.010], down_time_constants_s=[0.020])
    for x in (0.4, 0.6, 0.5, 0.7):
        m.update(np.full(4, x), 0.004)
    before = m.x.copy()
    m.set_time_constants([0.030], [0.050])
    u = np.array([0.9, 0.9, 0.1, 0.1])
    out = m.update(u, 0.004)
    target = np.sqrt(0.35 * u + 0.65 * u * u)
    a = np.where(target > before, math.exp(-0.004 / 0.030), math.exp(-0.004 / 0.050))
    np.testing.assert_allclose(out, 7.0 * (a * before + (1 - a) * target) ** 2, rtol=1e-12)
    with pytest.raises(ValueError, match="finite and >= 0"):
        m.set_time_constants([-0.01])
