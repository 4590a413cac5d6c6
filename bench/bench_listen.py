"""``gcs-estimator listen`` on the simulator's autopilot personalities flying their SystemID chirp on each axis
(SID_AXIS 7, 8, 9: roll, pitch, yaw rate; 40 deg/s, 0.5 → 10 Hz, 12 s each) at SPEEDUP× real time, one flight
per seed, for each vehicle asked:

- ``px4``, ``ardupilot``: the paper's airframe with the default physics (configs/vehicles/paper_*.toml,
  airframe configs/airframes/sim-px4.toml);
- ``px4_450``, ``ardupilot_250``: the realistic vehicles (configs/vehicles/px4_450.toml, ardupilot_250.toml:
  thrust curve, asymmetric motor lag, idle, battery sag, aerodynamics, CoM offset, IMU bias walk, stamp
  jitter) under that personality (simlab/realistic.py), airframes configs/airframes/sim-px4-450.toml,
  sim-ardupilot-250.toml.

Printed per flight: the error of each identified figure against the vehicle file (Ixx, Iyy, Izz, the mass
given the max thrust, the max thrust given the mass, the motor time constant), whether all are valid, the
time from the start of the excitation (the first chirp) to within 2 % and staying there (from listen's
live_estimates.csv, once a second; ``—`` never), and the same figures from the batch fit over listen's own
tlog (``gcs-estimator identify``: all rows at once; the pipeline's batch mode, the same model — a check of
the incremental form, not an independent method). The max thrust given the mass comes from that batch fit
(listen is run with the max thrust given). Motor τ truth: the vehicle's lag; with an asymmetric one (spin up
τu, down τd) its first-order equivalent (τu + τd)/2: the first harmonic of such a lag driven by a small
sinusoid lags like a first order of 18.7, 18.6, 18.4, 18.1 ms at 1, 2, 4, 8 Hz for τu = 12.5, τd = 25 ms
(their mean 18.75), and the pipeline on a synthetic flight with that lag finds 18.3 ms.

    nice -n 10 .venv/bin/python bench/bench_listen.py [N_SEEDS] [VEHICLE,...] [SPEEDUP]
"""
from __future__ import annotations

import csv
import json
import math
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from simlab.pilot import flight
from simlab.processes import REPO_ROOT, free_udp_port, read_text, stop_process, wait_for
from simlab.realistic import REALISTIC, personality_config
from sim_vehicle.config import load_vehicle_config

PAPER = {"px4": ("configs/vehicles/paper_px4.toml", "configs/airframes/sim-px4.toml", "px4", "250"),
         "ardupilot": ("configs/vehicles/paper_ardupilot.toml", "configs/airframes/sim-px4.toml", "ardupilot", "400")}
EXE = str(Path(sys.executable).with_name("gcs-estimator"))
NAMES = ("Ixx", "Iyy", "Izz", "mass", "T_max|m", "tau")
LIVE_COLS = {"Ixx": "ixx", "Iyy": "iyy", "Izz": "izz", "mass": "m", "tau": "tau"}
WITHIN = 0.02


def setup(tmp: Path, name: str) -> tuple[Path, Path, str, str]:
    """(vehicle file, airframe file, personality, imu rate) of a vehicle name."""
    if name in PAPER:
        v, a, kind, hz = PAPER[name]
        return REPO_ROOT / v, REPO_ROOT / a, kind, hz
    r = REALISTIC[name]
    return personality_config(name, tmp), REPO_ROOT / r.airframe, r.kind, r.imu_hz


def truth(config: Path) -> dict:
    cfg = load_vehicle_config(config)
    v, act = cfg.vehicle, cfg.realism.actuators
    tau = v.motor_time_constant_s
    if act.enabled:
        up, down = act.spin_up_time_constant_s, act.spin_down_time_constant_s
        tau = 0.5 * (up + down)
    return {"Ixx": v.inertia_kg_m2[0], "Iyy": v.inertia_kg_m2[1], "Izz": v.inertia_kg_m2[2], "mass": v.mass_kg,
            "T_max|m": v.max_thrust_per_motor_n, "tau": tau}


def figures(ident: dict, mass_given: dict | None) -> dict:
    out = {"Ixx": ident["inertia_kg_m2"][0], "Iyy": ident["inertia_kg_m2"][1], "Izz": ident["inertia_kg_m2"][2],
           "mass": ident["mass_kg"], "tau": ident["motor_time_constant_s"]}
    if mass_given is not None:
        out["T_max|m"] = mass_given["max_thrust_per_motor_n"]
    return out


def identify(tlog: Path, airframe: Path, out: Path) -> dict:
    subprocess.run([EXE, "identify", str(tlog), "--airframe", str(airframe), "--out", str(out), "--quiet"],
                   cwd=REPO_ROOT, check=True)
    return json.loads((out / "estimates.json").read_text())


def time_to_within(live_csv: Path, col: str, truth_v: float, t_start: float) -> float:
    """Vehicle seconds from t_start until the live estimate is valid and within WITHIN for good; NaN never."""
    with open(live_csv, encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if float(r["t_s"]) >= t_start]
    t_in = math.nan
    for r in rows:
        v, ok = float(r[col]), float(r[f"{col}_valid"]) > 0.5
        good = ok and math.isfinite(v) and abs(v / truth_v - 1) < WITHIN
        if good and not math.isfinite(t_in):
            t_in = float(r["t_s"]) - t_start
        elif not good:
            t_in = math.nan
    return t_in


