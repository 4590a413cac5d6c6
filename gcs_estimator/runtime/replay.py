"""``gcs-estimator replay FILE.tlog --experiment NAME --out DIR``: re-run filtering + identification offline.

The telemetry log (``telemetry.tlog``, written by the link during a run) holds every message received
from the vehicle, in arrival order. Replay feeds the vehicle's messages (system 1) through a fresh
:class:`~gcs_estimator.link.telemetry.TelemetryAssembler` — the same rejection rules, with dt_min_s/dt_max_s
from the service configuration — tracks the armed flag from the vehicle's HEARTBEATs as the live link
does, and runs the same :class:`~gcs_estimator.runtime.step_processor.StepProcessor` (filters → flight → mixer) on
every accepted step. Everything the laws use is in the log: attitude, rates, position and the thrusts
the vehicle applied (ACTUATOR_OUTPUT_STATUS); the references are functions of the flight time (and
of the logged position). So the replay recomputes the live estimates — bit for bit when the
experiment and service configuration are the ones flown (the run's DIR/experiment.toml and
DIR/service.toml; ``--service-config`` defaults to the service.toml beside the log).

Outputs are those of a live run (estimates.json, timeseries.csv, run.log, plots, dashboard.rrd) plus a
copy of the log as DIR/telemetry.tlog. The commands recomputed here are not sent anywhere.
"""

from __future__ import annotations

import math
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from pymavlink.dialects.v20 import common as mavlink2

from gcs_estimator.config.service import ConfigError, ServiceConfig
from gcs_estimator.config.experiment import ExperimentConfig
from gcs_estimator.config.load import load_configs
from gcs_estimator.control.step_io import Estimates
from gcs_estimator.outputs.records import Event, RowBuffer, event_emitter
from gcs_estimator.outputs.results import RunResults
from gcs_estimator.runtime.step_processor import StepProcessor, estimates_extra, format_progress, open_dashboard, write_effective_configs
from gcs_estimator.link.telemetry import ACCEPTED, TelemetryAssembler
from gcs_estimator.link.tlog import iter_tlog

__all__ = ["replay", "ReplaySummary", "main_replay"]

_VEHICLE_SYSTEM_ID = 1
_MSG_ID_HEARTBEAT = 0
_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED


@dataclass
class ReplaySummary:
    status: str
    reason: str
    estimates: Estimates
    sim_time_s: float
    wall_time_s: float
    steps: int
    messages: int
    rejects: dict


def replay(tlog_path, exp_cfg: ExperimentConfig, svc_cfg: ServiceConfig, out_dir, *,
           progress: TextIO | None = sys.stdout, truth: dict | None = None) -> ReplaySummary:
    tlog_path = Path(tlog_path)
    if not tlog_path.is_file():
        raise ConfigError(f"{tlog_path}: no such telemetry log")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_wall = time.perf_counter()
    write_effective_configs(out, exp_cfg, svc_cfg)
    results = RunResults(out, exp_cfg.name, {"command": "replay", "tlog": str(tlog_path.resolve()),
                                             "experiment_source": exp_cfg.source, "airframe": svc_cfg.airframe})
    if truth:
        results.set_truth(truth)

    sinks: list = [results]
    event = event_emitter(sinks, results)
    # a run of `gcs-estimator experiment` keeps the simulator's truth recording beside the log: the replay's
    # dashboard gets it too (re-routed to the replay's recording id), so it looks like the live one
    truth_rrd = tlog_path.parent / "vehicle" / "truth.rrd"
    dash = open_dashboard(out, "off", exp_cfg, truth, svc_cfg.airframe.arm_length_m,
                          lambda msg: results.on_event(Event(math.nan, "dashboard", msg)),
                          truth_in_recording=truth_rrd.is_file())
    if dash is not None:
        sinks.append(dash)
    steps = RowBuffer(sinks)
    proc = StepProcessor(exp_cfg, svc_cfg)
    asm = TelemetryAssembler(svc_cfg.link.dt_min_s, svc_cfg.link.dt_max_s)
    read = {"messages": 0}            # vehicle messages read (kept if the replay fails part-way)
    status, reason = "error", "not started"
    event(math.nan, "replay", f"replaying {tlog_path}")
    try:
        _feed(tlog_path, asm, proc, steps, event, read)
        status, reason = _outcome(proc, exp_cfg)
    except Exception as exc:  # noqa: BLE001 — keep the outputs, say what broke
        status, reason = "error", f"{type(exc).__name__}: {exc}"
    finally:
        steps.flush()
        est = proc.flight.estimates()
        event(proc.t_s, status, reason)
        results.set_estimates(est.inertia_kg_m2, est.mass_kg, est.wind_torque_n_m, est.valid_dict(),
                              extra={**estimates_extra(proc, est), "replay_of": str(tlog_path.resolve()),
                                     "rejected": dict(asm.counts)})
        results.finalize(status, reason)
        _close_dashboard(dash, truth_rrd)
    dst = out / "telemetry.tlog"
    if dst.resolve() != tlog_path.resolve():
        shutil.copyfile(tlog_path, dst)
    wall = time.perf_counter() - t_wall
    n_msgs = read["messages"]
    if progress is not None:
        print(f"replay {exp_cfg.name}: {status}: {reason} — {proc.flight.steps} steps, {n_msgs} vehicle messages, "
              f"{wall:.1f} s wall", file=progress)
        print(format_progress(proc.t_s if math.isfinite(proc.t_s) else 0.0, "final", est, exp_cfg, None),
              file=progress, flush=True)
    return ReplaySummary(status, reason, est, proc.tau_s, wall, proc.flight.steps, n_msgs, dict(asm.counts))


