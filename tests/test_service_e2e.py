"""End-to-end: the ground-station service against `sim-vehicle` over UDP on loopback, in lockstep.

Each test starts the vehicle as a subprocess (simlab/processes.py) and runs the service in-process
(gcs_estimator.runtime.service.Service) on the port the service bound. The experiments are the shipped
configs/experiments/*.toml with a shortened timeline (excitation from 6 s instead of 20 s, a mass step
at 16 s instead of 200 s): the identifiers converge within a few seconds of excitation, and the shipped
durations would cost minutes per test.

GIVEN the default vehicle (and configs/vehicles/heavy.toml: heavier, Ixx != Iyy, slower motors) and the
service knowing only the airframe geometry, WHEN the experiment runs, THEN the estimates.json values
are within the identification-core tolerances of the truth and flagged valid. Tolerances (why):
  Iyy / Ixx 2 %  — a single-axis eq. (22) sine; the lag-aware RLS is unbiased, noise gives ~0.1 %;
  rig / free all three 5 % — Izz is seen only through sin²φ (rig) or the yaw sine: weaker excitation;
  mass 2 % before and after the step — 2 s identifier memory, 10 s after the step to re-converge;
  wind 5 % per actuated axis — MRAC without persistent excitation, ~10 s of hover.
"""
from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from gcs_estimator.outputs.results import load_timeseries
from gcs_estimator.link.mavlink import RCVBUF_BYTES
from simlab.flights import MASS_STEP_T_S, fly, mass_step_scenario, short_experiment
from simlab.processes import REPO_ROOT, wait_for

DEFAULT = REPO_ROOT / "configs" / "vehicle.toml"
HEAVY = REPO_ROOT / "configs" / "vehicles" / "heavy.toml"

def estimates(out: Path) -> dict:
    return json.loads((out / "estimates.json").read_text())


def rel_err(est: float, truth: float) -> float:
    return abs(est - truth) / abs(truth)


VEHICLES = [pytest.param(DEFAULT, id="default"), pytest.param(HEAVY, id="heavy")]


