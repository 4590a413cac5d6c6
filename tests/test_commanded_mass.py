"""Issue 10's mass floor on the realistic vehicles, in short in-process flights (sweeplab/inproc.py).

The realistic vehicles (configs/vehicles/px4_450.toml, ardupilot_250.toml: aerodynamics, IMU bias walk,
timestamp jitter, a sagging battery, a thrust curve, rotor lag slower down than up) report their *commanded*
outputs; the service is told what `gcs-estimator experiment --vehicle-config` tells it (the thrust curve,
`actuator_feedback = "commanded"`, the full-pack voltage, never the mass). The free_mass experiment, cut to
45 s (the altitude sine from 20 s; the payload step at 200 s is not reached), must give the mass within 1 %,
flagged valid, and the batch reference on the same telemetry too. Before the commanded outputs were modelled
(the command taken as the thrust fraction) the full 300 s flights gave +40.6 % (px4_450) and +99.1 %
(ardupilot_250): bench/README.md, "Active experiments on the realistic vehicles".
"""
from __future__ import annotations

import pytest

from sweeplab.tasks import fly_run

FLOOR = 0.01


@pytest.mark.timeout(240)
@pytest.mark.parametrize("vehicle", ["vehicles/px4_450.toml", "vehicles/ardupilot_250.toml"])
def test_free_mass_on_a_realistic_vehicle_is_within_one_percent(vehicle):
    """GIVEN a realistic vehicle with commanded outputs, free_mass for 45 s, seed 1
    WHEN it is flown in process
    THEN the identifier's mass is within 1 % of the vehicle file's, valid, and so is the batch reference's."""
    experiment = "experiments/ardupilot_250/free_mass.toml" if "ardupilot" in vehicle else "free_mass"
    row = fly_run({"experiment": experiment, "vehicle": vehicle, "seed": 1, "estimator": "ours", "duration_s": 45.0})
    truth = row["truth_mass"]
    assert abs(row["ours_mass"] / truth - 1.0) < FLOOR, (row["ours_mass"], truth)
    assert row["valid_mass"]
    assert abs(row["ref_mass"] / truth - 1.0) < FLOOR, (row["ref_mass"], truth)
