"""One flight's configurations from a drawn parameter set, in memory (no files written).

A run is a plain dict (JSON- and Parquet-friendly) of :data:`PARAM_DEFAULTS` keys:

    experiment        experiment name (configs/experiments/NAME.toml) or a TOML file
    vehicle           vehicle TOML file (the base airframe), relative to configs/ unless absolute
    estimator         who flies the loop being identified: "paper" (the paper's gradient law, ours
                      passive on the same flight) | "ours" (the lag-aware identifier) — see
                      :func:`estimator_overrides`
    mode              "active" (the service flies the excitation) | "listen" (the vehicle flies itself under
                      an autopilot personality through its SystemID chirps, listen's pipeline identifies it:
                      listen_setup.py; ``experiment`` is then ``"systemid_chirps"``, ``estimator`` "ours")
    autopilot         listen only: None (the vehicle file's own [autopilot], else the personality
                      simlab/realistic.py tunes for it) | "px4" | "ardupilot"
    chirp_s           listen only: s per SystemID chirp (SID_T_REC; None: 12 s)
    seed              the vehicle's noise seed (``sim-vehicle --seed``)
    mass_scale        × the vehicle file's mass
    inertia_scale     × the vehicle file's inertia (all three axes)
    lag_s             the motor time constant (s); None keeps the vehicle file's
    noise_scale       × every sensor-noise std of the vehicle file (biases unchanged)
    excitation_scale  × the experiment's excitation amplitude (eq. 22 C1, multi-sine peaks, altitude sine);
                      listen: × the chirps' SID_MAGNITUDE (40 deg/s)
    duration_s        the flight's duration (s); None keeps the experiment's (active only)
    thrust_expo       None, or the thrust curve's expo e: thrust/max = (1 − e)·x + e·x² (ArduPilot's
                      MOT_THST_EXPO), with the vehicle's [actuators] model switched on
    aero_scale        × every coefficient of the vehicle file's [aerodynamics] section (0: off); None
                      keeps the file's section as it is
    bias_walk_scale   × the vehicle file's [imu_drift] random walks (0: off); None keeps the file's
    jitter_s          None, or the timestamp jitter std (s) of the vehicle's [clock] (0: off)

What the ground station is told follows ``gcs-estimator experiment`` exactly (runtime/experiment.py
``prepare``): the service configuration of configs/service.toml with the vehicle file's *geometry*
(arm, max thrust, yaw coefficient, lag) as its airframe; never its mass or inertia. The vehicle's
[rig] mode is set to the experiment's. The truth (for errors only) comes from the drawn vehicle and the
experiment's scenario, as runtime/experiment_report.py ``read_truth`` builds it from truth.json.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from gcs_estimator.config.experiment import (CONFIGS_DIR, ExperimentConfig, load_experiment_config, scenario_path,
                                             with_overrides)
from gcs_estimator.config.service import ConfigError, ServiceConfig, load_service_config
from gcs_estimator.config.vehicle_file import airframe_of
from gcs_estimator.runtime.experiment import flown_by_overrides
from sim_vehicle import config as vcfg
from sim_vehicle.scenario import Scenario, load_scenario

ESTIMATORS = ("paper", "ours")
MODES = ("active", "listen")
NOISE_KEYS = ("gyro_noise_rad_s", "accel_noise_m_s2", "attitude_noise_rad", "position_noise_m", "velocity_noise_m_s")
DEFAULT_SERVICE = CONFIGS_DIR / "service.toml"

PARAM_DEFAULTS: dict = {"experiment": None, "vehicle": "vehicle.toml", "estimator": "ours",
                        "mode": "active", "seed": 0, "mass_scale": 1.0, "inertia_scale": 1.0, "lag_s": None,
                        "noise_scale": 1.0, "excitation_scale": 1.0, "duration_s": None,
                        "thrust_expo": None, "aero_scale": None, "bias_walk_scale": None, "jitter_s": None,
                        "autopilot": None, "chirp_s": None}
AERO_SCALED = ("body_drag_n_s2_m2", "rotor_drag_n_s_m", "inflow_n_s_m", "flapping_rad_s_m",
               "flapping_hub_stiffness_n_m_rad")
WALK_KEYS = ("gyro_bias_walk_rad_s_sqrt_s", "accel_bias_walk_m_s2_sqrt_s")


@dataclass(frozen=True)
class FlightSetup:
    """Everything one flight needs, for either path (in-process or sim-vehicle over UDP)."""
    params: dict
    exp: ExperimentConfig
    svc: ServiceConfig
    vehicle: vcfg.VehicleConfig
    vehicle_doc: dict          # the drawn vehicle as a TOML document (the UDP path writes it to a file)
    scenario: Scenario
    scenario_file: Path | None
    truth: dict                # inertia_kg_m2, mass_kg (float or [(t, m)]), wind_torque_n_m

    @property
    def seed(self) -> int:
        return int(self.params["seed"])


def estimator_overrides(exp: ExperimentConfig, estimator: str) -> dict:
    """The experiment-file overrides that make ``estimator`` fly — the one place that maps the sweep's
    estimator names onto the experiment schema (``[inertia]`` / ``[altitude]`` ``flown_by`` = "paper" |
    "ours", via runtime/experiment.py ``flown_by_overrides``)."""
    if estimator not in ESTIMATORS:
        raise ConfigError(f"estimator {estimator!r}: expected one of {', '.join(ESTIMATORS)}")
    return flown_by_overrides(exp, estimator)


def excitation_overrides(exp: ExperimentConfig, scale: float) -> dict:
    """× ``scale`` on every excitation amplitude the experiment has (none for a hover: a no-op)."""
    if scale == 1.0:
        return {}
    ov: dict = {}
    x = exp.excitation
    if x.kind == "eq22":
        ov["excitation.eq22.amplitude_deg"] = x.eq22.amplitude_deg * scale
    elif x.kind == "multisine":
        m = x.multisine
        ov["excitation.multisine.roll_peak_deg"] = m.roll_peak_deg * scale
        ov["excitation.multisine.pitch_peak_deg"] = m.pitch_peak_deg * scale
        ov["excitation.multisine.yaw_peak_deg"] = m.yaw_peak_deg * scale
    if exp.altitude.sine_amplitude_m > 0.0:
        ov["altitude.sine_amplitude_m"] = exp.altitude.sine_amplitude_m * scale
    return ov


def full_params(run: dict) -> dict:
    """``run`` with every key of PARAM_DEFAULTS (unknown keys are an error)."""
    unknown = set(run) - set(PARAM_DEFAULTS)
    if unknown:
        raise ConfigError(f"run parameter(s) {', '.join(sorted(unknown))}: unknown "
                          f"(allowed: {', '.join(PARAM_DEFAULTS)})")
    out = {**PARAM_DEFAULTS, **run}
    if out["experiment"] is None:
        raise ConfigError("run: no experiment")
    return out


def drawn_vehicle_doc(base: dict, p: dict, rig_mode: str) -> dict:
    """The vehicle file's document with the run's draws applied (validated by the caller)."""
    doc = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    v = doc.setdefault("vehicle", {})
    v["mass_kg"] = float(v["mass_kg"]) * p["mass_scale"]
    v["inertia_kg_m2"] = [float(x) * p["inertia_scale"] for x in v["inertia_kg_m2"]]
    if p["lag_s"] is not None:
        v["motor_time_constant_s"] = float(p["lag_s"])
    s = doc.setdefault("sensors", {})
    for k in NOISE_KEYS:
        s[k] = float(s.get(k, getattr(vcfg.SensorConfig, k))) * p["noise_scale"]
    doc.setdefault("sim", {})["seed"] = int(p["seed"])
    doc["rig"] = {**doc.get("rig", {}), "mode": rig_mode}
    _draw_realism(doc, p)
    return doc


def _scaled(x, k: float):
    return [float(v) * k for v in x] if isinstance(x, list) else float(x) * k


def _section(doc: dict, name: str, axis: str) -> dict:
    if not isinstance(doc.get(name), dict):
        raise ConfigError(f"{axis}: the vehicle file has no [{name}] section to scale")
    return doc[name]


def _draw_realism(doc: dict, p: dict) -> None:
    """The realism axes (sim_vehicle/realism.py sections), applied to the vehicle document in place."""
    if p["thrust_expo"] is not None:
        e = float(p["thrust_expo"])
        doc["actuators"] = {**doc.get("actuators", {}), "enabled": True, "thrust_curve": [0.0, 1.0 - e, e]}
    if p["aero_scale"] is not None:
        a, k = _section(doc, "aerodynamics", "aero_scale"), float(p["aero_scale"])
        a.update({key: _scaled(a[key], k) for key in AERO_SCALED if key in a})
        a["enabled"] = bool(a.get("enabled", True)) and k > 0.0
    if p["bias_walk_scale"] is not None:
        w, k = _section(doc, "imu_drift", "bias_walk_scale"), float(p["bias_walk_scale"])
        w.update({key: _scaled(w[key], k) for key in WALK_KEYS if key in w})
        w["enabled"] = bool(w.get("enabled", True)) and k > 0.0
    if p["jitter_s"] is not None:
        j = float(p["jitter_s"])
        doc["clock"] = {**doc.get("clock", {}), "enabled": j > 0.0, "timestamp_jitter_s": j}


def truth_of(vehicle: vcfg.VehicleConfig, scenario: Scenario) -> dict:
    """The truth dict of runtime/experiment_report.py ``read_truth`` (without a truth.json)."""
    m0 = float(vehicle.vehicle.mass_kg)
    steps, m = [(0.0, m0)], m0
    for ev in sorted(scenario.events, key=lambda e: e.t_s):
        m += float(ev.add_mass_kg)
        steps.append((float(ev.t_s), m))
    return {"inertia_kg_m2": [float(x) for x in vehicle.vehicle.inertia_kg_m2],
            "mass_kg": steps if len(steps) > 1 else m0,
            "wind_torque_n_m": [float(x) for x in scenario.wind_torque_n_m]}


def _vehicle_path(p: dict) -> Path:
    veh_path = Path(p["vehicle"])
    return veh_path if veh_path.is_absolute() else CONFIGS_DIR / veh_path


def build_setup(run: dict, service_config: str | Path | None = None):
    """Run parameters → :class:`FlightSetup` (mode "active") or listen_setup.ListenSetup (mode "listen");
    ConfigError (one line) on anything invalid."""
    p = full_params(run)
    if p["mode"] not in MODES:
        raise ConfigError(f"mode {p['mode']!r}: expected one of {', '.join(MODES)}")
    if p["mode"] == "listen":
        from sweeplab.listen_setup import build_listen_setup
        return build_listen_setup(p, _vehicle_path(p), drawn_vehicle_doc)
    for k in ("autopilot", "chirp_s"):
        if p[k] is not None:
            raise ConfigError(f"{k} = {p[k]!r}: applies to mode \"listen\" only")
    e = str(p["experiment"])
    if e.endswith(".toml") and not Path(e).is_absolute():
        e = str(CONFIGS_DIR / e)          # spec.py keeps files under configs/ relative to it
    exp = load_experiment_config(e)
    ov = {**estimator_overrides(exp, p["estimator"]), **excitation_overrides(exp, float(p["excitation_scale"]))}
    if p["duration_s"] is not None:
        ov["experiment.duration_s"] = float(p["duration_s"])
    if ov:
        exp = with_overrides(exp, ov)
    veh_path = _vehicle_path(p)
    try:
        base = vcfg.read_toml(veh_path)
        doc = drawn_vehicle_doc(base, p, exp.experiment.rig_mode)
        label = f"{veh_path} (drawn: {_draw_label(p)})"
        vehicle = vcfg.vehicle_config_from_dict(doc, label)
        scen_file = scenario_path(exp)
        scenario = load_scenario(scen_file, vehicle.vehicle.mass_kg) if scen_file else Scenario.calm()
    except (vcfg.ConfigError, KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{exc}") from None
    svc = load_service_config(service_config or DEFAULT_SERVICE)
    svc = dataclasses.replace(svc, airframe=airframe_of(doc, veh_path))
    return FlightSetup(p, exp, svc, vehicle, doc, scenario, scen_file, truth_of(vehicle, scenario))


def _draw_label(p: dict) -> str:
    keys = ("mass_scale", "inertia_scale", "lag_s", "noise_scale", "thrust_expo", "aero_scale", "bias_walk_scale",
            "jitter_s")
    kept = ("lag_s", "thrust_expo", "aero_scale", "bias_walk_scale", "jitter_s")    # None = as the file has it
    return ", ".join(f"{k}={p[k]:g}" for k in keys if p[k] is not None and not (k not in kept and p[k] == 1.0)) or "as is"
