"""The committed ``euler_lagrange.py`` is exactly what the generator produces, and the derivation agrees
with the paper's printed M and (typo-corrected) C of eq. (5)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import sympy as sp

from gcs_estimator.model import euler_lagrange, generate

REPO = Path(__file__).resolve().parents[1]


def test_generated_file_is_up_to_date_in_process():
    """GIVEN the committed generated module
    WHEN the generator renders it again in this process
    THEN the text is identical and ``--check`` reports no change (exit 0)."""
    committed = Path(euler_lagrange.__file__).read_text(encoding="utf-8")
    assert generate.render() == committed
    assert generate.main(["--check"]) == 0


def test_generator_check_is_deterministic_across_hash_seeds(tmp_path):
    """GIVEN a different PYTHONHASHSEED than this process (set and dict order change)
    WHEN ``python -m gcs_estimator.model.generate --check`` runs in a subprocess
    THEN it still reports the committed file up to date, and a stale file makes it exit 1."""
    env = dict(os.environ, PYTHONHASHSEED="4242")
    cmd = [sys.executable, "-m", "gcs_estimator.model.generate", "--check"]
    ok = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    stale = tmp_path / "euler_lagrange.py"
    stale.write_text("# stale\n", encoding="utf-8")
    bad = subprocess.run(cmd + ["--output", str(stale)], cwd=REPO, env=env, capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 1
    assert "stale" in bad.stderr


def test_generated_header_names_the_generator():
    """GIVEN the generated module
    WHEN its header is read
    THEN it says it is generated and names the generator to run."""
    head = Path(euler_lagrange.__file__).read_text(encoding="utf-8").splitlines()[0]
    assert "GENERATED" in head and "gcs_estimator.model.generate" in head


def _paper_M_and_C(d: generate.Derivation) -> tuple[sp.Matrix, sp.Matrix]:
    """The paper's printed m_ij and c_ij of eq. (5), with c11 and c12 read as corrected in MODEL-NOTES.md."""
    _, th, ph = d.eta
    dps, dth, dph = d.eta_dot
    Ixx, Iyy, Izz = d.p
    st, ct, sf, cf = sp.sin(th), sp.cos(th), sp.sin(ph), sp.cos(ph)
    M = sp.Matrix(
        [
            [Ixx * st**2 + Iyy * ct**2 * sf**2 + Izz * ct**2 * cf**2, ct * cf * sf * (Iyy - Izz), -Ixx * st],
            [ct * cf * sf * (Iyy - Izz), Iyy * cf**2 + Izz * sf**2, 0],
            [-Ixx * st, 0, Ixx],
        ]
    )
    # c11: the Iyy term prints "-θ̇ sθ cθ sθ² + φ̇ cθ² sφ cθ"; it is -θ̇ sθ cθ sφ² + φ̇ cθ² sφ cφ.
    c11 = (Ixx * dth * st * ct + Iyy * (-dth * st * ct * sf**2 + dph * ct**2 * sf * cf)
           - Izz * (dth * st * ct * cf**2 + dph * ct**2 * sf * cf))
    # c12: the Iyy bracket closes too early in print; it encloses four terms, and so does the Izz one.
    c12 = (Ixx * dps * st * ct
           - Iyy * (dth * st * sf * cf + dph * ct * sf**2 - dph * ct * cf**2 + dps * st * ct * sf**2)
           + Izz * (dph * ct * sf**2 - dph * ct * cf**2 - dps * st * ct * cf**2 + dth * st * sf * cf))
    c13 = -Ixx * dth * ct + Iyy * dps * ct**2 * sf * cf - Izz * dps * ct**2 * sf * cf
    c21 = -Ixx * dps * st * ct + Iyy * dps * st * ct * sf**2 + Izz * dps * st * ct * cf**2
    c22 = -Iyy * dph * sf * cf + Izz * dph * sf * cf
    c23 = (Ixx * dps * ct + Iyy * (-dth * sf * cf + dps * ct * cf**2 - dps * ct * sf**2)
           + Izz * (dps * ct * sf**2 - dps * ct * cf**2 + dth * sf * cf))
    c31 = -Iyy * dps * ct**2 * sf * cf + Izz * dps * ct**2 * sf * cf
    c32 = (-Ixx * dps * ct + Iyy * (dth * sf * cf + dps * ct * sf**2 - dps * ct * cf**2)
           - Izz * (dps * ct * sf**2 - dps * ct * cf**2 + dth * sf * cf))
    C = sp.Matrix([[c11, c12, c13], [c21, c22, c23], [c31, c32, 0]])
    return M, C


def _is_zero(expr) -> bool:
    entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    return all(sp.simplify(sp.expand(e)) == 0 for e in entries)


def test_derived_M_equals_the_paper_M():
    """GIVEN the paper's printed m_ij (eq. 5) and the derived W_ηᵀ I W_η
    WHEN they are subtracted symbolically
    THEN the difference is zero."""
    d = generate.derive()
    M_paper, _ = _paper_M_and_C(d)
    assert _is_zero(M_paper - d.M)


def test_paper_corrected_C_gives_the_same_coriolis_vector_as_christoffel_C():
    """GIVEN the paper's C with c11/c12 corrected and the generated Christoffel C
    WHEN both multiply η̇
    THEN C η̇ is the same vector (symbolically and on 1000 random states), the paper's Ṁ − 2C is also
    skew-symmetric, yet the two matrices differ (e.g. c13): two valid factorizations."""
    d = generate.derive()
    M_paper, C_paper = _paper_M_and_C(d)
    eta_dot = sp.Matrix(d.eta_dot)
    assert _is_zero(C_paper * eta_dot - d.C * eta_dot)
    M_dot = sum((d.M.diff(q) * qd for q, qd in zip(d.eta, d.eta_dot)), sp.zeros(3, 3))
    S = M_dot - 2 * C_paper
    assert _is_zero(S + S.T)
    assert not _is_zero(C_paper[0, 2] - d.C[0, 2])

    # Numeric cross-check against the generated (compiled) code, not only the sympy objects.
    paper_C_num = sp.lambdify((d.eta, d.eta_dot, d.p), C_paper, "numpy")
    rng = np.random.default_rng(11)
    for _ in range(1000):
        eta = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-1.39, 1.39), rng.uniform(-np.pi, np.pi)])
        eta_dot = rng.uniform(-3.0, 3.0, 3)
        p = rng.uniform(5e-3, 8e-2, 3)
        # Coriolis vector ≲ 1 N m; two float64 evaluation orders: 1e-13 ≈ a few hundred ulps
        np.testing.assert_allclose(
            np.asarray(paper_C_num(eta, eta_dot, p), dtype=float) @ eta_dot,
            euler_lagrange.C(eta, eta_dot, p) @ eta_dot,
            rtol=0,
            atol=1e-13,
        )
