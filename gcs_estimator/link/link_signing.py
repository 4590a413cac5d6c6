"""What the service's links do with MAVLink 2 signing (``--signing-key FILE`` or ``[link] signing_key_file``).

The rules are mavsign/signing.py's. Both receivers — :class:`gcs_estimator.link.mavlink.GcsLink` (``run``,
``experiment``) and :class:`gcs_estimator.link.listener.Listener` (``listen``) — hold one
:class:`ReceiveSigning`:

* with a key, :meth:`ReceiveSigning.verify` runs on each datagram before it is parsed: the frames signed with
  the key go on, unsigned again (what an unsigned link carries); every other one is counted by its reason
  (``rx_unsigned``, ``rx_bad_signature``, ``rx_replayed``; junk and cut tails ``rx_bad``);
* without a key, a signed frame (which pymavlink would take) is dropped by the caller and counted
  (``rx_signed``, :meth:`ReceiveSigning.signed_without_key`): a link uses only what matches its own signing.

A dropped frame that the link's ``is_vehicle(system, component, message id)`` says is the vehicle's records
the first mismatch (:data:`SIGNING_MISMATCH`: one line saying what does not match and what to do): the link
refuses to fly, or listen to, a vehicle whose signing does not match before it has heard one authentic frame
of it (:class:`SigningError`).
"""

from __future__ import annotations

from typing import Callable

from confschema import ConfigError
from mavsign.signing import BAD_SIGNATURE, UNSIGNED, Signing, SigningKeyError, frame_source, read_key_file

__all__ = ["SIGNING_MISMATCH", "SigningError", "ReceiveSigning", "signing_from_file"]

# mavsign.signing.Signing.verify_datagram's reasons -> counts
SIGNING_COUNTS = {"unsigned": "rx_unsigned", "bad_signature": "rx_bad_signature", "replayed": "rx_replayed",
                  "bad_data": "rx_bad", "truncated": "rx_bad"}
SIGNED = "signed"                      # a signed frame heard by a link without a key
SIGNING_MISMATCH = {
    UNSIGNED: "signing mismatch: the vehicle's telemetry is unsigned and the service has a signing key "
              "(--signing-key): start the vehicle with the same key",
    BAD_SIGNATURE: "signing mismatch: the vehicle's telemetry is signed with another key than the service's "
                   "(--signing-key): give both the same passphrase",
    SIGNED: "signing mismatch: the vehicle signs its telemetry (MAVLink 2 signing) and the service has no "
            "key: give the service the vehicle's key (--signing-key FILE)",
}


class SigningError(RuntimeError):
    """The vehicle's MAVLink 2 signing does not match the service's (SIGNING_MISMATCH)."""


def signing_from_file(key_file, label: str = "--signing-key") -> Signing | None:
    """A Signing for the key in ``key_file`` (None for None); ConfigError naming ``label`` and the file (never
    its content) when it cannot give a key."""
    if key_file is None:
        return None
    try:
        return Signing(read_key_file(key_file, label=label))
    except SigningKeyError as exc:
        raise ConfigError(str(exc)) from None


class ReceiveSigning:
    """One receiver's signing checks: verification, counts, the first mismatch of a vehicle's frame."""

    def __init__(self, signing: Signing | None, counts: dict, is_vehicle: Callable[[int, int, int], bool]) -> None:
        self.signing = signing
        self.counts = counts
        self.is_vehicle = is_vehicle
        self.mismatch: tuple[str, int] | None = None      # (SIGNING_MISMATCH line, system id) of the first
        for k in ("rx_unsigned", "rx_bad_signature", "rx_replayed", "rx_signed", "rx_bad"):
            counts.setdefault(k, 0)

    def verify(self, data) -> bytes:
        """A datagram's frames signed with the key, unsigned again (b"" when none); the others counted."""
        kept, rejects = self.signing.verify_datagram(data, sources=True)
        if rejects:
            c = self.counts
            for reason, system, component, msg_id in rejects:
                c[SIGNING_COUNTS[reason]] += 1
                if reason in SIGNING_MISMATCH and self.mismatch is None and self.is_vehicle(system, component, msg_id):
                    self.mismatch = (SIGNING_MISMATCH[reason], system)
        return kept

    def signed_without_key(self, frame) -> None:
        """A signed frame heard without a key: counted (the caller drops it)."""
        self.counts["rx_signed"] += 1
        if self.mismatch is None and self.is_vehicle(*frame_source(frame)):
            self.mismatch = (SIGNING_MISMATCH[SIGNED], frame_source(frame)[0])
