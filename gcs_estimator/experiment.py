"""``gcs-estimator experiment``: start the simulated vehicle, fly one experiment, compare with the truth.

    gcs-estimator experiment NAME [--vehicle-config FILE] [--scenario FILE] --out DIR

1. The service binds a free loopback UDP port (``udpin:127.0.0.1:0``).
2. ``sim-vehicle --config FILE [--scenario S] --gcs udpout:127.0.0.1:PORT --lockstep --log-dir DIR/vehicle``
   starts as a subprocess (its stdout/stderr go to DIR/vehicle/stdout.txt, stderr.txt).
3. The service flies the experiment (service.py) and writes DIR/estimates.json and the rest.
4. The vehicle is stopped (SIGTERM, then SIGKILL) and its truth (DIR/vehicle/truth.json) is read.
5. Estimate vs truth is printed.

What the ground station learns from the vehicle file: only the airframe *geometry* an operator knows
(arm length, max thrust per motor, yaw moment coefficient, motor time constant) replaces the
``[airframe]`` of the service configuration; the file's mass and inertia are never passed on. The
truth (truth.json) is read only for the printed comparison and the plots, never by the laws.

When the experiment's ``rig_mode`` differs from the vehicle file's ``[rig] mode`` (e.g. free_inertia
on the default, educational vehicle), the vehicle is started from a copy with the mode replaced
(DIR/vehicle/vehicle.toml): the same airframe, flown free.

NAME ``paper`` runs pitch_inertia, roll_inertia, rig_inertia, mass_step and wind one after the other
(into DIR/NAME/) and prints one table: estimate, truth, error %, wall time, vehicle time.

``gcs_estimator`` never imports ``sim_vehicle``: the vehicle is a separate program found next to this
Python (``sim-vehicle``), else ``python -m sim_vehicle``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np

from .config import AirframeConfig, ConfigError, ServiceConfig, load_service_config
from .experiment_config import (CONFIGS_DIR, ExperimentConfig, dump_toml, load_experiment_config,
                                scenario_path, with_overrides)

__all__ = ["PAPER_EXPERIMENTS", "ExperimentResult", "ComparisonRow", "run_experiment", "run_paper",
           "format_table", "main_experiment", "airframe_from_vehicle_file", "read_truth"]

PAPER_EXPERIMENTS = ("pitch_inertia", "roll_inertia", "rig_inertia", "mass_step", "wind")
DEFAULT_VEHICLE = CONFIGS_DIR / "vehicle.toml"
DEFAULT_SERVICE = CONFIGS_DIR / "service.toml"
TRUTH_WAIT_S = 15.0
VEHICLE_MARGIN_S = 60.0     # the vehicle's own --duration-s: the flight + this (a safety stop only)
_REPORT_LABEL = {"ixx": "Ixx (kg·m²)", "iyy": "Iyy (kg·m²)", "izz": "Izz (kg·m²)", "mass": "mass (kg)",
                 "wind_x": "wind τx (N·m)", "wind_y": "wind τy (N·m)", "wind_z": "wind τz (N·m)"}


@dataclass(frozen=True)
class ComparisonRow:
    experiment: str
    quantity: str           # label, e.g. "Iyy (kg·m²)" or "mass before step (kg)"
    estimate: float
    truth: float
    valid: bool
    wall_time_s: float
    sim_time_s: float

    @property
    def error_pct(self) -> float:
        if not (math.isfinite(self.estimate) and math.isfinite(self.truth)) or self.truth == 0.0:
            return math.nan
        return 100.0 * (self.estimate - self.truth) / abs(self.truth)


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


# --- vehicle file: geometry only ------------------------------------------------------------------
def _read_toml(path: Path, what: str) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as exc:
        raise ConfigError(f"{what} {path}: cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path}: invalid TOML: {exc}") from None


def airframe_from_vehicle_file(doc: dict, path: Path) -> AirframeConfig:
    """The operator-known geometry of a vehicle TOML (contract keys); never its mass or inertia."""
    v = doc.get("vehicle")
    if not isinstance(v, dict):
        raise ConfigError(f"{path}: missing section [vehicle]")
    try:
        return AirframeConfig(arm_length_m=float(v["arm_length_m"]),
                              max_thrust_per_motor_n=float(v["max_thrust_per_motor_n"]),
                              yaw_moment_per_thrust_m=float(v["yaw_moment_per_thrust_m"]),
                              motor_time_constant_s=float(v.get("motor_time_constant_s", 0.015)))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: [vehicle] geometry key missing or not a number: {exc}") from None


def read_truth(path: Path) -> dict:
    """truth.json → the truth dict of results/plots: inertia, mass steps [(t, m)], wind (FRD body)."""
    d = json.loads(Path(path).read_text(encoding="utf-8"))
    m0 = float(d["vehicle"]["mass_kg"])
    steps = [(0.0, m0)]
    m = m0
    for ev in sorted(d.get("scenario", {}).get("events", []), key=lambda e: e["t_s"]):
        m += float(ev["add_mass_kg"])
        steps.append((float(ev["t_s"]), m))
    return {"inertia_kg_m2": [float(x) for x in d["vehicle"]["inertia_kg_m2"]],
            "mass_kg": steps if len(steps) > 1 else m0,
            "wind_torque_n_m": [float(x) for x in d.get("scenario", {}).get("wind_torque_n_m", [0, 0, 0])],
            "rig_mode": d.get("rig", {}).get("mode")}


def _mass_at(truth: dict, t_s: float) -> float:
    m = truth["mass_kg"]
    if np.ndim(m) == 0:
        return float(m)
    val = m[0][1]
    for t, v in m:
        if t <= t_s:
            val = v
    return float(val)


def sim_vehicle_command() -> list[str]:
    exe = Path(sys.executable).with_name("sim-vehicle")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("sim-vehicle")
    return [found] if found else [sys.executable, "-m", "sim_vehicle"]


def _stop(proc: subprocess.Popen, timeout_s: float = 5.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            return proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait(timeout=timeout_s)
    return proc.returncode


# --- one experiment -------------------------------------------------------------------------------
def prepare(name_or_file, vehicle_config=None, scenario=None, duration_s=None, service_config=None,
            out_dir: Path | None = None) -> tuple[ExperimentConfig, ServiceConfig, Path, Path | None]:
    """(experiment, service config for this airframe, vehicle file to start, scenario file)."""
    exp = load_experiment_config(name_or_file)
    if duration_s is not None:
        exp = with_overrides(exp, {"experiment.duration_s": float(duration_s)})
    veh_path = Path(vehicle_config) if vehicle_config else DEFAULT_VEHICLE
    doc = _read_toml(veh_path, "vehicle config")
    svc = load_service_config(service_config or DEFAULT_SERVICE)
    svc = dataclasses.replace(svc, airframe=airframe_from_vehicle_file(doc, veh_path),
                              link=dataclasses.replace(svc.link, connect="udpin:127.0.0.1:0"))
    rig = doc.get("rig", {}).get("mode", "educational") if isinstance(doc.get("rig"), dict) else "educational"
    if rig != exp.experiment.rig_mode and out_dir is not None:
        derived = dict(doc)
        derived["rig"] = {**doc.get("rig", {}), "mode": exp.experiment.rig_mode}
        vdir = out_dir / "vehicle"
        vdir.mkdir(parents=True, exist_ok=True)
        veh_derived = vdir / "vehicle.toml"
        veh_derived.write_text(f"# {veh_path} with [rig] mode = {exp.experiment.rig_mode!r} "
                               f"(experiment {exp.name})\n" + dump_toml(derived), encoding="utf-8")
        veh_path = veh_derived
    scen = Path(scenario) if scenario else scenario_path(exp)
    if scen is not None and not scen.exists():
        raise ConfigError(f"scenario {scen}: no such file")
    return exp, svc, veh_path, scen


def run_experiment(name_or_file, out_dir, *, vehicle_config=None, scenario=None, duration_s=None, seed=None,
                   service_config=None, dashboard: str = "off", progress: TextIO | None = sys.stdout,
                   vehicle_args: tuple[str, ...] = (), lockstep: bool = True) -> ExperimentResult:
    """Start sim-vehicle (lockstep; ``lockstep=False``: real time, e.g. for latency benches), fly the
    experiment, stop the vehicle, compare with the truth."""
    from .service import Service

    t_begin = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exp, svc, veh_path, scen = prepare(name_or_file, vehicle_config, scenario, duration_s, service_config, out)
    vdir = out / "vehicle"
    vdir.mkdir(parents=True, exist_ok=True)
    truth_file = vdir / "truth.json"
    if truth_file.exists():
        truth_file.unlink()
    service = Service(exp, svc, out, dashboard=dashboard, progress=progress,
                      meta={"command": "experiment", "vehicle_config": str(veh_path),
                            "scenario": str(scen) if scen else None})
    port = service.local_address[1]
    args = [*sim_vehicle_command(), "--config", str(veh_path), "--gcs", f"udpout:127.0.0.1:{port}",
            "--lockstep" if lockstep else "--realtime",
            "--log-dir", str(vdir), "--duration-s", repr(exp.experiment.duration_s + VEHICLE_MARGIN_S)]
    if scen is not None:
        args += ["--scenario", str(scen)]
    if seed is not None:
        args += ["--seed", str(int(seed))]
    args += share_recording(service, dashboard, vdir)
    args += list(vehicle_args)
    with open(vdir / "stdout.txt", "wb") as so, open(vdir / "stderr.txt", "wb") as se:
        vehicle = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=so, stderr=se)
    code = None
    try:
        deadline = time.monotonic() + TRUTH_WAIT_S
        while not truth_file.exists():
            if vehicle.poll() is not None:
                err = (vdir / "stderr.txt").read_text(errors="replace").strip().splitlines()
                raise ConfigError(f"sim-vehicle exited with code {vehicle.returncode}: "
                                  f"{err[-1] if err else 'no message'}")
            if time.monotonic() > deadline:
                raise ConfigError(f"sim-vehicle wrote no {truth_file} within {TRUTH_WAIT_S:g} s")
            time.sleep(0.02)
        truth = read_truth(truth_file)
        service.truth = {k: v for k, v in truth.items() if k != "rig_mode"}
        summary = service.run()
    finally:
        if service.link.status.value != "closed":
            service.link.close(disarm=False)
        code = _stop(vehicle)
    merge_truth_recording(service, vdir, progress)
    try:
        truth = read_truth(truth_file)
    except (OSError, ValueError, KeyError):
        pass
    est = json.loads((out / "estimates.json").read_text(encoding="utf-8"))
    rows = comparison_rows(exp, est, truth, out, summary.wall_time_s, summary.sim_time_s)
    return ExperimentResult(exp.name, out, summary.status, summary.reason, rows, truth, est,
                            summary.wall_time_s, summary.sim_time_s, time.perf_counter() - t_begin, code, summary)


TRUTH_RRD = "truth.rrd"


def share_recording(service, dashboard: str, vdir: Path) -> list[str]:
    """The simulator logs its truth (/truth/...) into the dashboard's recording (docs/dashboard.md).

    This process owns the recording id: the service's Dashboard and ``sim-vehicle --rerun-recording-id`` get
    the same one. The vehicle saves DIR/vehicle/truth.rrd (merged into DIR/dashboard.rrd at the end, see
    :func:`merge_truth_recording`); in "spawn"/"web" mode it also streams to the dashboard's viewer (the
    port is chosen here, before either starts). Returns the vehicle's extra arguments ([] without Rerun)."""
    import importlib.util
    import uuid

    if importlib.util.find_spec("rerun") is None:
        return []
    rid = f"{service.exp_cfg.name}-{uuid.uuid4().hex[:12]}"
    opts: dict = {"recording_id": rid, "truth_in_recording": True}
    args = ["--rerun-recording-id", rid, "--rerun-save", str(vdir / TRUTH_RRD)]
    if dashboard != "off":
        from .dashboard import free_loopback_port
        opts["grpc_port"] = port = free_loopback_port()
        args += ["--rerun-connect", f"rerun+http://127.0.0.1:{port}/proxy"]
    service.dashboard_options.update(opts)
    return args


