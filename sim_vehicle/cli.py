"""``sim-vehicle``: the simulated quad-rotor behind a MAVLink 2 link (see docs/vehicle.md).

    sim-vehicle --config FILE [--scenario FILE] [--gcs URL] [--lockstep|--realtime]
                [--duration-s S] [--seed N] [--log-dir DIR] [--rate-hz HZ] [--signing-key FILE] [--speedup N]
                [--sysid N]

The first seven options are the contract's (docs/contract.md). Exit codes: 0 after
--duration-s of vehicle time or on SIGINT/SIGTERM (files flushed), 2 for bad input (one stderr
line ``sim-vehicle: error: ...``), 1 for an unexpected failure.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import logging
import os
import sys
from typing import Any, Sequence

import numpy as np

from sim_vehicle.config import ConfigError, VehicleConfig, read_toml, vehicle_config_from_dict
from sim_vehicle.scenario import Scenario, load_scenario
from sim_vehicle.link.udp import UdpEndpoint, UrlError

PROG = "sim-vehicle"
DEFAULT_GCS = "udpout:127.0.0.1:14550"


class _OneLineParser(argparse.ArgumentParser):
    """argparse errors as one line naming what was wrong (no usage block), exit 2."""

    def error(self, message: str):  # type: ignore[override]
        print(f"{PROG}: error: {' '.join(str(message).split())}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _OneLineParser(
        prog=PROG, description="Simulated quad-rotor speaking MAVLink 2 over UDP.")
    p.add_argument("--config", required=True, metavar="FILE",
                   help="vehicle TOML (every key: docs/configuration.md)")
    p.add_argument("--scenario", metavar="FILE",
                   help="scenario TOML: mass events, wind (default: calm)")
    p.add_argument("--gcs", default=DEFAULT_GCS, metavar="URL",
                   help=f"udpout:HOST:PORT or udpin:HOST:PORT (default {DEFAULT_GCS})")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="lockstep", action="store_true",
                      help="step only on the command answering the last HIGHRES_IMU")
    mode.add_argument("--realtime", dest="lockstep", action="store_false",
                      help="step on the wall clock (default)")
    p.set_defaults(lockstep=False)
    p.add_argument("--duration-s", type=float, metavar="S",
                   help="exit 0 after S seconds of vehicle time (default: run until signalled)")
    p.add_argument("--seed", type=int, metavar="N", help="noise seed (overrides [sim].seed)")
    p.add_argument("--log-dir", metavar="DIR",
                   help="truth.json, truth.csv, vehicle.log (default sim_logs/<UTC timestamp>)")
    p.add_argument("--rate-hz", type=float, metavar="HZ",
                   help="control rate (overrides [sim].control_rate_hz)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing: FILE holds a passphrase on one line (key = its SHA-256, as "
                        "MAVProxy's `signing setup`); sign everything sent, drop unsigned, wrongly signed "
                        "and replayed input")
    p.add_argument("--speedup", type=float, metavar="N",
                   help="[autopilot].kind px4/ardupilot only: run N times real time on the vehicle's "
                        "own clock, 0 = as fast as it can (default 1)")
    p.add_argument("--sysid", type=int, metavar="N",
                   help="[autopilot].kind px4/ardupilot only: MAVLink system id, 1..254 (default 1; "
                        "several vehicles on one ground station)")
    # optional: the truth into a Rerun recording (sim_vehicle/truth_rerun.py); rerun is imported only then
    p.add_argument("--rerun-save", metavar="FILE",
                   help="also log the truth (decimated, /truth/...) to this Rerun .rrd file")
    p.add_argument("--rerun-connect", metavar="URL",
                   help="also stream the truth to a Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    p.add_argument("--rerun-recording-id", metavar="ID",
                   help="Rerun recording id (the ground station's dashboard's, to share one recording)")
    p.add_argument("--rerun-hz", type=float, default=25.0, metavar="HZ",
                   help="truth sample rate in the Rerun recording (default 25)")
    return p


def load_config(path: str, rate_hz: float | None, seed: int | None) -> VehicleConfig:
    """The vehicle config with the command-line overrides, validated by config.py's rules."""
    sim: dict[str, Any] = {}
    if rate_hz is not None:
        sim["control_rate_hz"] = rate_hz
    if seed is not None:
        sim["seed"] = seed
    return vehicle_config_from_dict(read_toml(path), path, {"sim": sim} if sim else None)


