"""Rerun dashboard: a :class:`~gcs_estimator.outputs.records.Sink` that logs the service's row blocks to Rerun.

Every run writes ``out_dir/dashboard.rrd`` (open it later with ``rerun dashboard.rrd``), whatever the mode:

* ``"off"``   — file only;
* ``"spawn"`` — file + a native Rerun viewer (a separate, detached ``rerun`` process, left open at close);
* ``"web"``   — file + a ``rerun --serve-web`` child process bound to 127.0.0.1 (gRPC proxy + web viewer);
  :attr:`Dashboard.url` is the page to open; :meth:`Dashboard.close` stops that process.

One :class:`rerun.RecordingStream` (never the global one) tees to its sinks with ``set_sinks``.
All data sit on ONE timeline, ``vehicle_time`` (a duration, from the rows' ``t_s``), so live and replayed
runs look alike. Each block is sent as ONE Arrow record batch (``send_record_batch``; Rerun splits it into one
chunk per entity) — no per-sample calls; the 3D pose is decimated to ``pose_hz`` (30 Hz by default) and sent
as a second batch.

Threading: the sink methods (``on_rows``, ``on_link``, ``on_event``, ``set_truth``) run on the service's
loop thread and only put the block on a bounded queue (a copy, a few µs); a worker thread does all the
Rerun work (coalescing row blocks that waited).

Memory: Rerun's file writer streams the data to dashboard.rrd, but keeps an index entry per chunk until
the file is closed (the RRD footer's manifest) — measured ~1.7 kB per chunk, ~20 chunks per logged block:
logging every 256-row block, the process grew by ~17 kB per second of flight (41 MB over 2400 s). In mode
"off" (nobody watches live) the rows and link rows are therefore gathered for ``FILE_ONLY_BATCH_S`` (30 s)
of vehicle time (7500 rows at 250 Hz, 2.5 MB) and logged as one block: 15× fewer chunks (1643 instead of
24973 for 2400 s of synthetic rows), the growth within the measurement's noise (bench/bench_memory.py). The live modes log every block as it comes. A hard
kill loses what was gathered (timeseries.csv has every row). If the worker ever falls behind by ``queue_items`` items,
new items are dropped and counted (:attr:`Dashboard.dropped`, reported as an event at close) — the loop
never waits. Call the sink methods from one thread.

Frames: world NED, body FRD (``docs/architecture.md``). The vehicle's Transform3D is the rotation
FRD body → NED world from the filtered ZYX Euler angles (ψ, θ, φ) and the translation
(x_hold = 0, y_m, −z_up_m) in NED. The wind-torque arrow is drawn in body FRD axes (child of /vehicle).
Time series of angles are in degrees; altitude is z up, metres.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import queue
import threading
import uuid
import weakref
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # typing.Self is 3.11+; the project supports 3.10
    from typing_extensions import Self

import numpy as np
import pyarrow as pa
import rerun as rr

from gcs_estimator.outputs.dashboard_layout import ATTITUDE_PANELS, TIMELINE, make_blueprint
from gcs_estimator.outputs.records import COL, LINK_COLUMNS, Event
from gcs_estimator.outputs.rerun_tools import (  # noqa: F401 — re-exported: the viewer process, .rrd files
    _terminate,
    _viewer_env,
    _wait_listening,
    entity_paths,
    free_loopback_port,
    load_scalars,
    merge_into,
    recording_ids,
    rerun_executable,
)

MODES = ("off", "spawn", "web")
FILE_ONLY_BATCH_S = 30.0     # mode "off": vehicle time of rows gathered per logged block (see Memory above)
RIG_MODES = ("educational", "free")
RRD_NAME = "dashboard.rrd"
# drawing of the educational rig (not to scale of any real rig): posts at y = ±half width, height in m
RIG_HALF_WIDTH_M, RIG_HEIGHT_M = 0.9, 1.6
APPLICATION_ID = "gcs_estimator"

# parameter key -> (estimate column, 1-sigma column or None, paper-law column or None)
PARAM_COLUMNS: dict[str, tuple[str, str | None, str | None]] = {
    "ixx": ("ixx_kg_m2", "ixx_std", "ixx_paper"),
    "iyy": ("iyy_kg_m2", "iyy_std", "iyy_paper"),
    "izz": ("izz_kg_m2", "izz_std", "izz_paper"),
    "mass": ("mass_kg", "mass_std", "mass_paper"),
    "wind_x": ("wind_x_n_m", "wind_x_std", None),
    "wind_y": ("wind_y_n_m", "wind_y_std", None),
    "wind_z": ("wind_z_n_m", "wind_z_std", None),
}
# the series (in order) of each /params/<key> entity: estimate, then ±2σ band and paper law where they exist
PARAM_SERIES: dict[str, tuple[str, ...]] = {
    key: ("estimate",) + (("minus_2sigma", "plus_2sigma") if std else ()) + (("paper_law",) if paper else ())
    for key, (_, std, paper) in PARAM_COLUMNS.items()
}
# series of /attitude/<roll|pitch|yaw> (degrees) and /altitude (m, z up)
TRACKING_SERIES = ("desired", "actual")
# truth dict keys accepted: the parameter key ("ixx") or its STEP_COLUMNS name ("ixx_kg_m2").
_TRUTH_ALIASES = {est: key for key, (est, _, _) in PARAM_COLUMNS.items()} | {k: k for k in PARAM_COLUMNS}

_ATT_COLS = {"roll": ("phi_d_rad", "phi_rad"), "pitch": ("theta_d_rad", "theta_rad"), "yaw": ("psi_d_rad", "psi_rad")}
_LINK = {name: i for i, name in enumerate(LINK_COLUMNS)}
_EVENT_LEVEL = {"link_lost": "WARN", "error": "ERROR", "failsafe": "WARN", "warning": "WARN", "telemetry_gap": "WARN"}

_C_DESIRED = (255, 160, 40)
_C_ACTUAL = (31, 119, 180)
_C_EST = (214, 39, 40)
_C_BAND = (255, 152, 150)
_C_PAPER = (44, 160, 44)
_C_TRUTH = (235, 235, 235)
_C_MOTORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40)]


def euler_zyx_to_quat_xyzw(psi: np.ndarray, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of R = Rz(ψ) Ry(θ) Rx(φ): FRD body → NED world. Shape (n, 4)."""
    cy, sy = np.cos(psi / 2), np.sin(psi / 2)
    cp, sp = np.cos(theta / 2), np.sin(theta / 2)
    cr, sr = np.cos(phi / 2), np.sin(phi / 2)
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    return np.stack([x, y, z, w], axis=1)


