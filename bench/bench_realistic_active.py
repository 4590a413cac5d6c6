"""The active experiments on the realistic vehicles: each parameter's error per seed, beside the paper vehicle.

Flies each experiment × vehicle × seed in this process (sweeplab/inproc.py: the simulator's lockstep link and
the service's per-sample path joined by direct calls, the same bytes as over UDP) with the service told what
``gcs-estimator experiment --vehicle-config FILE`` tells it (sweeplab/setup.py: the vehicle file's airframe,
never its mass or inertia). The realistic vehicles (configs/vehicles/px4_450.toml, ardupilot_250.toml) keep
every realism section of their file on and ``[autopilot] kind = "none"`` (no [autopilot] section: the ground
station commands the motors). Rig experiments fly the same airframe with ``[rig] mode = "educational"``. A
vehicle with experiment files of its own (configs/experiments/<vehicle stem>/NAME.toml: guesses and gains
scaled to it) flies those. What the service is told of a realistic vehicle — its thrust curve, that
ACTUATOR_OUTPUT_STATUS carries commands, the full-pack voltage — follows its [actuators] and [battery]
sections (gcs_estimator/config/vehicle_file.py); run on a tree without that (before issue 10) the same bench
gives the starting line.

Printed: one line per flight (signed error % of each reported parameter — ours, the batch least-squares
reference on the same telemetry (sweeplab/reference.py), and the paper's law when ``--estimators`` has
``paper`` (then the paper's law flies its loop in a flight of its own) — and ours' validity flag), then a
table per experiment × vehicle: per parameter the errors of every seed, their median, and how many were
flagged valid, and the median time to within 2 % for good (inertias: from the excitation start; mass: from the
payload step; wind: from the start).

    .venv/bin/python bench/bench_realistic_active.py [--seeds 0 1 2] [--experiments free_inertia free_mass]
        [--vehicles vehicle.toml vehicles/px4_450.toml] [--estimators ours paper] [--duration-s S]
        [--json results/bench_realistic_active.json] [--markdown]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sweeplab.tasks import fly_run  # noqa: E402

EXPERIMENTS = ("free_inertia", "free_mass", "pitch_inertia", "roll_inertia", "rig_inertia", "wind", "mass_step")
VEHICLES = ("vehicle.toml", "vehicles/px4_450.toml", "vehicles/ardupilot_250.toml")
KEYS = ("ixx", "iyy", "izz", "mass", "wind_x", "wind_y", "wind_z")
EXCITATION_START_S = 20.0      # every shipped inertia experiment's [excitation] start_s


def signed_pct(est: float, truth: float) -> float:
    if not (math.isfinite(est) and math.isfinite(truth)) or truth == 0.0:
        return math.nan
    return 100.0 * (est - truth) / abs(truth)


def experiment_file(experiment: str, vehicle: str) -> str:
    """configs/experiments/<vehicle stem>/<experiment>.toml when the vehicle has its own (guesses and gains
    scaled to it, e.g. the 250 mm racer), else the shipped experiment."""
    own = Path("experiments") / Path(vehicle).stem / f"{experiment}.toml"
    return str(own) if (ROOT / "configs" / own).is_file() else experiment


def fly(experiment: str, vehicle: str, seed: int, estimator: str, duration_s, service_config) -> dict:
    """One flight → {key: {ours, ref, paper, valid, truth}} for the experiment's reported keys, + wall, rtf."""
    t0 = time.perf_counter()
    row = fly_run({"experiment": experiment_file(experiment, vehicle), "vehicle": vehicle, "seed": seed,
                   "estimator": estimator, "duration_s": duration_s}, service_config=service_config)
    out = {"experiment": experiment, "vehicle": vehicle, "seed": seed, "estimator": estimator,
           "wall_s": time.perf_counter() - t0, "rtf": row["rtf"], "keys": {}}
    for k in KEYS:
        tr = row.get(f"truth_{k}", math.nan)
        if not math.isfinite(tr):
            continue
        flown = row[f"flown_{k}"]
        out["keys"][k] = {"truth": tr, "ours": signed_pct(row[f"ours_{k}"], tr),
                          "ref": signed_pct(row[f"ref_{k}"], tr),
                          "paper": signed_pct(flown, tr) if estimator == "paper" else math.nan,
                          "valid": bool(row[f"valid_{k}"]), "t2_s": _after_start(row[f"t2_ours_{k}"], k, row)}
    out["keys"].update(lag_keys(row))
    return out


