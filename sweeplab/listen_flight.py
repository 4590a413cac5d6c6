"""One listen-mode flight in one process: the vehicle under its autopilot personality, a scripted pilot and
``gcs-estimator listen``'s per-vehicle pipeline, joined by direct calls instead of UDP.

- The vehicle: sim_vehicle/link/autopilot_link.py ``AutopilotLink`` around ``World``, unchanged, free-running
  (``speedup`` 0: no pacing), its UDP endpoint replaced by :class:`_Bus`. Every datagram it sends goes to
  the listener; every frame the pilot or the listener sends is queued for its next loop.
- The listener: listen's own ``Listener`` (the same decoding, systems, sequence-loss counting) fed the
  vehicle's datagrams directly (its socket, bound on loopback, is never read; what it sends is queued to
  the vehicle), and one ``VehicleSession`` (stream requests, TopicDecoder, LiveIdentifier) on the
  vehicle's clock. Its heartbeats (1 Hz, MAV_TYPE_ONBOARD_CONTROLLER) are left out: the vehicle only
  counts them.
- The pilot (:class:`ScriptedPilot`): simlab/pilot.py's flight as a state machine stepped once per vehicle
  loop — GCS heartbeats every 0.2 s, (ArduPilot: GUIDED), arm, take off to 5 m, then per axis (SID_AXIS 7,
  8, 9: roll, pitch, yaw rate) the SID_* parameters by PARAM_SET, the SystemID mode until "SystemID
  Finished", LOITER; then 1 s of hover and the flight ends.

Everything runs on vehicle time, so a flight is deterministic for a seed. The live estimates are sampled
once a second of vehicle time (listen's live_estimates.csv period) for the time to 2 %.
"""
from __future__ import annotations

import collections
import gc
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from gcs_estimator.identification.results import IdentificationResult
from gcs_estimator.link.listen_topics import IMU_KINDS
from gcs_estimator.link.listener import Listener
from gcs_estimator.runtime.listen_vehicle import VehicleSession
from sim_vehicle.link.autopilot_link import AutopilotLink
from sim_vehicle.scenario import Scenario
from sim_vehicle.world import World
from simlab.pilot import AP_GUIDED, AP_LOITER, AP_SYSTEMID, PX4_LOITER, PX4_SYSID, SID, M
from sweeplab.listen_setup import TAKEOFF_M, ListenSetup

SAMPLE_EVERY_S = 1.0          # live estimates sampled this often (vehicle s)
HB_PERIOD_S = 0.2             # the pilot's GCS heartbeats
WALL_CHECK_STEPS = 256
STREAMS_TIMEOUT_S = 10.0
LIVE_FIGURES = ("ixx", "iyy", "izz", "mass", "tau")


class FlightTimeout(RuntimeError):
    """The flight took longer than its wall-clock budget."""


class _NullTruth:
    def row(self, *args) -> None:
        pass

    def flush(self) -> None:
        pass


class _Bus:
    """The vehicle's endpoint: ``send`` hands a datagram to the listener; ``recv_nowait`` pops what the pilot
    and the listener queued, after stepping them once per vehicle loop (``on_loop``)."""

    def __init__(self) -> None:
        self.inbox: collections.deque = collections.deque()
        self.on_datagram = lambda data: None
        self.on_loop = lambda: None
        self.world: World | None = None
        self._k = -1

    def set_nonblocking(self) -> None:
        pass

    def send(self, data: bytes) -> None:
        self.on_datagram(bytes(data))

    def recv_nowait(self):
        k = self.world.k
        if k != self._k:
            self._k = k
            self.on_loop()
        return self.inbox.popleft() if self.inbox else None

    def close(self) -> None:
        pass


class _DirectListener(Listener):
    """listen's Listener with its sends queued to the vehicle instead of a socket."""

    def attach(self, bus: _Bus) -> None:
        self._bus = bus

    def _send_to(self, buf: bytes, addr) -> None:
        self._bus.inbox.append(bytes(buf))
        self.counts["tx_messages"] += 1


def _wait(pred, timeout_s: float, what: str, clock):
    """A generator that yields until ``pred()`` (raises past ``timeout_s`` of vehicle time)."""
    end = clock() + timeout_s
    while not pred():
        if clock() > end:
            raise RuntimeError(f"pilot: no {what} within {timeout_s:g} s (vehicle t = {clock():.1f} s)")
        yield


