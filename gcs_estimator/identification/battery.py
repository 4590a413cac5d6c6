"""The battery and the thrust: a motor's thrust at a given command follows the pack's voltage.

An ESC drives its motor with a duty cycle of the battery voltage, so the motor sees (command-dependent
duty) × V; the rotor speed it settles at is proportional to that voltage (a brushless motor spins at
about KV × its voltage less the load's share) and the thrust goes with the speed squared. At the same
command, then,

    T(x, V) = T_max · curve(x) · (V / V_ref)²            (V_ref: the voltage curve and T_max were measured at)

— the law the project's simulator uses (sim_vehicle/physics/actuators.py: the settled thrust × (V/V_full)²,
V the pack's terminal voltage under load). ArduPilot's own compensation (MOT_BAT_VOLT_MAX) uses
(1 − e)·v + e·v² with its thrust expo e: between the linear and the square law; a pack that sags 5 % in
voltage loses about 10 % of its thrust by the square law, 5–10 % by ArduPilot's.

With ``[motor] thrust_voltage_v`` (V_ref) in the airframe and a voltage in the telemetry, every thrust
column of the regression is scaled by (V/V_ref)² (:func:`supply_scale`), so T_max, the mass and the
inertia come out for the airframe's V_ref. Without one of the two the thrust is not corrected, and what
the flight shows of the battery decides the validity (:func:`scale_caveat`):

- V_ref given, no voltage: sag cannot be excluded, so the figures scaled by the given max thrust (and an
  identified max thrust, which would be the flight's, not V_ref's) are not valid;
- no V_ref, a voltage: the sag between the pack at rest (the highest voltage heard) and airborne (the
  median) is what the given max thrust may be off by (if the thrust follows V²): it is added as a
  systematic uncertainty (2σ = the sag), valid only below the 2 % rule;
- neither: nothing is known of a battery (a bench supply, a simulator without one): a note says so.

Pure: arrays in, figures out.
"""

from __future__ import annotations

import math

import numpy as np

EXPONENT = 2.0          # thrust ∝ V^EXPONENT at a given command
REST_PERCENTILE = 99.0  # the pack at rest: the highest voltage heard, robust to a spike


def supply_scale(voltage_v: np.ndarray, ref_v: float) -> np.ndarray:
    """(V / V_ref)² elementwise."""
    return (np.asarray(voltage_v, dtype=float) / ref_v) ** EXPONENT


def stats(voltage_v: np.ndarray | None, airborne: np.ndarray | None, ref_v: float | None, corrected: bool,
          source: str = "") -> dict:
    """The ``battery`` diagnostics: whether a voltage was heard, at rest and airborne, and the thrust factor."""
    out = {"voltage": voltage_v is not None and np.size(voltage_v) > 0, "thrust_voltage_v": ref_v,
           "corrected": bool(corrected), "source": source}
    if not out["voltage"]:
        return out
    v = np.asarray(voltage_v, dtype=float)
    air = np.asarray(airborne, dtype=bool) if airborne is not None else np.zeros(v.size, bool)
    rest = float(np.percentile(v, REST_PERCENTILE))
    va = float(np.median(v[air])) if air.any() else math.nan
    ref = ref_v if ref_v is not None else rest
    out.update({"rest_v": rest, "airborne_v": va, "thrust_factor": (va / ref) ** EXPONENT if va > 0 else math.nan})
    return out


def scale_caveat(b: dict | None, rel_2sigma_max: float) -> tuple[float, str, str, str]:
    """(relative std of the given max thrust's scale, why the figures scaled by a given max thrust are not
    valid, why an identified max thrust is not valid, a note) from the ``battery`` diagnostics."""
    if not b:
        return 0.0, "", "", ""
    ref = b.get("thrust_voltage_v")
    if b.get("corrected"):
        f = b.get("thrust_factor", math.nan)
        return 0.0, "", "", (f"thrust scaled by the battery voltage (V / {ref:g} V)² ({b.get('source', '')}): "
                             f"{b.get('airborne_v', math.nan):.2f} V airborne (median), thrust × {f:.3f}")
    if ref is not None and not b.get("voltage"):
        why = (f"battery sag not excluded: the thrust is for {ref:g} V (thrust_voltage_v) and the telemetry has "
               "no battery voltage")
        return math.nan, why, why, ("no battery voltage in the telemetry (SYS_STATUS, BATTERY_STATUS; ULog "
                                    "battery_status; DataFlash BAT): the thrust cannot be corrected for battery sag")
    if not b.get("voltage"):
        return 0.0, "", "", ("no battery voltage in the telemetry: the thrust is not corrected for battery sag "
                             "(a battery-powered vehicle: give [motor] thrust_voltage_v and log the voltage)")
    rest, va = b["rest_v"], b["airborne_v"]
    sag = 1.0 - (va / rest) ** EXPONENT if rest > 0 and va > 0 else 0.0
    sag = max(sag, 0.0)
    seen = (f"{rest:.2f} V at rest, {va:.2f} V airborne: thrust −{100 * sag:.1f} % if it follows V²")
    note = f"thrust_voltage_v not given: the thrust is not corrected for the battery ({seen})"
    why = ""
    if sag >= rel_2sigma_max:
        why = f"battery sag ({seen}): give [motor] thrust_voltage_v, the voltage the max thrust was measured at"
    return 0.5 * sag, why, "", note
