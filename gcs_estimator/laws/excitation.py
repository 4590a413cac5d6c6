"""Excitation measure and per-parameter validity for a linear-in-the-parameters model τ = Y p.

Works on any regressor rows: the filtered regressor Y_f of the lag-aware identifier
(:mod:`gcs_estimator.laws.filtered_regressor`) with τ_f, or the eq. (6) regressor Y.

Windowed (exponentially forgetting, time constant T) information:

    S_k = λ S_{k−1} + Y_kᵀ Y_k,        λ = exp(−dt/T)          (sum over samples, rows masked)
    ∫ Yᵀ Y dt ≈ Σ λ^{k−i} Y_iᵀ Y_i dt_i                            (:meth:`information_matrix`)

and the residual variance σ̂² = exponentially weighted mean of (τ − Y p̂)² per used row (its own,
shorter window ``residual_window_s``: it is a noise level and must forget the large residuals of the
first samples, before p̂ converged). With white residuals, cov(p̂_LS) = σ̂² S⁻¹. Residuals of
filtered signals are correlated, so the covariance is inflated by the long-run variance ratio

    κ = S_e(0) / σ̂²  (samples per independent sample),  estimated as
    κ = mean((H_b e)²) / (σ̂² (1 − α_b)/(1 + α_b)),   H_b: y = α_b y + (1 − α_b) e,  α_b = e^{−dt/T_b}

(for white e, var(H_b e) = σ² (1 − α_b)/(1 + α_b), so κ = 1; for correlated e, var(H_b e) picks up the
low-frequency density when T_b = ``correlation_window_s`` is long against the correlation time).
κ is clipped to [1, ``kappa_max``].

Per-parameter validity: std_j = sqrt(κ σ̂² (S⁻¹)_jj), valid_j ⇔ std_j / |p̂_j| < threshold
(and at least ``min_samples`` samples seen). A parameter that the motion does not reach (Ixx in
a pitch-only run on the rig: its column of Y is zero up to noise) has (S⁻¹)_jj huge and comes out
invalid; this is the identifiability of docs/model-notes.md, measured rather than assumed.

One path, numpy: a plain-float twin of :meth:`ExcitationMonitor.update` was measured not to pay
(bench/bench_fast_paths.py: 1.3×, 3 µs per step) and removed. The read-outs (inverse, eigenvalues) are
computed only when asked — the service asks for the std every 25 steps (flight.py) and for validity about
once per second — never per step.

Pure class; no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from gcs_estimator.config.experiment import InertiaIdentifierSection as _I

__all__ = ["ExcitationConfig", "ExcitationMonitor"]


@dataclass(frozen=True)
class ExcitationConfig:
    # window_s and rel_std_threshold: laws/inertia.py passes [inertia.identifier]'s (the defaults are
    # the schema's); the other fields are this monitor's own constants (in no configuration file)
    window_s: float = _I.forgetting_time_s  # s, forgetting time constant T of the window, (0, inf]
    rel_std_threshold: float = _I.rel_std_threshold     # 1, valid when std/|p̂| below this, (0, 1]
    residual_window_s: float = 2.0          # s, forgetting time of σ̂² and κ, > 0
    correlation_window_s: float = 1.0       # s, T_b of the long-run-variance filter, > 0
    kappa_max: float = 1000.0               # 1, bound on the correlation inflation κ, ≥ 1
    min_samples: int = 250                  # samples before any parameter can be valid, ≥ 1
    n_params: int = 3                       # columns of Y (Ixx, Iyy, Izz)

    def __post_init__(self) -> None:
        if not (self.window_s > 0.0):
            raise ValueError(f"ExcitationConfig.window_s = {self.window_s!r} must be > 0 (inf = no forgetting)")
        if not (0.0 < self.rel_std_threshold <= 1.0):
            raise ValueError(f"ExcitationConfig.rel_std_threshold = {self.rel_std_threshold!r} must be in (0, 1]")
        for name in ("residual_window_s", "correlation_window_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"ExcitationConfig.{name} = {v!r} must be finite and > 0")
        if not (self.kappa_max >= 1.0):
            raise ValueError(f"ExcitationConfig.kappa_max = {self.kappa_max!r} must be >= 1")
        if not (self.min_samples >= 1):
            raise ValueError(f"ExcitationConfig.min_samples = {self.min_samples!r} must be >= 1")
        if not (self.n_params >= 1):
            raise ValueError(f"ExcitationConfig.n_params = {self.n_params!r} must be >= 1")


@njit(cache=True)
def _accumulate(s, info, eb, y, e, k):
    """In place, `k` = (λ, dt, α_b): S ← λ S + YᵀY, info ← λ info + YᵀY dt, e_b ← α_b e_b + (1 − α_b) e.
    Returns (e·e, e_b·e_b), or (−1, −1) with nothing changed when y or e holds a non-finite value.
    Compiled (numba, no fastmath)."""
    lam, dt, ab = k
    rows, n = y.shape
    for j in range(rows):
        if not math.isfinite(e[j]):
            return -1.0, -1.0
        for a in range(n):
            if not math.isfinite(y[j, a]):
                return -1.0, -1.0
    for a in range(n):
        for b in range(n):
            acc = 0.0
            for j in range(rows):
                acc += y[j, a] * y[j, b]
            s[a, b] = lam * s[a, b] + acc
            info[a, b] = lam * info[a, b] + acc * dt
    ee = bb = 0.0
    for j in range(rows):
        eb[j] = ab * eb[j] + (1.0 - ab) * e[j]
        ee += e[j] * e[j]
        bb += eb[j] * eb[j]
    return ee, bb


class ExcitationMonitor:
    """Windowed information matrix, residual variance, and per-parameter validity."""

    def __init__(self, config: ExcitationConfig = ExcitationConfig()) -> None:
        self.config = config
        n = config.n_params
        self._s = np.zeros((n, n))          # Σ λ YᵀY (per sample)
        self._info = np.zeros((n, n))       # Σ λ YᵀY dt ≈ ∫ YᵀY dt
        self._r2 = 0.0                      # Σ λ_r residual² (per used row)
        self._b2 = 0.0                      # Σ λ_r (H_b residual)²
        self._w = 0.0                       # Σ λ_r (rows)
        self._eb = None                     # H_b residual (per row)
        self._kappa_white = 0.0             # Σ λ_r (1 − α_b)/(1 + α_b) per row: var(H_b e)/σ² if white
        self.samples = 0

    def update(self, y_rows, residual_rows, dt_s: float) -> None:
        """Add one sample: y_rows (k, n) regressor rows (masked), residual_rows (k,) = τ − Y p̂."""
        y = np.atleast_2d(np.asarray(y_rows, dtype=float))
        e = np.atleast_1d(np.asarray(residual_rows, dtype=float))
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s = {dt_s!r} must be finite and > 0")
        if y.shape[0] == 0:
            return
        cfg = self.config
        lam = math.exp(-dt_s / cfg.window_s) if math.isfinite(cfg.window_s) else 1.0
        # σ̂² and κ on their own (shorter) window
        lam_r = math.exp(-dt_s / cfg.residual_window_s)
        ab = math.exp(-dt_s / cfg.correlation_window_s)
        if self._eb is None or self._eb.shape != e.shape:
            self._eb = np.zeros_like(e)
        ee, bb = _accumulate(self._s, self._info, self._eb, y, e, (lam, dt_s, ab))
        if ee < 0.0:
            return  # a non-finite sample carries no information; the link layer should have rejected it
        self._r2 = lam_r * self._r2 + ee
        self._b2 = lam_r * self._b2 + bb
        self._kappa_white = lam_r * self._kappa_white + e.size * (1.0 - ab) / (1.0 + ab)
        self._w = lam_r * self._w + float(e.size)
        self.samples += 1

    # --- read-outs ------------------------------------------------------------------------
    def information_matrix(self) -> np.ndarray:
        """∫ Yᵀ Y dt over the window (units of Y² · s)."""
        return self._info.copy()

    def min_eigenvalue(self) -> float:
        """Smallest eigenvalue of :meth:`information_matrix` (0 when a direction is unexcited)."""
        return float(np.linalg.eigvalsh(self._info)[0])

    def residual_variance(self) -> float:
        """σ̂², the weighted mean squared residual per row (τ units²); NaN before any sample."""
        return self._r2 / self._w if self._w > 0.0 else math.nan

    def correlation_inflation(self) -> float:
        """κ ∈ [1, kappa_max]: residual long-run variance over its variance (1 for white residuals)."""
        if self._r2 <= 0.0 or self._kappa_white <= 0.0:
            return 1.0
        k = (self._b2 / self._kappa_white) / (self._r2 / self._w)
        return float(min(max(k, 1.0), self.config.kappa_max))

    def noise_scale(self) -> float:
        """κ σ̂²: the per-sample residual variance that makes σ̂² S⁻¹ honest for correlated residuals."""
        return self.correlation_inflation() * self.residual_variance()

    def covariance(self) -> np.ndarray:
        """κ σ̂² S⁻¹ (parameter units²); huge on the diagonal for unexcited directions."""
        n = self.config.n_params
        if self.samples == 0:
            return np.full((n, n), math.inf)
        # Regularize at 1e-12 of the trace: a zero column gives a huge, finite std.
        s_mat = self._s
        scale = max(float(np.trace(s_mat)), 1e-300)
        s_inv = np.linalg.inv(s_mat + 1e-12 * scale * np.eye(n))
        return self.noise_scale() * s_inv

    def std(self) -> np.ndarray:
        """Per-parameter standard deviation (parameter units)."""
        return np.sqrt(np.clip(np.diag(self.covariance()), 0.0, math.inf))

    def relative_std(self, p_hat) -> np.ndarray:
        """std_j / |p̂_j| (inf where p̂_j = 0)."""
        p = np.abs(np.asarray(p_hat, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = self.std() / p
        return np.where(np.isfinite(r), r, math.inf)

    def valid(self, p_hat) -> np.ndarray:
        """Bool per parameter: enough samples and std/|p̂| below the threshold."""
        if self.samples < self.config.min_samples:
            return np.zeros(self.config.n_params, dtype=bool)
        return self.relative_std(p_hat) < self.config.rel_std_threshold
