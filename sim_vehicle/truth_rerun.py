"""Ground truth into a Rerun recording (optional; ``sim-vehicle --rerun-save FILE / --rerun-connect URL``).

:class:`RerunTruthWriter` is a :class:`~sim_vehicle.truth.TruthWriter` (truth.json / truth.csv as usual) that
also logs the truth, decimated, to Rerun under its own entity path ``/truth/...``, on the ``vehicle_time``
timeline (a duration, the vehicle time ``t_s`` that the telemetry's ``time_usec`` carries), with the
recording id the caller gives. A ground station that logs its dashboard with the same application id and
recording id gets one recording: merge the two files (``rerun rrd merge``) or stream both to one viewer.
Nothing of this goes on the MAVLink link; the estimator never sees it.

Entities (all ``Scalars`` unless said):

    /truth/ixx, /truth/iyy, /truth/izz   true inertia, kg·m² (constant; logged with every sample so it draws)
    /truth/mass                          true mass, kg (steps at the scenario's mass events)
    /truth/wind_x, wind_y, wind_z        true wind torque, FRD body, N·m
    /truth/attitude/roll, pitch, yaw     true attitude, degrees
    /truth/altitude                      true altitude, z up, m
    /truth/events                        TextLog: mass changes, armed / disarmed (as the vehicle saw them)

Cost on the vehicle's hot path: ``row()`` adds one float comparison per step (plus two for the mass and
armed changes); a sample is kept every 1/``hz`` s of vehicle time (25 Hz by default) and the samples are
sent as ONE Arrow record batch in :meth:`flush`, which the link calls once per simulated second. The
Rerun stream's sinks are attached at the first flush (by then, in lockstep, the ground station's viewer
is listening), and Rerun encodes and writes on its own threads.

Memory: Rerun's file writer keeps an index entry per chunk until the file is closed (the RRD footer's
manifest; ~11 chunks per batch here). Saving only (no ``connect_url``: nobody watches live), the samples
are therefore sent once per ``FILE_ONLY_SEND_S`` (30 s) of vehicle time (≤ 750 samples held): 30× fewer
chunks over a flight. Streaming to a viewer, every flush sends.
"""

from __future__ import annotations

import math
import os
import uuid
from typing import Sequence

from sim_vehicle.truth import TruthWriter

APPLICATION_ID = "gcs_estimator"      # the ground station's dashboard application id (one recording)
TIMELINE = "vehicle_time"
DEFAULT_HZ = 25.0
FILE_ONLY_SEND_S = 30.0     # vehicle time of samples per batch when only saving (see Memory above)

# (entity path, index in a kept sample)
_SAMPLE = ("t", "roll", "pitch", "yaw", "alt", "mass", "wx", "wy", "wz")
_SCALAR_PATHS = (
    ("/truth/attitude/roll", 1), ("/truth/attitude/pitch", 2), ("/truth/attitude/yaw", 3),
    ("/truth/altitude", 4), ("/truth/mass", 5),
    ("/truth/wind_x", 6), ("/truth/wind_y", 7), ("/truth/wind_z", 8),
)


