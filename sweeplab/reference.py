"""The batch least-squares reference of one flight, on the telemetry the service saw.

Per flight step (called by the in-process flight after the service's own step) the collector takes
what the laws take — the filtered η, η̇, z, v_z of the service's filters and the thrusts the vehicle
reports as applied (with ``[airframe] actuator_feedback = "commanded"``: the thrusts the reported commands
give through the service's motor model, control/actuation.py; the inertia fit replays that motor model at
the spin-up and spin-down lags the commanded-output identifier identified, sweeplab/reference_lag.py; the mass
and wind fits, whose flights hold the attitude level and say little of the lag, take the *given* lag) — and
builds the same filtered regressions the online identifiers use (the rigid-body model alone: without the
commanded-output identifier's aerodynamic columns, what those add shows as ours beating it), then solves
each by batch least squares over the whole usable part of the flight (normal equations, accumulated
per step: nothing but 3×3 sums is kept). The reference is what an offline fit of the same model to the
same data gives; the sweep reports each law's error beside it (the ratio says how far the online law
is from the data's own limit).

- Inertia (``[attitude] controller = "inertia"``): Y_f p = τ_f (laws/filtered_regressor.py, the
  identifier's bandwidth), on the identifier's rows, airborne, from the excitation start, after the
  identifier's warm-up. As tests/test_batch_reference.py does with the identifier's own rows; only the
  reported inertias are fitted (the others held at the experiment's initial guess).
- Mass: m · H²(z̈ + g) = H²(F_applied) (laws/mass.py MassIdentifier's filters), airborne after its
  settle time; fitted per segment of constant *true* mass (the reference knows when the scenario changed
  the mass — it is a reference, not an estimator), reported for the last segment, skipping
  ``MASS_SKIP_S`` after the change (the filters' transient).
- Wind (``"mrac"``): Y_f p̂ − τ_f = W_f with p̂ the MRAC's own inertia prior (the same knowledge the
  MRAC has; in hover Y_f ≈ 0 so it barely matters), W_η = W_ηᵀ(η) τ_b for a constant body torque τ_b,
  on the rows the rig leaves free, airborne after the take-off. Body z is unobservable on the rig (NaN).
"""
from __future__ import annotations

import math

import numpy as np

from gcs_estimator.config.experiment import AXIS_NAMES
from gcs_estimator.control.actuation import Actuation
from gcs_estimator.control.mixer import Airframe, FastMixer
from gcs_estimator.control.step_io import Measurement
from gcs_estimator.laws.filtered_regressor import FilteredRegressor
from gcs_estimator.laws.inertia import tau_eta_from_motor_thrusts_fast
from gcs_estimator.laws.mass import G_M_S2
from gcs_estimator.link import telemetry as tm
from sweeplab.reference_lag import LagReference
from sweeplab.setup import FlightSetup

MASS_SKIP_S = 2.0            # s skipped after a true mass change (H² transient at filter_hz 1.5: ~1 s)
WIND_BANDWIDTH_RAD_S = 10.0  # rad/s, the regressor filter of the wind fit (the inertia identifier's default)
KEYS = ("ixx", "iyy", "izz", "mass", "wind_x", "wind_y", "wind_z")


def _w_eta_t_rows(theta: float, phi: float) -> tuple:
    """W_ηᵀ as rows (τ_η = W_ηᵀ τ_b), W_η the η̇ → ω map of laws/filtered_regressor.py ``bases_fast``."""
    st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
    return ((-st, ct * sp, ct * cp), (0.0, cp, -sp), (1.0, 0.0, 0.0))


