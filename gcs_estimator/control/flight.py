"""One control step of an identification experiment: references → laws → mixer → motor fractions.

Pure composition of the adaptive laws (no sockets, clocks, files or logging): arrays and dt_s in,
arrays out. Per step, with τ the flight time (s since the flight start) and the filtered state in the
paper's frame (η = (ψ, θ, φ), z up):

1. references: altitude z_d(τ) = take-off ramp + optional altitude sine (laws/mass.py
   ``TakeoffSineReference``); attitude η_d(τ) = the excitation (trajectories.py: eq. 22 or the
   multi-sine) + a slow position-hold tilt on the horizontal axes the vehicle is free to drift on
   (the rig's y; x and y in free flight). The position-hold tilt (≤ a few degrees) passes through a
   critically damped low-pass (ω_f = 4 rad/s) whose rate and acceleration are fed forward, so η̇_d, η̈_d
   are the derivatives of η_d. (Its D term answers the excitation itself — rolling moves y at the
   excitation frequency — and an unfed term there biased the eq. 11 law to the box bound in roll);
2. thrust: the eq. (12) altitude law with the mass estimate (eq. 13 gradient / lag-aware identifier);
3. torque: either the eq. (10)–(11) inertia controller with the lag-aware identifier
   (``[attitude] controller = "inertia"``) or the eq. (15)–(18) wind MRAC (``"mrac"``). On the
   educational rig the ψ row of τ_η is not commanded (the stand holds yaw);

   Who flies: ``[inertia] flown_by`` and ``[altitude] flown_by`` = ``"ours"`` or
   ``"paper"`` (the paper's eq. 10–11 / 12–13 closed loop flies, ours runs passively on the same
   telemetry — valid, since it needs only the applied thrusts and the motion). The record's paper
   columns are the gradient estimates only when the paper's law flies its loop, NaN otherwise; the
   ours columns are always the identifiers' (mass: the control's m̂ when ours flies);
4. the mixer: (τ_η, thrust) → motor thrusts with attitude priority → fractions of max thrust.

Every identifier uses only telemetry — η, η̇, z, v_z from the filters and the thrusts the vehicle
reports as applied (ACTUATOR_OUTPUT_STATUS) — plus the references, which are functions of τ and of
the recorded position. So a replay of the telemetry log recomputes the same estimates (replay.py).

Adaptation runs only while airborne (z_up > ``airborne_z_m``) and, for the inertia laws, from the
excitation start; on the ground contact torques and forces are not in the models.

``Flight.step`` returns a :class:`StepResult` (the command and what the step estimated); the record row
is filled from it outside the control step (outputs/records.py ``fill_step_row``), so control/ knows no
CSV columns.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_estimator.control import mixer
from gcs_estimator.control.actuation import Actuation
from gcs_estimator.control import trajectories as traj
from gcs_estimator.control.heading import HeadingHold
from gcs_estimator.config.service import AirframeConfig
from gcs_estimator.config.experiment import AXIS_NAMES, LAW_FLOWN, ExperimentConfig
from gcs_estimator.laws import inertia as inertia_law
from gcs_estimator.laws import inertia_commanded
from gcs_estimator.laws import mass as mass_law
from gcs_estimator.laws import wind as wind_law
from gcs_estimator.laws.projection import inertia_box_around

from gcs_estimator.control.step_io import (  # noqa: F401 — re-exported: the step's inputs and outputs
    NAN3,
    WIND_AT_BOUND_FRAC,
    WIND_SPREAD_S,
    WIND_VALID_SPREAD_FRAC,
    Estimates,
    Measurement,
    StepResult,
)

__all__ = ["Flight", "Measurement", "StepResult", "Estimates", "NAN3"]

_HOLD_FILTER_RAD_S = 4.0       # rad/s, ω_f of the position-hold tilt's low-pass (see step)
_STD_EVERY_STEPS = 25          # the inertia covariance is recomputed this often (results hold it between)


def _excitation(cfg: ExperimentConfig):
    x = cfg.excitation
    if x.kind == "eq22":
        e = x.eq22
        return traj.Eq22Excitation(axis=e.axis, start_s=x.start_s, amplitude_rad=math.radians(e.amplitude_deg),
                                   omega_rad_s=e.omega_rad_s)
    if x.kind == "multisine":
        m = x.multisine
        peaks = {"phi": m.roll_peak_deg, "theta": m.pitch_peak_deg, "psi": m.yaw_peak_deg}
        # the trajectories designs (rig: rig_multisine + the original yaw lines; free flight: the
        # low-drift phases and yaw lines, which bound the horizontal excursion); axes with peak 0 are dropped
        design = (traj.free_flight_multisine if cfg.experiment.rig_mode == "educational"
                  else traj.free_flight_multisine_low_drift)
        base = design(x.start_s, peaks["phi"] or 1.0, peaks["theta"] or 1.0, peaks["psi"] or 1.0)
        comps = tuple(c for c in base.components if peaks[AXIS_NAMES[traj.AXES[c.axis]]] > 0.0)
        return traj.MultiSineExcitation(comps, x.start_s)
    return None


def _rows_mask(rows) -> tuple[bool, bool, bool]:
    return tuple(a in rows for a in AXIS_NAMES)  # type: ignore[return-value]


class Flight:
    """The per-step composition for one experiment (see the module docstring).

    ``airframe`` is the service's geometry (arm length, max thrust, yaw coefficient); nothing else
    about the vehicle is known. ``gap_s``: a step whose dt exceeds it follows lost samples (the service's
    ``[link] gap_s``): it controls but does not adapt, and the identifiers' filters restart.
    """

    def __init__(self, cfg: ExperimentConfig, airframe: AirframeConfig, gap_s: float = math.inf) -> None:
        self.cfg = cfg
        self.gap_s = float(gap_s)
        self.duration_s = cfg.experiment.duration_s
        self.rig = cfg.experiment.rig_mode == "educational"
        self.airframe = mixer.Airframe(airframe.arm_length_m, airframe.max_thrust_per_motor_n,
                                       airframe.yaw_moment_per_thrust_m)
        self._fmax = float(airframe.max_thrust_per_motor_n)
        self._mixer = mixer.FastMixer(self.airframe)     # mix_info on plain floats (tests/test_mixer.py)
        self.service_airframe = airframe
        self.actuation = Actuation(airframe)             # applied / commanded outputs, thrust curve, battery
        self._build_altitude(cfg)

        self.excitation = _excitation(cfg)
        self.excitation_start_s = cfg.excitation.start_s if self.excitation is not None else math.inf
        h = cfg.position_hold
        self._hold = traj.LateralCorrectionGains(h.kp_rad_per_m, h.kd_rad_s_per_m, math.radians(h.limit_deg))
        # the hold tilt on (θ, φ) through the critically damped low-pass _HOLD_FILTER_RAD_S:
        # (h_θ, h_φ, ḣ_θ, ḣ_φ)
        self._hold_f = (0.0, 0.0, 0.0, 0.0)

        self.inertia = None
        self.mrac = None
        if cfg.inertia is not None:
            self._build_inertia(cfg)
        else:
            self._build_mrac(cfg)

        # Who flies each loop. The "paper" columns (records: *_paper) hold the eq. (11) / (13) gradient
        # estimate only while that law is in the control law it adapts ([inertia] / [altitude]
        # flown_by = "paper"); otherwise NaN. A gradient law run passively beside a loop
        # it does not drive has no restoring term (its p̂ is not in the error dynamics): p̂ = Γ∫Yᵀs is
        # then an open integral of someone else's tracking error, not the paper's method.
        self.paper_flies_attitude = self.inertia is not None and self.inertia.use == "gradient"
        self.paper_flies_altitude = self.altitude.estimator == "gradient"

        # state
        self.steps = 0
        self.tau_s = 0.0
        self.airborne = False
        self.adapting_s = 0.0          # s airborne with adaptation on
        self.saturated_steps = 0
        self.gaps = 0                  # steps that followed a gap longer than gap_s
        self._w_mean: list[float] | None = None    # running mean / variance of Ŵ (FRD body), N m, N² m²
        self._w_var: list[float] | None = None
        self._w_body = np.full(3, math.nan)           # Ŵ in FRD body axes at this step's attitude
        self.cmd_frac = np.zeros(4)    # the last command (fractions of max thrust)
        self._thrust_n = np.zeros(4)
        self._eta_d = np.zeros(3)
        self._eta_dot_d = np.zeros(3)
        self._eta_ddot_d = np.zeros(3)
        self._tau_eta = np.zeros(3)
        self._std = np.full(3, math.nan)
        self._heading = HeadingHold(hold=not self.rig)   # ψ₀ at arming held; ψ unwrapped (heading.py)

    def _build_altitude(self, cfg: ExperimentConfig) -> None:
        """The altitude reference and the eq. (12)–(13) law with the mass identifier."""
        a = cfg.altitude
        self.z_ref = mass_law.TakeoffSineReference(
            hover_m=cfg.takeoff.hover_m, takeoff_s=cfg.takeoff.takeoff_s,
            sine_start_s=max(a.sine_start_s, cfg.takeoff.takeoff_s),
            amplitude_m=a.sine_amplitude_m, frequency_hz=a.sine_frequency_hz)
        gains = mass_law.AltitudeGains(
            lambda_1_s=a.lambda_1_s, kd_n_s_m=a.kd_n_s_m, gamma_kg_s2_m2=a.gamma_kg_s2_m2,
            mass_min_kg=a.mass_min_kg, mass_max_kg=a.mass_max_kg, tilt_cos_min=a.tilt_cos_min,
            airborne_z_m=a.airborne_z_m)
        ig = a.identifier
        id_gains = mass_law.IdentifierGains(
            filter_hz=ig.filter_hz, memory_s=ig.memory_s, p0=ig.p0, settle_s=ig.settle_s,
            valid_after_s=ig.valid_after_s, valid_rel_std=ig.valid_rel_std)
        self.altitude = mass_law.AltitudeLaw(a.initial_mass_kg, gains, id_gains, LAW_FLOWN[a.flown_by])
        self._airborne_z = a.airborne_z_m

    def _build_inertia(self, cfg: ExperimentConfig) -> None:
        """The eq. (10)–(11) controller with the lag-aware identifier."""
        c = cfg.inertia
        mask = _rows_mask(c.rows)
        g = c.gradient
        ic = c.identifier
        ident = inertia_law.IdentifierConfig(
            bandwidth_rad_s=ic.bandwidth_rad_s, forgetting_time_s=ic.forgetting_time_s,
            initial_rel_std=ic.initial_rel_std, residual_std_n_m=ic.residual_std_n_m,
            warmup_s=ic.warmup_s, rows=mask, rel_std_threshold=ic.rel_std_threshold)
        box = inertia_box_around(c.initial_guess_kg_m2, c.bounds_factor)
        if self.actuation.commanded:           # commanded outputs: the motor model inside the identifier
            af = self.service_airframe
            motor = inertia_commanded.MotorModel(
                self._fmax, tuple(af.thrust_curve), tuple(map(tuple, self._mixer.allocation_rows)),
                af.motor_time_constant_s, fit_time_constant=af.motor_lag == "identified")
            ident = inertia_commanded.CommandedInertiaIdentifier(ident, motor, c.initial_guess_kg_m2, box)
        self.inertia = inertia_law.InertiaAdaptiveController(
            inertia_law.TrackingGains(c.kp_n_m_per_rad, c.kd_n_m_s_per_rad),
            inertia_law.GradientLawConfig(gamma=g.gamma, sigma_1_s=g.sigma_1_s,
                                          dead_zone_rad_s=g.dead_zone_rad_s, gamma_f=g.gamma_f, rows=mask),
            ident, c.initial_guess_kg_m2, box, use=LAW_FLOWN[c.flown_by])

    def _build_mrac(self, cfg: ExperimentConfig) -> None:
        """The eq. (15)–(18) wind MRAC."""
        m = cfg.mrac
        self.mrac = wind_law.WindMRAC(
            m.inertia_prior_kg_m2,
            wind_law.WindGains(lambda_1_s=m.lambda_1_s, ref_lambda_rad_s=m.ref_lambda_rad_s,
                               ref_zeta=m.ref_zeta, gamma=m.gamma, w_max_n_m=m.w_max_n_m),
            rig_mode=cfg.experiment.rig_mode)
        self._mrac_inertia = np.asarray(m.inertia_prior_kg_m2, float)
        self._wind_valid_after_s = m.valid_after_s

    # --- per step ------------------------------------------------------------------------------
    def done(self, tau_s: float) -> bool:
        return tau_s >= self.duration_s

    def step(self, tau_s: float, dt_s: float, m: Measurement, gap: bool = False) -> StepResult:
        """One control step at flight time ``tau_s`` over ``dt_s`` (see the module docstring). ``gap``: this
        step follows lost telemetry whatever dt_s says (the first step of a new time chain mid-flight)."""
        self.steps += 1
        self.tau_s = tau_s
        eta = m.eta
        # A gap (lost telemetry): this step's dt spans what the filters and laws never saw. Control on
        # it, but adapt on none of it, and let the identifiers' filters start again from this sample.
        gap = gap or dt_s > self.gap_s
        if gap:
            self.gaps += 1
            self.altitude.restart()
            if self.inertia is not None:
                self.inertia.identifier.restart()
        eta = self._heading.unwrap(eta)
        thrust = self._thrust_n
        self.actuation.thrusts(m, dt_s, thrust, gap)
        self.airborne = airborne = m.z_up_m > self._airborne_z

        # 1. references
        z_ref = self.z_ref.values(tau_s)         # (z_d, ż_d, z̈_d) as floats
        self._attitude_reference(tau_s, dt_s, eta, m.pos_ned_m, m.vel_ned_m_s)

        # 2. thrust (eq. 12, mass from eq. 13 / the identifier)
        u_n = float(self.altitude.update(z_ref, m.z_up_m, m.vz_up_m_s, eta, thrust, dt_s, adapt=not gap)[0])

        # 3. torque
        adapt = self._torque(tau_s, dt_s, eta, m.eta_dot, thrust, airborne and not gap)
        if adapt:
            self.adapting_s += dt_s

        # 4. mixer
        saturated = self._mixer.mix_fractions(self._tau_eta, u_n, eta, self.cmd_frac)  # = mixer.mix_info, on floats
        self.actuation.commands(self.cmd_frac)           # thrust fractions → commands (curve, battery)
        if saturated:
            self.saturated_steps += 1
        return self._result(z_ref[0], saturated, adapt, gap)

    def _attitude_reference(self, tau_s: float, dt_s: float, eta, pos_ned_m, vel_ned_m_s) -> None:
        """(η_d, η̇_d, η̈_d) into self._eta_d, _eta_dot_d, _eta_ddot_d: the excitation + the position hold."""
        eta_d, eta_dot_d, eta_ddot_d = self._eta_d, self._eta_dot_d, self._eta_ddot_d
        if self.excitation is not None and tau_s >= self.excitation_start_s:
            r = self.excitation.reference(tau_s)
            rd, rv, ra = r[0].tolist(), r[1].tolist(), r[2].tolist()
        else:
            rd = rv = ra = (0.0, 0.0, 0.0)
        hold = self._hold
        if self.rig:
            h_theta = 0.0
            h_phi = traj.lateral_roll_correction_rad(float(pos_ned_m[1]), float(vel_ned_m_s[1]), hold)
        else:
            # heading frame: x_h forward, y_h right; +θ (nose up) accelerates −x_h, +φ accelerates +y_h
            psi = float(eta[0])
            c, s = math.cos(psi), math.sin(psi)
            xn, yn, vxn, vyn = (float(pos_ned_m[0]), float(pos_ned_m[1]),
                                float(vel_ned_m_s[0]), float(vel_ned_m_s[1]))
            xh, yh = c * xn + s * yn, -s * xn + c * yn
            vxh, vyh = c * vxn + s * vyn, -s * vxn + c * vyn
            h_phi = traj.lateral_roll_correction_rad(yh, vyh, hold)
            h_theta = -traj.lateral_roll_correction_rad(xh, vxh, hold)
        # Low-pass the hold tilt (critically damped, ω_f) and feed its rate and acceleration forward, so
        # (η_d, η̇_d, η̈_d) stay consistent: eq. (10)–(11) and the MRAC assume η̇_d, η̈_d are η_d's
        # derivatives (an unfed hold term at the excitation frequency biases eq. 11 — roll on the rig).
        w = _HOLD_FILTER_RAD_S                 # plain floats: semi-implicit Euler of h'' = w²(h_raw − h) − 2w h'
        h0, h1, hd0, hd1 = self._hold_f        # (sub-stepped beyond 20 ms: stable across a gap)
        h0, hd0, hdd0 = traj.hold_filter_step(h0, hd0, h_theta, dt_s, w)
        h1, hd1, hdd1 = traj.hold_filter_step(h1, hd1, h_phi, dt_s, w)
        self._hold_f = (h0, h1, hd0, hd1)
        # the excitation + the hold tilt on (θ, φ), written once per array (the same float additions); the
        # heading held is the one at arming (ψ₀), taken the shortest way round from ψ (error in (−π, π])
        eta_d[:] = (self._heading.reference(rd[0], float(eta[0])), rd[1] + h0, rd[2] + h1)
        eta_dot_d[:] = (rv[0], rv[1] + hd0, rv[2] + hd1)
        eta_ddot_d[:] = (ra[0], ra[1] + hdd0, ra[2] + hdd1)

    def _torque(self, tau_s: float, dt_s: float, eta, eta_dot, thrust, may_adapt: bool) -> bool:
        """τ_η (eq. 10 or eq. 16) into self._tau_eta (ψ zero on the rig); returns whether the law adapted."""
        if self.inertia is not None:
            adapt = may_adapt and tau_s >= self.excitation_start_s
            tau_applied = (self.actuation.drive if self.actuation.commanded else
                           inertia_law.tau_eta_from_motor_thrusts_fast(eta, thrust, self._mixer.allocation_rows))
            tau_eta = self.inertia.update(eta, eta_dot, (self._eta_d, self._eta_dot_d, self._eta_ddot_d),
                                          tau_applied, dt_s, adapt=adapt)
            ident = self.inertia.identifier
            if self.actuation.commanded and getattr(ident, "lag_resolved", False):
                self.actuation.set_lag(ident.tau_up_s, ident.tau_down_s)     # the mass identifier's motor model
        else:
            adapt = may_adapt
            w_prev = self.mrac.w_hat_eta_n_m
            tau_eta = self.mrac.update(eta, eta_dot, self._eta_d, dt_s, self._mrac_inertia)
            if not adapt:                      # WindMRAC has no freeze flag: undo this step's update
                self.mrac.w_hat_eta_n_m = w_prev
            w_body = self._w_body = self.mrac.wind_body_n_m(eta)     # once per step: spread and result
            if adapt:
                self._wind_spread(dt_s, w_body)
        t_eta = self._tau_eta
        t_eta[:] = tau_eta
        if self.rig:
            t_eta[0] = 0.0                     # ψ is held by the stand
        return adapt

    def _result(self, z_d_m: float, saturated: bool, adapt: bool, gap: bool) -> StepResult:
        alt = self.altitude
        if self.paper_flies_altitude:          # eq. (13) flies; ours (the identifier) runs passively
            mass, mass_paper = alt.mass_identifier_kg, alt.mass_gradient_kg
        else:
            mass, mass_paper = alt.mass_kg, math.nan
        if self.inertia is not None:
            ident = self.inertia.identifier
            if self.steps % _STD_EVERY_STEPS == 1 or self.steps == 1:
                self._std[:] = ident.std_kg_m2
            p, std = ident.p_hat, self._std
            p_paper = self.inertia.gradient.p_hat if self.paper_flies_attitude else NAN3
            wind = wind_std = NAN3
        else:
            p = std = p_paper = NAN3
            wind, wind_std = self._w_body, self.wind_std_n_m
        return StepResult(self.cmd_frac, self._eta_d, z_d_m, saturated, adapt, gap, mass, alt.identifier.std_kg,
                          mass_paper, p, std, p_paper, wind, wind_std)

    def _wind_spread(self, dt_s: float, w_body: np.ndarray) -> None:
        """Running mean and variance of Ŵ (FRD body) with time constant WIND_SPREAD_S (EWMA, on floats)."""
        w = w_body.tolist()
        m, v = self._w_mean, self._w_var
        if m is None:
            self._w_mean, self._w_var = w, [0.0, 0.0, 0.0]
            return
        a = min(1.0, dt_s / WIND_SPREAD_S)
        for k in range(3):
            d = w[k] - m[k]
            m[k] += a * d
            v[k] = (1.0 - a) * (v[k] + a * d * d)

    def _wind_valid(self) -> tuple[bool, bool, bool]:
        """Measured confidence of Ŵ per body axis (step_io: WIND_VALID_SPREAD_FRAC, WIND_AT_BOUND_FRAC)."""
        w_max = self.mrac.gains.w_max_n_m
        ok = (self.adapting_s >= self._wind_valid_after_s and self._w_var is not None
              and float(np.max(np.abs(self.mrac.w_hat_eta_n_m))) < WIND_AT_BOUND_FRAC * w_max)
        std = self.wind_std_n_m
        return tuple(bool(b) and ok and std[k] < WIND_VALID_SPREAD_FRAC * w_max
                     for k, b in enumerate(self.mrac.valid_body))  # type: ignore[return-value]

    @property
    def wind_std_n_m(self) -> tuple[float, float, float]:
        if self._w_var is None:
            return NAN3
        return tuple(math.sqrt(x) for x in self._w_var)

    # --- read-outs -----------------------------------------------------------------------------
    def estimates(self) -> Estimates:
        """Current estimates with validity (the excitation measure / identifier confidence)."""
        alt = self.altitude
        if self.inertia is not None:
            ident = self.inertia.identifier
            p = tuple(float(x) for x in ident.p_hat)
            std = tuple(float(x) for x in ident.std_kg_m2)
            v_i = tuple(bool(b) for b in ident.valid()) if self.steps else (False,) * 3
            p_paper = (tuple(float(x) for x in self.inertia.gradient.p_hat) if self.paper_flies_attitude
                       else NAN3)
        else:
            p = std = p_paper = NAN3
            v_i = (False, False, False)
        if self.mrac is not None and self.steps:
            w = tuple(float(x) for x in self.mrac.wind_body_n_m())
            v_w = self._wind_valid()
        else:
            w, v_w = NAN3, (False, False, False)
        if self.paper_flies_altitude:          # ours = the passive identifier (its std/validity below)
            m_ours, m_paper = float(alt.mass_identifier_kg), float(alt.mass_gradient_kg)
        else:
            m_ours, m_paper = float(alt.mass_kg), math.nan
        return Estimates(inertia_kg_m2=p, inertia_std_kg_m2=std, mass_kg=m_ours,
                         mass_std_kg=float(alt.identifier.std_kg), wind_torque_n_m=w,
                         wind_std_n_m=self.wind_std_n_m if self.mrac is not None else NAN3,
                         valid_inertia=v_i, valid_mass=bool(alt.identifier_valid) and self.steps > 0,
                         valid_wind=v_w, inertia_paper_kg_m2=p_paper,
                         mass_paper_kg=m_paper)

    def phase(self, tau_s: float) -> str:
        if tau_s < self.cfg.takeoff.takeoff_s:
            return "takeoff"
        if self.excitation is None:
            return "hover"
        if tau_s < self.excitation_start_s:
            return "settle"
        return "excitation"
