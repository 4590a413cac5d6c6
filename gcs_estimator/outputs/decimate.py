"""Min/max decimation of long time series for plotting, block by block, in memory bounded by the points kept.

A figure 8 inches wide at 110 dpi has under 900 pixel columns: more than a few thousand points per line
only slows the PNG down. Striding (every k-th row) would drop the peaks between the kept rows; here the rows
are cut into buckets of ``k`` consecutive rows and each bucket keeps, per series, its smallest and its
largest finite value at their own times, in time order — the line drawn through them reaches every
extreme of the data. A band (a lower and an upper series, e.g. estimate ∓ 2σ) keeps per bucket the
lowest lower and the highest upper value over the bucket's first and last time, so it covers the data's
band. With ``k == 1`` (at most ``max_points`` rows) every row is kept as it is: short runs draw exactly the
points they have.

:class:`Envelope` takes the rows block by block (``add``), so a reader can stream a file through it:
what it holds is at most ``max_points`` points per series plus one unfinished bucket, whatever the
number of rows. Non-finite values are missing (NaN in the output, a gap in the line), as in the data.
"""
from __future__ import annotations

import math
from typing import Iterable, Mapping

import numpy as np

MAX_POINTS = 5000     # per drawn series (two per bucket once decimated)

__all__ = ["MAX_POINTS", "Envelope", "rows_per_bucket"]


def rows_per_bucket(n_rows: int, max_points: int = MAX_POINTS) -> int:
    """Rows per bucket so that ``n_rows`` give at most ``max_points`` points per series (2 per bucket)."""
    if n_rows <= max_points:
        return 1
    return math.ceil(n_rows / (max_points // 2))


class Envelope:
    """Per-bucket minimum and maximum (with their times) of named series, fed block by block."""

    def __init__(self, names: Iterable[str], k: int) -> None:
        if k < 1:
            raise ValueError(f"rows per bucket must be >= 1, got {k}")
        self.k = int(k)
        self.names = tuple(names)
        self._col = {n: i for i, n in enumerate(self.names)}
        self._parts: list[tuple[np.ndarray, ...]] = []    # per finished bucket block: t0, t1, tmin, vmin, tmax, vmax
        self._pend_t = np.empty(0)
        self._pend_v = np.empty((0, len(self.names)))
        self._finite = np.zeros(len(self.names), dtype=bool)
        self.n_rows = 0
        self.t_min = math.inf
        self.t_max = -math.inf
        self._done: tuple[np.ndarray, ...] | None = None

    @classmethod
    def of_arrays(cls, t: np.ndarray, series: Mapping[str, np.ndarray], max_points: int = MAX_POINTS,
                  block_rows: int = 1 << 15) -> "Envelope":
        """The envelope of in-memory arrays (same length as ``t``), taken block by block."""
        env = cls(series, rows_per_bucket(len(t), max_points))
        for i in range(0, len(t), block_rows):
            env.add(t[i:i + block_rows], {n: v[i:i + block_rows] for n, v in series.items()})
        return env

    # --- feeding -----------------------------------------------------------------------------------
    def add(self, t: np.ndarray, block: Mapping[str, np.ndarray]) -> None:
        """The next rows: ``t`` (n,) and one (n,) array per name (missing names: all NaN)."""
        if self._done is not None:
            raise RuntimeError("Envelope.add after the result was taken")
        t = np.asarray(t, dtype=float)
        v = np.full((len(t), len(self.names)), np.nan)
        for name, x in block.items():
            if name in self._col:
                v[:, self._col[name]] = x
        if len(t):
            self.n_rows += len(t)
            ft = t[np.isfinite(t)]
            if ft.size:
                self.t_min, self.t_max = min(self.t_min, float(ft.min())), max(self.t_max, float(ft.max()))
        if len(self._pend_t):
            t, v = np.concatenate([self._pend_t, t]), np.concatenate([self._pend_v, v])
        m = (len(t) // self.k) * self.k
        if m:
            self._reduce(t[:m], v[:m])
        self._pend_t, self._pend_v = t[m:].copy(), v[m:].copy()

    def _reduce(self, t: np.ndarray, v: np.ndarray) -> None:
        k, s = self.k, v.shape[1]
        fin = np.isfinite(v)
        self._finite |= fin.any(axis=0)
        tb = t.reshape(-1, k)
        vb, fb = v.reshape(-1, k, s), fin.reshape(-1, k, s)
        i_min = np.where(fb, vb, np.inf).argmin(axis=1)        # (buckets, series)
        i_max = np.where(fb, vb, -np.inf).argmax(axis=1)
        any_f = fb.any(axis=1)
        rows = np.arange(tb.shape[0])[:, None]
        vmin = np.where(any_f, np.take_along_axis(vb, i_min[:, None, :], axis=1)[:, 0, :], np.nan)
        vmax = np.where(any_f, np.take_along_axis(vb, i_max[:, None, :], axis=1)[:, 0, :], np.nan)
        tmin, tmax = tb[rows, i_min], tb[rows, i_max]
        # in time order within the bucket: the earlier extreme first
        first_is_min = i_min <= i_max
        self._parts.append((tb[:, 0].copy(), tb[:, -1].copy(),
                            np.where(first_is_min, tmin, tmax), np.where(first_is_min, vmin, vmax),
                            np.where(first_is_min, tmax, tmin), np.where(first_is_min, vmax, vmin)))

    # --- results -----------------------------------------------------------------------------------
    def _result(self) -> tuple[np.ndarray, ...]:
        if self._done is None:
            if len(self._pend_t):          # the last, shorter bucket
                k, self.k = self.k, len(self._pend_t)
                self._reduce(self._pend_t, self._pend_v)
                self.k = k
                self._pend_t, self._pend_v = np.empty(0), np.empty((0, len(self.names)))
            s = len(self.names)
            if self._parts:
                self._done = tuple(np.concatenate([p[i] for p in self._parts]) for i in range(6))
            else:
                self._done = (np.empty(0), np.empty(0)) + tuple(np.empty((0, s)) for _ in range(4))
            self._parts = []
        return self._done

    def has(self, *names: str) -> bool:
        """Any finite value in any of ``names`` (unknown names: no)."""
        self._result()
        return any(n in self._col and bool(self._finite[self._col[n]]) for n in names)

    def series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(t, y) of a line through every bucket's extremes (every row when k == 1)."""
        _, _, ta, va, tb, vb = self._result()
        j = self._col[name]
        if self.k == 1:
            return ta[:, j].copy(), va[:, j].copy()
        return (np.stack([ta[:, j], tb[:, j]], axis=1).ravel(), np.stack([va[:, j], vb[:, j]], axis=1).ravel())

    def band(self, lower: str, upper: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, lo, hi) covering the band between two series: per bucket its lowest ``lower`` and highest
        ``upper`` value from the bucket's first to its last time (every row when k == 1)."""
        t0, t1, ta, va, tb, vb = self._result()
        i, j = self._col[lower], self._col[upper]
        if self.k == 1:
            return t0.copy(), va[:, i].copy(), va[:, j].copy()
        lo = np.fmin(va[:, i], vb[:, i])
        hi = np.fmax(va[:, j], vb[:, j])
        return (np.stack([t0, t1], axis=1).ravel(), np.repeat(lo, 2), np.repeat(hi, 2))