def granted_rcvbuf_bytes() -> int:
    """What this kernel reports for a socket that asked for the contract's 4 MiB receive buffer."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        return s.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("name, axis", [("pitch_inertia", 1), ("roll_inertia", 0)])
def test_single_axis_inertia_converges(tmp_path, vehicle, name, axis):
    summary, out, truth, _ = fly(tmp_path, short_experiment(tmp_path, name), vehicle)
    assert summary.status == "completed", summary.reason
    e = estimates(out)
    assert e["status"] == "completed"
    true_i = truth["inertia_kg_m2"][axis]
    assert e["valid"]["inertia_kg_m2"][axis] is True
    assert rel_err(e["inertia_kg_m2"][axis], true_i) < 0.02
    # the unexcited axes are not claimed (the excitation measure: pitch-only motion reveals Iyy only)
    others = [k for k in (0, 2) if k != axis] if axis == 1 else [1, 2]
    assert not any(e["valid"]["inertia_kg_m2"][k] for k in others)
    # every output of a run is there
    for f in ("timeseries.csv", "link.csv", "run.log", "telemetry.tlog", "dashboard.rrd", "inertia_estimates.png",
              "experiment.toml", "service.toml"):
        assert (out / f).is_file(), f
    assert "timing" in (out / "run.log").read_text()
    # the buffer warning appears exactly when this kernel grants less than 4 MiB (net.core.rmem_max):
    # the test holds on a stock kernel (208 KiB) as on one raised for the contract
    assert ("UDP receive buffer" in (out / "run.log").read_text()) == (granted_rcvbuf_bytes() < RCVBUF_BYTES)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_rig_inertia_all_three(tmp_path, vehicle):
    summary, out, truth, _ = fly(tmp_path, short_experiment(tmp_path, "rig_inertia"), vehicle)
    assert summary.status == "completed", summary.reason
    e = estimates(out)
    assert e["valid"]["inertia_kg_m2"] == [True, True, True]
    for k in range(3):
        assert rel_err(e["inertia_kg_m2"][k], truth["inertia_kg_m2"][k]) < 0.05, k


@pytest.mark.timeout(120)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_free_flight_inertia_all_three(tmp_path, vehicle):
    """The airframe flown free (the vehicle file's rig mode is replaced), yaw excited too."""
    summary, out, truth, _ = fly(tmp_path, short_experiment(tmp_path, "free_inertia"), vehicle)
    assert summary.status == "completed", summary.reason
    assert truth["rig_mode"] == "free"
    e = estimates(out)
    assert e["valid"]["inertia_kg_m2"] == [True, True, True]
    for k in range(3):
        assert rel_err(e["inertia_kg_m2"][k], truth["inertia_kg_m2"][k]) < 0.05, k


def _check_mass_step(out: Path, truth: dict) -> None:
    e = estimates(out)
    ts = load_timeseries(out / "timeseries.csv")
    before = float(ts["mass_kg"][np.searchsorted(ts["t_s"], MASS_STEP_T_S) - 1])
    m0 = truth["mass_kg"][0][1]
    m1 = truth["mass_kg"][-1][1]
    assert rel_err(before, m0) < 0.02, before
    assert e["valid"]["mass_kg"] is True
    assert rel_err(e["mass_kg"], m1) < 0.02, e["mass_kg"]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_mass_step_tracked(tmp_path, vehicle):
    summary, out, truth, _ = fly(tmp_path, short_experiment(tmp_path, "mass_step"), vehicle,
                                 mass_step_scenario(tmp_path))
    assert summary.status == "completed", summary.reason
    _check_mass_step(out, truth)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_free_flight_mass_step_tracked(tmp_path, vehicle):
    summary, out, truth, _ = fly(tmp_path, short_experiment(tmp_path, "free_mass"), vehicle,
                                 mass_step_scenario(tmp_path))
    assert summary.status == "completed", summary.reason
    _check_mass_step(out, truth)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_wind_torque_converges(tmp_path, vehicle):
    summary, out, truth, _ = fly(tmp_path, short_experiment(tmp_path, "wind"), vehicle)   # scenarios/wind.toml
    assert summary.status == "completed", summary.reason
    e = estimates(out)
    w_true = truth["wind_torque_n_m"]
    assert e["valid"]["wind_torque_n_m"] == [True, True, False]     # the rig holds yaw: z not observable
    for k in range(2):
        assert rel_err(e["wind_torque_n_m"][k], w_true[k]) < 0.05, k
    # the ±2σ band (the estimate's own spread over the last ~2 s) has settled: narrower than the 5 %
    # tolerance, and the truth inside band + tolerance. Earlier, while Ŵ converged, it was wider.
    std = e["std"]["wind_torque_n_m"]
    ts = load_timeseries(out / "timeseries.csv")
    for k, c in enumerate(("wind_x_std", "wind_y_std")):
        assert 0.0 < 2.0 * std[k] < 0.05 * abs(w_true[k]), (k, std[k])
        assert abs(e["wind_torque_n_m"][k] - w_true[k]) < 2.0 * std[k] + 0.05 * abs(w_true[k])
        assert np.nanmax(ts[c]) > 3.0 * std[k]


@pytest.mark.timeout(60)
def test_vehicle_that_stops_answering_gives_link_lost(tmp_path):
    """GIVEN a flight in progress, WHEN the vehicle process is killed, THEN the service stops by itself within
    link_lost_timeout_s (+ margin) with status link_lost and complete outputs."""
    killed = {}

    def kill_later(service, sim):
        import threading

        def killer():
            wait_for(lambda: (service.out_dir / "timeseries.csv").exists()
                     and (service.out_dir / "timeseries.csv").stat().st_size > 50_000, 20.0)
            killed["t"] = time.monotonic()
            os.kill(sim.pid, signal.SIGKILL)
        threading.Thread(target=killer, daemon=True).start()

    summary, out, _, code = fly(tmp_path, short_experiment(tmp_path, "pitch_inertia",
                                                           {"experiment.duration_s": 60.0}), on_start=kill_later)
    t_end = time.monotonic()
    assert code == -signal.SIGKILL
    assert summary.status == "link_lost", summary.reason
    lost_timeout = 1.5   # configs/service.toml [link] link_lost_timeout_s
    e = estimates(out)
    assert e["status"] == "link_lost"
    assert "no message from the vehicle" in e["reason"]
    # the loop noticed the silence within half a second of the timeout, on its own clock; the whole stop
    # (+ one disarm attempt, outputs and plots, slow on a loaded machine) came long before the flight's end
    silent = float(re.search(r"no message from the vehicle for ([0-9.]+) s", e["reason"]).group(1))
    assert lost_timeout < silent < lost_timeout + 0.5, e["reason"]
    assert t_end - killed["t"] < 30.0
    assert math.isfinite(e["mass_kg"])
    assert "link_lost" in (out / "run.log").read_text()


@pytest.mark.timeout(60)
def test_a_small_udp_receive_buffer_is_reported(tmp_path):
    """GIVEN a kernel that granted less than the 4 MiB receive buffer asked for (net.core.rmem_max
    below it; simulated by what the link read back) WHEN a run connects THEN run.log warns once, naming
    the size and the sysctl, and the run goes on."""
    def small_buffer(service, _sim):
        service.link.rcvbuf_bytes = 425984          # what Linux reports for the default rmem_max (208 KiB)
    summary, out, _, _ = fly(tmp_path, short_experiment(tmp_path, "pitch_inertia", {"experiment.duration_s": 7.0}),
                             on_start=small_buffer)
    assert summary.status == "completed", summary.reason
    log = (out / "run.log").read_text()
    assert log.count("UDP receive buffer 416 KiB, below the 4096 KiB asked for") == 1
    assert "net.core.rmem_max" in log
