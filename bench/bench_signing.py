"""What MAVLink 2 signing costs: µs per frame and per lockstep step, and the wall time of a signed experiment.

1. Per frame (signing.Signing, in process): sign one unsigned frame, verify one signed frame (and give
   it back unsigned), beside pymavlink packing the same message unsigned and signed (its own signing).
2. Per lockstep step, both sides' extra work: the vehicle signs its step datagram (ATTITUDE,
   LOCAL_POSITION_NED, ACTUATOR_OUTPUT_STATUS, HIGHRES_IMU) and verifies one command; the service
   verifies the step datagram and signs the command.
3. The shortened pitch_inertia experiment (12 s of vehicle time at 250 Hz, lockstep over loopback:
   service in-process, sim-vehicle a subprocess) unsigned and signed, ``--repeats`` times interleaved:
   median wall s of the flight and the ratio signed / unsigned.

    .venv/bin/python bench/bench_signing.py [--repeats 3]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pymavlink.dialects.v20 import common as m2  # noqa: E402

from gcs_estimator.runtime.experiment import run_experiment  # noqa: E402
from simlab.flights import short_experiment  # noqa: E402
from mavsign.signing import Signing, key_from_passphrase  # noqa: E402
from sim_vehicle.link.telemetry import TelemetryEncoder  # noqa: E402

KEY = key_from_passphrase("bench")


def _best_us(fn, n: int = 20000, repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def per_frame() -> list[tuple[str, float]]:
    mav = m2.MAVLink(None, 255, 190)
    msg = mav.set_actuator_control_target_encode(123456, 0, 1, 1, [0.4] * 4 + [0.0] * 4)
    frame = msg.pack(mav)
    tx, rx = Signing(KEY), Signing(KEY)
    signed_mav = m2.MAVLink(None, 255, 190)
    signed_mav.signing.secret_key, signed_mav.signing.sign_outgoing = KEY, True
    frames = iter([tx.sign(frame) for _ in range(110_000)])
    return [
        ("pymavlink pack, unsigned", _best_us(lambda: msg.pack(mav))),
        ("pymavlink pack, signed (its sign_packet)", _best_us(lambda: msg.pack(signed_mav))),
        ("Signing.sign (one frame)", _best_us(lambda: tx.sign(frame))),
        ("Signing.verify_datagram (one frame)", _best_us(lambda: rx.verify_datagram(next(frames)), 20000, 5)),
    ]


def per_step() -> list[tuple[str, float]]:
    enc = TelemetryEncoder()
    step = enc.step(4000, [0.1, 0.2, 0.3, 0.0, 0.0, 0.0], [0.0] * 6, [0.4] * 4, [0.0, 0.0, -9.8, 0.0, 0.0, 0.0])
    mav = m2.MAVLink(None, 255, 190)
    cmd = mav.set_actuator_control_target_encode(4000, 0, 1, 1, [0.4] * 4 + [0.0] * 4).pack(mav)
    vehicle, service = Signing(KEY), Signing(KEY)
    signed_steps = iter([vehicle.sign_datagram(step) for _ in range(110_000)])
    signed_cmds = iter([service.sign(cmd) for _ in range(110_000)])
    v_rx, s_rx = Signing(KEY), Signing(KEY)
    sign_step = _best_us(lambda: vehicle.sign_datagram(step))
    verify_cmd = _best_us(lambda: v_rx.verify_datagram(next(signed_cmds)))
    verify_step = _best_us(lambda: s_rx.verify_datagram(next(signed_steps)))
    sign_cmd = _best_us(lambda: service.sign(cmd))
    return [("vehicle: sign the step datagram (4 frames)", sign_step), ("vehicle: verify one command", verify_cmd),
            ("vehicle total per step", sign_step + verify_cmd),
            ("service: verify the step datagram", verify_step), ("service: sign one command", sign_cmd),
            ("service total per step", verify_step + sign_cmd)]


def experiments(repeats: int) -> tuple[list[float], list[float], int]:
    walls: dict[bool, list[float]] = {False: [], True: []}
    steps = 0
    with tempfile.TemporaryDirectory(prefix="bench_signing_") as d:
        d = Path(d)
        exp = short_experiment(d, "pitch_inertia")
        key = d / "key"
        key.write_text("bench passphrase\n")
        for k in range(repeats):
            for signed in (False, True):
                r = run_experiment(exp, d / f"{'signed' if signed else 'plain'}{k}", progress=None,
                                   signing_key_file=key if signed else None)
                assert r.status == "completed", r.reason
                walls[signed].append(r.wall_time_s)
                steps = r.summary.steps
    return walls[False], walls[True], steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print("per frame (SET_ACTUATOR_CONTROL_TARGET, best of 5 x 20000):")
    for name, us in per_frame():
        print(f"  {name:<44} {us:7.2f} µs")
    print("per lockstep step, extra work of signing:")
    for name, us in per_step():
        print(f"  {name:<44} {us:7.2f} µs")
    plain, signed, steps = experiments(args.repeats)
    p, s = statistics.median(plain), statistics.median(signed)
    print(f"shortened pitch_inertia ({steps} steps, lockstep, {args.repeats} runs each, interleaved), flight wall s:")
    print(f"  unsigned  median {p:6.2f} s  ({', '.join(f'{w:.2f}' for w in plain)})  {1e6 * p / steps:6.0f} µs/step")
    print(f"  signed    median {s:6.2f} s  ({', '.join(f'{w:.2f}' for w in signed)})  {1e6 * s / steps:6.0f} µs/step")
    print(f"  signed / unsigned = {s / p:.2f}  ({1e6 * (s - p) / steps:+.0f} µs/step)")


if __name__ == "__main__":
    main()
