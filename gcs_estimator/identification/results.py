"""From the fitted ratios to the figures a user wants, each with its uncertainty, its source and a validity
flag that is a measured confidence.

Scale: from commanded outputs the torques and the lift are known only up to the max thrust per motor
T_max, so the fits give a = I/T_max, d = D/T_max, b (torque/T_max) and β = m/T_max. One absolute figure
fixes the rest: T_max given (a test stand) → I = a·T_max, m = β·T_max; the mass given (a scale) →
T_max = m/β, I = a·m/β. With neither, only the ratios are reported (and the hover thrust fraction
β·g/n, which needs no scale).

Validity (each estimate says why when it is not valid):
- inertia axis j: excitation SNR_j ≥ snr_min (the filtered ω̇ stands above its noise, which also keeps the
  errors-in-variables bias below 1/SNR²) AND 2σ/value < rel_2sigma_max AND the scale is known;
- mass / max thrust: ≥ min_airborne_s of usable data AND 2σ/value < rel_2sigma_max;
- motor time constant: an axis excited, the profile minimum inside the grid, 2σ/τ < tau_rel_2sigma_max;
- damping axis j: its axis excited, and its uncertainty worth < rel_2sigma_max of the inertial torque
  (2σ_D·rms ω < rel·I·rms ω̇) or of its own value;
- constant torque axis j: 2σ < 0.5 % of that axis's torque authority T_max·Σ_i |B_ji|.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

G_M_S2 = 9.80665
AXES = ("roll", "pitch", "yaw")
WIND_AUTHORITY_FRACTION = 0.005


@dataclass(frozen=True)
class Estimate:
    value: float = math.nan
    std: float = math.nan
    valid: bool = False
    source: str = "identified"      # "given" (the airframe file) | "identified" (from the flight, with what is given)
    reason: str = ""                # why it is not valid ("" when valid)
    unit: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


def rel_2sigma(value: float, std: float) -> float:
    return 2.0 * std / abs(value) if value != 0.0 and math.isfinite(value) else math.inf


@dataclass
class IdentificationResult:
    inertia_kg_m2: tuple[Estimate, Estimate, Estimate]
    mass_kg: Estimate
    max_thrust_per_motor_n: Estimate
    motor_time_constant_s: Estimate
    damping_n_m_s_rad: tuple[Estimate, Estimate, Estimate]
    constant_torque_n_m: tuple[Estimate, Estimate, Estimate]     # body FRD, the contract's "wind torque"
    inertia_per_max_thrust_m_s2: tuple[Estimate, Estimate, Estimate]
    mass_per_max_thrust_kg_per_n: Estimate
    hover_thrust_fraction: Estimate
    diagnostics: dict = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    rotational: object | None = None       # fits.RotationalFit
    translational: object | None = None    # fits.TranslationalFit
    thrust_per_rpm2: Estimate | None = None   # N/rpm², k of the rpm motor model (rotor.py); None: the curve model


def _scaled(ratio: Estimate, scale: Estimate, unit: str) -> Estimate:
    """ratio × scale with relative errors added in quadrature (independent fits)."""
    if not (math.isfinite(ratio.value) and math.isfinite(scale.value)):
        reason = ratio.reason or scale.reason
        return Estimate(math.nan, math.nan, False, "identified", reason, unit)
    v = ratio.value * scale.value
    rel = math.hypot(ratio.std / abs(ratio.value) if ratio.value else math.inf,
                     scale.std / abs(scale.value) if scale.std > 0 else 0.0)
    valid = ratio.valid and scale.valid
    return Estimate(v, abs(v) * rel, valid, "identified", "" if valid else (ratio.reason or scale.reason), unit)


def scale_estimates(beta: Estimate, mass_given: float | None, tmax_given: float | None,
                    caveat: tuple[str, str] = ("", "")) -> tuple[Estimate, Estimate, Estimate]:
    """(max thrust per motor as reported, the max thrust that scales the other figures, mass) from
    β = m/T_max and whichever absolute figure the airframe gives. ``caveat`` (battery.scale_caveat): why the
    figures a given max thrust scales are not valid, why an identified max thrust is not valid."""
    unit_t, unit_m = "N", "kg"
    why_given, why_identified = caveat
    if tmax_given is not None:
        shown = Estimate(tmax_given, 0.0, True, "given", "", unit_t)
        t = Estimate(tmax_given, 0.0, not why_given, "given", why_given, unit_t)
    elif mass_given is not None and math.isfinite(beta.value) and beta.value > 0:
        v = mass_given / beta.value
        t = Estimate(v, v * beta.std / beta.value, beta.valid, "identified", beta.reason, unit_t)
        shown = t if not why_identified else Estimate(v, t.std, False, "identified", beta.reason or why_identified,
                                                      unit_t)
    else:
        why = beta.reason if mass_given is not None else \
            "no absolute scale: give mass_kg or max_thrust_per_motor_n in the airframe (the ratios are identified)"
        t = shown = Estimate(math.nan, math.nan, False, "identified", why, unit_t)
    if mass_given is not None:
        m = Estimate(mass_given, 0.0, True, "given", "", unit_m)
    elif tmax_given is not None:
        m = _scaled(beta, t, unit_m)
        m = Estimate(m.value, m.std, m.valid, "identified", m.reason, unit_m)
    else:
        m = Estimate(math.nan, math.nan, False, "identified", t.reason, unit_m)
    return shown, t, m


def inertia_ratio_estimates(rot, diag: dict, opts, base_reason: str) -> list[Estimate]:
    """I/T_max per axis, with the validity rules of the module docstring."""
    out = []
    for j, axis in enumerate(AXES):
        if rot is None:
            out.append(Estimate(math.nan, math.nan, False, "identified", base_reason, "m·s²"))
            continue
        a, s = float(rot.p[j]), float(rot.std[j])
        snr = diag["excitation_snr"][j]
        reason = base_reason
        if not reason and not snr >= opts.snr_min:
            reason = f"too little excitation on {axis} (SNR of the filtered rate derivative {snr:.1f} < {opts.snr_min:g})"
        if not reason and a <= 0.0:
            reason = f"non-physical inertia on {axis} (I/T_max = {a:.3g} <= 0)"
        d, sd = float(rot.p[3 + j]), float(rot.std[3 + j])
        if not reason and d + 2.0 * sd < 0.0:
            # closed loop without enough excitation: the commanded torque is the rate controller's function of
            # the measured rate, and the fit reproduces the controller (a negative "damping") instead of the airframe
            reason = f"negative damping on {axis}: the fit follows the rate controller, not the airframe (too little excitation)"
        if not reason and rel_2sigma(a, s) >= opts.rel_2sigma_max:
            reason = (f"uncertain on {axis}: 2σ = {100 * rel_2sigma(a, s):.1f} % of the value "
                      f"(valid below {100 * opts.rel_2sigma_max:g} %)")
            r2, ratio = rot.r2[j], rot.std_ratio[j]
            if r2 < 0.9 or (math.isfinite(ratio) and ratio > 3.0):
                reason += (f"; held back by unmodelled dynamics: the model explains {100 * r2:.0f} % of the torque, "
                           f"uncertainty {ratio:.1f}× the white-noise figure")
        out.append(Estimate(a, s, not reason, "identified", reason, "m·s²"))
    return out


def damping_estimates(rot, ratios: list[Estimate], t_max: Estimate, diag: dict, given, opts) -> list[Estimate]:
    unit = "N·m·s/rad"
    if given is not None:
        return [Estimate(float(v), 0.0, True, "given", "", unit) for v in given]
    out = []
    for j in range(3):
        if rot is None or not math.isfinite(t_max.value):
            out.append(Estimate(math.nan, math.nan, False, "identified", ratios[j].reason or t_max.reason, unit))
            continue
        d, s = float(rot.p[3 + j]), float(rot.std[3 + j])
        torque_eq = 2.0 * s * diag["rms_omega_rad_s"][j] < opts.rel_2sigma_max * abs(rot.p[j]) * diag["rms_domega_rad_s2"][j]
        reason = ratios[j].reason
        if not reason and not (torque_eq or rel_2sigma(d, s) < opts.rel_2sigma_max):
            reason = f"uncertain on {AXES[j]}: 2σ = {2 * s * t_max.value:.2g} N·m·s/rad"
        reason = reason or t_max.reason
        out.append(Estimate(d * t_max.value, s * t_max.value, not reason, "identified", reason, unit))
    return out


def constant_torque_estimates(rot, ratios: list[Estimate], t_max: Estimate, torque_matrix_m: np.ndarray
                              ) -> list[Estimate]:
    """Valid only where the axis's model is trusted (its inertia ratio valid): without excitation the fit can
    follow the controller, and its constant term is then not the airframe's."""
    unit = "N·m"
    out = []
    for j in range(3):
        if rot is None or not math.isfinite(t_max.value):
            out.append(Estimate(math.nan, math.nan, False, "identified", ratios[j].reason or t_max.reason, unit))
            continue
        b, s = -float(rot.p[6 + j]), float(rot.std[6 + j])
        limit = WIND_AUTHORITY_FRACTION * float(np.abs(torque_matrix_m[j]).sum())
        reason = ratios[j].reason
        if not reason and not 2.0 * s < limit:
            reason = f"uncertain on {AXES[j]}: 2σ = {2 * s * t_max.value:.2g} N·m (valid below {limit * t_max.value:.2g})"
        reason = reason or (t_max.reason if not t_max.valid else "")
        out.append(Estimate(b * t_max.value, s * t_max.value, not reason, "identified", reason, unit))
    return out


