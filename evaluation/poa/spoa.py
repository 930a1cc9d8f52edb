"""``wildfire-spoa spoa --mg <eval folder> --mmdp <eval folder> --out <folder>``: sPoA, ePoA, Table 3.

Writes ``spoa.csv`` (``x, y, spoa, ci_low, ci_high, v_mg, v_mmdp, se_mg, se_mmdp, dpoa, below_one,
infinite, critical, critical_uncorrected, p_critical, spos, v_mg_best``), ``table3.csv`` (one row,
columns ``metrics.TABLE3_COLUMNS``: ``scenario, epoa, ...,
epoa_ratio_of_means, ..., dpoa_mean, dpoa_std, dpoa_max, ..., authors_epoa, ..., authors_grid_cells``),
``spoa.json`` (the same plus the sources) and ``spoa_heatmap.png/.pdf``. Conventions: ``evaluation.poa.metrics``.
With ``--control`` (the evaluation of a w = 1 separate-network team, ``evaluation.poa.decomposition``)
both files gain the price of self-interest and of learning apart, and ``decomposition_heatmap``
maps them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wildfire.checks import MAX_BOOTSTRAP, check_int, seed_arg
from wildfire.files import atomic_write_text, check_writable

from ..montecarlo.store import EvalData, game_key, load_evaluation
from ..report.figure_names import DECOMPOSITION_HEATMAP, SPOA_CSV, SPOA_HEATMAP, SPOA_JSON, TABLE3_CSV
from .decomposition import Decomposition, decompose
from .metrics import (
    CI_METHODS,
    SIGNS,
    TABLE3_COLUMNS,
    PoAResult,
    compute_poa,
    resolve_sign,
    walled_grid_cells,
)
from .pairing import W_FREE


def check_pair(mg: EvalData, mmdp: EvalData, ignore: tuple[str, ...] = ()) -> None:
    """Raise if the two evaluations cannot be compared (other games or states, a swapped pair);
    ``ignore``: game fields allowed to differ (``evaluation.montecarlo.store.game_key``)."""
    if game_key(mg.meta["game"], ignore) != game_key(mmdp.meta["game"], ignore):
        raise ValueError(
            f"--mg ({mg.scenario}, {mg.folder}) and --mmdp ({mmdp.scenario}, {mmdp.folder}) evaluate different games"
        )
    mg_setting = mg.meta["policy"].get("setting")
    if mg_setting == "mmdp":
        raise ValueError(f"--mg {mg.folder} holds an MMDP-trained policy: did you swap --mg and --mmdp?")
    if mg_setting not in ("mg", None):  # None: a policy object of the Python API, no record to check
        raise ValueError(
            f"--mg {mg.folder} is an evaluation of {mg.meta['policy'].get('name')!r} (setting {mg_setting!r}): "
            "the equilibrium side of sPoA must be an MG-setting run's evaluation"
        )
    if mmdp.meta["policy"].get("setting") == "mg":
        raise ValueError(f"--mmdp {mmdp.folder} holds an MG-trained policy: did you swap --mg and --mmdp?")
    _same_states_and_gamma(mg, "--mg", mmdp, "--mmdp")


def _same_states_and_gamma(a: EvalData, a_flag: str, b: EvalData, b_flag: str) -> None:
    """Raise unless evaluations ``a`` and ``b`` (named by their flags) share states and discount."""
    if not np.array_equal(a.centers, b.centers):
        raise ValueError(f"{a_flag} {a.folder} and {b_flag} {b.folder} were evaluated on different states")
    if a.meta["gamma"] != b.meta["gamma"]:
        raise ValueError(f"gamma differs: {a_flag} {a.meta['gamma']} vs {b_flag} {b.meta['gamma']}")


def check_control(ctrl: EvalData, mg: EvalData, mmdp: EvalData) -> None:
    """Raise unless ``ctrl`` is a separate-network MG run on the team reward (w = 1) of the game
    that ``mg`` and ``mmdp`` play, evaluated on the same states."""
    if game_key(ctrl.meta["game"], W_FREE) != game_key(mmdp.meta["game"], W_FREE):
        raise ValueError(f"--control ({ctrl.scenario}, {ctrl.folder}) evaluates another game than --mmdp")
    pol = ctrl.meta["policy"]  # a policy object of the Python API has no setting or kind to check
    if pol.get("setting") not in ("mg", None) or pol.get("kind") not in ("separate", None):
        raise ValueError(
            f"--control {ctrl.folder} is invalid: the evaluation of a separate-network MG run "
            f"(setting {pol.get('setting')!r}, kind {pol.get('kind')!r})"
        )
    w = ctrl.meta["game"].get("altruism_weight")
    if w != 1.0:
        raise ValueError(
            f"--control {ctrl.folder}: altruism_weight = {w!r} is invalid: 1.0 (the team reward)"
        )
    _same_states_and_gamma(ctrl, "--control", mg, "--mg")


def json_safe(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python numbers and non-finite floats spelled for strict JSON:
    NaN (a statistic with too few episodes) as null, infinities (sPoA with a zero optimum) as the
    strings ``"inf"`` / ``"-inf"``."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    return obj


def write_spoa(
    mg: EvalData,
    mmdp: EvalData,
    out: Path,
    res: PoAResult,
    plots: bool = True,
    split: tuple[EvalData, Decomposition] | None = None,
    optimality: pd.DataFrame | None = None,
    blocks: dict[str, str] | None = None,
) -> list[Path]:
    """Write spoa.csv, table3.csv, spoa.json and the heatmap figure into ``out``; with ``split``
    (the control's evaluation and the decomposition) their columns and figure too; with
    ``optimality`` (per state ``x, y, gap, beaten``: ``trust.optimality.per_state_gap``) the MMDP
    side's optimality gap beside each sPoA, as ``opt_gap`` and ``opt_beaten``; ``blocks``
    (``mg_block``, ``mmdp_block``: how each side was trained) as table3.csv's last columns."""
    out.mkdir(parents=True, exist_ok=True)
    table, summary = res.table, dict(res.summary)
    if optimality is not None:
        gap = optimality.rename(columns={"gap": "opt_gap", "beaten": "opt_beaten"})
        table = table.merge(
            gap[["x", "y", "opt_gap", "opt_beaten"]], on=["x", "y"], how="left", validate="1:1"
        )
    t3 = pd.DataFrame([summary])[TABLE3_COLUMNS]
    if split is not None:
        table = pd.concat([table, split[1].table], axis=1)
        summary |= split[1].summary
        t3 = pd.concat([t3, pd.DataFrame([split[1].summary])], axis=1)
    t3 = t3.assign(**(blocks or {}))
    atomic_write_text(out / SPOA_CSV, table.to_csv(index=False, float_format="%.6f"))
    atomic_write_text(out / TABLE3_CSV, t3.to_csv(index=False, float_format="%.6f"))
    info = {
        "summary": summary,
        "mg": {"folder": str(mg.folder), "policy": mg.meta["policy"], "sources": mg.meta.get("sources")},
        "mmdp": {
            "folder": str(mmdp.folder),
            "policy": mmdp.meta["policy"],
            "sources": mmdp.meta.get("sources"),
        },
        "critical_states": [[int(r.x), int(r.y)] for r in res.table[res.table.critical].itertuples()],
        "below_one_states": [[int(r.x), int(r.y)] for r in res.table[res.table.below_one].itertuples()],
    }
    if split is not None:
        c = split[0]
        info["control"] = {
            "folder": str(c.folder),
            "policy": c.meta["policy"],
            "sources": c.meta.get("sources"),
        }
    atomic_write_text(out / SPOA_JSON, json.dumps(json_safe(info), indent=2, allow_nan=False))
    files = [out / SPOA_CSV, out / TABLE3_CSV, out / SPOA_JSON]
    if plots:
        from ..report.plots import decomposition_figure, spoa_figure

        files += spoa_figure(mg.config, res.table, out / SPOA_HEATMAP, title=mg.scenario)
        if split is not None:
            files += decomposition_figure(mg.config, table, out / DECOMPOSITION_HEATMAP, title=mg.scenario)
    return files


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="wildfire-spoa spoa", description=__doc__.split("\n")[0])
    ap.add_argument("--mg", required=True, help="evaluation folder of the MG (equilibrium) policy")
    ap.add_argument("--mmdp", required=True, help="evaluation folder of the MMDP (optimal) policy")
    ap.add_argument(
        "--control",
        help="evaluation folder of a w = 1 separate-network MG run (the control): adds the price of "
        "self-interest and of learning apart",
    )
    ap.add_argument("--out", required=True)
    ap.add_argument("--ci", choices=CI_METHODS, default="bootstrap")
    ap.add_argument("--bootstrap", type=int, default=1000, help="bootstrap replicates (default 1000)")
    ap.add_argument("--level", type=float, default=0.95)
    ap.add_argument("--seed", type=seed_arg, default=0, help="bootstrap seed")
    ap.add_argument("--sign", choices=SIGNS, default="auto")
    ap.add_argument("--no-plots", action="store_true")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        check_int("--bootstrap", args.bootstrap, 1, MAX_BOOTSTRAP)
        if not 0 < args.level < 1:
            raise ValueError(f"--level = {args.level} is invalid: in (0, 1)")
        mg, mmdp = load_evaluation(args.mg), load_evaluation(args.mmdp)
        check_pair(mg, mmdp)
        ctrl = load_evaluation(args.control) if args.control else None
        sides = [mg.returns, mmdp.returns]
        if ctrl is not None:
            check_control(ctrl, mg, mmdp)
            sides.append(ctrl.returns)
        sign = resolve_sign(args.sign, *sides, flag="--sign")
        check_writable(args.out, "--out", create=False)  # made by write_spoa
        options = {
            "ci": args.ci,
            "n_boot": args.bootstrap,
            "level": args.level,
            "seed": args.seed,
            "grid_cells": walled_grid_cells(mg.config.n),
        }
        res = compute_poa(mg.returns, mmdp.returns, mg.centers, scenario=mg.scenario, sign=sign, **options)
        split = None
        if ctrl is not None:
            split = (ctrl, decompose(mg.returns, ctrl.returns, mmdp.returns, mg.centers, sign, **options))
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    write_spoa(mg, mmdp, Path(args.out), res, plots=not args.no_plots, split=split)
    s = res.summary
    print(
        f"{s['scenario']}: ePoA {s['epoa']:.4f} [{s['epoa_ci_low']:.4f}, {s['epoa_ci_high']:.4f}], "
        f"ratio of means {s['epoa_ratio_of_means']:.4f}, dPoA mean {s['dpoa_mean']:.4f} std {s['dpoa_std']:.4f} "
        f"max {s['dpoa_max']:.4f}; {s['n_critical']} critical (BH, FDR 5%; {s['n_critical_uncorrected']} "
        f"uncorrected), {s['n_below_one']} below 1 -> {args.out}"
    )
    if split is not None:
        d = split[1].summary
        print(
            f"  price of self-interest {d['p_self_interest']:.4f} [{d['p_self_interest_ci_low']:.4f}, "
            f"{d['p_self_interest_ci_high']:.4f}], of learning apart {d['p_learning_apart']:.4f} "
            f"[{d['p_learning_apart_ci_low']:.4f}, {d['p_learning_apart_ci_high']:.4f}] (means over S0; "
            f"ratios of means {d['p_self_interest_ratio_of_means']:.4f} and {d['p_learning_apart_ratio_of_means']:.4f})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
