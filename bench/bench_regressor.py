"""Benchmark of the generated regressor Y(η, u, v, w) of eq. (6) against a sympy.lambdify baseline.

Prints µs per single-state ``Y`` call, µs per state for ``Y_batch`` on 10 000 states, and the speed-up
over ``sympy.lambdify`` of the very same symbolic Y (from ``generate.derive()``), timed in this process.
Run: ``python bench/bench_regressor.py`` (best of 5 repeats; a few seconds).
"""
from __future__ import annotations

import sys
import timeit
from pathlib import Path

import numpy as np
import sympy as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without installing

from gcs_estimator.model import Y, Y_batch  # noqa: E402
from gcs_estimator.model.generate import derive  # noqa: E402

N_BATCH = 10_000
SINGLE_STATE_BUDGET_US = 50.0  # hard limit from the issue; target is ≤ 15 µs


def _best_us(fn, number: int, repeat: int = 5) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def main() -> int:
    rng = np.random.default_rng(0)
    eta = np.array([0.3, np.radians(20.0), np.radians(-15.0)])
    u, v, w = rng.normal(size=(3, 3))
    etas = np.column_stack([rng.uniform(-np.pi, np.pi, N_BATCH), rng.uniform(-1.39, 1.39, N_BATCH),
                            rng.uniform(-np.pi, np.pi, N_BATCH)])
    us, vs, ws = rng.normal(size=(3, N_BATCH, 3))

    d = derive()
    args = (d.eta, d.u, d.v, d.w)
    lam = sp.lambdify(args, d.Y, "numpy")
    lam_cse = sp.lambdify(args, d.Y, "numpy", cse=True)

    def lam_batch(e, a, b, c):
        # lambdify on (N,) columns builds a (3, 3, N) array; every entry of Y depends on the state.
        return np.moveaxis(np.asarray(lam_cse(e.T, a.T, b.T, c.T), dtype=float), -1, 0)

    # Same numbers from both, so the timing compares equal work.
    np.testing.assert_allclose(Y(eta, u, v, w), np.asarray(lam(eta, u, v, w), dtype=float), atol=1e-13)
    np.testing.assert_allclose(Y_batch(etas, us, vs, ws), lam_batch(etas, us, vs, ws), atol=1e-12)

    t_gen = _best_us(lambda: Y(eta, u, v, w), number=20_000)
    t_lam = _best_us(lambda: lam(eta, u, v, w), number=2_000)
    t_lam_cse = _best_us(lambda: lam_cse(eta, u, v, w), number=2_000)
    t_batch = _best_us(lambda: Y_batch(etas, us, vs, ws), number=20) / N_BATCH
    t_lam_batch = _best_us(lambda: lam_batch(etas, us, vs, ws), number=20) / N_BATCH

    print(f"Y (generated, single state):         {t_gen:8.2f} us/call")
    print(f"Y lambdify numpy (single state):     {t_lam:8.2f} us/call  -> generated is {t_lam / t_gen:5.1f}x faster")
    print(f"Y lambdify numpy cse (single state): {t_lam_cse:8.2f} us/call  -> generated is "
          f"{t_lam_cse / t_gen:5.1f}x faster")
    print(f"Y_batch (generated, {N_BATCH} states):   {t_batch:8.3f} us/state")
    print(f"Y lambdify cse batch ({N_BATCH} states): {t_lam_batch:8.3f} us/state -> generated is "
          f"{t_lam_batch / t_batch:5.1f}x faster")
    if t_gen > SINGLE_STATE_BUDGET_US:
        print(f"FAIL: single-state Y {t_gen:.1f} us exceeds the {SINGLE_STATE_BUDGET_US:.0f} us budget")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
