"""Heterogeneous topics onto one clock: the IMU's.

Each topic arrives with its own timestamps (and rate, and gaps) and its own delay: a value stamped
t_k describes the vehicle at t_k − delay_s. :func:`uniform_clock` makes a regular grid over the IMU's
span at the IMU's period and phase (:func:`fit_clock`: a least-squares line through the stamps, so that
the grid stays on the samples over a long flight even when the stamps jitter); :func:`resample` puts
one topic on it, either linearly interpolated (smooth signals: rates, attitude, position) or held from
its stamp until the next sample (commands: a motor output applies from when it was sent). A held
sample applies from the grid point nearest its stamp: a stamp a few µs late (jitter) must not push the
command one grid period later — with the earlier rule "the first grid point at or after the stamp",
50 µs of stamp jitter delayed half the commands by a whole period, and the motor lag came out 2 ms
short (20 %) on the simulator's realistic vehicle. Grid points outside a topic's span, or inside
one of its gaps longer than ``max_gap_s``, are not valid; their values are filled (nearest valid) so that
the filters downstream stay finite, and the mask says not to trust them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


HOLD_TOL_S = 1e-6      # s, a held sample on a one-point grid applies within this after its stamp
EDGE_TOL_S = 1e-9      # s, a grid time this close to a topic's first or last stamp is inside its span (float grids)
CLOCK_FIT_DEV = 0.01   # the fitted period may differ this much from the median one (else the median is kept)


@dataclass(frozen=True)
class Series:
    """One topic: samples ``values`` (n, k) at ``t_s`` (n,) seconds on the log's clock."""

    t_s: np.ndarray
    values: np.ndarray
    delay_s: float = 0.0          # s, the sample stamped t was measured at t − delay_s
    hold: bool = False            # True: zero-order hold from each stamp; False: linear interpolation
    max_gap_s: float = math.inf   # s, samples further apart than this leave the grid between them invalid

    def clean(self) -> "Series":
        """Finite rows only, sorted by time, one row per time stamp (the last one)."""
        t = np.asarray(self.t_s, dtype=float).reshape(-1)
        v = np.asarray(self.values, dtype=float).reshape(t.shape[0], -1)
        keep = np.isfinite(t) & np.all(np.isfinite(v), axis=1)
        t, v = t[keep], v[keep]
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        if t.size > 1:
            last = np.append(t[1:] != t[:-1], True)
            t, v = t[last], v[last]
        return Series(t, v, self.delay_s, self.hold, self.max_gap_s)


def median_period_s(t_s: np.ndarray) -> float:
    d = np.diff(np.unique(np.asarray(t_s, dtype=float)))
    d = d[d > 0]
    return float(np.median(d)) if d.size else math.nan


def fit_clock(t_s: np.ndarray, period_s: float | None = None) -> tuple[float, float]:
    """(t0, dt): the line t_k ≈ t0 + dt·i_k through sorted stamps, i_k counted in whole periods of the median
    period (a gap of several periods counts as several); the median period and the first stamp when the fit
    strays (irregular stamps). ``period_s`` fixes dt (only the phase is fitted)."""
    t = np.unique(np.asarray(t_s, dtype=float))
    t = t[np.isfinite(t)]
    dt0 = median_period_s(t) if period_s is None else float(period_s)
    if t.size < 3 or not math.isfinite(dt0) or dt0 <= 0.0:
        return (float(t[0]) if t.size else math.nan), dt0
    i = np.concatenate([[0.0], np.cumsum(np.maximum(np.round(np.diff(t) / dt0), 1.0))])
    if period_s is None:
        dt, t0 = np.polyfit(i, t, 1)
    else:
        dt, t0 = dt0, float(np.mean(t - dt0 * i))
    if not abs(dt / dt0 - 1.0) <= CLOCK_FIT_DEV:
        return float(t[0]), dt0
    return float(t0), float(dt)


def uniform_clock(t_imu_s: np.ndarray, period_s: float | None = None) -> tuple[np.ndarray, float]:
    """(grid, dt): a regular grid at the IMU's period and phase (:func:`fit_clock`) over its span."""
    t = np.asarray(t_imu_s, dtype=float)
    t = t[np.isfinite(t)]
    if t.size < 2:
        return np.empty(0), math.nan
    t0, dt = fit_clock(t, period_s)
    if not math.isfinite(dt) or dt <= 0.0:
        return np.empty(0), math.nan
    k0 = math.ceil((t.min() - t0) / dt - 1e-6)
    k1 = math.floor((t.max() - t0) / dt + 1e-6)
    return t0 + dt * np.arange(k0, k1 + 1), dt


