"""The .rrd writers of a long flight log few, large chunks (issue 11, "Memory").

Rerun's file writer streams the data to disk but keeps an index entry per chunk (the RRD footer's manifest)
in memory until the file is closed, so the chunk count is what a flight's length costs in memory. Saving
only, the service's Dashboard (mode "off") and the simulator's truth writer gather 30 s of vehicle time per
logged block; the file holds the same rows either way.
"""
from __future__ import annotations

import numpy as np
from rerun.chunk import RrdReader

from gcs_estimator.outputs.dashboard import Dashboard, load_scalars
from gcs_estimator.outputs.records import COL, LINK_COLUMNS, STEP_COLUMNS, RowBuffer
from sim_vehicle.truth_rerun import RerunTruthWriter

RATE_HZ, FLIGHT_S = 250.0, 120.0


def chunks(path) -> int:
    return sum(1 for _ in RrdReader(str(path)).stream())


def feed_dashboard(out, batch_s: float | None) -> Dashboard:
    d = Dashboard(out, mode="off", experiment_name="long", threaded=False)
    if batch_s is not None:
        d.batch_s = batch_s
    rows = RowBuffer([d])
    link = RowBuffer([d], n_cols=len(LINK_COLUMNS), capacity=4, link=True)
    for i in range(int(FLIGHT_S * RATE_HZ)):
        t = i / RATE_HZ
        rows.row[:] = 0.5 + 0.1 * np.sin(t + np.arange(len(STEP_COLUMNS)))
        rows.row[COL["t_s"]] = t
        rows.commit()
        if i % int(RATE_HZ) == 0:
            link.row[:] = [t, 250.0, 0.0, 1.0, 2.0, 0.3]
            link.commit()
    rows.flush()
    link.flush()
    d.close()
    return d


def test_the_dashboard_saving_only_logs_one_block_per_30_s(tmp_path):
    # GIVEN 120 s of 250 Hz rows, WHEN saved with the default (30 s blocks) and block by block (256 rows)
    feed_dashboard(tmp_path / "batched", None)
    feed_dashboard(tmp_path / "each", 0.0)
    a, b = tmp_path / "batched" / "dashboard.rrd", tmp_path / "each" / "dashboard.rrd"
    # THEN the file has many times fewer chunks, and the same series row for row
    assert chunks(a) * 8 < chunks(b), (chunks(a), chunks(b))
    sa, sb = load_scalars(a), load_scalars(b)
    assert sa.keys() == sb.keys()
    for k in sa:
        np.testing.assert_array_equal(sa[k][0], sb[k][0], err_msg=k)
        np.testing.assert_array_equal(sa[k][1], sb[k][1], err_msg=k)
    assert len(sa["/params/mass"][0]) == int(FLIGHT_S * RATE_HZ)


def feed_truth(log_dir, span_s: float | None) -> None:
    w = RerunTruthWriter(str(log_dir), (0.02, 0.02, 0.04), save_path=str(log_dir / "truth.rrd"))
    if span_s is not None:
        w._send_span_s = span_s
    state = [0.0] * 17
    for i in range(int(FLIGHT_S * RATE_HZ)):
        t = i / RATE_HZ
        w.row(t, state, (0.0, 0.01 * np.sin(t), 0.0), 1.0 if t < 60 else 1.1, (0.0, 0.0, 0.0), True)
        if i % int(RATE_HZ) == int(RATE_HZ) - 1:
            w.flush()                       # as the link does, once per simulated second
    w.close()


def test_the_truth_saving_only_is_sent_once_per_30_s(tmp_path):
    (tmp_path / "batched").mkdir()
    (tmp_path / "each").mkdir()
    feed_truth(tmp_path / "batched", None)
    feed_truth(tmp_path / "each", 0.0)
    a, b = tmp_path / "batched" / "truth.rrd", tmp_path / "each" / "truth.rrd"
    assert chunks(a) * 8 < chunks(b), (chunks(a), chunks(b))
    sa, sb = load_scalars(a), load_scalars(b)
    assert sa.keys() == sb.keys() and "/truth/mass" in sa
    for k in sa:
        np.testing.assert_array_equal(sa[k][0], sb[k][0], err_msg=k)
        np.testing.assert_array_equal(sa[k][1], sb[k][1], err_msg=k)
