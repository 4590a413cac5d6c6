"""The passive identification pipeline: a flight on the IMU clock + an airframe → identified figures.

    FlightData ──masks (airborne, saturation, gaps)──► Intervals ──chunks──► RegressorRows ──► BlockGrams
                                                                                                │
           IdentificationResult ◄── results.* (scale, validity) ◄── fits (separable LS, sandwich)┘

Pure: arrays and dt in, a result out (``progress`` is an optional callback taking the fraction done).
The rows are folded into Gram matrices chunk by chunk, so a live mode can feed the same objects as
telemetry arrives. :func:`fit_traces` recomputes, for the outputs, the filtered measured and modelled
torques and lift at the identified parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from gcs_estimator.config.airframe import Airframe
from gcs_estimator.identification import battery as bat
from gcs_estimator.identification import results as R
from gcs_estimator.identification import rotor
from gcs_estimator.identification.dataset import FlightData, gyro_noise_std
from gcs_estimator.identification.filters import LowPass, guard_rows
from gcs_estimator.identification.fits import fit_rotational, fit_translational, tau_grid
from gcs_estimator.identification.motor import normalized_command, saturated, thrust_fraction
from gcs_estimator.identification.normal_eq import BlockGrams
from gcs_estimator.identification.regressor import N_PARAMS, RegressorRows, applied_mean_weight, intervals


@dataclass(frozen=True)
class IdentifyOptions:
    bandwidth_rad_s: float = 25.0        # rad/s, the common low-pass a²/(s + a)²
    tau_max_s: float = 0.25              # s, longest motor time constant searched
    tau_points: int = 41                 # grid points (uniform in √τ)
    block_s: float = 0.5                 # s, rows per Gram block (>> residual correlation time)
    airborne_height_m: float = 0.3       # m above the ground reference = airborne (when a position exists)
    hover_fraction_airborne: float = 0.7 # without a position: airborne when Σ thrust >= this × its hover level
    snr_min: float = 20.0                # excitation: filtered ω̇ rms / its noise std
    rel_2sigma_max: float = 0.02         # valid below this 2σ / value (inertia, mass, max thrust)
    tau_rel_2sigma_max: float = 0.10     # the same for the motor time constant
    min_airborne_s: float = 2.0          # s, of usable rows for the mass / thrust ratio
    accel_bias_std_m_s2: float = 0.02    # m/s², assumed 1σ accelerometer z bias (a systematic error of m/T_max)
    max_saturated_fraction: float = 0.5  # of the airborne rows; above it the fits are not trusted


def airborne_mask(data: FlightData, f_sum: np.ndarray, opts: IdentifyOptions) -> np.ndarray:
    """Height above the ground reference when the log has a position; else the thrust: Σ f at least
    ``hover_fraction_airborne`` of its hover level (the median of the upper half of Σ f). When the log has the
    vehicle's landed state, it must say IN_AIR too (as ``listen`` judges it: a take-off climb is left out)."""
    if data.height_m is not None:
        air = data.height_ok & (data.height_m > opts.airborne_height_m)
        return air & data.in_air if data.in_air is not None else air
    hi = f_sum[f_sum >= 0.5 * np.nanpercentile(f_sum, 99)] if f_sum.size else f_sum
    return f_sum >= opts.hover_fraction_airborne * float(np.median(hi)) if hi.size else np.zeros(f_sum.size, bool)


def _missing_outputs_reason(data: FlightData, af: Airframe) -> str:
    if data.outputs is None or not data.outputs_ok.any():
        return "no actuator outputs in LOG"
    if data.outputs.shape[1] < af.n_rotors:
        return f"LOG has {data.outputs.shape[1]} motor outputs, the airframe lists {af.n_rotors}"
    return ""


@dataclass(frozen=True)
class Prepared:
    command: np.ndarray        # (N, n) normalized
    good: np.ndarray           # (N,) usable samples
    airborne: np.ndarray       # (N,)
    saturated: np.ndarray      # (N,)
    grid_s: np.ndarray         # τ candidates
    fit_tau: bool
    supply: np.ndarray | None = None   # (N,) the battery's thrust factor (V/V_ref)²; None: not corrected