def fly(tmp: Path, name: str, seed: int, speedup: float) -> dict:
    config, airframe, kind, imu_hz = setup(tmp, name)
    port = free_udp_port()
    out = tmp / f"{name}-{seed}"
    log = tmp / f"{name}-{seed}.stdout"
    t0 = time.perf_counter()
    with open(log, "wb") as f:
        ls = subprocess.Popen([EXE, "listen", "--connect", f"udpin:127.0.0.1:{port}", "--airframe", str(airframe),
                               "--out", str(out), "--imu-rate-hz", imu_hz], cwd=REPO_ROOT, stdout=f,
                              stderr=subprocess.STDOUT)
    try:
        with flight(tmp / f"sim-{name}-{seed}", config, port, speedup, seed=seed, kind=kind) as fl:
            assert wait_for(lambda: "EXTENDED_SYS_STATE at" in read_text(log), 60)
            fl.pilot.take_off(5.0)
            t_excite = fl.pilot.vt
            for axis in (7, 8, 9):
                fl.pilot.chirp(axis, 40.0, 12.0)
            fl.pilot.hover(1.0)
            ls.send_signal(signal.SIGINT)
            ls.wait(120)
    finally:
        stop_process(ls)
    wall = time.perf_counter() - t0
    return {"out": out, "log": log, "config": config, "airframe": airframe, "t_excite": t_excite, "wall": wall}


def one(tmp: Path, name: str, seed: int, speedup: float) -> dict:
    f = fly(tmp, name, seed, speedup)
    out, tr = f["out"], truth(f["config"])
    doc = json.loads((out / "estimates.json").read_text())
    text = f["airframe"].read_text()
    af_m = tmp / f"mass_given-{name}.toml"
    af_m.write_text(re.sub(r"max_thrust_per_motor_n = [\d.]+", f"mass_kg = {tr['mass']}", text))
    batch = identify(out / "telemetry.tlog", f["airframe"], tmp / f"id-{name}-{seed}")["identified"]
    batch_m = identify(out / "telemetry.tlog", af_m, tmp / f"idm-{name}-{seed}")["identified"]
    live, ref = figures(doc["identified"], batch_m), figures(batch, batch_m)
    err = {k: 100 * (live[k]["value"] / tr[k] - 1) if live[k]["value"] is not None else math.nan for k in NAMES}
    ref_err = {k: 100 * (ref[k]["value"] / tr[k] - 1) if ref[k]["value"] is not None else math.nan for k in NAMES}
    t_in = {k: time_to_within(out / "live_estimates.csv", c, tr[k], f["t_excite"]) for k, c in LIVE_COLS.items()}
    turns = re.search(r"p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms", read_text(f["log"]))
    return {"err": err, "ref_err": ref_err, "t_in": t_in, "invalid": [k for k in NAMES if not live[k]["valid"]],
            "lost": doc["messages_lost"], "turn_ms": turns.groups() if turns else ("?",) * 3, "wall_s": f["wall"],
            "notes": [n for n in doc["notes"] if "battery" in n], "reasons": {k: live[k]["reason"] for k in NAMES}}


def report(name: str, rows: list[dict], speedup: float) -> None:
    print(f"\n{name}: listen, SystemID chirps on roll, pitch, yaw, {speedup:g}x real time; error % vs the vehicle file")
    head = " ".join(f"{n:>8}" for n in NAMES)
    print(f"{'seed':>4} {head}  valid  | to 2 % (s): {' '.join(f'{n:>5}' for n in LIVE_COLS)} | batch: {head}"
          "  lost  turn p50/p99/max ms  wall s")
    for seed, r in enumerate(rows):
        valid = "all" if not r["invalid"] else "-" + ",".join(r["invalid"])
        t_in = " ".join(f"{r['t_in'][k]:5.0f}" if math.isfinite(r["t_in"][k]) else "    —" for k in LIVE_COLS)
        print(f"{seed:>4} " + " ".join(f"{r['err'][n]:+8.3f}" for n in NAMES) + f"  {valid:>5}  |             {t_in} |"
              + "        " + " ".join(f"{r['ref_err'][n]:+8.3f}" for n in NAMES)
              + f"  {r['lost']:>4}  {'/'.join(r['turn_ms']):>19}  {r['wall_s']:6.1f}")
    worst = {n: max(abs(r["err"][n]) for r in rows) for n in NAMES}
    print("max |err| " + "  ".join(f"{n} {worst[n]:.3f} %" for n in NAMES))
    for seed, r in enumerate(rows):
        for note in r["notes"][:1]:
            print(f"  seed {seed}: {note}")
        for k in r["invalid"]:
            print(f"  seed {seed}: {k} not valid: {r['reasons'][k]}")


def main(n_seeds: int = 3, names: tuple[str, ...] = ("px4_450", "ardupilot_250"), speedup: float = 4.0) -> None:
    for name in names:
        with tempfile.TemporaryDirectory() as tmp:
            rows = [one(Path(tmp), name, seed, speedup) for seed in range(n_seeds)]
        report(name, rows, speedup)


if __name__ == "__main__":
    a = sys.argv[1:]
    main(int(a[0]) if a else 3, tuple(a[1].split(",")) if len(a) > 1 else ("px4_450", "ardupilot_250"),
         float(a[2]) if len(a) > 2 else 4.0)
