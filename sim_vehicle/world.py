"""The simulated world at the control rate: physics + scenario + sensors, no I/O, no clock.

One :meth:`World.advance` = one control step of ``1 / control_rate_hz``: the commanded motor
thrusts (N, already finite and clamped by the link) are held over ``physics_substeps`` RK4
steps (physics.step_control) with the mass and wind torque that act from the step's start.
After each step the world exposes, as plain Python lists for the encoder and the truth writer:
the true state, the noisy measurements (sensors.py), what ACTUATOR_OUTPUT_STATUS reports
(``actuator_0_1``), and the mass / wind for the next step.

Vehicle time is integer microseconds, ``time_usec = round(k * 1e6 / control_rate_hz)`` at
step k; ``t_s = time_usec / 1e6``, so truth rows and telemetry share one clock exactly. The
timestamp the vehicle *reports* is ``stamp_usec`` (= ``time_usec`` unless [clock] adds jitter).

The realism sections (realism.py, docs/vehicle-realism.md), all off for the paper vehicle:
with [actuators] / [battery] the command (x · f_max, N) is first mapped to the thrust each rotor
settles at (physics/actuators.py: thrust curve, idle when armed, (V/V_full)²), and the motors
and the body wrench follow physics.effects_of; the battery (``battery``), ESC telemetry
(``esc_due``, ``esc_rpm``), the IMU bias walk, timestamp jitter and the initial heading and
position are stepped here. Each random effect draws from its own stream of the seed, so turning
one on never changes another's numbers.
"""

from __future__ import annotations

import math

import numpy as np

from sim_vehicle import physics
from sim_vehicle import scenario as scenario_mod
from sim_vehicle.config import VehicleConfig
from sim_vehicle.physics import actuators as act_mod
from sim_vehicle.physics import battery as battery_mod
from sim_vehicle.physics import fused
from sim_vehicle.scenario import Scenario, WindModel
from sim_vehicle.sensors import Sensors

_RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