def corrects_voltage(af: Airframe, voltage_v: np.ndarray | None) -> bool:
    """The thrust is scaled by the battery: the airframe says at which voltage its thrust holds, the telemetry
    has the voltage, and the outputs are commands (applied outputs already carry the battery's share)."""
    return (af.motor.thrust_voltage_v is not None and voltage_v is not None
            and af.motor.actuator_feedback == "commanded")


def prepare(data: FlightData, af: Airframe, opts: IdentifyOptions) -> Prepared:
    x = normalized_command(data.outputs[:, :af.n_rotors], af.motor)
    f_sum = thrust_fraction(x, af.motor.thrust_curve).sum(axis=1)
    air = airborne_mask(data, f_sum, opts)
    sat = saturated(x) if data.saturated is None else data.saturated
    good = data.imu_ok & data.outputs_ok & air & ~sat
    applied = af.motor.actuator_feedback == "applied"
    if applied or af.motor.time_constant_s is not None:
        grid, fit_tau = np.array([0.0 if applied else af.motor.time_constant_s]), False
    else:
        grid, fit_tau = tau_grid(opts.tau_max_s, opts.tau_points), True
    supply = bat.supply_scale(data.voltage_v, af.motor.thrust_voltage_v) if corrects_voltage(af, data.voltage_v) \
        else None
    return Prepared(x, good, air, sat, grid, fit_tau, supply)


def _intervals(data: FlightData, af: Airframe, prep: Prepared):
    w = applied_mean_weight(af.motor.time_constant_s, data.dt_s) if af.motor.actuator_feedback == "applied" else None
    return intervals(data.gyro_rad_s, data.accel_m_s2, prep.command, prep.good, data.dt_s, applied_weight=w,
                     supply=prep.supply)


def _accumulate(data: FlightData, af: Airframe, prep: Prepared, opts: IdentifyOptions,
                progress: Callable[[float], None] | None) -> tuple[BlockGrams, BlockGrams]:
    iv = _intervals(data, af, prep)
    rows = RegressorRows(af.torque_matrix_m(), af.motor.thrust_curve, prep.grid_s, data.dt_s,
                         opts.bandwidth_rad_s, guard_rows(opts.bandwidth_rad_s, data.dt_s))
    K = prep.grid_s.size
    g_rot, g_tr = BlockGrams(3, N_PARAMS + K), BlockGrams(1, 1 + K)
    step = max(1, int(round(opts.block_s / data.dt_s)))
    if progress is not None:
        progress(0.0)
    for i in range(0, len(iv), step):
        rot, trans, _ = rows(iv.rows(slice(i, i + step)))
        g_rot.add(rot)
        g_tr.add([trans])
        if progress is not None:
            progress(min(1.0, (i + step) / len(iv)))
    return g_rot, g_tr


def _diagnostics(data: FlightData, af: Airframe, prep: Prepared, g_rot: BlockGrams, opts: IdentifyOptions) -> dict:
    sigma = gyro_noise_std(data.gyro_rad_s, prep.good)
    airborne = int(prep.airborne.sum())
    diag = diagnostics_from(g_rot, sigma, data.dt_s, airborne, int((prep.saturated & prep.airborne).sum()), opts)
    diag["battery"] = bat.stats(data.voltage_v, prep.airborne, af.motor.thrust_voltage_v, prep.supply is not None,
                                data.voltage_source, af.motor.actuator_feedback == "applied")
    return diag


def diagnostics_from(g_rot: BlockGrams, sigma: np.ndarray, dt_s: float, airborne_rows: int,
                     saturated_airborne_rows: int, opts: IdentifyOptions) -> dict:
    """The diagnostics of a fit from its rotational Grams, the gyro noise (3,) and the row counts (a live
    identifier keeps these running)."""
    G3, n = g_rot.total()
    lp = LowPass(opts.bandwidth_rad_s, dt_s, 1)
    gain = lp.noise_gain(np.array([1.0, -1.0]) / dt_s)
    nz = np.maximum(n, 1)
    mean_dw = np.array([G3[j][j, 6 + j] for j in range(3)]) / nz
    ms_dw = np.array([G3[j][j, j] for j in range(3)]) / nz
    rms_dw = np.sqrt(np.maximum(ms_dw - mean_dw ** 2, 0.0))
    rms_w = np.sqrt(np.array([G3[j][3 + j, 3 + j] for j in range(3)]) / nz)
    return {
        "rows_used": [int(v) for v in n],
        "airborne_s": airborne_rows * dt_s,
        "usable_s": float(n[0]) * dt_s,
        "saturated_fraction": float(saturated_airborne_rows / airborne_rows) if airborne_rows else 0.0,
        "gyro_noise_rad_s": sigma.tolist(),
        "excitation_snr": (rms_dw / np.maximum(sigma * gain, 1e-12)).tolist(),
        "rms_domega_rad_s2": rms_dw.tolist(),
        "rms_omega_rad_s": rms_w.tolist(),
        "imu_rate_hz": 1.0 / dt_s,
    }


