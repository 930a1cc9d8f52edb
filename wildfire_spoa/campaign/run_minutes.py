"""The minutes a run cost: its training (from its TensorBoard events), its evaluation (from
``eval.json``) and its Nash gap (its candidates' training and its evaluations), read from the run
folder; ``keep_run`` writes them into a kept run's manifest, since the kept folder has neither
TensorBoard logs nor the Nash gap's candidates to read them from again."""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

import numpy as np

from agents.run_folder import TENSORBOARD
from evaluation.trust import nashgap

SESSION_GAP_S = 600  # TensorBoard events further apart than this belong to different sessions
NASHGAP_FIELDS = ("nashgap_train_minutes", "nashgap_eval_minutes", "nashgap_workers")


def training_minutes(run: Path) -> float | None:
    """Wall minutes a run trained, summed over its sessions: the gaps between consecutive TensorBoard
    events (every rollout logs one), leaving out gaps over ``SESSION_GAP_S`` (a stopped job)."""
    from tbparse import SummaryReader

    tb = run / TENSORBOARD
    if not tb.is_dir():
        return None
    df = SummaryReader(str(tb), extra_columns={"wall_time"}).scalars
    if df.empty:
        return None
    t = np.sort(df.wall_time.to_numpy(dtype=float))
    gaps = np.diff(t)
    return float(gaps[gaps <= SESSION_GAP_S].sum() / 60)


def evaluation_minutes(eval_meta: dict) -> float | None:
    """Wall minutes from an evaluation's start to its end (``eval.json``; a resumed one counts the pause)."""
    try:
        a = datetime.fromisoformat(eval_meta["started"])
        b = datetime.fromisoformat(eval_meta["finished"])
    except (KeyError, TypeError, ValueError):
        return None
    return (b - a).total_seconds() / 60


def nashgap_minutes(run: Path) -> dict[str, float | int | None]:
    """A run record's Nash-gap fields: wall minutes of its best responses' training summed over
    agents (one core each), of its before/after evaluations summed, and their workers; None each
    when no Nash gap was measured, or when its candidates' folders are gone (a kept run's)."""
    gap = nashgap.default_out(run)
    meta = read_json(nashgap.result_file(run))
    candidates = list(nashgap.candidate_folders(gap))
    if not meta or not candidates:
        return dict.fromkeys(NASHGAP_FIELDS)
    train = sum(training_minutes(f) or 0.0 for f in candidates)
    evals = sum(evaluation_minutes(read_json(f)) or 0.0 for f in nashgap.evaluation_files(gap))
    return {
        "nashgap_train_minutes": train,
        "nashgap_eval_minutes": evals,
        "nashgap_workers": meta.get("workers"),
    }


def read_json(path: Path) -> dict:
    """A JSON file's object; {} when it is missing or unreadable (a run or collection not made yet)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
