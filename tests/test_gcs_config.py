"""gcs_estimator.config.service: strict validation, one-line errors, service.toml matches vehicle.toml."""

from __future__ import annotations

import dataclasses

import tomllib
from pathlib import Path

import pytest

from gcs_estimator.config.service import (ConfigError, FilterConfig, LinkConfig, ServiceConfig,
                                          load_service_config, parse_connect_url, parse_service_config)

ROOT = Path(__file__).resolve().parents[1]
SERVICE = ROOT / "configs" / "service.toml"


def _data():
    with SERVICE.open("rb") as f:
        return tomllib.load(f)


def test_schema_defaults_equal_the_shipped_file():
    """The declared defaults of [link] and [filters] are configs/service.toml's values."""
    cfg = load_service_config(SERVICE)
    assert cfg.filters == FilterConfig()
    assert dataclasses.replace(cfg.link, connect=LinkConfig().connect) == LinkConfig()


def test_shipped_config_loads_frozen():
    cfg = load_service_config(SERVICE)
    assert isinstance(cfg, ServiceConfig)
    assert cfg.link.connect == "udpin:0.0.0.0:14550"
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.link.heartbeat_hz = 2.0  # type: ignore[misc]


def test_matches_vehicle_geometry_and_noise_but_not_mass_inertia_wind():
    with (ROOT / "configs" / "vehicle.toml").open("rb") as f:
        veh = tomllib.load(f)
    cfg = load_service_config(SERVICE)
    for key in ("arm_length_m", "max_thrust_per_motor_n", "yaw_moment_per_thrust_m",
                "motor_time_constant_s"):
        assert getattr(cfg.airframe, key) == veh["vehicle"][key], key
    for key in ("attitude_noise_rad", "gyro_noise_rad_s", "accel_noise_m_s2",
                "position_noise_m", "velocity_noise_m_s"):
        assert getattr(cfg.filters, key) == veh["sensors"][key], key
    keys = [k for sec in _data().values() for k in sec]
    assert not [k for k in keys if any(w in k for w in ("mass", "inertia", "wind"))]


@pytest.mark.parametrize("section,key,value,needle", [
    ("airframe", "arm_length_m", 0.0, "[airframe] arm_length_m = 0.0: out of range (0, 5]"),
    ("airframe", "max_thrust_per_motor_n", "6", "expected a number in (0, 500]"),
    ("link", "heartbeat_hz", 100.0, "[link] heartbeat_hz = 100.0: out of range [0.1, 50]"),
    ("link", "command_retries", 2.5, "command_retries = 2.5: expected an integer in [0, 20]"),
    ("link", "connect", "tcp:1.2.3.4:5", "connect = 'tcp:1.2.3.4:5'"),
    ("link", "connect", "udpin:0.0.0.0:70000", "PORT in [0, 65535]"),
    ("filters", "gyro_noise_rad_s", float("nan"), "gyro_noise_rad_s = nan: out of range"),
    ("filters", "fuse_accel", 1, "fuse_accel = 1: expected true or false"),
    ("filters", "attitude_jerk_psd", True, "expected a number"),
])
def test_bad_values_one_line_naming_key_value_range(section, key, value, needle):
    d = _data()
    d[section][key] = value
    with pytest.raises(ConfigError) as ei:
        parse_service_config(d, "svc.toml")
    msg = str(ei.value)
    assert needle in msg and "\n" not in msg and msg.startswith("svc.toml: ")


def test_unknown_and_missing_keys_and_sections():
    d = _data()
    d["filters"]["gyro_noise"] = 0.1                                  # a typo is not a default
    with pytest.raises(ConfigError, match=r"\[filters\] unknown key 'gyro_noise'"):
        parse_service_config(d)
    d = _data()
    del d["airframe"]["arm_length_m"]                                 # the geometry has no default
    with pytest.raises(ConfigError, match=r"\[airframe\] missing key 'arm_length_m'"):
        parse_service_config(d)
    d = _data()
    del d["link"]["dt_max_s"], d["filters"]                           # these have their declared defaults
    cfg = parse_service_config(d)
    assert cfg.link.dt_max_s == LinkConfig().dt_max_s == 1.0 and cfg.filters == FilterConfig()
    d = _data()
    d["vehicle"] = {"mass_kg": 1.0}                                   # the service must not know it
    with pytest.raises(ConfigError, match=r"unknown section \[vehicle\]"):
        parse_service_config(d)
    d = _data()
    del d["airframe"]
    with pytest.raises(ConfigError, match=r"missing section \[airframe\]"):
        parse_service_config(d)
    d = _data()
    d["link"]["dt_min_s"] = 0.05
    d["link"]["dt_max_s"] = 0.01
    with pytest.raises(ConfigError, match="dt_min_s = 0.05: must be below dt_max_s"):
        parse_service_config(d)


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_service_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[link\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_service_config(bad)


def test_parse_connect_url():
    assert parse_connect_url("udpin:0.0.0.0:14550") == ("udpin", "0.0.0.0", 14550)
    assert parse_connect_url("udpout:127.0.0.1:14551") == ("udpout", "127.0.0.1", 14551)
    with pytest.raises(ValueError):
        parse_connect_url("udp:localhost")


def test_signing_key_file_is_optional_relative_to_the_config_and_the_option_wins(tmp_path):
    """[link] signing_key_file: absent = None (and left out of a written config: TOML has no null); a relative
    path is made absolute from the config file's folder; an empty one is a one-line error; --signing-key wins."""
    from confschema import dumps, to_dict
    from gcs_estimator.config.service import signing_key_choice

    cfg = load_service_config(SERVICE)
    assert cfg.link.signing_key_file is None
    assert "signing_key_file" not in dumps(to_dict(cfg))
    assert signing_key_choice(None, cfg) == (None, "[link] signing_key_file")
    p = tmp_path / "conf" / "service.toml"
    p.parent.mkdir()
    p.write_text(SERVICE.read_text().replace("[link]\n", '[link]\nsigning_key_file = "../keys/k.key"\n'))
    cfg = load_service_config(p)
    assert Path(cfg.link.signing_key_file) == (tmp_path / "conf" / ".." / "keys" / "k.key").absolute()
    assert 'signing_key_file = "' in dumps(to_dict(cfg))
    assert signing_key_choice(None, cfg) == (cfg.link.signing_key_file, "[link] signing_key_file")
    assert signing_key_choice("mine.key", cfg) == ("mine.key", "--signing-key")
    p.write_text(SERVICE.read_text().replace("[link]\n", '[link]\nsigning_key_file = ""\n'))
    with pytest.raises(ConfigError) as e:
        load_service_config(p)
    assert "signing_key_file" in str(e.value) and "\n" not in str(e.value)
