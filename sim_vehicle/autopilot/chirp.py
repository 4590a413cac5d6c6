"""The identification chirp of ArduCopter's SystemID mode, and its SID_* parameters.

Source: ArduPilot's ArduCopter/mode_systemid.cpp (its SID_* parameter table and ``waveform()``) and
the "System ID Mode Operation" page of the Copter documentation. The names, defaults, ranges, the
SID_AXIS values and the waveform below were checked against mode_systemid.cpp. One difference, kept
on purpose: ArduCopter injects the chirp SYSTEM_ID_DELAY = 1 s after the mode change; this one
starts at the mode change.

An exponential (logarithmic) sine sweep from ω_min = 2π SID_F_START_HZ to ω_max = 2π SID_F_STOP_HZ,
after ``const_freq = 2 / SID_F_START_HZ`` seconds at ω_min (mode_systemid.cpp), windowed by a
raised-cosine fade-in over SID_T_FADE_IN and fade-out over the last SID_T_FADE_OUT of SID_T_REC:

    B = ln(ω_max / ω_min)
    t <= const_freq:       y = w(t) A sin(ω_min t − ω_min const_freq)
    const_freq < t <= T:   y = w(t) A sin(ω_min (T − c) / B · (exp(B (t − c) / (T − c)) − 1))
    t > T:                 y = 0
    ω(t) = ω_min exp(B (t − c) / (T − c))  (the phase's derivative),  c = const_freq, T = SID_T_REC

so the instantaneous frequency reaches SID_F_STOP_HZ at t = SID_T_REC.
"""

from __future__ import annotations

import math

from sim_vehicle.autopilot.params import ParamSpec

# SID_AXIS values (mode_systemid.h AxisType)
AXIS_NONE = 0
AXIS_INPUT = (1, 2, 3)      # roll, pitch, yaw angle added to the attitude target (deg)
AXIS_RECOVER = (4, 5, 6)    # the same, for "disturbance recovery" (no input shaping in ArduPilot)
AXIS_RATE = (7, 8, 9)       # roll, pitch, yaw rate added to the rate target (deg/s)
AXIS_MIX = (10, 11, 12)     # roll, pitch, yaw added to the mixer input (normalized torque)
AXIS_MIX_THROTTLE = 13      # added to the collective thrust (normalized)
AXIS_NAMES = {0: "none", 1: "input roll angle", 2: "input pitch angle", 3: "input yaw angle",
              4: "recovery roll angle", 5: "recovery pitch angle", 6: "recovery yaw angle",
              7: "rate roll", 8: "rate pitch", 9: "rate yaw", 10: "mixer roll", 11: "mixer pitch",
              12: "mixer yaw", 13: "mixer thrust"}


def sid_specs() -> tuple[ParamSpec, ...]:
    """ArduCopter's SID_* parameters (defaults as in mode_systemid.cpp)."""
    return (
        ParamSpec("SID_AXIS", 0, 0, 13, "", "chirp axis: 0 none, 1-3 angle, 4-6 recovery angle, "
                  "7-9 rate, 10-12 mixer roll/pitch/yaw, 13 mixer thrust", integer=True),
        ParamSpec("SID_MAGNITUDE", 15.0, -100.0, 100.0, "", "chirp magnitude: deg (angle axes), deg/s "
                  "(rate axes), normalized (mixer axes)"),
        ParamSpec("SID_F_START_HZ", 0.5, 0.01, 100.0, "Hz", "chirp start frequency"),
        ParamSpec("SID_F_STOP_HZ", 40.0, 0.01, 100.0, "Hz", "chirp stop frequency"),
        ParamSpec("SID_T_FADE_IN", 15.0, 0.0, 20.0, "s", "time to reach the full magnitude"),
        ParamSpec("SID_T_REC", 70.0, 0.0, 255.0, "s", "duration of the whole chirp"),
        ParamSpec("SID_T_FADE_OUT", 2.0, 0.0, 5.0, "s", "time to fade to zero at the end"),
    )


class Chirp:
    """chirp.cpp's Chirp: ``init(...)`` once, then ``update(t, magnitude)`` every loop."""

    def __init__(self, t_rec_s: float, f_start_hz: float, f_stop_hz: float,
                 t_fade_in_s: float, t_fade_out_s: float, t_const_freq_s: float | None = None):
        self.record = float(t_rec_s)
        self.w_min = 2.0 * math.pi * float(f_start_hz)
        self.w_max = 2.0 * math.pi * float(f_stop_hz)
        self.fade_in = float(t_fade_in_s)
        self.fade_out = float(t_fade_out_s)
        # mode_systemid.cpp: time_const_freq = 2 / frequency_start (two cycles at the start)
        self.const_freq = 2.0 / float(f_start_hz) if t_const_freq_s is None else float(t_const_freq_s)
        if not self.record > self.const_freq:
            raise ValueError(f"SID_T_REC = {t_rec_s:g} s must exceed 2 / SID_F_START_HZ = "
                             f"{self.const_freq:g} s (the constant-frequency lead-in)")
        self.B = math.log(self.w_max / self.w_min)
        self.freq_rad_s = self.w_min
        self.window = 0.0

    def _window(self, t: float) -> float:
        rec, fin, fout = self.record, self.fade_in, self.fade_out
        if t <= 0.0:
            return 0.0
        if t <= fin:
            return 0.5 - 0.5 * math.cos(math.pi * t / fin)
        if t <= rec - fout:
            return 1.0
        if t <= rec:
            return 0.5 - 0.5 * math.cos(math.pi * (t - (rec - fout)) / fout + math.pi)
        return 0.0

    def update(self, t: float, magnitude: float) -> float:
        """The chirp sample at t seconds after its start (0 before and after)."""
        self.window = w = self._window(t)
        c, rec = self.const_freq, self.record
        if t <= 0.0:
            self.freq_rad_s = self.w_min
            return 0.0
        if t <= c:
            self.freq_rad_s = self.w_min
            return w * magnitude * math.sin(self.w_min * t - self.w_min * c)
        if t <= rec:
            span = rec - c
            if self.B == 0.0:     # f_start == f_stop: the limit B -> 0, a constant frequency
                self.freq_rad_s = self.w_min
                return w * magnitude * math.sin(self.w_min * (t - c))
            e = math.exp(self.B * (t - c) / span)
            self.freq_rad_s = self.w_min * e
            return w * magnitude * math.sin((self.w_min * span / self.B) * (e - 1.0))
        self.freq_rad_s = self.w_max
        return 0.0

    def done(self, t: float) -> bool:
        return t > self.record
