"""The paper's five experiments as a sweep (configs/sweeps/paper.toml): accuracy of the paper's law and ours.

Runs the spec (or a subset: ``--seeds N`` keeps seeds 0..N-1, ``--experiments``, ``--vehicles`` keep those
names) through sweeplab on a LocalCluster of ``--workers`` processes, into ``--out`` (resumable: re-running
with the same --out flies only what is missing), then prints, per experiment and estimator, the median and
90th percentile of the final error and of the time to 2 %, the batch least-squares reference's median
error on the same flights and the median ratio error / reference error — the paper's law (flying its loop)
beside ours (flying), and ours passive on the paper's flights.

    .venv/bin/python bench/bench_sweep_paper.py [--seeds 20] [--workers 2] [--out results/bench_sweep_paper]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sweeplab.engine import run_sweep  # noqa: E402
from sweeplab.report import format_markdown, format_text, summary_rows, write_report  # noqa: E402
from sweeplab.spec import load_spec  # noqa: E402
from sweeplab.table import read_rows  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "configs" / "sweeps" / "paper.toml"))
    ap.add_argument("--seeds", type=int, default=None, help="keep seeds 0..N-1 (default: all of the spec)")
    ap.add_argument("--experiments", nargs="+", default=None)
    ap.add_argument("--vehicles", nargs="+", default=None, help="vehicle file stems, e.g. vehicle heavy light")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "results" / "bench_sweep_paper"))
    ap.add_argument("--markdown", action="store_true", help="also print the table as markdown")
    args = ap.parse_args()
    spec = load_spec(args.spec)
    runs = [r for r in spec.runs
            if (args.seeds is None or r["seed"] < args.seeds)
            and (args.experiments is None or r["experiment"] in args.experiments)
            and (args.vehicles is None or Path(r["vehicle"]).stem in args.vehicles)]
    # seed-major: an interrupted run leaves every experiment with the same seeds done (the table stays balanced)
    runs.sort(key=lambda r: r["seed"])
    spec = dataclasses.replace(spec, runs=tuple(runs))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}; {len(runs)} flights of {args.spec} "
          f"(seeds < {args.seeds or 'all'}), {args.workers} workers -> {args.out}", flush=True)
    t0 = time.perf_counter()
    res = run_sweep(spec, args.out, workers=args.workers, progress=sys.stderr)
    wall = time.perf_counter() - t0
    write_report(args.out, spec.name)
    ids = {r["run_id"] for r in runs}
    rows = [r for r in read_rows(Path(args.out) / "results.parquet") if r["run_id"] in ids]
    ok = [r for r in rows if r["status"] == "ok"]
    sim = sum(r["sim_time_s"] for r in ok)
    print(f"flown now: {res.ok} ok, {res.failed} failed ({res.skipped} from before) in {wall:.0f} s wall; "
          f"table: {len(ok)} ok of {len(rows)}, {sim / 3600:.1f} h of vehicle time")
    summ = summary_rows(rows)
    print(format_text(summ))
    if args.markdown:
        print()
        print(format_markdown(summ))
    return 0 if len(ok) == len(runs) else 1


if __name__ == "__main__":
    sys.exit(main())
