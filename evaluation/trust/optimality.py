"""Optimality gap of the MMDP side: per initial state, every cooperative reference against it.

sPoA divides by V_MMDP(s) as if the MMDP policy were optimal; a cooperative policy that does
better at s shows it is not. Per state s and reference r (``OPTIMALITY_COLUMNS``):

- ``diff = V_r(s) - V_MMDP(s)`` (> 0: the reference does better);
- ``ci_low, ci_high = diff -+ z sqrt(se_r^2 + se_MMDP^2)``: independent samples, normal
  approximation, ``se = std(ddof=1) / sqrt(M)`` of the stored per-episode returns, z the normal
  quantile of the report's level (1.960 at 0.95). Evaluations run with the same seed share
  random streams (common random numbers), which typically makes this CI conservative;
- ``p_beaten``: the one-sided p-value of H0: ``diff <= 0``, ``1 - Phi(diff / se_diff)``;
- ``beaten``: the reference is significantly better than the MMDP side, the false discovery rate
  over the states held at ``evaluation.poa.metrics.FDR`` (Benjamini-Hochberg on ``p_beaten``, per reference), as for
  the critical states: a 95% test at each of 169 fires would flag about 4 by chance;
- ``beaten_uncorrected``: the per-state test alone (the CI lies above 0).

References (``collect_references``): the scripted ``greedy`` firefighter
(``<runs>/<scenario>/baselines/greedy/eval``, evaluated when missing with the MMDP evaluation's
states, episodes and seed), every seed of every cooperative variant run ``mmdp-*`` (the central
joint-action learner ``mmdp-central-*``, ``mmdp-supersuit``, ...), and MMDP seeds left out of the
MMDP side (``--single``; a best-of-seeds side already holds every seed).
"""

from __future__ import annotations

from pathlib import Path
from statistics import NormalDist

import numpy as np
import pandas as pd

from agents.run_folder import EVAL_DIR, seed_folders
from wildfire import GameConfig
from wildfire.files import is_part

from ..montecarlo.folder_names import EVAL_FILE
from ..montecarlo.store import EvalData, baseline_eval_folder, game_key, load_evaluation, run_evaluation
from ..poa.intervals import standard_error
from ..poa.metrics import benjamini_hochberg

OPTIMALITY_COLUMNS = [
    "x",
    "y",
    "v_mmdp",
    "reference",
    "v_reference",
    "diff",
    "ci_low",
    "ci_high",
    "p_beaten",
    "beaten",
    "beaten_uncorrected",
]
GREEDY = "greedy"