def _jsonable(x: Any) -> Any:
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    return x


def truth_params(cfg: VehicleConfig, scenario: Scenario, args: argparse.Namespace,
                 started_utc: str) -> dict[str, Any]:
    return {
        "vehicle": _jsonable(cfg.vehicle),
        "rig": _jsonable(cfg.rig),
        "sim": _jsonable(cfg.sim),
        "sensors": _jsonable(cfg.sensors),
        "realism": _jsonable(cfg.realism),
        "scenario": {
            "events": _jsonable(scenario.events),
            "wind_torque_n_m": _jsonable(scenario.wind_torque_n_m),
            "gust": _jsonable(scenario.gust),
        },
        "config_path": os.path.abspath(cfg.path),
        "scenario_path": os.path.abspath(args.scenario) if args.scenario else None,
        "control_rate_hz": cfg.sim.control_rate_hz,
        "physics_rate_hz": cfg.sim.control_rate_hz * cfg.sim.physics_substeps,
        "seed": cfg.sim.seed,
        "time_mode": _time_mode(cfg, args),
        "autopilot": _jsonable(cfg.autopilot),
        "gcs": args.gcs,
        "signing": args.signing_key is not None,
        "started_utc": started_utc,
    }


def _time_mode(cfg: VehicleConfig, args: argparse.Namespace) -> str:
    if cfg.autopilot.kind == "none":
        return "lockstep" if args.lockstep else "realtime"
    n = 1.0 if args.speedup is None else args.speedup
    return "free-running" if n == 0 else ("realtime" if n == 1 else f"speedup {n:g}")


def _autopilot_args_error(cfg: VehicleConfig, args: argparse.Namespace) -> str | None:
    """The options that do not fit the config's [autopilot].kind, as an error line (or None)."""
    if cfg.autopilot.kind == "none":
        for opt in ("speedup", "sysid"):
            if getattr(args, opt) is not None:
                return f"--{opt} needs [autopilot].kind = \"px4\" or \"ardupilot\" in the vehicle config"
        return None
    if args.sysid is not None and not 1 <= args.sysid <= 254:
        return f"--sysid {args.sysid}: expected a MAVLink system id in 1..254"
    if args.lockstep:
        return (f"--lockstep: [autopilot].kind = \"{cfg.autopilot.kind}\" flies itself and waits for "
                "no command; use --speedup N (0 = as fast as it can)")
    if args.speedup is not None and not (args.speedup >= 0.0 and np.isfinite(args.speedup)):
        return f"--speedup {args.speedup!r} must be >= 0 (0 = as fast as it can)"
    return None


def _make_link(cfg: VehicleConfig, world, endpoint, truth, log, args: argparse.Namespace, signing=None):
    """The contract's link (kind "none") or the autopilot personality's (link/autopilot_link.py)."""
    if cfg.autopilot.kind == "none":
        from sim_vehicle.link.mavlink import VehicleLink
        return VehicleLink(world, endpoint, truth, log, lockstep=args.lockstep,
                           duration_s=args.duration_s, command_timeout_s=cfg.sim.command_timeout_s,
                           signing=signing)
    from sim_vehicle.link.autopilot_link import AutopilotLink
    link = AutopilotLink(world, endpoint, truth, log, cfg.autopilot, duration_s=args.duration_s,
                         speedup=1.0 if args.speedup is None else args.speedup)
    if args.sysid is not None:
        link.set_system_id(args.sysid)
    if signing is not None:
        link.set_signing(signing)
    return link


def _make_logger(log_dir: str) -> logging.Logger:
    log = logging.getLogger("sim_vehicle")
    log.setLevel(logging.INFO)
    log.propagate = False
    for h in list(log.handlers):
        log.removeHandler(h)
        h.close()
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(message)s")
    fh = logging.FileHandler(os.path.join(log_dir, "vehicle.log"), encoding="utf-8")
    sh = logging.StreamHandler(sys.stderr)
    for h in (fh, sh):
        h.setFormatter(fmt)
        log.addHandler(h)
    return log


def _error(msg: str) -> int:
    print(f"{PROG}: error: {' '.join(str(msg).split())}", file=sys.stderr)
    return 2


