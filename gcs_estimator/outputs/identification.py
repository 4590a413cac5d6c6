"""Outputs of ``gcs-estimator identify``: ``estimates.json`` (the contract's keys, then every identified figure
with its std, source and reason), ``timeseries.csv`` (the flight on the IMU clock and the fit's filtered
torques and lift), and the plots (identification_plots.py).

The pure pipeline returns an :class:`~gcs_estimator.identification.results.IdentificationResult`; this
module decides the file layout.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from gcs_estimator.identification.dataset import FlightData
from gcs_estimator.identification.results import IdentificationResult
from gcs_estimator.outputs.results import estimates_document, write_json_atomic

ESTIMATES_FILE = "estimates.json"
TIMESERIES_FILE = "timeseries.csv"
_CSV_FMT = "%.10g"

# estimates.json "identified": name → attribute of IdentificationResult (3-tuples become name_x/y/z lists)
FIGURES = ("inertia_kg_m2", "mass_kg", "max_thrust_per_motor_n", "motor_time_constant_s", "damping_n_m_s_rad",
           "constant_torque_n_m", "inertia_per_max_thrust_m_s2", "mass_per_max_thrust_kg_per_n",
           "hover_thrust_fraction")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def estimates_json(res: IdentificationResult, meta: dict) -> dict:
    """The document: contract keys (NaN → null, valid false), then ``identified``, ``missing``, ``notes``."""
    wind = res.constant_torque_n_m
    doc = estimates_document(
        [e.value for e in res.inertia_kg_m2], res.mass_kg.value, [e.value for e in wind],
        [e.valid for e in res.inertia_kg_m2], res.mass_kg.valid, [e.valid for e in wind],
        std_inertia=[e.std for e in res.inertia_kg_m2], std_mass=res.mass_kg.std, std_wind=[e.std for e in wind])
    identified = {}
    for name in FIGURES:
        v = getattr(res, name)
        identified[name] = [e.as_dict() for e in v] if isinstance(v, tuple) else v.as_dict()
    if res.thrust_per_rpm2 is not None:                 # the rpm motor model's thrust scale k (N/rpm²)
        identified["thrust_per_rpm2"] = res.thrust_per_rpm2.as_dict()
    doc.update({"status": "completed", "identified": identified, "missing": list(res.missing),
                "notes": list(res.notes), "diagnostics": res.diagnostics, **meta})
    rot = res.rotational
    if rot is not None:
        doc["lag_profile"] = {"tau_s": rot.profile_tau_s, "cost": rot.profile_cost}
    return _jsonable(doc)


def write_estimates(out_dir: Path, res: IdentificationResult, meta: dict) -> Path:
    path = Path(out_dir) / ESTIMATES_FILE
    write_json_atomic(path, estimates_json(res, meta))
    return path


def timeseries_columns(data: FlightData, prep_command: np.ndarray | None, airborne: np.ndarray | None,
                       traces: dict) -> dict[str, np.ndarray]:
    """Column name → (N,) array. Interval traces (N − 1) sit on the row of their interval's start."""
    n = data.n
    nan = np.full(n, math.nan)
    cols = {"t_s": data.t_s}
    for j, ax in enumerate("pqr"):
        cols[f"{ax}_rad_s"] = data.gyro_rad_s[:, j]
    for j, ax in enumerate("xyz"):
        cols[f"accel_{ax}_m_s2"] = data.accel_m_s2[:, j]
    for j, ax in enumerate(("roll", "pitch", "yaw")):
        cols[f"{ax}_rad"] = data.attitude_rad[:, j] if data.attitude_rad is not None else nan
    cols["height_m"] = data.height_m if data.height_m is not None else nan
    cols["battery_v"] = data.voltage_v if data.voltage_v is not None else nan
    if prep_command is not None:
        for i in range(prep_command.shape[1]):
            cols[f"out{i + 1}_frac"] = prep_command[:, i]
    if data.rotor_rpm is not None:
        for i in range(data.rotor_rpm.shape[1]):
            cols[f"rotor{i + 1}_rpm"] = np.where(data.rotor_ok, data.rotor_rpm[:, i], math.nan)
    cols["airborne"] = airborne.astype(float) if airborne is not None else nan
    for name, v in traces.items():
        if name == "t_s":
            continue
        col = np.full(n, math.nan)
        col[:v.shape[0]] = v
        cols[name] = col
    return cols


def write_timeseries(out_dir: Path, cols: dict[str, np.ndarray]) -> Path:
    path = Path(out_dir) / TIMESERIES_FILE
    names = list(cols)
    data = np.column_stack([np.asarray(cols[k], dtype=float) for k in names])
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(names) + "\n")
        np.savetxt(f, data, fmt=_CSV_FMT, delimiter=",")
    return path


def summary_lines(res: IdentificationResult) -> list[str]:
    """What a person reads at the end of ``identify``: one line per figure."""
    lines = []

    def fmt(label, e, scale=1.0, unit=""):
        if not math.isfinite(e.value):
            return f"  {label:<26s} —  ({e.reason})"
        flag = "valid" if e.valid else f"not valid: {e.reason}"
        std = f" ± {e.std * scale:.3g}" if math.isfinite(e.std) and e.std > 0 else ""
        return f"  {label:<26s} {e.value * scale:.5g}{std} {unit} [{e.source}] {flag}"

    for j, ax in enumerate("xyz"):
        lines.append(fmt(f"I{ax}{ax} (kg·m²)", res.inertia_kg_m2[j]))
    lines.append(fmt("mass (kg)", res.mass_kg))
    if res.thrust_per_rpm2 is not None:
        lines.append(fmt("thrust per rpm² (N/rpm²)", res.thrust_per_rpm2))
    else:
        lines.append(fmt("max thrust / motor (N)", res.max_thrust_per_motor_n))
    lines.append(fmt("motor time constant (ms)", res.motor_time_constant_s, 1e3))
    lines.append(fmt("hover thrust fraction", res.hover_thrust_fraction))
    lines.append(fmt("mass / max thrust (kg/N)", res.mass_per_max_thrust_kg_per_n))
    for j, ax in enumerate("xyz"):
        lines.append(fmt(f"damping {ax} (N·m·s/rad)", res.damping_n_m_s_rad[j]))
    for j, ax in enumerate("xyz"):
        lines.append(fmt(f"constant torque {ax} (N·m)", res.constant_torque_n_m[j]))
    return lines