def merge_truth_recording(service, vdir: Path, progress: TextIO | None) -> None:
    """DIR/dashboard.rrd += DIR/vehicle/truth.rrd (the same recording id: one recording)."""
    dash_rrd, truth_rrd = service.out_dir / "dashboard.rrd", vdir / TRUTH_RRD
    if "recording_id" not in service.dashboard_options or not (dash_rrd.is_file() and truth_rrd.is_file()):
        return
    try:
        from .dashboard import merge_into
        merge_into(dash_rrd, truth_rrd)
    except Exception as exc:  # noqa: BLE001 — the results are complete without it
        if progress is not None:
            print(f"dashboard: the vehicle's truth was not merged into {dash_rrd}: {exc}", file=progress)


def comparison_rows(exp: ExperimentConfig, est: dict, truth: dict, out: Path, wall_s: float,
                    sim_s: float) -> list[ComparisonRow]:
    rows = []
    t_start = est.get("t_start_s") or 0.0

    def num(x) -> float:
        return math.nan if x is None else float(x)

    for key in exp.experiment.report:
        if key in ("ixx", "iyy", "izz"):
            k = ("ixx", "iyy", "izz").index(key)
            rows.append(ComparisonRow(exp.name, _REPORT_LABEL[key], num(est["inertia_kg_m2"][k]),
                                      truth["inertia_kg_m2"][k], est["valid"]["inertia_kg_m2"][k], wall_s, sim_s))
        elif key.startswith("wind"):
            k = "xyz".index(key[-1])
            rows.append(ComparisonRow(exp.name, _REPORT_LABEL[key], num(est["wind_torque_n_m"][k]),
                                      truth["wind_torque_n_m"][k], est["valid"]["wind_torque_n_m"][k], wall_s, sim_s))
        elif key == "mass":
            m = truth["mass_kg"]
            t_end = t_start + sim_s
            label = _REPORT_LABEL[key]
            if np.ndim(m) != 0:
                # the estimate just before each step that happened during the flight (from the time series)
                from .results import load_timeseries
                ts = load_timeseries(out / "timeseries.csv")
                for t_ev, _ in m[1:]:
                    i = int(np.searchsorted(ts["t_s"], t_ev)) - 1
                    if t_ev < t_end and i >= 0:
                        rows.append(ComparisonRow(exp.name, f"mass before the step at {t_ev:g} s (kg)",
                                                  float(ts["mass_kg"][i]), _mass_at(truth, t_ev - 1e-6),
                                                  True, wall_s, sim_s))
                        label = "mass after the step (kg)"
            rows.append(ComparisonRow(exp.name, label, num(est["mass_kg"]), _mass_at(truth, t_end),
                                      est["valid"]["mass_kg"], wall_s, sim_s))
    return rows


