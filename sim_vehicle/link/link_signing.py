"""What the vehicle's links do with MAVLink 2 signing (``--signing-key FILE``; mavsign/signing.py).

Both links (the contract's, link/mavlink.py, and the personalities', link/autopilot_link.py) use one
:class:`mavsign.signing.Signing`: :func:`attach` makes their endpoint sign every datagram it sends;
:func:`verified` runs on each datagram received before it is parsed: it keeps the frames signed with the
key (unsigned again, so the parsers stay as they are), counts each other frame by its reason in the link's
counters (``unsigned``, ``bad_signature``, ``replayed``, ``bad_data``: one message each, as pymavlink counts
one; ``truncated``: a cut tail) and, when a frame was authentic, lets a ``udpin`` endpoint learn its peer
from that datagram only.
"""

from __future__ import annotations

from mavsign.signing import TRUNCATED, Signing

__all__ = ["attach", "verified"]


def attach(signing: Signing, endpoint) -> None:
    """Sign everything ``endpoint`` sends from now on (its udpin peer is then learned by verified())."""
    endpoint.sign = signing.sign_datagram


def verified(signing: Signing, endpoint, data, counters) -> bytes:
    """The frames of ``data`` signed with the key, unsigned again (b"" when none); the others counted."""
    kept, rejects = signing.verify_datagram(data)
    for reason, _system in rejects:
        if reason != TRUNCATED:
            counters.rx_messages += 1
        setattr(counters, reason, getattr(counters, reason) + 1)
    if kept:
        endpoint.authentic()
    return kept
