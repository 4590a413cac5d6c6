"""The live identifier's per-topic record (identification/live.py): a growing (t, values) buffer with the
look-ups a chunk needs (a window, everything since, the held value)."""

from __future__ import annotations

import math

import numpy as np


class Buffer:
    """A growing (t, values) record of one topic, amortised O(1) appends."""

    def __init__(self, width: int, capacity: int = 4096) -> None:
        self.t = np.empty(capacity)
        self.v = np.empty((capacity, width))
        self.n = 0

    def append(self, t: float, values) -> None:
        if self.n == self.t.shape[0]:
            self.t = np.concatenate([self.t, np.empty_like(self.t)])
            self.v = np.concatenate([self.v, np.empty_like(self.v)])
        self.t[self.n] = t
        self.v[self.n] = values
        self.n += 1

    @property
    def last_t(self) -> float:
        return float(self.t[self.n - 1]) if self.n else -math.inf

    def window(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        t = self.t[:self.n]
        i0 = max(int(np.searchsorted(t, t0, side="left")) - 1, 0)
        i1 = min(int(np.searchsorted(t, t1, side="right")) + 1, self.n)
        return t[i0:i1], self.v[i0:i1]

    def since(self, t0: float) -> tuple[np.ndarray, np.ndarray]:
        i0 = max(int(np.searchsorted(self.t[:self.n], t0, side="left")) - 1, 0)
        return self.t[i0:self.n], self.v[i0:self.n]

    def held(self, grid: np.ndarray) -> np.ndarray:
        """The first column held from each sample to the next (a state), NaN before the first."""
        i = np.searchsorted(self.t[:self.n], grid, side="right") - 1
        return np.where(i >= 0, self.v[np.maximum(i, 0), 0], np.nan)

    def at(self, t: float) -> float | None:
        """The held value at t (the last sample at or before it), None before the first."""
        i = int(np.searchsorted(self.t[:self.n], t, side="right")) - 1
        return float(self.v[i, 0]) if i >= 0 else None


def median_period(t: np.ndarray) -> float:
    d = np.diff(t)
    d = d[d > 0]
    return float(np.median(d)) if d.size else math.nan
