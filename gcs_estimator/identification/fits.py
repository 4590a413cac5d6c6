"""The two fits, from accumulated Gram matrices (regressor.py builds the rows, normal_eq.py folds them).

Rotational — separable least squares: the model is linear in p = (I/T, D/T, b) for a given motor time
constant τ and nonlinear in τ. The right side is known on a grid of τ (one target column each), so the
profile cost J(τ) = min_p |A p − y(τ)|² is computed for every grid point from the same Gram matrix; the
minimum is refined between its neighbours with y(τ) interpolated (quadratic Lagrange in s = √τ, the
grid's uniform coordinate). The three axes are stacked and weighted by the inverse of their residual
variance (two passes). The covariance of (p, τ) is the block sandwich of normal_eq.sandwich_cov with
the Gauss–Newton Jacobian [A, −∂y/∂τ].

Translational — one parameter k = T_max / m in −f_z = k·Σ f(τ), at the rotational fit's τ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from gcs_estimator.identification.normal_eq import BlockGrams, residual_vector, sandwich_cov, solve_columns
from gcs_estimator.identification.regressor import N_PARAMS


def tau_grid(tau_max_s: float = 0.25, n: int = 41) -> np.ndarray:
    """τ_k = τ_max·(k/(n−1))²: uniform in s = √τ, dense where small lags need resolution."""
    return tau_max_s * (np.arange(n) / (n - 1)) ** 2


def lagrange3(s: float, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights (3,) of the quadratic through three nodes at s, and their derivatives d/ds."""
    w, dw = np.empty(3), np.empty(3)
    for i in range(3):
        o = [j for j in range(3) if j != i]
        den = (nodes[i] - nodes[o[0]]) * (nodes[i] - nodes[o[1]])
        w[i] = (s - nodes[o[0]]) * (s - nodes[o[1]]) / den
        dw[i] = ((s - nodes[o[0]]) + (s - nodes[o[1]])) / den
    return w, dw


@dataclass(frozen=True)
class RotationalFit:
    p: np.ndarray              # (9,) a_x..a_z (I/T, m·s²), d_x..d_z (D/T, m·s), b_x..b_z (m)
    std: np.ndarray            # (9,) standard deviations (block sandwich)
    tau_s: float               # s, motor time constant used (fitted or given)
    tau_std_s: float           # s, NaN when τ was not fitted or sits at a grid bound
    tau_fitted: bool
    tau_at_bound: bool         # the profile minimum is the first or last grid point
    target_weights: np.ndarray # (K,) y(τ) = Σ w_k y(τ_k): for the translational fit and the traces
    axis_weights: np.ndarray   # (3,) 1 / residual mean square per axis
    rows: np.ndarray           # (3,) rows used per axis
    r2: np.ndarray             # (3,) fraction of the (filtered) torque the fit explains
    std_ratio: np.ndarray      # (3,) sandwich / textbook std of a_j: >> 1 = misfit that varies along the flight
    profile_tau_s: np.ndarray  # (K,) grid
    profile_cost: np.ndarray   # (K,) weighted residual sum of squares J(τ_k)


def tau_targets(K: int, fixed: dict[int, float], n_params: int = N_PARAMS) -> np.ndarray:
    """(K, n) target combinations: y(τ_k) minus the fixed parameters' columns (the columns: ``n_params``
    parameters, then the K right-hand sides)."""
    t = np.zeros((K, n_params + K))
    t[np.arange(K), n_params + np.arange(K)] = 1.0
    for col, val in fixed.items():
        t[:, col] -= val
    return t


