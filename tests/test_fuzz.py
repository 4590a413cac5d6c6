"""Hostile input: mutated and random frames at the vehicle's and the service's receive paths.

In-process (no socket on the receive side: the fast way to send >= 10^5 frames): the vehicle's
VehicleLink._handle_datagram (then its lockstep step, when a command completed one) and the service's
GcsLink._on_datagram (then every queued message through _handle, as poll does), each unsigned and signed.
The datagrams come from tests/fuzz_frames.py: valid frames of every message the side accepts — signed
with the key, another key or not at all, or replayed — then damaged, or random bytes. Over UDP, a short
smoke at a signed sim-vehicle process.

Asserted for every datagram: no exception; it is counted once (rx_datagrams); every message parsed from
it ends in exactly one outcome counter, and a non-empty datagram in at least one (an intact framing: one
per frame); on a signed receiver no frame that is not signed with the key passes, every intact one that
is passes, and an intact replay is counted as replayed; nothing reaches the laws but finite, in-range
values (the vehicle's applied command in [0, 1]; the service's accepted sample finite, angles and motors
in the contract's ranges, dt within [dt_min_s, dt_max_s]).
"""
from __future__ import annotations

import collections
import json
import logging
import math
import random
import socket
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from fuzz_frames import (BATCHES, KEY, VEHICLE_KINDS, VEHICLE_SRCS, VEHICLE_TIME_MODES, Sender, random_recipe,
                         service_frames, service_recipes, vehicle_frames, vehicle_recipes)
from gcs_estimator.config.service import LinkConfig
from gcs_estimator.link import telemetry as tm
from gcs_estimator.link.mavlink import GcsLink
from simlab.processes import REPO_ROOT, free_udp_port, start_sim_vehicle, stop_process
from sim_vehicle.config import load_vehicle_config
from mavsign.signing import Signing
from sim_vehicle.link.mavlink import LinkCounters, VehicleLink
from sim_vehicle.scenario import Scenario
from sim_vehicle.world import World

MIN_FRAMES = {"vehicle": 34_000, "service": 50_000}   # per target: 3 vehicle / 2 service ones, >= 10^5 a side
EXAMPLES = 150                      # hypothesis examples per target ...
DATAGRAMS = 200                     # ... of this many datagrams each
CFG = load_vehicle_config(REPO_ROOT / "configs" / "vehicle.toml")
LINK_CFG = LinkConfig(connect="udpin:127.0.0.1:0")
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
_V_SIGNING = ("unsigned", "bad_signature", "replayed", "bad_data")
_G_OUTCOMES = ("rx_bad", "rx_foreign", "rx_other_component", "rx_messages", "rx_unsigned", "rx_bad_signature",
               "rx_replayed", "rx_signed")
pytestmark = pytest.mark.timeout(300)

_quiet = logging.getLogger("fuzz.vehicle")
_quiet.propagate = False
_quiet.addHandler(logging.NullHandler())


class _Endpoint:
    """UdpEndpoint's sending side without a socket (the vehicle's replies are signed, then dropped)."""
    sign = None

    def send(self, data) -> None:
        if self.sign is not None:
            self.sign(data)

    def authentic(self) -> None:        # a signed link heard an authentic datagram (a udpin peer to learn)
        pass


class _Truth:
    def row(self, *_a) -> None:
        pass

    def flush(self) -> None:
        pass


def _passed(r, mode: str, whole: bool, n: int, passed: int) -> None:
    """On a signed receiver: only frames signed with the key pass, all of them when intact."""
    if mode != "key":
        assert passed == 0, (mode, r)
    elif whole:
        assert passed == n, r
    elif r.exact:
        assert passed == n - 1, r          # the damaged frame fails, the others of its datagram pass
    else:
        assert passed <= n, r


# --- the vehicle ------------------------------------------------------------------------------------------
def _vehicle_datagrams(link: VehicleLink, sender: Sender, recipes, rng: random.Random, stats) -> None:
    c = link.counters
    signed = link.signing is not None
    for r in recipes:
        frames = vehicle_frames(sender, r, link.world.time_usec, link._prev_time_usec, rng)
        data, n, whole, mode = sender.datagram(r, frames, rng)
        before = c.as_dict()
        link._handle_datagram(data)
        if link._go:                        # lockstep: the command for the pending step came
            link._go = False
            link._advance()
        d = {k: v - before[k] for k, v in c.as_dict().items()}
        outcomes = sum(d[k] for k in LinkCounters.OUTCOMES)
        assert d["rx_datagrams"] == 1
        assert outcomes == d["rx_messages"], (d, r)
        if data:
            assert d["rx_messages"] + d["truncated"] >= 1, (data, r)
        if r.exact:
            assert d["rx_messages"] == n and d["truncated"] == 0, (d, r)
        if signed:
            _passed(r, mode, whole, n, outcomes - sum(d[k] for k in _V_SIGNING))
            if mode == "replay" and whole:
                assert d["replayed"] == n
        u = link.cmd_frac
        assert all(0.0 <= x <= 1.0 for x in u), u            # what the physics gets: finite, clamped
        stats["frames"] += n
        stats["datagrams"] += 1
        for k, v in d.items():
            stats[k] += v
    assert math.isfinite(sum(link.world.state_list))


