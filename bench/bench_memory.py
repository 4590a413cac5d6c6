"""Memory of a whole experiment, per process: is it flat in flight, and bounded while the outputs are written?

Runs ``gcs-estimator experiment NAME --duration-s D --quiet`` as a subprocess (the service; it starts
``sim-vehicle`` itself, and at the end ``rerun rrd merge`` for dashboard.rrd) for each duration and samples
the resident set size (psutil, else /proc/PID/status VmRSS) of every process of the tree every
``--interval-s`` of wall time. The phases come from the run's own run.log: the flight runs from the
``flight_started`` line to the ``run <status>:`` line (finalize); the outputs (plots, then the vehicle
stopped, the dashboard merge, the report) from there to the service's exit. Printed per duration:

* service and vehicle RSS at the flight's first sample, at its start once warm (the first sample after
  ``--warmup-s`` of vehicle time: the identifiers' first allocations and the dashboard's first 30 s block
  are made by then), at each tenth of the flight (vehicle time read from the tail of timeseries.csv), at
  its end, and the growth start → end in % (also from the first sample, for comparison);
* the service's peak RSS while it writes the outputs (plots, dashboard merge, summary, report) and the
  peak of a merge child process (``rerun rrd merge``, before issue 11; 0 when the merge runs in-process);
* the size of timeseries.csv and dashboard.rrd (what a longer flight makes larger).

A bounded process shows the same peaks for both durations and a growth near 0 %.

    nice -n 10 .venv/bin/python bench/bench_memory.py [--durations 600 1800] [--experiment mass_step]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

try:
    import psutil
except ImportError:  # pragma: no cover — /proc fallback
    psutil = None

MB = 1024.0 * 1024.0


def rss_bytes(pid: int) -> int | None:
    """Resident set size of ``pid`` (bytes), None once it is gone."""
    if psutil is not None:
        try:
            return psutil.Process(pid).memory_info().rss
        except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
            return None
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of every descendant of ``pid``."""
    if psutil is not None:
        try:
            out = []
            for c in psutil.Process(pid).children(recursive=True):
                try:
                    out.append((c.pid, " ".join(c.cmdline())))
                except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
                    pass
            return out
        except psutil.NoSuchProcess:
            return []
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            kids = Path(f"/proc/{p}/task/{p}/children").read_text().split()
        except OSError:
            continue
        for k in map(int, kids):
            try:
                cmd = Path(f"/proc/{k}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                cmd = ""
            out.append((k, cmd))
            todo.append(k)
    return out


def role(cmdline: str) -> str:
    if "sim-vehicle" in cmdline or "sim_vehicle" in cmdline:
        return "vehicle"
    if "rrd" in cmdline and "rerun" in cmdline:
        return "merge"
    return "other"


def last_t_s(csv_path: Path) -> float | None:
    """The vehicle time of the last complete line of timeseries.csv (read from its tail only)."""
    try:
        with open(csv_path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - 8192))
            lines = f.read().split(b"\n")
        for line in reversed(lines[:-1]):
            head = line.split(b",", 1)[0]
            try:
                return float(head)
            except ValueError:
                continue
    except OSError:
        pass
    return None


@dataclass
class Sample:
    wall_s: float
    phase: str            # "start-up", "flight", "outputs"
    t_s: float | None     # vehicle time of the last written row
    rss: dict = field(default_factory=dict)   # role -> bytes (the largest process of that role)


def phase_of(runlog: Path) -> str:
    try:
        text = runlog.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return "start-up"
    if " run completed" in text or " run link_lost" in text or " run error" in text or " run interrupted" in text:
        return "outputs"
    if "flight_started" in text:
        return "flight"
    return "start-up"


def gcs_command() -> list[str]:
    exe = Path(sys.executable).with_name("gcs-estimator")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "gcs_estimator.cli"]


def fly(experiment: str, duration_s: float, out: Path, interval_s: float) -> tuple[list[Sample], int, float]:
    args = [*gcs_command(), "experiment", experiment, "--duration-s", repr(duration_s), "--out", str(out),
            "--quiet"]
    t0 = time.perf_counter()
    with open(out.with_name(out.name + ".stdout.txt"), "wb") as so:
        proc = subprocess.Popen(args, stdout=so, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    samples: list[Sample] = []
    try:
        while proc.poll() is None:
            rss = {}
            main = rss_bytes(proc.pid)
            if main is not None:
                rss["service"] = main
            for pid, cmd in children(proc.pid):
                r = rss_bytes(pid)
                if r is not None:
                    k = role(cmd)
                    rss[k] = max(rss.get(k, 0), r)
            samples.append(Sample(time.perf_counter() - t0, phase_of(out / "run.log"),
                                  last_t_s(out / "timeseries.csv"), rss))
            time.sleep(interval_s)
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=30)
    return samples, proc.returncode, time.perf_counter() - t0


def _mb(x) -> str:
    return "—" if x is None else f"{x / MB:7.1f}"


