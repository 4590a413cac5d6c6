"""Least squares from accumulated normal equations, and its uncertainty.

Every fit of the pipeline is a linear model r = Z v on rows z = [regressor columns, target columns]:
the residual is a linear combination v of the columns (parameters on their columns, −1 times the
target's combination on the target columns). Everything — the estimate, the residual sum of squares,
the gradient per block — follows from Gram matrices G = Σ zᵀz, so rows are never kept: a block of rows
is folded into its Gram as it arrives (:class:`BlockGrams`), which is what a live mode needs.

Uncertainty (:func:`sandwich_cov`): the filtered residuals are correlated over a few filter time
constants and their level varies along a flight, so the textbook σ²(JᵀJ)⁻¹ is too optimistic. The
covariance is the block ("cluster") sandwich H⁻¹ (Σ_b g_b g_bᵀ) H⁻¹ · B/(B − q), with H = JᵀJ, g_b = J_bᵀ r_b
the gradient of block b (blocks much longer than the residual correlation time), floored by the
textbook value. It measures noise and misfit that varies along the flight; it cannot see a bias that is
the same everywhere (a wrong thrust curve, an accelerometer offset) — those the validity rules and the
documentation address.
"""

from __future__ import annotations

import numpy as np


class BlockGrams:
    """Gram matrices per contiguous block of rows, for ``n_groups`` row groups sharing one column layout.

    At most ``max_blocks`` blocks are kept: when full, neighbours are merged in pairs (blocks get longer,
    the sandwich stays valid), so memory does not grow with the length of a flight."""

    def __init__(self, n_groups: int, n_columns: int, max_blocks: int = 256) -> None:
        self.n_groups, self.n_columns, self.max_blocks = n_groups, n_columns, max_blocks
        self.grams: list[np.ndarray] = []       # each (n_groups, n, n)
        self.rows: list[np.ndarray] = []        # each (n_groups,) rows used

    def add(self, z_by_group: list[np.ndarray]) -> None:
        """One block: ``z_by_group[g]`` (rows, n_columns) are the used rows of group g."""
        self.add_gram(np.stack([z.T @ z for z in z_by_group]), [z.shape[0] for z in z_by_group])

    def add_gram(self, gram: np.ndarray, rows) -> None:
        """One block already folded: ``gram`` (n_groups, n, n) = Σ zᵀz per group over ``rows`` (n_groups,) rows."""
        self.grams.append(np.asarray(gram, dtype=float))
        self.rows.append(np.asarray(rows, dtype=np.int64))
        if len(self.grams) > self.max_blocks:
            self.grams = [sum(self.grams[i:i + 2]) for i in range(0, len(self.grams), 2)]
            self.rows = [sum(self.rows[i:i + 2]) for i in range(0, len(self.rows), 2)]

    def total(self) -> tuple[np.ndarray, np.ndarray]:
        """(G (n_groups, n, n), rows (n_groups,)) over all blocks."""
        if not self.grams:
            n = self.n_columns
            return np.zeros((self.n_groups, n, n)), np.zeros(self.n_groups, dtype=np.int64)
        return np.sum(self.grams, axis=0), np.sum(self.rows, axis=0)

    def weighted_blocks(self, w: np.ndarray) -> np.ndarray:
        """(B, n, n): Σ_g w_g G_{g,b} per block (only blocks holding rows)."""
        if not self.grams:
            return np.zeros((0, self.n_columns, self.n_columns))
        keep = [i for i, r in enumerate(self.rows) if r.sum() > 0]
        return np.tensordot(np.stack([self.grams[i] for i in keep]), np.asarray(w, dtype=float), axes=([1], [0]))


def solve_columns(G: np.ndarray, params: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
    """min over p of |Z[:, params] p − Z target|² from G = ZᵀZ → (p, residual sum of squares).

    ``target`` (n,) is the target column combination (a unit vector picks one column)."""
    A = G[np.ix_(params, params)]
    b = G[params] @ target
    p = np.linalg.lstsq(A, b, rcond=None)[0]
    v = residual_vector(G.shape[0], params, p, target)
    return p, float(v @ G @ v)


def residual_vector(n: int, params: np.ndarray, p: np.ndarray, target: np.ndarray) -> np.ndarray:
    """v with r = Z v: the parameters on their columns minus the target combination."""
    v = -np.asarray(target, dtype=float).copy()
    v[params] += p
    return v


def sandwich_cov(G: np.ndarray, blocks: np.ndarray, M: np.ndarray, v: np.ndarray,
                 n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """(covariance (q, q), textbook covariance (q, q)) of the q parameters whose residual Jacobian is
    Z M (columns of M: ∂v/∂θ), at the residual r = Z v.

    G: total (weighted) Gram; blocks: (B, n, n) the same per block."""
    q = M.shape[1]
    H = M.T @ G @ M
    Hinv = np.linalg.pinv(H)
    dof = max(n_rows - q, 1)
    classical = Hinv * float(v @ G @ v) / dof
    B = blocks.shape[0]
    if B <= q:
        # too few blocks for a robust figure: say so through an infinite variance
        return np.full((q, q), np.inf), classical
    g = (blocks @ v) @ M                                # (B, q): J_bᵀ r_b
    S = g.T @ g * (B / (B - q))
    cov = Hinv @ S @ Hinv
    d = np.diag_indices(q)
    cov[d] = np.maximum(cov[d], classical[d])
    return cov, classical
