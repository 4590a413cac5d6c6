"""The motor-lag candidates of the commanded-output inertia identifier (laws/inertia_commanded.py) and the
separable least-squares search over them: the passive pipeline's method (identification/fits.py: a grid of
lags, one right-hand side each, the profile cost read off one Gram matrix, its minimum refined between
neighbours with the right side interpolated by quadratic Lagrange weights), in two dimensions.

A candidate is a spin-up time constant τ_u and a spin-down one τ_d = ρ τ_u (a rotor without active braking
slows down more slowly than it speeds up: laws/motor_response.py). The grid: √τ_u uniform (fits.tau_grid),
ρ on RATIOS. The refinement minimises the profile cost over (√τ_u, ρ) in the 3 × 3 neighbourhood of the grid
minimum (a dense grid, narrowed three times), the right side the product of the two Lagrange interpolations; its derivatives in √τ_u and ρ are the
Gauss–Newton columns of the uncertainty (normal_eq.sandwich_cov). A minimum at the first or last τ_u of the
grid is "at a bound" (the lag is not resolved: the caller holds its estimates back); ρ at an end of RATIOS is
clamped there. ``LagGrid.given`` is the single candidate of a known lag (nothing searched); ``LagGrid.local``
a fine 5 × 5 grid around an estimate (the quadratic interpolation over the coarse grid's wide cells costs up to
~1 % of an inertia whose torque is large and lag-sensitive — the yaw of a small racer — so the identifier
searches the coarse grid, then fits again on a local one: laws/inertia_commanded.py).

Pure code; no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_estimator.identification.fits import lagrange3, profile_costs, tau_grid, tau_targets

__all__ = ["RATIOS", "UP_MAX_S", "UP_POINTS", "LOCAL_STEP", "LOCAL_RATIO_STEP", "LagGrid", "LagChoice", "best_lag", "lag_std"]

RATIOS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)    # τ_d / τ_u
UP_MAX_S = 0.1                              # s, the last τ_u of the grid
UP_POINTS = 9
LOCAL_POINTS = 5                            # per axis of a local grid
LOCAL_STEP = 0.08                           # relative step of √τ_u on a local grid (±16 % of τ_u per node)
LOCAL_RATIO_STEP = 0.15                     # step of ρ on a local grid
MIN_RATIO = 0.25


@dataclass(frozen=True)
class LagGrid:
    """K candidates (τ_u, τ_d), index k = i·n_ratio + j for τ_u node i and ratio node j."""
    tau_up_s: np.ndarray       # (K,)
    tau_down_s: np.ndarray     # (K,)
    s_nodes: np.ndarray        # (n_up,) √τ_u
    r_nodes: np.ndarray        # (n_ratio,)

    @property
    def size(self) -> int:
        return int(self.tau_up_s.size)

    @property
    def searched(self) -> bool:
        return self.size > 1

    @classmethod
    def identified(cls, up_max_s: float = UP_MAX_S, up_points: int = UP_POINTS, ratios=RATIOS) -> "LagGrid":
        up = tau_grid(up_max_s, up_points)
        r = np.asarray(ratios, dtype=float)
        return cls(np.repeat(up, r.size), np.repeat(up, r.size) * np.tile(r, up.size), np.sqrt(up), r)

    @classmethod
    def given(cls, tau_up_s: float, tau_down_s: float | None = None) -> "LagGrid":
        d = tau_up_s if tau_down_s is None else tau_down_s
        return cls(np.array([float(tau_up_s)]), np.array([float(d)]), np.sqrt([float(tau_up_s)]),
                   np.array([d / tau_up_s if tau_up_s > 0 else 1.0]))

    @classmethod
    def local(cls, tau_up_s: float, ratio: float, points: int = LOCAL_POINTS) -> "LagGrid":
        """A fine grid centred on (τ_u, ρ): √τ_u × (1 + LOCAL_STEP·k), ρ + LOCAL_RATIO_STEP·k, k = −2..2 (ρ kept
        above MIN_RATIO): its interpolation error is small where the coarse grid's was not."""
        k = np.arange(points) - (points - 1) // 2
        s = math.sqrt(max(tau_up_s, 1e-4)) * (1.0 + LOCAL_STEP * k)
        r = max(ratio, MIN_RATIO + LOCAL_RATIO_STEP * ((points - 1) // 2)) + LOCAL_RATIO_STEP * k
        up = s * s
        return cls(np.repeat(up, r.size), np.repeat(up, r.size) * np.tile(r, up.size), s, r)

    @property
    def center(self) -> tuple[float, float]:
        """(√τ_u, ρ) at the middle node."""
        return float(self.s_nodes[self.s_nodes.size // 2]), float(self.r_nodes[self.r_nodes.size // 2])

    def nearest(self, tau_up_s: float, tau_down_s: float) -> int:
        """The candidate closest to (τ_u, τ_d) (relative distance)."""
        du = (self.tau_up_s - tau_up_s) / max(tau_up_s, 1e-3)
        dd = (self.tau_down_s - tau_down_s) / max(tau_down_s, 1e-3)
        return int(np.argmin(du * du + dd * dd))


@dataclass(frozen=True)
class LagChoice:
    """The lag the fit chose: the right-side combination over the candidates and its derivatives."""
    weights: np.ndarray        # (K,) Σ = 1
    d_weights: tuple           # (K,) arrays: ∂weights/∂√τ_u, ∂weights/∂ρ (empty: not refined)
    s: float                   # √τ_u
    ratio: float               # ρ = τ_d / τ_u
    at_bound: bool             # τ_u at the first or last grid point

    @property
    def tau_up_s(self) -> float:
        return self.s * self.s

    @property
    def tau_down_s(self) -> float:
        return self.ratio * self.s * self.s


def _local(s: float, r: float, i: int, j: int, grid: LagGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w, ∂w/∂s, ∂w/∂r) over the 3 × 3 candidates around (i, j): lagrange3 in √τ_u × lagrange3 in ρ."""
    ws, dws = lagrange3(s, grid.s_nodes[i - 1:i + 2])
    wr, dwr = lagrange3(r, grid.r_nodes[j - 1:j + 2])
    return np.outer(ws, wr).ravel(), np.outer(dws, wr).ravel(), np.outer(ws, dwr).ravel()


def _spread(local: np.ndarray, idx: np.ndarray, k: int) -> np.ndarray:
    out = np.zeros(k)
    out[idx] = local
    return out


def _lagrange_rows(x: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """(len(x), 3) lagrange3 weights at each x (vectorised)."""
    out = np.empty((x.size, 3))
    for a in range(3):
        o = [b for b in range(3) if b != a]
        out[:, a] = (x - nodes[o[0]]) * (x - nodes[o[1]]) / ((nodes[a] - nodes[o[0]]) * (nodes[a] - nodes[o[1]]))
    return out


def _minimise(q: np.ndarray, s_nodes, r_nodes, lo, hi, points: int = 41, rounds: int = 3) -> tuple[float, float]:
    """argmin over the box [lo, hi] of wᵀ q w, w(s, r) = lagrange3(s) ⊗ lagrange3(r): a dense grid, then the
    same grid on the ±1-cell box around its best point, ``rounds`` times (cheap: q is 9 × 9)."""
    lo_s, lo_r = lo
    hi_s, hi_r = hi
    best = (0.5 * (lo_s + hi_s), 0.5 * (lo_r + hi_r))
    for _ in range(rounds):
        ss, rr = np.linspace(lo_s, hi_s, points), np.linspace(lo_r, hi_r, points)
        ws, wr = _lagrange_rows(ss, s_nodes), _lagrange_rows(rr, r_nodes)
        w = (ws[:, None, :, None] * wr[None, :, None, :]).reshape(points, points, 9)
        cost = np.sum((w @ q) * w, axis=-1)
        a, b = np.unravel_index(int(np.argmin(cost)), cost.shape)
        best = (float(ss[a]), float(rr[b]))
        ds, dr = (hi_s - lo_s) / (points - 1), (hi_r - lo_r) / (points - 1)
        lo_s, hi_s = max(lo[0], best[0] - ds), min(hi[0], best[0] + ds)
        lo_r, hi_r = max(lo[1], best[1] - dr), min(hi[1], best[1] + dr)
    return best


def best_lag(gram: np.ndarray, params: np.ndarray, n_params: int, grid: LagGrid) -> LagChoice:
    """The candidate combination minimising the least-squares cost of ``gram`` (columns: ``n_params``
    parameters, then one right side per candidate), refined as the module docstring says.

    The cost of a right side combination w is wᵀ Q w with Q the Schur complement of the parameter block over
    the right-side columns (what ``normal_eq.solve_columns`` would return, without solving per trial point):
    computed once for the 3 × 3 neighbourhood, so the refinement costs nothing but quadratic forms."""
    if not grid.searched:
        return LagChoice(np.ones(1), (), float(grid.s_nodes[0]), float(grid.r_nodes[0]), False)
    nr, k = grid.r_nodes.size, grid.size
    cost = profile_costs(gram, params, tau_targets(k, {}, n_params))
    i, j = divmod(int(np.argmin(cost)), nr)
    if i == 0 or i == grid.s_nodes.size - 1:
        unit = np.zeros(k)
        unit[i * nr + j] = 1.0
        return LagChoice(unit, (), float(grid.s_nodes[i]), float(grid.r_nodes[j]), True)
    jc = min(max(j, 1), nr - 2)                 # the ratio's neighbourhood stays inside the grid
    idx = np.array([(i + a) * nr + (jc + b) for a in (-1, 0, 1) for b in (-1, 0, 1)])
    cols = n_params + idx
    a_pp = gram[np.ix_(params, params)]
    b_pt = gram[np.ix_(params, cols)]
    q = gram[np.ix_(cols, cols)] - b_pt.T @ np.linalg.lstsq(a_pp, b_pt, rcond=None)[0]

    lo = (grid.s_nodes[i - 1], grid.r_nodes[jc - 1])
    hi = (grid.s_nodes[i + 1], grid.r_nodes[jc + 1])
    s, r = _minimise(q, grid.s_nodes[i - 1:i + 2], grid.r_nodes[jc - 1:jc + 2], lo, hi)
    w, ds, dr = _local(s, r, i, jc, grid)
    return LagChoice(_spread(w, idx, k), (_spread(ds, idx, k), _spread(dr, idx, k)), s, r, False)


def lag_std(choice: LagChoice, var_s: float, var_r: float, cov_sr: float) -> tuple[float, float]:
    """(std τ_u, std τ_d) from the variances of √τ_u and ρ (first order: τ_u = s², τ_d = ρ s²)."""
    s, r = choice.s, choice.ratio
    su = 2.0 * s * math.sqrt(max(var_s, 0.0))
    gd = np.array([2.0 * r * s, s * s])
    vd = float(gd @ np.array([[var_s, cov_sr], [cov_sr, var_r]]) @ gd)
    return su, math.sqrt(max(vd, 0.0))