def profile_costs(G: np.ndarray, P: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """J(τ_k) = min over the parameters P of the residual sum of squares for each target row, from G."""
    A = G[np.ix_(P, P)]
    Ainv_b = np.linalg.lstsq(A, G[P] @ targets.T, rcond=None)[0]          # (q, K)
    yy = np.einsum("ki,ij,kj->k", targets, G, targets)
    return yy - np.einsum("qk,qk->k", G[P] @ targets.T, Ainv_b)


def refine_min(G, P, targets, s_grid, i) -> tuple[float, np.ndarray, np.ndarray]:
    """Best s in [s_{i−1}, s_{i+1}] → (s, target (n,), d target / ds (n,))."""
    nodes, T3 = s_grid[i - 1:i + 2], targets[i - 1:i + 2]
    r = minimize_scalar(lambda s: solve_columns(G, P, lagrange3(s, nodes)[0] @ T3)[1],
                        bounds=(nodes[0], nodes[2]), method="bounded", options={"xatol": 1e-7})
    s = float(r.x)
    w, dw = lagrange3(s, nodes)
    return s, w @ T3, dw @ T3


UNEXCITED_AXIS_WEIGHT = 1e-6   # relative weight of an axis the flight does not excite (see fit_rotational)


def fit_rotational(grams: BlockGrams, tau_grid_s: np.ndarray, fixed: dict[int, float] | None = None,
                   fit_tau: bool = True, excited: np.ndarray | None = None) -> RotationalFit | None:
    """Separable least squares over the τ grid. ``fixed``: parameter index → value (e.g. given damping).
    ``excited`` (3,) bool: when some axes are excited and others not, the others get a weight
    UNEXCITED_AXIS_WEIGHT times their residual weight — still fitted, but without a say in τ: the
    torque of an axis flown only by its rate controller is the controller's function of the measured
    rate, and its best "lag" is the controller's, not the motors' (a single-axis excitation otherwise
    ends at the τ grid's bound). None when no axis has enough rows."""
    fixed = dict(fixed or {})
    G3, rows = grams.total()
    K = tau_grid_s.size
    P = np.array([j for j in range(N_PARAMS) if j not in fixed])
    if rows.min() <= 4 * N_PARAMS:
        return None
    targets = tau_targets(K, fixed)
    mid = targets[K // 2]
    w = rows / np.maximum(np.einsum("i,gij,j->g", mid, G3, mid), 1e-300)
    s_grid = np.sqrt(tau_grid_s)
    for _ in range(2):                              # weights from the residuals of the previous pass
        G = np.einsum("g,gij->ij", w, G3)
        cost = profile_costs(G, P, targets)
        i = int(np.argmin(cost)) if fit_tau else 0
        at_bound = fit_tau and (i == 0 or i == K - 1)
        if fit_tau and not at_bound:
            s, target, dtarget = refine_min(G, P, targets, s_grid, i)
        else:
            s, target, dtarget = s_grid[i], targets[i], None
        p, _ = solve_columns(G, P, target)
        v = residual_vector(G.shape[0], P, p, target)
        ms = np.einsum("i,gij,j->g", v, G3, v) / rows
        w = 1.0 / np.maximum(ms, 1e-12 * max(float(ms.max()), 1e-300))   # an exact axis must not swamp the rest
        if excited is not None and np.any(excited) and not np.all(excited):
            w = np.where(excited, w, UNEXCITED_AXIS_WEIGHT * w)
    G = np.einsum("g,gij->ij", w, G3)
    p, _ = solve_columns(G, P, target)
    v = residual_vector(G.shape[0], P, p, target)
    M = np.zeros((G.shape[0], P.size + (dtarget is not None)))
    M[P, np.arange(P.size)] = 1.0
    if dtarget is not None:
        M[:, -1] = -dtarget
    cov, classical = sandwich_cov(G, grams.weighted_blocks(w), M, v, int(rows.sum()))
    var = np.diag(cov)
    std = np.zeros(N_PARAMS)
    std[P] = np.sqrt(var[:P.size])
    pfull = np.array([fixed.get(j, 0.0) for j in range(N_PARAMS)])
    pfull[P] = p
    tau = float(s * s)
    tau_std = float(2.0 * s * math.sqrt(var[-1])) if dtarget is not None else math.nan
    tss = np.array([target @ G3[g] @ target - (G3[g][6 + g] @ target) ** 2 / rows[g] for g in range(3)])
    rss = np.einsum("i,gij,j->g", v, G3, v)
    ratio = np.full(3, math.nan)
    for j in range(3):
        if j in P:
            k = int(np.flatnonzero(P == j)[0])
            ratio[j] = math.sqrt(cov[k, k] / classical[k, k]) if classical[k, k] > 0 else math.nan
    kw = target[N_PARAMS:].copy()
    return RotationalFit(p=pfull, std=std, tau_s=tau, tau_std_s=tau_std, tau_fitted=bool(fit_tau),
                         tau_at_bound=bool(at_bound), target_weights=kw, axis_weights=w, rows=rows,
                         r2=1.0 - rss / np.maximum(tss, 1e-300), std_ratio=ratio,
                         profile_tau_s=tau_grid_s.copy(), profile_cost=cost)


@dataclass(frozen=True)
class TranslationalFit:
    k: float          # T_max / m, N/kg (per unit Σ thrust fraction)
    k_std: float
    rows: int
    tau_s: float      # s, the motor time constant the lift was evaluated at


def fit_translational(grams: BlockGrams, target_weights: np.ndarray, tau_s: float) -> TranslationalFit | None:
    """−f_z = k·Σf(τ): k and its block-sandwich std. None without enough rows."""
    G1, rows = grams.total()
    G, n = G1[0], int(rows[0])
    if n <= 10:
        return None
    m = np.concatenate([[0.0], np.asarray(target_weights, dtype=float)])
    e0 = np.zeros_like(m)
    e0[0] = 1.0
    den = m @ G @ m
    if not den > 0.0:
        return None
    k = float(m @ G @ e0 / den)
    v = -e0 + k * m
    cov, _ = sandwich_cov(G, grams.weighted_blocks(np.ones(1)), m[:, None], v, n)
    return TranslationalFit(k=k, k_std=float(math.sqrt(cov[0, 0])), rows=n, tau_s=float(tau_s))
