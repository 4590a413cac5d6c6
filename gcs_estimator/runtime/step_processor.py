"""The per-sample pipeline shared by the live service and replay: accepted sample → filters → flight → command.

No I/O, no clocks: replay.py runs the same object on a recorded log and gets bit-for-bit the same rows and
estimates. Also the small pieces both write into a run's outputs (progress line, estimates.json extras,
the effective configs, the dashboard sink).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np

from gcs_estimator.link import telemetry as tm
from gcs_estimator.config.service import ServiceConfig
from confschema import dumps, to_dict
from gcs_estimator.config.experiment import ExperimentConfig, to_toml
from gcs_estimator.estimation.filters import StateFilters
from gcs_estimator.control.actuation import motor_report
from gcs_estimator.control.fallback import TILT_LIMIT_RAD, FallbackLander
from gcs_estimator.control.flight import Flight
from gcs_estimator.model.rotations import eta_dot_from_omega_floats
from gcs_estimator.control.step_io import Estimates, Measurement
from gcs_estimator.outputs.records import fill_step_row

NOMINAL_DT_S = 0.004              # filter design before the first dt is known (re-designed per dt)
_T = tm.T_S
_DT = tm.DT_S
_RESTART = tm.RESTART


# --- the shared per-sample pipeline (live and replay) ------------------------------------------
class StepProcessor:
    """Accepted sample (+ the vehicle's armed flag) → filters → flight → command. No I/O.

    Used unchanged by the live service and by replay.py, so both compute bit-for-bit the same rows and
    estimates from the same telemetry.
    """

    def __init__(self, exp_cfg: ExperimentConfig, svc_cfg: ServiceConfig) -> None:
        self.cfg = exp_cfg
        self.filters = StateFilters(svc_cfg.filters, NOMINAL_DT_S)
        self.flight = Flight(exp_cfg, svc_cfg.airframe, gap_s=svc_cfg.link.gap_s)
        self.zero = np.zeros(4)
        self.cmd = self.zero
        self.started = False
        self.t_start_s = math.nan      # vehicle time of the flight's first step
        self.tau_s = 0.0               # flight time of the last step
        self.t_s = math.nan            # vehicle time of the last sample
        self.done = False
        self.fallback: FallbackLander | None = None   # set when a step failed: lands, then the run ends
        self.end: tuple[str, str] | None = None        # (status, reason) when the run must end otherwise
        self.clock_restarts = 0        # the vehicle clock went back mid-flight (re-anchored, see below)
        self._gap_next = False         # the next step follows a new time chain: a gap (Flight.step)

    @property
    def steps_taken(self) -> bool:
        return self.flight.steps > 0

    def on_sample(self, sample: np.ndarray, armed: bool, row: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """Returns (command fractions, row_filled). Call for every ACCEPTED sample, in order.
        ``armed``: the vehicle's last HEARTBEAT (in stream order) said armed."""
        self.filter_sample(sample)
        return self.on_sample_filtered(sample, armed, row)

    def filter_sample(self, sample: np.ndarray) -> None:
        """``filters.update``; a failure (e.g. W_η singular) hands the flight to the fallback lander."""
        if self.fallback is not None:
            return
        try:
            self.filters.update(sample)
        except Exception as exc:  # noqa: BLE001 — any failure: land on the fallback, never drop the vehicle
            self._fail(f"filters: {type(exc).__name__}: {exc}", sample)

    def on_sample_filtered(self, sample: np.ndarray, armed: bool, row: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """:meth:`on_sample` after ``self.filters.update(sample)`` (the service times the two apart)."""
        t = float(sample[_T])
        t_prev, self.t_s = self.t_s, t
        if not self.started:
            if not armed:
                return self.zero, False
            self.started = True
            self.t_start_s = t
        if sample[_RESTART] != 0.0:       # a new time chain: dt unknown, the filters re-initialised
            if self.steps_taken:
                # mid-flight: a hole > dt_max_s or a clock restart. The next step is a gap (no adaptation,
                # identifiers' filters restart). A clock that went back (a vehicle reboot) re-anchors the
                # flight time so it continues from the last step's instead of going negative.
                self._gap_next = True
                if t < t_prev:
                    self.clock_restarts += 1
                    self.t_start_s = t - self.tau_s
            return self.cmd, False
        tau = t - self.t_start_s
        self.tau_s = tau
        if self.fallback is not None:
            return self._land(sample), False
        if self.flight.done(tau):
            self.done = True
            return self.cmd, False
        f = self.filters
        vz = f.vertical_state
        m = Measurement(f.eta_rad, f.eta_dot_rad_s, float(vz[0]), float(vz[1]),
                        sample[tm.POS_NED_M], sample[tm.VEL_NED_M_S], sample[tm.MOTOR_FRAC],
                        float(sample[tm.BATTERY_V]))
        # the tilt limit needs both the filtered and the measured attitude beyond it: a filter extrapolating
        # across a telemetry gap (the bad-link test saw 46.9°) must not hand a level vehicle to the lander
        rpy = sample[tm.RPY_RAD]
        tilt = min(max(abs(float(m.eta[1])), abs(float(m.eta[2]))), max(abs(float(rpy[0])), abs(float(rpy[1]))))
        try:
            if tilt > TILT_LIMIT_RAD:
                raise ValueError(f"tilt {math.degrees(tilt):.1f}° beyond the {math.degrees(TILT_LIMIT_RAD):g}° limit")
            r = self.flight.step(tau, float(sample[_DT]), m, gap=self._gap_next)
            if not all(map(math.isfinite, r.cmd_frac.tolist())):
                raise ValueError(f"non-finite motor command {r.cmd_frac.tolist()}")
        except Exception as exc:  # noqa: BLE001 — any failure: land on the fallback, never drop the vehicle
            self._fail(f"{type(exc).__name__}: {exc}", sample)
            return self._land(sample), False
        self._gap_next = False
        self.cmd = r.cmd_frac
        if row is not None:
            fill_step_row(row, t, m, r)
        return self.cmd, row is not None


    def _fail(self, reason: str, sample: np.ndarray) -> None:
        """Hand the flight to the fallback lander (fixed gains, the last good mass and inertia estimates)."""
        fl, est = self.flight, self.flight.estimates()
        inertia = [x if math.isfinite(x) else p for x, p in zip(est.inertia_kg_m2, _PRIOR_INERTIA)]
        if fl.mrac is not None:
            inertia = [float(x) for x in fl.mrac.inertia_kg_m2]
        mass = est.mass_kg if math.isfinite(est.mass_kg) else self.cfg.altitude.initial_mass_kg
        self.fallback = FallbackLander(fl._mixer, fl._fmax, mass, inertia, fl._heading.psi0,
                                       -float(sample[tm.POS_NED_M][2]), f"at flight time {self.tau_s:.3f} s: {reason}",
                                       rig=fl.rig)

    def _land(self, sample: np.ndarray) -> np.ndarray:
        """One fallback step on the raw sample; once landed the run ends (status error, the reason kept)."""
        s = sample.tolist()
        roll, pitch, yaw = s[3:6]
        try:
            eta_dot = eta_dot_from_omega_floats(pitch, roll, *s[9:12])
        except Exception:  # noqa: BLE001 — beyond the gimbal-lock guard: body rates as η̇ (near enough to cut)
            eta_dot = (s[11], s[10], s[9])
        lander = self.fallback
        self.cmd = lander.step(float(s[_DT]), (yaw, pitch, roll), eta_dot, -s[tm.POS_NED_M.start + 2],
                               -s[tm.VEL_NED_M_S.start + 2])
        self.flight.actuation.commands(self.cmd)      # its thrust fractions through the curve (a no-op if linear)
        if lander.landed:
            self.done = True
            self.end = ("error", f"fallback landing {lander.reason}; landed, motors cut")
        return self.cmd


_PRIOR_INERTIA = (0.02, 0.02, 0.04)   # kg m², used by the fallback only when no inertia estimate exists


# --- what live runs and replays both write ----------------------------------------------------------
def _fmt(x: float, ok: bool, spec: str) -> str:
    if not math.isfinite(x):
        return "—"
    return format(x, spec) + ("" if ok else "?")


def format_progress(t_s: float, phase: str, est: Estimates, cfg: ExperimentConfig, rtf: float | None) -> str:
    """One progress line: vehicle time, phase, the estimates (``?`` = not valid yet)."""
    parts = [f"t={t_s:7.1f} s", f"{phase:<10s}"]
    if cfg.inertia is not None:
        i, v = est.inertia_kg_m2, est.valid_inertia
        parts.append("I=[" + ", ".join(_fmt(i[k], v[k], ".5f") for k in range(3)) + "] kg·m²")
    parts.append(f"m={_fmt(est.mass_kg, est.valid_mass, '.4f')} kg")
    if cfg.mrac is not None:
        w, v = est.wind_torque_n_m, est.valid_wind
        parts.append("wind=[" + ", ".join(_fmt(w[k], v[k], "+.4f") for k in range(3)) + "] N·m")
    if rtf is not None and math.isfinite(rtf):
        parts.append(f"{rtf:5.1f}× real time")
    return "  ".join(parts)


def estimates_extra(proc: StepProcessor, est: Estimates) -> dict:
    """Extra estimates.json keys beside the contract's."""
    return {"paper_law": {"inertia_kg_m2": list(est.inertia_paper_kg_m2), "mass_kg": est.mass_paper_kg},
            "t_flight_s": proc.tau_s if proc.started else None,
            "gaps": proc.flight.gaps,
            "clock_restarts": proc.clock_restarts,
            "fallback": proc.fallback.reason if proc.fallback is not None else None,
            "motor_response": motor_report(proc.flight.actuation, proc.flight.service_airframe,
                                           proc.flight.inertia.identifier if proc.flight.inertia else None),
            "t_start_s": proc.t_start_s if proc.started else None}


def write_effective_configs(out_dir: Path, exp_cfg: ExperimentConfig, svc_cfg: ServiceConfig) -> None:
    """experiment.toml and service.toml as flown (replay.py reads them by default)."""
    (out_dir / "experiment.toml").write_text(
        to_toml(exp_cfg, f"effective experiment configuration of this run (from {exp_cfg.source})"), encoding="utf-8")
    (out_dir / "service.toml").write_text(
        dumps(to_dict(svc_cfg), "effective service configuration of this run"), encoding="utf-8")


def open_dashboard(out_dir: Path, mode: str, exp_cfg: ExperimentConfig, truth: dict | None,
                   arm_length_m: float, on_error: Callable[[str], None], *, truth_in_recording: bool = False,
                   **options):
    """The Dashboard sink, or None (the failure is reported) when Rerun is not available.
    ``truth_in_recording``: the simulator logs its own truth into the recording (no /truth/ from here);
    ``options``: more Dashboard keywords (recording_id, grpc_port)."""
    try:
        from gcs_estimator.outputs.dashboard import Dashboard
        return Dashboard(out_dir, mode=mode, experiment_name=exp_cfg.name, rig_mode=exp_cfg.experiment.rig_mode,
                         truth=None if truth_in_recording else dashboard_truth(truth), arm_length_m=arm_length_m,
                         **options)
    except Exception as exc:  # noqa: BLE001 — the dashboard is optional; the results are not
        on_error(f"dashboard not available: {type(exc).__name__}: {exc}")
        return None


def dashboard_truth(truth: dict | None) -> dict | None:
    """results/plots truth dict → the Dashboard's {"ixx": .., "mass": .., "wind_x": ..} (final values)."""
    if not truth:
        return None
    out = {}
    i = truth.get("inertia_kg_m2")
    if i is not None:
        out.update(ixx=i[0], iyy=i[1], izz=i[2])
    m = truth.get("mass_kg")
    if m is not None:
        out["mass"] = float(m) if np.ndim(m) == 0 else float(sorted(m)[0][1])
    w = truth.get("wind_torque_n_m")
    if w is not None:
        out.update(wind_x=w[0], wind_y=w[1], wind_z=w[2])
    return out
