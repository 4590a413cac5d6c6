"""``gcs-estimator identify LOG --airframe FILE --out DIR``: the passive identification over a recorded flight.

Reads the log (gcs_estimator/logs), puts it on the IMU clock, runs the pipeline
(gcs_estimator/identification) with a progress bar, and writes DIR/estimates.json, DIR/timeseries.csv, the
plots, DIR/run.log and a copy of the airframe file. One line per needed message the log lacks
("no actuator outputs in LOG: ... cannot identify inertia, ..."). Exit 0 whenever the log could be read
— an estimate the flight does not support is an output (invalid, with its reason), not a failure; exit 2
(one-line error) for unusable input: a bad airframe, an unreadable log, a log without an IMU.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path
from typing import TextIO

from gcs_estimator.config.airframe import load_airframe
from gcs_estimator.config.service import ConfigError
from gcs_estimator.identification import rotor
from gcs_estimator.identification.dataset import flight_data
from gcs_estimator.identification.pipeline import IdentifyOptions, fit_traces, identify, prepare
from gcs_estimator.identification.resample import median_period_s
from gcs_estimator.logs import LogError, read_log
from gcs_estimator.outputs import identification as out_id
from gcs_estimator.outputs.identification_plots import plot_fit, plot_lag

EXIT_OK = 0
SLOW_OUTPUTS_HZ = 50.0
COSTS = "cannot identify inertia, mass, max thrust, motor time constant"


class ProgressBar:
    """``identify [#####.....]  50 %`` rewritten in place on a terminal; a line per quarter otherwise."""

    def __init__(self, stream: TextIO, width: int = 30) -> None:
        self.stream, self.width = stream, width
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._last = -1

    def __call__(self, fraction: float) -> None:
        pct = int(100 * min(max(fraction, 0.0), 1.0))
        if self.tty:
            if pct != self._last:
                n = pct * self.width // 100
                self.stream.write(f"\ridentify [{'#' * n}{'.' * (self.width - n)}] {pct:3d} %")
                self.stream.flush()
        elif pct // 25 != self._last // 25 if self._last >= 0 else True:
            self.stream.write(f"identify {pct:3d} %\n")
            self.stream.flush()
        self._last = pct

    def done(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _missing_lines(topics_missing: list[str], pipeline_missing: list[str], rpm: bool = False) -> list[str]:
    """The log's missing messages (outputs cost every figure, except with the rpm model: only the saturation
    check) and the pipeline's."""
    if rpm:
        return [f"{m}: saturation not judged (the rpm model's thrust is the rotor speed)"
                if m.startswith("no actuator outputs") else m for m in topics_missing] + pipeline_missing
    lines = [f"{m}: {COSTS}" if m.startswith("no actuator outputs") else m for m in topics_missing]
    if not any(m.startswith("no actuator outputs") for m in topics_missing):
        lines += pipeline_missing
    return lines


def run_identify(log: str | Path, airframe: str | Path, out_dir: str | Path, progress: TextIO | None = sys.stdout,
                 options: IdentifyOptions = IdentifyOptions()):
    """The whole command; returns the IdentificationResult. ConfigError on unusable input."""
    t_begin = time.perf_counter()
    af = load_airframe(airframe)
    try:
        topics = read_log(log, af.motor.command, af.n_rotors)
    except LogError as exc:
        raise ConfigError(str(exc)) from None
    data = flight_data(topics)
    if data is None:
        why = next((m for m in topics.missing if m.startswith("no IMU")), "too few IMU samples")
        raise ConfigError(f"{log}: {why}: nothing to identify")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    bar = ProgressBar(progress) if progress is not None else None
    res = identify(data, af, options, progress=bar)
    if bar is not None:
        bar.done()
    res.missing[:] = _missing_lines(topics.missing, res.missing, rotor.uses_rpm(af))
    notes = list(topics.notes)
    if topics.outputs is not None and not rotor.uses_rpm(af):
        hz = 1.0 / median_period_s(topics.outputs.t_s)
        if hz < SLOW_OUTPUTS_HZ:
            notes.append(f"motor outputs logged at {hz:.0f} Hz only: the fit sees the commanded torque below "
                         f"{hz / 2:.0f} Hz (the motor lag and fast rate dynamics are not observable)")
    res.notes[:0] = notes
    _write_outputs(out, data, af, res, options, meta={
        "command": "identify", "log": str(log), "airframe": str(airframe), "log_topics": topics.source,
        "t_span_s": [float(data.t_s[0]), float(data.t_s[-1])], "wall_s": time.perf_counter() - t_begin})
    lines = [*res.missing, *res.notes, f"identified from {log} ({topics.source}):", *out_id.summary_lines(res)]
    (out / "run.log").write_text("\n".join(lines) + "\n", encoding="utf-8")
    if progress is not None:
        progress.write("\n".join(lines) + "\n")
    return res


def _write_outputs(out: Path, data, af, res, options, meta: dict) -> None:
    if Path(af.source).is_file():
        shutil.copyfile(af.source, out / "airframe.toml")
    rpm = rotor.uses_rpm(af)        # the pipeline's own view then: outputs (ω/RPM_REF)², a linear curve
    view, af_v = rotor.thrust_view(data, af) if rpm and not rotor.missing_reason(data, af) else (data, af)
    runs = af_v.motor.thrust_curve is not None and view.outputs is not None and (rpm or not res.missing)
    prep = prepare(view, af_v, options) if runs else None
    traces = fit_traces(data, af, res, options) if runs else {}
    cols = out_id.timeseries_columns(data, prep.command if prep else None, prep.airborne if prep else None, traces)
    out_id.write_timeseries(out, cols)
    rot = res.rotational
    plot_fit(out, cols)
    if rot is not None and rot.tau_fitted:
        plot_lag(out, rot.profile_tau_s, rot.profile_cost, rot.tau_s)
    out_id.write_estimates(out, res, meta)


def main_identify(args) -> int:
    run_identify(args.log, args.airframe, args.out, progress=None if args.quiet else sys.stdout)
    return EXIT_OK
