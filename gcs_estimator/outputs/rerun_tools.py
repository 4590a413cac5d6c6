"""The Rerun side around the dashboard: the viewer process (the ``rerun`` binary: a free port, waiting for it
to listen, stopping it) and the .rrd files a run leaves (read back, list, merge).

Used by outputs/dashboard.py (the live sink), runtime/experiment.py and replay.py (merging the simulator's
truth recording, streamed chunk by chunk), the tests and benches.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from gcs_estimator.outputs.dashboard_layout import TIMELINE

__all__ = ["free_loopback_port", "rerun_executable", "load_scalars", "entity_paths", "merge_into", "recording_ids"]


def free_loopback_port() -> int:
    """A TCP port free on 127.0.0.1 a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_listening(port: int, proc: subprocess.Popen | None, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"rerun viewer process exited early with code {proc.returncode}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise TimeoutError(f"rerun viewer did not listen on 127.0.0.1:{port} within {timeout_s} s")


def _viewer_env() -> dict[str, str]:
    # as rr.spawn does: tell the child it is only an app (no analytics opt-in prompt)
    return {**os.environ, "RERUN_APP_ONLY": "true"}


def _terminate(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def rerun_executable() -> str:
    """The real ``rerun`` binary shipped in the rerun-sdk wheel (not the Python wrapper script,
    which would leave its child running when killed)."""
    if os.environ.get("RERUN_CLI_PATH"):
        return os.environ["RERUN_CLI_PATH"]
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if exe.exists():
            return str(exe)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if not found:
        raise FileNotFoundError("no rerun executable found (install rerun-sdk)")
    return found


def load_scalars(rrd_path: str | os.PathLike) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read a dashboard.rrd back with Rerun's own reader: entity path -> (t_s (n,), values (n, k)).

    Only the temporal ``Scalars`` rows on ``vehicle_time`` are returned, sorted by time
    (the static styling rows are not). Meant for tests and offline checks.
    """
    from rerun.chunk import RrdReader

    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in RrdReader(str(rrd_path)).stream().to_chunks():
        if chunk.is_static or TIMELINE not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        t = batch.column(TIMELINE).cast("int64").to_numpy().astype(np.float64) / 1e9
        v = np.array(batch.column("Scalars:scalars").to_pylist(), dtype=np.float64)
        parts.setdefault(chunk.entity_path, []).append((t, v.reshape(len(t), -1)))
    out = {}
    for path, chunks in parts.items():
        t = np.concatenate([c[0] for c in chunks])
        v = np.concatenate([c[1] for c in chunks])
        order = np.argsort(t, kind="stable")
        out[path] = (t[order], v[order])
    return out


def entity_paths(rrd_path: str | os.PathLike) -> set[str]:
    """All entity paths in the recording of a dashboard.rrd."""
    from rerun.chunk import RrdReader

    return {chunk.entity_path for chunk in RrdReader(str(rrd_path)).stream().to_chunks()}


MERGE_FLUSH_CELLS = 1 << 18   # rows × columns handed to the file writer between two flushes (bounds what waits)


def merge_into(rrd_path: str | os.PathLike, *others: str | os.PathLike, recording_id: str | None = None,
               blueprint=None, timeout_s: float = 120.0) -> None:
    """Merge other .rrd files (e.g. the simulator's ``truth.rrd``) into ``rrd_path``, in place, streaming.

    The chunks of ``rrd_path`` then of each other file are read one at a time (``RrdReader(...).stream()``)
    and sent to a new recording stream writing a temporary file (``rr.FileSink``), flushed whenever
    ``MERGE_FLUSH_CELLS`` rows × columns were sent, which then replaces ``rrd_path``: memory for a few
    chunks, whatever the files' sizes (``rerun rrd merge`` loads every input into one store first), plus
    the writer's index entry per chunk (the RRD footer's manifest, ~2 kB each). The chunks take
    the destination's identity — ``rrd_path``'s application id and recording id, or ``recording_id`` (e.g.
    to attach a live run's truth to a replay) — so the result is ONE recording. ``blueprint`` (a
    ``rerun.blueprint.Blueprint``): the file's default layout (the dashboard's, ``make_blueprint``); a
    blueprint store is not copied from ``rrd_path``. Raises on failure (``rrd_path`` is then left as it was).
    """
    import rerun as rr
    from rerun.chunk import RrdReader

    dst = Path(rrd_path)
    srcs = [Path(p) for p in others if Path(p).is_file()]
    if not srcs:
        return
    entry = RrdReader(str(dst)).recordings()[0]
    tmp = dst.with_name(dst.name + ".merge.tmp")
    rec = rr.RecordingStream(entry.application_id, recording_id=recording_id or entry.recording_id,
                             send_properties=False)
    try:
        rec.set_sinks(rr.FileSink(str(tmp)), default_blueprint=blueprint)
        cells = 0
        for path in (dst, *srcs):
            for chunk in RrdReader(str(path)).stream():
                rec.send_chunks(chunk)
                cells += chunk.num_rows * max(1, chunk.num_columns)
                if cells >= MERGE_FLUSH_CELLS:
                    rec.flush(timeout_sec=timeout_s)
                    cells = 0
        rec.flush(timeout_sec=timeout_s)
        rec.disconnect()
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)


def recording_ids(rrd_path: str | os.PathLike) -> list[str]:
    """The recording ids (not the blueprints') in an .rrd file."""
    from rerun.chunk import RrdReader

    return [e.recording_id for e in RrdReader(str(rrd_path)).recordings()]
