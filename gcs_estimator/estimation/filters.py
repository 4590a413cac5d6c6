"""Kalman filters for attitude/Euler rates and altitude/vertical velocity (filterpy-based).

Model (per filtered coordinate s: an Euler angle of η = (ψ, θ, φ), or z_up):
    x = (s, ṡ, s̈),  x_k = F(dt) x_{k-1} + w,  F = [[1, dt, dt²/2], [0, 1, dt], [0, 0, 1]]
    w: continuous white jerk of PSD q, Q = filterpy Q_continuous_white_noise(3, dt, q)
    z = H x + v,  H selects the measured components, R = diag(sensor noise std²)
Attitude axis: z = (angle from ATTITUDE, η̇ from the gyro via W_η⁻¹), R = diag(σ_att², σ_gyro²).
Vertical:      z = (z_up, vz_up[, a_up from the accelerometer]), R = diag(σ_pos², σ_vel²[, σ_acc²]).

Why a steady-state path: filterpy's ``KalmanFilter.predict()+update()`` is pure numpy and
costs ~40 µs per coordinate and step (4 coordinates -> ~160 µs at 250-500 Hz, a large
share of a lockstep step). The telemetry period is fixed (µs timestamps, one value in
lockstep), so the gain converges to a constant. ``steady_state=True`` (default) designs
the filter with filterpy (F, Q, H, R in a ``filterpy.kalman.KalmanFilter``), solves the
discrete Riccati equation once per dt bin (below) and then runs
x⁺ = F x + K (z − H F x) for all axes at once, compiled with numba (:func:`_steady_update`; StateFilters
runs both filters and the gyro-bias loop in one compiled call, :func:`_fuse`). Started at the steady-state covariance the
two paths are the same filter (tested to 1e-9); a dropped sample (dt = 2 T) uses the
steady gain for 2 T, a small sub-optimality. ``steady_state=False`` runs filterpy itself.

dt bins (the cost does not depend on timestamp jitter): the first dt a filter updates with is the anchor
dt₀, and a dt uses the design (F, K) of the nearest dt₀·(1 + DT_BIN_REL)ᵏ. The anchor itself is exact
(a lockstep run's constant dt is designed for exactly), any other dt is off by at most DT_BIN_REL / 2
(0.25 %) in its F and K — a prediction error of ≤ 0.25 % of one step's motion. From 1 µs to 1 s there are
at most ln(10⁶) / DT_BIN_REL ≈ 2800 bins, so jitter of ±10 % costs at most ~40 Riccati solves per filter
in a whole run (tests/test_gcs_filters.py; bench/bench_filter_jitter.py).

Angles are filtered unwrapped: the innovation is wrapped to [−π, π), so ψ may leave
(−π, π] and stays continuous. Lag: see ``frequency_response`` / ``lag_s``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter
from scipy.linalg import solve_discrete_are

from gcs_estimator.estimation import frames
from gcs_estimator.link import telemetry as tm
from gcs_estimator.config.service import FilterConfig
from gcs_estimator.model.constants import G_M_S2
from gcs_estimator.model.rotations import COS_THETA_MIN, eta_dot_from_omega_floats

_TWO_PI = 2.0 * math.pi
GYRO_BIAS_TIME_S = 5.0         # s, time constant of the gyro-bias estimate (StateFilters)
_MAX_CACHED_DT = 4096          # a memory guard only: fewer bins exist (see the module docstring)
DT_BIN_REL = 0.005             # relative width of a dt bin
_LOG_BIN = math.log1p(DT_BIN_REL)
_Z_NED = tm.POS_NED_M.start + 2
_VZ_NED = tm.VEL_NED_M_S.start + 2


def _design(dt_s: float, jerk_psd: float, measured: tuple[int, ...],
            meas_std: np.ndarray) -> KalmanFilter:
    """A filterpy KalmanFilter holding F, Q, H, R for one coordinate and this dt."""
    kf = KalmanFilter(dim_x=3, dim_z=len(measured))
    kf.F = np.array([[1.0, dt_s, 0.5 * dt_s * dt_s], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])
    kf.Q = Q_continuous_white_noise(dim=3, dt=dt_s, spectral_density=jerk_psd)
    kf.H = np.zeros((len(measured), 3))
    kf.H[np.arange(len(measured)), list(measured)] = 1.0
    kf.R = np.diag(np.asarray(meas_std, float) ** 2)
    return kf


@njit(cache=True)
def _steady_update(x, z, f_t, h_t, k_t, wrap, innovation) -> None:
    """The steady-state step in place, per axis i: x⁻ = F x, y = z − H x⁻ (the angle's wrapped to
    [−π, π) if `wrap`), x⁺ = x⁻ + K y; y lands in `innovation` (n, m). Compiled (numba, no fastmath)."""
    n, m = z.shape
    xp = np.empty(3)
    for i in range(n):
        for c in range(3):
            xp[c] = x[i, 0] * f_t[0, c] + x[i, 1] * f_t[1, c] + x[i, 2] * f_t[2, c]
        for j in range(m):
            y = z[i, j] - (xp[0] * h_t[0, j] + xp[1] * h_t[1, j] + xp[2] * h_t[2, j])
            if wrap and j == 0:
                y = (y + math.pi) % _TWO_PI - math.pi
            innovation[i, j] = y
        for c in range(3):
            acc = 0.0
            for j in range(m):
                acc += innovation[i, j] * k_t[j, c]
            x[i, c] = xp[c] + acc


class _Gain:
    """Steady-state quantities for one dt: F, K, prior P⁻ and posterior P⁺."""

    __slots__ = ("kf", "F_T", "K_T", "H_T", "P_prior", "P_post")

    def __init__(self, kf: KalmanFilter) -> None:
        # P⁻ = F P⁻ Fᵀ − F P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹ H P⁻ Fᵀ + Q   (the filter's DARE)
        p_prior = solve_discrete_are(kf.F.T, kf.H.T, kf.Q, kf.R)
        p_prior = 0.5 * (p_prior + p_prior.T)
        s = kf.H @ p_prior @ kf.H.T + kf.R
        k = np.linalg.solve(s, kf.H @ p_prior).T           # K = P⁻ Hᵀ S⁻¹
        i_kh = np.eye(3) - k @ kf.H
        self.kf = kf
        self.F_T = kf.F.T.copy()
        self.K_T = k.T.copy()
        self.H_T = kf.H.T.copy()
        self.P_prior = p_prior
        self.P_post = i_kh @ p_prior @ i_kh.T + k @ kf.R @ k.T   # Joseph form


class KinematicFilter:
    """n independent coordinates, each x = (s, ṡ, s̈), all with the same noise figures.

    Pure: arrays and dt_s in, state out. ``x`` is (n, 3), updated in place (views stay valid).
    """

    def __init__(self, n_axes: int, measured: tuple[int, ...], meas_std, jerk_psd: float,
                 dt_nominal_s: float, steady_state: bool = True, wrap_angle: bool = False) -> None:
        if not (dt_nominal_s > 0.0 and jerk_psd > 0.0):
            raise ValueError("dt_nominal_s and jerk_psd must be > 0")
        self.n_axes = n_axes
        self.measured = tuple(measured)
        self.meas_std = np.asarray(meas_std, float)
        if self.meas_std.shape != (len(self.measured),) or not np.all(self.meas_std > 0):
            raise ValueError("meas_std: one positive std per measured component")
        self.jerk_psd = float(jerk_psd)
        self.dt_nominal_s = float(dt_nominal_s)
        self.steady_state = steady_state
        self.wrap_angle = wrap_angle and 0 in self.measured
        self.x = np.zeros((n_axes, 3))
        self._gains: dict[int, _Gain] = {}     # by bin index k (dt₀ (1 + DT_BIN_REL)ᵏ)
        self._exact: dict[int, _Gain] = {}     # by dt in µs: reset / P / frequency_response
        self._anchor_us: int | None = None     # dt₀ in µs
        self.gain_solves = 0                   # Riccati solves so far
        self._kfs: list[KalmanFilter] = []
        self._tmp = np.empty((n_axes, 3))
        self.innovation = np.zeros((n_axes, len(self.measured)))   # z − H x⁻ of the last update
        self.initialized = False

    def gain(self, dt_s: float) -> _Gain:
        """Steady-state design for this dt's bin (see the module docstring: exact at the anchor dt₀)."""
        us = int(round(dt_s * 1e6))
        if us <= 0:
            raise ValueError(f"dt_s = {dt_s!r}: must be >= 1 µs")
        a = self._anchor_us
        if a is None:
            a = self._anchor_us = us
        k = 0 if us == a else int(round(math.log(us / a) / _LOG_BIN))
        g = self._gains.get(k)
        if g is None:
            if len(self._gains) >= _MAX_CACHED_DT:
                self._gains.clear()
            g = self._gains[k] = self._solve(a * 1e-6 if k == 0 else a * 1e-6 * (1.0 + DT_BIN_REL) ** k)
        return g

    def exact_gain(self, dt_s: float) -> _Gain:
        """Steady-state design for exactly this dt (to 1 µs)."""
        us = int(round(dt_s * 1e6))
        g = self._exact.get(us)
        if g is None:
            if us <= 0:
                raise ValueError(f"dt_s = {dt_s!r}: must be >= 1 µs")
            if len(self._exact) >= _MAX_CACHED_DT:
                self._exact.clear()
            g = self._exact[us] = self._solve(us * 1e-6)
        return g

    def _solve(self, dt_s: float) -> _Gain:
        self.gain_solves += 1
        return _Gain(_design(dt_s, self.jerk_psd, self.measured, self.meas_std))

    def reset(self, z: np.ndarray) -> None:
        """Start from a measurement z (n, m): measured components from z, others 0, P = P⁺."""
        z = np.asarray(z, float).reshape(self.n_axes, len(self.measured))
        self.x[:] = 0.0
        self.x[:, list(self.measured)] = z
        g = self.exact_gain(self.dt_nominal_s)
        if not self.steady_state:
            self._kfs = []
            for i in range(self.n_axes):
                kf = _design(self.dt_nominal_s, self.jerk_psd, self.measured, self.meas_std)
                kf.x = self.x[i].reshape(3, 1).copy()
                kf.P = g.P_post.copy()
                self._kfs.append(kf)
        self.initialized = True

    def update(self, z: np.ndarray, dt_s: float) -> np.ndarray:
        """Predict over dt_s then fuse z (n, m). Returns ``x`` (n, 3)."""
        if not self.initialized:
            self.reset(z)
            return self.x
        g = self.gain(dt_s)
        if self.steady_state:
            _steady_update(self.x, np.asarray(z, float), g.F_T, g.H_T, g.K_T, self.wrap_angle, self.innovation)
            return self.x
        for i, kf in enumerate(self._kfs):
            kf.F, kf.Q = g.kf.F, g.kf.Q
            kf.predict()
            zi = np.array(z[i], float)
            if self.wrap_angle:   # move the angle measurement next to the prediction
                prior = float(kf.x[0, 0])
                zi[0] = prior + (zi[0] - prior + math.pi) % _TWO_PI - math.pi
            kf.update(zi)
            self.x[i] = kf.x[:, 0]
            self.innovation[i] = kf.y[:, 0]
        return self.x

    @property
    def P(self) -> np.ndarray:
        """Posterior covariance (n, 3, 3)."""
        if self.steady_state or not self._kfs:
            return np.broadcast_to(self.exact_gain(self.dt_nominal_s).P_post, (self.n_axes, 3, 3))
        return np.stack([kf.P for kf in self._kfs])

    def frequency_response(self, freq_hz: float, dt_s: float | None = None) -> np.ndarray:
        """Steady-state gain (complex, shape (3,)) of (s, ṡ, s̈) estimates w.r.t. the truth,
        for noise-free measurements of a sinusoid s = sin(2π f t). |G| = amplitude ratio,
        −arg(G)/ω = delay. x_k = A x_{k−1} + K z_k, A = (I − K H) F ⇒ X = (I − A e^{−jωT})⁻¹ K Z."""
        dt = self.dt_nominal_s if dt_s is None else dt_s
        g = self.exact_gain(dt)
        w = 2.0 * math.pi * freq_hz
        truth = np.array([1.0, 1j * w, -w * w])
        k = g.K_T.T
        a = (np.eye(3) - k @ g.H_T.T) @ g.F_T.T
        x = np.linalg.solve(np.eye(3) - a * np.exp(-1j * w * dt), k @ (g.H_T.T @ truth))
        return x / truth

    def lag_s(self, freq_hz: float, dt_s: float | None = None) -> np.ndarray:
        """Delay (s) of the (s, ṡ, s̈) estimates behind the truth at freq_hz (positive = late)."""
        return -np.angle(self.frequency_response(freq_hz, dt_s)) / (2.0 * math.pi * freq_hz)


