"""One vehicle heard by ``gcs-estimator listen``: its topics, live identification, stream requests, the
progress line, the published estimates and, at the end, its output folder.

Nothing here owns a socket: :class:`VehicleSession` is handed the listener's items and a ``send``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from gcs_estimator.config.airframe import Airframe
from gcs_estimator.identification.live import LiveIdentifier
from gcs_estimator.identification.pipeline import IdentifyOptions
from gcs_estimator.identification.results import IdentificationResult
from gcs_estimator.link.listen_topics import TopicDecoder
from gcs_estimator.link.listener import Item, M, System
from gcs_estimator.link.stream_requests import StreamRequests, wanted_streams
from gcs_estimator.outputs import identification as out_id

CHUNKS_PER_TICK = 4              # ≤ 2 s of flight folded per loop turn: the receive loop stays responsive
REQUEST_WITHOUT_HEARTBEAT_S = 2.0
# NAMED_VALUE_FLOAT name → (IdentificationResult attribute, index or None)
PUBLISHED = {"est_ixx": ("inertia_kg_m2", 0), "est_iyy": ("inertia_kg_m2", 1), "est_izz": ("inertia_kg_m2", 2),
             "est_mass": ("mass_kg", None), "est_tmax": ("max_thrust_per_motor_n", None),
             "est_tau": ("motor_time_constant_s", None), "est_wind_x": ("constant_torque_n_m", 0),
             "est_wind_y": ("constant_torque_n_m", 1), "est_wind_z": ("constant_torque_n_m", 2)}
_SHOWN = (("Ixx", "inertia_kg_m2", 0, 1.0, "%.5g"), ("Iyy", "inertia_kg_m2", 1, 1.0, "%.5g"),
          ("Izz", "inertia_kg_m2", 2, 1.0, "%.5g"), ("m", "mass_kg", None, 1.0, "%.4g"),
          ("Tmax", "max_thrust_per_motor_n", None, 1.0, "%.4g"), ("tau", "motor_time_constant_s", None, 1e3, "%.3g ms"))


def figure(res: IdentificationResult, attr: str, idx: int | None):
    v = getattr(res, attr)
    return v[idx] if idx is not None else v


def autopilot_name(hb) -> str:
    if hb is None:
        return "no heartbeat"
    ap = M.enums["MAV_AUTOPILOT"].get(hb.autopilot)
    ty = M.enums["MAV_TYPE"].get(hb.type)
    return f"{ap.name.replace('MAV_AUTOPILOT_', '') if ap else hb.autopilot} " \
           f"{ty.name.replace('MAV_TYPE_', '').lower() if ty else hb.type}"


class VehicleSession:
    def __init__(self, system: System, af: Airframe, mav, send, say, imu_rate_hz: float,
                 options: IdentifyOptions = IdentifyOptions(), clock=time.monotonic) -> None:
        self.system, self.sysid, self.af, self.mav = system, system.sysid, af, mav
        self._send, self._say_all, self.clock = send, say, clock
        self.imu_rate_hz = imu_rate_hz
        self.options = options
        self.ident = LiveIdentifier(af, options)
        self.decoder = TopicDecoder(self.ident.add, af.motor.command, af.n_rotors, rotor=af.motor.model == "rpm")
        self.requests: StreamRequests | None = None
        self.log: list[str] = []
        self.history: list[list[float]] = []
        self.first_vt = math.nan
        self.lost = False
        self.stop_reason = ""
        self._valid: dict[str, bool] = {}
        self.wall_start = clock()

    # --- events -----------------------------------------------------------------------------
    @property
    def vehicle_time_s(self) -> float:
        return self.decoder.vehicle_time_s

    @property
    def elapsed_s(self) -> float:
        t = self.vehicle_time_s
        return t - self.first_vt if math.isfinite(t) and math.isfinite(self.first_vt) else 0.0

    def say(self, text: str) -> None:
        t = self.vehicle_time_s
        line = f"[sys {self.sysid} t {t:8.3f} s] {text}" if math.isfinite(t) else f"[sys {self.sysid}] {text}"
        self.log.append(line)
        self._say_all(line)

    def send(self, msg) -> None:
        self._send(self.sysid, msg)

    # --- input ------------------------------------------------------------------------------
    def on_item(self, it: Item) -> None:
        if it.msg_id == M.MAVLINK_MSG_ID_COMMAND_ACK:
            m = it.msg
            if m.target_system in (0, self.mav.srcSystem) and m.target_component in (0, self.mav.srcComponent) \
                    and self.requests is not None:
                self.requests.on_ack(m.command, m.result, self.clock())
            return
        if it.msg_id == M.MAVLINK_MSG_ID_STATUSTEXT:
            text = it.msg.text
            self.say(f"vehicle says: {text.decode(errors='replace') if isinstance(text, bytes) else text}")
            return
        self.decoder.on_item(it)
        if not math.isfinite(self.first_vt) and math.isfinite(self.decoder.vehicle_time_s):
            self.first_vt = self.decoder.vehicle_time_s

    def tick(self, now: float) -> None:
        if self.requests is None:
            hb = self.system.heartbeat if self.system.is_vehicle else None
            if hb is not None or now - self.system.first_rx > REQUEST_WITHOUT_HEARTBEAT_S:
                comp = self.system.autopilot_compid or 1
                ap = hb.autopilot if hb is not None else None
                self.say(f"asking for the telemetry rates needed ({autopilot_name(hb)}, component {comp})")
                self.requests = StreamRequests(self.mav, (self.sysid, comp), ap,
                                               wanted_streams(ap, self.af.motor.command, self.imu_rate_hz,
                                                              rotor=self.af.motor.model == "rpm"),
                                               self.send, self.say)
        if self.requests is not None:
            self.requests.poll(now)
        self.ident.voltage_source = self.decoder.voltage_source
        self.ident.rotor_source = self.decoder.rotor_source
        self.ident.process(max_chunks=CHUNKS_PER_TICK)

    # --- live estimates ---------------------------------------------------------------------
    def result(self) -> IdentificationResult:
        return self.ident.result()

    def named_values(self, res: IdentificationResult) -> dict[str, float]:
        out = {}
        for name, (attr, idx) in PUBLISHED.items():
            e = figure(res, attr, idx)
            out[name] = float(e.value) if e.valid and math.isfinite(e.value) else math.nan
        return out

    def lag_s(self) -> float:
        """How far the identification is behind the newest IMU sample (s of vehicle time)."""
        li = self.ident
        if not math.isfinite(li.dt):
            return math.nan
        return self.vehicle_time_s - float(li.clock.time(li.next_index))

    def record(self, res: IdentificationResult) -> None:
        """One row of live_estimates.csv, and an event when a figure turns valid or invalid."""
        row = [self.vehicle_time_s, self.clock() - self.wall_start]
        for label, attr, idx, _, _ in _SHOWN:
            e = figure(res, attr, idx)
            row += [e.value, e.std, float(e.valid)]
            was = self._valid.get(label, False)
            if e.valid != was:
                self._valid[label] = e.valid
                self.say(f"{label} {'valid' if e.valid else 'no longer valid'}: {e.value:.6g} ± {e.std:.2g}"
                         + ("" if e.valid else f" ({e.reason})"))
        self.history.append(row)

    def progress_line(self, res: IdentificationResult) -> str:
        d = res.diagnostics
        rates = self.decoder.rates
        imu = rates[self.decoder.imu_kind].hz if self.decoder.imu_kind else 0.0
        out = rates[self.decoder.output_kind].hz
        src = self.decoder.rotor_source
        rpm = f" rpm {rates[src].hz if src else 0.0:3.0f} Hz" if self.decoder.rotor else ""
        parts = [f"sys {self.sysid} t {self.elapsed_s:6.1f} s", f"imu {imu:3.0f} Hz out {out:3.0f} Hz{rpm}",
                 f"air {d.get('airborne_s', 0.0):5.1f} s", f"lost {self.system.lost}"]
        for label, attr, idx, scale, fmt in _SHOWN:
            e = figure(res, attr, idx)
            if e.source == "given":
                continue
            if not math.isfinite(e.value):
                parts.append(f"{label} —")
                continue
            rel = f" ±{200 * e.std / abs(e.value):.1f}%" if e.value and math.isfinite(e.std) else ""
            parts.append(f"{label} {fmt % (e.value * scale)}{rel}{' ok' if e.valid else ' ?'}")
        return " | ".join(parts)

    # --- the end ----------------------------------------------------------------------------
    def finalize(self, folder: Path, meta: dict, log: list[str] | None = None) -> IdentificationResult:
        """Write the vehicle's outputs into ``folder``; ``log``: the lines its run.log starts with (default:
        this vehicle's own; with one vehicle, the whole session's)."""
        from gcs_estimator.runtime.identify import _write_outputs

        self.ident.voltage_source = self.decoder.voltage_source
        self.ident.rotor_source = self.decoder.rotor_source
        self.ident.finish()
        res = self.ident.result()
        if self.decoder.outputs_other_seen and res.missing:
            other = "ACTUATOR_OUTPUT_STATUS" if self.af.motor.command == "pwm" else "SERVO_OUTPUT_RAW"
            res.missing[:] = [f"{m} (the vehicle sends {other}: use command = "
                              f"'{'normalized' if self.af.motor.command == 'pwm' else 'pwm'}')"
                              if m.startswith("no actuator outputs") else m for m in res.missing]
        res.notes[:0] = list(self.decoder.notes)
        if self.ident.out_of_order:
            res.notes.append(f"{self.ident.out_of_order} samples older than their topic's latest were dropped")
        folder.mkdir(parents=True, exist_ok=True)
        meta = {**meta, "system_id": self.sysid, "autopilot": autopilot_name(self.system.heartbeat),
                "messages_received": self.system.received, "messages_lost": self.system.lost,
                "stream_requests": self.requests.states() if self.requests is not None else {},
                "rates_hz": {k: round(v.hz, 2) for k, v in self.decoder.rates.items()},
                "samples": {k: v.count for k, v in self.decoder.rates.items()},
                "listened_s": self.elapsed_s, "stop": self.stop_reason}
        data = self.ident.flight_data()
        if data is not None:
            meta["t_span_s"] = [float(data.t_s[0]), float(data.t_s[-1])]
            _write_outputs(folder, data, self.af, res, self.options, meta)
        else:
            out_id.write_estimates(folder, res, meta)
        self._write_history(folder)
        lines = [*(self.log if log is None else log), *res.missing, *res.notes,
                 f"system {self.sysid} ({meta['autopilot']}): {self.stop_reason}; {self.system.received} messages, "
                 f"{self.system.lost} lost", *out_id.summary_lines(res)]
        (folder / "run.log").write_text("\n".join(lines) + "\n", encoding="utf-8")
        return res

    def _write_history(self, folder: Path) -> None:
        names = ["t_s", "wall_s"]
        for label, *_ in _SHOWN:
            names += [label.lower(), f"{label.lower()}_std", f"{label.lower()}_valid"]
        arr = np.array(self.history, dtype=float).reshape(-1, len(names))
        with open(folder / "live_estimates.csv", "w", encoding="utf-8") as f:
            f.write(",".join(names) + "\n")
            np.savetxt(f, arr, fmt="%.10g", delimiter=",")
