"""Per-stage timing of the service loop: where each step's wall time goes, as percentiles and a histogram.

Stages: recv/parse (datagram readable → sample assembled), filter, laws+mixer, send, telemetry→command
(the sum the vehicle sees), and the wait for the vehicle's next step. Preallocated ring arrays: timing a
step costs a few array stores, no allocation. The arrays are written through once at construction: zeroed
pages the kernel maps on first write would otherwise make the resident size creep up by 48 bytes a step
for the first ``TIMES_CAPACITY`` steps (12.6 MB), an in-flight growth that is no leak.
"""
from __future__ import annotations

import math

import numpy as np

STAGES = ("recv_parse", "filter", "laws", "send", "latency", "wait")
STAGE_TEXT = {"recv_parse": "recv/parse", "filter": "filter", "laws": "laws+mixer", "send": "send",
              "latency": "telemetry→command", "wait": "wait for vehicle"}
TIMES_CAPACITY = 1 << 18          # steps kept for the percentiles (~17 min at 250 Hz)
HIST_EDGES_US = (0, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, math.inf)


# --- timing --------------------------------------------------------------------------------------
class StageTimes:
    """Per-stage durations (s) in preallocated ring arrays; percentiles and a histogram at the end."""

    def __init__(self, capacity: int = TIMES_CAPACITY) -> None:
        self.capacity = capacity
        self.buf = np.full((len(STAGES), capacity), 0.0)    # written now: resident from the start (docstring)
        self.rows = [self.buf[i] for i in range(len(STAGES))]
        self.n = 0
        self.max_s = np.zeros(len(STAGES))

    def window(self, i_stage: int, last: int) -> np.ndarray:
        """The last ``last`` durations of a stage (chronological order not kept across the wrap)."""
        n = min(self.n, self.capacity, last)
        if n <= 0:
            return np.empty(0)
        end = self.n % self.capacity
        r = self.rows[i_stage]
        if end >= n:
            return r[end - n:end]
        return np.concatenate([r[self.capacity - (n - end):], r[:end]])

    def summary(self) -> dict[str, dict[str, float]]:
        n = min(self.n, self.capacity)
        out = {}
        for i, name in enumerate(STAGES):
            d = self.rows[i][:n]
            if n == 0:
                out[name] = {"n": 0}
                continue
            us = d * 1e6
            hist, _ = np.histogram(us, bins=np.array(HIST_EDGES_US[:-1] + (1e12,)))
            out[name] = {"n": int(n), "mean_us": float(us.mean()), "p50_us": float(np.percentile(us, 50)),
                         "p90_us": float(np.percentile(us, 90)), "p99_us": float(np.percentile(us, 99)),
                         "max_us": float(us.max()), "hist": [int(h) for h in hist]}
        return out

    @staticmethod
    def format(summary: dict) -> list[str]:
        edges = HIST_EDGES_US
        labels = [f"<{int(edges[i + 1])}" if math.isfinite(edges[i + 1]) else f">={int(edges[i])}"
                  for i in range(len(edges) - 1)]
        lines = [f"{'stage (µs)':<20s}{'mean':>8s}{'p50':>8s}{'p90':>8s}{'p99':>8s}{'max':>9s}   histogram "
                 + " ".join(labels)]
        for name in STAGES:
            s = summary.get(name, {})
            if not s.get("n"):
                continue
            lines.append(f"{STAGE_TEXT[name]:<20s}{s['mean_us']:8.1f}{s['p50_us']:8.1f}{s['p90_us']:8.1f}"
                         f"{s['p99_us']:8.1f}{s['max_us']:9.0f}   " + " ".join(str(h) for h in s["hist"]))
        return lines