class RerunTruthWriter(TruthWriter):
    """TruthWriter + decimated truth to Rerun. See the module docstring."""

    def __init__(self, log_dir: str, inertia_kg_m2: Sequence[float], *, recording_id: str | None = None,
                 save_path: str | None = None, connect_url: str | None = None, hz: float = DEFAULT_HZ,
                 application_id: str = APPLICATION_ID) -> None:
        import numpy as np
        import pyarrow as pa
        import rerun as rr

        if not (save_path or connect_url):
            raise ValueError("RerunTruthWriter needs save_path and/or connect_url")
        if not (hz > 0.0 and math.isfinite(hz)):
            raise ValueError(f"hz must be > 0, got {hz!r}")
        super().__init__(log_dir)
        self._np, self._pa, self._rr = np, pa, rr
        self.recording_id = recording_id or str(uuid.uuid4())
        self.save_path = os.path.abspath(save_path) if save_path else None
        self.connect_url = connect_url
        self._hz = float(hz)
        self._inertia = tuple(float(x) for x in inertia_kg_m2)
        # not the global stream; no properties: the dashboard names the recording
        self.rec = rr.RecordingStream(application_id, recording_id=self.recording_id, send_properties=False)
        self.rec.set_log_tick_enabled(False)     # ONE timeline: vehicle_time
        self.rec.set_log_time_enabled(False)
        self._sinks_set = False
        self._next_t = -math.inf
        self._last_mass: float | None = None
        self._last_armed: bool | None = None
        self._samples: list[tuple] = []
        self._events: list[tuple[float, str, str]] = []
        self._schema = None
        self.samples_sent = 0
        self._send_span_s = 0.0 if connect_url else FILE_ONLY_SEND_S

    # --- hot path -------------------------------------------------------------------------
    def row(self, t_s: float, state: Sequence[float], euler_rpy: Sequence[float],
            mass_kg: float, wind_b_n_m: Sequence[float], armed: bool) -> None:
        TruthWriter.row(self, t_s, state, euler_rpy, mass_kg, wind_b_n_m, armed)
        if t_s >= self._next_t or mass_kg != self._last_mass or armed != self._last_armed:
            self._keep(t_s, state, euler_rpy, mass_kg, wind_b_n_m, armed)

    def _keep(self, t_s, state, euler_rpy, mass_kg, wind_b_n_m, armed) -> None:
        if self._last_mass is not None and mass_kg != self._last_mass:
            self._events.append((t_s, "mass_changed",
                                 f"true mass {self._last_mass:.6g} kg -> {mass_kg:.6g} kg (scenario event)"))
        if self._last_armed is not None and armed != self._last_armed:
            self._events.append((t_s, "armed" if armed else "disarmed",
                                 "the vehicle is " + ("armed" if armed else "disarmed")))
        self._last_mass, self._last_armed = mass_kg, armed
        if t_s >= self._next_t:
            self._next_t = (math.floor(t_s * self._hz + 1e-9) + 1.0) / self._hz
        d = 180.0 / math.pi
        self._samples.append((t_s, euler_rpy[0] * d, euler_rpy[1] * d, euler_rpy[2] * d, -state[2], mass_kg,
                              wind_b_n_m[0], wind_b_n_m[1], wind_b_n_m[2]))

    # --- once per simulated second ----------------------------------------------------------
    def flush(self, force: bool = False) -> None:
        TruthWriter.flush(self)
        held = self._samples[-1][0] - self._samples[0][0] if self._samples else 0.0
        if (self._samples or self._events) and (force or not held < self._send_span_s):
            try:
                self._send()
            except Exception:  # noqa: BLE001 — the truth files matter more than the recording
                self._samples.clear()
                self._events.clear()

    def _attach(self) -> None:
        rr = self._rr
        sinks = []
        if self.save_path:
            sinks.append(rr.FileSink(self.save_path))
        if self.connect_url:
            sinks.append(rr.GrpcSink(self.connect_url))
        self.rec.set_sinks(*sinks)
        grey = (170, 170, 170)
        for path, _ in _SCALAR_PATHS:
            if path.startswith(("/truth/attitude", "/truth/altitude")):
                self.rec.log(path, rr.SeriesLines(names=["true"], colors=[grey], widths=[1.0]), static=True)
        self._sinks_set = True

    def _send(self) -> None:
        if not self._sinks_set:
            self._attach()
        np, pa = self._np, self._pa
        if self._samples:
            a = np.array(self._samples, dtype=np.float64)
            self._samples.clear()
            n = len(a)
            t = pa.array(np.round(a[:, 0] * 1e9).astype(np.int64).astype("timedelta64[ns]"))
            cols = [t] + [pa.array(a[:, i]) for _, i in _SCALAR_PATHS] + \
                   [pa.array(np.full(n, v)) for v in self._inertia]
            if self._schema is None:
                paths = [p for p, _ in _SCALAR_PATHS] + ["/truth/ixx", "/truth/iyy", "/truth/izz"]
                self._schema = pa.schema(
                    [pa.field(TIMELINE, pa.duration("ns"), nullable=False,
                              metadata={"rerun:kind": "index", "rerun:index_name": TIMELINE})]
                    + [pa.field(f"{p}:Scalars:scalars", pa.float64(),
                                metadata={"rerun:entity_path": p, "rerun:archetype": "rerun.archetypes.Scalars",
                                          "rerun:component": "Scalars:scalars",
                                          "rerun:component_type": "rerun.components.Scalar",
                                          "rerun:kind": "data"}) for p in paths])
            self.rec.send_record_batch(pa.RecordBatch.from_arrays(cols, schema=self._schema))
            self.samples_sent += n
        if self._events:
            rr = self._rr
            ev, self._events = self._events, []
            self.rec.send_columns(
                "/truth/events",
                indexes=[rr.TimeColumn(TIMELINE, duration=np.round(np.array([e[0] for e in ev]) * 1e9)
                                       .astype(np.int64).astype("timedelta64[ns]"))],
                columns=rr.TextLog.columns(text=[f"[{k}] {x}" for _, k, x in ev],
                                           level=["WARN" if k == "mass_changed" else "INFO" for _, k, _ in ev]))

    def close(self) -> None:
        """Send what is left, finalize the .rrd (footer), then close truth.csv."""
        try:
            self.flush(force=True)
            if self._sinks_set:
                self.rec.flush(timeout_sec=10.0)
            self.rec.disconnect()
        except Exception:  # noqa: BLE001
            pass
        TruthWriter.close(self)