def _bias_c_s(g: _Gain) -> float:
    """s: the steady-state angle innovation per unit (rad/s) rate-measurement bias, angle measured 0:
    x = A x + K z, A = (I − K H) F, z = (0, 1) ⇒ x = (I − A)⁻¹ K z; innovation = −(F x)₀."""
    k, h, f = g.K_T.T, g.H_T.T, g.F_T.T
    x = np.linalg.solve(np.eye(3) - (np.eye(3) - k @ h) @ f, k @ np.array([0.0, 1.0]))
    return float((f @ x)[0])


class AttitudeFilter(KinematicFilter):
    """η = (ψ, θ, φ): per axis (angle, rate, accel) from ATTITUDE angles and gyro-derived η̇."""

    def __init__(self, cfg: FilterConfig, dt_nominal_s: float, steady_state: bool = True) -> None:
        super().__init__(3, (0, 1), (cfg.attitude_noise_rad, cfg.gyro_noise_rad_s),
                         cfg.attitude_jerk_psd, dt_nominal_s, steady_state, wrap_angle=True)
        self.eta_rad = self.x[:, 0]           # views into x (ψ, θ, φ)
        self.eta_dot_rad_s = self.x[:, 1]
        self.eta_ddot_rad_s2 = self.x[:, 2]


