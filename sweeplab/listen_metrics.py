"""A listen-mode flight → its result row: the same columns as an active one (metrics.py) and a few of its own.

Per reported quantity ``k`` (listen reports ixx, iyy, izz and the mass given the airframe's max thrust;
the wind keys are NaN): ``truth_k``; ``ours_k`` = ``flown_k`` = the final estimate of listen's pipeline;
``valid_k`` its validity; ``err_ours_k`` = ``err_flown_k`` (% of the truth); ``t2_ours_k`` = ``t2_flown_k``:
vehicle seconds from the start of the first chirp until the live estimate (sampled once a second, as
listen's live_estimates.csv) is valid and within ±2 % of the truth for good (NaN: never). No law flies the
loop and no batch reference is fitted: ``paper_k``, ``ref_k`` and their errors are NaN.

Listen's own: ``truth_tau`` / ``ours_tau`` / ``valid_tau`` / ``err_ours_tau`` / ``t2_ours_tau`` (the motor
time constant; an asymmetric lag's truth is (τu + τd) / 2), ``ours_beta`` / ``truth_beta`` /
``err_ours_beta`` (the thrust scale β = m / T_max, kg/N, identified whatever the airframe gives),
``ours_hover_thrust`` (the hover thrust fraction), ``autopilot`` (the personality flown), ``imu_rate_hz``,
``t_excite_s``, ``messages_lost``.
"""
from __future__ import annotations

import math

import numpy as np

from sweeplab.listen_flight import ListenResult
from sweeplab.listen_setup import LISTEN_REPORT, ListenSetup
from sweeplab.metrics import rel_err_pct, time_to_band
from sweeplab.reference import KEYS

WHO = ("ours", "paper", "flown", "ref")


def _figures(setup: ListenSetup, res) -> dict:
    """k → (estimate, valid, truth, live column or None)."""
    tr, i = setup.truth, res.inertia_kg_m2
    out = {k: (i[j], tr["inertia_kg_m2"][j], k) for j, k in enumerate(("ixx", "iyy", "izz"))}
    out["mass"] = (res.mass_kg, tr["mass_kg"], "mass")
    out["tau"] = (res.motor_time_constant_s, tr["motor_time_constant_s"], "tau")
    out["beta"] = (res.mass_per_max_thrust_kg_per_n, tr["mass_kg"] / tr["max_thrust_per_motor_n"], None)
    return out


def listen_metrics(setup: ListenSetup, r: ListenResult) -> dict:
    figs = _figures(setup, r.result)
    t_fl = r.live["t_s"] - r.t_excite_s
    row: dict = {}
    summary: dict = {"err": [], "t2": [], "valid": []}
    for k in (*KEYS, "tau", "beta"):
        reported = k in figs
        e, tr, col = figs[k] if reported else (None, math.nan, None)
        v = float(e.value) if reported and math.isfinite(e.value) else math.nan
        err = rel_err_pct(v, tr)
        t2 = math.nan
        if col is not None and math.isfinite(v):
            t2 = time_to_band(t_fl, r.live[col], np.full(t_fl.shape, tr), 0.0)
        row[f"truth_{k}"] = tr
        row[f"valid_{k}"] = bool(e.valid) if reported else False
        if k in ("tau", "beta"):
            row.update({f"ours_{k}": v, f"err_ours_{k}": err})
            if k == "tau":
                row["t2_ours_tau"] = t2
            continue
        for who in WHO:
            mine = who in ("ours", "flown")
            row[f"{who}_{k}"] = v if mine else math.nan
            row[f"err_{who}_{k}"] = err if mine else math.nan
            if who != "ref":
                row[f"t2_{who}_{k}"] = t2 if mine else math.nan
        if k in LISTEN_REPORT:
            summary["err"].append(err)
            summary["t2"].append(t2)
            summary["valid"].append(bool(e.valid))
    worst = _worst(summary["err"])
    slowest = _worst(summary["t2"])
    row.update(err_flown=worst, err_ours=worst, err_paper=math.nan, err_ref=math.nan, t2_flown=slowest,
               t2_ours=slowest, t2_paper=math.nan, ratio_ref=math.nan,
               valid=bool(summary["valid"]) and all(summary["valid"]),
               ours_hover_thrust=float(r.result.hover_thrust_fraction.value), autopilot=setup.kind,
               imu_rate_hz=setup.imu_rate_hz, t_excite_s=r.t_excite_s, messages_lost=r.counts.get("messages_lost"))
    return row


def _worst(xs: list[float]) -> float:
    if not xs or any(not math.isfinite(x) for x in xs):
        return math.nan
    return float(max(xs))
