"""The vehicle's UDP endpoint: one socket, datagrams in and out, no MAVLink.

URLs (pymavlink-style):
- ``udpout:HOST:PORT`` (default ``udpout:127.0.0.1:14550``): send to HOST:PORT from an
  ephemeral local port; replies are received on the same socket, from anyone.
- ``udpin:HOST:PORT``: bind HOST:PORT and send to the last peer heard from (nothing
  is sent before a peer has spoken). On a signed link (``sign`` set) the peer is learned only
  from an authentic datagram: the link verifies each one and calls :meth:`UdpEndpoint.authentic`
  when it held a frame signed with the key, so a forged or replayed datagram cannot redirect the
  vehicle's telemetry.

The receive buffer is raised to 4 MiB (the contract's minimum; the default buffer drops
packets at a few kHz).
"""

from __future__ import annotations

import select
import socket
import struct
from typing import Callable

RCVBUF_BYTES = 4 * 1024 * 1024
MAX_DATAGRAM = 65536


class UrlError(ValueError):
    """A --gcs URL that is not ``udpout:HOST:PORT`` or ``udpin:HOST:PORT``."""


def parse_url(url: str) -> tuple[str, str, int]:
    """``"udpout:127.0.0.1:14550"`` -> ``("udpout", "127.0.0.1", 14550)``."""
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in ("udpout", "udpin"):
        raise UrlError(f"--gcs {url!r}: expected udpout:HOST:PORT or udpin:HOST:PORT")
    try:
        port = int(parts[2])
    except ValueError:
        raise UrlError(f"--gcs {url!r}: port {parts[2]!r} is not an integer") from None
    if not 0 < port < 65536 or not parts[1]:
        raise UrlError(f"--gcs {url!r}: need a host and a port in 1..65535")
    return parts[0], parts[1], port


class UdpEndpoint:
    """A non-blocking UDP socket with the two waiting styles the vehicle needs.

    ``recv_blocking`` (lockstep: one syscall per datagram, bounded by SO_RCVTIMEO) and
    ``wait`` + ``recv_nowait`` (realtime: select() with microsecond timeouts, so a
    deadline is not rounded up to the next millisecond as socket.settimeout would).
    """

    def __init__(self, url: str) -> None:
        self.kind, host, port = parse_url(url)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, RCVBUF_BYTES)
        try:
            addr = (socket.gethostbyname(host), port)
        except OSError as e:
            raise UrlError(f"--gcs {url!r}: cannot resolve {host!r} ({e})") from None
        if self.kind == "udpin":
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind(addr)
            self.peer: tuple[str, int] | None = None
        else:
            self.sock.bind(("0.0.0.0" if addr[0] != "127.0.0.1" else "127.0.0.1", 0))
            self.peer = addr
        self._buf = bytearray(MAX_DATAGRAM)
        self._view = memoryview(self._buf)
        self._timeout_s: float | None = None
        self.tx_errors = 0
        self.tx_dropped_no_peer = 0
        # signed link: applied to every datagram sent; the udpin peer is then learned only by authentic()
        self.sign: Callable[[bytes], bytes] | None = None
        self.last_addr: tuple[str, int] | None = None      # where the last datagram came from

    # --- sending ---------------------------------------------------------------------
    def send(self, data: bytes) -> None:
        peer = self.peer
        if peer is None:
            self.tx_dropped_no_peer += 1
            return
        if self.sign is not None:
            data = self.sign(data)
        try:
            self.sock.sendto(data, peer)
        except OSError:  # ENOBUFS/EAGAIN under load: UDP may drop, the vehicle goes on
            self.tx_errors += 1

    # --- receiving -------------------------------------------------------------------
    def _got(self, n: int, addr) -> bytes:
        self.last_addr = addr
        if self.kind == "udpin" and self.sign is None:
            self.peer = addr
        return self._buf[:n]

    def authentic(self) -> None:
        """The datagram just received held a frame signed with the key: a udpin endpoint replies there."""
        if self.kind == "udpin" and self.last_addr is not None:
            self.peer = self.last_addr

    def set_blocking_timeout(self, timeout_s: float) -> None:
        """Blocking mode with a kernel receive timeout (SO_RCVTIMEO), for recv_blocking."""
        self.sock.setblocking(True)
        sec = int(timeout_s)
        usec = int(round((timeout_s - sec) * 1e6))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", sec, usec))
        self._timeout_s = timeout_s

    def recv_blocking(self) -> bytes | None:
        """One datagram, or None after the SO_RCVTIMEO timeout (or a signal)."""
        try:
            n, addr = self.sock.recvfrom_into(self._buf)
        except (BlockingIOError, InterruptedError, TimeoutError):
            return None
        except OSError:  # e.g. ECONNREFUSED from an ICMP error: nothing to read
            return None
        return self._got(n, addr)

    def set_nonblocking(self) -> None:
        self.sock.setblocking(False)

    def wait(self, timeout_s: float) -> bool:
        """True when a datagram is ready within timeout_s (microsecond resolution)."""
        if timeout_s < 0.0:
            timeout_s = 0.0
        r, _, _ = select.select((self.sock,), (), (), timeout_s)
        return bool(r)

    def recv_nowait(self) -> bytes | None:
        try:
            n, addr = self.sock.recvfrom_into(self._buf)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:
            return None
        return self._got(n, addr)

    def close(self) -> None:
        self.sock.close()
