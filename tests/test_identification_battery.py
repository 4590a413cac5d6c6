"""Battery sag and the thrust scale (gcs_estimator/identification/battery.py), and the clock the topics are put on.

GIVEN the synthetic multirotor on a battery (simlab/synthetic_flight.py ``SagBattery``: 0.3 V of sag at hover,
0.17 V drained over the 42 s flight, thrust ∝ (V / 12.6 V)², i.e. × 0.94 airborne) WHEN the airframe gives the
voltage its thrust holds at (``thrust_voltage_v``) and the log has the voltage THEN the figures are within the
issue's floors (inertia 1 / 1 / 2 %, mass 1 %, max thrust 2 % given the mass, τ 15 %) and valid; without the
voltage or without the key the same flight comes out 5–8 % off (measured: Ixx +5.9, Iyy +6.7, Izz +7.4, mass
+6.7 %), and those figures are NOT valid, with the reason — no confident wrong value.

The clock: stamps with 50 µs of jitter (the realistic vehicles') must not delay held commands by a grid period
(the old rule did it to half of them: the motor lag came out 2 ms short), and the grid must not drift off the
samples over a long flight (a median period 1 µs long drifts 4 ms in 16 s).
"""
from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from gcs_estimator.identification.live import LANDED_IN_AIR, LiveIdentifier, LiveOptions  # noqa: E402
from gcs_estimator.identification.pipeline import identify  # noqa: E402
from gcs_estimator.identification.resample import ClockTrack, Series, resample, uniform_clock  # noqa: E402
from gcs_estimator.link.listen_topics import TopicDecoder  # noqa: E402
from gcs_estimator.link.listener import Item, M  # noqa: E402
from gcs_estimator.link.tlog import TlogWriter  # noqa: E402
from gcs_estimator.logs import read_log  # noqa: E402
from simlab.processes import REPO_ROOT  # noqa: E402
from simlab.synthetic_flight import SagBattery, Vehicle, simulate  # noqa: E402

V = Vehicle(battery=SagBattery())
FLOORS = (0.01, 0.01, 0.02)


@pytest.fixture(scope="module")
def flight():
    return simulate(0, V)


def rel(a, b):
    return abs(a / b - 1.0)


def test_sag_corrected_within_the_floors_uncorrected_off_and_not_valid(flight):
    r = identify(flight, V.airframe(voltage=True))
    for j, tol in enumerate(FLOORS):
        e = r.inertia_kg_m2[j]
        assert e.valid and rel(e.value, V.inertia_kg_m2[j]) < tol, (j, e)
    assert r.mass_kg.valid and rel(r.mass_kg.value, V.mass_kg) < 0.01, r.mass_kg
    assert r.motor_time_constant_s.valid and rel(r.motor_time_constant_s.value, V.time_constant_s) < 0.15
    b = r.diagnostics["battery"]
    assert b["corrected"] and b["thrust_factor"] == pytest.approx((12.21 / 12.6) ** 2, rel=0.01)
    assert any(n.startswith("thrust scaled by the battery voltage (V / 12.6 V)²") for n in r.notes)
    # the voltage missing from the log: the same flight uncorrected, the absolute figures off and not valid
    nov = identify(dataclasses.replace(flight, voltage_v=None), V.airframe(voltage=True))
    for j in range(3):
        e = nov.inertia_kg_m2[j]
        assert rel(e.value, V.inertia_kg_m2[j]) > 0.04 and not e.valid and "battery sag not excluded" in e.reason
        assert nov.inertia_per_max_thrust_m_s2[j].valid            # the ratios do not depend on the scale
    assert rel(nov.mass_kg.value, V.mass_kg) > 0.04 and not nov.mass_kg.valid
    assert any(n.startswith("no battery voltage in the telemetry") for n in nov.notes)
    # the voltage there but no thrust_voltage_v: not corrected (the airframe does not say the thrust follows
    # the battery), and a given max thrust cannot be referred to it
    nok = identify(flight, V.airframe())
    assert nok.mass_kg.value == pytest.approx(nov.mass_kg.value, rel=1e-12)
    assert not nok.mass_kg.valid and "thrust_voltage_v" in nok.mass_kg.reason
    assert all(not e.valid and "thrust_voltage_v" in e.reason for e in nok.inertia_kg_m2)
    assert any("12.31 V at rest, 12.21 V airborne" in n for n in nok.notes), nok.notes