_TIME_FIELD = pa.field(TIMELINE, pa.duration("ns"), nullable=False,
                       metadata={"rerun:kind": "index", "rerun:index_name": TIMELINE})


def _scalar_field(path: str, multi: bool) -> pa.Field:
    md = {"rerun:entity_path": path, "rerun:archetype": "rerun.archetypes.Scalars",
          "rerun:component": "Scalars:scalars", "rerun:component_type": "rerun.components.Scalar",
          "rerun:kind": "data"}
    # a plain float64 column is wrapped by Rerun as one scalar per row; a list column is k series per row
    return pa.field(f"{path}:Scalars:scalars", pa.list_(pa.float64()) if multi else pa.float64(), metadata=md)


def _vector_fields() -> dict[str, tuple[pa.DataType, dict[str, str]]]:
    """Arrow list type and Rerun metadata of the vector components the pose uses, taken from Rerun's archetypes."""
    out = {}
    one = np.zeros((1, 3))
    for columns in (rr.Transform3D.columns(translation=one, quaternion=[[0.0, 0.0, 0.0, 1.0]]),
                    rr.Arrows3D.columns(vectors=one, origins=one)):
        for column in columns:
            d = column.component_descriptor()
            md = {"rerun:component": d.component, "rerun:kind": "data"}
            if d.archetype:
                md["rerun:archetype"] = d.archetype
            if d.component_type:
                md["rerun:component_type"] = d.component_type
            out[d.component] = (column.as_arrow_array().type, md)
    return out


_VECTOR_FIELDS = _vector_fields()


