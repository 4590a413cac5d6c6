"""A pilot for the autopilot personalities: a small pymavlink ground station that takes off and flies the
SystemID chirp on an axis by PARAM_SET and mode changes, while ``gcs-estimator listen`` only listens on
another output of a fan-out (simlab/fanout.py). For the listen tests and bench/bench_listen.py.

    with flight(log_dir, "configs/vehicles/paper_px4.toml", listen_port, speedup=4) as f:
        f.pilot.take_off(5.0)
        f.pilot.chirp(axis=7, magnitude=40.0, seconds=12.0)     # SID_AXIS 7: roll rate

Every message received is kept in ``msgs`` with ``vt``: the vehicle time (s) of the latest stamped message
received with or before it. Heartbeats go out every 0.2 s of wall time while receiving.

``signing_key_file``: a signed flight — the vehicle gets ``--signing-key FILE`` and the pilot signs with the
same key (pymavlink's own MAVLink 2 signing: it signs what it sends and drops what does not verify).
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from mavsign.signing import read_key_file  # noqa: E402
from simlab.fanout import FanOut  # noqa: E402
from simlab.processes import free_udp_ports, start_sim_vehicle, stop_process  # noqa: E402

M = mavutil.mavlink
PX4_SYSID = (4, 11)      # AUTO / EXTERNAL1: the personality's SystemID mode
PX4_LOITER = (4, 3)
AP_GUIDED, AP_LOITER, AP_SYSTEMID = 4, 5, 25     # ArduCopter mode numbers
# the chirp's shape (ArduPilot's SID_* parameters); SID_AXIS, SID_MAGNITUDE, SID_T_REC per chirp
SID = {"SID_F_START_HZ": 0.5, "SID_F_STOP_HZ": 10.0, "SID_T_FADE_IN": 1.0, "SID_T_FADE_OUT": 1.0}


def _vehicle_time_s(m) -> float | None:
    if hasattr(m, "time_usec"):
        return m.time_usec * 1e-6
    if hasattr(m, "time_boot_ms"):
        return m.time_boot_ms * 1e-3
    return None


class Pilot:
    def __init__(self, port: int, target: int = 1, kind: str = "px4", key: bytes | None = None) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                               source_component=190, dialect="ardupilotmega")
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 * 1024 * 1024)
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.mav = self.conn.mav
        self.target, self.kind = target, kind
        self.msgs: list = []
        self.vt = 0.0
        self._hb_wall = 0.0

    def close(self) -> None:
        self.conn.close()

    # --- receiving -------------------------------------------------------------------------
    def _one(self, timeout_s: float) -> None:
        now = time.monotonic()
        if now - self._hb_wall >= 0.2:
            self._hb_wall = now
            self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        m = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if m is None or m.get_type() == "BAD_DATA":
            return
        t = _vehicle_time_s(m)
        if t is not None:
            self.vt = max(self.vt, t)
        m.vt = self.vt
        self.msgs.append(m)

    def pump(self, wall_s: float) -> None:
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            self._one(0.05)

    def hover(self, seconds: float, timeout_s: float = 120.0) -> None:
        """Receive until the vehicle's clock has advanced ``seconds``."""
        vt = self.vt + seconds
        end = time.monotonic() + timeout_s
        while self.vt < vt:
            assert time.monotonic() < end, f"vehicle time stuck at {self.vt:.3f} s"
            self._one(0.05)

    def wait(self, mtype: str, pred=lambda m: True, timeout_s: float = 10.0, since: int | None = None):
        i = len(self.msgs) if since is None else since
        end = time.monotonic() + timeout_s
        while True:
            while i < len(self.msgs):
                m = self.msgs[i]
                i += 1
                if m.get_type() == mtype and pred(m):
                    return m
            if time.monotonic() > end:
                raise AssertionError(f"no {mtype} matching within {timeout_s} s")
            self._one(0.05)

    def of_type(self, mtype: str) -> list:
        return [m for m in self.msgs if m.get_type() == mtype]

    # --- flying ----------------------------------------------------------------------------
    def command(self, cmd: int, *params: float, timeout_s: float = 10.0):
        p = list(params) + [0.0] * (7 - len(params))
        mark = len(self.msgs)
        self.mav.command_long_send(self.target, 1, cmd, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == cmd, timeout_s, since=mark)

    def param_set(self, name: str, value: float) -> None:
        mark = len(self.msgs)
        self.mav.param_set_send(self.target, 1, name.encode(), float(value), M.MAV_PARAM_TYPE_REAL32)
        self.wait("PARAM_VALUE", lambda m: m.param_id == name, 10.0, since=mark)

    def set_mode(self, px4: tuple[int, int], ardupilot: int):
        flag = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.kind == "px4":
            return self.command(M.MAV_CMD_DO_SET_MODE, flag, *px4)
        return self.command(M.MAV_CMD_DO_SET_MODE, flag, ardupilot)

    def take_off(self, altitude_m: float) -> None:
        self.wait("HEARTBEAT", timeout_s=20)
        if self.kind == "ardupilot":             # ArduCopter takes off in GUIDED only
            assert self.set_mode((0, 0), AP_GUIDED).result == M.MAV_RESULT_ACCEPTED
        assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        assert self.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m).result == M.MAV_RESULT_ACCEPTED
        self.wait("LOCAL_POSITION_NED", lambda m: m.z < -0.9 * altitude_m, timeout_s=60)

    def chirp(self, axis: int, magnitude: float, seconds: float, **sid) -> None:
        """One SystemID chirp: SID_* set, SYSID mode until "SystemID Finished", then LOITER."""
        for k, v in {**SID, **sid, "SID_AXIS": axis, "SID_MAGNITUDE": magnitude, "SID_T_REC": seconds}.items():
            self.param_set(k, v)
        assert self.set_mode(PX4_SYSID, AP_SYSTEMID).result == M.MAV_RESULT_ACCEPTED
        self.wait("STATUSTEXT", lambda m: "SystemID Finished" in m.text, timeout_s=seconds * 2 + 30)
        assert self.set_mode(PX4_LOITER, AP_LOITER).result == M.MAV_RESULT_ACCEPTED


class Flight:
    """A vehicle (sim-vehicle, its autopilot personality) behind a fan-out to its pilot and ``listen_port``."""

    def __init__(self, log_dir: Path, config, listen_port: int, speedup: float, sysid: int = 1,
                 seed: int | None = None, kind: str = "px4", signing_key_file: Path | None = None) -> None:
        vehicle_port, pilot_port = free_udp_ports(2)
        self.fan = FanOut(vehicle_port, [listen_port, pilot_port]).start()
        key = None if signing_key_file is None else read_key_file(signing_key_file)
        self.pilot = Pilot(pilot_port, target=sysid, kind=kind, key=key)
        args = ["--speedup", str(speedup), "--sysid", str(sysid)]
        if seed is not None:
            args += ["--seed", str(seed)]
        if signing_key_file is not None:
            args += ["--signing-key", str(signing_key_file)]
        self.sim = start_sim_vehicle(config, port=vehicle_port, lockstep=False, log_dir=log_dir, extra_args=args)

    def close(self) -> None:
        try:
            stop_process(self.sim)
        finally:
            self.pilot.close()
            self.fan.stop()


@contextlib.contextmanager
def flight(log_dir: Path, config, listen_port: int, speedup: float = 4.0, **kw):
    f = Flight(log_dir, config, listen_port, speedup, **kw)
    try:
        yield f
    finally:
        f.close()
