"""The realistic vehicles (configs/vehicles/px4_450.toml, ardupilot_250.toml: every realism effect on) flown by
an autopilot personality, for the listen tests and bench/bench_listen.py.

The shipped vehicle files have no ``[autopilot]`` section (the ground station commands their motors in the
active experiments); :func:`personality_config` writes a copy with one, whose parameters match the vehicle's
actuator (the autopilot's thrust model and hover thrust), next to the airframe file a user of that vehicle
would write (configs/airframes/: geometry, thrust curve, max thrust and the voltage it was measured at).

    path = personality_config("px4_450", tmp_path)       # sim-vehicle --config path ...
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from simlab.processes import REPO_ROOT


@dataclass(frozen=True)
class Realistic:
    vehicle: str            # the shipped vehicle file
    airframe: str           # what its owner knows of it (configs/airframes/)
    kind: str               # the autopilot personality
    imu_hz: str             # the rate listen asks for (the personality's loop rate)
    params: dict            # [autopilot.params]


REALISTIC = {
    # PX4: THR_MDL_FAC = 0.81 is the best f of rel_thrust = f x² + (1 − f) x for the actuator's curve
    # [0.00826, 0.1653, 0.8264]; MPC_THR_HOVER = m g / (4 T_max) = 1.5 · 9.80665 / (4 · 7.0664) at full voltage
    "px4_450": Realistic("configs/vehicles/px4_450.toml", "configs/airframes/sim-px4-450.toml", "px4", "250",
                         {"MPC_THR_HOVER": 0.52, "THR_MDL_FAC": 0.81}),
    # ArduCopter: MOT_THST_EXPO = 0.65 the actuator's own curve (0, 0.35, 0.65), MOT_SPIN_ARM = MOT_SPIN_MIN =
    # the ESC's idle 0.1, MOT_SPIN_MAX = 1 (the curve's x = 1); MOT_THST_HOVER its model's thrust at the hover
    # command (m g / (4 T_max) = 0.155 of the actuator's curve: x = 0.31)
    "ardupilot_250": Realistic("configs/vehicles/ardupilot_250.toml", "configs/airframes/sim-ardupilot-250.toml",
                               "ardupilot", "400",
                               {"MOT_THST_EXPO": 0.65, "MOT_SPIN_ARM": 0.1, "MOT_SPIN_MIN": 0.1,
                                "MOT_SPIN_MAX": 1.0, "MOT_THST_HOVER": 0.13}),
}


def personality_config(name: str, out_dir: Path) -> Path:
    """A copy of the realistic vehicle ``name`` with ``[autopilot] kind`` and its parameters; returns its path."""
    r = REALISTIC[name]
    text = (REPO_ROOT / r.vehicle).read_text(encoding="utf-8")
    lines = ["", "[autopilot]", f'kind = "{r.kind}"', "", "[autopilot.params]"]
    lines += [f"{k} = {v!r}" for k, v in r.params.items()]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}_{r.kind}.toml"
    path.write_text(text + "\n".join(lines) + "\n", encoding="utf-8")
    return path
