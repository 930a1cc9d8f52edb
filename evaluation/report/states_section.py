"""The report's mid-fire section: sPoA at sampled states (how it changes as a fire grows), one
timeline, and the learned predictor's held-out accuracy.

Read when present, under ``<runs>/<scenario>/states/``: ``spoa_states.csv`` + ``spoa_states.json``
(``wildfire-spoa states --out <runs>/<scenario>/states``), ``timeline/timeline.png``
(``wildfire-spoa timeline --out .../states/timeline``) and ``predictor/metrics.json``
(``wildfire-spoa predictor fit --out .../states/predictor``). Writes ``spoa_by_step.csv``
and ``spoa_vs_fire.png/.pdf`` into the scenario's report folder, and copies the timeline and the
predictor's metrics (``predictor_metrics.json``) there.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from wildfire.files import atomic_write_text

from ..predictor.metrics import spearman
from .table3_format import fmt as fmt_number

STATES_FILES = (
    "spoa_by_step.csv",
    "spoa_vs_fire.png",
    "spoa_vs_fire.pdf",
    "timeline.png",
    "predictor_metrics.json",
)


def fmt(v: float | None) -> str:
    """A number as the report writes it; ``n/a`` for a missing one (null in JSON, NaN)."""
    return "n/a" if v is None or (isinstance(v, float) and np.isnan(v)) else fmt_number(v)


def by_step(table: pd.DataFrame) -> pd.DataFrame:
    """Per step: states, mean and median sPoA, share critical, mean burning and burnt trees."""
    fin = table[np.isfinite(table.spoa)]
    g = fin.groupby("t")
    return pd.DataFrame(
        {
            "states": g.size(),
            "spoa_mean": g.spoa.mean(),
            "spoa_median": g.spoa.median(),
            "critical_share": g.critical.mean(),
            "burning_mean": g.burning.mean(),
            "burnt_mean": g.burnt.mean(),
        }
    ).reset_index()


def spoa_vs_fire_figure(table: pd.DataFrame, epoa: float, path_stem: Path) -> list[Path]:
    """sPoA of each sampled state against its burning trees, coloured by step; ePoA dashed."""
    import matplotlib.pyplot as plt

    from .plots import save_figure

    fin = table[np.isfinite(table.spoa)]
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    sc = ax.scatter(fin.burning, fin.spoa, c=fin.t, s=10, cmap="viridis", alpha=0.8)
    crit = fin[fin.critical.astype(bool)]
    ax.scatter(
        crit.burning, crit.spoa, s=28, facecolors="none", edgecolors="#d62728", lw=0.8, label="critical"
    )
    if np.isfinite(epoa):
        ax.axhline(epoa, color="k", ls="--", lw=0.8, label=f"ePoA {epoa:.2f}")
    ax.set_xlabel("burning trees")
    ax.set_ylabel("sPoA")
    if (fin.spoa > 0).all():
        ax.set_yscale("log")  # a ratio of small values: a long upper tail
        ax.set_ylabel("sPoA (log scale)")
    fig.colorbar(sc, ax=ax, label="step")
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    return save_figure(fig, path_stem)


def predictor_lines(metrics: dict) -> list[str]:
    """The held-out accuracy as a markdown table (predictor against the baselines)."""
    sp, vm = metrics["spoa"], metrics["v_mmdp"]
    folds = metrics.get("folds")
    how = (
        f"cross-validated by fire in {folds} folds (Spearman per fold {fmt(metrics['spearman_fold_mean'])} "
        f"± {fmt(metrics['spearman_fold_sd'])})"
        if folds
        else "held out"
    )
    lines = [
        f"- learned predictor, {how}: {metrics['heldout_states']} states of {metrics['heldout_fires']} "
        f"initial fires never seen in training ({metrics['train_states']} training states); critical = "
        f"predicted sPoA above ePoA {fmt(metrics['epoa'])} against the Monte Carlo flags",
        f"- Spearman ceiling {fmt(metrics.get('spoa_spearman_ceiling'))}: what a predictor "
        "knowing every true sPoA would score against these Monte Carlo answers, given their noise",
    ]
    budget = metrics.get("spoa_error_budget")
    if budget:
        lines.append(
            f"- error budget: a Spearman of {fmt(budget['target_spearman'])} needs a log-sPoA error SD of "
            f"at most {fmt(budget['allowed_log_error_sd'])} on these answers; the CNN predictor's is "
            f"{fmt(budget['predictor_log_error_sd'])}"
        )
    lines += [
        "",
        "| model | sPoA MAE | Spearman | critical recall | precision | V_MMDP MAE | V_MMDP Spearman |",
        "|---|---|---|---|---|---|---|",
    ]
    names = {
        "predictor": "CNN predictor",
        "descriptor_linear": "descriptor linear",
        "mmdp_critic": "MMDP critic",
    }
    for key, label in names.items():
        s, v = sp.get(key), vm.get(key)
        if s is None and v is None:
            continue
        cells = [fmt(s[k]) if s else "-" for k in ("mae", "spearman", "recall", "precision")]
        cells += [fmt(v[k]) if v else "-" for k in ("mae", "spearman")]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    steps = metrics.get("spoa_by_step") or []
    if steps:
        by = ", ".join(
            f"{r['t']}: {fmt(r['spearman'])} / {fmt(r.get('spearman_ceiling'))} ({r['states']})"
            for r in steps
        )
        lines += ["", f"- CNN predictor's Spearman / ceiling by step of the state (held-out states): {by}"]
    return [*lines, ""]


def states_section(
    states_dir: Path, out: Path, timeline_dir: Path | None = None, predictor_dir: Path | None = None
) -> list[str]:
    """Lines for report.md from a states folder (and a timeline and predictor folder when they
    exist); figures and tables go into ``out``. Nothing when ``states_dir`` holds no results."""
    for f in STATES_FILES:
        (out / f).unlink(missing_ok=True)
    csv, js = states_dir / "spoa_states.csv", states_dir / "spoa_states.json"
    if not (csv.exists() and js.exists()):
        return []
    table = pd.read_csv(csv)
    info = json.loads(js.read_text())
    s, st = info["summary"], info["settings"]
    epoa = float(s["epoa"]) if isinstance(s["epoa"], int | float) else float("nan")
    steps = by_step(table)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "spoa_by_step.csv", steps.to_csv(index=False, float_format="%.6f"))
    spoa_vs_fire_figure(table, epoa, out / "spoa_vs_fire")
    fin = table[np.isfinite(table.spoa)]
    lines = [
        "### sPoA mid-fire",
        "",
        f"- {len(table)} states sampled from episodes of the {' and '.join(st['sources'])} teams from d0 at "
        f"steps {st['steps']}, {st['episodes']} episodes of each team from each; ePoA {fmt(epoa)} from "
        f"{s['reference']}; {s['n_critical']} critical (sPoA above ePoA, BH at FDR {s['fdr']:.0%})",
        f"- Spearman of sPoA against burning trees {fmt(spearman(fin.spoa, fin.burning))}, against the step "
        f"{fmt(spearman(fin.spoa, fin.t))} (spoa_vs_fire.png, spoa_by_step.csv)",
        "",
        "| step | states | mean sPoA | median | critical | burning | burnt |",
        "|---|---|---|---|---|---|---|",
        *[
            f"| {r.t} | {r.states} | {fmt(r.spoa_mean)} | {fmt(r.spoa_median)} | {r.critical_share:.0%} | "
            f"{r.burning_mean:.1f} | {r.burnt_mean:.1f} |"
            for r in steps.itertuples()
        ],
        "",
    ]
    if timeline_dir is not None and (timeline_dir / "timeline.png").exists():
        shutil.copyfile(timeline_dir / "timeline.png", out / "timeline.png")
        meta = json.loads((timeline_dir / "timeline.json").read_text())
        lines += [
            f"- timeline (timeline.png): one {meta['team']} episode from fire {tuple(meta['fire'])}, "
            f"sPoA every {meta['every']} steps",
            "",
        ]
    if predictor_dir is not None and (predictor_dir / "metrics.json").exists():
        metrics = (predictor_dir / "metrics.json").read_text()
        atomic_write_text(out / "predictor_metrics.json", metrics)
        lines += predictor_lines(json.loads(metrics))
    return lines
