"""Run a spec's flights on Dask: a LocalCluster by default, or an existing scheduler by address.

- Each flight is one task (tasks.fly_run), submitted with ``retries=1``: a failure is retried once
  (on whichever worker is free), then recorded as a row with ``status = "failed"`` and the reason —
  never lost. A worker that dies mid-flight counts as a failure of that flight the same way.
- Resumable: runs whose row in DIR/results.parquet has ``status = "ok"`` are not submitted again.
- Progress: runs done, failed, the rate and the estimated time left, on one line (a terminal) or a line
  every ~10 s (a pipe).
- Ctrl-C (or SIGTERM): the pending tasks are cancelled and the table of the finished flights is written
  (table.py writes it atomically every few seconds anyway), then the cluster is shut down.

The LocalCluster listens on loopback only, with one thread per worker process (the flights are pure
Python: threads would share one interpreter lock) and no dashboard.
"""
from __future__ import annotations

import json
import logging
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from sweeplab.spec import Spec
from sweeplab.table import ResultTable
from sweeplab.tasks import fly_run, param_columns

PROGRESS_EVERY_S = 10.0
META_NAME = "sweep.json"
WAKE_S = 0.5                  # the result loop wakes this often to see a stop request


@dataclass
class SweepOutcome:
    total: int             # runs in the spec
    skipped: int           # already done in DIR (resume)
    ok: int                # flown now, fine
    failed: int            # flown now, failed twice
    interrupted: bool
    wall_s: float
    table_path: Path


class Progress:
    """``done/total, failed, rate, ETA`` (the ETA from this session's completion rate)."""

    def __init__(self, total: int, stream: TextIO | None, already: int = 0) -> None:
        self.total, self.stream, self.already = total, stream, already
        self.ok = self.failed = 0
        self.t0 = time.monotonic()
        self._next = 0.0
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    def update(self, ok: bool, force: bool = False) -> None:
        if ok:
            self.ok += 1
        else:
            self.failed += 1
        self.show(force)

    def line(self) -> str:
        n = self.ok + self.failed
        el = time.monotonic() - self.t0
        todo = self.total - self.already
        rate = n / el if el > 0 else 0.0
        eta = (todo - n) / rate if rate > 0 else math.inf
        return (f"sweep: {self.already + n}/{self.total + 0} runs ({self.already} from before), {self.failed} failed, "
                f"{rate * 3600:.0f} flights/h, elapsed {_hms(el)}, ETA {_hms(eta)}")

    def show(self, force: bool = False) -> None:
        if self.stream is None:
            return
        now = time.monotonic()
        if self.tty:
            self.stream.write("\r" + self.line() + "\x1b[K")
            self.stream.flush()
        elif force or now >= self._next:
            self._next = now + PROGRESS_EVERY_S
            print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _hms(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def connect(workers: int | None, scheduler: str | None):
    """(client, cluster or None): Client(ADDRESS), or a loopback LocalCluster of ``workers`` processes."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="30s"), None
    n = int(workers or 2)
    # no dashboard; its HTTP server (health checks) on a free loopback port, not 8787 (two sweeps at once)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           scheduler_port=0, dashboard_address=None, silence_logs=logging.ERROR,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    return Client(cluster), cluster


def failed_row(run: dict, exc: BaseException | None, attempts: int = 2) -> dict:
    row = param_columns(run)
    reason = f"{type(exc).__name__}: {' '.join(str(exc).split())}" if exc is not None else "cancelled"
    row.update(status="failed", reason=reason[:500], attempts=attempts)
    return row


def write_meta(spec: Spec, out_dir: Path) -> None:
    meta = {"name": spec.name, "spec": str(spec.path), "runs": len(spec.runs), "axes": list(spec.axes),
            "max_wall_s": spec.max_wall_s}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / META_NAME).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")


def run_sweep(spec: Spec, out_dir, *, workers: int | None = None, scheduler: str | None = None,
              progress: TextIO | None = sys.stderr, service_config: str | None = None) -> SweepOutcome:
    """Fly every run of ``spec`` not already done in ``out_dir``; the table is in DIR/results.parquet."""
    out = Path(out_dir)
    write_meta(spec, out)
    table = ResultTable(out)
    done = table.done_ids()
    todo = [r for r in spec.runs if r["run_id"] not in done]
    skipped = len(spec.runs) - len(todo)
    t0 = time.perf_counter()
    bar = Progress(len(spec.runs), progress, already=skipped)
    if not todo:
        table.write()
        return SweepOutcome(len(spec.runs), skipped, 0, 0, False, 0.0, table.path)
    interrupted = False
    client, cluster = connect(workers, scheduler)
    futures = []
    stop = threading.Event()
    old_handlers = _signals_to_stop(stop)
    try:
        from dask.distributed import wait

        by_key = {}
        for run in todo:
            f = client.submit(fly_run, run, spec.max_wall_s, service_config, key=f"fly-{run['run_id']}",
                              retries=1, pure=False)
            by_key[f.key] = run
            futures.append(f)
        bar.show(force=True)
        pending = set(futures)
        while pending:
            if stop.is_set():          # the signal's KeyboardInterrupt may have been swallowed inside Dask
                raise KeyboardInterrupt
            try:
                done = wait(list(pending), timeout=WAKE_S, return_when="FIRST_COMPLETED").done
            except TimeoutError:
                continue
            for fut in done:
                pending.discard(fut)
                run = by_key[fut.key]
                row = fut.result() if fut.status == "finished" else failed_row(run, _exception(fut))
                table.add(row)
                bar.update(row["status"] == "ok")
                fut.release()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for sig, old in old_handlers.items():
            signal.signal(sig, old)
        table.write()
        bar.show(force=True)
        bar.close()
        _shutdown(client, cluster, futures)
    return SweepOutcome(len(spec.runs), skipped, bar.ok, bar.failed, interrupted, time.perf_counter() - t0,
                        table.path)


def _signals_to_stop(stop: threading.Event) -> dict:
    """SIGINT and SIGTERM → ``stop`` set, then KeyboardInterrupt (main thread only): a `kill` ends a sweep like
    Ctrl-C, and the loop also checks ``stop`` every WAKE_S, in case the interrupt was raised, and swallowed,
    inside Dask's own code. Returns the previous handlers (empty when not installed)."""
    if threading.current_thread() is not threading.main_thread():
        return {}

    def handler(_signum, _frame):
        stop.set()
        raise KeyboardInterrupt

    return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}


def _exception(fut) -> BaseException | None:
    try:
        return fut.exception(timeout=5)
    except Exception as exc:  # noqa: BLE001 — cancelled / lost: say so
        return exc


def _shutdown(client, cluster, futures) -> None:
    try:
        client.cancel([f for f in futures if not f.done()])
    except Exception:  # noqa: BLE001
        pass
    for closer in (client, cluster):
        if closer is None:
            continue
        try:
            closer.close()
        except Exception:  # noqa: BLE001 — shutting down after Ctrl-C may find workers already gone
            pass
