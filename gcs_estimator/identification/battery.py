"""The battery and the thrust: a motor's thrust at a given command follows the pack's voltage.

An ESC drives its motor with a duty cycle of the battery voltage, so the motor sees (command-dependent
duty) × V; the rotor speed it settles at is proportional to that voltage (a brushless motor spins at
about KV × its voltage less the load's share) and the thrust goes with the speed squared. At the same
command, then,

    T(x, V) = T_max · curve(x) · (V / V_ref)²            (V_ref: the voltage curve and T_max were measured at)

— the law the project's simulator uses (sim_vehicle/physics/actuators.py: the settled thrust × (V/V_full)²,
V the pack's terminal voltage under load, which is what SYS_STATUS reports). ArduPilot's own compensation
(AP_MotorsMulticopter's lift_max, MOT_BAT_VOLT_MAX) takes (1 − e)·v + e·v² with its thrust expo e, of the
*resting* voltage (sag removed, filtered at 0.5 Hz) over the full one: between the linear and the square
law, and blind to the instantaneous sag; a pack 5 % down in voltage loses about 10 % of its thrust by the
square law, 5–10 % by ArduPilot's. V is the voltage at the motors: the one the telemetry reports, under load.

With ``[motor] thrust_voltage_v`` (V_ref) in the airframe and a voltage in the telemetry, every thrust
column of the regression is scaled by (V/V_ref)² (:func:`supply_scale`), so T_max, the mass and the
inertia come out for the airframe's V_ref. Without one of the two the thrust is not corrected, and what
the flight shows of the battery decides the validity (:func:`scale_caveat`):

- V_ref given, no voltage: sag cannot be excluded, so the figures scaled by the given max thrust (and an
  identified max thrust, which would be the flight's, not V_ref's) are not valid;
- no V_ref, a voltage: the vehicle runs on a battery, and a given max thrust cannot be referred to the
  flight's voltage (a log that starts in the air shows only part of the sag, and the test stand's voltage
  is not in it): the figures it scales are not valid; the note gives the pack at rest (the highest voltage
  heard) and airborne (the median). With the mass given instead, the inertia does not depend on the thrust
  scale and stays valid; the identified max thrust is the flight's, at its voltage. Nothing is corrected:
  a vehicle whose thrust does not follow its battery (a simulator's, an ESC that compensates) would be
  corrected wrongly — only the airframe can say that it does;
- neither: nothing is known of a battery (a bench supply, a simulator without one): a note says so;
- applied outputs (``actuator_feedback = "applied"``) are the thrust the motors make, the battery's share
  already in them: nothing to correct or to say.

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
          source: str = "", applied: bool = False) -> dict:
    """The ``battery`` diagnostics: whether a voltage was heard, at rest and airborne, and the thrust factor.
    ``applied``: the outputs are the thrust applied, the battery's share already in them."""
    out = {"voltage": voltage_v is not None and np.size(voltage_v) > 0, "thrust_voltage_v": ref_v,
           "corrected": bool(corrected), "source": source, "applied": bool(applied)}
    if not out["voltage"]:
        return out
    v = np.asarray(voltage_v, dtype=float)
    air = np.asarray(airborne, dtype=bool) if airborne is not None else np.zeros(v.size, bool)
    rest = float(np.percentile(v, REST_PERCENTILE))
    va = float(np.median(v[air])) if air.any() else math.nan
    ref = ref_v if ref_v is not None else rest
    out.update({"rest_v": rest, "airborne_v": va, "thrust_factor": (va / ref) ** EXPONENT if va > 0 else math.nan})
    return out


def scale_caveat(b: dict | None) -> tuple[str, str, str]:
    """(why the figures scaled by a given max thrust are not valid, why an identified max thrust is not valid,
    a note) from the ``battery`` diagnostics (:func:`stats`)."""
    if not b or b.get("applied"):
        return "", "", ""
    ref = b.get("thrust_voltage_v")
    if b.get("corrected"):
        f = b.get("thrust_factor", math.nan)
        return "", "", (f"thrust scaled by the battery voltage (V / {ref:g} V)² ({b.get('source', '')}): "
                        f"{b.get('airborne_v', math.nan):.2f} V airborne (median), thrust × {f:.3f}")
    if ref is not None and not b.get("voltage"):
        why = (f"battery sag not excluded: the thrust is for {ref:g} V (thrust_voltage_v) and the telemetry has "
               "no battery voltage")
        return why, why, ("no battery voltage in the telemetry (SYS_STATUS, BATTERY_STATUS; ULog battery_status; "
                          "DataFlash BAT): the thrust cannot be corrected for battery sag")
    if not b.get("voltage"):
        return "", "", ("no battery voltage in the telemetry: the thrust is not corrected for battery sag (a "
                        "battery-powered vehicle: give [motor] thrust_voltage_v and log the voltage)")
    rest, va = b["rest_v"], b["airborne_v"]
    sag = max(1.0 - (va / rest) ** EXPONENT, 0.0) if rest > 0 and va > 0 else math.nan
    seen = f"{rest:.2f} V at rest, {va:.2f} V airborne: thrust −{100 * sag:.1f} % if it follows V²"
    why = (f"the max thrust is given without the voltage it holds at and the vehicle runs on a battery ({seen}): "
           "give [motor] thrust_voltage_v")
    return why, "", (f"thrust_voltage_v not given: the thrust is not corrected for the battery ({seen}); an "
                     f"identified max thrust is the flight's, at {va:.2f} V")


class LiveBattery:
    """The battery's share chunk by chunk (a live identifier): the thrust factor of each chunk and, decimated,
    the voltages and airborne flags the statistics need."""

    KEEP_EVERY = 10          # grid samples per voltage sample kept for the statistics

    def __init__(self, ref_v: float | None, commanded: bool) -> None:
        self.ref_v, self.corrects, self.applied = ref_v, ref_v is not None and commanded, not commanded
        self.v: list[np.ndarray] = []
        self.air: list[np.ndarray] = []

    def chunk(self, voltage_v: np.ndarray, airborne: np.ndarray) -> np.ndarray | None:
        """``voltage_v`` on the chunk's grid (its last point is the next chunk's first) → the factor, or None."""
        n = voltage_v.size - 1
        self.v.append(voltage_v[:n:self.KEEP_EVERY].copy())
        self.air.append(np.asarray(airborne)[:n:self.KEEP_EVERY].copy())
        return supply_scale(voltage_v, self.ref_v) if self.corrects else None

    def stats(self, source: str) -> dict:
        heard = bool(self.v)
        v = np.concatenate(self.v) if heard else None
        air = np.concatenate(self.air) if heard else None
        return stats(v, air, self.ref_v, self.corrects and heard, source, self.applied)
