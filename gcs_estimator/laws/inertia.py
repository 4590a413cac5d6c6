"""Inertia identification: the paper's adaptive controller (10) with gradient law (11), and a
lag-aware prediction-error identifier (RLS on the filtered regressor) that it can fly with.

Paper (η = (ψ, θ, φ), p = (Ixx, Iyy, Izz)):

    η̃ = η_d − η,  u = η̈_d + Λ η̃̇,  v = η̇_d + Λ η̃,  w = η̇,  s = η̃̇ + Λ η̃          (6)
    τ_η = Kp η̃ + Kd η̃̇ + Y(η, u, v, w) p̂                                           (10)
    p̂̇ = Γ Yᵀ s            (the derivative of the integral form (11))                (11)

with Λ = Kd⁻¹ Kp (text after eq. 11), so Kp η̃ + Kd η̃̇ = Kd s and the closed loop is
M ṡ + C s + Kd s = Y p̃ (p̃ = p − p̂). Options against noise: a dead-zone (no adaptation while
‖s‖ < dead_zone) and σ-modification (− σ (p̂ − p̂₀)). Projection keeps p̂ in the box.

Why the paper's law is biased on a real vehicle (docs/laws-inertia.md, docs/model-notes.md): (10)
assumes the commanded τ_η acts at once. With a first-order motor lag τ_m the applied torque is
≈ τ_cmd − τ_m τ̇_cmd; the closed loop then sees a phase lag that the gradient law absorbs into p̂.

Lag-aware identifier (:class:`LagAwareIdentifier`): use the torque actually applied,
τ_η = W_ηᵀ τ_b with τ_b from A·f_applied (the ACTUATOR_OUTPUT_STATUS thrusts), and the filtered
regressor Y_f p = τ_f (:mod:`.filtered_regressor`, no η̈ needed). Estimate p by RLS (optionally with
forgetting): K = P Y_fᵀ (Y_f P Y_fᵀ + r I)⁻¹, p̂ += K (τ_f − Y_f p̂), P = (I − K Y_f) P / λ — the
Kalman filter for a constant p with measurement noise variance r. Only the actuated rows enter
(row mask): on the educational rig the ψ row also carries the rig's constraint torque, so the mask
is (θ, φ). The RLS covariance, rescaled by the observed residual variance and the residual
correlation (see :mod:`.excitation`), gives per-parameter standard deviations.

A composite law (gradient + prediction error, Γ Yᵀ s + Γ_f Y_fᵀ (τ_f − Y_f p̂)) is available through
``GradientLawConfig.gamma_f``.

:class:`InertiaAdaptiveController` wires them: the tracking controller (10) with either the
gradient-law estimate (the paper's closed loop) or the identifier's estimate (``use``), both
estimators running on the same data so they can be compared in one run.

Pure classes; time arrives only as ``dt_s``; no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_estimator.config.experiment import InertiaGradientSection as _G, InertiaIdentifierSection as _I
from gcs_estimator.config.experiment import InertiaSection as _S
from gcs_estimator.laws import inertia_terms as compiled
from gcs_estimator.laws.excitation import ExcitationConfig, ExcitationMonitor
from gcs_estimator.laws.filtered_regressor import FilteredRegressor
from gcs_estimator.laws.projection import ParameterBox, project_point, project_rate
from gcs_estimator.laws.rls import identifier_step as _identifier_step, rls_step
from gcs_estimator.laws.inertia_terms import TrackingTerms, paper_torque, tracking_terms
from gcs_estimator.model.rotations import tau_eta_from_tau_body, tau_eta_from_tau_body_floats

__all__ = ["RIG_ROWS", "PITCH_ROWS", "ROLL_ROWS", "ALL_ROWS", "TrackingGains", "GradientLawConfig", "IdentifierConfig",
           "TrackingTerms", "tracking_terms", "paper_torque", "GradientInertiaLaw", "LagAwareIdentifier",
           "InertiaAdaptiveController", "tau_eta_from_motor_thrusts", "tau_eta_from_motor_thrusts_fast"]

# Row masks over (ψ, θ, φ): which generalized-torque rows are actuated and free of unmodelled torques.
ALL_ROWS = (True, True, True)        # free flight
RIG_ROWS = (False, True, True)       # educational rig: ψ row carries the yaw constraint torque
PITCH_ROWS = (False, True, False)    # pitch-only experiment
ROLL_ROWS = (False, False, True)     # roll-only experiment
# after a restart mid-flight (a gap in the samples), the filters' start error must decay to e^-6 (0.25 %)
# before the identifier learns again
RESTART_WARMUP_TAU = 6.0


def _vec3(x, name: str) -> tuple[float, float, float]:
    a = np.broadcast_to(np.asarray(x, dtype=float), (3,))
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} = {a.tolist()} must be finite")
    return (float(a[0]), float(a[1]), float(a[2]))


def _mask(m, name: str) -> tuple[bool, bool, bool]:
    t = tuple(bool(x) for x in m)
    if len(t) != 3 or not any(t):
        raise ValueError(f"{name} = {m!r} must be 3 booleans over (psi, theta, phi), at least one True")
    return t  # type: ignore[return-value]


@dataclass(frozen=True)
class TrackingGains:
    """Eq. (10) gains per axis (ψ, θ, φ); Λ = Kd⁻¹ Kp. Defaults: the experiment schema's ([inertia])."""

    kp_n_m_per_rad: tuple[float, float, float] = _S.kp_n_m_per_rad        # N m/rad, > 0
    kd_n_m_s_per_rad: tuple[float, float, float] = _S.kd_n_m_s_per_rad    # N m s/rad, > 0

    def __post_init__(self) -> None:
        for name in ("kp_n_m_per_rad", "kd_n_m_s_per_rad"):
            v = _vec3(getattr(self, name), f"TrackingGains.{name}")
            if min(v) <= 0.0:
                raise ValueError(f"TrackingGains.{name} = {v} must be > 0 (symmetric positive definite)")
            object.__setattr__(self, name, v)

    @property
    def lam_1_s(self) -> np.ndarray:
        """Λ = Kd⁻¹ Kp (1/s)."""
        return np.asarray(self.kp_n_m_per_rad) / np.asarray(self.kd_n_m_s_per_rad)


