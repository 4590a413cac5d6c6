"""PNG plots of a run, in the style of the paper's figures 3–8, made from ``timeseries.csv`` only.

Plotting lives apart from computation: this module reads files (or takes the arrays ``load_timeseries``
returns) and never imports the laws or the service. Matplotlib's Agg canvas, no pyplot (no global state,
no display needed).

Bounded memory whatever the run's length: the file is read block by block (``iter_timeseries``) into a
min/max :class:`~gcs_estimator.outputs.decimate.Envelope` of at most ``MAX_POINTS`` points per line, so
every peak stays visible; a run of up to ``MAX_POINTS`` rows is drawn point for point.

``make_plots(out_dir, truth)`` writes, where the data exist (a figure whose columns are all NaN is
skipped):

- ``attitude_tracking.png`` — desired vs actual roll φ, pitch θ, yaw ψ (deg) vs time (paper fig. 3)
- ``altitude_tracking.png`` — desired vs actual altitude z up (m)
- ``inertia_estimates.png`` — Ixx, Iyy, Izz estimate ± 2σ, the paper's gradient law (11) dashed, truth
- ``mass_estimate.png``     — mass estimate ± 2σ, the paper's law (13) dashed, truth (a step line)
- ``wind_estimate.png``     — wind torque estimate, FRD x/y/z (N·m), truth
- ``motors.png``            — applied (solid) and commanded (dashed) motor thrust fractions

``truth`` (optional, only known for simulated runs): ``{"inertia_kg_m2": [Ixx, Iyy, Izz],
"mass_kg": m or [(t_s, m), ...] (piecewise constant from each t_s), "wind_torque_n_m": [x, y, z]}``;
missing keys are simply not drawn.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Callable

import numpy as np
from matplotlib.figure import Figure

from gcs_estimator.outputs.decimate import MAX_POINTS, Envelope, rows_per_bucket
from gcs_estimator.outputs.run_files import TIMESERIES_FILE, count_rows, iter_timeseries

# estimate column -> its 1-sigma column: the ±2σ band is decimated as its own two series
BANDS = {"ixx_kg_m2": "ixx_std", "iyy_kg_m2": "iyy_std", "izz_kg_m2": "izz_std", "mass_kg": "mass_std",
         "wind_x_n_m": "wind_x_std", "wind_y_n_m": "wind_y_std", "wind_z_n_m": "wind_z_std"}
DPI = 110
_TRUTH_STYLE = dict(color="k", lw=1.2, ls=":", label="true")
_DESIRED_STYLE = dict(color="k", lw=0.9, ls="--", label="desired")   # drawn on top of the actual
_PAPER_STYLE = dict(color="tab:red", lw=1.0, ls="--", label="paper gradient law")


class PlotError(RuntimeError):
    """One or more figures failed; the message lists each. The others were still written."""


def _block_series(block: dict) -> dict[str, np.ndarray]:
    """The series drawn from a block of rows: every column but t_s, and each estimate's ∓2σ."""
    out = {c: v for c, v in block.items() if c != "t_s"}
    for est, std in BANDS.items():
        if est in block and std in block:
            out[f"{est}:lo"] = block[est] - 2.0 * block[std]
            out[f"{est}:hi"] = block[est] + 2.0 * block[std]
    return out


def envelope_of_file(path: Path, max_points: int = MAX_POINTS) -> Envelope | None:
    """timeseries.csv read block by block into an Envelope (None when it has no row)."""
    k = rows_per_bucket(count_rows(path), max_points)
    env = None
    for block in iter_timeseries(path):
        series = _block_series(block)
        if env is None:
            env = Envelope(series, k)
        env.add(block["t_s"], series)
    return env


def _view(ts) -> Envelope:
    """An Envelope as it is; {column: array} (``load_timeseries``) as its envelope."""
    if isinstance(ts, Envelope):
        return ts
    return Envelope.of_arrays(np.asarray(ts["t_s"], dtype=float), _block_series(ts))


