"""COMMAND_LONG to the vehicle and its COMMAND_ACK: the blocking commands of GcsLink (arm, disarm, any command).

:class:`VehicleCommands` is part of :class:`gcs_estimator.link.mavlink.GcsLink` (a base class holding only
methods): it sends through the link's send path (signed on a signed link) and reads through its receive path,
so heartbeats, the lost-link check and the telemetry queue go on while it waits for an ACK.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

__all__ = ["LinkError", "CommandError", "mav_result_name", "VehicleCommands"]

VEHICLE_SYSTEM_ID = 1           # the contract's vehicle: system 1, component 1 (its autopilot)
VEHICLE_COMPONENT_ID = 1
_MSG_ID_COMMAND_ACK = 77


class LinkError(RuntimeError):
    """The link cannot do what was asked (closed, no vehicle address, no ACK)."""


class CommandError(LinkError):
    """A COMMAND_LONG was answered with a result other than MAV_RESULT_ACCEPTED, or not at all."""

    def __init__(self, message: str, result: int | None) -> None:
        super().__init__(message)
        self.result = result      # MAV_RESULT_* or None when no ACK came


def mav_result_name(result: int) -> str:
    """MAV_RESULT_DENIED for 2, the number itself for a value the dialect does not know."""
    e = mavlink2.enums["MAV_RESULT"].get(result)
    return e.name if e else str(result)


class VehicleCommands:
    """GcsLink's commands (it provides cfg, mav, _clock, _pending, _send, _receive, _housekeeping,
    _next_event)."""

    def command_long(self, command: int, params=(), timeout_s: float | None = None,
                     retries: int | None = None) -> int:
        """Send COMMAND_LONG to 1/1 and wait for its COMMAND_ACK; resend (confirmation + 1)
        after each timeout. Returns the MAV_RESULT; CommandError(result=None) if no ACK.
        Telemetry arriving meanwhile is queued for the next poll(), not lost."""
        timeout = self.cfg.ack_timeout_s if timeout_s is None else timeout_s
        tries = 1 + (self.cfg.command_retries if retries is None else retries)
        acks: list = []

        def sink(m):
            if type(m) is not tuple and m._header.msgId == _MSG_ID_COMMAND_ACK and m.command == command:
                acks.append(m)
            else:
                self._pending.append(m)

        for attempt in range(tries):
            self.send_command_long(command, params, attempt)
            deadline = self._clock() + timeout
            while True:
                now = self._clock()
                self._housekeeping(now)
                remaining = deadline - now
                if remaining <= 0.0:
                    break
                self._receive(min(remaining, self._next_event(now)), sink)
                if acks:
                    return int(acks[-1].result)
        raise CommandError(f"no COMMAND_ACK for command {command} after {tries} attempt(s) "
                           f"of {timeout:g} s", None)

    def send_command_long(self, command: int, params=(), confirmation: int = 0) -> None:
        """Send COMMAND_LONG to 1/1 without waiting; its COMMAND_ACK lands in ``acks[command]`` as the
        telemetry is polled (for a caller that keeps the loop running meanwhile)."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self._send(self.mav.command_long_encode(VEHICLE_SYSTEM_ID, VEHICLE_COMPONENT_ID,
                                                command, min(int(confirmation), 255), *p[:7]))

    def _arm_disarm(self, arm: bool, timeout_s, retries) -> None:
        result = self.command_long(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0,),
                                   timeout_s, retries)
        if result != mavlink2.MAV_RESULT_ACCEPTED:
            raise CommandError(f"{'arm' if arm else 'disarm'} refused: {mav_result_name(result)}", result)

    def arm(self, timeout_s: float | None = None, retries: int | None = None) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM param1 = 1; CommandError unless ACCEPTED."""
        self._arm_disarm(True, timeout_s, retries)

    def disarm(self, timeout_s: float | None = None, retries: int | None = None) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM param1 = 0; CommandError unless ACCEPTED."""
        self._arm_disarm(False, timeout_s, retries)
