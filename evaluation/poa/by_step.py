"""``wildfire-spoa epoa-by-step --mmdp EVAL --mg EVAL [EVAL ...] --out FILE.csv``: ePoA of one
MG run at several training steps, each against the same MMDP evaluation, in both conventions.

It says how far the price of anarchy still moves as the MG team trains, so a training budget can
be chosen from evaluations, not from the training curves' exploring episodes. Each ``--mg`` is the
evaluation of a policy folder: a run's own (its steps from ``summary.json``) or a checkpoint's
exported by ``wildfire-spoa export`` (from ``checkpoint.json``). One row per evaluation, by step:
``BY_STEP_COLUMNS``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from agents.checkpoint_export import CHECKPOINT_RECORD
from agents.run_folder import SUMMARY
from wildfire.files import atomic_write_text, check_writable, read_json

from ..montecarlo.store import EvalData, load_evaluation
from .metrics import compute_poa, resolve_sign, walled_grid_cells
from .spoa import check_pair

SUMMARY_COLUMNS = (  # taken from each step's Table 3 row
    "epoa",
    "epoa_ci_low",
    "epoa_ci_high",
    "authors_epoa",
    "epoa_ratio_of_means",
    "ratio_ci_low",
    "ratio_ci_high",
    "dpoa_max",
    "n_critical",
)
BY_STEP_COLUMNS = ("mg_eval", "policy", "agent_steps", "v_mg", "v_mmdp", *SUMMARY_COLUMNS)


def policy_agent_steps(ev: EvalData) -> int:
    """The agent-steps the evaluated policy was trained for: its ``checkpoint.json`` where it was
    exported from a checkpoint, else its run's ``summary.json``."""
    folder = Path(ev.meta["policy"]["path"])
    for name in (CHECKPOINT_RECORD, SUMMARY):
        if (folder / name).is_file():
            return int(read_json(folder / name)["agent_steps"])
    raise FileNotFoundError(
        f"{ev.folder}: its policy {folder} records no agent-steps (no {CHECKPOINT_RECORD} or {SUMMARY})"
    )


def epoa_by_step(mg: list[EvalData], mmdp: EvalData, n_boot: int = 1000, seed: int = 0) -> pd.DataFrame:
    """One row per MG evaluation (``BY_STEP_COLUMNS``), sorted by agent-steps; the sign of the
    returns and the bootstrap are as ``wildfire-spoa spoa`` gives them for each pair."""
    rows = []
    v_mmdp = float(mmdp.returns.mean(axis=1).mean())
    for ev in mg:
        check_pair(ev, mmdp)
        sign = resolve_sign("auto", ev.returns, mmdp.returns, flag="--mg")
        res = compute_poa(
            ev.returns,
            mmdp.returns,
            ev.centers,
            scenario=ev.scenario,
            sign=sign,
            n_boot=n_boot,
            seed=seed,
            grid_cells=walled_grid_cells(ev.config.n),
        )
        rows.append(
            {
                "mg_eval": str(ev.folder),
                "policy": ev.meta["policy"]["name"],
                "agent_steps": policy_agent_steps(ev),
                "v_mg": float(ev.returns.mean(axis=1).mean()),
                "v_mmdp": v_mmdp,
                **{k: res.summary[k] for k in SUMMARY_COLUMNS},
            }
        )
    return pd.DataFrame(rows, columns=list(BY_STEP_COLUMNS)).sort_values("agent_steps", kind="stable")


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status."""
    ap = argparse.ArgumentParser(prog="wildfire-spoa epoa-by-step", description=__doc__.split("\n\n")[0])
    ap.add_argument("--mmdp", type=Path, required=True, help="evaluation folder of the MMDP policy")
    ap.add_argument("--mg", type=Path, nargs="+", required=True, help="evaluation folders of the MG policies")
    ap.add_argument("--out", type=Path, required=True, help="CSV file to write")
    ap.add_argument("--bootstrap", type=int, default=1000, help="bootstrap replicates")
    args = ap.parse_args(argv)
    try:
        check_writable(args.out.parent, "--out", create=False)
        mmdp = load_evaluation(args.mmdp)
        table = epoa_by_step([load_evaluation(f) for f in args.mg], mmdp, n_boot=args.bootstrap)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, table.to_csv(index=False, float_format="%.6f"))
    print(table[["agent_steps", "v_mg", "epoa", "authors_epoa"]].to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
