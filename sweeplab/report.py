"""The sweep's report from DIR/results.parquet alone: tables (text + markdown) and PNG plots.

DIR/report/
    report.md        the tables below, markdown
    summary.txt      the same, plain text
    error_vs_noise.png, error_vs_lag.png, error_vs_excitation.png   final error of the flown law against
                     the axis, one panel per experiment, one series per estimator (dots: flights; line: median)
    error_by_estimator.png   per experiment, the distribution of the final error: the paper's law flying,
                     ours flying, ours passive on the paper's flights, the batch LS reference
    time_to_2pct.png         per experiment and estimator, the distribution of the time to 2 %

Table (per experiment × estimator, ok flights only): n, failed, median and 90th percentile of the final
error (%) and of the time to 2 % (s; "never" counts flights that did not settle), the batch LS reference's
median error, the median ratio error / reference error, % of flights whose estimates were all valid.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sweeplab.table import TABLE_NAME, read_rows

REPORT_DIR = "report"
AXIS_PLOTS = (("noise_scale", "error_vs_noise.png", "sensor noise × the vehicle's"),
              ("lag_s", "error_vs_lag.png", "motor time constant (s)"),
              ("excitation_scale", "error_vs_excitation.png", "excitation amplitude × the experiment's"),
              ("thrust_expo", "error_vs_thrust_expo.png", "thrust-curve expo (MOT_THST_EXPO)"),
              ("aero_scale", "error_vs_aero.png", "aerodynamic coefficients × the vehicle's"),
              ("bias_walk_scale", "error_vs_bias_walk.png", "IMU bias random walk × the vehicle's"),
              ("jitter_s", "error_vs_jitter.png", "timestamp jitter std (s)"))
OPTIONAL_AXES = ("thrust_expo", "aero_scale", "bias_walk_scale", "jitter_s")
COLUMNS = ("experiment", "estimator", "n", "failed", "err50 %", "err90 %", "t2%50 s", "t2%90 s", "never",
           "ref50 %", "ratio50", "valid %")


def _pct(xs, q) -> float:
    xs = np.asarray([x for x in xs if x is not None and math.isfinite(x)], float)
    return float(np.percentile(xs, q)) if xs.size else math.nan


def summary_rows(rows: list[dict]) -> list[dict]:
    """One row per (experiment, estimator) + 'ours (passive)' on the paper's flights."""
    out = []
    exps = sorted({r["experiment"] for r in rows})
    for e in exps:
        for est in ("paper", "ours", "ours (passive)"):
            src = "paper" if est == "ours (passive)" else est
            sel = [r for r in rows if r["experiment"] == e and r["estimator"] == src]
            if not sel:
                continue
            ok = [r for r in sel if r["status"] == "ok"]
            err_col, t2_col = ("err_ours", "t2_ours") if est == "ours (passive)" else ("err_flown", "t2_flown")
            if est == "ours (passive)" and not any(math.isfinite(r.get("err_ours", math.nan)) for r in ok):
                continue
            errs = [r.get(err_col, math.nan) for r in ok]
            t2 = [r.get(t2_col, math.nan) for r in ok]
            ratio = [r[err_col] / r["err_ref"] for r in ok
                     if math.isfinite(r.get(err_col, math.nan)) and r.get("err_ref", 0) and math.isfinite(r["err_ref"])]
            out.append({"experiment": e, "estimator": est, "n": len(ok), "failed": len(sel) - len(ok),
                        "err50 %": _pct(errs, 50), "err90 %": _pct(errs, 90), "t2%50 s": _pct(t2, 50),
                        "t2%90 s": _pct(t2, 90), "never": sum(1 for x in t2 if not math.isfinite(x)),
                        "ref50 %": _pct([r.get("err_ref") for r in ok], 50), "ratio50": _pct(ratio, 50),
                        "valid %": 100.0 * np.mean([bool(r.get("valid")) for r in ok]) if ok else math.nan})
    return out


def _cell(v) -> str:
    if isinstance(v, float):
        if not math.isfinite(v):
            return "—"
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def format_text(summary: list[dict]) -> str:
    cells = [list(COLUMNS)] + [[_cell(r[c]) for c in COLUMNS] for r in summary]
    w = [max(len(row[i]) for row in cells) for i in range(len(COLUMNS))]
    return "\n".join("  ".join(c.ljust(w[i]) if i < 2 else c.rjust(w[i]) for i, c in enumerate(row)) for row in cells)


def format_markdown(summary: list[dict]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "|".join("---" for _ in COLUMNS) + "|"]
    lines += ["| " + " | ".join(_cell(r[c]) for c in COLUMNS) + " |" for r in summary]
    return "\n".join(lines)


def failures(rows: list[dict]) -> list[str]:
    return [f"{r['run_id']} {r['experiment']} {r['estimator']} seed {r['seed']}: {r.get('reason', '')}"
            for r in rows if r.get("status") != "ok"]


