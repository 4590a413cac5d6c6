"""Rows of the two filtered regressions, built from one interval of samples to the next.

Rotational (body frame, FRD), divided by the max thrust per motor T_max:

    (I/T) ω̇ + ω × (I/T) ω + (D/T) ω + b = B · thrust_curve(lag_τ(u))             (per axis x, y, z)

linear in p = (a_x, a_y, a_z, d_x, d_y, d_z, b_x, b_y, b_z) with a = I/T_max (m·s²), d = D/T_max
(m·s: damping, rotor drag), b = −(constant body torque)/T_max (m: trim, centre-of-mass offset, steady
wind). Row x reads [ω̇x, −ω_yω_z, ω_yω_z, ω_x, 0, 0, 1, 0, 0] · p = (B f)_x, and cyclically for y, z.
The right side depends on τ: one target column per candidate τ of the lag grid.

Translational (body z): the accelerometer's specific force along body z is −Σ T_i / m, so

    −f_z = (T_max / m) · Σ_i thrust_curve(lag_τ(u_i))                              (one parameter)

Interval form: every quantity describes the interval [t_k, t_{k+1}): ω̇ = (ω_{k+1} − ω_k)/dt, ω and f_z
their interval means, the command held over it (its lag output averaged over it). Then every column goes
through the same low-pass (filters.LowPass), so the differenced rate never enters unfiltered.

Battery: with a supply factor s = (V/V_ref)² (battery.py) every thrust fraction is s·thrust_curve(lag_τ(u)):
the command passes the motor lag, the voltage scales what the motor makes of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_estimator.identification.filters import LowPass, MotorLag, dilate_bad
from gcs_estimator.identification.motor import thrust_fraction

N_PARAMS = 9
PARAM_NAMES = ("a_x", "a_y", "a_z", "d_x", "d_y", "d_z", "b_x", "b_y", "b_z")
_N_BASE = 10       # dω (3), ω (3), products ω_yω_z, ω_zω_x, ω_xω_y (3), one (1)


@dataclass(frozen=True)
class Intervals:
    """One row per interval [t_k, t_{k+1}) of the IMU clock."""

    domega_rad_s2: np.ndarray     # (m, 3) (ω_{k+1} − ω_k) / dt, FRD
    omega_rad_s: np.ndarray       # (m, 3) interval mean body rate
    accel_z_m_s2: np.ndarray      # (m,) interval mean specific force along body z (hover ≈ −g)
    command: np.ndarray           # (m, n) normalized command x in [0, 1] acting over the interval
    good: np.ndarray              # (m,) bool: every input valid, airborne, not saturated
    supply: np.ndarray | None = None   # (m,) thrust factor of the battery, (V/V_ref)², interval mean; None: 1

    def __len__(self) -> int:
        return int(self.good.shape[0])

    def rows(self, s: slice) -> "Intervals":
        return Intervals(self.domega_rad_s2[s], self.omega_rad_s[s], self.accel_z_m_s2[s], self.command[s],
                         self.good[s], None if self.supply is None else self.supply[s])


def applied_mean_weight(time_constant_s: float | None, dt_s: float) -> float:
    """w with mean over [t_k, t_{k+1}) = (1 − w)·f_k + w·f_{k+1} for thrusts *applied* by a first-order motor
    sampled at t_k: f(t) = c + (f_k − c)·e^{−(t − t_k)/τ} gives w = (1 − g)/(1 − α), α = e^{−dt/τ},
    g = (τ/dt)(1 − α); w → 1/2 for τ >> dt (a smooth signal, also when τ is not known), w → 1 for τ → 0."""
    if time_constant_s is None:
        return 0.5
    if time_constant_s <= 0.0:
        return 1.0
    a = math.exp(-dt_s / time_constant_s)
    return (1.0 - (time_constant_s / dt_s) * (1.0 - a)) / (1.0 - a)


def intervals(gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, command: np.ndarray, good: np.ndarray,
              dt_s: float, applied_weight: float | None = None, supply: np.ndarray | None = None) -> Intervals:
    """Samples on the IMU clock (N rows) → N − 1 intervals. ``good`` (N,) marks trusted samples; an
    interval is good when both ends are. ``applied_weight`` None: the outputs are commands held from their
    stamp (the interval takes its start's); a number w: they are applied thrusts sampled at the IMU times
    (the interval takes (1 − w)·start + w·end, :func:`applied_mean_weight`). ``supply`` (N,): the battery's
    thrust factor at the samples (battery.supply_scale), the interval takes the mean of its ends."""
    g = np.asarray(gyro_rad_s, dtype=float)
    u = np.asarray(command, dtype=float)
    ok = np.asarray(good, dtype=bool)
    w = applied_weight
    s = None if supply is None else 0.5 * (supply[1:] + supply[:-1])
    return Intervals(domega_rad_s2=np.diff(g, axis=0) / dt_s, omega_rad_s=0.5 * (g[1:] + g[:-1]),
                     accel_z_m_s2=0.5 * (accel_m_s2[1:, 2] + accel_m_s2[:-1, 2]),
                     command=u[:-1] if w is None else (1.0 - w) * u[:-1] + w * u[1:],
                     good=ok[1:] & ok[:-1], supply=s)


def _axis_layout(k: int) -> tuple[np.ndarray, np.ndarray]:
    """(column index (3, 9 + K), sign (3, 9 + K)) into the filtered matrix per axis; index −1 = zero."""
    dw, w, pr, one = (0, 1, 2), (3, 4, 5), (6, 7, 8), 9
    y0, zero = _N_BASE, -1
    idx = np.full((3, N_PARAMS + k), zero, dtype=np.int64)
    sign = np.ones((3, N_PARAMS + k))
    for j in range(3):
        jy, jz = (j + 1) % 3, (j + 2) % 3
        idx[j, j] = dw[j]                        # a_j ω̇_j
        idx[j, jz], sign[j, jz] = pr[j], 1.0     # (a_z − a_y) ω_yω_z for x: +a_z, −a_y (cyclic)
        idx[j, jy], sign[j, jy] = pr[j], -1.0
        idx[j, 3 + j] = w[j]                     # d_j ω_j
        idx[j, 6 + j] = one                      # b_j
        idx[j, N_PARAMS:] = y0 + 3 * np.arange(k) + j   # (B f(τ_k))_j
    return idx, sign


class RegressorRows:
    """Streaming builder: :meth:`__call__` takes a chunk of :class:`Intervals`, returns the filtered rows
    that may enter the fits — three rotational groups (rows, 9 + K) and the translational (rows, 1 + K)."""

    def __init__(self, torque_matrix_m: np.ndarray, thrust_curve, tau_grid_s: np.ndarray, dt_s: float,
                 bandwidth_rad_s: float, guard_rows: int) -> None:
        self.B = np.asarray(torque_matrix_m, dtype=float)
        self.curve = tuple(thrust_curve)
        self.tau_grid_s = np.asarray(tau_grid_s, dtype=float)
        self.K = k = self.tau_grid_s.size
        n = self.B.shape[1]
        self._lags = [MotorLag(t, dt_s, n) for t in self.tau_grid_s]
        self._lp = LowPass(bandwidth_rad_s, dt_s, _N_BASE + 4 * k + 1)
        self._guard, self._carry = guard_rows, 0
        self._idx, self._sign = _axis_layout(k)
        self._s0 = _N_BASE + 3 * k          # first Σf column, then −f_z

    def raw_columns(self, c: Intervals) -> np.ndarray:
        w = c.omega_rad_s
        prods = np.column_stack([w[:, 1] * w[:, 2], w[:, 2] * w[:, 0], w[:, 0] * w[:, 1]])
        cols = [c.domega_rad_s2, w, prods, np.ones((len(c), 1))]
        fs = [thrust_fraction(lag(c.command), self.curve) for lag in self._lags]      # (m, n) per τ
        if c.supply is not None:
            fs = [f * c.supply[:, None] for f in fs]                                     # the battery's share
        cols += [f @ self.B.T for f in fs]                                              # (m, 3) per τ
        cols += [np.column_stack([f.sum(axis=1) for f in fs]), -c.accel_z_m_s2[:, None]]
        return np.hstack(cols)

    def filtered(self, c: Intervals) -> np.ndarray:
        """Every column low-passed, plus a zero column at the end (index −1 of the axis layout)."""
        f = self._lp(self.raw_columns(c))
        return np.hstack([f, np.zeros((f.shape[0], 1))])

    def axis_rows(self, fz: np.ndarray, j: int) -> np.ndarray:
        """Rotational rows (m, 9 + K) of axis j from :meth:`filtered` output."""
        return fz[:, self._idx[j]] * self._sign[j]

    def lift_rows(self, fz: np.ndarray) -> np.ndarray:
        """Translational rows (m, 1 + K): [−f_z, Σf(τ_k)...]."""
        return np.hstack([fz[:, [self._s0 + self.K]], fz[:, self._s0:self._s0 + self.K]])

    def used(self, c: Intervals) -> np.ndarray:
        """Rows that may enter a fit: good, and beyond the filter's memory of every bad row (state carried)."""
        bad, self._carry = dilate_bad(~c.good, self._guard, self._carry)
        return ~bad

    def __call__(self, c: Intervals) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
        """(rotational rows per axis, translational rows, used mask (m,)) of the chunk."""
        fz = self.filtered(c)
        use = self.used(c)
        fz = fz[use]
        return [self.axis_rows(fz, j) for j in range(3)], self.lift_rows(fz), use