class ScriptedPilot:
    """simlab/pilot.py's take-off and chirps, stepped once per vehicle loop (module docstring)."""

    def __init__(self, setup: ListenSetup, bus: _Bus, clock, ready) -> None:
        self.setup, self.bus, self.clock, self.ready = setup, bus, clock, ready
        self.mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self.acks: dict[int, int] = {}
        self.params_seen: set[str] = set()
        self.z = 0.0
        self.sysid_finished = False
        self.t_excite = math.nan
        self.done = False
        self._next_hb = 0.0
        self._script = self._run()

    def on_item(self, it) -> None:
        mid = it.msg_id
        if mid == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            self.z = float(it.values[1])
        elif mid == M.MAVLINK_MSG_ID_COMMAND_ACK and it.msg.target_component in (0, 190):
            self.acks[it.msg.command] = int(it.msg.result)
        elif mid == M.MAVLINK_MSG_ID_PARAM_VALUE:
            pid = it.msg.param_id
            self.params_seen.add(pid.decode() if isinstance(pid, bytes) else pid)
        elif mid == M.MAVLINK_MSG_ID_STATUSTEXT:
            text = it.msg.text
            self.sysid_finished |= "SystemID Finished" in (text.decode(errors="replace")
                                                           if isinstance(text, bytes) else text)

    def step(self) -> None:
        now = self.clock()
        if now >= self._next_hb:
            self._next_hb = now + HB_PERIOD_S
            self._send(self.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE))
        if not self.done:
            try:
                next(self._script)
            except StopIteration:
                self.done = True

    def _send(self, msg) -> None:
        self.bus.inbox.append(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) & 0xFF

    def _command(self, cmd: int, *params: float):
        p = list(params) + [0.0] * (7 - len(params))
        self.acks.pop(cmd, None)
        self._send(self.mav.command_long_encode(1, 1, cmd, 0, *p))
        yield from _wait(lambda: cmd in self.acks, 10.0, f"COMMAND_ACK of {cmd}", self.clock)
        if self.acks[cmd] != M.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"pilot: command {cmd} refused (result {self.acks[cmd]}) at t = {self.clock():.1f} s")

    def _mode(self, px4: tuple[int, int], ardupilot: int):
        flag = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        args = px4 if self.setup.kind == "px4" else (ardupilot,)
        yield from self._command(M.MAV_CMD_DO_SET_MODE, flag, *args)

    def _run(self):
        s, clock = self.setup, self.clock
        yield from _wait(self.ready, STREAMS_TIMEOUT_S, "answer to listen's stream requests", clock)
        if s.kind == "ardupilot":                       # ArduCopter takes off in GUIDED only
            yield from self._mode((0, 0), AP_GUIDED)
        yield from self._command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        yield from self._command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, TAKEOFF_M)
        yield from _wait(lambda: self.z < -0.9 * TAKEOFF_M, 60.0, "take-off", clock)
        self.t_excite = clock()
        for axis in (7, 8, 9):
            sid = {**SID, "SID_AXIS": axis, "SID_MAGNITUDE": s.magnitude_deg_s, "SID_T_REC": s.chirp_s}
            for k, v in sid.items():
                self.params_seen.discard(k)
                self._send(self.mav.param_set_encode(1, 1, k.encode(), float(v), M.MAV_PARAM_TYPE_REAL32))
                yield from _wait(lambda k=k: k in self.params_seen, 10.0, f"PARAM_VALUE {k}", clock)
            self.sysid_finished = False
            yield from self._mode(PX4_SYSID, AP_SYSTEMID)
            yield from _wait(lambda: self.sysid_finished, 2 * s.chirp_s + 30.0, "\"SystemID Finished\"", clock)
            yield from self._mode(PX4_LOITER, AP_LOITER)
        t_end = clock() + 1.0
        yield from _wait(lambda: clock() >= t_end, 2.0, "hover", clock)


@dataclass
class ListenResult:
    status: str
    reason: str
    result: IdentificationResult | None
    live: dict                      # "t_s" and LIVE_FIGURES → (n,) arrays (NaN where not valid)
    t_excite_s: float               # vehicle time of the first chirp's start
    sim_time_s: float
    wall_time_s: float
    counts: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.nan


