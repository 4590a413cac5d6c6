"""One listen-mode flight's configurations from a drawn parameter set (no files): the vehicle under its
autopilot personality, the chirp program its pilot flies, and the airframe the listen pipeline is given.

The vehicle is drawn as for an active flight (setup.py ``drawn_vehicle_doc``: mass, inertia, lag, noise and
the realism axes), flown free (``[rig] mode = "free"``), with an ``[autopilot]`` section:

- ``autopilot = None`` (the default): the vehicle file's own ``[autopilot]`` section (configs/vehicles/
  paper_px4.toml, paper_ardupilot.toml), else the personality simlab/realistic.py tunes for that vehicle
  (px4_450: px4, ardupilot_250: ardupilot);
- ``autopilot = "px4" | "ardupilot"``: that personality, with the file's parameters when its section is of
  that kind, simlab/realistic.py's when it tunes that vehicle for it, else the personality's defaults with
  the hover thrust worked out from the file's (undrawn) mass and max thrust — what its owner would tune.

The airframe listen is given is what an operator knows (as configs/airframes/sim-*.toml are written from the
vehicle files): the rotor layout from ``arm_length_m`` (X, motors 1 front-left, 2 rear-left, 3 rear-right,
4 front-right, 1 and 3 clockwise), ``yaw_moment_per_thrust_m``, ``max_thrust_per_motor_n``, commanded PWM
1000–2000 µs, the thrust curve (the ``[actuators]`` one when that model is on — the drawn ``thrust_expo``
included, a test stand measures it — else linear) and ``thrust_voltage_v`` (cells × cell_full_v when the
``[battery]`` is on); never the drawn mass, inertia or lag, which it identifies.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from gcs_estimator.config.airframe import Airframe, parse_airframe
from gcs_estimator.config.service import ConfigError
from sim_vehicle import config as vcfg
from simlab.realistic import REALISTIC

AUTOPILOTS = ("px4", "ardupilot")
LISTEN_EXPERIMENT = "systemid_chirps"       # the experiment column of a listen row
LISTEN_REPORT = ("ixx", "iyy", "izz", "mass")
DEFAULT_CHIRP_S = 12.0                      # s per axis (bench/bench_listen.py, tests/test_listen_e2e.py)
CHIRP_MAGNITUDE_DEG_S = 40.0                # SID_MAGNITUDE on the rate axes (× excitation_scale)
MIN_CHIRP_S = 4.0                           # 2 / SID_F_START_HZ (0.5 Hz, simlab/pilot.py SID)
TAKEOFF_M = 5.0
_G = 9.80665
_HOVER_PARAM = {"px4": "MPC_THR_HOVER", "ardupilot": "MOT_THST_HOVER"}


@dataclass(frozen=True)
class ListenSetup:
    params: dict
    vehicle: vcfg.VehicleConfig
    vehicle_doc: dict
    airframe: Airframe
    kind: str                   # the personality flying it
    imu_rate_hz: float          # what listen asks for (the personality's loop rate)
    chirp_s: float
    magnitude_deg_s: float
    truth: dict                 # inertia_kg_m2, mass_kg, max_thrust_per_motor_n, motor_time_constant_s

    @property
    def seed(self) -> int:
        return int(self.params["seed"])


def _realistic(veh_path: Path):
    return REALISTIC.get(veh_path.stem)


def autopilot_section(base: dict, veh_path: Path, kind: str | None) -> dict:
    """The ``[autopilot]`` table the run flies with (module docstring)."""
    own = base.get("autopilot") if isinstance(base.get("autopilot"), dict) else None
    own_kind = own.get("kind", "none") if own else "none"
    r = _realistic(veh_path)
    if kind is None:
        if own_kind in AUTOPILOTS:
            return own
        if r is None:
            raise ConfigError(f"autopilot: {veh_path.name} has no [autopilot] section and no tuned personality: "
                              f"give autopilots = [\"px4\"] or [\"ardupilot\"]")
        kind = r.kind
    if kind not in AUTOPILOTS:
        raise ConfigError(f"autopilot {kind!r}: expected one of {', '.join(AUTOPILOTS)}")
    if own_kind == kind:
        return own
    if r is not None and r.kind == kind:
        return {"kind": kind, "params": dict(r.params)}
    v = base["vehicle"]
    hover = float(v["mass_kg"]) * _G / (4.0 * float(v["max_thrust_per_motor_n"]))
    return {"kind": kind, "params": {_HOVER_PARAM[kind]: round(min(max(hover, 0.1), 0.9), 3)}}


def operator_airframe(doc: dict, label: str) -> Airframe:
    """The airframe an operator knows of the vehicle document (module docstring)."""
    v = doc["vehicle"]
    a = float(v["arm_length_m"]) / math.sqrt(2.0)
    act = doc.get("actuators") if isinstance(doc.get("actuators"), dict) else {}
    bat = doc.get("battery") if isinstance(doc.get("battery"), dict) else {}
    motor = {"command": "pwm", "pwm_min_us": 1000.0, "pwm_max_us": 2000.0, "actuator_feedback": "commanded",
             "thrust_curve": [float(x) for x in act["thrust_curve"]] if act.get("enabled") and "thrust_curve" in act
             else [0.0, 1.0, 0.0]}
    if bat.get("enabled"):
        motor["thrust_voltage_v"] = float(bat["cells"]) * float(bat["cell_full_v"])
    data = {"airframe": {"rotor_positions_m": [[a, -a], [-a, -a], [-a, a], [a, a]], "rotor_yaw_sign": [-1, 1, -1, 1],
                         "yaw_moment_per_thrust_m": float(v["yaw_moment_per_thrust_m"]),
                         "max_thrust_per_motor_n": float(v["max_thrust_per_motor_n"])},
            "motor": motor}
    return parse_airframe(data, f"the operator's airframe of {label}")


def listen_truth(cfg: vcfg.VehicleConfig) -> dict:
    """The vehicle's truth; an asymmetric lag as its first-order equivalent (τu + τd) / 2 (bench_listen.py)."""
    v, act = cfg.vehicle, cfg.realism.actuators
    tau = v.motor_time_constant_s
    if act.enabled:
        tau = 0.5 * (act.spin_up_time_constant_s + act.spin_down_time_constant_s)
    return {"inertia_kg_m2": [float(x) for x in v.inertia_kg_m2], "mass_kg": float(v.mass_kg),
            "max_thrust_per_motor_n": float(v.max_thrust_per_motor_n), "motor_time_constant_s": float(tau)}


