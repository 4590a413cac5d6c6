"""``gcs-estimator experiment``: start the simulated vehicle, fly one experiment, compare with the truth.

    gcs-estimator experiment NAME [--vehicle-config FILE] [--scenario FILE] --out DIR

1. The service binds a free loopback UDP port (``udpin:127.0.0.1:0``).
2. ``sim-vehicle --config FILE [--scenario S] --gcs udpout:127.0.0.1:PORT --lockstep --log-dir DIR/vehicle``
   starts as a subprocess (its stdout/stderr go to DIR/vehicle/stdout.txt, stderr.txt).
3. The service flies the experiment (service.py) and writes DIR/estimates.json and the rest.
4. The vehicle is stopped (SIGTERM, then SIGKILL) and its truth (DIR/vehicle/truth.json) is read.
5. Estimate vs truth is printed.

What the ground station learns from the vehicle file: only what an operator knows of the airframe — its
*geometry* (arm length, max thrust per motor, yaw moment coefficient, motor time constant) and, for a
realistic vehicle, its motor model and battery (the thrust curve, whether ACTUATOR_OUTPUT_STATUS carries
commands, the full-pack voltage: config/vehicle_file.py) — replaces the ``[airframe]`` of the service
configuration; the file's mass and inertia are never passed on. The
truth (truth.json) is read only for the printed comparison and the plots, never by the laws.

When the experiment's ``rig_mode`` differs from the vehicle file's ``[rig] mode`` (e.g. free_inertia
on the default, educational vehicle), the vehicle is started from a copy with the mode replaced
(DIR/vehicle/vehicle.toml): the same airframe, flown free.

Who flies (``--flown-by``): ``"ours"`` (the default for one experiment) flies the experiment file as it
is (the shipped files: our lag-aware identifiers); ``"paper"`` flies the paper's gradient law in the loop
being identified — ``[inertia] flown_by = "paper"`` (eq. 10–11) when the experiment reports an inertia,
``[altitude] flown_by = "paper"`` (eq. 12–13) when it reports the mass — while our identifier runs
passively on the same flight; the run's experiment.toml records what flew. Wind has one law (the MRAC,
eq. 14–18 with corrected signs) either way.

NAME ``paper`` runs pitch_inertia, roll_inertia, rig_inertia, mass_step and wind one after the other
(into DIR/NAME/), by default flown by the paper's laws, and prints one table (summary.py): truth,
the paper's law, ours, their errors, validity, wall time, vehicle time; also DIR/summary.txt and
DIR/summary.json.

Progress: on a terminal the service's per-second progress line overwrites itself (``\r``); otherwise
(a pipe, a file) one line per ~10 s of vehicle time and per phase change is printed
(:class:`ProgressThrottle`). ``--quiet``: none.

``gcs_estimator`` never imports ``sim_vehicle``: the vehicle is a separate program found next to this
Python (``sim-vehicle``), else ``python -m sim_vehicle``.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TextIO

from gcs_estimator.config.service import ConfigError, ServiceConfig, load_service_config, signing_key_choice
from gcs_estimator.config.experiment import (CONFIGS_DIR, FLOWN_BY, ExperimentConfig, load_experiment_config,
                                             scenario_path, with_overrides)
from gcs_estimator.config.vehicle_file import read_vehicle_file, with_rig_mode
from gcs_estimator.link.link_signing import signing_from_file
from gcs_estimator.runtime.experiment_report import (ExperimentResult, comparison_rows, flight_safety,
                                                     read_truth, write_report)
from gcs_estimator.runtime.progress import ProgressThrottle, _progress_stream

__all__ = ["PAPER_EXPERIMENTS", "FLOWN_BY", "run_experiment", "run_paper", "flown_by_overrides", "prepare",
           "main_experiment"]

PAPER_EXPERIMENTS = ("pitch_inertia", "roll_inertia", "rig_inertia", "mass_step", "wind")
DEFAULT_VEHICLE = CONFIGS_DIR / "vehicle.toml"
DEFAULT_SERVICE = CONFIGS_DIR / "service.toml"
TRUTH_WAIT_S = 15.0
VEHICLE_MARGIN_S = 60.0     # the vehicle's own --duration-s: the flight + this (a safety stop only)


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


# --- who flies --------------------------------------------------------------------------------------
def flown_by_overrides(exp: ExperimentConfig, flown_by: str) -> dict:
    """The experiment-file overrides that make ``flown_by`` fly (see the module docstring).

    "ours": none (the file as it is). "paper": the paper's gradient law in the loop being identified:
    ``inertia.flown_by = "paper"`` when an inertia is reported, ``altitude.flown_by = "paper"`` when
    the mass is; the other loop and the wind MRAC (one law) are left as the file has them."""
    if flown_by not in FLOWN_BY:
        raise ConfigError(f"--flown-by {flown_by!r}: expected one of {', '.join(FLOWN_BY)}")
    if flown_by == "ours":
        return {}
    report = set(exp.experiment.report)
    ov = {}
    if exp.inertia is not None and report & {"ixx", "iyy", "izz"}:
        ov["inertia.flown_by"] = "paper"
    if "mass" in report:
        ov["altitude.flown_by"] = "paper"
    return ov


def flown_laws(exp: ExperimentConfig) -> dict:
    """What flew each loop, for the table's summary.json."""
    if exp.inertia is not None:
        att = ("paper eq. 10–11 (gradient); ours passive" if exp.inertia.flown_by == "paper"
               else "ours (eq. 10 + lag-aware identifier)")
    else:
        att = "MRAC eq. 14–18 (signs corrected)"
    alt = ("paper eq. 12–13 (gradient); ours passive" if exp.altitude.flown_by == "paper"
           else "ours (eq. 12 + lag-aware identifier)")
    return {"attitude": att, "altitude": alt}


