"""The estimates back to the vehicle: NAMED_VALUE_FLOAT, at most ``[link] publish_hz`` (GcsLink.publish_estimates).

One NAMED_VALUE_FLOAT per figure (name at most 10 ASCII characters: the field is char[10]; NaN = not valid),
``time_boot_ms`` = ms since the link was opened. The frames go out through the link's own send path, so a
signed link signs them and the telemetry log holds them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Mapping

from gcs_estimator.link.codec import _NAMED_VALUE_FLOAT

if TYPE_CHECKING:
    from gcs_estimator.link.mavlink import GcsLink

NAME_MAX_CHARS = 10            # NAMED_VALUE_FLOAT.name is char[10]


class EstimatePublisher:
    """Rate-limited NAMED_VALUE_FLOAT publishing for one GcsLink."""

    def __init__(self, link: "GcsLink", period_s: float, clock: Callable[[], float]) -> None:
        self._link, self._period, self._clock = link, period_s, clock
        self._t_open = self._next = clock()
        self._names: dict[str, bytes] = {}

    def publish(self, values: Mapping[str, float], force: bool = False) -> bool:
        """Send one NAMED_VALUE_FLOAT per entry unless the last batch went out less than 1 / publish_hz ago
        (``force``: send anyway) or no vehicle is known yet. True when sent."""
        now = self._clock()
        if not force and now < self._next:
            return False
        link = self._link
        if link.vehicle_address is None:
            return False
        self._next = max(self._next + self._period, now)
        t_ms = int((now - self._t_open) * 1000.0) & 0xFFFFFFFF
        mav = link.mav
        for name, value in values.items():
            b = self._names.get(name)
            if b is None:
                b = name.encode("ascii")
                if not 0 < len(b) <= NAME_MAX_CHARS:
                    raise ValueError(f"NAMED_VALUE_FLOAT name {name!r}: 1..{NAME_MAX_CHARS} chars")
                self._names[name] = b
            if mav.signing.sign_outgoing:
                link._send(mav.named_value_float_encode(t_ms, b, float(value)))
            else:   # = named_value_float_encode(t_ms, b, value).pack(mav), struct-packed
                fr = _NAMED_VALUE_FLOAT
                link._send_frame(fr.frame(mav, fr.pack_payload(t_ms, float(value), b)))
        return True