@dataclass(frozen=True)
class GradientLawConfig:
    """Eq. (11) gradient law with the usual robustness options ([inertia.gradient] defaults)."""

    gamma: tuple[float, float, float] = _G.gamma   # kg m² s², Γ (Y in 1/s², s in rad/s), ≥ 0
    sigma_1_s: float = _G.sigma_1_s   # 1/s, σ-modification leak toward p̂₀, ≥ 0 (0 = paper)
    dead_zone_rad_s: float = _G.dead_zone_rad_s   # rad/s, no adaptation while ‖s‖ below this, ≥ 0 (0 = paper)
    gamma_f: tuple[float, float, float] = _G.gamma_f    # s³, composite prediction-error gain Γ_f, ≥ 0 (0 = paper)
    rows: tuple[bool, bool, bool] = ALL_ROWS                 # rows of Yᵀ s used (paper: all)

    def __post_init__(self) -> None:
        for name in ("gamma", "gamma_f"):
            v = _vec3(getattr(self, name), f"GradientLawConfig.{name}")
            if min(v) < 0.0:
                raise ValueError(f"GradientLawConfig.{name} = {v} must be >= 0")
            object.__setattr__(self, name, v)
        for name in ("sigma_1_s", "dead_zone_rad_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"GradientLawConfig.{name} = {v!r} must be finite and >= 0")
        object.__setattr__(self, "rows", _mask(self.rows, "GradientLawConfig.rows"))


@dataclass(frozen=True)
class IdentifierConfig:
    """Lag-aware RLS identifier on the filtered regressor ([inertia.identifier] defaults)."""

    bandwidth_rad_s: float = _I.bandwidth_rad_s    # rad/s, a of H(s) = a/(s+a), (0, 200]
    forgetting_time_s: float = _I.forgetting_time_s    # s, RLS forgetting time constant, (0, inf] (inf = none)
    initial_rel_std: float = _I.initial_rel_std    # 1, prior std of p̂₀ relative to |p̂₀|, (0, 100]
    residual_std_n_m: float = _I.residual_std_n_m  # N m, nominal std of τ_f − Y_f p (scales P only), > 0
    warmup_s: float = _I.warmup_s          # s, filter transient skipped before learning (≥ 3/a), ≥ 0
    rows: tuple[bool, bool, bool] = RIG_ROWS   # actuated rows (ψ, θ, φ) used
    rel_std_threshold: float = _I.rel_std_threshold    # 1, validity threshold on std/|p̂|, (0, 1]

    def __post_init__(self) -> None:
        if not (0.0 < self.bandwidth_rad_s <= 200.0):
            raise ValueError(f"IdentifierConfig.bandwidth_rad_s = {self.bandwidth_rad_s!r} must be in (0, 200]")
        if not (self.forgetting_time_s > 0.0):
            raise ValueError(f"IdentifierConfig.forgetting_time_s = {self.forgetting_time_s!r} must be > 0")
        if not (0.0 < self.initial_rel_std <= 100.0):
            raise ValueError(f"IdentifierConfig.initial_rel_std = {self.initial_rel_std!r} must be in (0, 100]")
        if not (math.isfinite(self.residual_std_n_m) and self.residual_std_n_m > 0.0):
            raise ValueError(f"IdentifierConfig.residual_std_n_m = {self.residual_std_n_m!r} must be > 0")
        if not (math.isfinite(self.warmup_s) and self.warmup_s >= 0.0):
            raise ValueError(f"IdentifierConfig.warmup_s = {self.warmup_s!r} must be finite and >= 0")
        if not (0.0 < self.rel_std_threshold <= 1.0):
            raise ValueError(f"IdentifierConfig.rel_std_threshold = {self.rel_std_threshold!r} must be in (0, 1]")
        object.__setattr__(self, "rows", _mask(self.rows, "IdentifierConfig.rows"))


# --- eq. (6), (10): TrackingTerms, tracking_terms, paper_torque (laws/inertia_terms.py) ---------------
def tau_eta_from_motor_thrusts(eta, motor_thrust_n, allocation: np.ndarray) -> np.ndarray:
    """τ_η = W_ηᵀ τ_b with [T, τ_b] = A f (A from gcs_estimator.control.mixer.allocation_matrix)."""
    wrench = np.asarray(allocation, dtype=float) @ np.asarray(motor_thrust_n, dtype=float)
    return tau_eta_from_tau_body(eta, wrench[1:])


def tau_eta_from_motor_thrusts_fast(eta, motor_thrust_n, allocation_rows) -> np.ndarray:
    """:func:`tau_eta_from_motor_thrusts` on plain floats; ``allocation_rows`` = A as nested lists
    (``allocation.tolist()``, computed once). Same result up to rounding (tests/test_law_fastpath.py)."""
    f = motor_thrust_n.tolist() if isinstance(motor_thrust_n, np.ndarray) else [float(v) for v in motor_thrust_n]
    _, a1, a2, a3 = allocation_rows
    tx = a1[0] * f[0] + a1[1] * f[1] + a1[2] * f[2] + a1[3] * f[3]
    ty = a2[0] * f[0] + a2[1] * f[1] + a2[2] * f[2] + a2[3] * f[3]
    tz = a3[0] * f[0] + a3[1] * f[1] + a3[2] * f[2] + a3[3] * f[3]
    return np.array(tau_eta_from_tau_body_floats(float(eta[1]), float(eta[2]), tx, ty, tz))


# --- eq. (11) ---------------------------------------------------------------------------
class GradientInertiaLaw:
    """p̂̇ = Proj(Γ Yᵀ s − σ (p̂ − p̂₀) [+ Γ_f Y_fᵀ (τ_f − Y_f p̂)]), Euler-integrated."""

    def __init__(self, config: GradientLawConfig, p0_kg_m2, bounds: ParameterBox) -> None:
        self.config = config
        self.bounds = bounds
        self.p0 = np.asarray(_vec3(p0_kg_m2, "p0_kg_m2"))
        self.p_hat = project_point(self.p0, bounds)
        self._rows = np.asarray(config.rows)
        # update_fast's arrays (laws/inertia_terms.py gradient_step): rows (p̂, p̂₀, Γ, Γ_f, lower, upper), the
        # masks, (σ, dead zone, composite on, dt)
        self._vec = np.array([self.p_hat, self.p0, config.gamma, config.gamma_f, bounds.lower, bounds.upper], float)
        self._masks = np.array([config.rows, config.rows], bool)
        self._scal = np.array([config.sigma_1_s, config.dead_zone_rad_s, float(any(config.gamma_f)), 0.0])

    def update(self, terms: TrackingTerms, dt_s: float, y_f=None, tau_f=None, pe_rows=None) -> np.ndarray:
        """One step; returns p̂ (kg m²). y_f/tau_f (+ pe_rows mask) enable the composite term."""
        cfg = self.config
        s = np.where(self._rows, terms.s, 0.0)
        p_dot = np.zeros(3)
        if np.linalg.norm(s) >= cfg.dead_zone_rad_s:
            p_dot += np.asarray(cfg.gamma) * (terms.y.T @ s)
        if cfg.sigma_1_s > 0.0:
            p_dot -= cfg.sigma_1_s * (self.p_hat - self.p0)
        if y_f is not None and any(cfg.gamma_f):
            m = np.asarray(pe_rows if pe_rows is not None else cfg.rows)
            yf = np.asarray(y_f)[m]
            p_dot += np.asarray(cfg.gamma_f) * (yf.T @ (np.asarray(tau_f)[m] - yf @ self.p_hat))
        self.p_hat = project_point(self.p_hat + dt_s * project_rate(self.p_hat, p_dot, self.bounds), self.bounds)
        return self.p_hat.copy()

    def update_fast(self, s, y, dt_s: float, y_f, tau_f, pe_rows) -> None:
        """:meth:`update` compiled (laws/inertia_terms.py), from eq. (6)'s s and Y; p̂ into ``self.p_hat``."""
        v, masks = self._vec, self._masks
        v[0] = self.p_hat
        masks[1] = self.config.rows if pe_rows is None else pe_rows
        self._scal[3] = dt_s
        compiled.gradient_step(v, s, y, y_f, tau_f, masks, self._scal)
        self.p_hat = v[0].copy()


# --- lag-aware identifier -----------------------------------------------------------------
class LagAwareIdentifier:
    """RLS on Y_f p = τ_f built from the applied torque; exposes std and validity per parameter."""

    def __init__(self, config: IdentifierConfig, p0_kg_m2, bounds: ParameterBox, fast: bool = True) -> None:
        self.config = config
        self.bounds = bounds
        self.fast = bool(fast)
        self.p_hat = project_point(np.asarray(_vec3(p0_kg_m2, "p0_kg_m2")), bounds)
        self._p = np.diag((config.initial_rel_std * np.abs(self.p_hat)) ** 2)
        self._p_max_trace = float(np.trace(self._p))
        self._r = config.residual_std_n_m ** 2
        self._rows = np.asarray(config.rows)
        self.regressor = FilteredRegressor(config.bandwidth_rad_s, fast=fast)
        self._warmup_s = config.warmup_s       # longer after a restart (see :meth:`restart`)
        self.excitation = ExcitationMonitor(ExcitationConfig(
            rel_std_threshold=config.rel_std_threshold,
            window_s=config.forgetting_time_s,
        ))
        self.learned_s = 0.0
        self.last_residual = np.zeros(int(self._rows.sum()))
        # fast path state: p̂ (3,) and P (3, 3) updated in place (rls.rls_step_compiled); self.p_hat mirrors p̂
        self._idx = np.flatnonzero(self._rows)
        self._pm = self._p.copy()
        self._ph = self.p_hat.copy()
        self._box = (np.array(bounds.lower, float), np.array(bounds.upper, float))
        self._forget_key = None
        n = len(self._idx)
        self._out = (np.empty((n, 3)), np.empty(n), np.empty(n))   # identifier_step's rows, targets, residuals

    def restart(self) -> None:
        """After a gap in the samples: the filters start again from the next sample (as if its past were
        constant), and learn only once that start's error has decayed — after ``warmup_s``, and at least
        RESTART_WARMUP_TAU filter time constants (mid-manoeuvre the past was not constant, unlike on the
        ground before take-off); p̂, P and the excitation window are kept."""
        self.regressor.reset()
        self._warmup_s = max(self.config.warmup_s, RESTART_WARMUP_TAU / self.config.bandwidth_rad_s)

    def update(self, eta, eta_dot, tau_eta_applied_n_m, dt_s: float, learn: bool = True) -> np.ndarray:
        """Add the sample at t_k (η, η̇, applied τ_η); returns p̂ (kg m²).

        ``learn=False`` keeps the filters running (so they are settled) without updating p̂ — e.g.
        while the vehicle is on the ground, where contact torques are not in the model.
        """
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s = {dt_s!r} must be finite and > 0")
        if self.fast:
            self.update_fast(eta, eta_dot, tau_eta_applied_n_m, dt_s, learn)
            return self.p_hat.copy()
        y_f, tau_f = self.regressor.update(eta, eta_dot, tau_eta_applied_n_m, dt_s)
        if not learn or self.regressor.age_s < self._warmup_s:
            return self.p_hat.copy()
        y = y_f[self._rows]
        t = tau_f[self._rows]
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(t))):
            return self.p_hat.copy()
        self.p_hat, self._p = rls_step(self.p_hat, self._p, y, t, self._r, self.bounds)
        if math.isfinite(self.config.forgetting_time_s):
            lam = math.exp(-dt_s / self.config.forgetting_time_s)
            # Forget only while P is below its prior: unexcited directions must not wind up.
            if float(np.trace(self._p)) / lam <= self._p_max_trace:
                self._p = self._p / lam
        resid = t - y @ self.p_hat
        self.last_residual = resid
        self.excitation.update(y, resid, dt_s)
        self.learned_s += dt_s
        return self.p_hat.copy()

    def update_fast(self, eta, eta_dot, tau_eta_applied_n_m, dt_s: float, learn: bool = True) -> None:
        """:meth:`update` compiled (the same RLS step, rls.rls_step_compiled; the k×k inverse, k = used rows
        ≤ 3, in closed form). p̂ lands in ``self.p_hat`` (a new array when it changes). dt_s already checked."""
        reg = self.regressor
        reg.update(eta, eta_dot, tau_eta_applied_n_m, dt_s)
        if not learn or reg.age_s < self._warmup_s:
            return
        t_f = self.config.forgetting_time_s
        fk = self._forget_key
        if fk is None or fk[0] != dt_s:
            fk = self._forget_key = (dt_s, math.exp(-dt_s / t_f) if math.isfinite(t_f) else -1.0)
        out = self._out
        if not _identifier_step(self._ph, self._pm, reg.y_f, reg.tau_f, self._idx, self._box,
                                (self._r, fk[1], self._p_max_trace), out):
            return
        self.p_hat = self._ph.copy()
        self.last_residual = out[2].copy()
        self.excitation.update(out[0], out[2], dt_s)
        self.learned_s += dt_s

    def _p_matrix(self) -> np.ndarray:
        return self._pm.copy() if self.fast else self._p

    @property
    def covariance(self) -> np.ndarray:
        """RLS P rescaled to the observed residual variance and correlation (kg m²)²."""
        p = self._p_matrix()
        scale = self.excitation.noise_scale()
        if not math.isfinite(scale):
            return p.copy()
        return p * (scale / self._r)

    @property
    def std_kg_m2(self) -> np.ndarray:
        """Per-parameter standard deviation (kg m²): the confidence band is p̂ ± 2·std."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, math.inf))

    def valid(self) -> np.ndarray:
        """Bool per parameter (Ixx, Iyy, Izz): the excitation determined it (see excitation.py)."""
        return self.excitation.valid(self.p_hat)

    def relative_std(self) -> np.ndarray:
        return self.excitation.relative_std(self.p_hat)


# --- the whole law ------------------------------------------------------------------------
class InertiaAdaptiveController:
    """Eq. (10) tracking control + eq. (11) gradient law + lag-aware identifier, one step at a time.

    ``use="gradient"``: the controller's Y p̂ uses the gradient-law estimate (the paper's closed loop);
    ``use="identifier"``: it uses the identifier's estimate (the best one). Both estimators are
    updated every step from the same measurements.
    """

    def __init__(self, gains: TrackingGains, gradient: GradientLawConfig, identifier: IdentifierConfig,
                 p0_kg_m2, bounds: ParameterBox, use: str = "identifier", fast: bool = True) -> None:
        if use not in ("gradient", "identifier"):
            raise ValueError(f"use = {use!r}: expected 'gradient' or 'identifier'")
        self.gains = gains
        self.use = use
        self.fast = bool(fast)
        self.gradient = GradientInertiaLaw(gradient, p0_kg_m2, bounds)
        # an IdentifierConfig builds the lag-aware identifier on applied torques; any other object is an
        # identifier with its interface (laws/inertia_commanded.py: commanded outputs)
        self.identifier = (LagAwareIdentifier(identifier, p0_kg_m2, bounds, fast=fast)
                           if isinstance(identifier, IdentifierConfig) else identifier)
        self._terms: TrackingTerms | None = None
        self._stepped = False
        # the fast path's arrays: Λ, rows (Kp, Kd), the terms' rows (η̃, η̃̇, u, v, s), Y, τ_η
        self._lam, self._kk = gains.lam_1_s, np.array([gains.kp_n_m_per_rad, gains.kd_n_m_s_per_rad], float)
        self._buf, self._y, self._tau = np.zeros((5, 3)), np.zeros((3, 3)), np.zeros(3)

    @property
    def last_terms(self) -> TrackingTerms | None:
        """The last step's eq. (6) terms (None before the first step)."""
        if self.fast and self._stepped:
            b = self._buf.copy()
            return TrackingTerms(b[0], b[1], b[2], b[3], b[4], self._y.copy())
        return self._terms

    @property
    def p_hat(self) -> np.ndarray:
        """The estimate the controller uses."""
        return (self.gradient.p_hat if self.use == "gradient" else self.identifier.p_hat).copy()

    def update(self, eta, eta_dot, reference, tau_eta_applied_n_m, dt_s: float,
               adapt: bool = True) -> np.ndarray:
        """One control step; returns the commanded τ_η (N m, ψ θ φ).

        reference = (η_d, η̇_d, η̈_d); tau_eta_applied_n_m is the torque the motors applied at this
        sample (from the reported thrusts) — or, for an identifier of commanded outputs, its drive
        (laws/inertia_commanded.py). ``adapt=False`` freezes both estimators (e.g. on the
        ground or before the excitation starts) while still controlling.
        """
        self.identifier.update(eta, eta_dot, tau_eta_applied_n_m, dt_s, learn=adapt)
        if self.fast:
            return self._update_fast(eta, eta_dot, reference, dt_s, adapt)
        terms = tracking_terms(self.gains, eta, eta_dot, *reference)
        self._terms = terms
        if adapt:
            gf = self.identifier.regressor
            self.gradient.update(terms, dt_s, gf.y_f, gf.tau_f, self.identifier.config.rows)
        return paper_torque(self.gains, terms, self.p_hat)

    def _update_fast(self, eta, eta_dot, reference, dt_s: float, adapt: bool) -> np.ndarray:
        """:meth:`update` after the identifier's step, compiled (laws/inertia_terms.py)."""
        buf, y = self._buf, self._y
        eta_d, eta_dot_d, eta_ddot_d = reference
        compiled.tracking_compiled(np.asarray(eta, float), np.asarray(eta_dot, float), np.asarray(eta_d, float),
                                   np.asarray(eta_dot_d, float), np.asarray(eta_ddot_d, float), self._lam, buf, y)
        self._stepped = True
        if adapt:
            gf = self.identifier.regressor
            self.gradient.update_fast(buf[4], y, dt_s, gf.y_f, gf.tau_f, self.identifier.config.rows)
        p = self.gradient.p_hat if self.use == "gradient" else self.identifier.p_hat
        compiled.paper_torque_compiled(self._kk, buf, y, p, self._tau)
        return self._tau.copy()
