"""``gcs-estimator``: the ground-station service's command line (docs/service.md).

    gcs-estimator run --connect URL --experiment NAME_OR_FILE --out DIR [--lockstep] [--duration-s S]
                      [--signing-key FILE] [--dashboard[=spawn|web|off]] [--service-config FILE] [--quiet]
    gcs-estimator experiment NAME [--vehicle-config FILE] [--scenario FILE] --out DIR [--duration-s S]
                      [--seed N] [--flown-by ours|paper] [--signing-key FILE] [--dashboard[=...]]
                      [--service-config FILE] [--quiet]
    gcs-estimator replay FILE.tlog --experiment NAME_OR_FILE --out DIR [--service-config FILE] [--quiet]
    gcs-estimator identify LOG --airframe FILE --out DIR [--quiet]      (LOG: .tlog, .ulg or .bin)
    gcs-estimator sweep SPEC.toml --out DIR [--workers N] [--scheduler ADDRESS] | sweep --report DIR
    gcs-estimator listen --connect URL --airframe FILE --out DIR [--dashboard[=spawn|web|off]] [--duration-s S]
                      [--excite roll|pitch|yaw] [--signing-key FILE] [--service-config FILE] [--quiet]

Exit codes: 0 when the run completed, 1 when it ended otherwise (link lost, interrupted, error; the
outputs are still complete), 2 for bad input (one line ``gcs-estimator: error: ...`` on stderr).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from confschema import ConfigError
from gcs_estimator.config.experiment import FLOWN_BY

PROG = "gcs-estimator"
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class _OneLineParser(argparse.ArgumentParser):
    """argparse errors as one line (no usage block), exit 2."""

    def error(self, message: str):  # type: ignore[override]
        _error(f"{self.prog.split(' ', 1)[-1] + ': ' if ' ' in self.prog else ''}{message}")
        raise SystemExit(EXIT_USAGE)


def _error(msg: str) -> int:
    print(f"{PROG}: error: {' '.join(str(msg).split())}", file=sys.stderr)
    return EXIT_USAGE


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (v > 0.0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return v


class _Renamed(argparse.Action):
    """An option's old spelling: a one-line error naming the new one."""

    def __init__(self, *args, new: str, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error(f"{option_string} is renamed: use {self.new}")


def _add_common(p: argparse.ArgumentParser, dashboard: bool = True) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--service-config", metavar="FILE",
                   help="service TOML (default configs/service.toml; airframe geometry, link, filters)")
    if dashboard:
        p.add_argument("--dashboard", nargs="?", const="spawn", default="off", choices=("off", "spawn", "web"),
                       help="Rerun dashboard: --dashboard opens a native viewer, --dashboard=web serves one "
                            "on 127.0.0.1 (dashboard.rrd is always written)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _add_signing(p: argparse.ArgumentParser) -> None:
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing: FILE holds a passphrase on one line (key = its SHA-256, as MAVProxy's "
                        "`signing setup`); sign what is sent, use only telemetry signed with it, refuse a vehicle "
                        "whose signing does not match ('experiment' gives the vehicle the same file). Default: "
                        "the service config's [link] signing_key_file, else unsigned")


def build_parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog=PROG, description="Online identification of a quad-rotor's inertia, mass and wind "
                                              "torque over MAVLink 2.")
    sub = p.add_subparsers(dest="command", metavar="{run,experiment,replay,identify,listen,sweep}")
    sub.required = True

    r = sub.add_parser("run", help="fly an experiment with whatever vehicle answers at URL")
    r.add_argument("--connect", required=True, metavar="URL", help="udpin:HOST:PORT or udpout:HOST:PORT")
    r.add_argument("--experiment", required=True, metavar="NAME_OR_FILE",
                   help="configs/experiments/NAME.toml or a TOML file")
    r.add_argument("--lockstep", action="store_true",
                   help="the vehicle runs in lockstep (accepted for symmetry with sim-vehicle; the service "
                        "answers every step either way)")
    r.add_argument("--duration-s", type=_positive, metavar="S", help="override the experiment's duration_s")
    r.add_argument("--connect-timeout-s", type=_positive, default=30.0, metavar="S",
                   help="give up when no telemetry arrives within S (default 30)")
    _add_signing(r)
    _add_common(r)

    e = sub.add_parser("experiment", help="start sim-vehicle (lockstep), fly NAME, compare with the truth; "
                                          "NAME 'paper' runs the paper's five experiments",
                       description="Start sim-vehicle (lockstep), fly NAME, compare with the truth. Prints one "
                                   "table: truth | the paper's law (eq.) | error % | ours | error % | valid | "
                                   "timing; also DIR/summary.txt, DIR/summary.json. NAME 'paper' runs "
                                   "pitch_inertia, roll_inertia, rig_inertia, mass_step, wind into DIR/NAME/.")
    e.add_argument("name", metavar="NAME", help="paper | an experiment name | a TOML file")
    e.add_argument("--flown-by", choices=FLOWN_BY, default=None,
                   help="who flies the loop being identified: 'paper' = the paper's gradient law (eq. 10-11 "
                        "inertia / eq. 12-13 mass; the files' flown_by = \"paper\") with our identifier passive on "
                        "the same flight; 'ours' = the experiment file as is (shipped: our lag-aware identifier; "
                        "the paper column is then empty). Default: ours, paper for NAME 'paper'. Wind: the MRAC "
                        "(eq. 14-18) either way")
    e.add_argument("--controller", nargs="?", action=_Renamed, new="--flown-by ours|paper", help=argparse.SUPPRESS)
    e.add_argument("--vehicle-config", metavar="FILE", help="vehicle TOML (default configs/vehicle.toml)")
    e.add_argument("--scenario", metavar="FILE", help="scenario TOML (default: the experiment's own)")
    e.add_argument("--duration-s", type=_positive, metavar="S", help="override the experiment's duration_s")
    e.add_argument("--seed", type=int, metavar="N", help="vehicle noise seed")
    _add_signing(e)
    _add_common(e)

    rp = sub.add_parser("replay", help="re-run filtering + identification from a telemetry log")
    rp.add_argument("tlog", metavar="FILE.tlog")
    rp.add_argument("--experiment", required=True, metavar="NAME_OR_FILE")
    rp.add_argument("--duration-s", type=_positive, metavar="S", help="override the experiment's duration_s")
    _add_common(rp, dashboard=False)

    idf = sub.add_parser("identify", help="identify inertia, mass, motor lag from a flight log (.tlog, .ulg, .bin)",
                         description="Passive identification over a recorded flight (docs/identification.md): "
                                     "writes DIR/estimates.json, timeseries.csv, plots, run.log.")
    idf.add_argument("log", metavar="LOG", help="a MAVLink .tlog, a PX4 ULog .ulg or an ArduPilot DataFlash .bin")
    idf.add_argument("--airframe", required=True, metavar="FILE", help="airframe TOML (configs/airframes/*.toml)")
    idf.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    idf.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    _add_listen(sub)
    _add_sweep(sub)
    return p