@pytest.mark.parametrize("signed, lockstep", [(False, True), (True, True), (True, False)],
                         ids=["unsigned-lockstep", "signed-lockstep", "signed-realtime"])
def test_vehicle_receive_path_survives_hostile_frames(signed, lockstep):
    stats: collections.Counter = collections.Counter()

    @FUZZ
    @given(BATCHES)
    def run(batch):
        link = VehicleLink(World(CFG, Scenario.calm(), 0), _Endpoint(), _Truth(), _quiet, lockstep=lockstep,
                           duration_s=None, command_timeout_s=0.5, signing=Signing(KEY) if signed else None)
        rng = random.Random(batch.seed)
        _vehicle_datagrams(link, Sender(), vehicle_recipes(rng, batch, DATAGRAMS), rng, stats)

    t0 = time.perf_counter()
    run()
    wall = time.perf_counter() - t0
    print(f"\nvehicle ({'signed' if signed else 'unsigned'}, {'lockstep' if lockstep else 'realtime'}): "
          f"{stats['frames']} frames in {stats['datagrams']} datagrams, {wall:.1f} s; "
          + ", ".join(f"{k} {stats[k]}" for k in LinkCounters.OUTCOMES + ("truncated",) if stats[k]))
    assert stats["frames"] >= MIN_FRAMES["vehicle"]
    assert stats["actuator_accepted"] > 300 and stats["bad_data"] > 1000 and stats["truncated"] > 1000
    if signed:
        assert min(stats["unsigned"], stats["bad_signature"], stats["replayed"]) > 1000
        assert stats["commands_accepted"] > 100


# --- the service ------------------------------------------------------------------------------------------
def _check_sample(s: np.ndarray, cfg: LinkConfig) -> None:
    assert np.isfinite(s).all(), s
    r, p, y = s[tm.RPY_RAD]
    assert abs(r) <= math.pi + tm.ANGLE_MARGIN_RAD and abs(y) <= math.pi + tm.ANGLE_MARGIN_RAD
    assert abs(p) <= math.pi / 2 + tm.ANGLE_MARGIN_RAD
    assert ((s[tm.MOTOR_FRAC] >= 0.0) & (s[tm.MOTOR_FRAC] <= 1.0)).all()
    if s[tm.RESTART] == 0.0:
        assert cfg.dt_min_s - 1e-12 <= s[tm.DT_S] <= cfg.dt_max_s + 1e-12