def write_report(out_dir: str | Path, title: str | None = None) -> tuple[Path, str]:
    """(DIR/report, the text table) from DIR/results.parquet."""
    out = Path(out_dir)
    table = out / TABLE_NAME
    if not table.exists():
        from gcs_estimator.config.service import ConfigError
        raise ConfigError(f"--report {out}: no {TABLE_NAME} there")
    rows = read_rows(table)
    rdir = out / REPORT_DIR
    rdir.mkdir(parents=True, exist_ok=True)
    summ = summary_rows(rows)
    text = format_text(summ)
    fails = failures(rows)
    n_ok = sum(1 for r in rows if r.get("status") == "ok")
    head = f"{title or out.name}: {len(rows)} flights in the table, {n_ok} ok, {len(rows) - n_ok} failed"
    notes = ("err: final |estimate − truth| / truth of the law that flew (worst reported key); t2%: flight s "
             "from the last truth change to within ±2 % for good (never: not settled); ref: batch LS on the "
             "same flight; ratio: err / ref err; ours (passive): our identifier on the paper's flights; "
             "wind has one law (the MRAC): its paper and ours rows fly the same law")
    (rdir / "summary.txt").write_text("\n".join([head, "", text, "", notes] + (["", "failed:"] + fails if fails else []))
                                      + "\n", encoding="utf-8")
    (rdir / "report.md").write_text("\n".join([f"# {head}", "", format_markdown(summ), "", notes]
                                              + (["", "## Failed", ""] + [f"- {f}" for f in fails] if fails else []))
                                    + "\n", encoding="utf-8")
    draw_plots([r for r in rows if r.get("status") == "ok"], rdir)
    return rdir, head + "\n" + text


def draw_plots(rows: list[dict], rdir: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    exps = sorted({r["experiment"] for r in rows})
    written = []
    if not exps:
        return written
    colors = {"paper": "tab:orange", "ours": "tab:blue"}
    for axis, name, label in AXIS_PLOTS:
        if axis in OPTIONAL_AXES and not any(r.get(axis) is not None and math.isfinite(float(r[axis])) for r in rows):
            continue                 # a realism axis the sweep did not vary: no empty plot
        fig, axs = plt.subplots(1, len(exps), figsize=(3.2 * len(exps), 3.0), squeeze=False)
        for ax, e in zip(axs[0], exps):
            for est, col in colors.items():
                sel = [r for r in rows if r["experiment"] == e and r["estimator"] == est
                       and r.get(axis) is not None and math.isfinite(r.get("err_flown", math.nan))]
                if not sel:
                    continue
                x = np.array([float(r[axis]) for r in sel])
                y = np.array([r["err_flown"] for r in sel])
                ax.scatter(x, np.maximum(y, 1e-4), s=8, alpha=0.5, color=col, label=est)
                ux = np.unique(x)
                ax.plot(ux, [max(np.median(y[x == u]), 1e-4) for u in ux], color=col)
            ax.set_yscale("log")
            ax.set_title(e, fontsize=9)
            ax.set_xlabel(label, fontsize=8)
        axs[0][0].set_ylabel("final error (%)")
        axs[0][0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(rdir / name, dpi=90)
        plt.close(fig)
        written.append(rdir / name)
    written.append(_boxes(plt, rows, exps, rdir / "error_by_estimator.png", "final error (%)", error=True))
    written.append(_boxes(plt, rows, exps, rdir / "time_to_2pct.png", "time to 2 % (s)", error=False))
    return written


def _boxes(plt, rows, exps, path: Path, ylabel: str, error: bool) -> Path:
    groups = ([("paper", "paper", "err_flown"), ("ours", "ours", "err_flown"), ("ours passive", "paper", "err_ours"),
               ("batch LS", None, "err_ref")] if error else
              [("paper", "paper", "t2_flown"), ("ours", "ours", "t2_flown"), ("ours passive", "paper", "t2_ours")])
    fig, axs = plt.subplots(1, len(exps), figsize=(3.4 * len(exps), 3.2), squeeze=False)
    for ax, e in zip(axs[0], exps):
        data, labels = [], []
        for label, est, col in groups:
            ys = [r.get(col, math.nan) for r in rows if r["experiment"] == e and (est is None or r["estimator"] == est)]
            ys = [y for y in ys if y is not None and math.isfinite(y)]
            if ys:
                data.append(np.maximum(ys, 1e-4) if error else ys)
                labels.append(label)
        if data:
            ax.boxplot(data, tick_labels=labels)
            if error:
                ax.set_yscale("log")
        ax.set_title(e, fontsize=9)
        ax.tick_params(axis="x", labelsize=7, rotation=30)
    axs[0][0].set_ylabel(ylabel)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
