"""Inertia identification from *commanded* motor outputs (the service's ``[airframe] actuator_feedback =
"commanded"``): the lag-aware identifier of laws/inertia.py with the motor response inside it, the rotor
damping and the other aerodynamic torques fitted beside the inertia, and the motor lag (spin-up and
spin-down) identified by separable least squares over a grid of lags — the method and the code of the passive
pipeline (identification/fits.py, identification/normal_eq.py) on the active flight's filtered regressor.

Model (η = (ψ, θ, φ); body FRD; p = (Ixx, Iyy, Izz)) with what a real multirotor adds to the rigid body
(the aerodynamics of docs/vehicle-realism.md), each term linear in its coefficient:

    I ω̇ + ω × I ω + a(ω, v_b, f) = τ_b(f),   a = D ω − w_b + G S (q, p, 0)ᵀ + (c v_b, 0) + T (e, 0)
  ⇒ M(η, p) η̈ + C(η, η̇, p) η̇ + W_ηᵀ a = W_ηᵀ τ_b(f)

- D = diag(d): the rate damping of induced inflow, rotor drag and flapping;
- w_b: a constant body torque (trim, a centre-of-mass offset), fitted as b = −w_b;
- G = diag(g_x, g_y): the torque of the rotors' net angular momentum, S = Σ σ_i √(f_i / T_max) (σ_i the sign
  of rotor i's yaw reaction; the net momentum ∝ S when the rotor speed ∝ √thrust): the gyroscopic torque
  −ω × (J_r Σ ϖ_i e_z) gives g_x = −g_y = J_r ϖ_max, the inflow's cross damping k_in d² adds to both;
- c (2 × 3): roll and pitch moments linear in the body velocity v_b (from LOCAL_POSITION_NED): the rotors'
  drag (H-force) at their height above the centre of mass (h k_H Σϖ (−v_y, v_x)), the induced inflow's
  thrust change k_in ϖ v_z about an offset centre of mass;
- e (2): roll and pitch torque per newton of total thrust T = Σ f (a centre of mass r_c off the rotors'
  centre: −(r_cy, −r_cx)); b takes the constant part;

with f the modelled thrusts of the reported commands (laws/motor_response.py: lag τ, thrust curve, battery)
and τ_b(f) = A f (the mixer's allocation). Filtered as laws/filtered_regressor.py does (H = a/(s + a); no η̈;
each side over the same sample interval, as its trapezoid):

    Y_f p + H(W_ηᵀ A) (d, b, g, c, e) = H(τ_η(lag)),    A = ∂a/∂(d, b, g, c, e) (3 × 16, body axes)

linear in θ = (p, d, b, c, g, e) for each lag; only the right side depends on the lag (S and T use the
thrusts of one lag per fit — the given one for the search, its own for a fit on one lag: laws/lag_fit.py). The motor lag is a spin-up and a spin-down time constant (laws/motor_response.py).
Every learning sample adds one row per used η row (the experiment's [inertia] rows) to the Gram matrix of a
lag grid — [θ (19 columns), one right side per candidate] — and a solve every SOLVE_EVERY_S of learning reads
the profile cost off it and refines its minimum (SEARCH_EVERY_S once another fit reports; laws/lag_fit.py, laws/lag_profile.py: identification/fits.py
``fit_rotational``'s method in two dimensions). That search runs on a coarse grid (τ_u 0–100 ms × spin-down
ratios 0.5–3) for the whole flight: it finds the lag. Its inertia carries the interpolation error of the
coarse cells (up to ~1 % where a torque is large and lag-sensitive: the yaw of a small racer), so once it has
resolved the lag (RECENTRE_MIN_ROWS rows, τ_u's std below RECENTRE_REL_STD of it) a second fit starts with
the found lag as its only candidate — no interpolation — fed every sample since the filters started
(laws/commanded_columns.py keeps the inputs; CATCH_UP_PER_SAMPLE of them a step until it has caught up: the
same rows as the search, not only those after the lag was found), and reports from SWITCH_ROWS rows on, once its block sandwich is finite (more 0.5 s blocks than
parameters); it is started
again (at most MAX_RETARGETS times) when the search's lag moves more than RETARGET_REL from the one it uses.
The reported std is the larger of the two fits' (the search's includes the lag's uncertainty). With
``[airframe] motor_lag = "given"`` there is one fit, on the given lag.

Prior (laws/inertia.py's RLS prior, extended): p̂₀ with std ``initial_rel_std``·p̂₀, d around 0 with std
DAMPING_PRIOR_PER_S·p̂₀, b around 0 with std TORQUE_PRIOR_N_M, g and c around 0 with std
COUPLING_PRIOR, e around 0 with std OFFSET_PRIOR_M, added to the normal equations: what the flight
does not excite keeps the prior's uncertainty and is flagged invalid (its value is whatever the weak data and
the prior leave: in a pitch-only run Ixx and Izz may sit at the projection box). Without forgetting this is laws/inertia.py's RLS (batch least
squares with its prior) with more columns; with ``forgetting_time_s`` the Gram decays block by block.

Uncertainty: the block sandwich (identification/normal_eq.py ``sandwich_cov``) with the Gauss–Newton columns
of the lag, so its uncertainty enters the inertia's. Valid ⇔ std/|p̂| below ``rel_std_threshold``, at least
MIN_ROWS learning samples in the reporting fit, and the lag not at an end of its grid (a profile minimum at a
bound means the model does not explain the motion: held back, not confidently wrong).

Pure class; arrays and dt_s in; no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_estimator.laws.commanded_columns import Columns, InputLog
from gcs_estimator.laws.inertia import RESTART_WARMUP_TAU, IdentifierConfig
from gcs_estimator.laws.lag_fit import FitResult, LagFit
from gcs_estimator.laws.lag_profile import LagGrid, lag_std
from gcs_estimator.laws.motor_response import MotorResponse
from gcs_estimator.laws.projection import ParameterBox, project_point

__all__ = ["MotorModel", "CommandedInertiaIdentifier", "N_THETA"]

N_THETA = 19                 # p (3), d (3), b (3), c (6), g (2), e (2)
N_SHARED = 12                # d, b, c: the columns of the motion alone (laws/lag_fit.py adds g, e)
SOLVE_EVERY_S = 0.25         # s of learning between solves of the reporting fit
SEARCH_EVERY_S = 1.0         # s of learning between solves of the search (its many right sides cost ~10 ms)
MIN_ROWS = 250               # learning samples of the reporting fit before anything is valid (as laws/excitation.py)
RECENTRE_MIN_ROWS = 1000     # rows of the search before its lag starts a fit of its own
RECENTRE_REL_STD = 0.1       # ... and τ_u's std below this fraction of it
RETARGET_REL = 0.05          # the search's lag moved this much (τ_u or τ_d, relative): start that fit again
SWITCH_ROWS = 750            # rows of that fit before it reports
MAX_RETARGETS = 4
CATCH_UP_PER_SAMPLE = 16     # logged samples fed to a fit that is catching up, per live sample (~2 ms)
DAMPING_PRIOR_PER_S = 10.0   # 1/s: prior std of d_j = this × p̂₀_j (a damping time constant I/D of 0.1 s)
TORQUE_PRIOR_N_M = 1.0       # N m, prior std of each constant torque
COUPLING_PRIOR = 1.0         # prior std of g (kg m²/s) and c (N m s/m)
OFFSET_PRIOR_M = 0.05        # m, prior std of e (the centre of mass's offset from the rotors' centre)


@dataclass(frozen=True)
class MotorModel:
    """What the identifier knows of the motors (the service's [airframe])."""
    max_thrust_n: float                        # N per motor at command 1 and the reference voltage
    thrust_curve: tuple[float, float, float]   # F(x) = c0 + c1 x + c2 x²
    allocation_rows: tuple                     # A (4 × 4, rows T, τx, τy, τz) of the mixer
    time_constant_s: float                     # s, the given (spin-up) motor lag
    fit_time_constant: bool = True             # identify (τ_u, τ_d) (laws/lag_profile.py), else the given ones
    down_time_constant_s: float | None = None  # s, the given spin-down lag (None: = time_constant_s)


class CommandedInertiaIdentifier:
    """Inertia, aerodynamic terms and motor lag from commanded outputs (module docstring).

    The interface of laws/inertia.py ``LagAwareIdentifier`` (``update``, ``restart``, ``p_hat``,
    ``std_kg_m2``, ``valid``, ``learned_s``, ``regressor.y_f / tau_f``), with ``update``'s third argument the
    *drive* — (commanded outputs (4,) in [0, 1], battery supply scale (V/V_ref)², LOCAL_POSITION_NED velocity
    (3,)) — instead of the applied torque; plus what else it identified: ``tau_up_s``, ``tau_down_s`` (and
    their ``*_std_s``), ``damping_n_m_s_rad``, ``torque_n_m``, ``gyroscopic``, ``velocity_moment``,
    ``thrust_offset_m``."""

    def __init__(self, config: IdentifierConfig, motor: MotorModel, p0_kg_m2, bounds: ParameterBox) -> None:
        self.config = config
        self.bounds = bounds
        self.motor = motor
        p0 = project_point(np.asarray(p0_kg_m2, dtype=float).reshape(3), bounds)
        self.p_hat = p0.copy()
        prior_mean = np.concatenate([p0, np.zeros(N_THETA - 3)])
        prior_var = np.concatenate([(config.initial_rel_std * p0) ** 2, (DAMPING_PRIOR_PER_S * p0) ** 2,
                                    np.full(3, TORQUE_PRIOR_N_M ** 2), np.full(8, COUPLING_PRIOR ** 2),
                                    np.full(2, OFFSET_PRIOR_M ** 2)])     # p, d, b, c (6), g (2), e
        self._prior = (prior_mean, prior_var)
        self.theta = prior_mean.copy()
        self._idx = np.array([i for i in range(3) if config.rows[i]])
        alloc = np.asarray(motor.allocation_rows, dtype=float)
        self._b3t = alloc[1:4].T                                                  # (4, 3): τ_b = f @ this
        self._spin = np.sign(alloc[3]) / math.sqrt(motor.max_thrust_n)           # σ_i / √T_max
        up = float(motor.time_constant_s)
        down = up if motor.down_time_constant_s is None else float(motor.down_time_constant_s)
        self._given_lag = (up, down)
        self.tau_up_s, self.tau_down_s = up, down
        self.tau_up_std_s = self.tau_down_std_s = math.nan
        self.tau_at_bound = False
        self.retargets = 0
        # the search (None with a given lag), the fit that reports, one waiting to report
        self._search = self._new_fit(LagGrid.identified(), 0.0) if motor.fit_time_constant else None
        self.fit = self._search or self._new_fit(LagGrid.given(up, down), 0.0)
        self._pending: LagFit | None = None
        self._catch_up = None        # the log's replay into the pending fit, until it has caught up
        self._kw = np.zeros(self.fit.grid.size)
        self._kw[self.fit.grid.nearest(up, down)] = 1.0
        self._search_std = np.full(3, math.inf)
        self._std = np.sqrt(prior_var)
        self._valid = np.zeros(3, dtype=bool)
        self.learned_s = 0.0
        self.samples = 0
        self._since_solve_s = self._since_search_s = 0.0
        self._cols = Columns(config.bandwidth_rad_s)
        self._log = InputLog() if motor.fit_time_constant else None   # for a fit started late (retarget)
        self.y_f = np.zeros((3, 3))
        self._warmup_s = config.warmup_s
        self._reset_filters()

    def _new_fit(self, grid: LagGrid, warmup_s: float) -> LagFit:
        motors = MotorResponse(self.motor.max_thrust_n, self.motor.thrust_curve, grid.tau_up_s,
                               down_time_constants_s=grid.tau_down_s)
        maps = (self._b3t, self._spin, grid.nearest(*self._given_lag))
        return LagFit(grid, motors, maps, self._idx, self._prior, warmup_s)

    # --- streaming ------------------------------------------------------------------------------
    def _reset_filters(self) -> None:
        self._cols.reset()
        for f in self._fits():
            f.reset()
        if self._log is not None:
            self._log.clear()          # a fit started later learns from this start on
        self._catch_up = None          # a fit catching up goes on from the next sample, live

    def restart(self) -> None:
        """After a gap in the samples (laws/inertia.py ``LagAwareIdentifier.restart``): the filters and the
        motor lags start again from the next sample; learning waits until that start's error has decayed."""
        self._reset_filters()
        self._warmup_s = max(self.config.warmup_s, RESTART_WARMUP_TAU / self.config.bandwidth_rad_s)

    def update(self, eta, eta_dot, drive, dt_s: float, learn: bool = True) -> np.ndarray:
        """Add the sample at t_k: η, η̇ and ``drive`` = (the commands reported at this sample, the battery's
        (V/V_ref)², the NED velocity); returns p̂. ``learn=False`` runs the filters without adding rows."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s = {dt_s!r} must be finite and > 0")
        commands, supply, vel_ned = drive
        x, w, omega, alpha = self._cols.step(eta, eta_dot, vel_ned, dt_s)
        self.y_f = x[:, :3]
        learn = learn and self._cols.age_s >= self._warmup_s
        if self._log is not None:
            self._log.append(eta, eta_dot, commands, supply, vel_ned, dt_s, learn)
        for f in self._fits():
            if self._catch_up is None or f is not self._pending:
                f.feed(x, w, (commands, supply), omega, dt_s, alpha, learn, self.config.forgetting_time_s)
        if self._catch_up is not None and self._catch_up.advance(CATCH_UP_PER_SAMPLE):
            self._catch_up = None      # fed live from the next sample on
            if self.retargets >= MAX_RETARGETS:
                self._log = None
        if learn:
            self.samples += 1
            self.learned_s += dt_s
            self._since_solve_s += dt_s
            self._since_search_s += dt_s
            if self._since_solve_s >= SOLVE_EVERY_S:
                self._since_solve_s = 0.0
                self.solve()
        return self.p_hat.copy()

    @property
    def regressor(self) -> "CommandedInertiaIdentifier":
        """Itself: ``y_f`` (Y_f of this sample) and ``tau_f``, as laws/inertia.py's controller reads them."""
        return self

    @property
    def tau_f(self) -> np.ndarray:
        """H(τ_η) at the fitted lag less the fitted aerodynamic terms: the inertial part, Y_f p ≈ this (the
        composite gradient term's target, laws/inertia.py ``GradientInertiaLaw``)."""
        if self._cols.ef is None:
            return np.zeros(3)
        return self.fit.right_side(self._kw, self.theta[3 + N_SHARED:]) - self._cols.ef @ self.theta[3:3 + N_SHARED]

    # --- the fits -------------------------------------------------------------------------------
    def _fits(self) -> list[LagFit]:
        return [f for f in dict.fromkeys((self._search, self.fit, self._pending)) if f is not None]

    def solve(self) -> None:
        """Refit from every row so far (module docstring): the search, the fit on its lag, the switch."""
        nominal = self.config.residual_std_n_m
        search = None
        if self._search is not None and (self.fit is self._search or self._since_search_s >= SEARCH_EVERY_S):
            self._since_search_s = 0.0
            search = self._search.solve(nominal)
        if search is not None:
            self._lag_from(search)
            self._search_std = np.sqrt(np.clip(np.diag(search.cov)[:3], 0.0, math.inf))
            self._maybe_retarget(search)
        if self._pending is not None and self._catch_up is None and self._pending.samples >= SWITCH_ROWS:
            res = self._pending.solve(nominal)     # it reports once it has a finite uncertainty (enough blocks)
            if res is not None and np.all(np.isfinite(np.diag(res.cov)[:3])):
                self.fit, self._pending = self._pending, None
                self._set_fit(res)
                return
        res = search if self.fit is self._search else self.fit.solve(nominal)
        if res is not None:
            self._set_fit(res)

    def _maybe_retarget(self, search: FitResult) -> None:
        """A fit on the search's lag, once that lag is resolved; again when it has moved (module docstring)."""
        c = search.choice
        if (c.at_bound or self._search.samples < RECENTRE_MIN_ROWS or self.retargets >= MAX_RETARGETS
                or not self.tau_up_std_s < RECENTRE_REL_STD * self.tau_up_s):
            return
        target = self._pending if self._pending is not None else self.fit
        if target is not self._search:
            g = target.grid
            du = abs(c.tau_up_s / max(float(g.tau_up_s[0]), 1e-6) - 1.0)
            dd = abs(c.tau_down_s / max(float(g.tau_down_s[0]), 1e-6) - 1.0)
            if max(du, dd) <= RETARGET_REL:
                return
        self.retargets += 1
        self._pending = self._new_fit(LagGrid.given(c.tau_up_s, c.tau_down_s), 0.0)
        # it learns from every sample since the filters started, as the search did (laws/commanded_columns.py)
        self._catch_up = self._log.replay(self._pending, self.config.bandwidth_rad_s, self.config.forgetting_time_s)

    def _lag_from(self, res: FitResult) -> None:
        choice, cov = res.choice, res.cov
        self.tau_up_s, self.tau_down_s = choice.tau_up_s, choice.tau_down_s
        if choice.d_weights:
            n = N_THETA
            self.tau_up_std_s, self.tau_down_std_s = lag_std(choice, cov[n, n], cov[n + 1, n + 1], cov[n, n + 1])
        else:
            self.tau_up_std_s = self.tau_down_std_s = math.nan
        self.tau_at_bound = choice.at_bound

    def _set_fit(self, res: FitResult) -> None:
        theta, choice, cov = res.theta, res.choice, res.cov
        p = project_point(theta[:3], self.bounds)
        self.theta = np.concatenate([p, theta[3:]])
        self.p_hat = p
        self._kw = choice.weights
        if self._search is None:
            self._lag_from(res)
        self._std = np.sqrt(np.clip(np.diag(cov)[:N_THETA], 0.0, math.inf))
        if self._search is not None:
            self._std[:3] = np.maximum(self._std[:3], self._search_std)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = self._std[:3] / np.abs(p)
        ok = self.fit.samples >= MIN_ROWS and not self.tau_at_bound
        self._valid = ok & (np.where(np.isfinite(rel), rel, math.inf) < self.config.rel_std_threshold)

    # --- read-outs ------------------------------------------------------------------------------
    @property
    def std_kg_m2(self) -> np.ndarray:
        """Per-inertia standard deviation (kg m²) of the last solve (the prior's before any)."""
        return self._std[:3].copy()

    def valid(self) -> np.ndarray:
        """Bool per inertia (Ixx, Iyy, Izz) at the last solve (module docstring)."""
        return self._valid.copy()

    @property
    def lag_resolved(self) -> bool:
        """The lag is identified (searched, not at an end of its grid) from enough rows of the reporting fit:
        what the mass identifier's motor model may take (control/actuation.py)."""
        return self._search is not None and self.fit.samples >= MIN_ROWS and not self.tau_at_bound

    def relative_std(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            r = self._std[:3] / np.abs(self.p_hat)
        return np.where(np.isfinite(r), r, math.inf)

    @property
    def damping_n_m_s_rad(self) -> np.ndarray:
        """d: body rate damping (N m s/rad) about FRD x, y, z."""
        return self.theta[3:6].copy()

    @property
    def torque_n_m(self) -> np.ndarray:
        """w_b = −b: the constant body torque (N m, FRD) the fit found (trim, centre-of-mass offset)."""
        return -self.theta[6:9]

    @property
    def velocity_moment(self) -> np.ndarray:
        """c (2 × 3, N m s/m): −(roll, pitch moment) per m/s of body velocity (v_x, v_y, v_z) (rotor drag at the
        rotors' height, inflow about an offset centre of mass)."""
        return self.theta[9:15].reshape(2, 3).copy()

    @property
    def gyroscopic(self) -> np.ndarray:
        """g = (g_x, g_y) (kg m²/s): roll torque per S·q, pitch torque per S·p (rotor momentum, inflow)."""
        return self.theta[15:17].copy()

    @property
    def thrust_offset_m(self) -> np.ndarray:
        """e = (e_x, e_y) (m): −(roll, pitch torque) per newton of total thrust: (−r_cy, r_cx) for a centre of
        mass r_c from the rotors' centre (plus any thrust-proportional trim)."""
        return self.theta[17:19].copy()