def lag_keys(row: dict) -> dict:
    """The commanded-output identifier's motor lag (sweeplab/tasks.py ``lag_columns``), signed error %: spin-up,
    spin-down and their mean against the truth's mean (a single-lag model's best); none without that identifier."""
    up, down = row.get("ours_tau_up_s", math.nan), row.get("ours_tau_down_s", math.nan)
    if not math.isfinite(up):
        return {}
    tu, td = row["truth_tau_up_s"], row["truth_tau_down_s"]
    errs = {"tau_up": signed_pct(up, tu), "tau_down": signed_pct(down, td),
            "tau_mean": signed_pct(0.5 * (up + down), 0.5 * (tu + td))}
    return {k: {"truth": {"tau_up": tu, "tau_down": td, "tau_mean": 0.5 * (tu + td)}[k], "ours": e, "ref": math.nan,
                "paper": math.nan, "valid": bool(row["tau_valid"])} for k, e in errs.items()}


def _after_start(t2: float, key: str, row: dict) -> float:
    """sweeplab's time to 2 % (flight s from the last change of the truth) → s from the excitation start for
    the inertias (configs/experiments: 20 s), as is for mass (from the payload step) and wind (from the start)."""
    if not math.isfinite(t2):
        return math.nan
    return t2 - EXCITATION_START_S if key in ("ixx", "iyy", "izz") else t2


def _f(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x:+.2f}"


def flight_line(r: dict) -> str:
    parts = [f"{r['experiment']:<13s} {Path(r['vehicle']).stem:<13s} seed {r['seed']} {r['estimator']:<5s}"]
    for k, v in r["keys"].items():
        p = f" paper {_f(v['paper'])}" if r["estimator"] == "paper" else ""
        parts.append(f"{k} {_f(v['ours'])}{'' if v['valid'] else '?'} (ref {_f(v['ref'])}{p})")
    parts.append(f"{r['wall_s']:.0f} s wall")
    return "  ".join(parts)


def _median(xs: list[float]) -> float:
    xs = [x for x in xs if math.isfinite(x)]
    return statistics.median(xs) if xs else math.nan


def summary(results: list[dict]) -> list[dict]:
    """One row per experiment × vehicle × key: ours per seed, medians of ours / ref / paper, valid count."""
    rows = []
    groups: dict = {}
    for r in results:
        groups.setdefault((r["experiment"], r["vehicle"]), []).append(r)
    for (exp, veh), rs in groups.items():
        ours_runs = sorted((r for r in rs if r["estimator"] == "ours"), key=lambda r: r["seed"])
        paper_runs = [r for r in rs if r["estimator"] == "paper"]
        keys = (ours_runs or rs)[0]["keys"].keys()
        for k in keys:
            rows.append({
                "experiment": exp, "vehicle": Path(veh).stem, "key": k,
                "seeds": [r["seed"] for r in ours_runs],
                "ours": [r["keys"][k]["ours"] for r in ours_runs],
                "ours_median": _median([r["keys"][k]["ours"] for r in ours_runs]),
                "ours_max_abs": max((abs(r["keys"][k]["ours"]) for r in ours_runs), default=math.nan),
                "ref_median": _median([r["keys"][k]["ref"] for r in ours_runs]),
                "t2_median": _median([r["keys"][k].get("t2_s", math.nan) for r in ours_runs]),
                "t2_never": sum(1 for r in ours_runs if "t2_s" in r["keys"][k] and not math.isfinite(r["keys"][k]["t2_s"])),
                "paper_median": _median([r["keys"][k]["paper"] for r in paper_runs if k in r["keys"]]),
                "valid": sum(r["keys"][k]["valid"] for r in ours_runs), "n": len(ours_runs)})
    return rows