def _live_row(t: float, res: IdentificationResult) -> list[float]:
    figs = (*res.inertia_kg_m2, res.mass_kg, res.motor_time_constant_s)
    return [t] + [float(e.value) if e.valid and math.isfinite(e.value) else math.nan for e in figs]


class _Flight:
    def __init__(self, setup: ListenSetup, max_wall_s: float) -> None:
        self.setup, self.max_wall_s = setup, float(max_wall_s)
        self.bus = _Bus()
        self.world = World(setup.vehicle, Scenario.calm(), setup.vehicle.sim.seed)
        self.bus.world = self.world
        log = logging.getLogger("sweeplab.listen_vehicle")
        log.propagate = False
        if not log.handlers:
            log.addHandler(logging.NullHandler())
        self.link = AutopilotLink(self.world, self.bus, _NullTruth(), log, setup.vehicle.autopilot,
                                  duration_s=None, speedup=0.0)
        self.clock = lambda: self.world.t_s
        self.ear = _DirectListener("udpin:127.0.0.1:0", tlog_path=None, clock=self.clock)
        self.ear.attach(self.bus)
        self.session: VehicleSession | None = None
        self.pilot = ScriptedPilot(setup, self.bus, self.clock, self._streams_ready)
        self.live: list[list[float]] = []
        self._next_sample = 0.0
        self.bus.on_datagram = self._on_datagram
        self.bus.on_loop = self._on_loop
        self._wall0 = time.perf_counter()
        self._wall_next = WALL_CHECK_STEPS

    def _streams_ready(self) -> bool:
        s = self.session
        return s is not None and s.requests is not None and s.requests.finished

    def _on_datagram(self, data: bytes) -> None:
        items: list = []
        self.ear._datagram(data, ("127.0.0.1", 0), items)
        for it in items:
            s = self.session
            if s is None:
                sysm = self.ear.systems[it.sysid]
                if not (sysm.is_vehicle or it.msg_id in IMU_KINDS):
                    continue
                s = self.session = VehicleSession(sysm, self.setup.airframe, self.ear.mav, self.ear.send,
                                                  lambda line: None, self.setup.imu_rate_hz, clock=self.clock)
            s.on_item(it)
            self.pilot.on_item(it)

    def _on_loop(self) -> None:
        now = self.clock()
        if self.session is not None:
            self.session.tick(now)
            if now >= self._next_sample and math.isfinite(self.pilot.t_excite):
                self._next_sample = now + SAMPLE_EVERY_S
                self.live.append(_live_row(now, self.session.result()))
        self.pilot.step()
        if self.pilot.done:
            self.link.request_stop("pilot_done")
        if self.world.k >= self._wall_next:
            self._wall_next = self.world.k + WALL_CHECK_STEPS
            if time.perf_counter() - self._wall0 > self.max_wall_s:
                raise FlightTimeout(f"flight exceeded max_wall_s = {self.max_wall_s:g} s at vehicle time {now:.1f} s")

    def fly(self) -> ListenResult:
        t0 = time.perf_counter()
        try:
            self.link.run()
        finally:
            gc.unfreeze()
            self.ear.close()
        wall = time.perf_counter() - t0
        s = self.session
        res = None
        if s is not None:
            s.ident.voltage_source = s.decoder.voltage_source
            s.ident.finish()
            res = s.ident.result()
            self.live.append(_live_row(self.clock(), res))
        arr = np.array(self.live, dtype=float).reshape(-1, 1 + len(LIVE_FIGURES))
        live = {"t_s": arr[:, 0], **{k: arr[:, i + 1] for i, k in enumerate(LIVE_FIGURES)}}
        ok = self.pilot.done and res is not None
        counts = {"vehicle": self.link.counters.as_dict(), "listener": dict(self.ear.counts),
                  "messages_lost": s.system.lost if s is not None else None}
        return ListenResult("completed" if ok else "error", "chirps flown" if ok else
                            f"vehicle stopped ({self.link.stop_reason}) before the pilot was done", res, live,
                            self.pilot.t_excite, self.world.t_s, wall, counts)


def fly_listen(setup: ListenSetup, *, max_wall_s: float = math.inf) -> ListenResult:
    """Fly ``setup`` in this process (module docstring)."""
    return _Flight(setup, max_wall_s).fly()
