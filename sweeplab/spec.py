"""SPEC.toml → the list of runs. Strict: unknown keys, bad values and impossible runs are one-line errors.

    [sweep]
    name = "paper"                              # used in the report's title
    experiments = ["pitch_inertia", "wind"]     # names (configs/experiments/) or TOML files
    vehicles = ["vehicle.toml", "vehicles/heavy.toml"]   # TOML files: relative to the spec's folder, else configs/
    estimators = ["paper", "ours"]              # who flies the identified loop (setup.py estimator_overrides)
    modes = ["active"]                          # and/or "listen" (the vehicle flies itself; listen identifies)
    autopilots = ["px4"]                        # listen only: personalities (default: each vehicle's own)
    chirp_s = 12.0                              # listen only: s per SystemID chirp, (4, 60] (default 12)
    seeds = [0, 1, 2]                           # or {first = 0, count = 20}
    duration_s = 30.0                           # optional: every flight's duration (default: each experiment's)
    max_wall_s = 900.0                          # optional: a flight past this wall time fails (default 1800)

    [grid]                                      # optional: every combination of the listed values
    noise_scale = [1.0, 2.0]

    [random]                                    # optional: ``draws`` random parameter sets, each crossed
    draws = 8                                   # with the rest (seeded: the same spec gives the same runs)
    seed = 1
    lag_s = {uniform = [0.01, 0.04]}            # uniform | loguniform = [lo, hi]; choice = [v, ...]

Axes (in [grid] or [random], not both): mass_scale (0, 10], inertia_scale (0, 10], lag_s [0, 1] (motor
time constant, s), noise_scale [0, 100] (× every sensor-noise std), excitation_scale (0, 10] (× the
excitation amplitude); the realism axes (the vehicle file's sections, docs/vehicle-realism.md):
thrust_expo [0, 1] (thrust/max = (1 − e)·x + e·x², actuator model on), aero_scale [0, 10] (× every
[aerodynamics] coefficient; 0 = off), bias_walk_scale [0, 100] (× the [imu_drift] walks; 0 = off),
jitter_s [0, 0.01] (the [clock] timestamp jitter std; 0 = off). Unset axes keep the vehicle's /
experiment's own values.

Runs = experiments × vehicles × estimators × grid × draws × seeds for mode "active", plus vehicles ×
autopilots × grid × draws × seeds for mode "listen" (its runs have experiment "systemid_chirps" and
estimator "ours": no law flies the loop, so "paper" applies to active runs only, and is an error in a spec
whose only mode is "listen"; ``duration_s`` applies to active runs only). Each run has a ``run_id``: a hash
of its parameters (so a re-run, or a re-ordered spec, finds the same ids in the result table).
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs_estimator.config.experiment import CONFIGS_DIR, experiment_path
from gcs_estimator.config.service import ConfigError, read_toml
from sweeplab.listen_setup import AUTOPILOTS, LISTEN_EXPERIMENT, MIN_CHIRP_S
from sweeplab.setup import ESTIMATORS, MODES, build_setup

AXES = {"mass_scale": (0.0, 10.0, False), "inertia_scale": (0.0, 10.0, False), "lag_s": (0.0, 1.0, True),
        "noise_scale": (0.0, 100.0, True), "excitation_scale": (0.0, 10.0, False),
        "thrust_expo": (0.0, 1.0, True), "aero_scale": (0.0, 10.0, True), "bias_walk_scale": (0.0, 100.0, True),
        "jitter_s": (0.0, 0.01, True)}
SWEEP_KEYS = ("name", "experiments", "vehicles", "estimators", "modes", "seeds", "duration_s", "max_wall_s",
              "autopilots", "chirp_s")
DEFAULT_MAX_WALL_S = 1800.0
DISTRIBUTIONS = ("uniform", "loguniform", "choice")


@dataclass(frozen=True)
class Spec:
    name: str
    path: Path
    runs: tuple[dict, ...]
    max_wall_s: float
    axes: tuple[str, ...]       # the axes the spec varies (grid + random)


def _err(path: Path, msg: str) -> ConfigError:
    return ConfigError(f"{path}: {msg}")


def _num(path, key, v, lo=-math.inf, hi=math.inf, lo_incl=True) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise _err(path, f"{key} = {v!r} must be a finite number")
    x = float(v)
    if not ((x >= lo if lo_incl else x > lo) and x <= hi):
        raise _err(path, f"{key} = {v!r} is out of range {'[' if lo_incl else '('}{lo:g}, {hi:g}]")
    return x


def _str_list(path, key, v, allowed=None) -> list[str]:
    if not isinstance(v, list) or not v or not all(isinstance(x, str) and x for x in v):
        raise _err(path, f"{key} = {v!r} must be a non-empty list of strings")
    if allowed is not None:
        for x in v:
            if x not in allowed:
                raise _err(path, f"{key}: {x!r} is not one of {', '.join(allowed)}")
    if len(set(v)) != len(v):
        raise _err(path, f"{key} = {v!r} lists a value twice")
    return list(v)


def _seeds(path, v) -> list[int]:
    if isinstance(v, dict):
        bad = set(v) - {"first", "count"}
        if bad or "count" not in v:
            raise _err(path, f"[sweep].seeds = {v!r}: expected a list of integers or {{first = N, count = M}}")
        first, count = v.get("first", 0), v["count"]
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in (first, count)) or first < 0 or count < 1:
            raise _err(path, f"[sweep].seeds = {v!r}: first must be an integer >= 0 and count >= 1")
        return list(range(first, first + count))
    if (not isinstance(v, list) or not v
            or not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 2**63 for x in v)):
        raise _err(path, f"[sweep].seeds = {v!r} must be a non-empty list of integers >= 0 or {{first, count}}")
    if len(set(v)) != len(v):
        raise _err(path, f"[sweep].seeds = {v!r} lists a seed twice")
    return list(v)


def _resolve_file(path: Path, key: str, name: str) -> str:
    p = Path(name)
    for cand in ([p] if p.is_absolute() else [path.parent / p, CONFIGS_DIR / p]):
        if cand.is_file():
            c = cand.resolve()     # under configs/: relative to it (the run ids do not depend on the checkout)
            return str(c.relative_to(CONFIGS_DIR.resolve())) if c.is_relative_to(CONFIGS_DIR.resolve()) else str(c)
    raise _err(path, f"{key}: {name!r}: no such file (relative to {path.parent} or {CONFIGS_DIR})")


def _experiment(path: Path, name: str) -> str:
    p = Path(name)
    if p.suffix == ".toml" or len(p.parts) > 1:
        return _resolve_file(path, "[sweep].experiments", name)
    if not experiment_path(name).is_file():
        raise _err(path, f"[sweep].experiments: unknown experiment {name!r}")
    return name


def _grid(path, table) -> dict[str, list[float]]:
    out = {}
    for k, v in table.items():
        if k not in AXES:
            raise _err(path, f"unknown key [grid].{k} (allowed: {', '.join(AXES)})")
        if not isinstance(v, list) or not v:
            raise _err(path, f"[grid].{k} = {v!r} must be a non-empty list of numbers")
        lo, hi, incl = AXES[k]
        out[k] = [_num(path, f"[grid].{k}", x, lo, hi, incl) for x in v]
        if len(set(out[k])) != len(out[k]):
            raise _err(path, f"[grid].{k} = {v!r} lists a value twice")
    return out


def _random(path, table) -> list[dict]:
    """The [random] draws: a list of {axis: value}, seeded."""
    if "draws" not in table:
        raise _err(path, "[random] needs draws = N (N >= 1)")
    n, seed = table["draws"], table.get("seed", 0)
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 100000:
        raise _err(path, f"[random].draws = {n!r} must be an integer in [1, 100000]")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise _err(path, f"[random].seed = {seed!r} must be an integer >= 0")
    dists = {}
    for k, v in table.items():
        if k in ("draws", "seed"):
            continue
        if k not in AXES:
            raise _err(path, f"unknown key [random].{k} (allowed: draws, seed, {', '.join(AXES)})")
        if not isinstance(v, dict) or len(v) != 1 or next(iter(v)) not in DISTRIBUTIONS:
            raise _err(path, f"[random].{k} = {v!r} must be one of {{uniform = [lo, hi]}}, "
                             "{loguniform = [lo, hi]}, {choice = [v, ...]}")
        kind, arg = next(iter(v.items()))
        lo, hi, incl = AXES[k]
        if not isinstance(arg, list) or not arg:
            raise _err(path, f"[random].{k}.{kind} = {arg!r} must be a non-empty list of numbers")
        vals = [_num(path, f"[random].{k}.{kind}", x, lo, hi, incl) for x in arg]
        if kind != "choice" and (len(vals) != 2 or not vals[0] < vals[1]):
            raise _err(path, f"[random].{k}.{kind} = {arg!r} must be [lo, hi] with lo < hi")
        if kind == "loguniform" and vals[0] <= 0.0:
            raise _err(path, f"[random].{k}.loguniform = {arg!r} needs lo > 0")
        dists[k] = (kind, vals)
    if not dists:
        raise _err(path, "[random] draws nothing: add an axis, e.g. lag_s = {uniform = [0.01, 0.04]}")
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n):
        d = {}
        for k, (kind, vals) in dists.items():     # spec order: stable draws
            if kind == "uniform":
                d[k] = float(rng.uniform(vals[0], vals[1]))
            elif kind == "loguniform":
                d[k] = float(math.exp(rng.uniform(math.log(vals[0]), math.log(vals[1]))))
            else:
                d[k] = float(vals[int(rng.integers(len(vals)))])
        draws.append(d)
    return draws


def run_id(run: dict) -> str:
    return hashlib.sha1(json.dumps(run, sort_keys=True).encode()).hexdigest()[:16]


def load_spec(path: str | Path, validate_runs: bool = True) -> Spec:
    """Parse and validate SPEC.toml; every distinct flight setup is built once (without flying) so an
    impossible combination (e.g. a draw outside the simulator's ranges) fails here, not on a worker."""
    path = Path(path)
    doc = read_toml(path, "sweep spec")
    for sect in doc:
        if sect not in ("sweep", "grid", "random"):
            raise _err(path, f"unknown section [{sect}] (allowed: sweep, grid, random)")
    sw = doc.get("sweep")
    if not isinstance(sw, dict):
        raise _err(path, "missing section [sweep]")
    for k in sw:
        if k not in SWEEP_KEYS:
            raise _err(path, f"unknown key [sweep].{k} (allowed: {', '.join(SWEEP_KEYS)})")
    modes = _str_list(path, "[sweep].modes", sw.get("modes", ["active"]), MODES)
    for k in ("experiments", "vehicles", "seeds") if "active" in modes else ("vehicles", "seeds"):
        if k not in sw:
            raise _err(path, f"missing required key [sweep].{k}")
    name = sw.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise _err(path, f"[sweep].name = {name!r} must be a non-empty string")
    bases = _mode_bases(path, sw, modes)
    seeds = _seeds(path, sw["seeds"])
    max_wall = _num(path, "[sweep].max_wall_s", sw.get("max_wall_s", DEFAULT_MAX_WALL_S), 0.0, 1e6, False)
    grid = _grid(path, doc.get("grid", {}))
    draws = _random(path, doc["random"]) if "random" in doc else [{}]
    both = set(grid) & set(draws[0])
    if both:
        raise _err(path, f"axis {sorted(both)[0]} is in both [grid] and [random]")
    combos = [dict(zip(grid, vals)) for vals in itertools.product(*grid.values())]
    runs, seen = [], set()
    for b, g, d in itertools.product(bases, combos, draws):
        base = {**b, **g, **d}
        if validate_runs:
            try:
                build_setup({**base, "seed": seeds[0]})
            except (ConfigError, ValueError) as exc:
                raise _err(path, f"run {_label(base)}: {' '.join(str(exc).split())}") from None
        for s in seeds:
            run = {**base, "seed": s}
            rid = run_id(run)
            if rid in seen:
                raise _err(path, f"run {_label(run)} appears twice")
            seen.add(rid)
            runs.append({**run, "run_id": rid})
    return Spec(name, path, tuple(runs), max_wall, tuple(grid) + tuple(draws[0]))


def _label(run: dict) -> str:
    return " ".join(f"{k}={Path(str(v)).stem if k in ('experiment', 'vehicle') else v}" for k, v in run.items())


def _mode_bases(path: Path, sw: dict, modes: list[str]) -> list[dict]:
    """The runs' fixed parameters before the axes and seeds: active ones (experiments × vehicles ×
    estimators) and listen ones (vehicles × autopilots); the keys of one mode in a spec without it are errors."""
    vehicles = [_resolve_file(path, "[sweep].vehicles", v) for v in _str_list(path, "[sweep].vehicles", sw["vehicles"])]
    estimators = _str_list(path, "[sweep].estimators", sw.get("estimators", ["ours"]), ESTIMATORS)
    out: list[dict] = []
    if "active" in modes:
        exps = [_experiment(path, e) for e in _str_list(path, "[sweep].experiments", sw["experiments"])]
        duration = _num(path, "[sweep].duration_s", sw["duration_s"], 0.0, 1e5, False) if "duration_s" in sw else None
        for e, v, est in itertools.product(exps, vehicles, estimators):
            out.append({"experiment": e, "vehicle": v, "estimator": est, "mode": "active",
                        **({} if duration is None else {"duration_s": duration})})
    else:
        for k in ("experiments", "duration_s"):
            if k in sw:
                raise _err(path, f"[sweep].{k}: applies to mode \"active\" only (listen flies the SystemID chirps)")
        if "paper" in estimators:
            raise _err(path, "[sweep].estimators: \"paper\" needs the active loop (mode \"listen\" identifies "
                             "passively: no law flies it)")
    if "listen" in modes:
        kinds = _str_list(path, "[sweep].autopilots", sw["autopilots"], AUTOPILOTS) if "autopilots" in sw else [None]
        extra = {"chirp_s": _num(path, "[sweep].chirp_s", sw["chirp_s"], MIN_CHIRP_S, 60.0, False)} if "chirp_s" in sw else {}
        for v, kind in itertools.product(vehicles, kinds):
            out.append({"experiment": LISTEN_EXPERIMENT, "vehicle": v, "estimator": "ours", "mode": "listen",
                        **({} if kind is None else {"autopilot": kind}), **extra})
    else:
        for k in ("autopilots", "chirp_s"):
            if k in sw:
                raise _err(path, f"[sweep].{k}: applies to mode \"listen\" only")
    return out
