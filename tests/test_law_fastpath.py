"""The per-step fast paths of the laws (plain floats, closed forms) against their reference (numpy /
generated-model) implementations, on random inputs: they must agree to floating-point noise.

Fast paths (each kept because bench/bench_fast_paths.py shows it pays): laws/filtered_regressor.py
(bases_fast, FilteredRegressor fast=True), laws/inertia.py (LagAwareIdentifier.update_fast,
InertiaAdaptiveController fast=True with laws/inertia_terms.py, tau_eta_from_motor_thrusts_fast), laws/rls.py
(rls_step_compiled), laws/mass.py (float clip/projection, _sum4, TakeoffSineReference.values —
the only implementation, checked bit-identical to numpy). The mixer's is in tests/test_mixer.py, the W_η
twins' in tests/test_model_properties.py, the link's in tests/test_gcs_link.py.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_estimator.laws.filtered_regressor import (
    FilteredRegressor,
    bases_fast,
    coriolis_transpose_basis,
    momentum_basis,
)
from gcs_estimator.laws.inertia import (
    ALL_ROWS,
    PITCH_ROWS,
    RIG_ROWS,
    ROLL_ROWS,
    IdentifierConfig,
    LagAwareIdentifier,
    tau_eta_from_motor_thrusts,
    tau_eta_from_motor_thrusts_fast,
)
from gcs_estimator.laws.mass import MassGradientLaw, AltitudeGains, TakeoffSineReference, _sum4
from gcs_estimator.laws.projection import ParameterBox, inertia_box_around, project_step
from gcs_estimator.control.mixer import Airframe, allocation_matrix

RTOL = 1e-9


def _state(rng, n):
    """n random (η, η̇, τ) samples: attitudes within ±60° pitch, smooth-ish rates."""
    eta = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-1.2, 1.2, n)])
    eta_dot = rng.normal(0.0, 2.0, (n, 3))
    tau = rng.normal(0.0, 0.1, (n, 3))
    return eta, eta_dot, tau


def test_closed_form_bases_match_the_generated_model():
    """GIVEN random attitudes and rates WHEN Z and Cc come from the closed forms
    THEN they equal momentum_basis / coriolis_transpose_basis (generated M, C) to rounding."""
    rng = np.random.default_rng(1)
    eta, eta_dot, _ = _state(rng, 500)
    for e, ed in zip(eta, eta_dot):
        z, c = bases_fast(e, ed)
        np.testing.assert_allclose(np.reshape(z, (3, 3)), momentum_basis(e, ed), rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(np.reshape(c, (3, 3)), coriolis_transpose_basis(e, ed), rtol=1e-12, atol=1e-13)


def test_filtered_regressor_fast_equals_reference():
    rng = np.random.default_rng(2)
    eta, eta_dot, tau = _state(rng, 800)
    fast, ref = FilteredRegressor(10.0, fast=True), FilteredRegressor(10.0, fast=False)
    for k, (e, ed, t) in enumerate(zip(eta, eta_dot, tau)):
        dt = 0.002 if k % 7 else 0.004
        yf, tf = fast.update(e, ed, t, dt)
        yr, tr = ref.update(e, ed, t, dt)
        np.testing.assert_allclose(yf, yr, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(tf, tr, rtol=1e-12, atol=0.0)
        assert fast.age_s == ref.age_s
        assert np.reshape(fast.y_f_list, (3, 3)).tolist() == fast.y_f.tolist()


@pytest.mark.parametrize("rows", [RIG_ROWS, PITCH_ROWS, ROLL_ROWS, ALL_ROWS])
@pytest.mark.parametrize("forgetting_time_s", [math.inf, 5.0])
def test_identifier_fast_equals_reference(rows, forgetting_time_s):
    """GIVEN the same random sample stream WHEN both identifiers learn (with pauses) THEN p̂, P, the
    residuals, the std and the validity agree to floating-point noise."""
    rng = np.random.default_rng(10 + sum(rows))
    p_true = np.array([0.018, 0.02, 0.035])
    cfg = IdentifierConfig(rows=rows, forgetting_time_s=forgetting_time_s, warmup_s=0.05)
    box = inertia_box_around([0.025, 0.025, 0.05], 5.0)
    fast = LagAwareIdentifier(cfg, [0.025, 0.025, 0.05], box, fast=True)
    ref = LagAwareIdentifier(cfg, [0.025, 0.025, 0.05], box, fast=False)
    eta, eta_dot, _ = _state(rng, 1500)
    eta[:, 1:] *= 0.3
    for k in range(len(eta)):
        tau = p_true * np.sin(0.01 * k + np.arange(3)) * 2.0 + rng.normal(0.0, 1e-3, 3)
        learn = not (300 <= k < 400)
        pf = fast.update(eta[k], eta_dot[k], tau, 0.002, learn=learn)
        pr = ref.update(eta[k], eta_dot[k], tau, 0.002, learn=learn)
        np.testing.assert_allclose(pf, pr, rtol=1e-6, err_msg=f"step {k}")   # RLS amplifies rounding early on
    np.testing.assert_allclose(fast.covariance, ref.covariance, rtol=1e-6)
    np.testing.assert_allclose(fast.std_kg_m2, ref.std_kg_m2, rtol=1e-6)
    np.testing.assert_allclose(fast.last_residual, ref.last_residual, rtol=1e-5, atol=1e-12)
    assert (fast.valid() == ref.valid()).all()
    assert fast.learned_s == pytest.approx(ref.learned_s, rel=1e-12)


@pytest.mark.parametrize("use", ["gradient", "identifier"])
def test_inertia_controller_fast_equals_reference(use):
    """GIVEN the same random stream of attitudes, references and applied torques WHEN the controller runs
    compiled (fast=True: laws/inertia_terms.py, rls.identifier_step) and as the readable numpy twin
    (fast=False), with σ-modification, a dead zone, the composite term and pauses in the adaptation
    THEN the commanded torques, the tracking terms and both estimates agree to floating-point noise."""
    from gcs_estimator.laws.inertia import GradientLawConfig, InertiaAdaptiveController, TrackingGains

    rng = np.random.default_rng(50)
    gains = TrackingGains((0.4, 0.5, 0.6), (0.08, 0.09, 0.1))
    grad = GradientLawConfig(gamma=(0.01, 0.02, 0.03), sigma_1_s=0.05, dead_zone_rad_s=0.02, gamma_f=(0.5, 0.6, 0.7))
    ident = IdentifierConfig(rows=RIG_ROWS, forgetting_time_s=5.0, warmup_s=0.05)
    box = inertia_box_around([0.025, 0.025, 0.05], 5.0)
    ctl = {f: InertiaAdaptiveController(gains, grad, ident, [0.025, 0.025, 0.05], box, use=use, fast=f)
           for f in (True, False)}
    eta, eta_dot, tau = _state(rng, 1200)
    eta[:, 1:] *= 0.3
    ref_d = rng.normal(0.0, 0.2, (1200, 3, 3))
    for k in range(len(eta)):
        adapt = not (300 <= k < 400)
        out = {f: c.update(eta[k], eta_dot[k], tuple(ref_d[k]), tau[k], 0.002, adapt=adapt) for f, c in ctl.items()}
        np.testing.assert_allclose(out[True], out[False], rtol=1e-7, atol=1e-12, err_msg=f"step {k}")
        tf, tr = ctl[True].last_terms, ctl[False].last_terms
        for name in ("eta_err", "eta_dot_err", "u", "v", "s", "y"):
            np.testing.assert_allclose(getattr(tf, name), getattr(tr, name), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(ctl[True].gradient.p_hat, ctl[False].gradient.p_hat, rtol=1e-9)
    np.testing.assert_allclose(ctl[True].identifier.p_hat, ctl[False].identifier.p_hat, rtol=1e-6)
    assert not np.allclose(ctl[True].gradient.p_hat, ctl[True].gradient.p0)   # the gradient law moved


def test_applied_torque_fast_equals_reference():
    rng = np.random.default_rng(30)
    alloc = allocation_matrix(Airframe(0.25, 6.0, 0.016))
    rows = alloc.tolist()
    eta, _, _ = _state(rng, 500)
    for e in eta:
        f = rng.uniform(0.0, 6.0, 4)
        np.testing.assert_allclose(tau_eta_from_motor_thrusts_fast(e, f, rows),
                                   tau_eta_from_motor_thrusts(e, f, alloc), rtol=1e-12, atol=1e-15)


def test_mass_float_paths_are_bit_identical():
    """_sum4 = np.sum, the float projection = project_step, values() = __call__ (bit for bit)."""
    rng = np.random.default_rng(40)
    for _ in range(20000):
        x = rng.uniform(0, 10, 4) * 10.0 ** rng.integers(-3, 3, 4)
        assert _sum4(x) == float(np.sum(x))
    gains = AltitudeGains(mass_min_kg=0.5, mass_max_kg=3.0)
    law = MassGradientLaw(gains, 1.0)
    box = ParameterBox((0.5,), (3.0,))
    for _ in range(5000):
        m = float(rng.choice([0.5, 3.0, rng.uniform(0.4, 3.1)]))
        law.mass_kg = m
        y, s, dt = rng.normal(9.8, 1.0), rng.normal(0.0, 5.0), 0.002
        rate = gains.gamma_kg_s2_m2 * y * s
        assert law.update(y, s, dt) == float(project_step([m], [rate], dt, box)[0])
    ref = TakeoffSineReference(hover_m=1.0, takeoff_s=3.0, sine_start_s=6.0, amplitude_m=0.3, frequency_hz=0.2)
    for t in np.linspace(-1.0, 30.0, 4001):
        assert list(ref.values(t)) == ref(t).tolist()


def test_mass_gradient_reset_on_floats_equals_project_point():
    # GIVEN masses inside, outside and on the box (and NaN/inf) WHEN MassGradientLaw.reset clips them on
    # floats THEN the result is project_point's, bit for bit (a float), NaN propagating alike
    import math

    import numpy as np

    from gcs_estimator.laws.mass import AltitudeGains, MassGradientLaw
    from gcs_estimator.laws.projection import project_point

    law = MassGradientLaw(AltitudeGains(), 1.0)
    lo, hi = law._box.lower[0], law._box.upper[0]
    values = list(np.random.default_rng(1).uniform(lo - 2.0, hi + 2.0, 2000)) + [lo, hi, math.nan, math.inf, -math.inf]
    for m in values:
        law.reset(m)
        ref = float(project_point([m], law._box)[0])
        assert type(law.mass_kg) is float
        assert law.mass_kg == ref or (math.isnan(ref) and math.isnan(law.mass_kg))


@pytest.mark.parametrize("k", [1, 2, 3])
def test_rls_step_compiled_equals_rls_step(k):
    """GIVEN random P (SPD), p̂ near a box edge, k regressor rows and targets
    WHEN one RLS step is taken by the numpy twin and the compiled twin (laws/rls.py)
    THEN p̂ and P agree to rounding (the closed-form inverse vs numpy's), clipping included."""
    from gcs_estimator.laws.rls import rls_step, rls_step_compiled

    rng = np.random.default_rng(40 + k)
    box = ParameterBox((0.01, 0.01, 0.02), (0.05, 0.05, 0.1))
    n_clipped = 0
    for _ in range(300):
        a = rng.normal(size=(3, 3))
        p = a @ a.T * 1e-4 + 1e-6 * np.eye(3)
        p_hat = rng.uniform(box.lower, box.upper)
        y = rng.normal(0.0, 2.0, (k, 3))
        t = y @ rng.uniform(0.0, 0.12, 3) + rng.normal(0.0, 1e-3, k)
        ph_ref, p_ref = rls_step(p_hat, p, y, t, 1e-6, box)
        ph, pl = p_hat.copy(), p.copy()
        rls_step_compiled(ph, pl, y, t, 1e-6, (np.array(box.lower), np.array(box.upper)))
        np.testing.assert_allclose(ph, ph_ref, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(np.reshape(pl, (3, 3)), p_ref, rtol=1e-7, atol=1e-13)
        n_clipped += bool(np.any(ph_ref <= box.lower) or np.any(ph_ref >= box.upper))
    assert n_clipped > 0            # the projection was exercised
