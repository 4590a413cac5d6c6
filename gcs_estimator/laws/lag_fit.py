"""One lag grid's least squares for the commanded-output inertia identifier (laws/inertia_commanded.py): the
right-hand sides of its candidates, the Gram matrix of every learning row, and the separable solve.

Each sample the identifier hands over its lag-independent columns X (3 η rows: Y_f and the filtered
aerodynamic columns of the motion); :class:`LagFit` runs its candidates' motor lags on the commands
(laws/motor_response.py), maps the thrusts to H(τ_η) per candidate (the same filter and trapezoid as the
columns), adds the columns that need a thrust — the rotors' momentum S (q, p) and the total thrust T (e_x,
e_y), from its reference candidate's thrusts (the only one of a fit on a given lag; the configured lag's
nearest on a search grid) — and adds the used η rows [X, those, H(τ_η)] to its Gram (identification/normal_eq.py ``BlockGrams``, 0.5 s blocks, one group per η row).
:meth:`LagFit.solve` is identification/fits.py ``fit_rotational``'s: the profile cost and its refined minimum
(laws/lag_profile.py ``best_lag``), the η rows weighted by the inverse of their residual mean square (two
passes), the prior added to the normal equations, the block sandwich with the Gauss–Newton columns of the
lag for the covariance.

A fit started mid-flight (a finer grid around an estimate) waits ``warmup_s`` before its first row: its
right-side filters start as if the past had been constant, an error that must decay first.

Pure class; arrays in; no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_estimator.identification.normal_eq import BlockGrams, residual_vector, sandwich_cov, solve_columns
from gcs_estimator.laws.lag_profile import LagChoice, LagGrid, best_lag
from gcs_estimator.laws.motor_response import MotorResponse

__all__ = ["LagFit", "FitResult", "BLOCK_S", "MAX_BLOCKS"]

BLOCK_S = 0.5                # s of learning per Gram block (longer than the filtered residual's correlation)
MAX_BLOCKS = 64              # Gram blocks kept (then merged in pairs: normal_eq.BlockGrams)


@dataclass(frozen=True)
class FitResult:
    theta: np.ndarray          # (n_θ,)
    cov: np.ndarray            # (q, q): θ, then √τ_u and ρ when the lag was refined
    choice: LagChoice


class LagFit:
    """Rows and solve of one :class:`~gcs_estimator.laws.lag_profile.LagGrid` (module docstring)."""

    def __init__(self, grid: LagGrid, motors: MotorResponse, maps: tuple[np.ndarray, np.ndarray, int],
                 rows: np.ndarray, prior: tuple[np.ndarray, np.ndarray], warmup_s: float) -> None:
        self.grid = grid
        self.motors = motors                    # the grid's candidates, laws/motor_response.py
        # (n_motors, 3): τ_b = f @ this; (n_motors,): S = this @ √f; the reference candidate
        self._torque_map, self._spin, self._ref = maps
        self._idx = rows                        # the used η rows
        self._prior_mean, self._prior_var = prior
        self.n_theta = self._prior_mean.size
        self.n = self.n_theta + grid.size
        self.grams = BlockGrams(3, self.n, max_blocks=MAX_BLOCKS)
        self._total = np.zeros((3, self.n, self.n))          # Σ of the closed blocks (= grams.total(), kept)
        self._total_rows = np.zeros(3, dtype=np.int64)
        self._partial = np.zeros((3, self.n, self.n))
        self._partial_rows = np.zeros(3, dtype=np.int64)
        self._block_s = 0.0
        self.samples = 0
        self.learned_s = 0.0
        self.warmup_s = float(warmup_s)
        self.reset()

    def reset(self) -> None:
        """The right-side filters and motor lags start again (a gap, or the start); rows wait ``warmup_s``."""
        self.motors.reset()
        self._tf = self._te_prev = self._gf = self._ge_prev = None
        self.age_s = 0.0

    def feed(self, x_cols: np.ndarray, w_eta: np.ndarray, drive, omega, dt_s: float, alpha: float,
             learn: bool, forget_s: float) -> None:
        """One sample: the lag-independent columns (3, n_θ − 4), W_η, (commands, supply), the body rates ω, dt,
        the filter's α; adds the row when ``learn`` and warmed up (``forget_s``: the Gram's forgetting)."""
        commands, supply = drive
        f = self.motors.update(commands, dt_s, float(supply))                  # (K, n_motors) N
        tau_eta = (f @ self._torque_map) @ w_eta                                 # (K, 3) = W_ηᵀ τ_b
        fr = f[self._ref]
        spin, t = float(self._spin @ np.sqrt(np.maximum(fr, 0.0))), float(np.sum(fr))
        g = w_eta.T @ np.array([[spin * omega[1], 0.0, t, 0.0], [0.0, spin * omega[0], 0.0, t],
                                [0.0, 0.0, 0.0, 0.0]])                           # W_ηᵀ [S (q, p), T (e_x, e_y)]
        if self._tf is None:
            self._tf, self._gf = tau_eta.copy(), g.copy()
        else:
            hb = 0.5 * (1.0 - alpha)
            self._tf = alpha * self._tf + hb * (tau_eta + self._te_prev)
            self._gf = alpha * self._gf + hb * (g + self._ge_prev)
            self.age_s += dt_s
        self._te_prev, self._ge_prev = tau_eta, g
        if learn and self.age_s >= self.warmup_s:
            self._add(np.concatenate([x_cols, self._gf, self._tf.T], axis=1), dt_s, forget_s)

    def _add(self, x: np.ndarray, dt_s: float, forget_s: float) -> None:
        if not np.all(np.isfinite(x)):
            return
        xi = x[self._idx]
        self._partial[self._idx] += np.einsum("gi,gj->gij", xi, xi)
        self._partial_rows[self._idx] += 1
        self.samples += 1
        self.learned_s += dt_s
        self._block_s += dt_s
        if self._block_s >= BLOCK_S:
            if math.isfinite(forget_s):
                lam = math.exp(-self._block_s / forget_s)
                self.grams.grams = [g * lam for g in self.grams.grams]
                self._total *= lam
            self.grams.add_gram(self._partial, self._partial_rows)
            self._total += self._partial
            self._total_rows += self._partial_rows
            self._partial = np.zeros_like(self._partial)
            self._partial_rows = np.zeros_like(self._partial_rows)
            self._block_s = 0.0

    def _prior_gram(self) -> np.ndarray:
        """The prior as extra normal-equation terms (each right-side column carries the prior mean)."""
        n, m = self.n_theta, self.n
        g = np.zeros((m, m))
        r = 1.0 / self._prior_var
        g[:n, :n] = np.diag(r)
        g[:n, n:] = (r * self._prior_mean)[:, None]
        g[n:, :n] = g[:n, n:].T
        g[n:, n:] = float(self._prior_mean @ (r * self._prior_mean))
        return g

    def solve(self, nominal_std: float) -> FitResult | None:
        """θ, its covariance and the lag from every row so far; None with too few rows. ``nominal_std``: the
        residual std of the first pass's weights."""
        g3, rows = self._total + self._partial, self._total_rows + self._partial_rows
        n = self.n_theta
        if rows.sum() < 4 * n:
            return None
        prior = self._prior_gram()
        params = np.arange(n)
        used = rows > 0
        w = np.where(used, 1.0 / nominal_std ** 2, 0.0)
        for _ in range(2):                         # weights from the residuals of the previous pass
            gram = np.tensordot(w, g3, axes=1) + prior
            choice = best_lag(gram, params, n, self.grid)
            target = np.concatenate([np.zeros(n), choice.weights])
            theta, _ = solve_columns(gram, params, target)
            v = residual_vector(self.n, params, theta, target)
            ms = (g3 @ v) @ v / np.maximum(rows, 1)
            w = np.where(used, 1.0 / np.maximum(ms, 1e-12 * max(float(ms.max()), 1e-300)), 0.0)
        gram = np.tensordot(w, g3, axes=1) + prior
        theta, _ = solve_columns(gram, params, target)
        v = residual_vector(self.n, params, theta, target)
        jac = np.zeros((self.n, n + len(choice.d_weights)))
        jac[params, np.arange(n)] = 1.0
        for c, dw in enumerate(choice.d_weights):  # Gauss–Newton columns of √τ_u and ρ
            jac[n:, n + c] = -dw
        blocks = self.grams.weighted_blocks(w)
        if self._partial_rows.sum() > 0:
            blocks = np.concatenate([blocks, np.tensordot(w, self._partial, axes=1)[None]])
        cov, _ = sandwich_cov(gram, blocks, jac, v, int(rows.sum()))
        return FitResult(theta, cov, choice)

    def right_side(self, weights: np.ndarray, theta_thrust: np.ndarray) -> np.ndarray:
        """H(τ_η) (3,) of the combination ``weights`` over the candidates at the last sample, less the thrust
        columns times their parameters ``theta_thrust`` (4,)."""
        return np.zeros(3) if self._tf is None else weights @ self._tf - self._gf @ theta_thrust
