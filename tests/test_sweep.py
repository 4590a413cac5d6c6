"""`gcs-estimator sweep` end to end: the small spec on 2 Dask workers, resume, failures, the report, bad specs."""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gcs_estimator.cli import main as cli_main
from gcs_estimator.config.service import ConfigError
from sweeplab.engine import run_sweep
from sweeplab.spec import load_spec
from sweeplab.table import TABLE_NAME, read_rows

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "configs" / "sweeps" / "small.toml"
PNGS = ("error_vs_noise.png", "error_vs_lag.png", "error_vs_excitation.png", "error_by_estimator.png",
        "time_to_2pct.png")


def _spec(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_small_spec_end_to_end_on_two_workers_then_resume_skips_everything(tmp_path, capsys):
    """GIVEN configs/sweeps/small.toml (4 flights) WHEN `gcs-estimator sweep --workers 2` runs it
    THEN it exits 0 with one ok row per run in results.parquet (truth, estimates, errors, time to 2 %, wall time),
    the report's tables and plots exist, and the identifiers' errors are small; a second run flies nothing."""
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert cli_main(["sweep", str(SMALL), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    wall = time.perf_counter() - t0
    rows = read_rows(out / TABLE_NAME)
    spec = load_spec(SMALL)
    assert sorted(r["run_id"] for r in rows) == sorted(r["run_id"] for r in spec.runs)
    assert all(r["status"] == "ok" for r in rows)
    assert {r["worker"] for r in rows} and all(r["wall_s"] > 0 and r["sim_time_s"] >= 25.0 for r in rows)
    for r in rows:
        assert math.isfinite(r["err_ours"]) and math.isfinite(r["err_ref"])
        if r["experiment"] == "pitch_inertia":
            assert r["truth_iyy"] == 0.018 and r["err_ours_iyy"] < 1.0 and math.isfinite(r["t2_ours_iyy"])
            assert (r["estimator"] == "paper") == math.isfinite(r["paper_iyy"])
        else:
            assert r["truth_wind_x"] == 0.05 and r["err_ours"] < 2.0
    for f in PNGS + ("report.md", "summary.txt"):
        assert (out / "report" / f).stat().st_size > 0, f
    assert "pitch_inertia" in (out / "report" / "report.md").read_text()
    again = run_sweep(spec, out, workers=2, progress=None)
    assert (again.skipped, again.ok, again.failed) == (4, 0, 0)
    print(f"small sweep: {wall:.1f} s wall")


def test_a_failing_run_is_retried_once_then_recorded_with_its_reason_and_flown_again_on_resume(tmp_path):
    """GIVEN a spec whose flight cannot finish within max_wall_s WHEN it is swept
    THEN its row says failed, after 2 attempts, with the reason; the table and report are written; and a
    re-run with room to finish flies it again (failed rows are not skipped) and records it ok."""
    text = ('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [5]\nduration_s = 12.0\n'
            'max_wall_s = {}\n')
    out = tmp_path / "out"
    res = run_sweep(load_spec(_spec(tmp_path, text.format(0.05))), out, workers=1, progress=None)
    assert (res.ok, res.failed) == (0, 1)
    (row,) = read_rows(out / TABLE_NAME)
    assert row["status"] == "failed" and row["attempts"] == 2
    assert "FlightTimeout" in row["reason"] and "max_wall_s = 0.05" in row["reason"]
    assert cli_main(["sweep", "--report", str(out)]) == 0
    assert "failed" in (out / "report" / "summary.txt").read_text()
    res = run_sweep(load_spec(_spec(tmp_path, text.format(300.0))), out, workers=1, progress=None)
    assert (res.skipped, res.ok) == (0, 1)
    (row,) = read_rows(out / TABLE_NAME)
    assert row["status"] == "ok"


def test_sweep_on_an_existing_scheduler_then_the_report_is_redrawn_from_the_table_alone(tmp_path, capsys):
    """GIVEN a Dask scheduler already running (a LocalCluster started here) WHEN `sweep --scheduler ADDRESS` runs
    THEN its workers fly the runs; and once DIR/report/ is deleted, `gcs-estimator sweep --report DIR` draws the
    tables and plots again from results.parquet alone and prints the table."""
    from dask.distributed import LocalCluster

    out = tmp_path / "out"
    spec = _spec(tmp_path, '[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [1, 2]\n'
                           'duration_s = 12.0\n[grid]\nnoise_scale = [1.0, 2.0]\n')
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", scheduler_port=0,
                      dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster:
        assert cli_main(["sweep", str(spec), "--out", str(out), "--scheduler", cluster.scheduler_address,
                         "--quiet"]) == 0
    assert len({r["worker"] for r in read_rows(out / TABLE_NAME)}) >= 1
    assert (out / "report" / "report.md").exists()
    import shutil
    shutil.rmtree(out / "report")
    capsys.readouterr()
    assert cli_main(["sweep", "--report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "wind" in printed and "4 flights in the table, 4 ok" in printed
    for f in PNGS + ("report.md",):
        assert (out / "report" / f).stat().st_size > 0


@pytest.mark.parametrize("text, message", [
    ('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\n', "missing required key [sweep].seeds"),
    ('[sweep]\nexperiments = ["nope"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\n', "unknown experiment 'nope'"),
    ('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\nmodes = ["listen"]\n',
     '[sweep].experiments: applies to mode "active" only'),
    ('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\n[grid]\nnoise = [1.0]\n',
     "unknown key [grid].noise"),
    ('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\n[grid]\nlag_s = [2.0]\n',
     "[grid].lag_s = 2.0 is out of range [0, 1]"),
    ('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\n[random]\ndraws = 3\n'
     'mass_scale = {uniform = [1.2, 0.8]}\n', "must be [lo, hi] with lo < hi"),
    ('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\n[grid]\nmass_scale = [1.0]\n'
     '[random]\ndraws = 2\nmass_scale = {uniform = [0.8, 1.2]}\n', "in both [grid] and [random]"),
    ('[sweep]\nexperiments = ["pitch_inertia"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\n[grid]\n'
     'excitation_scale = [5.0]\n', "amplitude_deg = 50.0: out of range (0, 45]"),  # a draw the experiment refuses
    ('[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\nseeds = [0]\nduration_s = 5.0\n'
     '[grid]\nexcitation_scale = [2.0]\n', None),
    ('[sweep]\nexperiments = ["experiments/wind.toml"]\nvehicles = ["vehicles/light.toml"]\nseeds = [0]\n', None),
])
def test_bad_specs_fail_with_one_line_naming_the_key(tmp_path, text, message):
    """GIVEN a spec with one mistake WHEN it is loaded THEN a ConfigError of one line names it (the last case is valid)."""
    p = _spec(tmp_path, text)
    if message is None:
        assert len(load_spec(p).runs) == 1
        return
    with pytest.raises(ConfigError) as e:
        load_spec(p)
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


@pytest.mark.parametrize("argv, message", [
    (["sweep", str(SMALL)], "need SPEC.toml and --out DIR"),
    (["sweep", str(SMALL), "--out", "x", "--workers", "0"], "--workers 0: expected 1..256"),
    (["sweep", "--report", "/nonexistent/dir"], "no results.parquet there"),
    (["sweep", str(SMALL), "--out", "x", "--report", "y"], "give no SPEC and no --out"),
])
def test_bad_command_lines_exit_2_with_one_line(argv, message, capsys):
    """GIVEN a wrong `sweep` command line WHEN it runs THEN it exits 2 with one `gcs-estimator: error:` line."""
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gcs-estimator: error:") and message in err and "\n" not in err, err


def test_ctrl_c_leaves_a_usable_partial_table(tmp_path):
    """GIVEN a sweep of 6 flights on 1 worker WHEN SIGINT arrives after the first row is in the table
    THEN the command exits 1, and results.parquet holds the finished flights as ok rows (readable)."""
    spec = _spec(tmp_path, '[sweep]\nexperiments = ["wind"]\nvehicles = ["vehicle.toml"]\n'
                           'seeds = {first = 0, count = 6}\nduration_s = 12.0\n')
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = subprocess.Popen([sys.executable, "-m", "gcs_estimator.cli", "sweep", str(spec), "--out", str(out),
                          "--workers", "1", "--quiet"], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if (out / TABLE_NAME).exists() and read_rows(out / TABLE_NAME):
                break
            assert p.poll() is None, p.stderr.read().decode()
            time.sleep(0.2)
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=60) == 1
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    rows = read_rows(out / TABLE_NAME)
    assert 1 <= len(rows) < 6 and all(r["status"] == "ok" for r in rows)