def _new_figure(n_rows: int, title: str, height_per_row: float = 2.0) -> tuple[Figure, list]:
    fig = Figure(figsize=(8.0, 0.9 + height_per_row * n_rows), dpi=DPI, layout="constrained")
    axes = fig.subplots(n_rows, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t (s)")
    return fig, list(axes)


def _save(fig: Figure, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, format="png")
    os.replace(tmp, path)
    return path


def _truth_vec3(truth: dict | None, key: str) -> list[float] | None:
    if not truth or truth.get(key) is None:
        return None
    v = [float(x) for x in np.asarray(truth[key], dtype=float).reshape(-1)]
    if len(v) != 3:
        raise ValueError(f"truth[{key!r}]: expected 3 values, got {len(v)}")
    return v


def _mass_truth_steps(m, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, m) arrays for a step line: a scalar becomes constant; [(t, m), ...] holds each m from its t."""
    if np.ndim(m) == 0:
        return np.array([-math.inf, t_end]), np.array([float(m)] * 2)
    pts = sorted((float(t), float(v)) for t, v in m)
    t = np.array([p[0] for p in pts] + [max(t_end, pts[-1][0])])
    v = np.array([p[1] for p in pts] + [pts[-1][1]])
    return t, v


def _estimate_with_band(ax, ts: Envelope, est: str, label: str, color: str) -> None:
    ax.plot(*ts.series(est), color=color, lw=1.3, label=label)
    if ts.has(BANDS.get(est, "")) and f"{est}:lo" in ts.names:
        ax.fill_between(*ts.band(f"{est}:lo", f"{est}:hi"), color=color, alpha=0.2, lw=0, label="±2σ")


def _finish(ax, ylabel: str) -> None:
    ax.set_ylabel(ylabel)
    if ax.has_data():
        ax.legend(loc="best", fontsize="small")


def plot_attitude(ts: "Envelope | dict", truth: dict | None, path: Path) -> Path | None:
    axes_spec = [("roll φ (deg)", "phi_d_rad", "phi_rad"), ("pitch θ (deg)", "theta_d_rad", "theta_rad"),
                 ("yaw ψ (deg)", "psi_d_rad", "psi_rad")]
    ts = _view(ts)
    if not ts.has(*(c for _, d, a in axes_spec for c in (d, a))):
        return None
    fig, axes = _new_figure(3, "Attitude tracking")
    for ax, (ylabel, col_d, col_a) in zip(axes, axes_spec):
        t, a = ts.series(col_a)          # degrees are monotonic in radians: the extremes stay extremes
        ax.plot(t, np.degrees(a), color="tab:blue", lw=1.4, label="actual (filtered)")
        t, d = ts.series(col_d)
        ax.plot(t, np.degrees(d), **_DESIRED_STYLE)
        _finish(ax, ylabel)
    return _save(fig, path)


def plot_altitude(ts: "Envelope | dict", truth: dict | None, path: Path) -> Path | None:
    ts = _view(ts)
    if not ts.has("z_up_d_m", "z_up_m"):
        return None
    fig, (ax,) = _new_figure(1, "Altitude tracking", height_per_row=3.0)
    ax.plot(*ts.series("z_up_m"), color="tab:blue", lw=1.4, label="actual (filtered)")
    ax.plot(*ts.series("z_up_d_m"), **_DESIRED_STYLE)
    _finish(ax, "altitude z up (m)")
    return _save(fig, path)


def plot_inertia(ts: "Envelope | dict", truth: dict | None, path: Path) -> Path | None:
    names = [("Ixx", "ixx"), ("Iyy", "iyy"), ("Izz", "izz")]
    ts = _view(ts)
    if not ts.has(*(f"{c}_kg_m2" for _, c in names), *(f"{c}_paper" for _, c in names)):
        return None
    true_i = _truth_vec3(truth, "inertia_kg_m2")
    fig, axes = _new_figure(3, "Inertia estimates")
    for k, (ax, (label, c)) in enumerate(zip(axes, names)):
        est, paper = f"{c}_kg_m2", f"{c}_paper"
        if ts.has(est):
            _estimate_with_band(ax, ts, est, f"{label} estimate", "tab:blue")
        if ts.has(paper):
            ax.plot(*ts.series(paper), **_PAPER_STYLE)
        if true_i is not None:
            ax.axhline(true_i[k], **_TRUTH_STYLE)
        if not (ts.has(est) or ts.has(paper)):
            ax.text(0.5, 0.5, f"{label} not estimated", transform=ax.transAxes, ha="center", va="center")
            if true_i is not None:
                ax.set_ylim(0.5 * true_i[k], 1.5 * true_i[k])
        _finish(ax, f"{label} (kg·m²)")
    return _save(fig, path)


def plot_mass(ts: "Envelope | dict", truth: dict | None, path: Path) -> Path | None:
    ts = _view(ts)
    if not ts.has("mass_kg", "mass_paper"):
        return None
    fig, (ax,) = _new_figure(1, "Mass estimate", height_per_row=3.0)
    if ts.has("mass_kg"):
        _estimate_with_band(ax, ts, "mass_kg", "mass estimate", "tab:blue")
    if ts.has("mass_paper"):
        ax.plot(*ts.series("mass_paper"), **_PAPER_STYLE)
    if truth and truth.get("mass_kg") is not None and ts.n_rows:
        tt, mm = _mass_truth_steps(truth["mass_kg"], ts.t_max)
        tt = np.clip(tt, ts.t_min, None)
        ax.step(tt, mm, where="post", **_TRUTH_STYLE)
    _finish(ax, "mass m (kg)")
    return _save(fig, path)


def plot_wind(ts: "Envelope | dict", truth: dict | None, path: Path) -> Path | None:
    cols = [("x (roll)", "wind_x_n_m"), ("y (pitch)", "wind_y_n_m"), ("z (yaw)", "wind_z_n_m")]
    ts = _view(ts)
    if not ts.has(*(c for _, c in cols)):
        return None
    true_w = _truth_vec3(truth, "wind_torque_n_m")
    fig, axes = _new_figure(3, "Wind torque estimate (FRD body axes)")
    for k, (ax, (label, c)) in enumerate(zip(axes, cols)):
        _estimate_with_band(ax, ts, c, "estimate", "tab:blue")   # the band where the run has the std
        if true_w is not None:
            ax.axhline(true_w[k], **_TRUTH_STYLE)
        _finish(ax, f"τ_wind {label} (N·m)")
    return _save(fig, path)


def plot_motors(ts: "Envelope | dict", truth: dict | None, path: Path) -> Path | None:
    applied = [f"motor{i}_frac" for i in range(1, 5)]
    commanded = [f"cmd{i}_frac" for i in range(1, 5)]
    ts = _view(ts)
    if not ts.has(*applied, *commanded):
        return None
    fig, axes = _new_figure(4, "Motor thrusts (fraction of max thrust per motor)", height_per_row=1.5)
    for i, ax in enumerate(axes):
        ax.plot(*ts.series(applied[i]), color="tab:blue", lw=1.3, label="applied")
        ax.plot(*ts.series(commanded[i]), **{**_DESIRED_STYLE, "label": "commanded"})
        _finish(ax, f"motor {i + 1} (0..1)")
    return _save(fig, path)


PLOTS: dict[str, Callable[[Envelope | dict, dict | None, Path], Path | None]] = {
    "attitude_tracking.png": plot_attitude,
    "altitude_tracking.png": plot_altitude,
    "inertia_estimates.png": plot_inertia,
    "mass_estimate.png": plot_mass,
    "wind_estimate.png": plot_wind,
    "motors.png": plot_motors,
}


def make_plots(out_dir, truth: dict | None = None, ts: dict | None = None) -> list[Path]:
    """Write the PNGs for ``out_dir/timeseries.csv`` (read block by block; or the given ``ts`` arrays);
    return their paths.

    Every figure is attempted; if any failed, raises ``PlotError`` naming each after the rest are written.
    """
    out_dir = Path(out_dir)
    env = envelope_of_file(out_dir / TIMESERIES_FILE) if ts is None else (
        _view(ts) if len(ts.get("t_s", ())) else None)
    written: list[Path] = []
    errors: list[str] = []
    if env is None or not env.n_rows:
        return written
    ts = env
    for name, plot in PLOTS.items():
        try:
            p = plot(ts, truth, out_dir / name)
        except Exception as exc:    # noqa: BLE001 — one bad figure must not cost the others
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
        else:
            if p is not None:
                written.append(p)
    if errors:
        raise PlotError("; ".join(errors))
    return written
