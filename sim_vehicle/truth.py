"""Ground-truth writer: what the vehicle really is and does. Never sent on the link.

Files in the run's log directory:
- ``truth.json``: the true parameters (vehicle, rig, sensors, scenario events and wind,
  rates, seed, file paths); rewritten at exit with the run's end state and link counters.
- ``truth.csv``: one row per control step, the TRUE state at the vehicle time ``t_s`` whose
  telemetry carries ``time_usec = round(t_s * 1e6)``, plus the mass and wind torque that act
  from ``t_s`` to the next step. Rows are buffered and written at least once per simulated
  second (a crash loses <= 1 s) and at exit.
"""

from __future__ import annotations

import json
import os
from typing import Any, Sequence

CSV_COLUMNS = (
    "t_s",
    "pos_n_m", "pos_e_m", "pos_d_m",
    "vel_n_m_s", "vel_e_m_s", "vel_d_m_s",
    "roll_rad", "pitch_rad", "yaw_rad",
    "p_rad_s", "q_rad_s", "r_rad_s",
    "f1_n", "f2_n", "f3_n", "f4_n",
    "mass_kg",
    "wind_x_n_m", "wind_y_n_m", "wind_z_n_m",
    "armed",
)
# 9 significant digits (float32 telemetry has ~7); time to the microsecond
_ROW_FMT = "%.6f," + ",".join(["%.9g"] * (len(CSV_COLUMNS) - 2)) + ",%d\n"


class TruthWriter:
    """Buffers truth rows in memory (a list of strings) and writes them in batches."""

    def __init__(self, log_dir: str) -> None:
        os.makedirs(log_dir, exist_ok=True)
        self.log_dir = log_dir
        self.json_path = os.path.join(log_dir, "truth.json")
        self.csv_path = os.path.join(log_dir, "truth.csv")
        self._csv = open(self.csv_path, "w", encoding="ascii", buffering=1 << 20)
        self._csv.write(",".join(CSV_COLUMNS) + "\n")
        self._pending: list[str] = []
        self.rows = 0

    def write_params(self, params: dict[str, Any]) -> None:
        """(Re)write truth.json atomically (a reader never sees half a file)."""
        tmp = self.json_path + ".tmp"
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(params, fh, indent=2, sort_keys=False)
            fh.write("\n")
        os.replace(tmp, self.json_path)

    def row(self, t_s: float, state: Sequence[float], euler_rpy: Sequence[float],
            mass_kg: float, wind_b_n_m: Sequence[float], armed: bool) -> None:
        """state: the 17-vector as a list; euler_rpy: (roll, pitch, yaw) of its quaternion."""
        s = state
        self._pending.append(_ROW_FMT % (
            t_s, s[0], s[1], s[2], s[3], s[4], s[5],
            euler_rpy[0], euler_rpy[1], euler_rpy[2],
            s[10], s[11], s[12], s[13], s[14], s[15], s[16],
            mass_kg, wind_b_n_m[0], wind_b_n_m[1], wind_b_n_m[2], armed))
        self.rows += 1

    def flush(self) -> None:
        if self._pending:
            self._csv.write("".join(self._pending))
            self._pending.clear()
        self._csv.flush()

    def close(self) -> None:
        if not self._csv.closed:
            self.flush()
            self._csv.close()
