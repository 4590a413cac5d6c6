"""The task functions Dask runs: one flight per task (importable, so workers find them by name).

:func:`fly_run` takes a run (spec.py: the drawn parameters + ``run_id``) and returns its result row
(metrics.py) with the parameters as flown, the wall time and ``status = "ok"``. Anything that goes
wrong raises (the engine retries once, then records the row with ``status = "failed"`` and the
reason): a configuration the simulator or the service refuses, a flight that does not complete, one
that exceeds ``max_wall_s``.
"""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

from sweeplab.inproc import fly_inprocess
from sweeplab.metrics import flight_metrics
from sweeplab.reference import BatchReference
from sweeplab.setup import build_setup, full_params

PARAM_COLUMNS = ("run_id", "experiment", "vehicle", "estimator", "mode", "seed", "mass_scale", "inertia_scale",
                 "lag_s", "noise_scale", "excitation_scale", "duration_s", "thrust_expo", "aero_scale",
                 "bias_walk_scale", "jitter_s", "autopilot", "chirp_s")


def param_columns(run: dict) -> dict:
    """The run's parameter columns (vehicle as its file stem; lag_s / duration_s as given, may be None)."""
    p = full_params({k: v for k, v in run.items() if k != "run_id"})
    out = {k: p[k] for k in PARAM_COLUMNS if k in p}
    out["run_id"] = run.get("run_id", "")
    out["vehicle"] = Path(str(p["vehicle"])).stem
    out["experiment"] = Path(str(p["experiment"])).stem
    return out


def fly_run(run: dict, max_wall_s: float = math.inf, service_config: str | None = None) -> dict:
    """One flight → its result row (module docstring). Raises on failure."""
    t0, c0 = time.perf_counter(), time.process_time()
    params = {k: v for k, v in run.items() if k != "run_id"}
    setup = build_setup(params, service_config)
    if params.get("mode") == "listen":
        return _fly_listen(run, setup, max_wall_s, t0, c0)
    ref = BatchReference(setup)
    res = fly_inprocess(setup, max_wall_s=max_wall_s, on_step=ref)
    if res.status != "completed":
        raise RuntimeError(f"flight {res.status}: {res.reason}")
    row = param_columns(run)
    row["lag_s"] = float(setup.vehicle.vehicle.motor_time_constant_s)
    row["duration_s"] = float(setup.exp.experiment.duration_s)
    row["mass_kg"] = float(setup.vehicle.vehicle.mass_kg)
    row["gyro_noise_rad_s"] = float(setup.vehicle.sensors.gyro_noise_rad_s)
    row.update(flight_metrics(setup.exp.experiment.report, setup.params["estimator"], setup.truth, res.estimates,
                              res.history, ref.solve(), res.sim_time_s))
    row.update(lag_columns(setup, ref))
    row.update(status="ok", reason="", attempts=1, sim_time_s=res.sim_time_s, flight_wall_s=res.wall_time_s,
               wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0, rtf=res.real_time_factor, worker=f"{os.uname().nodename}:{os.getpid()}")
    return row


def lag_columns(setup, ref: BatchReference) -> dict:
    """The motor lag, spin-up and spin-down (s): the vehicle's truth ([actuators] when enabled, else its one
    motor_time_constant_s both ways) and the commanded-output inertia identifier's (NaN without one; ``tau_valid``:
    not at an end of its grid) — the batch reference's inertia fit runs at the latter (reference_lag.py)."""
    act, nan = setup.vehicle.actuators, math.nan
    up, down = ((act.spin_up_time_constant_s, act.spin_down_time_constant_s) if act.enabled
                else (setup.vehicle.vehicle.motor_time_constant_s,) * 2)
    inertia = getattr(getattr(ref.proc, "flight", None), "inertia", None)
    ident = getattr(inertia, "identifier", None)
    ours = (ident.tau_up_s, ident.tau_down_s, not ident.tau_at_bound) if hasattr(ident, "tau_up_s") else (nan, nan, False)
    return {"truth_tau_up_s": float(up), "truth_tau_down_s": float(down), "ours_tau_up_s": float(ours[0]),
            "ours_tau_down_s": float(ours[1]), "tau_valid": bool(ours[2])}


def _fly_listen(run: dict, setup, max_wall_s: float, t0: float, c0: float) -> dict:
    """A mode "listen" run (listen_flight.py) → its row (listen_metrics.py)."""
    from sweeplab.listen_flight import fly_listen
    from sweeplab.listen_metrics import listen_metrics

    res = fly_listen(setup, max_wall_s=max_wall_s)
    if res.status != "completed":
        raise RuntimeError(f"flight {res.status}: {res.reason}")
    row = param_columns(run)
    row["lag_s"] = float(setup.vehicle.vehicle.motor_time_constant_s)
    row["duration_s"] = float(res.sim_time_s)
    row["chirp_s"] = float(setup.chirp_s)
    row["mass_kg"] = float(setup.vehicle.vehicle.mass_kg)
    row["gyro_noise_rad_s"] = float(setup.vehicle.sensors.gyro_noise_rad_s)
    row.update(listen_metrics(setup, res))
    row.update(status="ok", reason="", attempts=1, sim_time_s=res.sim_time_s, flight_wall_s=res.wall_time_s,
               wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0, rtf=res.real_time_factor,
               worker=f"{os.uname().nodename}:{os.getpid()}")
    return row
