"""Ground-station service configuration (``configs/service.toml``): the schema and its loading.

The service knows the airframe's *geometry* and the sensors' *noise figures* (to tune the
filters); it never knows mass, inertia or wind — those are what it estimates. Every key, its unit,
default and range: docs/configuration.md (generated from the classes below).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from confschema import ConfigError, choice, flag, integer, number, numbers, parse, read_toml, table, text
from gcs_estimator.config.airframe import check_thrust_curve

__all__ = ["ConfigError", "AirframeConfig", "LinkConfig", "FilterConfig", "ServiceConfig", "parse_connect_url",
           "parse_service_config", "load_service_config", "read_toml", "signing_key_choice"]

FEEDBACKS = ("applied", "commanded")
# udpin:HOST:PORT (listen; reply to where the vehicle is heard from) or udpout:HOST:PORT
_URL_RE = re.compile(r"^(udpin|udpout):([^:\s]+):(\d{1,5})$")


def parse_connect_url(url: str) -> tuple[str, str, int]:
    """'udpin:0.0.0.0:14550' -> ('udpin', '0.0.0.0', 14550); ValueError if malformed."""
    m = _URL_RE.match(url) if isinstance(url, str) else None
    if m is None or int(m.group(3)) > 65535:
        raise ValueError(f"connect URL {url!r} is not udpin:HOST:PORT or udpout:HOST:PORT "
                         "(PORT in [0, 65535])")
    return m.group(1), m.group(2), int(m.group(3))


@dataclass(frozen=True)
class AirframeConfig:
    """The airframe an operator knows: geometry, motor model, battery (never its mass or inertia)."""
    arm_length_m: float = number("m", "centre to each motor along the diagonals", gt=0, le=5)
    max_thrust_per_motor_n: float = number("N", "thrust at command fraction 1.0", gt=0, le=500)
    yaw_moment_per_thrust_m: float = number("m", "k_m: yaw torque per newton of thrust", ge=0, le=1)
    motor_time_constant_s: float = number("s", "first-order motor lag; 0 = instantaneous", ge=0, le=1)
    actuator_feedback: str = choice(
        'what ACTUATOR_OUTPUT_STATUS carries: "applied" (each motor\'s applied thrust / max thrust: the '
        'contract) | "commanded" (the command x the motor was sent, as PX4 and ArduPilot report it: the '
        'identifiers model the thrust as max thrust × (V/V_ref)² × thrust_curve(lag(x)))', FEEDBACKS,
        default="applied")
    thrust_curve: tuple[float, float, float] = numbers(
        "", "thrust / max thrust = c0 + c1·x + c2·x² for the command x: the mixer sends its inverse; with "
        "commanded feedback the identifiers apply it; c0 + c1 + c2 = 1, c0 in [0, 1), non-decreasing",
        default=(0.0, 1.0, 0.0), ge=-10, le=10)
    motor_lag: str = choice(
        'with commanded feedback: "identified" (the inertia identifier fits the motor time constant, '
        'separable least squares, spin-up and spin-down; the mass identifier\'s motor model takes them once '
        'identified, before that and without an inertia identifier motor_time_constant_s) | "given" '
        '(motor_time_constant_s everywhere)', ("identified", "given"), default="identified")
    thrust_voltage_v: float = number(
        "V", "battery voltage at which max_thrust_per_motor_n holds (the name of an airframe file's [motor] key): the thrust is scaled by (V/V_ref)² with V "
        "from SYS_STATUS voltage_battery (the mixer compensates, the identifiers apply it); 0 = no compensation",
        default=0.0, ge=0, le=1000)


@dataclass(frozen=True)
class LinkConfig:
    """The MAVLink link to the vehicle."""
    connect: str = text("where the vehicle is: udpin listens on HOST:PORT and replies to the sender, udpout "
                        "sends to HOST:PORT",
                        default="udpin:0.0.0.0:14550", test=parse_connect_url,
                        rule="udpin:HOST:PORT | udpout:HOST:PORT")
    link_lost_timeout_s: float = number("s", "no message from the vehicle this long = link lost",
                                        default=1.5, ge=0.05, le=60)
    heartbeat_hz: float = number("Hz", "GCS HEARTBEAT rate", default=1.0, ge=0.1, le=50)
    dt_min_s: float = number("s", "consecutive samples closer than this are stale", default=1e-4, ge=1e-6, le=0.1)
    dt_max_s: float = number("s", "consecutive samples further apart than this are stale", default=1.0,
                             ge=1e-3, le=10)
    gap_s: float = number("s", "a sample this long after the previous one is a telemetry gap: that step controls "
                          "but does not adapt, and the identifiers' filters restart and settle again; "
                          "in (dt_min_s, dt_max_s]", default=0.05, ge=1e-3, le=10)
    ack_timeout_s: float = number("s", "COMMAND_ACK wait per COMMAND_LONG attempt", default=0.5, ge=0.01, le=10)
    command_retries: int = integer("", "extra COMMAND_LONG attempts after the first", default=3, ge=0, le=20)
    publish_hz: float = number("Hz", "NAMED_VALUE_FLOAT estimate publishing rate", default=10.0, ge=0.1, le=100)
    lockstep_keepalive_s: float = number("s", "re-send the last motor command when no new step arrives this long "
                                         "after it (a lost datagram in lockstep); 0 = off, else >= 0.001",
                                         default=0.003, ge=0, le=1)
    signing_key_file: str | None = text("MAVLink 2 signing: a file holding the passphrase on one line (key = its "
                                        "SHA-256, as MAVProxy's `signing setup`), relative to this file's folder; "
                                        "used by run, experiment and listen when --signing-key is not given; "
                                        "absent = unsigned", default=None, non_empty=True, max_len=4096,
                                        rule="a file path (the key file, never the passphrase itself)")


@dataclass(frozen=True)
class FilterConfig:
    """Sensor noise figures and process noise of the state filters (gains designed with filterpy, run as a steady-state update)."""
    attitude_noise_rad: float = number("rad", "ATTITUDE angle noise std", default=0.002, gt=0, le=0.5)
    gyro_noise_rad_s: float = number("rad/s", "HIGHRES_IMU gyro noise std", default=0.003, gt=0, le=1)
    accel_noise_m_s2: float = number("m/s²", "HIGHRES_IMU accelerometer noise std", default=0.05, gt=0, le=10)
    position_noise_m: float = number("m", "LOCAL_POSITION_NED position noise std", default=0.005, gt=0, le=10)
    velocity_noise_m_s: float = number("m/s", "LOCAL_POSITION_NED velocity noise std", default=0.01, gt=0, le=10)
    # each filtered coordinate is a constant-acceleration model driven by continuous white jerk of this PSD
    attitude_jerk_psd: float = number("rad²/s⁵", "white angular-jerk PSD (process noise; larger = less lag, "
                                      "more noise)", default=10.0, ge=1e-6, le=1e8)
    vertical_jerk_psd: float = number("m²/s⁵", "white vertical-jerk PSD (process noise)", default=1.0,
                                      ge=1e-6, le=1e8)
    fuse_accel: bool = flag("fuse the accelerometer's specific force into the vertical filter", default=True)


@dataclass(frozen=True)
class ServiceConfig:
    """Ground-station service (`gcs-estimator --service-config FILE`, default `configs/service.toml`).

    Geometry and sensor noise of the vehicle flown; mass, inertia and wind are deliberately absent: they
    are what the service estimates."""
    airframe: AirframeConfig = table(AirframeConfig)
    link: LinkConfig = table(LinkConfig)
    filters: FilterConfig = table(FilterConfig)


def _cross_checks(cfg: ServiceConfig, source: str) -> None:
    check_thrust_curve(cfg.airframe.thrust_curve, f"{source}: [airframe] thrust_curve")
    lk = cfg.link
    if lk.dt_min_s >= lk.dt_max_s:
        raise ConfigError(f"{source}: [link] dt_min_s = {lk.dt_min_s!r}: must be below "
                          f"dt_max_s = {lk.dt_max_s!r}")
    if not lk.dt_min_s < lk.gap_s <= lk.dt_max_s:
        raise ConfigError(f"{source}: [link] gap_s = {lk.gap_s!r}: must be above dt_min_s = {lk.dt_min_s!r} "
                          f"and at most dt_max_s = {lk.dt_max_s!r}")
    if 0.0 < lk.lockstep_keepalive_s < 1e-3:
        raise ConfigError(f"{source}: [link] lockstep_keepalive_s = {lk.lockstep_keepalive_s!r}: "
                          "must be 0 (off) or in [0.001, 1]")


def parse_service_config(data: Mapping[str, Any], source: str = "<config>") -> ServiceConfig:
    """Validate a parsed TOML mapping into a :class:`ServiceConfig`."""
    cfg = parse(ServiceConfig, data, source)
    _cross_checks(cfg, source)
    return cfg


def load_service_config(path: str | Path) -> ServiceConfig:
    """Read and validate a service TOML file (e.g. configs/service.toml); a relative ``[link]
    signing_key_file`` is made absolute from the file's folder."""
    cfg = parse_service_config(read_toml(path), str(Path(path)))
    key = cfg.link.signing_key_file
    if key is not None and not Path(key).is_absolute():
        key = str((Path(path).parent / key).absolute())
        cfg = dataclasses.replace(cfg, link=dataclasses.replace(cfg.link, signing_key_file=key))
    return cfg


def signing_key_choice(cli_key_file: str | None, cfg: ServiceConfig) -> tuple[str | None, str]:
    """(the key file to sign with or None, where it was named): ``--signing-key FILE`` wins over the config's
    ``[link] signing_key_file``."""
    if cli_key_file is not None:
        return cli_key_file, "--signing-key"
    return cfg.link.signing_key_file, "[link] signing_key_file"
