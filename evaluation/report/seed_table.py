"""One Table 3 row per MG seed: each seed's joint policy (the equilibrium its training found, as far
as its Nash gap says) against the same optimum, and the worst and the best of them: the price of
anarchy and the price of stability among the equilibria found."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from wildfire.files import atomic_write_text

from ..montecarlo.store import EvalData, load_evaluation
from ..poa.metrics import TABLE3_COLUMNS, compute_poa
from ..trust.summary import read_nashgap
from .table3_format import fmt

NASH_COLUMNS = ["nashconv", "nashconv_ci_high", "nash_gap_max_agent"]
SEED_COLUMNS = ["scenario", "mg_run", *TABLE3_COLUMNS[1:], *NASH_COLUMNS, "n_beaten"]
SEED_VALUE_COLUMNS = ["mg_run", "x", "y", "v_mg", "se_mg", "v_mmdp", "spoa"]  # per seed and fire


def seed_rows(
    scenario: str, mg_evals: list[Path], optimum: EvalData, n_beaten: float, **poa_options
) -> tuple[list[dict], pd.DataFrame]:
    """A Table 3 row (``SEED_COLUMNS``) per MG evaluation in ``mg_evals`` against ``optimum`` (the
    report's MMDP side or best of references), with that run's own Nash gap and the optimum's
    beaten count, and the per-fire values of every seed (``SEED_VALUE_COLUMNS``: what Fig. 8
    re-pairs); ``poa_options`` as ``compute_poa``'s (CI, replicates, level, seed, grid)."""
    rows, values = [], []
    for ev in mg_evals:
        mg, run = load_evaluation(ev), str(Path(ev).parent)
        res = compute_poa(mg.returns, optimum.returns, mg.centers, scenario=scenario, **poa_options)
        nash, _ = read_nashgap([Path(ev).parent])
        rows.append({**res.summary, "mg_run": run, **nash, "n_beaten": n_beaten})
        values.append(res.table.assign(mg_run=run)[SEED_VALUE_COLUMNS])
    return rows, pd.concat(values, ignore_index=True)


def equilibria_lines(rows: list[dict]) -> list[str]:
    """report.md's line on the worst and the best MG seed by ePoA, each with its Nash gap (none
    for a single seed: its ePoA is the scenario's)."""
    if len(rows) < 2:
        return []

    def one(r: dict) -> str:
        gap = (
            f"NashConv {fmt(r['nashconv'])} (CI high {fmt(r['nashconv_ci_high'])})"
            if not np.isnan(r["nashconv"])
            else "no Nash gap measured"
        )
        return (
            f"{r['mg_run']}: ePoA {fmt(r['epoa'])} [{fmt(r['epoa_ci_low'])}, {fmt(r['epoa_ci_high'])}], "
            f"the authors' {fmt(r['authors_epoa'])}, {gap}"
        )

    worst = max(rows, key=lambda r: r["epoa"])
    best = min(rows, key=lambda r: r["epoa"])
    return [
        f"- equilibria found ({len(rows)} MG seeds, each against the same optimum; table3_seeds.csv): "
        f"the worst, {one(worst)}; the best, {one(best)}. Their ePoA are the price of anarchy and of "
        "stability among the joint policies found, each an equilibrium only as far as its Nash gap allows"
    ]


def write_seed_table(path: Path, rows: list[dict] | pd.DataFrame, columns: list[str] = SEED_COLUMNS) -> None:
    """Rows as ``columns``, written to ``path`` (CSV)."""
    table = pd.DataFrame(rows).reindex(columns=columns)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, table.to_csv(index=False, float_format="%.6f"))