def identify(data: FlightData, af: Airframe, opts: IdentifyOptions = IdentifyOptions(),
             progress: Callable[[float], None] | None = None) -> R.IdentificationResult:
    if rotor.uses_rpm(af):
        missing = rotor.missing_reason(data, af)
        if missing:
            return rotor.to_rpm_result(_assemble(af, opts, None, None, {"imu_rate_hz": 1.0 / data.dt_s},
                                                 f"{missing}: cannot identify", missing), af, data.rotor_source)
        view, af_view = rotor.thrust_view(data, af)
        return rotor.to_rpm_result(_identify(view, af_view, opts, progress), af, data.rotor_source)
    return _identify(data, af, opts, progress)


def _identify(data: FlightData, af: Airframe, opts: IdentifyOptions,
              progress: Callable[[float], None] | None) -> R.IdentificationResult:
    missing = _missing_outputs_reason(data, af)
    if missing:
        return _assemble(af, opts, None, None, {"imu_rate_hz": 1.0 / data.dt_s}, f"{missing}: cannot identify", missing)
    prep = prepare(data, af, opts)
    g_rot, g_tr = _accumulate(data, af, prep, opts, progress)
    return fit_grams(af, opts, g_rot, g_tr, prep.grid_s, prep.fit_tau, _diagnostics(data, af, prep, g_rot, opts))


def fit_grams(af: Airframe, opts: IdentifyOptions, g_rot: BlockGrams, g_tr: BlockGrams, grid_s: np.ndarray,
              fit_tau: bool, diag: dict) -> R.IdentificationResult:
    """The result from accumulated normal equations (the rows of :func:`identify`, or a live stream's)."""
    base = ""
    if diag["saturated_fraction"] > opts.max_saturated_fraction:
        base = f"saturation: {100 * diag['saturated_fraction']:.0f} % of the airborne samples have a motor at a limit"
    fixed = {}
    if af.damping_n_m_s_rad is not None and af.max_thrust_per_motor_n is not None:
        fixed = {3 + j: d / af.max_thrust_per_motor_n for j, d in enumerate(af.damping_n_m_s_rad)}
    excited = np.asarray(diag["excitation_snr"], dtype=float) >= opts.snr_min
    rot = fit_rotational(g_rot, grid_s, fixed, fit_tau, excited)
    if rot is None and not base:
        base = f"too little usable airborne data ({diag['usable_s']:.1f} s)"
    w_lift = _lift_weights(rot, g_tr, grid_s, fit_tau, af, opts, diag, base)
    trans = fit_translational(g_tr, w_lift, float(np.sqrt(grid_s) @ w_lift) ** 2)
    return _assemble(af, opts, rot, trans, diag, base, "")


def _lift_weights(rot, g_tr: BlockGrams, grid_s: np.ndarray, fit_tau: bool, af: Airframe, opts: IdentifyOptions,
                  diag: dict, base: str) -> np.ndarray:
    """The τ of the lift fit: the rotational fit's when τ is given or identified validly; otherwise the lift's own
    best grid point (the profile −f_z = k·Σf(τ_k) from the same Gram), which hover hardly depends on."""
    K = grid_s.size
    if rot is not None:
        ratios = R.inertia_ratio_estimates(rot, diag, opts, base)
        tau = R.tau_estimate(rot, ratios, af.motor.time_constant_s, af.motor.actuator_feedback == "applied", opts, base)
        if tau.valid or not fit_tau:
            return rot.target_weights
    G = g_tr.total()[0][0]
    d = np.diag(G)[1:]
    cost = G[0, 0] - np.where(d > 0, G[0, 1:] ** 2 / np.maximum(d, 1e-300), 0.0)
    return np.eye(K)[int(np.argmin(cost))]


