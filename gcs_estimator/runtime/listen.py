"""``gcs-estimator listen --connect URL --airframe FILE --out DIR``: identify whatever flies, from the telemetry
it streams, without commanding it (docs/listen.md).

    Listener (socket, every system id) ──items──► VehicleSession per vehicle (listen_vehicle.py):
        TopicDecoder → LiveIdentifier (chunks folded as they complete) ; StreamRequests (rates asked for)
    every second (wall): a progress line per vehicle, NAMED_VALUE_FLOAT estimates to it (NaN = not valid),
    a row of live_estimates.csv
    the end (SIGINT / SIGTERM, --duration-s of vehicle time, every vehicle's link lost): each vehicle's
    outputs, then the listener closed (DIR/telemetry.tlog holds everything heard and sent)

One vehicle: its outputs in DIR; several: DIR/sysid-N/ each (and DIR/run.log for the session).
``--excite AXIS`` (excite.py) is the only way listen ever commands a vehicle.

Signed (``--signing-key FILE``, else the service config's ``[link] signing_key_file``): the listener signs
what it sends and uses only telemetry signed with the key. A vehicle whose signing does not match (its
telemetry unsigned, signed with another key, or signed while we have no key) ends the session at once with
one line while no vehicle has been heard; later, a second vehicle's mismatch is said once, its telemetry
dropped and counted.
"""

from __future__ import annotations

import signal
import sys
import threading
import traceback
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from gcs_estimator.config.airframe import load_airframe
from gcs_estimator.config.service import ConfigError
from gcs_estimator.link.link_signing import signing_from_file
from gcs_estimator.link.listen_topics import IMU_KINDS
from gcs_estimator.link.listener import Listener
from gcs_estimator.runtime.listen_vehicle import VehicleSession

EXIT_OK, EXIT_FAILED = 0, 1


@dataclass
class ListenOptions:
    connect: str
    airframe: str
    out_dir: str
    duration_s: float | None = None        # s of vehicle time after the first vehicle was heard
    excite: str | None = None              # roll | pitch | yaw (excite.py)
    dashboard: str = "off"
    imu_rate_hz: float = 250.0             # asked for the IMU and the outputs
    link_lost_timeout_s: float = 3.0       # s (wall) of silence = that vehicle's link is lost
    connect_timeout_s: float = 30.0        # s (wall) without any vehicle: give up (exit 1)
    progress_period_s: float = 1.0         # s (wall) between progress lines / published estimates
    quiet: bool = False
    signing_key_file: str | None = None    # MAVLink 2 signing (link_signing.py); None = unsigned
    signing_label: str = "--signing-key"   # where the key file was named (for its one-line errors)


@dataclass
class ListenSummary:
    status: str                    # stopped | error
    reason: str
    vehicles: dict = field(default_factory=dict)    # sysid → IdentificationResult
    folders: dict = field(default_factory=dict)     # sysid → Path
    counts: dict = field(default_factory=dict)