def _t2(r: dict) -> str:
    """Median time to 2 % (s; inertias: from the excitation start, mass: from the payload step), and how many
    seeds never settled within 2 %."""
    if r["n"] and r.get("t2_never", 0) == r["n"]:
        return "never"
    med = r.get("t2_median", math.nan)
    s = "—" if not math.isfinite(med) else f"{med:.1f}"
    return s + (f" ({r['t2_never']} never)" if r.get("t2_never") else "")


def format_table(rows: list[dict], markdown: bool) -> str:
    head = ("experiment", "vehicle", "param", "ours per seed %", "ours median %", "max |ours| %", "t2% median s",
            "ref median %", "paper median %", "valid")
    lines = []
    cells = [[r["experiment"], r["vehicle"], r["key"], " ".join(_f(x) for x in r["ours"]), _f(r["ours_median"]),
              "—" if not math.isfinite(r["ours_max_abs"]) else f"{r['ours_max_abs']:.2f}", _t2(r),
              _f(r["ref_median"]), _f(r["paper_median"]), f"{r['valid']}/{r['n']}"] for r in rows]
    if markdown:
        lines.append("| " + " | ".join(h.replace("|", "\\|") for h in head) + " |")
        lines.append("|" + "---|" * len(head))
        lines += ["| " + " | ".join(c) + " |" for c in cells]
    else:
        w = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)] if cells else [len(h) for h in head]
        lines.append("  ".join(h.ljust(w[i]) for i, h in enumerate(head)))
        lines += ["  ".join(c[i].ljust(w[i]) for i in range(len(head))) for c in cells]
    return "\n".join(lines)


def _write(path: str, results: list[dict]) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(".tmp")
    tmp.write_text(json.dumps(results, indent=1), encoding="utf-8")
    tmp.replace(p)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--experiments", nargs="+", default=list(EXPERIMENTS))
    ap.add_argument("--vehicles", nargs="+", default=list(VEHICLES), help="vehicle files, relative to configs/")
    ap.add_argument("--estimators", nargs="+", default=["ours"], choices=("ours", "paper"),
                    help="who flies the identified loop (paper: the paper's law, ours passive on the same flight)")
    ap.add_argument("--duration-s", type=float, default=None, help="shorten every flight (default: the experiment's)")
    ap.add_argument("--service-config", default=None, help="service TOML (default configs/service.toml)")
    ap.add_argument("--json", default=None, help="write every flight's figures here (after each flight; a run with "
                    "the same file flies only what it lacks)")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--table-from", default=None, help="print the table of a --json file written before (no flights)")
    args = ap.parse_args()
    if args.table_from:
        print(format_table(summary(json.loads(Path(args.table_from).read_text())), args.markdown))
        return 0
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}; {len(args.experiments)} experiments × {len(args.vehicles)} vehicles × "
          f"{len(args.seeds)} seeds × {len(args.estimators)} estimators (in-process lockstep flights)", flush=True)
    results = []
    done = {}
    if args.json and Path(args.json).is_file():            # resume: the flights written before are kept
        for r in json.loads(Path(args.json).read_text()):
            done[(r["experiment"], r["vehicle"], r["seed"], r["estimator"])] = r
    for exp in args.experiments:
        for veh in args.vehicles:
            for est in args.estimators:
                for seed in args.seeds:
                    if (exp, veh, seed, est) in done:
                        results.append(done[(exp, veh, seed, est)])
                        print(flight_line(results[-1]) + "  (from " + args.json + ")", flush=True)
                        continue
                    try:
                        r = fly(exp, veh, seed, est, args.duration_s, args.service_config)
                    except Exception as exc:  # noqa: BLE001 — a flight that fails is a result too
                        print(f"{exp:<13s} {Path(veh).stem:<13s} seed {seed} {est:<5s} FAILED: "
                              f"{type(exc).__name__}: {exc}", flush=True)
                        continue
                    results.append(r)
                    print(flight_line(r), flush=True)
                    if args.json:                       # after every flight: a killed run loses one
                        _write(args.json, list(done.values()) + [x for x in results if x not in done.values()])
    print()
    print("signed error % (estimate − truth) / truth at the end of the flight; ? = not flagged valid")
    print(format_table(summary(results), args.markdown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