class World:
    def __init__(self, cfg: VehicleConfig, scenario: Scenario, seed: int) -> None:
        self.cfg = cfg
        self.scenario = scenario
        self.params = cfg.vehicle
        self.rig_mode = cfg.rig.mode
        self.rate_hz = float(cfg.sim.control_rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        self.substeps = int(cfg.sim.physics_substeps)
        self.steps_per_s = max(1, int(round(self.rate_hz)))
        self.max_thrust_n = float(cfg.vehicle.max_thrust_per_motor_n)
        self._inv_fmax = 1.0 / self.max_thrust_n
        # independent streams: adding wind gusts must not change the sensor noise sequence
        # (spawn(n)'s first children do not depend on n: the first two are those of spawn(2))
        sensor_seq, wind_seq, drift_seq, esc_seq, clock_seq = np.random.SeedSequence(seed).spawn(5)
        self.sensors = Sensors(cfg.sensors, np.random.default_rng(sensor_seq))
        self.wind_model = WindModel(scenario, np.random.default_rng(wind_seq))
        self.k = 0
        self.time_usec = 0
        self.t_s = 0.0
        self.armed = True     # the link says otherwise (set_armed); a bare World flies what it is given
        self._setup_realism(drift_seq, esc_seq, clock_seq)
        self.state_list = self._initial_state()
        self._edu = physics.is_educational(self.rig_mode)
        self.mass_kg = float(cfg.vehicle.mass_kg)
        self.mass_changed = False
        self._environment()
        self.mass_changed = False
        self._measure()

    # --- set-up -----------------------------------------------------------------------
    def _setup_realism(self, drift_seq, esc_seq, clock_seq) -> None:
        r = self.cfg.realism
        self._fx = physics.effects_of(self.cfg)
        if self._fx is None:
            fused.warm_up()            # the compiled control step loaded before the first step (fused.py)
        self._act = r.actuators if r.actuators.enabled else None
        self._bat = r.battery if r.battery.enabled else None
        self._map_command = self._act is not None or self._bat is not None
        self._commanded = r.actuators.output_status == "commanded"
        self.battery = battery_mod.initial_state(self._bat) if self._bat is not None else None
        self._supply = 1.0 if self._bat is None else battery_mod.supply_scale(self.battery, self._bat)
        self._max_speed = r.actuators.max_rotor_speed_rad_s
        self._last_cmd_n = [0.0, 0.0, 0.0, 0.0]
        if r.imu_drift.enabled:
            self.sensors.enable_drift(r.imu_drift, np.random.default_rng(drift_seq))
        self._esc = r.esc_telemetry if r.esc_telemetry.enabled else None
        self._esc_rng = np.random.default_rng(esc_seq)
        self.esc_due = False
        self.esc_count = 0
        self.esc_rpm = [0.0, 0.0, 0.0, 0.0]
        self._jitter_s = r.clock.timestamp_jitter_s if r.clock.enabled else 0.0
        self._clock_rng = np.random.default_rng(clock_seq)
        self.stamp_usec = 0

    def _initial_state(self) -> list:
        s = physics.initial_state()
        init = self.cfg.realism.initial_state
        if init.enabled:
            s[0:3] = init.position_ned_m
            s[6:10] = physics.euler_zyx_to_quat(0.0, 0.0, math.radians(init.heading_deg))
        return s.tolist()

    @property
    def state(self) -> np.ndarray:
        """The true state (17,) as a new array (the world keeps it as a list, `state_list`)."""
        return np.array(self.state_list)

    # --- commands ---------------------------------------------------------------------
    def set_armed(self, armed: bool) -> None:
        """Armed (the default for a bare World) or not: disarmed, a vehicle with the actuator
        model stops its rotors whatever it is sent; armed, they idle at [actuators].idle_command."""
        self.armed = bool(armed)

    def advance(self, motor_cmd_n) -> None:
        """One control step with motor_cmd_n (4 values, N = x · max_thrust_per_motor_n for the
        normalized command x) held; then re-measure."""
        if self._map_command:
            self._last_cmd_n = motor_cmd_n
            motor_cmd_n = act_mod.settled_thrusts(motor_cmd_n, self.max_thrust_n, self.armed,
                                                  self._act, self._supply)
        elif self._commanded:
            self._last_cmd_n = motor_cmd_n
        self.state_list = physics.step_control_list(
            self.state_list, motor_cmd_n, self.dt_s, self.substeps, self.params, self.rig_mode,
            self.mass_kg, self.wind_list, effects=self._fx)
        self.k += 1
        self.time_usec = int(round(self.k * 1e6 / self.rate_hz))
        self.t_s = self.time_usec * 1e-6
        if self._bat is not None:
            self._step_battery()
        self._environment()
        self._measure()

    def advance_normalized(self, x_0_1) -> None:
        """:meth:`advance` with the normalized commands x ∈ [0, 1] of motors 1..4."""
        f = self.max_thrust_n
        self.advance([float(x) * f for x in x_0_1])

    # --- per step ---------------------------------------------------------------------
    def _step_battery(self) -> None:
        sl = self.state_list
        p = battery_mod.propulsion_power_w(sl[13:17], self._bat,
                                           self.cfg.realism.actuators.propeller_diameter_m)
        self.battery = battery_mod.step(self.battery, self._bat, p, self.dt_s)
        self._supply = battery_mod.supply_scale(self.battery, self._bat)

    def _environment(self) -> None:
        """Mass and wind torque acting from t_s to the next step."""
        m = scenario_mod.mass_at(self.scenario, self.params.mass_kg, self.t_s)
        self.mass_changed = m != self.mass_kg
        self.mass_kg = m
        self.wind_b = self.wind_model.torque_b_n_m(self.t_s, self.dt_s)
        self.wind_list = self.wind_b.tolist()

    def _measure(self) -> None:
        # Plain floats throughout (numpy scalars cost ~10x per operation); the same values
        # and noise order as physics.specific_force_b + Sensors.imu/attitude/local_position.
        sl = self.state_list
        self.euler_rpy = rpy = physics.quat_to_euler_zyx(sl[6:10])
        if self._fx is None:
            sf = physics.specific_force_b_list(sl, self.mass_kg, self._edu)
        else:
            sf = physics.specific_force_effects(sl, self.mass_kg, self._edu, self._fx.aero)
        if self.k > 0:
            self.sensors.walk_bias(self.dt_s)
        self.accel_gyro, self.att, self.pos_vel = self.sensors.measure(sl, sf, rpy)
        inv = self._inv_fmax
        self.applied_0_1 = [sl[13] * inv, sl[14] * inv, sl[15] * inv, sl[16] * inv]
        self.actuator_0_1 = self.commanded_0_1 if self._commanded else self.applied_0_1
        if self._esc is not None:
            self._sample_esc()
        self.stamp_usec = self.time_usec if self._jitter_s == 0.0 else self._jittered_stamp()

    @property
    def commanded_0_1(self) -> list[float]:
        """The commanded outputs of the last step, 0..1: the ESC inputs with the actuator model
        (idle included, 0 disarmed), else the command / f_max clamped (what PX4 and ArduPilot
        report as actuator outputs)."""
        c = self._last_cmd_n
        if self._act is not None:
            return act_mod.esc_inputs(c, self.max_thrust_n, self.armed, self._act)
        inv = self._inv_fmax
        return [min(max(float(v) * inv, 0.0), 1.0) for v in c]

    @property
    def rotor_speed_rad_s(self) -> list[float]:
        """True rotor speeds ϖ = ϖ_max √(f / f_max) ([actuators].max_rotor_speed_rad_s)."""
        f, w = self.max_thrust_n, self._max_speed
        return [act_mod.rotor_speed_rad_s(v, f, w) for v in self.state_list[13:17]]

    def _sample_esc(self) -> None:
        """ESC telemetry: a new rpm sample (true speed + noise) each 1 / rate_hz of vehicle time."""
        due = int(self.t_s * self._esc.rate_hz + 1e-9) >= self.esc_count
        self.esc_due = due
        if due:
            self.esc_count += 1
            n = self._esc_rng.standard_normal(4).tolist()
            sd = self._esc.rpm_noise_rpm
            self.esc_rpm = [max(w * _RPM_PER_RAD_S + sd * e, 0.0)
                            for w, e in zip(self.rotor_speed_rad_s, n)]

    def _jittered_stamp(self) -> int:
        """time_usec + N(0, σ) clipped to ±min(3σ, dt/4), in µs, never negative (strictly
        increasing: consecutive stamps differ by at least dt/2)."""
        lim = min(3.0 * self._jitter_s, 0.25 * self.dt_s)
        j = min(max(self._jitter_s * float(self._clock_rng.standard_normal()), -lim), lim)
        return max(self.time_usec + int(round(j * 1e6)), 0)
