"""GIVEN a tiny listen-mode spec (the paper's airframe under its px4 personality, SystemID chirps of 5 s on
roll, pitch and yaw, one seed) WHEN it is swept end to end (Dask, one worker, the in-process listen flight)
THEN the row is ok, every error is finite and within the listen floors (issue 10: Ixx, Iyy 3 %, Izz 5 %, mass
1 %, motor time constant 15 %), the figures are valid, the estimate settled within 2 % and nothing was lost;
and the spec keys of one mode in a spec without it are one-line errors.

Measured (seed 0, 5 s chirps): errors below 0.3 %, ~3 CPU s for ~17 s of flight.
"""
from __future__ import annotations

import math

import pytest

from gcs_estimator.config.service import ConfigError
from sweeplab.engine import run_sweep
from sweeplab.spec import load_spec
from sweeplab.table import read_rows

TINY = """[sweep]
name = "tiny_listen"
vehicles = ["vehicles/paper_px4.toml"]
modes = ["listen"]
seeds = [0]
chirp_s = 5.0
max_wall_s = 120.0
"""
FLOORS = {"ixx": 3.0, "iyy": 3.0, "izz": 5.0, "mass": 1.0, "tau": 15.0}


def test_a_tiny_listen_spec_sweeps_end_to_end_within_the_listen_floors(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    spec = load_spec(p)
    assert len(spec.runs) == 1 and spec.runs[0]["mode"] == "listen"
    res = run_sweep(spec, tmp_path / "out", workers=1, progress=None)
    assert (res.ok, res.failed) == (1, 0)
    (row,) = read_rows(res.table_path)
    assert row["status"] == "ok", row["reason"]
    assert row["experiment"] == "systemid_chirps" and row["autopilot"] == "px4" and row["estimator"] == "ours"
    for k, floor in FLOORS.items():
        err = row[f"err_ours_{k}"]
        assert math.isfinite(err) and err < floor, (k, err)
        assert row[f"valid_{k}"], k
    for k in ("ixx", "iyy", "izz", "mass"):
        assert row[f"err_flown_{k}"] == row[f"err_ours_{k}"]
        assert math.isnan(row[f"err_paper_{k}"]) and math.isnan(row[f"paper_{k}"])
        assert 0.0 <= row[f"t2_ours_{k}"] < row["sim_time_s"], k
    assert row["valid"] and math.isfinite(row["err_flown"]) and row["err_flown"] < 5.0
    assert math.isfinite(row["err_ours_beta"]) and row["err_ours_beta"] < 1.0
    assert row["messages_lost"] == 0
    assert 3 * 5.0 < row["sim_time_s"] < 40.0 and row["cpu_s"] > 0.0


@pytest.mark.parametrize("extra, message", [
    ('estimators = ["paper"]\n', "needs the active loop"),
    ('experiments = ["wind"]\n', "applies to mode \"active\" only"),
    ('autopilots = ["betaflight"]\n', "'betaflight' is not one of px4, ardupilot"),
    ('chirp_s = 4.0\n', "out of range"),
])
def test_listen_spec_errors_are_one_line(tmp_path, extra, message):
    p = tmp_path / "bad.toml"
    p.write_text(TINY.replace('chirp_s = 5.0\n', '') + extra)
    with pytest.raises(ConfigError) as e:
        load_spec(p)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_listen_keys_in_an_active_spec_are_errors(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\nautopilots = ["px4"]\n')
    with pytest.raises(ConfigError, match="applies to mode \"listen\" only"):
        load_spec(p)