def test_sag_with_the_mass_given(flight):
    r = identify(flight, V.airframe(mass=True, max_thrust=False, voltage=True))
    assert r.max_thrust_per_motor_n.valid and rel(r.max_thrust_per_motor_n.value, V.max_thrust_n) < 0.02
    for j, tol in enumerate(FLOORS):
        assert r.inertia_kg_m2[j].valid and rel(r.inertia_kg_m2[j].value, V.inertia_kg_m2[j]) < tol
    # without the key the inertia needs no thrust scale (I = a·m/β); the max thrust is the flight's
    n = identify(flight, V.airframe(mass=True, max_thrust=False))
    for j, tol in enumerate(FLOORS):
        assert n.inertia_kg_m2[j].valid and rel(n.inertia_kg_m2[j].value, V.inertia_kg_m2[j]) < tol
    factor = (n.diagnostics["battery"]["airborne_v"] / V.battery.v_full) ** 2      # the flight's, at 12.21 V
    assert rel(n.max_thrust_per_motor_n.value, factor * V.max_thrust_n) < 0.02
    # the key but no voltage: the max thrust cannot be referred to 12.6 V
    m = identify(dataclasses.replace(flight, voltage_v=None), V.airframe(mass=True, max_thrust=False, voltage=True))
    assert not m.max_thrust_per_motor_n.valid and "battery sag not excluded" in m.max_thrust_per_motor_n.reason


def test_no_battery_and_no_key_is_a_note():
    d = simulate(1, Vehicle(), duration_s=16.0)
    r = identify(d, Vehicle().airframe())
    assert r.inertia_kg_m2[0].valid and r.mass_kg.valid
    assert any(n.startswith("no battery voltage in the telemetry: the thrust is not corrected") for n in r.notes)


def test_applied_outputs_carry_the_battery_already():
    from gcs_estimator.identification import battery

    for v in (None, np.full(100, 12.2)):
        b = battery.stats(v, np.ones(100, bool), 12.6, False, "SYS_STATUS voltage_battery", applied=True)
        assert battery.scale_caveat(b) == ("", "", "")
    b = battery.stats(np.full(100, 12.2), np.ones(100, bool), None, False, "SYS_STATUS voltage_battery")
    assert "thrust_voltage_v" in battery.scale_caveat(b)[0]


def test_live_identifier_with_a_10_hz_voltage_equals_the_batch_pipeline(flight):
    t, volt = flight.t_s, flight.voltage_v
    t10, v10 = t[::25], volt[::25]
    batch = identify(dataclasses.replace(flight, voltage_v=np.interp(t, t10, v10)), V.airframe(voltage=True))
    li = LiveIdentifier(V.airframe(voltage=True), live=LiveOptions(calib_samples=10))
    li.add("landed", float(t[0]) - 1.0, (float(LANDED_IN_AIR),))
    for k in range(flight.n):
        li.add("imu", float(t[k]), np.concatenate([flight.gyro_rad_s[k], flight.accel_m_s2[k]]))
        li.add("outputs", float(t[k]), flight.outputs[k])
        if k % 25 == 0:
            li.add("voltage", float(t[k]), (float(volt[k]),))
        if k == li.live.calib_samples - 1 or k % 75 == 74:     # the grid starts where the log does
            li.process()
    li.finish()
    live = li.result()
    assert live.diagnostics["battery"]["corrected"]
    for name in ("inertia_kg_m2", "mass_kg", "motor_time_constant_s"):
        b, v = getattr(batch, name), getattr(live, name)
        for eb, ev in zip(b if isinstance(b, tuple) else (b,), v if isinstance(v, tuple) else (v,)):
            assert ev.valid and ev.value == pytest.approx(eb.value, rel=1e-9), name


