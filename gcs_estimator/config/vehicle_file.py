"""What the ground station may read from a simulator's vehicle file (``gcs-estimator experiment
--vehicle-config FILE``): the airframe geometry an operator knows and the rig mode — never the mass or
the inertia, which are what it estimates.

The geometry keys of ``[vehicle]`` are validated by the service's own ``[airframe]`` schema (the same
names and ranges) and ``[rig] mode`` by its choice; the rest of the file is the simulator's business
(sim-vehicle validates the whole file when it starts). ``gcs_estimator`` never imports ``sim_vehicle``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

from confschema import ConfigError, choice, dumps, merge, parse_table, read_toml
from gcs_estimator.config.airframe import check_thrust_curve
from gcs_estimator.config.experiment import RIG_MODES
from gcs_estimator.config.service import AirframeConfig


@dataclass(frozen=True)
class _Rig:
    mode: str = choice("the vehicle's rig mode", RIG_MODES)


@dataclass(frozen=True)
class VehicleFile:
    path: Path
    doc: dict[str, Any]          # the file as read (to write a derived copy)
    airframe: AirframeConfig     # its geometry
    rig_mode: str


def _table(doc: Mapping[str, Any], name: str, path: Path) -> Mapping[str, Any]:
    if name not in doc:
        raise ConfigError(f"{path}: missing section [{name}]")
    t = doc[name]
    if not isinstance(t, Mapping):
        raise ConfigError(f"{path}: [{name}] must be a table, got {t!r}")
    return t


def _motor_and_battery(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The [airframe] keys beyond the geometry that a realistic vehicle file's realism sections give (what its
    operator knows from a test stand and the pack's label): the thrust curve when [actuators] is enabled,
    what ACTUATOR_OUTPUT_STATUS reports ([actuators] output_status, honoured either way), and the full-pack
    voltage (cells × cell_full_v) when [battery] is enabled. Absent sections: today's contract."""
    out: dict[str, Any] = {}
    act = doc.get("actuators")
    if isinstance(act, Mapping):
        if act.get("enabled") is True and "thrust_curve" in act:
            out["thrust_curve"] = act["thrust_curve"]
        if "output_status" in act:
            out["actuator_feedback"] = act["output_status"]
    bat = doc.get("battery")
    if isinstance(bat, Mapping) and bat.get("enabled") is True:
        try:
            out["thrust_voltage_v"] = float(bat["cells"]) * float(bat["cell_full_v"])
        except (KeyError, TypeError, ValueError):
            pass                  # sim-vehicle names the bad [battery] key when it starts
    return out


def airframe_of(doc: Mapping[str, Any], path: str | Path) -> AirframeConfig:
    """The operator-known airframe of a parsed vehicle TOML — its geometry, and for a realistic vehicle its
    motor model and battery (:func:`_motor_and_battery`) — never its mass or inertia; ConfigError naming the
    file when a key is missing or bad."""
    p = Path(path)
    veh = _table(doc, "vehicle", p)
    geometry = {f.name: veh[f.name] for f in fields(AirframeConfig) if f.name in veh}
    af = parse_table(AirframeConfig, {**geometry, **_motor_and_battery(doc)}, str(p), ("vehicle",))
    check_thrust_curve(af.thrust_curve, f"{p}: [actuators] thrust_curve")
    return af


def read_vehicle_file(path: str | Path) -> VehicleFile:
    """The geometry and rig mode of a vehicle TOML; ConfigError (one line) when one is missing or bad."""
    p = Path(path)
    doc = read_toml(p, "vehicle config")
    airframe = airframe_of(doc, p)
    rig = _table(doc, "rig", p)
    mode = parse_table(_Rig, {k: v for k, v in rig.items() if k == "mode"}, str(p), ("rig",)).mode
    return VehicleFile(p, doc, airframe, mode)


def with_rig_mode(vf: VehicleFile, mode: str, note: str) -> str:
    """The vehicle file's TOML text with ``[rig] mode`` replaced (the same airframe, flown otherwise)."""
    return dumps(merge(vf.doc, {"rig": {"mode": mode}}), f"{vf.path} with [rig] mode = {mode!r} ({note})")