class VerticalFilter(KinematicFilter):
    """(z_up, vz_up, az_up) from LOCAL_POSITION_NED z/vz and optionally the accelerometer."""

    def __init__(self, cfg: FilterConfig, dt_nominal_s: float, steady_state: bool = True) -> None:
        if cfg.fuse_accel:
            measured, std = (0, 1, 2), (cfg.position_noise_m, cfg.velocity_noise_m_s,
                                        cfg.accel_noise_m_s2)
        else:
            measured, std = (0, 1), (cfg.position_noise_m, cfg.velocity_noise_m_s)
        super().__init__(1, measured, std, cfg.vertical_jerk_psd, dt_nominal_s, steady_state)
        self.fuse_accel = cfg.fuse_accel
        self.state = self.x[0]                 # (z_up_m, vz_up_m_s, az_up_m_s2) view


class StateFilters:
    """Telemetry sample (telemetry.py layout, NED/FRD) -> filtered paper-frame state.

    Per accepted sample: η from (roll, pitch, yaw), η̇ = W_η⁻¹ gyro, z_up/vz_up = −z/−vz NED,
    a_up from the specific force; re-initialises on the sample's restart flag.
    Raises ValueError at θ = ±90° (W_η singular).
    """

    def __init__(self, cfg: FilterConfig, dt_nominal_s: float, steady_state: bool = True, fast: bool = True) -> None:
        self.attitude = AttitudeFilter(cfg, dt_nominal_s, steady_state)
        self.vertical = VerticalFilter(cfg, dt_nominal_s, steady_state)
        # views of the outputs
        self.eta_rad = self.attitude.eta_rad
        self.eta_dot_rad_s = self.attitude.eta_dot_rad_s
        self.eta_ddot_rad_s2 = self.attitude.eta_ddot_rad_s2
        self.vertical_state = self.vertical.state   # (z_up_m, vz_up_m_s, az_up_m_s2)
        # gyro bias, in η̇ (ψ̇, θ̇, φ̇): subtracted from η̇ = W_η⁻¹ gyro before it is fused. Estimated from the
        # angle innovation, which a rate bias b makes −c b on average (c, s: the steady-state filter's DC
        # response, _bias_c_s): b̂ ← b̂ − (dt / (GYRO_BIAS_TIME_S c)) y_angle, a first-order loop of time
        # constant GYRO_BIAS_TIME_S. (W_η⁻¹ b is taken as constant: exact level, a few % off at 10° tilt.)
        self.gyro_bias_eta = np.zeros(3)
        self._bias_rate = 1.0 / (GYRO_BIAS_TIME_S * _bias_c_s(self.attitude.gain(dt_nominal_s)))
        # fast (steady state, both filters started): one compiled step (_fuse) with both filters' gains packed
        # per dt (_packed_gains); else the step below, filter by filter
        self.fast = bool(fast) and steady_state
        self._packed: dict[float, np.ndarray] = {}
        if self.fast:
            _warm_up(self)

    def _packed_gains(self, dt: float) -> np.ndarray:
        """(2, 27): per filter (attitude, vertical) F_T (9), H_T (3 m), K_T (m 3) of its design for dt."""
        g = self._packed.get(dt)
        if g is None:
            if len(self._packed) >= _MAX_CACHED_DT:
                self._packed.clear()
            g = self._packed[dt] = np.zeros((2, 27))
            for row, f in zip(g, (self.attitude, self.vertical)):
                d = f.gain(dt)
                m = d.H_T.shape[1]
                row[:9], row[9:9 + 3 * m], row[9 + 3 * m:9 + 6 * m] = d.F_T.ravel(), d.H_T.ravel(), d.K_T.ravel()
        return g

    def update(self, sample: np.ndarray) -> None:
        a, v = self.attitude, self.vertical
        if self.fast and sample[tm.RESTART] == 0.0 and a.initialized and v.initialized:
            dt = float(sample[tm.DT_S])
            if _fuse(sample, self.gyro_bias_eta, a.x, a.innovation, v.x, v.innovation, self._packed_gains(dt),
                     dt * self._bias_rate) != 0:
                eta_dot_from_omega_floats(float(sample[4]), float(sample[3]), 0.0, 0.0, 0.0)   # raises (W_η)
            return
        s = sample.tolist()
        roll, pitch, yaw = s[3:6]
        dps, dth, dph = eta_dot_from_omega_floats(pitch, roll, *s[9:12])    # η̇ = W_η⁻¹ ω (gyro p, q, r)
        b = self.gyro_bias_eta
        za = [[yaw, dps - b[0]], [pitch, dth - b[1]], [roll, dph - b[2]]]   # η = (ψ, θ, φ), η̇ − b̂
        zv = [-s[_Z_NED], -s[_VZ_NED]]                                   # z_up = −z_ned, vz_up = −vz_ned
        if self.vertical.fuse_accel:
            zv.append(frames.accel_up_from_specific_force((yaw, pitch, roll), s[12:15]))
        if s[tm.RESTART] != 0.0:
            self.attitude.reset(np.array(za))
            self.vertical.reset(np.array([zv]))
        else:
            dt = s[tm.DT_S]
            self.attitude.update(za, dt)
            self.vertical.update([zv], dt)
            k = dt * self._bias_rate
            y = self.attitude.innovation[:, 0].tolist()
            b[0] -= k * y[0]
            b[1] -= k * y[1]
            b[2] -= k * y[2]