# --- the clock --------------------------------------------------------------------------------------------
def test_jittered_stamps_keep_held_commands_on_their_grid_point_and_the_grid_on_the_samples():
    rng = np.random.default_rng(4)
    n = 40_000                                            # 160 s at 250 Hz
    t_true = 5.0 + 0.004 * np.arange(n)
    stamps = np.round((t_true + np.clip(50e-6 * rng.standard_normal(n), -150e-6, 150e-6)) * 1e6) * 1e-6
    stamps = np.delete(stamps, np.arange(20_000, 20_030))  # a 120 ms gap in the IMU
    grid, dt = uniform_clock(stamps)
    assert dt == pytest.approx(0.004, rel=1e-6)
    k = np.round((grid - 5.0) / 0.004)
    assert np.abs(grid - t_true[k.astype(int)]).max() < 5e-6       # no drift off the samples
    cmd = np.delete(np.arange(n, dtype=float), np.arange(20_000, 20_030))
    held, ok = resample(Series(stamps, cmd[:, None], hold=True, max_gap_s=1.0), grid)
    seen = (k < 20_000) | (k >= 20_030)                             # inside the gap the last one is held
    assert ok.all() and np.array_equal(held[seen, 0], k[seen])      # every command on its own grid point
    old = np.searchsorted(stamps, grid + 1e-6, side="right") - 1     # the old rule: at or after its stamp
    assert (cmd[old][seen] != k[seen]).mean() > 0.4                 # ... put nearly half a period late
    # the live grid: the same line built as the stamps arrive
    track = ClockTrack(stamps[0], float(np.median(np.diff(stamps[:100]))))
    for i in range(0, stamps.size, 333):
        track.add(stamps[i:i + 333])
    assert np.abs(track.time(np.arange(grid.size)) - grid).max() < 1e-7


# --- where the voltage comes from -------------------------------------------------------------------------
def _item(msg_id, values=None, msg=None):
    return Item(1, 1, msg_id, values, msg, 0.0)


def test_listen_decodes_the_voltage_from_sys_status_else_battery_status():
    got = []
    d = TopicDecoder(lambda *a: got.append(a), "pwm", 4)
    status = mavlink2.MAVLink_sys_status_message(0, 0, 0, 0, 12345, 1400, 90, 0, 0, 0, 0, 0, 0)
    bat = mavlink2.MAVLink_battery_status_message(0, 0, 3, 2500, [12600] + [65535] * 9, 1400, 0, 0, 90)
    d.on_item(_item(M.MAVLINK_MSG_ID_SYS_STATUS, msg=status))          # no stamp heard yet: dropped
    assert not got
    d.on_item(_item(M.MAVLINK_MSG_ID_HIGHRES_IMU, (2_000_000, 0, 0, 0, 0, 0, -9.8, 0b111111)))
    d.on_item(_item(M.MAVLINK_MSG_ID_BATTERY_STATUS, msg=bat))         # PX4: the pack's voltage in cell 0
    assert got[-1] == ("voltage", 2.0, (pytest.approx(12.6),)) and d.voltage_source.startswith("BATTERY_STATUS")
    d.on_item(_item(M.MAVLINK_MSG_ID_HIGHRES_IMU, (2_004_000, 0, 0, 0, 0, 0, -9.8, 0b111111)))
    d.on_item(_item(M.MAVLINK_MSG_ID_SYS_STATUS, msg=status))
    assert got[-1] == ("voltage", 2.004, (pytest.approx(12.345),)) and d.voltage_source.startswith("SYS_STATUS")
    n = len(got)
    d.on_item(_item(M.MAVLINK_MSG_ID_HIGHRES_IMU, (2_008_000, 0, 0, 0, 0, 0, -9.8, 0b111111)))
    d.on_item(_item(M.MAVLINK_MSG_ID_BATTERY_STATUS, msg=bat))         # SYS_STATUS heard: BATTERY_STATUS not used
    unknown = mavlink2.MAVLink_sys_status_message(0, 0, 0, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0)
    d.on_item(_item(M.MAVLINK_MSG_ID_SYS_STATUS, msg=unknown))         # UINT16_MAX: unknown
    assert len(got) == n + 1 and got[-1][0] == "imu"
    cells = mavlink2.MAVLink_battery_status_message(0, 0, 3, 2500, [4200, 4190, 4210] + [65535] * 7, 0, 0, 0, 90)
    got2 = []
    d2 = TopicDecoder(lambda *a: got2.append(a), "pwm", 4)
    d2.on_item(_item(M.MAVLINK_MSG_ID_HIGHRES_IMU, (1_000_000, 0, 0, 0, 0, 0, -9.8, 0b111111)))
    d2.on_item(_item(M.MAVLINK_MSG_ID_BATTERY_STATUS, msg=cells))      # per-cell: their sum
    assert got2[-1][2] == (pytest.approx(12.6),)