def resample(series: Series, grid_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(values (m, k), valid (m,)) of ``series`` at the grid times."""
    s = series.clean()
    grid = np.asarray(grid_s, dtype=float)
    m, k = grid.shape[0], s.values.shape[1] if s.values.ndim == 2 else 1
    if s.t_s.size == 0 or m == 0:
        return np.zeros((m, k)), np.zeros(m, dtype=bool)
    t = s.t_s - s.delay_s
    if s.hold:
        # the last sample stamped before each grid time's half period after it: each sample applies from the
        # grid point nearest its stamp
        tol = 0.5 * float(np.median(np.diff(grid))) if m > 1 else HOLD_TOL_S
        i = np.searchsorted(t, grid + tol, side="right") - 1
        ok = i >= 0
        i = np.clip(i, 0, t.size - 1)
        out = s.values[i]
        nxt = np.minimum(i + 1, t.size - 1)
        span = np.where(nxt > i, t[nxt] - t[i], grid - t[i])     # the hold lasts until the next sample
        ok &= span <= s.max_gap_s
        ok &= grid <= t[-1] + min(s.max_gap_s, median_period_s(t) if t.size > 1 else 0.0)
        return out, ok
    out = np.column_stack([np.interp(grid, t, s.values[:, j]) for j in range(k)])
    ok = (grid >= t[0] - EDGE_TOL_S) & (grid <= t[-1] + EDGE_TOL_S)
    if t.size > 1 and math.isfinite(s.max_gap_s):
        j = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
        ok &= (t[j] - t[j - 1]) <= s.max_gap_s
    elif t.size == 1:
        ok &= np.isclose(grid, t[0])
    return out, ok


class ClockTrack:
    """:func:`fit_clock` as the stamps arrive (a live grid): the least-squares line t ≈ t0 + a + b·i through
    every stamp since ``t0``, i counted in whole periods of ``dt`` from ``t0``; merged batch by batch
    (Chan et al.'s pairwise update of means and co-moments: stable over a long flight). :meth:`time` gives
    the grid time of index k: ``t0 + dt·k`` until the line is known (or when it strays from ``dt``)."""

    def __init__(self, t0: float, dt: float) -> None:
        self.t0, self.dt = float(t0), float(dt)
        self.n = 0
        self.mi = self.mt = self.cii = self.cit = 0.0
        self.last_t, self.last_i = math.nan, 0.0

    def add(self, t_s: np.ndarray) -> None:
        t = np.asarray(t_s, dtype=float)
        t = t[t >= self.t0] if not math.isfinite(self.last_t) else t[t > self.last_t]
        if t.size == 0:
            return
        prev_t = self.t0 if not math.isfinite(self.last_t) else self.last_t
        steps = np.maximum(np.round(np.diff(np.concatenate([[prev_t], t])) / self.dt), 1.0)
        if not math.isfinite(self.last_t):
            steps[0] = round((t[0] - self.t0) / self.dt)
        i = self.last_i + np.cumsum(steps)
        tt = t - self.t0
        nb, mib, mtb = t.size, float(i.mean()), float(tt.mean())
        ciib, citb = float(((i - mib) ** 2).sum()), float(((i - mib) * (tt - mtb)).sum())
        n = self.n + nb
        di, dtt = mib - self.mi, mtb - self.mt
        self.cii += ciib + di * di * self.n * nb / n
        self.cit += citb + di * dtt * self.n * nb / n
        self.mi += di * nb / n
        self.mt += dtt * nb / n
        self.n = n
        self.last_t, self.last_i = float(t[-1]), float(i[-1])

    def line(self) -> tuple[float, float]:
        """(offset from t0, period) of the grid."""
        if self.n >= 3 and self.cii > 0.0:
            b = self.cit / self.cii
            if abs(b / self.dt - 1.0) <= CLOCK_FIT_DEV:
                return self.mt - b * self.mi, b
        return 0.0, self.dt

    def time(self, k) -> np.ndarray | float:
        a, b = self.line()
        return self.t0 + a + b * np.asarray(k, dtype=float)

    def index(self, t: float) -> float:
        """The (fractional) grid index of time t."""
        a, b = self.line()
        return (t - self.t0 - a) / b