def tau_estimate(rot, ratios: list[Estimate], given: float | None, applied: bool, opts, base_reason: str) -> Estimate:
    unit = "s"
    if applied:
        return Estimate(0.0, 0.0, True, "given", "", unit) if given is None else Estimate(given, 0.0, True, "given", "", unit)
    if given is not None:
        return Estimate(given, 0.0, True, "given", "", unit)
    if rot is None:
        return Estimate(math.nan, math.nan, False, "identified", base_reason, unit)
    tau, s = rot.tau_s, rot.tau_std_s
    reason = base_reason
    excited = [r for r in ratios if "excitation" not in r.reason]
    if not reason and not excited:
        reason = "too little excitation on every axis to see the motor lag"
    if not reason and rot.tau_at_bound:
        reason = (f"best fit at the search bound τ = {tau * 1e3:.1f} ms "
                  f"({'lag below resolution' if tau < 1e-9 else 'lag beyond the grid'})")
    if not reason and rel_2sigma(tau, s) >= opts.tau_rel_2sigma_max:
        reason = f"uncertain: 2σ = {100 * rel_2sigma(tau, s):.0f} % of τ (valid below {100 * opts.tau_rel_2sigma_max:g} %)"
    return Estimate(tau, s, not reason, "identified", reason, unit)