_WARM: list[bool] = []     # _warm_up ran in this process


def _warm_up(f: StateFilters) -> None:
    """Call the compiled step once on scratch copies of ``f``'s arrays (the same types as the flight's): numba's
    start-up (~0.35 s) and the cache load happen here, before a flight, not on its first sample."""
    if not _WARM:
        a, v = f.attitude, f.vertical
        _fuse(np.zeros(tm.SAMPLE_SIZE), np.zeros(3), a.x.copy(), a.innovation.copy(), v.x.copy(),
              v.innovation.copy(), np.zeros((2, 27)), 0.0)
        _WARM.append(True)


@njit(cache=True)
def _fuse(s, bias, xa, ia, xv, iv, gains, k) -> int:
    """:meth:`StateFilters.update` for a sample that continues the time chain, compiled (numba, no fastmath):
    the same measurements (η, η̇ = W_η⁻¹ gyro − b̂, z_up, vz_up[, a_up]), both filters' steady-state steps
    (:func:`_steady_update`, gains packed as StateFilters._packed_gains) and the bias loop (k = dt / (T c)).
    Returns 1, nothing changed, where cos θ is below COS_THETA_MIN (W_η singular), else 0."""
    roll, pitch, yaw = s[3], s[4], s[5]
    ct = math.cos(pitch)
    if not abs(ct) >= COS_THETA_MIN:
        return 1
    sp, cp = math.sin(roll), math.cos(roll)
    p, q, r = s[9], s[10], s[11]
    psi_d = (sp * q + cp * r) / ct
    za = np.empty((3, 2))
    za[0, 0], za[0, 1] = yaw, psi_d - bias[0]
    za[1, 0], za[1, 1] = pitch, (cp * q - sp * r) - bias[1]
    za[2, 0], za[2, 1] = roll, (p + math.sin(pitch) * psi_d) - bias[2]
    m = iv.shape[1]
    zv = np.empty((1, m))
    zv[0, 0], zv[0, 1] = -s[_Z_NED], -s[_VZ_NED]
    if m == 3:
        st, ct2, sp2, cp2 = math.sin(pitch), math.cos(pitch), math.sin(roll), math.cos(roll)
        zv[0, 2] = st * s[12] - ct2 * sp2 * s[13] - ct2 * cp2 * s[14] - G_M_S2
    g = gains[0]
    _steady_update(xa, za, g[:9].reshape(3, 3), g[9:15].reshape(3, 2), g[15:21].reshape(2, 3), True, ia)
    g = gains[1]
    _steady_update(xv, zv, g[:9].reshape(3, 3), g[9:9 + 3 * m].reshape(3, m), g[9 + 3 * m:9 + 6 * m].reshape(m, 3),
                   False, iv)
    for i in range(3):
        bias[i] -= k * ia[i, 0]
    return 0
