"""PNG plots of ``gcs-estimator identify`` (Matplotlib's Agg canvas, no pyplot), from the time-series columns
and the result:

- ``identification_fit.png`` — per axis, the filtered torque the identified model needs (I ω̇ + ω×Iω + Dω + b)
  against the filtered torque the motor outputs gave (B·f(lag(u))), both per max thrust; last row the lift
  (specific force up, measured and modelled); rows not used by the fit greyed out;
- ``identification_lag.png`` — the separable least-squares profile: residual cost against the motor time
  constant, the chosen τ marked.

Long logs are drawn through the min/max envelope of outputs/decimate.py (at most ``MAX_POINTS`` points per
line, every bucket's extremes kept), as the run plots are.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gcs_estimator.outputs.decimate import Envelope

DPI = 110
MAX_POINTS = 6000


def _fit_envelope(cols: dict[str, np.ndarray]) -> Envelope:
    """The drawn series: each fit row where used (else NaN), the outputs' torque where not used."""
    t = cols["t_s"] - cols["t_s"][0]
    used = cols.get("used", np.ones_like(t)) > 0.5
    series = {}
    for k in "xyz":
        out, mod = cols[f"output_torque_{k}_per_tmax_m"], cols[f"model_torque_{k}_per_tmax_m"]
        series[f"out_{k}"], series[f"mod_{k}"] = np.where(used, out, np.nan), np.where(used, mod, np.nan)
        series[f"unused_{k}"] = np.where(used, np.nan, out)
    series["lift"] = np.where(used, cols["specific_force_up_m_s2"], np.nan)
    series["mod_lift"] = np.where(used, cols["model_specific_force_up_m_s2"], np.nan)
    return Envelope.of_arrays(t, series, max_points=MAX_POINTS)


def plot_fit(out_dir: Path, cols: dict[str, np.ndarray]) -> Path | None:
    if "model_torque_x_per_tmax_m" not in cols:
        return None
    env = _fit_envelope(cols)
    fig = Figure(figsize=(9.0, 9.0), dpi=DPI, layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    fig.suptitle("identification fit (filtered; grey: rows not used)")
    for j, (ax, name) in enumerate(zip(axes[:3], ("roll x", "pitch y", "yaw z"))):
        k = "xyz"[j]
        ax.plot(*env.series(f"out_{k}"), lw=0.9, label="from the outputs B·f(u)")
        ax.plot(*env.series(f"mod_{k}"), lw=0.9, ls="--", label="model (I ω̇ + ω×Iω + D ω + b)")
        ax.plot(*env.series(f"unused_{k}"), lw=0.6, color="0.7")
        ax.set_ylabel(f"{name} torque / T_max (m)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[3].plot(*env.series("lift"), lw=0.9, label="measured −f_z")
    axes[3].plot(*env.series("mod_lift"), lw=0.9, ls="--", label="(T_max/m)·Σ f(u)")
    axes[3].set_ylabel("specific force up (m/s²)")
    axes[3].set_xlabel("time since the log's first IMU sample (s)")
    axes[3].legend(loc="upper right", fontsize=8)
    axes[3].grid(True, alpha=0.3)
    path = Path(out_dir) / "identification_fit.png"
    fig.savefig(path)
    return path


def plot_lag(out_dir: Path, tau_grid_s: np.ndarray, cost: np.ndarray, tau_s: float) -> Path | None:
    if tau_grid_s is None or len(tau_grid_s) < 2:
        return None
    fig = Figure(figsize=(7.0, 4.0), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    ax.plot(np.asarray(tau_grid_s) * 1e3, cost, "o-", ms=3)
    if math.isfinite(tau_s):
        ax.axvline(tau_s * 1e3, color="k", ls="--", lw=0.9, label=f"τ = {tau_s * 1e3:.1f} ms")
        ax.legend()
    ax.set_xlabel("motor time constant τ (ms)")
    ax.set_ylabel("weighted residual sum of squares")
    ax.set_title("separable least squares: profile over τ")
    ax.grid(True, alpha=0.3)
    path = Path(out_dir) / "identification_lag.png"
    fig.savefig(path)
    return path