def beta_estimate(trans, airborne_s: float, base_reason: str, opts) -> Estimate:
    """β = m/T_max = 1/k. Its std adds, in quadrature, the relative error an accelerometer z bias of
    ``opts.accel_bias_std_m_s2`` makes (|f_z| ≈ g in flight): hover data cannot tell the two apart."""
    unit = "kg/N"
    if trans is None or base_reason:
        return Estimate(math.nan, math.nan, False, "identified",
                        base_reason or f"too little airborne data ({airborne_s:.1f} s)", unit)
    beta = 1.0 / trans.k if trans.k > 0 else math.nan
    s = math.hypot(trans.k_std / trans.k, opts.accel_bias_std_m_s2 / G_M_S2) * beta if trans.k > 0 else math.nan
    reason = ""
    if airborne_s < opts.min_airborne_s:
        reason = f"too little airborne data ({airborne_s:.1f} s < {opts.min_airborne_s:g} s)"
    elif not beta > 0:
        reason = "non-physical mass / thrust ratio (<= 0)"
    elif rel_2sigma(beta, s) >= opts.rel_2sigma_max:
        reason = f"uncertain: 2σ = {100 * rel_2sigma(beta, s):.1f} % of the value"
    return Estimate(beta, s, not reason, "identified", reason, unit)