def test_tlog_voltage_and_landed_state_take_the_last_imu_stamp(tmp_path):
    veh = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    log = tmp_path / "v.tlog"
    with TlogWriter(log) as w:
        for k in range(500):
            t_us = 3_000_000 + 4000 * k
            w.write(veh.highres_imu_encode(t_us, 0, 0, -9.8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0b111111).pack(veh), 1.7e9 + k)
            w.write(veh.servo_output_raw_encode(t_us, 0, *([1500] * 8)).pack(veh), 1.7e9 + k)
            if k % 25 == 0:
                mv = 12600 - k
                w.write(veh.sys_status_encode(0, 0, 0, 0, mv, 1400, 90, 0, 0, 0, 0, 0, 0).pack(veh), 1.7e9 + k)
                w.write(veh.extended_sys_state_encode(0, 2 if k >= 250 else 1).pack(veh), 1.7e9 + k)
    topics = read_log(log, "pwm", 4)
    assert topics.voltage_source == "SYS_STATUS voltage_battery" and "SYS_STATUS (battery voltage)" in topics.source
    np.testing.assert_allclose(topics.voltage.t_s, 3.0 + 0.004 * np.arange(0, 500, 25))
    np.testing.assert_allclose(topics.voltage.values[:, 0], (12600 - np.arange(0, 500, 25)) * 1e-3)
    assert topics.landed.values[:, 0].tolist() == [1.0] * 10 + [2.0] * 10


def test_dataflash_bat_voltage_corrects_the_flight(tmp_path, flight):
    from dataflash_writer import write_flight

    log = write_flight(tmp_path / "sag.bin", flight.t_s + 5.0, flight.gyro_rad_s, flight.accel_m_s2,
                       1000.0 + 1000.0 * flight.outputs, volt=flight.voltage_v)
    topics = read_log(log, "pwm", 4)
    assert topics.voltage_source == "BAT Volt" and topics.voltage.values.min() > 12.0      # instance 1 (3 V) left out
    from gcs_estimator.identification.dataset import flight_data

    r = identify(flight_data(topics), V.airframe(command="pwm", voltage=True))
    for j, tol in enumerate(FLOORS):
        assert r.inertia_kg_m2[j].valid and rel(r.inertia_kg_m2[j].value, V.inertia_kg_m2[j]) < tol
    assert r.mass_kg.valid and rel(r.mass_kg.value, V.mass_kg) < 0.01


ULOG = REPO_ROOT.parent / "shared" / "data" / "px4-sitl-jmavsim-takeoff-rtl.ulg"


@pytest.mark.skipif(not ULOG.is_file(), reason=f"shared flight log {ULOG} absent")
def test_ulog_battery_status_is_read_and_reported_not_corrected(tmp_path):
    """jMAVSim's battery is simulated apart from its thrust: the airframe gives no thrust_voltage_v, so nothing
    is corrected (the hover thrust still matches PX4's own estimate, tests/test_identify_logs.py), and the note
    says what the battery did."""
    from gcs_estimator.runtime.identify import run_identify

    r = run_identify(ULOG, REPO_ROOT / "configs" / "airframes" / "px4-sitl-jmavsim.toml", tmp_path, progress=None)
    b = r.diagnostics["battery"]
    assert b["voltage"] and not b["corrected"] and b["source"] == "battery_status voltage_v"
    assert b["rest_v"] == pytest.approx(16.2, abs=0.01) and 15.7 < b["airborne_v"] < 16.2
    assert any(n.startswith("thrust_voltage_v not given") for n in r.notes)
    assert math.isnan(r.mass_kg.value)                            # no absolute scale either way


def test_shipped_realistic_airframes_give_their_packs_full_voltage():
    from gcs_estimator.config.airframe import load_airframe
    from sim_vehicle.config import load_vehicle_config

    for af_name, vehicle in (("sim-px4-450", "px4_450"), ("sim-ardupilot-250", "ardupilot_250")):
        af = load_airframe(REPO_ROOT / "configs" / "airframes" / f"{af_name}.toml")
        cfg = load_vehicle_config(REPO_ROOT / "configs" / "vehicles" / f"{vehicle}.toml")
        b, act = cfg.realism.battery, cfg.realism.actuators
        assert af.motor.thrust_voltage_v == pytest.approx(b.cells * b.cell_full_v)
        assert af.motor.thrust_curve == pytest.approx(act.thrust_curve)
        assert af.max_thrust_per_motor_n == cfg.vehicle.max_thrust_per_motor_n
        assert Path(af.source).name == f"{af_name}.toml"