def _feed(tlog_path: Path, asm: TelemetryAssembler, proc: StepProcessor, steps: RowBuffer, event,
          read: dict) -> None:
    """The log's vehicle messages, in order, through the assembler and the step processor, until the flight
    is done or the log ends; counts them in ``read["messages"]``."""
    sample = asm.sample
    armed = False
    for _t_unix, m in iter_tlog(tlog_path):
        if m.get_srcSystem() != _VEHICLE_SYSTEM_ID:
            continue                      # our own commands, other systems
        read["messages"] += 1
        if m._header.msgId == _MSG_ID_HEARTBEAT:   # not m.id: HIGHRES_IMU has a field "id"
            armed = bool(m.base_mode & _ARMED)
            continue
        if asm.on_message(m) != ACCEPTED:
            continue
        was_started = proc.started
        _cmd, filled = proc.on_sample(sample, armed, steps.row)
        if filled:
            steps.commit()
        if proc.started and not was_started:
            event(proc.t_start_s, "flight_started", "vehicle reports armed: flight time starts")
        if proc.done:
            break


def _outcome(proc: StepProcessor, exp_cfg: ExperimentConfig) -> tuple[str, str]:
    if proc.done:
        return "completed", f"{exp_cfg.experiment.duration_s:g} s of flight"
    if not proc.started:
        return "error", "the log holds no armed flight"
    return "interrupted", f"the log ends at flight time {proc.tau_s:.3f} s"


def _close_dashboard(dash, truth_rrd: Path) -> None:
    """Close the replay's recording and merge the simulator's truth recording into it, if there is one."""
    if dash is None:
        return
    try:
        dash.close()
        if truth_rrd.is_file():
            from gcs_estimator.outputs.dashboard import merge_into
            from gcs_estimator.outputs.dashboard_layout import make_blueprint
            merge_into(dash.rrd_path, truth_rrd, recording_id=dash.recording_id, blueprint=make_blueprint(dash.rig_mode))
    except Exception:  # noqa: BLE001
        pass


def main_replay(args) -> int:
    tlog = Path(args.tlog)
    svc_file = args.service_config
    if svc_file is None and (tlog.parent / "service.toml").is_file():
        svc_file = str(tlog.parent / "service.toml")     # the configuration the run flew with
    exp, svc = load_configs(args.experiment, svc_file, args.duration_s)
    summary = replay(tlog, exp, svc, args.out, progress=None if args.quiet else sys.stdout)
    return 0 if summary.status == "completed" else 1
