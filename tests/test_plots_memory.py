"""The plots of a long run are drawn in bounded memory: timeseries.csv is streamed block by block into a
min/max envelope, so ten times the rows cost the same memory (issue 11, "Memory")."""
from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from gcs_estimator.outputs import plots
from gcs_estimator.outputs.records import STEP_COLUMNS
from gcs_estimator.outputs.run_files import iter_timeseries

SHORT, LONG = 100_000, 1_000_000


def write_long_run(out_dir: Path, n: int, block: int = 10_000) -> Path:
    """timeseries.csv with ``n`` rows at 250 Hz: every column a slow sine (+ noise), std columns positive."""
    rng = np.random.default_rng(0)
    k = np.arange(block)[:, None]
    cols = len(STEP_COLUMNS) - 1
    base = 0.5 + 0.4 * np.sin(2 * np.pi * k / block * (1 + np.arange(cols))) + 0.01 * rng.standard_normal((block, cols))
    rest = [",".join(f"{x:.4g}" for x in row) for row in base]
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "timeseries.csv"
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(STEP_COLUMNS) + "\n")
        for b0 in range(0, n, block):
            f.write("".join([f"{(b0 + i) * 0.004:.3f},{rest[i]}\n" for i in range(min(block, n - b0))]))
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("long_runs")
    files = {n: write_long_run(base / str(n), n) for n in (SHORT, LONG)}
    yield {n: p.parent for n, p in files.items()}
    for p in files.values():            # ~350 MB: not left for pytest's kept temporary directories
        p.unlink(missing_ok=True)


def test_the_reader_holds_one_block_whatever_the_rows(runs):
    # GIVEN 10^5 and 10^6 rows WHEN each file is streamed through a pool of its own
    peaks, rows = {}, {}
    for n, d in runs.items():
        pool = pa.proxy_memory_pool(pa.default_memory_pool())
        rows[n] = sum(len(b["t_s"]) for b in iter_timeseries(d / "timeseries.csv", memory_pool=pool))
        peaks[n] = pool.max_memory()
    # THEN every row was read, and the reader's peak is a few blocks of text, the same for both
    assert rows == {SHORT: SHORT, LONG: LONG}
    assert peaks[LONG] < 16 * 2**20, peaks
    assert peaks[LONG] <= 1.5 * peaks[SHORT] + 2**20, peaks


def test_plotting_ten_times_the_rows_costs_the_same_memory(runs, monkeypatch):
    # GIVEN the same two runs, drawn figure by figure (here the mass figure: it reads every column all the same)
    monkeypatch.setattr(plots, "PLOTS", {"mass_estimate.png": plots.plot_mass})
    truth = {"mass_kg": [(0.0, 1.0), (200.0, 1.1)]}
    peaks = {}
    for n, d in runs.items():
        # WHEN plotted under tracemalloc (numpy's buffers and Python's objects; pyarrow's: the test above)
        tracemalloc.start()
        try:
            written = plots.make_plots(d, truth)
            peaks[n] = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert [p.name for p in written] == ["mass_estimate.png"]
    # THEN the peak does not grow with the rows, and is far below the columns in memory (n × 41 × 8 bytes)
    assert peaks[LONG] <= 1.3 * peaks[SHORT], peaks
    assert peaks[LONG] < 0.1 * LONG * len(STEP_COLUMNS) * 8, peaks
