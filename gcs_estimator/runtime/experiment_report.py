"""A finished experiment against the simulator's truth: the comparison rows and the paper table.

The truth (the vehicle's truth.json) is read only here, for the printed comparison and the plots, never
by the laws. Pure over files already written: estimates.json, timeseries.csv, truth.json. timeseries.csv
is read block by block (``iter_timeseries``): memory for one block, whatever the flight's length.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcs_estimator.config.experiment import ExperimentConfig
from gcs_estimator.outputs.run_files import iter_timeseries
from gcs_estimator.outputs.summary import ComparisonRow, ExperimentInfo, summary_dict
from gcs_estimator.outputs.summary import format_table as _format_summary_table


_REPORT_LABEL = {"ixx": "Ixx (kg·m²)", "iyy": "Iyy (kg·m²)", "izz": "Izz (kg·m²)", "mass": "mass (kg)",
                 "wind_x": "wind τx (N·m)", "wind_y": "wind τy (N·m)", "wind_z": "wind τz (N·m)"}


@dataclass
class ExperimentResult:
    name: str
    out_dir: Path
    status: str
    reason: str
    rows: list[ComparisonRow]
    truth: dict
    estimates: dict          # estimates.json
    wall_time_s: float       # the flight's wall time
    sim_time_s: float        # the flight's vehicle time
    total_wall_s: float      # including start-up and the vehicle
    vehicle_exit: int | None = None
    summary: object = None   # service.RunSummary
    extra: dict = field(default_factory=dict)
    flown_by: str = "ours"
    flown: dict = field(default_factory=dict)

    def info(self) -> ExperimentInfo:
        return ExperimentInfo(self.name, self.status, self.reason, self.flown_by, self.flown,
                              self.wall_time_s, self.sim_time_s, str(self.out_dir), self.extra)


def read_truth(path: Path) -> dict:
    """truth.json → the truth dict of results/plots: inertia, mass steps [(t, m)], wind (FRD body).
    sim-vehicle always writes [vehicle], [rig] and [scenario] (calm: no events, zero torque)."""
    d = json.loads(Path(path).read_text(encoding="utf-8"))
    m0 = float(d["vehicle"]["mass_kg"])
    steps = [(0.0, m0)]
    m = m0
    for ev in sorted(d["scenario"]["events"], key=lambda e: e["t_s"]):
        m += float(ev["add_mass_kg"])
        steps.append((float(ev["t_s"]), m))
    return {"inertia_kg_m2": [float(x) for x in d["vehicle"]["inertia_kg_m2"]],
            "mass_kg": steps if len(steps) > 1 else m0,
            "wind_torque_n_m": [float(x) for x in d["scenario"]["wind_torque_n_m"]],
            "rig_mode": d["rig"]["mode"]}


def _mass_at(truth: dict, t_s: float) -> float:
    m = truth["mass_kg"]
    if np.ndim(m) == 0:
        return float(m)
    val = m[0][1]
    for t, v in m:
        if t <= t_s:
            val = v
    return float(val)


def flight_safety(exp: ExperimentConfig, out: Path) -> dict:
    """From timeseries.csv, after the take-off: % of steps with a motor command at 0 or at full thrust,
    the lowest altitude (m, z up) and the largest tilt (deg) — did the vehicle fly safely?"""
    try:
        t_air = None
        n_air = n_sat = 0
        min_z, max_tilt = np.inf, -np.inf
        for ts in iter_timeseries(out / "timeseries.csv"):
            t = ts["t_s"]
            if t_air is None:
                t_air = t[0] + exp.takeoff.takeoff_s
            air = t >= t_air
            if not air.any():
                continue
            cmd = np.stack([ts[f"cmd{k}_frac"][air] for k in range(1, 5)])
            n_sat += int(np.count_nonzero(np.any((cmd <= 1e-3) | (cmd >= 1.0 - 1e-3), axis=0)))
            n_air += int(np.count_nonzero(air))
            tilt = np.degrees(np.maximum(np.abs(ts["theta_rad"][air]), np.abs(ts["phi_rad"][air])))
            min_z = np.minimum(min_z, np.min(ts["z_up_m"][air]))     # NaN propagates, as np.min does
            max_tilt = np.maximum(max_tilt, np.max(tilt))
        if not n_air:
            return {}
        return {"cmd_saturated_pct": float(100.0 * (n_sat / n_air)), "min_z_up_m": float(min_z),
                "max_tilt_deg": float(max_tilt)}
    except (OSError, ValueError, KeyError):
        return {}


def rows_before(path: Path, times: list[float], columns: tuple[str, ...]) -> list[dict | None]:
    """Per time in ``times``, the row just before the first row at or after it (the last row if none is;
    None if the first row is): ``columns`` as floats (a column the file lacks: absent). One pass, block by
    block; on sorted times the same row as ``np.searchsorted(t, t_ev) - 1`` on the whole column."""
    found: list[dict | None] = [None] * len(times)
    todo = set(range(len(times)))
    prev: dict | None = None

    def row(ts: dict, i: int) -> dict:
        return {c: float(ts[c][i]) for c in columns if c in ts}

    for ts in iter_timeseries(path):
        t = ts["t_s"]
        for k in sorted(todo):
            j = int(np.searchsorted(t, times[k]))
            if j < len(t):
                found[k] = row(ts, j - 1) if j > 0 else prev
                todo.discard(k)
        prev = row(ts, len(t) - 1)
        if not todo:
            break
    for k in todo:
        found[k] = prev
    return found


def _mass_valid_at(row: dict, exp: ExperimentConfig) -> bool:
    """The mass identifier's own rule on a time-series row: a finite 1-sigma below
    ``[altitude.identifier] valid_rel_std`` of the estimate (NaN std = not valid yet)."""
    m, s = row["mass_kg"], row["mass_std"]
    return bool(math.isfinite(m) and math.isfinite(s) and s <= exp.altitude.identifier.valid_rel_std * m)


def comparison_rows(exp: ExperimentConfig, est: dict, truth: dict, out: Path, wall_s: float,
                    sim_s: float) -> list[ComparisonRow]:
    rows = []
    t_start = est.get("t_start_s") or 0.0

    def num(x) -> float:
        return math.nan if x is None else float(x)

    paper = est.get("paper_law") or {}
    p_inertia = paper.get("inertia_kg_m2") or [None, None, None]
    for key in exp.experiment.report:
        if key in ("ixx", "iyy", "izz"):
            k = ("ixx", "iyy", "izz").index(key)
            rows.append(ComparisonRow(exp.name, _REPORT_LABEL[key], num(est["inertia_kg_m2"][k]),
                                      truth["inertia_kg_m2"][k], est["valid"]["inertia_kg_m2"][k], wall_s, sim_s,
                                      paper=num(p_inertia[k]), law="11", key=key))
        elif key.startswith("wind"):
            k = "xyz".index(key[-1])
            w = num(est["wind_torque_n_m"][k])
            rows.append(ComparisonRow(exp.name, _REPORT_LABEL[key], w,
                                      truth["wind_torque_n_m"][k], est["valid"]["wind_torque_n_m"][k], wall_s, sim_s,
                                      paper=w, law="14–18", key=key, one_law=True))
        elif key == "mass":
            m = truth["mass_kg"]
            t_end = t_start + sim_s
            label = _REPORT_LABEL[key]
            if np.ndim(m) != 0:
                # the estimate just before each step that happened during the flight (from the time series)
                before = rows_before(out / "timeseries.csv", [t_ev for t_ev, _ in m[1:]],
                                     ("t_s", "mass_kg", "mass_std", "mass_paper"))
                for (t_ev, _), r in zip(m[1:], before):
                    if t_ev < t_end and r is not None:
                        rows.append(ComparisonRow(exp.name, "mass before step (kg)",
                                                  r["mass_kg"], _mass_at(truth, t_ev - 1e-6),
                                                  _mass_valid_at(r, exp), wall_s, sim_s,
                                                  paper=r.get("mass_paper", math.nan), law="13",
                                                  key="mass_before_step", t_s=r["t_s"]))
                        label = "mass after step (kg)"
            rows.append(ComparisonRow(exp.name, label, num(est["mass_kg"]), _mass_at(truth, t_end),
                                      est["valid"]["mass_kg"], wall_s, sim_s,
                                      paper=num(paper.get("mass_kg")), law="13", key="mass"))
    return rows


def format_table(rows: list[ComparisonRow], results: list[ExperimentResult] | None = None,
                 total_wall_s: float | None = None) -> str:
    """The estimate-vs-truth table (summary.format_table): truth | paper law | ours | valid | timing."""
    return _format_summary_table(rows, [r.info() for r in results or ()], total_wall_s)


def write_report(results: list[ExperimentResult], out_dir, total_wall_s: float | None = None) -> str:
    """The table → DIR/summary.txt, the numbers → DIR/summary.json. Returns the table."""
    rows = [r for res in results for r in res.rows]
    table = format_table(rows, results, total_wall_s)
    out = Path(out_dir)
    doc = summary_dict(rows, [r.info() for r in results], total_wall_s)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.txt").write_text(table + "\n", encoding="utf-8")
        (out / "summary.json").write_text(json.dumps(doc, indent=2, allow_nan=False, ensure_ascii=False) + "\n", encoding="utf-8")
    except OSError:
        pass
    return table