def _assemble(af, opts, rot, trans, diag, base, missing) -> R.IdentificationResult:
    ratios = R.inertia_ratio_estimates(rot, diag, opts, base)
    beta = R.beta_estimate(trans, diag.get("usable_s", 0.0), base, opts)
    caveat = bat.scale_caveat(diag.get("battery"))
    t_shown, t_max, mass = R.scale_estimates(beta, af.mass_kg, af.max_thrust_per_motor_n, caveat[:2])
    inertia = tuple(R._scaled(r, t_max, "kg·m²") for r in ratios)
    hover = R.Estimate(beta.value * R.G_M_S2 / af.n_rotors, beta.std * R.G_M_S2 / af.n_rotors, beta.valid,
                       "identified", beta.reason, "")
    notes = [caveat[2]] if caveat[2] else []
    if af.mass_kg is not None and af.max_thrust_per_motor_n is not None and beta.valid:
        m_id = beta.value * af.max_thrust_per_motor_n
        notes.append(f"mass and max thrust both given: the flight says m = {m_id:.3f} ± {beta.std * af.max_thrust_per_motor_n:.3f} kg "
                     f"from the max thrust (given {af.mass_kg:g} kg)")
    if af.damping_n_m_s_rad is not None and af.max_thrust_per_motor_n is None:
        notes.append("damping_n_m_s_rad is used only with max_thrust_per_motor_n; identified instead")
    res = R.IdentificationResult(
        inertia_kg_m2=inertia, mass_kg=mass, max_thrust_per_motor_n=t_shown,
        motor_time_constant_s=R.tau_estimate(rot, ratios, af.motor.time_constant_s,
                                             af.motor.actuator_feedback == "applied", opts, base),
        damping_n_m_s_rad=tuple(R.damping_estimates(
            rot, ratios, t_max, diag, af.damping_n_m_s_rad if af.max_thrust_per_motor_n is not None else None, opts)),
        constant_torque_n_m=tuple(R.constant_torque_estimates(rot, ratios, t_max, af.torque_matrix_m())),
        inertia_per_max_thrust_m_s2=tuple(ratios), mass_per_max_thrust_kg_per_n=beta,
        hover_thrust_fraction=hover, diagnostics=diag, notes=notes, rotational=rot, translational=trans)
    if missing:
        res.missing.append(f"{missing}: cannot identify inertia, mass, max thrust, motor time constant")
    return res


def fit_traces(data: FlightData, af: Airframe, res: R.IdentificationResult,
               opts: IdentifyOptions = IdentifyOptions()) -> dict[str, np.ndarray]:
    """Per interval: the filtered torque the identified model needs (I ω̇ + ω×Iω + Dω, per T_max) and the
    filtered torque the outputs gave (B f(τ)), and the same for the lift. Empty without a rotational fit."""
    rot = res.rotational
    if rotor.uses_rpm(af):
        if rot is None or rotor.missing_reason(data, af):
            return {}
        data, af = rotor.thrust_view(data, af)
    if rot is None or data.outputs is None:
        return {}
    prep = prepare(data, af, opts)
    iv = _intervals(data, af, prep)
    tau_lift = res.translational.tau_s if res.translational is not None else rot.tau_s
    rows = RegressorRows(af.torque_matrix_m(), af.motor.thrust_curve, np.array([rot.tau_s, tau_lift]), data.dt_s,
                         opts.bandwidth_rad_s, guard_rows(opts.bandwidth_rad_s, data.dt_s))
    fz = rows.filtered(iv)
    out = {"t_s": data.t_s[:-1] + 0.5 * data.dt_s, "used": rows.used(iv).astype(float)}
    for j, ax in enumerate("xyz"):
        z = rows.axis_rows(fz, j)
        out[f"model_torque_{ax}_per_tmax_m"] = z[:, :N_PARAMS] @ rot.p
        out[f"output_torque_{ax}_per_tmax_m"] = z[:, N_PARAMS]
    lift = rows.lift_rows(fz)
    k = res.translational.k if res.translational is not None else math.nan
    out["specific_force_up_m_s2"] = lift[:, 0]
    out["model_specific_force_up_m_s2"] = k * lift[:, 2]
    return out
