"""The lag-independent columns of the commanded-output inertia identifier (laws/inertia_commanded.py) and the
record of its inputs that lets a fit started late learn from the whole flight.

:class:`Columns` turns one sample (η, η̇, the NED velocity, dt) into the filtered columns every lag fit shares:
Y_f (laws/filtered_regressor.py) and H(W_ηᵀ ∂a/∂(d, b, c)) (the rate damping, the constant torque, the velocity
moments; the trapezoid over each interval, started as if the past were constant).

:class:`InputLog` keeps what the identifier was fed since its filters last started (η, η̇, commands, supply
scale, velocity, dt, and whether the sample was learnt from): 17 floats a sample (~1 MB a minute at 250 Hz), in
chunks. The fit on the lag the search found (laws/inertia_commanded.py) starts once that lag is resolved, often
well into the excitation; replayed through a fresh :class:`Columns` from this log it learns from the same rows
as the search (:class:`Replay`: a few logged samples a step, so that catching up never stalls the loop) — on a
single-sine run (roll_inertia: the hold loop's early transient is what separates the
inertia from the damping and velocity moments) a fit on the last 70 % of the rows alone was off by −1.7 % in Ixx
where the whole run gives +0.2 %.

Pure code; no I/O.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_estimator.estimation.frames import rotation_ned_from_frd
from gcs_estimator.laws.filtered_regressor import FilteredRegressor
from gcs_estimator.model import W_eta

__all__ = ["Columns", "InputLog", "Replay", "extra_columns"]

CHUNK_ROWS = 4096
LOG_WIDTH = 17               # η (3), η̇ (3), commands (4), supply, v_ned (3), dt, learn, spare


def extra_columns(omega: np.ndarray, w: np.ndarray, v_b: np.ndarray) -> np.ndarray:
    """(3, 12), unfiltered: W_ηᵀ ∂a/∂(d, b, c) in body axes (laws/inertia_commanded.py); the thrust columns (g,
    e) are each lag fit's (laws/lag_fit.py)."""
    o0, o1, o2 = omega.tolist()
    vx, vy, vz = v_b.tolist()
    body = np.array([[o0, 0.0, 0.0, 1.0, 0.0, 0.0, vx, vy, vz, 0.0, 0.0, 0.0],
                     [0.0, o1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, vx, vy, vz],
                     [0.0, 0.0, o2, 0.0, 0.0, 1.0] + [0.0] * 6])
    return w.T @ body


class Columns:
    """One sample → (x (3, 15) = [Y_f, H(extra)], W_η, ω, α); ``age_s`` as FilteredRegressor's."""

    def __init__(self, bandwidth_rad_s: float) -> None:
        self.bandwidth_rad_s = float(bandwidth_rad_s)
        self.reg = FilteredRegressor(bandwidth_rad_s)
        self.reset()

    def reset(self) -> None:
        self.reg.reset()
        self.ef = self._e_prev = None

    @property
    def age_s(self) -> float:
        return self.reg.age_s

    def step(self, eta, eta_dot, vel_ned, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        w = W_eta(eta)
        y_f = self.reg.update(eta, eta_dot, (0.0, 0.0, 0.0), dt_s)[0]
        omega = w @ np.asarray(eta_dot, dtype=float)
        ext = extra_columns(omega, w, rotation_ned_from_frd(eta).T @ np.asarray(vel_ned, dtype=float))
        alpha = math.exp(-self.bandwidth_rad_s * dt_s)
        if self.ef is None:          # start as if the past were constant (as FilteredRegressor)
            self.ef = ext.copy()
        else:
            self.ef = alpha * self.ef + 0.5 * (1.0 - alpha) * (ext + self._e_prev)
        self._e_prev = ext
        return np.concatenate([y_f, self.ef], axis=1), w, omega, alpha


class InputLog:
    """The identifier's inputs since its filters started (module docstring)."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self._chunks: list[np.ndarray] = []
        self._n = 0              # rows in the last chunk

    def __len__(self) -> int:
        return 0 if not self._chunks else (len(self._chunks) - 1) * CHUNK_ROWS + self._n

    def append(self, eta, eta_dot, commands, supply: float, vel_ned, dt_s: float, learn: bool) -> None:
        if not self._chunks or self._n == CHUNK_ROWS:
            self._chunks.append(np.empty((CHUNK_ROWS, LOG_WIDTH)))
            self._n = 0
        r = self._chunks[-1][self._n]
        r[0:3], r[3:6], r[6:10], r[13:16] = eta, eta_dot, commands, vel_ned
        r[10], r[11], r[12] = supply, dt_s, 1.0 if learn else 0.0
        self._n += 1

    def row(self, i: int) -> np.ndarray:
        return self._chunks[i // CHUNK_ROWS][i % CHUNK_ROWS]

    def replay(self, fit, bandwidth_rad_s: float, forget_s: float) -> "Replay":
        """A cursor feeding the logged samples, oldest first, to ``fit`` (a laws/lag_fit.py ``LagFit``) through
        fresh :class:`Columns` (:meth:`Replay.advance`)."""
        return Replay(self, fit, Columns(bandwidth_rad_s), forget_s)


class Replay:
    """Feeds a log's samples to a fit a few at a time, so that catching up never stalls the loop: a fit started
    after N samples is fed N + (samples logged meanwhile) of them over the next steps (module docstring)."""

    def __init__(self, log: InputLog, fit, cols: Columns, forget_s: float) -> None:
        self.log, self.fit, self.cols, self.forget_s = log, fit, cols, forget_s
        self.next = 0

    def advance(self, max_samples: int) -> bool:
        """Feed up to ``max_samples`` more; True once every logged sample has been fed."""
        stop = min(len(self.log), self.next + max_samples)
        for i in range(self.next, stop):
            r = self.log.row(i)
            dt = float(r[11])
            x, w, omega, alpha = self.cols.step(r[0:3], r[3:6], r[13:16], dt)
            self.fit.feed(x, w, (r[6:10], float(r[10])), omega, dt, alpha, bool(r[12]), self.forget_s)
        self.next = stop
        return stop == len(self.log)