def report(duration_s: float, samples: list[Sample], code: int, wall_s: float, out: Path,
           warmup_s: float) -> dict:
    flight = [s for s in samples if s.phase == "flight" and s.t_s is not None]
    start = next((s for s in flight if s.t_s >= warmup_s), flight[0] if flight else None)
    outputs = [s for s in samples if s.phase == "outputs"]
    print(f"\n--- {duration_s:g} s of flight: exit code {code}, {wall_s:.0f} s wall, {len(samples)} samples ---")
    if start is None:
        print("no flight sample (did the flight start?)")
        return {}
    end, first = flight[-1], flight[0]
    print(f"{'':>16s}{'t_s':>8s}{'service MB':>12s}{'vehicle MB':>12s}")
    marks = [("first sample", first), ("start (warm)", start)]
    marks += [(f"{10 * k:3d} %", next((s for s in flight if s.t_s >= k * duration_s / 10), end))
              for k in range(1, 10) if k * duration_s / 10 > start.t_s]
    marks.append(("end", end))
    for label, s in marks:
        print(f"{label:>16s}{s.t_s:8.1f}{_mb(s.rss.get('service')):>12s}{_mb(s.rss.get('vehicle')):>12s}")
    res = {"duration_s": duration_s}
    for k in ("service", "vehicle"):
        a, b, a0 = start.rss.get(k), end.rss.get(k), first.rss.get(k)
        peak = max((s.rss.get(k, 0) for s in flight if s.t_s >= start.t_s), default=0)
        growth = 100.0 * (b - a) / a if a and b else float("nan")
        growth0 = 100.0 * (b - a0) / a0 if a0 and b else float("nan")
        res[f"{k}_growth_pct"] = growth
        res[f"{k}_flight_peak_mb"] = peak / MB
        print(f"{k}: {_mb(a).strip()} MB at start → {_mb(b).strip()} MB at end of flight: growth {growth:+.1f} %"
              f" (from the first sample, {_mb(a0).strip()} MB: {growth0:+.1f} %; peak in flight {peak / MB:.1f} MB)")
    peak_out = max((s.rss.get("service", 0) for s in outputs), default=0)
    peak_merge = max((s.rss.get("merge", 0) for s in outputs), default=0)
    res["service_outputs_peak_mb"] = peak_out / MB
    res["merge_peak_mb"] = peak_merge / MB
    t_out = (outputs[-1].wall_s - outputs[0].wall_s) if outputs else float("nan")
    print(f"outputs (plots, dashboard merge, report; {t_out:.0f} s wall): service peak {peak_out / MB:.1f} MB, "
          f"merge child process peak {peak_merge / MB:.1f} MB")
    sizes = {p: (out / p).stat().st_size / MB for p in ("timeseries.csv", "dashboard.rrd", "telemetry.tlog",
                                                       "vehicle/truth.csv") if (out / p).exists()}
    print("files: " + ", ".join(f"{p} {v:.0f} MB" for p, v in sizes.items()))
    n_chunks = rrd_chunks(out / "dashboard.rrd")
    if n_chunks is not None:
        # Rerun's file writer keeps an index entry per chunk until the file is closed: what grows with them
        print(f"dashboard.rrd: {n_chunks} chunks")
    res["rrd_chunks"] = n_chunks
    return res


def rrd_chunks(path: Path) -> int | None:
    try:
        from rerun.chunk import RrdReader
        return sum(1 for _ in RrdReader(str(path)).stream()) if path.is_file() else None
    except Exception:  # noqa: BLE001 — no rerun, or an unreadable file: not counted
        return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="mass_step")
    ap.add_argument("--durations", type=float, nargs="+", default=[600.0, 1800.0])
    ap.add_argument("--interval-s", type=float, default=0.25, help="sampling period, wall time")
    ap.add_argument("--warmup-s", type=float, default=60.0,
                    help="vehicle time after which the 'start' RSS is taken (first allocations, first dashboard block)")
    ap.add_argument("--keep", metavar="DIR", help="keep the runs' directories here (default: a temporary one)")
    args = ap.parse_args(argv)
    base = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_memory_"))
    base.mkdir(parents=True, exist_ok=True)
    print(f"bench_memory: experiment {args.experiment}, durations {args.durations}, "
          f"RSS via {'psutil' if psutil else '/proc'}, every {args.interval_s:g} s; runs in {base}")
    results = []
    for d in args.durations:
        out = base / f"{args.experiment}_{d:g}s"
        samples, code, wall = fly(args.experiment, d, out, args.interval_s)
        results.append(report(d, samples, code, wall, out, args.warmup_s))
    print("\nsummary (MB, growth in %):")
    print(f"{'duration s':>11s}{'svc growth':>12s}{'veh growth':>12s}{'svc flight pk':>15s}"
          f"{'svc output pk':>15s}{'merge pk':>10s}")
    for r in results:
        if r:
            print(f"{r['duration_s']:11g}{r['service_growth_pct']:+11.1f}%{r['vehicle_growth_pct']:+11.1f}%"
                  f"{r['service_flight_peak_mb']:15.1f}{r['service_outputs_peak_mb']:15.1f}{r['merge_peak_mb']:10.1f}")
    if not args.keep:
        import shutil
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
