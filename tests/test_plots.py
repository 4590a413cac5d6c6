"""plots.make_plots: PNGs from timeseries.csv, skipping what was never estimated, one failure isolated."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gcs_estimator.outputs import plots
from gcs_estimator.outputs.decimate import Envelope
from gcs_estimator.outputs.records import COL, STEP_COLUMNS, RowBuffer
from gcs_estimator.outputs.results import RunResults

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
TRUTH = {"inertia_kg_m2": [0.018, 0.018, 0.036], "mass_kg": [(0.0, 1.0), (6.0, 1.1)],
         "wind_torque_n_m": [0.01, 0.0, 0.0]}


def synthetic_run(out_dir: Path, n: int = 6000, wind: bool = True) -> None:
    """A 12 s run at 500 Hz written through RowBuffer → RunResults (closed, not finalized)."""
    res = RunResults(out_dir, "synthetic", {})
    buf = RowBuffer([res])
    for k in range(n):
        t = 0.002 * k
        r = buf.row
        r[COL["t_s"]] = t
        for name, amp, w in (("phi", 0.2, 2.0), ("theta", 0.3, 1.0), ("psi", 0.0, 0.0)):
            r[COL[f"{name}_d_rad"]] = amp * math.sin(w * t)
            r[COL[f"{name}_rad"]] = amp * math.sin(w * t - 0.05)
        r[COL["z_up_d_m"]], r[COL["z_up_m"]] = 1.0, 1.0 - math.exp(-t)
        for i in range(1, 5):
            r[COL[f"motor{i}_frac"]] = 0.4 + 0.05 * math.sin(t + i)
            r[COL[f"cmd{i}_frac"]] = 0.41 + 0.05 * math.sin(t + i)
        e = math.exp(-t / 3)
        r[COL["ixx_kg_m2"]], r[COL["iyy_kg_m2"]] = 0.018 + 0.01 * e, 0.018 - 0.008 * e
        r[COL["ixx_std"]], r[COL["iyy_std"]] = 0.002 * e, 0.002 * e
        r[COL["ixx_paper"]], r[COL["iyy_paper"]] = 0.018 + 0.015 * e, 0.018 - 0.01 * e
        m = 1.0 if t < 6.0 else 1.1
        r[COL["mass_kg"]], r[COL["mass_std"]], r[COL["mass_paper"]] = m - 0.2 * e, 0.01, m - 0.3 * e
        if wind:
            r[COL["wind_x_n_m"]], r[COL["wind_y_n_m"]], r[COL["wind_z_n_m"]] = 0.01 * (1 - e), 0.0, 0.0
        buf.commit()                  # izz, its std and izz_paper stay NaN: not estimated
    buf.flush()
    res.close()


def assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path.name
    assert len(data) > 10_000, f"{path.name} is only {len(data)} bytes"   # an empty figure is ~5 kB


def test_all_six_figures_are_written_as_png(tmp_path):
    # GIVEN a run with every quantity estimated and the truth known (mass as a step series)
    synthetic_run(tmp_path)
    # WHEN plotted
    written = plots.make_plots(tmp_path, TRUTH)
    # THEN the six figures of the paper's style exist and are real PNGs
    assert [p.name for p in written] == list(plots.PLOTS)
    for p in written:
        assert_png(p)
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_quantity_never_estimated_is_skipped(tmp_path):
    # GIVEN a run whose wind columns are all NaN
    synthetic_run(tmp_path, n=1000, wind=False)
    # WHEN plotted (without truth)
    written = {p.name for p in plots.make_plots(tmp_path, None)}
    # THEN no wind figure, the others are there
    assert "wind_estimate.png" not in written
    assert written == set(plots.PLOTS) - {"wind_estimate.png"}


def test_one_failing_figure_does_not_stop_the_others(tmp_path, monkeypatch):
    # GIVEN the mass figure raises
    synthetic_run(tmp_path, n=500)

    def broken(ts, truth, path):
        raise ValueError("bad truth")
    monkeypatch.setitem(plots.PLOTS, "mass_estimate.png", broken)
    # WHEN plotted THEN PlotError names it, and the other five were still written
    with pytest.raises(plots.PlotError, match="mass_estimate.png: ValueError: bad truth"):
        plots.make_plots(tmp_path, TRUTH)
    assert not (tmp_path / "mass_estimate.png").exists()
    for name in set(plots.PLOTS) - {"mass_estimate.png"}:
        assert_png(tmp_path / name)


def test_empty_timeseries_gives_no_plots(tmp_path):
    # GIVEN a run that ended before its first step
    RunResults(tmp_path, "x", {}).close()
    # WHEN plotted THEN nothing is written and nothing raises
    assert plots.make_plots(tmp_path, TRUTH) == []


@pytest.mark.parametrize("n", [1, 4999, 5000, 5001, 12_345, 1_000_000])
def test_decimation_keeps_at_most_max_points(n):
    t = np.arange(n, dtype=float)
    env = Envelope.of_arrays(t, {"y": np.sin(t)})
    kept = len(env.series("y")[0])
    assert 1 <= kept <= plots.MAX_POINTS
    assert kept >= min(n, plots.MAX_POINTS // 2)    # and does not throw away more than needed


def test_mass_truth_series_is_a_step_line_to_the_end():
    t, m = plots._mass_truth_steps([(6.0, 1.1), (0.0, 1.0)], t_end=12.0)
    np.testing.assert_array_equal(t, [0.0, 6.0, 12.0])
    np.testing.assert_array_equal(m, [1.0, 1.1, 1.1])
    t, m = plots._mass_truth_steps(1.2, t_end=5.0)
    np.testing.assert_array_equal(m, [1.2, 1.2])


def test_columns_match_the_records_schema():
    # every column the figures read exists in STEP_COLUMNS (a rename there must break here, not at runtime)
    ts = {c: np.full(3, np.nan) for c in STEP_COLUMNS}
    ts["t_s"] = np.arange(3.0)
    for name, plot in plots.PLOTS.items():
        assert plot(ts, None, Path("/nonexistent") / name) is None    # all NaN → skipped, no KeyError