def _signing(key_file: str | None):
    """signing.Signing for --signing-key FILE (None without); ConfigError naming the file when it
    cannot give a key (pymavlink's dialect is imported only then)."""
    if key_file is None:
        return None
    from mavsign.signing import Signing, SigningKeyError, read_key_file
    try:
        return Signing(read_key_file(key_file))
    except SigningKeyError as e:
        raise ConfigError(str(e)) from None


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.duration_s is not None and not args.duration_s > 0.0:
        return _error(f"--duration-s {args.duration_s!r} must be > 0")
    try:
        cfg = load_config(args.config, args.rate_hz, args.seed)
        scenario = (load_scenario(args.scenario, base_mass_kg=cfg.vehicle.mass_kg)
                    if args.scenario else Scenario.calm())
        signing = _signing(args.signing_key)
        endpoint = UdpEndpoint(args.gcs)
    except (ConfigError, UrlError) as e:
        return _error(str(e))
    except OSError as e:  # e.g. udpin port already in use
        return _error(f"--gcs {args.gcs!r}: {e.strerror or e}")
    if (why := _autopilot_args_error(cfg, args)) is not None:
        endpoint.close()
        return _error(why)

    # imported here so that `--help` and bad input stay fast
    from sim_vehicle.truth import TruthWriter
    from sim_vehicle.world import World

    now = _dt.datetime.now(_dt.timezone.utc)
    started_utc = now.isoformat(timespec="milliseconds")
    log_dir = args.log_dir or os.path.join("sim_logs", now.strftime("%Y%m%dT%H%M%S.%fZ"))
    try:
        if args.rerun_save or args.rerun_connect:
            from sim_vehicle.truth_rerun import RerunTruthWriter
            truth = RerunTruthWriter(log_dir, cfg.vehicle.inertia_kg_m2, recording_id=args.rerun_recording_id,
                                     save_path=args.rerun_save, connect_url=args.rerun_connect, hz=args.rerun_hz)
        else:
            truth = TruthWriter(log_dir)
    except OSError as e:
        return _error(f"--log-dir {log_dir!r}: {e.strerror or e}")
    except (ImportError, ValueError) as e:
        return _error(f"--rerun-*: {e}")
    log = _make_logger(log_dir)
    params = truth_params(cfg, scenario, args, started_utc)
    truth.write_params(params)

    world = World(cfg, scenario, cfg.sim.seed)
    link = _make_link(cfg, world, endpoint, truth, log, args, signing)
    link.install_signal_handlers()
    log.info("%s: config %s, scenario %s, autopilot %s, %s at %g Hz (physics %g Hz), gcs %s, "
             "seed %d, logs in %s", PROG, cfg.path, args.scenario or "calm", cfg.autopilot.kind,
             params["time_mode"], cfg.sim.control_rate_hz, params["physics_rate_hz"],
             args.gcs, cfg.sim.seed, log_dir)
    if signing is not None:
        log.info("MAVLink 2 signing on (key from %s, link id %d): unsigned, wrongly signed and replayed "
                 "frames are dropped and counted", args.signing_key, signing.link_id)
    code = 0
    try:
        link.run()
    except Exception:  # keep the truth already simulated; say what broke
        log.exception("unexpected failure at t = %.6f s", world.t_s)
        link.stop_reason = "error"
        code = 1
    finally:
        run = {
            "stop_reason": link.stop_reason,
            "steps": world.k,
            "vehicle_time_s": world.t_s,
            "wall_time_s": link.wall_end - link.wall_start,
            "final_mass_kg": world.mass_kg,
            "link_counters": link.counters.as_dict(),
            "battery": _jsonable(world.battery),
            "realtime_step_lateness": link.timing_summary(),
        }
        truth.close()
        truth.write_params({**params, "run": run})
        log.info("exit (%s) at t = %.3f s after %d steps, %.3f s wall; link: %s",
                 link.stop_reason, world.t_s, world.k, run["wall_time_s"],
                 link.counters.line())
        timing = run["realtime_step_lateness"]
        if timing:
            log.info("realtime step lateness: p50 %.1f us, p99 %.1f us, max %.1f us",
                     timing["p50_s"] * 1e6, timing["p99_s"] * 1e6, timing["max_s"] * 1e6)
        endpoint.close()
        for h in list(log.handlers):
            h.flush()
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