# --- one experiment -------------------------------------------------------------------------------
def prepare(name_or_file, vehicle_config=None, scenario=None, duration_s=None, service_config=None,
            out_dir: Path | None = None, flown_by: str = "ours"
            ) -> tuple[ExperimentConfig, ServiceConfig, Path, Path | None]:
    """(experiment, service config for this airframe, vehicle file to start, scenario file)."""
    exp = load_experiment_config(name_or_file)
    ov = flown_by_overrides(exp, flown_by)
    if duration_s is not None:
        ov["experiment.duration_s"] = float(duration_s)
    if ov:
        exp = with_overrides(exp, ov)
    veh_path = Path(vehicle_config) if vehicle_config else DEFAULT_VEHICLE
    vf = read_vehicle_file(veh_path)        # the geometry and rig mode only (never mass or inertia)
    svc = load_service_config(service_config or DEFAULT_SERVICE)
    svc = dataclasses.replace(svc, airframe=vf.airframe,
                              link=dataclasses.replace(svc.link, connect="udpin:127.0.0.1:0"))
    if vf.rig_mode != exp.experiment.rig_mode and out_dir is not None:
        vdir = out_dir / "vehicle"
        vdir.mkdir(parents=True, exist_ok=True)
        veh_path = vdir / "vehicle.toml"
        veh_path.write_text(with_rig_mode(vf, exp.experiment.rig_mode, f"experiment {exp.name}"), encoding="utf-8")
    scen = Path(scenario) if scenario else scenario_path(exp)
    if scen is not None and not scen.exists():
        raise ConfigError(f"scenario {scen}: no such file")
    return exp, svc, veh_path, scen


def run_experiment(name_or_file, out_dir, *, vehicle_config=None, scenario=None, duration_s=None, seed=None,
                   service_config=None, dashboard: str = "off", progress: TextIO | None = sys.stdout,
                   vehicle_args: tuple[str, ...] = (), lockstep: bool = True,
                   flown_by: str = "ours", signing_key_file=None) -> ExperimentResult:
    """Start sim-vehicle (lockstep; ``lockstep=False``: real time, e.g. for latency benches), fly the
    experiment with ``flown_by`` ("ours" | "paper", :func:`flown_by_overrides`), stop the vehicle,
    compare with the truth."""
    from gcs_estimator.runtime.service import Service

    t_begin = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exp, svc, veh_path, scen = prepare(name_or_file, vehicle_config, scenario, duration_s, service_config, out,
                                       flown_by=flown_by)
    # --signing-key wins over the service config's [link] signing_key_file; the vehicle reads the same file
    signing_key_file, label = signing_key_choice(signing_key_file, svc)
    signing = signing_from_file(signing_key_file, label)
    vdir = out / "vehicle"
    vdir.mkdir(parents=True, exist_ok=True)
    truth_file = vdir / "truth.json"
    if truth_file.exists():
        truth_file.unlink()
    service = Service(exp, svc, out, dashboard=dashboard, progress=progress,
                      meta={"command": "experiment", "vehicle_config": str(veh_path),
                            "scenario": str(scen) if scen else None, "flown_by": flown_by,
                            "flown": flown_laws(exp), "signing": signing_key_file is not None},
                      signing=signing)
    port = service.local_address[1]
    args = [*sim_vehicle_command(), "--config", str(veh_path), "--gcs", f"udpout:127.0.0.1:{port}",
            "--lockstep" if lockstep else "--realtime",
            "--log-dir", str(vdir), "--duration-s", repr(exp.experiment.duration_s + VEHICLE_MARGIN_S)]
    if scen is not None:
        args += ["--scenario", str(scen)]
    if seed is not None:
        args += ["--seed", str(int(seed))]
    if signing_key_file is not None:      # the vehicle reads the same file
        args += ["--signing-key", str(signing_key_file)]
    args += share_recording(service, dashboard, vdir)
    args += list(vehicle_args)
    summary, code, truth = _fly_against(service, args, vdir, truth_file)
    merge_truth_recording(service, vdir, progress)
    try:
        truth = read_truth(truth_file)
    except (OSError, ValueError, KeyError):
        pass
    est = json.loads((out / "estimates.json").read_text(encoding="utf-8"))
    rows = comparison_rows(exp, est, truth, out, summary.wall_time_s, summary.sim_time_s)
    return ExperimentResult(exp.name, out, summary.status, summary.reason, rows, truth, est,
                            summary.wall_time_s, summary.sim_time_s, time.perf_counter() - t_begin, code, summary,
                            extra=flight_safety(exp, out), flown_by=flown_by, flown=flown_laws(exp))


