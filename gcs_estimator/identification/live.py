"""The identification pipeline fed as telemetry arrives (``gcs-estimator listen``): the same rows, filters and
normal equations as :func:`pipeline.identify`, built chunk by chunk, so the work per second of flight is
constant and a result can be read at any time.

    add(topic, t, values) ──► per-topic buffers (own clocks)
    process()             ──► complete 0.5 s chunks of the IMU grid: resample, masks, Intervals ──►
                              RegressorRows (filter states carried) ──► BlockGrams (as identify folds them)
    result()              ──► pipeline.fit_grams (cheap: the Grams are small) — cached until new rows

Topics (seconds on the vehicle's clock, one row of values each): ``imu`` (gyro x, y, z rad/s, accel x, y,
z m/s², FRD), ``outputs`` (motor outputs in the airframe's units), ``position`` (NED down m), ``attitude``
(roll, pitch, yaw rad), ``voltage`` (battery V), ``landed`` (MAV_LANDED_STATE), ``armed`` (1/0), ``rotor`` (rpm
per motor, the rpm motor model). ``landed`` and ``armed`` are what a live link has and a log often lacks: they
decide whether the vehicle is airborne. The voltage scales the thrust as in the batch pipeline (battery.py),
interpolated and held at its ends. With the rpm model the rows are those of the batch pipeline's rotor view
(rotor.py): the rotor speed cubic-spline interpolated (dataset.rotor_on_grid over the chunk's window; a chunk
waits for two rotor samples past its end), (ω/RPM_REF)² as applied thrust; the commanded outputs, when heard,
only say when a motor saturates.

The grid: the IMU's period over its first ``calib_samples`` samples (restarted while nothing was used yet
when the period changes, e.g. once the stream rate asked for takes effect), from the first of them; then
its period and phase follow every IMU stamp since (resample.ClockTrack: the batch pipeline's fitted clock,
built as the stamps arrive), so that the grid stays on the samples however long the flight.
A chunk is processed once the IMU has passed its end and every other streamed topic has too (or is
``topic_late_s`` behind the IMU: it has a gap there, and resampling says so).

Airborne, from what is known (each when available, all must agree): the landed state is IN_AIR; the height
above the ground reference (the median down-position over the first second, taken only when the vehicle
was then on the ground or disarmed) exceeds ``airborne_height_m``. With neither, the thrust rule of the
batch pipeline, against the hover level of the data so far.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_estimator.config.airframe import Airframe
from gcs_estimator.identification import battery as bat
from gcs_estimator.identification import results as R
from gcs_estimator.identification import rotor
from gcs_estimator.identification.dataset import IMU_MAX_GAP_PERIODS, LogTopics, flight_data, rotor_on_grid
from gcs_estimator.identification.filters import guard_rows
from gcs_estimator.identification.fits import tau_grid
from gcs_estimator.identification.live_buffer import Buffer, median_period as _median_period
from gcs_estimator.identification.motor import normalized_command, saturated, thrust_fraction
from gcs_estimator.identification.normal_eq import BlockGrams
from gcs_estimator.identification.pipeline import IdentifyOptions, _assemble, diagnostics_from, fit_grams
from gcs_estimator.identification.regressor import N_PARAMS, RegressorRows, applied_mean_weight, intervals
from gcs_estimator.identification.resample import ClockTrack, Series, fit_clock, resample

LANDED_ON_GROUND, LANDED_IN_AIR = 1, 2        # MAV_LANDED_STATE
OUTPUT_GAP_PERIODS = 5.0
GROUND_WINDOW_S = 1.0
TOPICS = {"imu": 6, "position": 1, "attitude": 3, "voltage": 1, "landed": 1, "armed": 1}   # outputs: the rotors


@dataclass(frozen=True)
class LiveOptions:
    calib_samples: int = 100       # IMU samples that fix the grid's period
    period_change: float = 0.2     # relative change of the IMU period that restarts an unused grid
    position_wait_s: float = 2.0   # no position within this much IMU time: airborne without a height
    topic_late_s: float = 0.5      # s behind the IMU: the topic has a gap, the chunk goes on
    window_s: float = 2.0          # s of each topic around a chunk handed to the resampler
    noise_rows_max: int = 200_000  # second differences kept for the gyro noise (then every other one)


class LiveIdentifier:
    """One vehicle's identification as its telemetry arrives (see the module docstring)."""

    def __init__(self, af: Airframe, opts: IdentifyOptions = IdentifyOptions(),
                 live: LiveOptions = LiveOptions()) -> None:
        self.af, self.opts, self.live = af, opts, live
        self.buf = {k: Buffer(w) for k, w in TOPICS.items()}
        self.buf["outputs"] = Buffer(af.n_rotors)
        self.buf["rotor"] = Buffer(af.n_rotors)
        self.rpm = rotor.uses_rpm(af)
        self.model = rotor.view_airframe(af) if self.rpm else af      # the airframe the rows are built with
        self.t0 = self.dt = math.nan
        self.rows_done = 0
        self._reset_fit()
        self._ground: float | None = None        # NaN: no valid reference (airborne at the start)
        self._cached: R.IdentificationResult | None = None
        self._cached_rows = -1

    # --- input -----------------------------------------------------------------------------
    def add(self, topic: str, t_s: float, values) -> None:
        """One sample; samples of a topic must come in time order (older ones are dropped, counted)."""
        b = self.buf[topic]
        if topic == "landed" and not values[0] > 0:
            return                                  # MAV_LANDED_STATE_UNDEFINED says nothing
        if not t_s > b.last_t:
            self.out_of_order += 1
            return
        b.append(t_s, values)

    # --- grid and chunks --------------------------------------------------------------------
    def _reset_fit(self) -> None:
        af, opts = self.model, self.opts
        self.applied = af.motor.actuator_feedback == "applied"
        if self.applied or af.motor.time_constant_s is not None:
            self.grid_s = np.array([0.0 if self.applied else af.motor.time_constant_s])
            self.fit_tau = False
        else:
            self.grid_s, self.fit_tau = tau_grid(opts.tau_max_s, opts.tau_points), True
        self.g_rot = BlockGrams(3, N_PARAMS + self.grid_s.size)
        self.g_tr = BlockGrams(1, 1 + self.grid_s.size)
        self.rows: RegressorRows | None = None
        self.next_index = 0
        self.used_rows = 0
        self.airborne_rows = self.saturated_airborne_rows = 0
        self.noise_d2: list[np.ndarray] = []
        self._noise_n = 0
        self._carry: np.ndarray | None = None     # last valid sample row (fill of invalid rows)
        self._fsum_hist: list[np.ndarray] = []
        self.battery = bat.LiveBattery(af.motor.thrust_voltage_v, af.motor.actuator_feedback == "commanded")
        self.out_of_order = getattr(self, "out_of_order", 0)

    def _set_grid(self) -> bool:
        imu, L = self.buf["imu"], self.live
        if imu.n < L.calib_samples:
            return False
        t = imu.t[imu.n - L.calib_samples:imu.n]
        dt = _median_period(t)
        if math.isfinite(self.dt) and (self.used_rows > 0 or abs(dt / self.dt - 1.0) <= L.period_change):
            return True
        if not (dt > 0.0):
            return False
        t0, dt = fit_clock(t)
        self.t0, self.dt = float(t0), float(dt)
        self.clock = ClockTrack(self.t0, self.dt)
        self._clock_n = 0
        self._reset_fit()
        self.rows = RegressorRows(self.af.torque_matrix_m(), self.model.motor.thrust_curve, self.grid_s, dt,
                                  self.opts.bandwidth_rad_s, guard_rows(self.opts.bandwidth_rad_s, dt))
        self._ground = None
        return True

    def _ready(self, t_end: float, final: bool) -> bool:
        imu_last = self.buf["imu"].last_t
        if imu_last < t_end:
            return False
        if final:
            return True
        for name in ("outputs", "position", "attitude", "voltage", "rotor"):
            b = self.buf[name]
            need = t_end + (2.0 * _median_period(b.t[max(0, b.n - 50):b.n]) if name == "rotor" and b.n > 2 else 0.0)
            if b.n and b.last_t < need and imu_last - b.last_t < self.live.topic_late_s:
                return False
        return True

    def process(self, max_chunks: int = 1_000_000, final: bool = False) -> int:
        """Fold every complete chunk (at most ``max_chunks``) into the normal equations; returns how many.
        ``final``: the telemetry has ended, each topic ends where it ends."""
        if not self._set_grid():
            return 0
        step = max(1, int(round(self.opts.block_s / self.dt)))
        imu = self.buf["imu"]
        self.clock.add(imu.t[self._clock_n:imu.n])
        self._clock_n = imu.n
        done = 0
        while done < max_chunks:
            a = self.next_index
            b = a + step
            t_end = float(self.clock.time(b))
            if not self._ready(t_end, final):
                if not final:
                    break
                b = int(math.floor(self.clock.index(imu.last_t) + 1e-6))
                if b <= a:
                    break
            if not self._ground_ready(t_end, final) or not self._voltage_ready(final):
                break
            self._chunk(a, b)
            self.next_index = b
            done += 1
        return done

    def finish(self) -> None:
        """The telemetry has ended: process what is left."""
        self.process(final=True)

    # --- one chunk ------------------------------------------------------------------------------
    def _series(self, name: str, grid: np.ndarray, hold: bool, max_gap: float):
        b = self.buf[name]
        if b.n == 0:
            return None, None
        W = self.live.window_s
        t, v = b.window(grid[0] - W, grid[-1] + W)
        if t.size == 0:
            return np.zeros((grid.size, v.shape[1])), np.zeros(grid.size, bool)
        return resample(Series(t, v, hold=hold, max_gap_s=max_gap), grid)

    def _ground_ready(self, t_end: float, final: bool) -> bool:
        """Fix the height reference once the first second of position is in (or decide there is none)."""
        if self._ground is not None:
            return True
        pos = self.buf["position"]
        if pos.n == 0:
            if final or self.buf["imu"].last_t - self.t0 > self.live.position_wait_s:
                self._ground = math.nan
                return True
            return False
        t, z = pos.since(self.t0)
        p0 = t[0]
        if t[-1] < p0 + GROUND_WINDOW_S and not final:
            return False
        landed, armed = self.buf["landed"].at(p0), self.buf["armed"].at(p0)
        on_ground = landed == LANDED_ON_GROUND if landed is not None else not armed if armed is not None else True
        self._ground = float(np.median(z[t <= p0 + GROUND_WINDOW_S, 0])) if on_ground else math.nan
        return True

    def _voltage_ready(self, final: bool) -> bool:
        """With a thrust voltage in the airframe, the first rows wait (as for the position) for a voltage."""
        if self.af.motor.thrust_voltage_v is None or self.buf["voltage"].n or final:
            return True
        return self.buf["imu"].last_t - self.t0 > self.live.position_wait_s

    def _fill(self, v: np.ndarray, ok: np.ndarray) -> np.ndarray:
        if not ok.all():
            idx = np.where(ok, np.arange(ok.size), -1)
            idx = np.maximum.accumulate(idx)
            prev = self._carry if self._carry is not None else (v[ok][0] if ok.any() else np.zeros(v.shape[1]))
            v = np.vstack([prev[None, :], v])[idx + 1]
        if ok.any():
            self._carry = v[np.flatnonzero(ok)[-1]].copy()
        return v

    def _airborne(self, grid: np.ndarray, x: np.ndarray) -> np.ndarray:
        crit = []
        if self.buf["landed"].n:
            crit.append(self.buf["landed"].held(grid) == LANDED_IN_AIR)
        if self.buf["position"].n and math.isfinite(self._ground):
            z, ok = self._series("position", grid, False, math.inf)
            crit.append(ok & (-(z[:, 0] - self._ground) > self.opts.airborne_height_m))
        f_sum = thrust_fraction(x, self.model.motor.thrust_curve).sum(axis=1)
        self._fsum_hist.append(f_sum[::10].copy())
        if crit:
            return np.logical_and.reduce(crit)
        hist = np.concatenate(self._fsum_hist)
        hi = hist[hist >= 0.5 * np.nanpercentile(hist, 99)]
        return f_sum >= self.opts.hover_fraction_airborne * float(np.median(hi)) if hi.size else np.zeros(grid.size, bool)

    def _chunk(self, a: int, b: int) -> None:
        """Grid samples a..b (b − a intervals)."""
        grid = self.clock.time(np.arange(a, b + 1))
        imu, imu_ok = self._series("imu", grid, False, IMU_MAX_GAP_PERIODS * self.dt)
        out_b = self.buf["outputs"]
        if out_b.n:
            period = _median_period(out_b.t[max(0, out_b.n - 200):out_b.n])
            out, out_ok = self._series("outputs", grid, True, OUTPUT_GAP_PERIODS * period if period > 0 else math.inf)
        else:
            out, out_ok = np.zeros((grid.size, self.af.n_rotors)), np.zeros(grid.size, bool)
        imu = self._fill(imu, imu_ok)
        x = normalized_command(out, self.af.motor)
        sat = saturated(x)
        if self.rpm:
            sat &= out_ok
            x, out_ok = self._rotor_chunk(grid)
        air = self._airborne(grid, x)
        good = imu_ok & out_ok & air & ~sat
        w = applied_mean_weight(self.model.motor.time_constant_s, self.dt) if self.applied else None
        iv = intervals(imu[:, :3], imu[:, 3:], x, good, self.dt, applied_weight=w, supply=self._supply(grid, air))
        rot, trans, _ = self.rows(iv)
        self.g_rot.add(rot)
        self.g_tr.add([trans])
        self.rows_done += len(iv)
        self.used_rows += int(rot[0].shape[0])
        n = b - a                                   # count samples a..b−1 (b is the next chunk's first)
        self.airborne_rows += int(air[:n].sum())
        self.saturated_airborne_rows += int((air[:n] & sat[:n]).sum())
        self._keep_noise(imu[:, :3], good)

    def _rotor_chunk(self, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rpm view's outputs (ω/RPM_REF)² on the chunk's grid and where they are valid."""
        W = self.live.window_s
        t, v = self.buf["rotor"].window(grid[0] - W, grid[-1] + W)
        rpm, ok = rotor_on_grid(Series(t, v), grid) if t.size >= 2 else (None, None)
        if rpm is None:
            return np.zeros((grid.size, self.af.n_rotors)), np.zeros(grid.size, bool)
        return rotor.fractions(rpm), ok

    def _supply(self, grid: np.ndarray, air: np.ndarray) -> np.ndarray | None:
        """The battery's thrust factor on the chunk's grid (None: not corrected)."""
        if self.buf["voltage"].n == 0:
            return None
        return self.battery.chunk(self._series("voltage", grid, False, math.inf)[0][:, 0], air)

    def battery_stats(self) -> dict:
        return self.battery.stats(self.voltage_source)

    voltage_source = ""
    rotor_source = ""

    def _keep_noise(self, gyro: np.ndarray, good: np.ndarray) -> None:
        d2 = np.diff(gyro, n=2, axis=0)
        m = good[2:] & good[1:-1] & good[:-2]
        if m.any():
            self.noise_d2.append(d2[m])
            self._noise_n += int(m.sum())
        if self._noise_n > self.live.noise_rows_max:
            self.noise_d2 = [d[::2] for d in self.noise_d2]
            self._noise_n = sum(d.shape[0] for d in self.noise_d2)

    # --- output ---------------------------------------------------------------------------------
    def gyro_noise_std(self) -> np.ndarray:
        if self._noise_n < 10:
            return np.full(3, math.nan)
        d2 = np.concatenate(self.noise_d2)
        mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
        return 1.4826 * mad / math.sqrt(6.0)

    def missing(self) -> str:
        if self.rpm:
            return "" if self.buf["rotor"].n else "no rotor speed heard (RAW_RPM or ESC_TELEMETRY_1_TO_4)"
        b = self.buf["outputs"]
        if b.n == 0:
            return "no actuator outputs heard"
        return ""

    def result(self) -> R.IdentificationResult:
        """The estimates from the rows folded so far (recomputed only when there are new ones)."""
        if self._cached is not None and self._cached_rows == self.rows_done:
            return self._cached
        dt = self.dt if math.isfinite(self.dt) else math.nan
        missing = self.missing()
        if not math.isfinite(dt) or missing:
            why = missing or "no IMU samples yet"
            res = _assemble(self.model, self.opts, None, None, {"imu_rate_hz": 1.0 / dt if dt > 0 else math.nan},
                            f"{why}: cannot identify", missing)
        else:
            diag = diagnostics_from(self.g_rot, self.gyro_noise_std(), dt, self.airborne_rows,
                                    self.saturated_airborne_rows, self.opts)
            diag["battery"] = self.battery_stats()
            res = fit_grams(self.model, self.opts, self.g_rot, self.g_tr, self.grid_s, self.fit_tau, diag)
        if self.rpm:
            res = rotor.to_rpm_result(res, self.af, self.rotor_source)
        self._cached, self._cached_rows = res, self.rows_done
        return res

    def topics(self) -> LogTopics:
        """What was heard since the grid's start, as a log reader would give it (for the final outputs)."""
        t0 = self.t0 if math.isfinite(self.t0) else -math.inf
        out = LogTopics(source="live ")

        def series(name, hold=False, max_gap=math.inf):
            b = self.buf[name]
            if b.n == 0:
                return None
            t, v = b.since(t0)
            return Series(t.copy(), v.copy(), hold=hold, max_gap_s=max_gap)

        out.imu = series("imu")
        out.attitude = series("attitude")
        out.position = series("position")
        out.voltage = series("voltage")
        out.voltage_source = self.voltage_source
        ob = self.buf["outputs"]
        if ob.n:
            period = _median_period(ob.t[:ob.n])
            out.outputs = series("outputs", True, OUTPUT_GAP_PERIODS * period if period > 0 else math.inf)
            out.output_kind = self.af.motor.command
        out.rotor, out.rotor_source = series("rotor"), self.rotor_source
        return out

    def flight_data(self):
        return flight_data(self.topics())
