"""One recursive-least-squares step for k ≤ 3 measurement rows and 3 parameters, in two twins.

The step of the lag-aware inertia identifier (laws/inertia.py ``LagAwareIdentifier``): K = P Yᵀ (Y P Yᵀ +
r I)⁻¹, p̂ ← clip(p̂ + K e) with e = τ − Y p̂, P ← P − K Y P, symmetrised. :func:`rls_step` is the readable
numpy form (``LagAwareIdentifier.update``); :func:`rls_step_compiled` the same operations in place on arrays,
compiled with numba, with the k×k inverse in closed form (``update_fast``, the per-step path; it pays:
bench/bench_fast_paths.py, "identifier"); tests/test_law_fastpath.py checks the two equal. Pure functions; no I/O.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from gcs_estimator.laws.projection import ParameterBox, project_point

__all__ = ["rls_step", "rls_step_compiled", "small_inverse"]


def rls_step(p_hat: np.ndarray, p: np.ndarray, y: np.ndarray, t: np.ndarray, r_var: float,
             bounds: ParameterBox) -> tuple[np.ndarray, np.ndarray]:
    """(p̂⁺, P⁺) from p̂ (3,), P (3, 3), rows y (k, 3), targets t (k,), the measurement variance r and the
    box p̂ is projected onto."""
    # e = τ − Y p̂ (a priori residual, the prediction error)
    e = t - y @ p_hat
    py = p @ y.T
    k = py @ np.linalg.inv(y @ py + r_var * np.eye(y.shape[0]))
    p_hat = project_point(p_hat + k @ e, bounds)
    p = p - k @ py.T
    return p_hat, 0.5 * (p + p.T)


@njit(cache=True)
def rls_step_compiled(ph, p, y, t, r_var, box) -> None:
    """:func:`rls_step` in place, compiled (numba, no fastmath): p̂ ph (3,) and P p (3, 3) from rows y (k, 3),
    targets t (k,), the measurement variance r and box = (lower (3,), upper (3,)) that p̂ is clipped to. The
    k×k inverse (k ≤ 3) in closed form (:func:`small_inverse`)."""
    lo, hi = box
    k = y.shape[0]
    e = np.empty(k)
    py = np.empty((k, 3))               # row j: P y_jᵀ (column j of P Yᵀ)
    for j in range(k):
        e[j] = t[j] - (y[j, 0] * ph[0] + y[j, 1] * ph[1] + y[j, 2] * ph[2])
        for i in range(3):
            py[j, i] = p[i, 0] * y[j, 0] + p[i, 1] * y[j, 1] + p[i, 2] * y[j, 2]
    s = np.empty((k, k))
    for j in range(k):
        for m in range(k):
            s[j, m] = y[j, 0] * py[m, 0] + y[j, 1] * py[m, 1] + y[j, 2] * py[m, 2] + (r_var if j == m else 0.0)
    si = small_inverse(s)
    # K = P Yᵀ S⁻¹ (rows kc_j = column K_j), p̂ ← clip(p̂ + K e), P ← P − K (P Yᵀ)ᵀ, symmetrised
    kc = np.zeros((k, 3))
    for j in range(k):
        for m in range(k):
            for i in range(3):
                kc[j, i] += py[m, i] * si[m, j]
    d = np.zeros(3)
    for j in range(k):
        for i in range(3):
            d[i] += kc[j, i] * e[j]
            for c in range(3):
                p[i, c] -= kc[j, i] * py[j, c]
    for i in range(3):
        ph[i] = min(max(ph[i] + d[i], lo[i]), hi[i])
    n01, n02, n12 = 0.5 * (p[0, 1] + p[1, 0]), 0.5 * (p[0, 2] + p[2, 0]), 0.5 * (p[1, 2] + p[2, 1])
    p[0, 1], p[1, 0], p[0, 2], p[2, 0], p[1, 2], p[2, 1] = n01, n01, n02, n02, n12, n12


@njit(cache=True)
def small_inverse(s):
    """S⁻¹ of a k×k matrix (k = 1, 2, 3) in closed form (cofactors over the determinant)."""
    k = s.shape[0]
    out = np.empty((k, k))
    if k == 1:
        out[0, 0] = 1.0 / s[0, 0]
    elif k == 2:
        d = s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0]
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = s[1, 1] / d, -s[0, 1] / d, -s[1, 0] / d, s[0, 0] / d
    else:
        s00, s01, s02, s10, s11, s12, s20, s21, s22 = (s[0, 0], s[0, 1], s[0, 2], s[1, 0], s[1, 1], s[1, 2],
                                                       s[2, 0], s[2, 1], s[2, 2])
        c = ((s11 * s22 - s12 * s21, s02 * s21 - s01 * s22, s01 * s12 - s02 * s11),
             (s12 * s20 - s10 * s22, s00 * s22 - s02 * s20, s02 * s10 - s00 * s12),
             (s10 * s21 - s11 * s20, s01 * s20 - s00 * s21, s00 * s11 - s01 * s10))
        d = s00 * c[0][0] + s01 * c[1][0] + s02 * c[2][0]
        for i in range(3):
            for j in range(3):
                out[i, j] = c[i][j] / d
    return out


@njit(cache=True)
def identifier_step(ph, p, yf, tf, idx, box, k, out):
    """laws/inertia.py ``LagAwareIdentifier.update_fast``'s learning step, in place on p̂ ph (3,) and P p (3, 3):
    rows `idx` of (Y_f (3, 3), τ_f (3,)), one :func:`rls_step_compiled`, then forgetting while P stays below
    its prior; `k` = (r, λ (≤ 0: none), the prior's trace). `out` = (Y rows (n, 3), their τ_f (n,), residuals
    τ − Y p̂⁺ (n,)), filled. Returns False, with p̂ and P unchanged, when a used row holds a non-finite value."""
    r_var, lam, p_max_trace = k
    ys, ts, resid = out
    n = idx.shape[0]
    ok = True
    for j in range(n):
        i = idx[j]
        ts[j] = tf[i]
        ok = ok and math.isfinite(ts[j])
        for c in range(3):
            ys[j, c] = yf[i, c]
            ok = ok and math.isfinite(ys[j, c])
    if not ok:
        return False
    rls_step_compiled(ph, p, ys, ts, r_var, box)
    # Forget only while P is below its prior: unexcited directions must not wind up.
    if lam > 0.0 and (p[0, 0] + p[1, 1] + p[2, 2]) / lam <= p_max_trace:
        for i in range(3):
            for c in range(3):
                p[i, c] = p[i, c] / lam
    for j in range(n):
        resid[j] = ts[j] - (ys[j, 0] * ph[0] + ys[j, 1] * ph[1] + ys[j, 2] * ph[2])
    return True