def _fly_against(service, args: list[str], vdir: Path, truth_file: Path):
    """Start the vehicle (``args``), wait for its truth file, run the service against it, stop the vehicle.
    Returns (the service's RunSummary, the vehicle's exit code, the truth read before the flight)."""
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
    return summary, code, truth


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
        from gcs_estimator.outputs.dashboard import free_loopback_port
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
        from gcs_estimator.outputs.dashboard import merge_into
        from gcs_estimator.outputs.dashboard_layout import make_blueprint
        merge_into(dash_rrd, truth_rrd, blueprint=make_blueprint(service.exp_cfg.experiment.rig_mode))
    except Exception as exc:  # noqa: BLE001 — the results are complete without it
        if progress is not None:
            print(f"dashboard: the vehicle's truth was not merged into {dash_rrd}: {exc}", file=progress)


def run_paper(out_dir, *, vehicle_config=None, duration_s=None, seed=None, service_config=None,
              dashboard: str = "off", progress: TextIO | None = sys.stdout,
              names: tuple[str, ...] = PAPER_EXPERIMENTS, flown_by: str = "paper",
              results: list | None = None, signing_key_file=None) -> list[ExperimentResult]:
    """Fly ``names`` (experiment names or files) one after the other into DIR/<stem>/.

    Results are appended to ``results`` as each flight ends (so a caller keeps the finished ones
    if a later one raises); an interrupted flight (Ctrl-C) ends the set."""
    out = Path(out_dir)
    results = [] if results is None else results
    for name in names:
        if progress is not None:
            if isinstance(progress, ProgressThrottle):
                progress.close_line()
            print(f"=== {Path(str(name)).stem} ({flown_by} in the loop) ===", file=progress, flush=True)
        results.append(run_experiment(name, out / Path(str(name)).stem, vehicle_config=vehicle_config,
                                      duration_s=duration_s, seed=seed, service_config=service_config,
                                      dashboard=dashboard, progress=progress, flown_by=flown_by,
                                      signing_key_file=signing_key_file))
        if results[-1].status == "interrupted":
            break
    return results


def main_experiment(args) -> int:
    t0 = time.perf_counter()
    paper_set = args.name == "paper"
    flown_by = args.flown_by or ("paper" if paper_set else "ours")
    if flown_by not in FLOWN_BY:
        raise ConfigError(f"--flown-by {flown_by!r}: expected one of {', '.join(FLOWN_BY)}")
    progress = None if args.quiet else _progress_stream(sys.stdout, paper_set)
    if paper_set and args.scenario:
        raise ConfigError("--scenario: not with NAME 'paper' (each experiment brings its own scenario)")
    results: list[ExperimentResult] = []
    try:
        if paper_set:
            run_paper(args.out, vehicle_config=args.vehicle_config, duration_s=args.duration_s,
                      seed=args.seed, service_config=args.service_config, dashboard=args.dashboard,
                      progress=progress, flown_by=flown_by, results=results,
                      signing_key_file=getattr(args, "signing_key", None))
        else:
            results.append(run_experiment(args.name, args.out, vehicle_config=args.vehicle_config,
                                          scenario=args.scenario, duration_s=args.duration_s, seed=args.seed,
                                          service_config=args.service_config, dashboard=args.dashboard,
                                          progress=progress, flown_by=flown_by,
                                          signing_key_file=getattr(args, "signing_key", None)))
    finally:  # the finished experiments' table survives a Ctrl-C or a crash in a later one
        if results:
            if isinstance(progress, ProgressThrottle):
                progress.close_line()
                print("", file=progress, flush=True)
            table = write_report(results, args.out, time.perf_counter() - t0)
            print(table, flush=True)
    return 0 if all(r.status == "completed" for r in results) else 1