def _service_datagrams(link: GcsLink, addr, sender: Sender, recipes, rng: random.Random, stats) -> None:
    c, asm = link.counts, link.assembler
    signed = link.signing is not None
    for r in recipes:
        frames = service_frames(sender, r, max(asm.last_imu_time_usec, 0), rng)
        data, n, whole, mode = sender.datagram(r, frames, rng)
        before = {k: c[k] for k in _G_OUTCOMES + ("rx_datagrams",)}
        steps_before = sum(asm.counts.values())
        link._on_datagram(data, addr, None)
        ends = 0
        while link._pending:
            res = link._handle(link._pending.popleft())
            if res == tm.ACCEPTED:
                _check_sample(link.sample, link.cfg)
            ends += res != tm.NOT_A_STEP
        d = {k: c[k] - v for k, v in before.items()}
        outcomes = sum(d[k] for k in _G_OUTCOMES)
        assert d["rx_datagrams"] == 1
        assert sum(asm.counts.values()) - steps_before == ends       # every step ended in one count
        if data:
            assert outcomes >= 1, (data, r)
        if r.exact:
            assert outcomes == n, (d, r)
        passed = d["rx_messages"] + d["rx_foreign"] + d["rx_other_component"]
        if signed:
            _passed(r, mode, whole, n, passed)
            if mode == "replay" and whole:
                assert d["rx_replayed"] == n
        elif mode != "none" and whole:
            assert passed == 0 and d["rx_signed"] == n               # no key: signed frames never used
        stats["frames"] += n
        stats["datagrams"] += 1
        stats["steps_ended"] += ends
        for k, v in d.items():
            stats[k] += v
    for k, v in asm.counts.items():
        stats[f"step_{k}"] += v


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")   # numpy: inf - inf in a sum
@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_service_receive_path_survives_hostile_frames(signed):
    stats: collections.Counter = collections.Counter()
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)      # where the link's heartbeats go
    sink.bind(("127.0.0.1", 0))

    @FUZZ
    @given(BATCHES)
    def run(batch):
        link = GcsLink(LINK_CFG, signing=Signing(KEY) if signed else None)
        rng = random.Random(batch.seed)
        try:
            _service_datagrams(link, sink.getsockname(), Sender(), service_recipes(rng, batch, DATAGRAMS), rng, stats)
        finally:
            link.close(disarm=False)

    t0 = time.perf_counter()
    try:
        run()
    finally:
        sink.close()
    wall = time.perf_counter() - t0
    print(f"\nservice ({'signed' if signed else 'unsigned'}): {stats['frames']} frames in {stats['datagrams']} "
          f"datagrams, {wall:.1f} s; " + ", ".join(f"{k} {v}" for k, v in sorted(stats.items()) if v))
    assert stats["frames"] >= MIN_FRAMES["service"]
    # (1, 2) of SERVICE_SRCS is another component of the vehicle's system: its frames are rx_other_component,
    # never steps (measured: 278-342 steps accepted over runs, where 300 was the floor while they counted)
    assert stats["step_accepted"] > 250 and stats["step_out_of_range"] > 30 and stats["step_non_finite"] > 30
    assert stats["rx_other_component"] > 100
    assert stats["rx_bad"] > 1000
    if signed:
        assert min(stats["rx_unsigned"], stats["rx_bad_signature"], stats["rx_replayed"]) > 1000
    else:
        assert stats["rx_signed"] > 1000


# --- over UDP: a short smoke at a signed sim-vehicle ------------------------------------------------------
def test_udp_smoke_signed_vehicle(tmp_path):
    """GIVEN a lockstep sim-vehicle with --signing-key WHEN 3000 hostile datagrams (the fuzz recipes, unsigned or
    signed with another key) reach its socket, paced so the kernel drops none, then a ground station with the
    key arms it and flies 50 steps THEN it answers as if nothing had happened, exits 0, accepted only the
    ground station's commands, and its counters hold every datagram and every message once."""
    from test_signing_link import SignedGcs            # the raw-socket ground station

    key_file = tmp_path / "keys" / "k"
    key_file.parent.mkdir()
    key_file.write_text("fuzz passphrase\n")
    port = free_udp_port()
    sim = start_sim_vehicle(REPO_ROOT / "configs" / "vehicle.toml", port=port, lockstep=True,
                            log_dir=tmp_path / "vehicle", extra_args=("--signing-key", str(key_file)))
    gcs = SignedGcs(port, KEY)
    rng = random.Random(5)
    sender = Sender()
    sent = legit = 0
    try:
        t = gcs.wait_step_after(-1, 15.0)
        for k in range(30):
            for _ in range(100):
                r = random_recipe(rng, VEHICLE_KINDS, VEHICLE_SRCS, 4, VEHICLE_TIME_MODES, ("none", "other"))
                data, _, _, _ = sender.datagram(r, vehicle_frames(sender, r, t, t - 4000, rng), rng)
                gcs.send(data)
                sent += 1
            gcs.poll(0.02)                                  # paced: the vehicle reads as fast as it can
        gcs.send(gcs.signed(gcs.arm_msg(True)))
        legit += 1
        for _ in range(50):
            t = gcs.last_imu
            gcs.send(gcs.signed(gcs.actuator_msg(t, 0.3)))
            legit += 1
            t = gcs.wait_step_after(t)
    finally:
        gcs.close()
        code = stop_process(sim)
    assert code == 0
    c = json.loads((tmp_path / "vehicle" / "truth.json").read_text())["run"]["link_counters"]
    print(f"\nUDP smoke: {sent} hostile + {legit} signed datagrams; vehicle counted {c['rx_datagrams']}; "
          + ", ".join(f"{k} {c[k]}" for k in LinkCounters.OUTCOMES + ("truncated",) if c[k]))
    assert c["rx_datagrams"] == sent + legit
    assert sum(c[k] for k in LinkCounters.OUTCOMES) == c["rx_messages"]
    assert c["commands_accepted"] == 1 and c["actuator_accepted"] == 50