def _solve(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    if n == 0:
        return np.full(b.shape, math.nan)
    return np.linalg.lstsq(a, b, rcond=1e-10)[0]


class BatchReference:
    """``collector(proc, sample)`` per flight step; :meth:`solve` → {key: value} (NaN where none)."""

    _lag: LagReference | None = None
    proc = None

    def __init__(self, setup: FlightSetup) -> None:
        exp, af = setup.exp, setup.svc.airframe
        self._fmax = float(af.max_thrust_per_motor_n)
        self._given_lag = float(af.motor_time_constant_s)
        self._act = Actuation(af)
        self._thrust = np.zeros(4)
        self._alloc = FastMixer(Airframe(af.arm_length_m, af.max_thrust_per_motor_n,
                                         af.yaw_moment_per_thrust_m)).allocation_rows
        self._airborne_z = exp.altitude.airborne_z_m
        self._takeoff_s = exp.takeoff.takeoff_s
        rig = exp.experiment.rig_mode == "educational"
        if exp.inertia is not None:
            ic = exp.inertia.identifier
            self.kind = "inertia"
            self._reg = FilteredRegressor(ic.bandwidth_rad_s)
            self._rows = np.array([a in exp.inertia.rows for a in AXIS_NAMES])
            self._warmup = ic.warmup_s
            self._start = exp.excitation.start_s if exp.excitation.kind != "none" else math.inf
            self._p_guess = np.asarray(exp.inertia.initial_guess_kg_m2, float)
            self._fit = np.array([k in exp.experiment.report for k in ("ixx", "iyy", "izz")])
            if self._act.commanded:          # at the identifier's lags (reference_lag.py)
                self._lag = LagReference(self._fmax, af.thrust_curve, self._alloc, ic.bandwidth_rad_s,
                                         int(self._fit.sum()))
        else:
            self.kind = "wind"
            self._reg = FilteredRegressor(WIND_BANDWIDTH_RAD_S)
            self._rows = np.array([not rig, True, True])
            self._warmup = 0.3
            self._start = self._takeoff_s
            self._p_prior = tuple(float(x) for x in exp.mrac.inertia_prior_kg_m2)
        self._row_idx = [i for i in range(3) if self._rows[i]]
        self.lag_used = (math.nan, math.nan)        # (τ_u, τ_d) s the inertia fit's motor model ran at
        self._a, self._b, self._n3 = [0.0] * 6, [0.0] * 3, 0      # Σ yᵀy (upper half), Σ yᵀt
        # mass: H² filters as MassIdentifier; per-segment sums (φ², φ y)
        mi = exp.altitude.identifier
        self._mass_a = 2.0 * math.pi * mi.filter_hz
        self._mass_settle = mi.settle_s
        self._m_init = False
        self._hv = self._phi2 = self._f_prev = self._y1 = self._y2 = 0.0
        self._airborne_s = 0.0
        self._changes = [t for t, _ in setup.truth["mass_kg"][1:]] if np.ndim(setup.truth["mass_kg"]) else []
        self._seg = -1
        self._seg_t0 = 0.0
        self._mass_sums = [0.0, 0.0, 0]

    def __call__(self, proc, sample) -> None:
        self.proc = proc                 # the service's processor, for what its identifiers hold at the end
        f = proc.filters
        eta, eta_dot = f.eta_rad, f.eta_dot_rad_s
        dt = float(sample[tm.DT_S])
        tau = proc.tau_s
        thrust = self._thrust
        self._act.thrusts(Measurement(eta, eta_dot, 0.0, 0.0, sample[tm.POS_NED_M], sample[tm.VEL_NED_M_S],
                                      sample[tm.MOTOR_FRAC], float(sample[tm.BATTERY_V])), max(dt, 1e-6), thrust,
                          gap=dt <= 0.0)
        z, vz = float(f.vertical_state[0]), float(f.vertical_state[1])
        airborne = z > self._airborne_z
        if dt <= 0.0:
            return
        self._mass_step(float(sample[tm.T_S]), vz, eta, thrust, dt, airborne)
        tau_eta = tau_eta_from_motor_thrusts_fast(eta, thrust, self._alloc)
        reg = self._reg
        reg.update(eta, eta_dot, tau_eta, dt)
        lag = self._lag
        if lag is not None:
            lag.record(sample[tm.MOTOR_FRAC], self._act.supply, float(eta[1]), float(eta[2]), dt)
        if not (airborne and tau >= self._start and reg.age_s >= self._warmup):
            return
        yl, tl = reg.y_f_list, reg.tau_f_list       # Y_f row-major (9 floats), τ_f (3): plain floats
        a, b = self._a, self._b
        if lag is not None:
            self._lag_rows(yl)
        if self.kind == "inertia":
            pairs = [(yl[3 * i:3 * i + 3], tl[i]) for i in self._row_idx]
        else:        # W_η,k = Y_f p̂ − τ_f = W_ηᵀ(η) τ_b on the free rows
            wt = _w_eta_t_rows(float(eta[1]), float(eta[2]))
            p0, p1, p2 = self._p_prior
            pairs = [(wt[i], yl[3 * i] * p0 + yl[3 * i + 1] * p1 + yl[3 * i + 2] * p2 - tl[i]) for i in self._row_idx]
        for y, t in pairs:
            y0, y1, y2 = y
            a[0] += y0 * y0; a[1] += y0 * y1; a[2] += y0 * y2      # noqa: E702 — the 3×3 normal matrix, upper half
            a[3] += y1 * y1; a[4] += y1 * y2; a[5] += y2 * y2      # noqa: E702
            b[0] += y0 * t; b[1] += y1 * t; b[2] += y2 * t         # noqa: E702
        self._n3 += 1

    def _lag_rows(self, yl: list) -> None:
        """The used rows into the lag reference: the fitted inertias' Y_f entries, the held ones' part."""
        fit, guess = self._fit, self._p_guess
        for i in self._row_idx:
            y = yl[3 * i:3 * i + 3]
            self._lag.add_row([y[j] for j in range(3) if fit[j]], i,
                              sum(y[j] * guess[j] for j in range(3) if not fit[j]))

    def _mass_step(self, t_s: float, v: float, eta, thrust, dt: float, airborne: bool) -> None:
        """MassIdentifier's filters (laws/mass.py), then the segment's LS sums."""
        fz = float(thrust.sum()) * math.cos(float(eta[1])) * math.cos(float(eta[2]))
        alpha = math.exp(-self._mass_a * dt)
        if not self._m_init:
            self._m_init = True
            self._hv, self._f_prev, self._y1, self._y2, self._phi2 = v, fz, fz, fz, G_M_S2
        self._hv = alpha * self._hv + (1.0 - alpha) * v
        a_d = (1.0 - alpha) / (alpha * dt)
        self._phi2 = alpha * self._phi2 + (1.0 - alpha) * (a_d * (v - self._hv) + G_M_S2)
        fm = 0.5 * (fz + self._f_prev)
        self._f_prev = fz
        self._y1 = alpha * self._y1 + (1.0 - alpha) * fm
        self._y2 = alpha * self._y2 + (1.0 - alpha) * self._y1
        self._airborne_s = self._airborne_s + dt if airborne else 0.0
        seg = sum(1 for tc in self._changes if tc <= t_s)
        if seg != self._seg:
            self._seg, self._seg_t0 = seg, (self._changes[seg - 1] if seg else -math.inf)
            self._mass_sums = [0.0, 0.0, 0]
        if self._airborne_s >= self._mass_settle and t_s >= self._seg_t0 + MASS_SKIP_S:
            phi, y = self._phi2 / G_M_S2, self._y2 / G_M_S2
            s = self._mass_sums
            s[0] += phi * phi
            s[1] += phi * y
            s[2] += 1

    def _identified_lag(self) -> tuple[float, float]:
        """(τ_u, τ_d) s of the commanded-output inertia identifier at the end of the flight; the given lag both
        ways when it has none (``[airframe] motor_lag = "given"``)."""
        ident = getattr(getattr(getattr(self.proc, "flight", None), "inertia", None), "identifier", None)
        if hasattr(ident, "tau_up_s"):
            return float(ident.tau_up_s), float(ident.tau_down_s)
        return (self._given_lag,) * 2

    def _normal(self) -> tuple[np.ndarray, np.ndarray]:
        a = self._a
        return (np.array([[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]]), np.array(self._b))

    def solve(self) -> dict:
        out = {k: math.nan for k in KEYS}
        s = self._mass_sums
        if s[2] > 0 and s[0] > 0.0:
            out["mass"] = s[1] / s[0]
        if self.kind == "inertia":
            if self._lag is not None:
                p = np.full(3, math.nan)
                self.lag_used = self._identified_lag()
                p[self._fit] = self._lag.solve(*self.lag_used)
                out.update(ixx=p[0], iyy=p[1], izz=p[2])
            elif self._n3:
                p = self._solve_masked()
                out.update(ixx=p[0], iyy=p[1], izz=p[2])
        elif self._n3:
            w = _solve(*self._normal(), self._n3)
            out.update(wind_x=w[0], wind_y=w[1], wind_z=w[2] if self._rows[0] else math.nan)
        return {k: float(v) for k, v in out.items()}

    def _solve_masked(self) -> np.ndarray:
        """The reported inertias by LS, the others held at the experiment's initial guess (a pitch-only
        flight says next to nothing about Ixx, Izz: fitting them too would only add their noise)."""
        a, b = self._normal()
        p = self._p_guess.copy()
        r, o = self._fit, ~self._fit
        if r.any():
            p[r] = np.linalg.lstsq(a[np.ix_(r, r)], b[r] - a[np.ix_(r, o)] @ p[o], rcond=1e-10)[0]
        p[o] = math.nan
        return p
