"""Sweep throughput: flights per hour with 1 and 2 Dask workers, and the in-process flight's speed.

1. One flight (pitch_inertia, 60 s of vehicle time, default vehicle, seed 0) in this process, after a
   short first flight that pays numba's start-up (printed apart; a sweep worker pays it once)
   (sweeplab/inproc.py, with the batch-reference collector as in a sweep, and without it) and the same
   flight over UDP lockstep (``gcs-estimator experiment``: service + sim-vehicle subprocess): vehicle s
   per wall s of each, and the ratio.
2. ``--flights`` flights (pitch_inertia, ``--duration-s`` each, seeds 0..N-1) through run_sweep on a
   LocalCluster of 1 worker, then of 2: flights/hour over the whole sweep (cluster start-up included) and
   the speed-up 2 vs 1.

    .venv/bin/python bench/bench_sweep_throughput.py [--flights 8] [--duration-s 30]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from confschema import dumps as dump_toml  # noqa: E402
from gcs_estimator.runtime.experiment import run_experiment  # noqa: E402
from sweeplab.engine import run_sweep  # noqa: E402
from sweeplab import inproc  # noqa: E402
from sweeplab.inproc import fly_inprocess  # noqa: E402
from sweeplab.reference import BatchReference  # noqa: E402
from sweeplab.setup import build_setup  # noqa: E402
from sweeplab.spec import Spec, run_id  # noqa: E402


def split_times(setup) -> tuple[float, float, float]:
    """(service side, batch-reference collector, total) CPU µs per step of one in-process flight: the service
    side is InProcessGcs.on_datagram (decode, assemble, filters, laws, mixer, command framing), timed in
    thread CPU time around each call (the collector inside it, apart); the vehicle side (World physics +
    sensors + its link) is the rest of the flight's CPU time. CPU time, so the split holds on a loaded
    machine; the two timer calls per part add ~1 µs per step."""
    acc = {"svc": 0.0, "ref": 0.0}
    orig = inproc.InProcessGcs.on_datagram
    pc = time.thread_time

    def timed(self, data):
        t0 = pc()
        orig(self, data)
        acc["svc"] += pc() - t0

    ref = BatchReference(setup)

    def timed_ref(proc, sample):
        t0 = pc()
        ref(proc, sample)
        acc["ref"] += pc() - t0

    inproc.InProcessGcs.on_datagram = timed
    try:
        c0 = time.process_time()
        r = fly_inprocess(setup, on_step=timed_ref)
        cpu = time.process_time() - c0
    finally:
        inproc.InProcessGcs.on_datagram = orig
    n = r.steps
    return acc["svc"] / n * 1e6, acc["ref"] / n * 1e6, cpu / n * 1e6


def single_flight(tmp: Path) -> None:
    run = {"experiment": "pitch_inertia", "seed": 0}
    setup = build_setup(run)
    t0 = time.perf_counter()
    fly_inprocess(build_setup({**run, "duration_s": 21.0}))   # the process's first flight: numba start-up
    print(f"first in-process flight of this process (21 s, numba start-up and cache load): "
          f"{time.perf_counter() - t0:.1f} s wall")
    c0 = time.process_time()
    r0 = fly_inprocess(setup)
    cpu0 = time.process_time() - c0
    ref = BatchReference(setup)
    c0 = time.process_time()
    r1 = fly_inprocess(setup, on_step=ref)
    cpu1 = time.process_time() - c0
    veh = tmp / "vehicle.toml"
    veh.write_text(dump_toml(setup.vehicle_doc))
    t0 = time.perf_counter()
    u = run_experiment("pitch_inertia", tmp / "udp", vehicle_config=veh, seed=0, progress=None)
    u_total = time.perf_counter() - t0
    steps = r0.steps
    print(f"one flight, pitch_inertia {r0.sim_time_s:.0f} s of vehicle time ({steps} steps at 250 Hz):")
    print(f"  in process                  {r0.real_time_factor:6.1f}x real time  {r0.wall_time_s / steps * 1e6:6.0f} us/step"
          f"   CPU: {cpu0 / steps * 1e6:5.0f} us/step = {r0.sim_time_s / cpu0:5.1f}x real time on a core of its own")
    print(f"  in process + batch LS ref   {r1.real_time_factor:6.1f}x real time  {r1.wall_time_s / steps * 1e6:6.0f} us/step"
          f"   CPU: {cpu1 / steps * 1e6:5.0f} us/step = {r1.sim_time_s / cpu1:5.1f}x  (what a sweep flies)")
    print(f"  UDP lockstep (experiment)   {u.summary.real_time_factor:6.1f}x real time  "
          f"{u.wall_time_s / steps * 1e6:6.0f} us/step  (flight only; {u_total:.1f} s with start-up)")
    print(f"  in process / UDP            {r0.real_time_factor / u.summary.real_time_factor:6.2f}x")
    svc, ref, tot = split_times(setup)
    print(f"  where an in-process step goes (CPU): service {svc - ref:.0f} us (decode, filters, laws, mixer, "
          f"framing), batch LS collector {ref:.0f} us, vehicle {tot - svc:.0f} us (physics, sensors, encode, its "
          f"link); total {tot:.0f} us")


def sweep_rate(n: int, duration_s: float, workers: int, out: Path) -> tuple[float, float, float]:
    runs = []
    for s in range(n):
        r = {"experiment": "pitch_inertia", "vehicle": "vehicle.toml", "estimator": "ours", "mode": "active",
             "duration_s": duration_s, "seed": s}
        runs.append({**r, "run_id": run_id(r)})
    spec = Spec("throughput", Path("<bench>"), tuple(runs), 1800.0, ())
    t0 = time.perf_counter()
    res = run_sweep(spec, out, workers=workers, progress=None)
    wall = time.perf_counter() - t0
    assert res.ok == n, f"{res.failed} flights failed"
    from sweeplab.table import read_rows
    cpu = sum(r["cpu_s"] for r in read_rows(res.table_path))
    return wall, n / wall * 3600.0, n / cpu * 3600.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=8)
    ap.add_argument("--duration-s", type=float, default=30.0)
    ap.add_argument("--skip-single", action="store_true")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} "
          f"at start, Python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if not args.skip_single:
            single_flight(tmp)
        print(f"sweep of {args.flights} flights (pitch_inertia, {args.duration_s:g} s each, ours):")
        w1, r1, c1 = sweep_rate(args.flights, args.duration_s, 1, tmp / "w1")
        print(f"  1 worker   {w1:6.1f} s wall  {r1:7.0f} flights/h   (tasks' CPU time: {c1:5.0f} flights/h per busy core)")
        w2, r2, c2 = sweep_rate(args.flights, args.duration_s, 2, tmp / "w2")
        print(f"  2 workers  {w2:6.1f} s wall  {r2:7.0f} flights/h   (tasks' CPU time: {c2:5.0f} flights/h per busy core)")
        print(f"  speed-up 2 vs 1: {r2 / r1:.2f}x   (load average {os.getloadavg()[0]:.1f} at the end)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