class Listen:
    def __init__(self, opts: ListenOptions, progress: TextIO | None = sys.stdout,
                 install_signal_handlers: bool = True) -> None:
        self.opts = opts
        self.af = load_airframe(opts.airframe)
        self.out = Path(opts.out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.progress = None if opts.quiet else progress
        self.install_signal_handlers = install_signal_handlers
        self.stop_requested: str | None = None
        self.sessions: dict[int, VehicleSession] = {}
        self.log: list[str] = []
        self._loop_times: list[float] = []
        self._mismatch_said: set[int] = set()
        signing = signing_from_file(opts.signing_key_file, opts.signing_label)
        try:
            self.listener = Listener(opts.connect, tlog_path=self.out / "telemetry.tlog", signing=signing)
        except OSError as exc:
            raise ConfigError(f"--connect {opts.connect!r}: {exc.strerror or exc}") from None
        except ValueError as exc:
            raise ConfigError(f"--connect: {exc}") from None
        self.exciter = None
        if opts.excite is not None:
            from gcs_estimator.runtime.excite import Exciter
            self.exciter = Exciter(opts.excite, self.listener, self.say)
        self.dash = None
        if opts.dashboard != "off":
            from gcs_estimator.outputs.listen_dashboard import open_listen_dashboard
            self.dash = open_listen_dashboard(self.out, opts.dashboard, self.say)

    @property
    def local_address(self) -> tuple[str, int]:
        return self.listener.local_address

    def request_stop(self, reason: str = "interrupted") -> None:
        self.stop_requested = reason

    def say(self, text: str) -> None:
        self.log.append(text)
        dash = getattr(self, "dash", None)
        if dash is not None:
            dash.log_event(text)
        if self.progress is not None:
            print(text, file=self.progress, flush=True)

    # ------------------------------------------------------------------------------------------
    def run(self) -> ListenSummary:
        old = {}
        if self.install_signal_handlers and threading.current_thread() is threading.main_thread():
            def handler(signum, _frame):
                self.request_stop(f"interrupted by {signal.Signals(signum).name}")
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, handler)
        try:
            status, reason = "error", "not started"
            try:
                status, reason = self._loop()
            except Exception as exc:   # noqa: BLE001 — keep the outputs, say what broke
                status, reason = "error", f"{type(exc).__name__}: {exc}"
                self.log.extend(traceback.format_exc().rstrip().splitlines())
            return self._finish(status, reason)
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)

    def _loop(self) -> tuple[str, str]:
        o, lst = self.opts, self.listener
        h, p = lst.local_address
        self.say(f"listen: {o.connect} (bound {h}:{p}), airframe {o.airframe}, output in {self.out}"
                 + (f", exciting {o.excite}" if o.excite else ", passive (never commands the vehicle)")
                 + (", MAVLink 2 signing on" if lst.signing is not None else ""))
        clock = lst.clock
        start = clock()
        next_progress = start + o.progress_period_s
        while True:
            if self.stop_requested:
                return "stopped", self.stop_requested
            items = lst.poll(0.05)
            now = clock()
            for it in items:
                s = self.sessions.get(it.sysid)
                if s is None:
                    s = self._maybe_new(it)
                    if s is None:
                        continue
                s.on_item(it)
                if self.exciter is not None:
                    self.exciter.on_item(s, it)
            for s in self.sessions.values():
                s.tick(now)
                if self.exciter is not None:
                    self.exciter.tick(s, now)
            if now >= next_progress:
                next_progress = max(next_progress + o.progress_period_s, now)
                self._progress()
            why = self._stop_rule(now, start)
            self._loop_times.append(clock() - now)          # the work of one turn (not the wait)
            if why:
                return "stopped", why

    def _maybe_new(self, it) -> VehicleSession | None:
        sysm = self.listener.systems[it.sysid]
        if not (sysm.is_vehicle or it.msg_id in IMU_KINDS):
            return None
        s = VehicleSession(sysm, self.af, self.listener.mav, self.listener.send, self.say, self.opts.imu_rate_hz,
                           clock=self.listener.clock)
        self.sessions[it.sysid] = s
        s.say(f"heard system {it.sysid} from {sysm.address[0]}:{sysm.address[1]}")
        return s

    def _stop_rule(self, now: float, start: float) -> str:
        o = self.opts
        mismatch = self.listener.signing_mismatch
        if mismatch is not None and mismatch[1] not in self.sessions and mismatch[1] not in self._mismatch_said:
            line, sysid = mismatch
            if not self.sessions:           # nothing authentic heard yet: refuse at once
                return f"error: SigningError: {line} (system {sysid})"
            self._mismatch_said.add(sysid)
            self.say(f"[sys {sysid}] {line}: its telemetry is dropped")
        if not self.sessions:
            if now - start > o.connect_timeout_s:
                return f"error: no vehicle heard within {o.connect_timeout_s:g} s"
            return ""
        for s in self.sessions.values():
            silent = self.listener.seconds_since_rx(s.sysid)
            if not s.lost and silent > o.link_lost_timeout_s:
                s.lost = True
                s.stop_reason = f"link lost: nothing heard for {silent:.1f} s"
                s.say(s.stop_reason)
            elif s.lost and silent < o.link_lost_timeout_s:
                s.lost, s.stop_reason = False, ""
                s.say("heard again")
        if all(s.lost for s in self.sessions.values()):
            return "link lost (every vehicle)"
        if o.duration_s is not None:
            longest = max(s.elapsed_s for s in self.sessions.values())
            if longest >= o.duration_s:
                return f"--duration-s {o.duration_s:g} s of vehicle time"
        return ""

    def _progress(self) -> None:
        for s in self.sessions.values():
            res = s.result()
            s.record(res)
            if self.progress is not None:
                print(s.progress_line(res), file=self.progress, flush=True)
            if not s.lost:
                self._publish(s, res)
            if self.dash is not None:
                self.dash.log_estimates(s.sysid, s.vehicle_time_s, res)

    def _publish(self, s: VehicleSession, res) -> None:
        mav = self.listener.mav
        t_ms = int((self.listener.clock() - s.wall_start) * 1000) & 0xFFFFFFFF
        for name, value in s.named_values(res).items():
            self.listener.send(s.sysid, mav.named_value_float_encode(t_ms, name.encode("ascii"), value))

    # ------------------------------------------------------------------------------------------
    def _finish(self, status: str, reason: str) -> ListenSummary:
        if reason.startswith("error: "):
            status, reason = "error", reason[len("error: "):]
        self.say(f"listen: {status}: {reason}")
        if self._loop_times:
            lt = np.array(self._loop_times) * 1e3
            self.say(f"listen: {lt.size} loop turns, work per turn p50 {np.percentile(lt, 50):.2f} ms, "
                     f"p99 {np.percentile(lt, 99):.1f} ms, max {lt.max():.1f} ms")
        summary = ListenSummary(status, reason)
        several = len(self.sessions) > 1
        for sysid, s in sorted(self.sessions.items()):
            s.stop_reason = s.stop_reason or reason
            folder = self.out / f"sysid-{sysid}" if several else self.out
            try:
                res = s.finalize(folder, {"command": "listen", "connect": self.opts.connect,
                                          "airframe": self.opts.airframe, "excite": self.opts.excite},
                                 None if several else self.log)
            except Exception as exc:   # noqa: BLE001 — one vehicle's failure must not lose the others'
                self.say(f"[sys {sysid}] writing the outputs failed: {type(exc).__name__}: {exc}")
                continue
            try:
                self._publish(s, res)
            except OSError:
                pass
            summary.vehicles[sysid], summary.folders[sysid] = res, folder
            self.say(f"[sys {sysid}] outputs in {folder}")
        if self.exciter is not None:
            self.exciter.close()
        summary.counts = dict(self.listener.counts)
        self.listener.close()
        if self.dash is not None:
            self.dash.close()
        if several or not self.sessions:
            (self.out / "run.log").write_text("\n".join(self.log) + "\n", encoding="utf-8")
        return summary


def main_listen(args) -> int:
    opts = ListenOptions(connect=args.connect, airframe=args.airframe, out_dir=args.out, duration_s=args.duration_s,
                         excite=args.excite, dashboard=args.dashboard, quiet=args.quiet,
                         link_lost_timeout_s=args.link_lost_timeout_s, connect_timeout_s=args.connect_timeout_s,
                         imu_rate_hz=args.imu_rate_hz)
    opts.signing_key_file, opts.signing_label = _signing_key(args)
    summary = Listen(opts).run()
    return EXIT_OK if summary.status == "stopped" and summary.vehicles else EXIT_FAILED


def _signing_key(args) -> tuple[str | None, str]:
    """--signing-key FILE, else the service config's [link] signing_key_file (its only key listen reads)."""
    from gcs_estimator.config.load import DEFAULT_SERVICE
    from gcs_estimator.config.service import load_service_config, signing_key_choice
    if getattr(args, "signing_key", None) is not None:
        return args.signing_key, "--signing-key"
    return signing_key_choice(None, load_service_config(getattr(args, "service_config", None) or DEFAULT_SERVICE))