def build_listen_setup(p: dict, veh_path: Path, drawn_doc) -> ListenSetup:
    """``p``: the full run parameters (setup.full_params); ``drawn_doc(base, p, rig_mode)``: setup.py's
    drawing of the vehicle document. ConfigError (one line) on anything invalid."""
    if p["estimator"] != "ours":
        raise ConfigError(f"estimator {p['estimator']!r}: mode \"listen\" identifies passively (no law flies "
                          "the loop); listen runs take estimator \"ours\"")
    chirp_s = DEFAULT_CHIRP_S if p["chirp_s"] is None else float(p["chirp_s"])
    if not MIN_CHIRP_S < chirp_s <= 60.0:     # the personality refuses SID_T_REC <= 2 / SID_F_START_HZ
        raise ConfigError(f"chirp_s = {chirp_s:g}: out of range ({MIN_CHIRP_S:g}, 60] s (SID_T_REC must exceed "
                          "2 / SID_F_START_HZ)")
    mag = CHIRP_MAGNITUDE_DEG_S * float(p["excitation_scale"])
    if mag > 100.0:
        raise ConfigError(f"excitation_scale = {p['excitation_scale']:g}: SID_MAGNITUDE {mag:g} deg/s is over 100")
    try:
        base = vcfg.read_toml(veh_path)
        doc = drawn_doc(base, p, "free")
        doc["autopilot"] = autopilot_section(base, veh_path, p["autopilot"])
        cfg = vcfg.vehicle_config_from_dict(doc, f"{veh_path} (listen, drawn)")
        af = operator_airframe(doc, str(veh_path))
    except (vcfg.ConfigError, KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{exc}") from None
    r = _realistic(veh_path)
    imu = float(r.imu_hz) if r is not None and r.kind == cfg.autopilot.kind else float(cfg.sim.control_rate_hz)
    return ListenSetup(p, cfg, doc, af, cfg.autopilot.kind, imu, chirp_s, mag, listen_truth(cfg))