def _durations(t_s: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")


class Dashboard:
    """Sink that logs to Rerun. See the module docstring.

    Parameters beyond the contract (all keyword, with defaults): ``pose_hz`` (3D decimation),
    ``arm_length_m`` (drawing only), ``wind_arrow_m_per_n_m`` (arrow length per N·m of wind torque),
    ``recording_id`` (Rerun's; give the simulator the same one to share the recording, default random),
    ``grpc_port`` (the live viewer's, default a free one), ``threaded`` (default True: the Rerun work runs on a
    worker thread fed by a bounded queue of ``queue_items`` items; the sink methods only enqueue, never block,
    and count what they had to drop in :attr:`dropped`).
    """

    # 14 parameters: 6 + keyword-only options with defaults, documented above (tests/test_code_shape.py ALLOWED)
    def __init__(
        self,
        out_dir: str | os.PathLike,
        mode: str = "off",
        experiment_name: str = "experiment",
        rig_mode: str = "educational",
        truth: Mapping[str, float] | None = None,
        web_port: int | None = None,
        *,
        pose_hz: float = 30.0,
        arm_length_m: float = 0.25,
        wind_arrow_m_per_n_m: float = 5.0,
        grpc_port: int | None = None,
        recording_id: str | None = None,
        threaded: bool = True,
        queue_items: int = 64,
        switch_interval_s: float | None = 0.0005,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if rig_mode not in RIG_MODES:
            raise ValueError(f"rig_mode must be one of {RIG_MODES}, got {rig_mode!r}")
        self.mode = mode
        self.rig_mode = rig_mode
        self.experiment_name = experiment_name
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.rrd_path = self.out_dir / RRD_NAME
        self._pose_hz = float(pose_hz)
        self._arm = float(arm_length_m)
        self._wind_scale = float(wind_arrow_m_per_n_m)
        self._last_pose_bin: float = -math.inf
        self._truth: dict[str, float] = {}
        self._truth_t0_logged = False
        self._proc: subprocess.Popen | None = None
        self._url: str | None = None
        self._closed = False
        self._schemas: dict[tuple, pa.Schema] = {}
        self._last_t = 0.0
        self.dropped = 0                 # items (row/link blocks, events) dropped because the worker lagged
        self.coalesced = 0               # row blocks merged with the next one by the worker
        self.errors = 0                  # items the worker failed to log (the run goes on)
        self.batch_s = FILE_ONLY_BATCH_S if mode == "off" else 0.0
        self._held: dict[str, list[np.ndarray]] = {"rows": [], "link": []}   # gathered for batch_s
        self._queue: queue.Queue | None = queue.Queue(maxsize=queue_items) if threaded else None
        self._worker: threading.Thread | None = None

        self._open_recording(recording_id, web_port, grpc_port)
        self._log_static()
        if truth:
            self.set_truth(truth)
        self._old_switch_interval: float | None = None
        if self._queue is not None:
            self._start_worker(switch_interval_s)

    def _open_recording(self, recording_id: str | None, web_port: int | None, grpc_port: int | None) -> None:
        """The recording stream: dashboard.rrd, plus the live viewer in "web" / "spawn" mode, with the layout."""
        # one application id for every run: the viewer keeps one layout; the run is the recording name
        self.recording_id = recording_id or str(uuid.uuid4())
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id, send_properties=True)
        self.rec.set_log_tick_enabled(False)  # ONE timeline: vehicle_time
        self.rec.set_log_time_enabled(False)

        sinks: list = [rr.FileSink(str(self.rrd_path))]
        if self.mode == "web":
            sinks.append(rr.GrpcSink(self._start_web(web_port, grpc_port)))
        elif self.mode == "spawn":
            sinks.append(rr.GrpcSink(self._start_native(grpc_port)))
        blueprint = make_blueprint(self.rig_mode)
        self.rec.set_sinks(*sinks, default_blueprint=blueprint)
        if self.mode != "off":
            # make it the active layout in the live viewer too
            self.rec.send_blueprint(blueprint, make_active=True, make_default=True)
        self.rec.send_recording_name(self.experiment_name)

    def _start_worker(self, switch_interval_s: float | None) -> None:
        # The worker holds the GIL while it builds a block (~1-2 ms of numpy/pyarrow); a loop thread that
        # wakes up meanwhile waits for the interpreter's switch interval (5 ms by default) — longer than a
        # 500 Hz period. A shorter one bounds that wait (restored at close).
        if switch_interval_s is not None and switch_interval_s < sys.getswitchinterval():
            self._old_switch_interval = sys.getswitchinterval()
            sys.setswitchinterval(switch_interval_s)
        self._worker = threading.Thread(target=self._work, name="dashboard", daemon=True)
        self._worker.start()

    # ------------------------------------------------------------------ worker
    def _submit(self, kind: str, payload) -> None:
        """The loop's side: hand the item to the worker; never blocks (drops and counts when full)."""
        if self._queue is None:
            self._handle(kind, payload)
            return
        try:
            self._queue.put_nowait((kind, payload))
        except queue.Full:
            self.dropped += 1

    def _work(self) -> None:
        q = self._queue
        while True:
            items = [q.get()]
            while True:                   # take whatever else is waiting: consecutive row blocks are coalesced
                try:
                    items.append(q.get_nowait())
                except queue.Empty:
                    break
            stop = False
            merged: list = []
            for item in items:
                if item is None:
                    stop = True
                    continue
                if merged and item[0] == "rows" and merged[-1][0] == "rows":
                    merged[-1] = ("rows", np.concatenate([merged[-1][1], item[1]]))
                    self.coalesced += 1
                else:
                    merged.append(item)
            for kind, payload in merged:
                try:
                    self._handle(kind, payload)
                except Exception:  # noqa: BLE001 — the dashboard must never stop the run
                    self.errors += 1
            if stop:
                self._release()
                return

    def _handle(self, kind: str, payload) -> None:
        if kind in ("rows", "link"):
            self._hold(kind, payload)
        elif kind == "event":
            self._log_event(payload)
        elif kind == "truth":
            self._set_truth(*payload)

    def _hold(self, kind: str, block: np.ndarray, force: bool = False) -> None:
        """Gather row (link) blocks until they span ``batch_s`` of vehicle time, then log them as one."""
        held = self._held[kind]
        if block is not None:
            held.append(block)
        if not held:
            return
        t0, t1 = held[0][0, 0], held[-1][-1, 0]             # t_s is column 0 of both layouts
        if force or not t1 - t0 < self.batch_s:         # (a NaN span logs at once)
            rows = held[0] if len(held) == 1 else np.concatenate(held)
            held.clear()
            (self._log_rows if kind == "rows" else self._log_link)(rows)

    def _release(self) -> None:
        for kind in ("rows", "link"):
            try:
                self._hold(kind, None, force=True)
            except Exception:  # noqa: BLE001 — the dashboard must never stop the run
                self.errors += 1

    # ------------------------------------------------------------------ viewers
    @property
    def url(self) -> str | None:
        """The web viewer's URL (mode "web"), else None."""
        return self._url

    def _start_web(self, web_port: int | None, grpc_port: int | None) -> str:
        grpc_port = grpc_port or free_loopback_port()
        web_port = web_port or free_loopback_port()
        cmd = [rerun_executable(), "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port),
               "--web-viewer-port", str(web_port)]
        # same process group as the service: a Ctrl+C stops it too; finalize() covers exits without close()
        self._proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, env=_viewer_env())
        weakref.finalize(self, _terminate, self._proc)
        try:
            _wait_listening(grpc_port, self._proc)
            _wait_listening(web_port, self._proc)
        except Exception:
            self._stop_proc()
            raise
        proxy = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        self.web_port, self.grpc_port = web_port, grpc_port
        self._url = f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
        return proxy

    def _start_native(self, grpc_port: int | None) -> str:
        grpc_port = grpc_port or free_loopback_port()
        # detached: the viewer stays open after the run so the operator can keep looking
        cmd = [rerun_executable(), "--bind", "127.0.0.1", "--port", str(grpc_port), "--expect-data-soon"]
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True, env=_viewer_env())
        _wait_listening(grpc_port, proc)
        self.grpc_port = grpc_port
        self.viewer_pid = proc.pid
        return f"rerun+http://127.0.0.1:{grpc_port}/proxy"

    def _stop_proc(self) -> None:
        if self._proc is not None:
            _terminate(self._proc)
            self._proc = None

    # ------------------------------------------------------------------ static content
    def _log_static(self) -> None:
        rec = self.rec
        rec.log("/", rr.ViewCoordinates.FRD, static=True)  # world NED = x north (fwd), y east (right), z down
        rec.log("/world/axes", rr.Arrows3D(vectors=[[0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.5]],
                                           colors=[(255, 0, 0), (0, 255, 0), (0, 0, 255)],
                                           labels=["N", "E", "D"]), static=True)
        d = self._arm / math.sqrt(2.0)
        # motors: 1 front-left, 2 rear-left, 3 rear-right, 4 front-right (FRD: x front, y right, z down)
        motors = np.array([[d, -d, 0.0], [-d, -d, 0.0], [-d, d, 0.0], [d, d, 0.0]])
        self._motor_pos = motors
        rec.log("/vehicle/body/hub", rr.Boxes3D(half_sizes=[[0.06, 0.04, 0.02]], colors=[(60, 60, 60)],
                                                fill_mode="solid"), static=True)
        arm_colors = [(220, 40, 40), (90, 90, 90), (90, 90, 90), (220, 40, 40)]  # front arms red
        rec.log("/vehicle/body/arms", rr.LineStrips3D([[[0, 0, 0], m] for m in motors], colors=arm_colors,
                                                      radii=0.008), static=True)
        ang = np.linspace(0, 2 * np.pi, 33)
        rotor_r = 0.4 * self._arm
        circles = [np.stack([m[0] + rotor_r * np.cos(ang), m[1] + rotor_r * np.sin(ang), np.full_like(ang, -0.02)],
                            axis=1) for m in motors]
        rec.log("/vehicle/body/rotors", rr.LineStrips3D(circles, colors=arm_colors, radii=0.004,
                                                        labels=["1", "2", "3", "4"]), static=True)
        rec.log("/vehicle/body/axes", rr.Arrows3D(vectors=[[0.2, 0, 0], [0, 0.2, 0], [0, 0, 0.2]],
                                                  colors=[(255, 0, 0), (0, 200, 0), (0, 0, 255)],
                                                  labels=["F", "R", "D"]), static=True)
        # styling only: static *vectors* would shadow the temporal ones logged per pose
        rec.log("/vehicle/wind", rr.Arrows3D.from_fields(colors=[(148, 103, 189)], labels=["wind τ"], radii=0.012),
                static=True)
        rec.log("/vehicle/thrust", rr.Arrows3D.from_fields(colors=[(255, 165, 0)], radii=0.006), static=True)
        if self.rig_mode == "educational":
            # the rig holds x and yaw: two vertical posts and a horizontal beam (along y) that rides with z
            w, h = RIG_HALF_WIDTH_M, RIG_HEIGHT_M
            rec.log("/world/rig/posts", rr.LineStrips3D([[[0, -w, 0], [0, -w, -h]], [[0, w, 0], [0, w, -h]]],
                                                         colors=[(120, 100, 60)], radii=0.02), static=True)
            rec.log("/world/rig/beam/rail", rr.LineStrips3D([[[0, -w, 0], [0, w, 0]]],
                                                             colors=[(160, 130, 80)], radii=0.015), static=True)

        def lines(path: str, names, colors, widths=None) -> None:
            rec.log(path, rr.SeriesLines(names=names, colors=colors, widths=widths), static=True)

        for key, _ in ATTITUDE_PANELS:
            lines(f"/attitude/{key}", ["desired", "actual (filtered)"], [_C_DESIRED, _C_ACTUAL], [2.5, 1.2])
        lines("/altitude", ["desired", "actual (filtered)"], [_C_DESIRED, _C_ACTUAL], [2.5, 1.2])
        lines("/motors/applied", ["m1 FL", "m2 RL", "m3 RR", "m4 FR"], _C_MOTORS)
        lines("/motors/commanded", ["m1 FL", "m2 RL", "m3 RR", "m4 FR"], _C_MOTORS)
        style = {"estimate": ("estimate", _C_EST, 2.0), "minus_2sigma": ("estimate − 2σ", _C_BAND, 1.0),
                 "plus_2sigma": ("estimate + 2σ", _C_BAND, 1.0), "paper_law": ("paper gradient law", _C_PAPER, 1.0)}
        for key, series in PARAM_SERIES.items():
            lines(f"/params/{key}", *map(list, zip(*(style[x] for x in series))))
            lines(f"/truth/{key}", ["true value"], [_C_TRUTH], [2.0])
        lines("/link/rx_rate", ["rx msgs/s"], [_C_ACTUAL])
        lines("/link/latency", ["p50", "p99"], [_C_ACTUAL, _C_EST])
        lines("/link/rejected_total", ["rejected (total)"], [_C_EST])
        lines("/link/loop_p99", ["loop p99"], [_C_PAPER])

    # ------------------------------------------------------------------ truth
    def set_truth(self, truth: Mapping[str, float], t_s: float | None = None) -> None:
        """Set/replace true parameter values (keys "ixx" or "ixx_kg_m2", …; unknown keys ignored).

        Truth is logged under /truth/<key> at the start and end of every block, so it draws as a line;
        with ``t_s`` (e.g. at a mass change) it is also logged at that instant.
        """
        if not self._closed:
            self._submit("truth", (dict(truth), t_s))

    def _set_truth(self, truth: Mapping[str, float], t_s: float | None) -> None:
        for k, v in truth.items():
            key = _TRUTH_ALIASES.get(k)
            if key is not None and v is not None and np.isfinite(v):
                self._truth[key] = float(v)
        if t_s is not None:
            self._log_truth(np.array([t_s], dtype=np.float64))

    def _log_truth(self, t: np.ndarray) -> None:
        if not self._truth:
            return
        cols = [(f"/truth/{key}", np.full(len(t), value)) for key, value in self._truth.items()]
        self._send_scalars(t, cols)

    # ------------------------------------------------------------------ batching
    def _send_scalars(self, t: np.ndarray, cols: list[tuple[str, np.ndarray]]) -> None:
        """ONE Arrow record batch for many Scalars entities at the same times (Rerun splits it into
        one chunk per entity). ~3x cheaper than one ``send_columns`` per entity."""
        arrays = [pa.array(_durations(t))]
        key = []
        for path, values in cols:
            values = np.ascontiguousarray(values, dtype=np.float64)
            if values.ndim == 1:
                arrays.append(pa.array(values))
            else:
                n, k = values.shape
                offsets = pa.array(np.arange(0, n * k + 1, k, dtype=np.int32))
                arrays.append(pa.ListArray.from_arrays(offsets, pa.array(values.ravel())))
            key.append((path, values.ndim > 1))
        key = tuple(key)
        schema = self._schemas.get(key)
        if schema is None:
            schema = self._schemas[key] = pa.schema([_TIME_FIELD] + [_scalar_field(p, m) for p, m in key])
        self.rec.send_record_batch(pa.RecordBatch.from_arrays(arrays, schema=schema))

    def _send_vectors(self, t: np.ndarray, parts: list[tuple[str, str, np.ndarray, int]]) -> None:
        """ONE Arrow record batch of fixed-size-vector components, e.g. ("/vehicle", "Transform3D:translation",
        values (n*m, k), m per row). Types and metadata come from Rerun's own archetypes (see _VECTOR_FIELDS)."""
        fields, arrays = [_TIME_FIELD], [pa.array(_durations(t))]
        n = len(t)
        for path, component, values, per_row in parts:
            list_type, md = _VECTOR_FIELDS[component]
            inner = pa.FixedSizeListArray.from_arrays(
                pa.array(np.ascontiguousarray(values, dtype=np.float32).ravel()), type=list_type.value_type)
            offsets = pa.array(np.arange(0, n * per_row + 1, per_row, dtype=np.int32))
            arrays.append(pa.ListArray.from_arrays(offsets, inner, type=list_type))
            fields.append(pa.field(f"{path}:{component}", list_type, metadata={"rerun:entity_path": path, **md}))
        self.rec.send_record_batch(pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields)))

    # ------------------------------------------------------------------ Sink
    def on_rows(self, rows: np.ndarray) -> None:
        if self._closed or rows is None or len(rows) == 0:
            return
        self._submit("rows", np.array(rows, dtype=np.float64))   # a copy: the caller may reuse its buffer

    def _log_rows(self, rows: np.ndarray) -> None:
        t = rows[:, COL["t_s"]]
        self._last_t = float(t[-1]) if np.isfinite(t[-1]) else self._last_t
        cols: list[tuple[str, np.ndarray]] = []
        for key, (dcol, acol) in _ATT_COLS.items():
            cols.append((f"/attitude/{key}", np.degrees(rows[:, [COL[dcol], COL[acol]]])))
        cols.append(("/altitude", rows[:, [COL["z_up_d_m"], COL["z_up_m"]]]))
        m0, c0 = COL["motor1_frac"], COL["cmd1_frac"]
        cols.append(("/motors/applied", rows[:, m0:m0 + 4]))
        cols.append(("/motors/commanded", rows[:, c0:c0 + 4]))
        for key, (est, std, paper) in PARAM_COLUMNS.items():
            e = rows[:, COL[est]]
            if std is None and paper is None:
                cols.append((f"/params/{key}", e))
                continue
            series = [e]
            if std:
                s2 = 2.0 * rows[:, COL[std]]
                series += [e - s2, e + s2]
            if paper:
                series.append(rows[:, COL[paper]])
            cols.append((f"/params/{key}", np.stack(series, axis=1)))
        self._send_scalars(t, cols)

        if self._truth:
            if not self._truth_t0_logged:
                self._log_truth(t[:1])
                self._truth_t0_logged = True
            self._log_truth(t[-1:])

        self._log_pose(rows, t)

    def _log_pose(self, rows: np.ndarray, t: np.ndarray) -> None:
        # decimate: keep the first row of every 1/pose_hz bin of vehicle time
        bins = np.floor(t * self._pose_hz)
        keep = np.empty(len(t), dtype=bool)
        keep[0] = bins[0] != self._last_pose_bin
        keep[1:] = bins[1:] != bins[:-1]
        keep &= np.isfinite(t)
        if not keep.any():
            return
        self._last_pose_bin = bins[-1]
        r = rows[keep]
        psi, theta, phi = (np.nan_to_num(r[:, COL[c]]) for c in ("psi_rad", "theta_rad", "phi_rad"))
        y = np.nan_to_num(r[:, COL["y_m"]])
        z_ned = -np.nan_to_num(r[:, COL["z_up_m"]])
        n = len(r)
        zeros = np.zeros(n)
        z_col = np.stack([zeros, zeros, z_ned], axis=1)
        # thrust arrows along −z_b (up), length ∝ applied motor fraction
        m0 = COL["motor1_frac"]
        thrust = np.zeros((n, 4, 3))
        thrust[:, :, 2] = -0.3 * np.clip(np.nan_to_num(r[:, m0:m0 + 4]), 0.0, 1.0)
        wind = np.nan_to_num(r[:, [COL["wind_x_n_m"], COL["wind_y_n_m"], COL["wind_z_n_m"]]]) * self._wind_scale
        parts = [
            ("/vehicle", "Transform3D:translation", np.stack([zeros, y, z_ned], axis=1), 1),
            ("/vehicle", "Transform3D:quaternion", euler_zyx_to_quat_xyzw(psi, theta, phi), 1),
            ("/vehicle/wind", "Arrows3D:vectors", wind, 1),
            ("/vehicle/thrust", "Arrows3D:vectors", thrust.reshape(-1, 3), 4),
            ("/vehicle/thrust", "Arrows3D:origins", np.tile(self._motor_pos, (n, 1)), 4),
        ]
        if self.rig_mode == "educational":
            parts.append(("/world/rig/beam", "Transform3D:translation", z_col, 1))
        self._send_vectors(t[keep], parts)

    def on_link(self, rows: np.ndarray) -> None:
        if self._closed or rows is None or len(rows) == 0:
            return
        self._submit("link", np.array(rows, dtype=np.float64))

    def _log_link(self, rows: np.ndarray) -> None:
        L = _LINK
        self._send_scalars(rows[:, L["t_s"]], [
            ("/link/rx_rate", rows[:, L["rx_msgs_per_s"]]),
            ("/link/latency", rows[:, [L["latency_ms_p50"], L["latency_ms_p99"]]]),
            ("/link/rejected_total", rows[:, L["rejected_total"]]),
            ("/link/loop_p99", rows[:, L["loop_ms_p99"]]),
        ])

    def on_event(self, event: Event) -> None:
        if self._closed:
            return
        self._submit("event", event)

    def _log_event(self, event: Event) -> None:
        level = _EVENT_LEVEL.get(event.kind, "INFO")
        self.rec.send_columns("/events", indexes=[rr.TimeColumn(TIMELINE, duration=_durations([event.t_s]))],
                              columns=rr.TextLog.columns(text=[f"[{event.kind}] {event.text}"], level=[level]))

    def close(self) -> None:
        """Flush, finalize dashboard.rrd (footer), disconnect from the viewer; in "web" mode stop the server."""
        if self._closed:
            return
        self._closed = True
        if self._worker is not None:
            self._queue.put(None)                 # after everything queued so far
            self._worker.join(timeout=60.0)
            if self._old_switch_interval is not None:
                sys.setswitchinterval(self._old_switch_interval)
        else:
            self._release()
        if self.dropped:
            self._log_event(Event(self._last_t, "dashboard", f"{self.dropped} items dropped: the dashboard "
                                                              "worker fell behind the loop"))
        try:
            self.rec.flush(timeout_sec=10.0)
        finally:
            self.rec.disconnect()  # drops the sinks: the file gets its footer and is closed
            self._stop_proc()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