def _add_sweep(sub) -> None:
    sw = sub.add_parser("sweep", help="many flights from SPEC.toml on Dask: results.parquet + report (docs/sweeps.md)")
    sw.add_argument("spec", nargs="?", metavar="SPEC.toml", help="sweep spec (configs/sweeps/*.toml)")
    sw.add_argument("--out", metavar="DIR", help="output directory: results.parquet, report/ (re-running resumes)")
    sw.add_argument("--workers", type=int, metavar="N", help="local worker processes (default 2)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    sw.add_argument("--report", metavar="DIR", help="only re-draw the report of DIR/results.parquet")
    sw.add_argument("--service-config", metavar="FILE", help="service TOML (default configs/service.toml)")
    sw.add_argument("--quiet", action="store_true", help="no progress line")


def _add_listen(sub) -> None:
    ls = sub.add_parser("listen", help="identify whatever flies at URL from the telemetry it streams (passive)",
                        description="Live passive identification (docs/listen.md): never commands the vehicle "
                                    "(unless --excite); one output folder per MAVLink system id heard.")
    ls.add_argument("--connect", required=True, metavar="URL", help="udpin:HOST:PORT or udpout:HOST:PORT")
    ls.add_argument("--airframe", required=True, metavar="FILE", help="airframe TOML (configs/airframes/*.toml)")
    ls.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    ls.add_argument("--duration-s", type=_positive, metavar="S",
                    help="stop after S seconds of vehicle time (default: until SIGINT/SIGTERM or the link is lost)")
    ls.add_argument("--excite", choices=("roll", "pitch", "yaw"), metavar="AXIS",
                    help="send a small body-rate chirp on AXIS (roll, pitch, yaw) through SET_ATTITUDE_TARGET "
                         "once the vehicle is armed and airborne (docs/listen.md gives the limits)")
    ls.add_argument("--dashboard", nargs="?", const="spawn", default="off", choices=("off", "spawn", "web"),
                    help="Rerun dashboard of the live estimates (DIR/dashboard.rrd)")
    ls.add_argument("--imu-rate-hz", type=_positive, default=250.0, metavar="HZ",
                    help="rate asked for the IMU and the motor outputs (default 250)")
    ls.add_argument("--link-lost-timeout-s", type=_positive, default=3.0, metavar="S",
                    help="a vehicle silent this long (wall clock) has lost its link (default 3)")
    ls.add_argument("--connect-timeout-s", type=_positive, default=30.0, metavar="S",
                    help="give up when no vehicle is heard within S (default 30)")
    _add_signing(ls)
    ls.add_argument("--service-config", metavar="FILE",
                    help="service TOML (default configs/service.toml): listen reads only its [link] signing_key_file")
    ls.add_argument("--quiet", action="store_true", help="no progress lines")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "experiment":
            from gcs_estimator.runtime.experiment import main_experiment
            return main_experiment(args)
        if args.command == "replay":
            from gcs_estimator.runtime.replay import main_replay
            return main_replay(args)
        if args.command == "identify":
            from gcs_estimator.runtime.identify import main_identify
            return main_identify(args)
        if args.command == "sweep":
            # sweeplab (a top-level package beside this one) is imported only here: it imports sim_vehicle
            # for its in-process flights, which the service itself must never do (tests/test_boundary.py).
            from sweeplab.cli import main_sweep
            return main_sweep(args)
        if args.command == "listen":
            from gcs_estimator.runtime.listen import main_listen
            return main_listen(args)
    except ConfigError as exc:
        return _error(str(exc))
    except KeyboardInterrupt:
        return EXIT_FAILED
    return EXIT_USAGE


def _cmd_run(args) -> int:
    from gcs_estimator.config.load import load_configs
    from gcs_estimator.config.service import signing_key_choice
    from gcs_estimator.link.link_signing import signing_from_file
    from gcs_estimator.runtime.service import Service

    exp, svc = load_configs(args.experiment, args.service_config, args.duration_s, args.connect)
    signing = signing_from_file(*signing_key_choice(args.signing_key, svc))
    try:
        service = Service(exp, svc, Path(args.out), dashboard=args.dashboard,
                          progress=None if args.quiet else sys.stdout,
                          meta={"command": "run", "lockstep": bool(args.lockstep), "signing": signing is not None},
                          connect_timeout_s=args.connect_timeout_s, signing=signing)
    except OSError as exc:
        return _error(f"--connect {args.connect!r}: {exc.strerror or exc}")
    summary = service.run()
    return EXIT_OK if summary.status == "completed" else EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