def mean_se(returns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-state mean and standard error (ddof = 1; 0 with a single episode) of returns (S, M)."""
    r = np.asarray(returns, dtype=np.float64)
    return r.mean(axis=1), standard_error(r)


def one_sided_p(diff: np.ndarray, se: np.ndarray) -> np.ndarray:
    """``1 - Phi(diff / se)``, the p-value of H0: the true difference is at most 0; with ``se = 0``
    the difference is exact: 0 when it is positive, else 1."""
    diff, se = np.asarray(diff, np.float64), np.asarray(se, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        zs = np.where(se > 0, diff / np.where(se > 0, se, 1.0), np.where(diff > 0, np.inf, -np.inf))
    return np.array([1.0 - NormalDist().cdf(float(v)) if np.isfinite(v) else float(v < 0) for v in zs])


def beaten_flags(diff: np.ndarray, se: np.ndarray, ci_low: np.ndarray) -> dict[str, np.ndarray]:
    """One reference's ``p_beaten``, ``beaten`` (Benjamini-Hochberg across the states) and
    ``beaten_uncorrected`` (the state's CI above 0) from its differences to the MMDP side."""
    p = one_sided_p(diff, se)
    return {"p_beaten": p, "beaten": benjamini_hochberg(p), "beaten_uncorrected": np.asarray(ci_low) > 0}


def optimality_table(
    centers: np.ndarray, mmdp_returns: np.ndarray, references: dict[str, np.ndarray], level: float = 0.95
) -> pd.DataFrame:
    """``OPTIMALITY_COLUMNS``, one row per state and reference (references in the given order)."""
    if not 0 < level < 1:
        raise ValueError(f"level = {level!r} is invalid: in (0, 1)")
    z = NormalDist().inv_cdf(1 - (1 - level) / 2)
    v_mm, se_mm = mean_se(mmdp_returns)
    centers = np.asarray(centers)
    parts = []
    for name, ret in references.items():
        if np.asarray(ret).shape[0] != len(centers):
            raise ValueError(f"reference {name}: {np.asarray(ret).shape[0]} states, expected {len(centers)}")
        v_r, se_r = mean_se(ret)
        diff = v_r - v_mm
        se = np.sqrt(se_r**2 + se_mm**2)
        half = z * se
        parts.append(
            pd.DataFrame(
                {
                    "x": centers[:, 0].astype(int),
                    "y": centers[:, 1].astype(int),
                    "v_mmdp": v_mm,
                    "reference": name,
                    "v_reference": v_r,
                    "diff": diff,
                    "ci_low": diff - half,
                    "ci_high": diff + half,
                    **beaten_flags(diff, se, diff - half),
                }
            )
        )
    if not parts:
        return pd.DataFrame(columns=OPTIMALITY_COLUMNS)
    return pd.concat(parts, ignore_index=True)[OPTIMALITY_COLUMNS]


def corrected_flags(table: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """An optimality table's ``p_beaten``, ``beaten`` (Benjamini-Hochberg per reference) and
    ``beaten_uncorrected`` recomputed from its ``diff`` and CI alone (se = CI width / 2z), as
    ``optimality_table`` makes them: for tables kept from before these columns existed."""
    z = NormalDist().inv_cdf(1 - (1 - level) / 2)
    parts = []
    for _, ref in table.groupby("reference", sort=False):  # BH per reference, as optimality_table
        se = (ref.ci_high - ref.ci_low).to_numpy() / (2 * z)
        parts.append(ref.assign(**beaten_flags(ref["diff"].to_numpy(), se, ref.ci_low.to_numpy())))
    return pd.concat(parts).loc[table.index, OPTIMALITY_COLUMNS]


def per_state_gap(table: pd.DataFrame) -> pd.DataFrame:
    """Per state: ``gap`` = max over references of diff, ``beaten`` = beaten by any reference."""
    g = table.groupby(["x", "y"], sort=False).agg(gap=("diff", "max"), beaten=("beaten", "any"))
    return g.reset_index()


def beaten_summary(table: pd.DataFrame) -> tuple[int, str]:
    """States beaten by some reference, and ``"name:count;..."`` for each reference that beats any."""
    if table.empty:
        return 0, ""
    n = int(per_state_gap(table).beaten.sum())
    counts = table.groupby("reference", sort=False).beaten.sum()
    return n, ";".join(f"{k}:{int(v)}" for k, v in counts.items() if v > 0)


def _seed_evals(base: Path) -> list[tuple[str, Path]]:
    return [(d.name, d / EVAL_DIR) for _, d in seed_folders(base) if (d / EVAL_DIR / EVAL_FILE).exists()]


def evaluate_greedy(folder: Path, mm: EvalData, workers: int = 1) -> Path:
    """The greedy firefighter evaluated like the MMDP side (its states, episodes, seed, batch size),
    as ``evaluate --policy greedy --scenario <scenario>`` would (same meta, so either resumes the other)."""
    from ..montecarlo.policies import build_policy

    meta = mm.meta
    cfg = mm.config.replace(setting=GameConfig.setting)  # load_scenario's default, as the CLI has it
    info = {"type": "baseline", "name": GREEDY, "setting": "baseline"}
    return run_evaluation(
        build_policy(GREEDY, cfg),
        cfg,
        folder,
        int(meta["episodes"]),
        seed=int(meta["seed"]),
        policy_info=info,
        batch_size=int(meta["batch_size"]),
        deterministic=bool(meta["deterministic"]),
        centers=[tuple(c) for c in meta["states"]],
        workers=workers,
    )


def collect_references(
    runs: Path,
    scenario: str,
    mm: EvalData,
    left_out: list[Path],
    evaluate: bool = True,
    workers: int = 1,
) -> tuple[dict[str, EvalData], list[str]]:
    """The cooperative references of ``scenario`` comparable with the MMDP side ``mm`` (same game
    dynamics and states), by name; and notes on those skipped. ``left_out``: MMDP seed evaluations
    not in the side. ``evaluate``: evaluate the greedy reference when it is missing."""
    notes: list[str] = []
    found: list[tuple[str, Path]] = []
    greedy = baseline_eval_folder(runs, scenario, GREEDY)
    if (greedy / EVAL_FILE).exists():
        try:
            load_evaluation(greedy)
        except ValueError:  # unfinished: resume it with the MMDP side's settings if they agree
            if evaluate:
                try:
                    evaluate_greedy(greedy, mm, workers)
                except ValueError as e:
                    notes.append(f"greedy reference skipped: {e}")
        found.append((GREEDY, greedy))
    elif evaluate and not (greedy.exists() and any(not is_part(f) for f in greedy.iterdir())):
        evaluate_greedy(greedy, mm, workers)
        found.append((GREEDY, greedy))
    elif greedy.exists():
        notes.append(f"greedy reference skipped: {greedy} is not an evaluation folder")
    sc_dir = runs / scenario
    for d in sorted(sc_dir.iterdir()) if sc_dir.is_dir() else []:
        if d.is_dir() and d.name.startswith("mmdp-"):
            found += [(f"{d.name}/{name}", p) for name, p in _seed_evals(d)]
    found += [(f"mmdp/{p.parent.name}", p) for p in left_out]
    refs: dict[str, EvalData] = {}
    key = game_key(mm.meta["game"], ignore=("name", "altruism_weight"))
    for name, p in found:
        try:
            ev = load_evaluation(p)
        except (ValueError, FileNotFoundError) as e:
            notes.append(f"{name} skipped: {e}")
            continue
        if game_key(ev.meta["game"], ignore=("name", "altruism_weight")) != key:
            notes.append(f"{name} skipped: {p} evaluates another game")
        elif not np.array_equal(ev.centers, mm.centers):
            notes.append(f"{name} skipped: {p} was evaluated on other states")
        elif ev.meta.get("gamma") != mm.meta.get("gamma"):
            notes.append(f"{name} skipped: {p} has another gamma")
        else:
            refs[name] = ev
    return refs, notes