def format_table(rows: list[ComparisonRow], results: list[ExperimentResult] | None = None) -> str:
    head = f"{'experiment':<14s} {'quantity':<34s} {'estimate':>11s} {'truth':>11s} {'error %':>8s} " \
           f"{'valid':>5s} {'wall s':>7s} {'sim s':>7s} {'× real':>6s}"
    lines = [head, "-" * len(head)]
    for r in rows:
        rtf = r.sim_time_s / r.wall_time_s if r.wall_time_s > 0 else math.nan
        err = f"{r.error_pct:+8.2f}" if math.isfinite(r.error_pct) else f"{'—':>8s}"
        lines.append(f"{r.experiment:<14s} {r.quantity:<34s} {r.estimate:11.6g} {r.truth:11.6g} {err} "
                     f"{'yes' if r.valid else 'no':>5s} {r.wall_time_s:7.1f} {r.sim_time_s:7.1f} {rtf:6.1f}")
    for res in results or ():
        if res.status != "completed":
            lines.append(f"{res.name}: {res.status}: {res.reason}")
    return "\n".join(lines)


def run_paper(out_dir, *, vehicle_config=None, duration_s=None, seed=None, service_config=None,
              dashboard: str = "off", progress: TextIO | None = sys.stdout,
              names: tuple[str, ...] = PAPER_EXPERIMENTS) -> list[ExperimentResult]:
    out = Path(out_dir)
    results = []
    for name in names:
        if progress is not None:
            print(f"=== {name} ===", file=progress, flush=True)
        results.append(run_experiment(name, out / name, vehicle_config=vehicle_config, duration_s=duration_s,
                                      seed=seed, service_config=service_config, dashboard=dashboard,
                                      progress=progress))
    return results


def main_experiment(args) -> int:
    progress = None if args.quiet else sys.stdout
    if args.name == "paper":
        if args.scenario:
            raise ConfigError("--scenario: not with NAME 'paper' (each experiment brings its own scenario)")
        results = run_paper(args.out, vehicle_config=args.vehicle_config, duration_s=args.duration_s,
                            seed=args.seed, service_config=args.service_config, dashboard=args.dashboard,
                            progress=progress)
    else:
        results = [run_experiment(args.name, args.out, vehicle_config=args.vehicle_config, scenario=args.scenario,
                                  duration_s=args.duration_s, seed=args.seed, service_config=args.service_config,
                                  dashboard=args.dashboard, progress=progress)]
    rows = [r for res in results for r in res.rows]
    table = format_table(rows, results)
    print(table, flush=True)
    try:
        (Path(args.out) / "comparison.txt").write_text(table + "\n", encoding="utf-8")
    except OSError:
        pass
    return 0 if all(r.status == "completed" for r in results) else 1


if __name__ == "__main__":  # pragma: no cover
    from .cli import main
    sys.exit(main(["experiment", *sys.argv[1:]]))
