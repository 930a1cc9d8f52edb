"""How well predicted sPoA matches the Monte Carlo answer, and the held-out split by initial fire.

- ``mae``: mean absolute error. ``spearman``: Spearman's rank correlation, the Pearson correlation
  of average ranks (ties share their mean rank); NaN when either side is constant.
- Critical states: the Monte Carlo flag (``state_poa``: significantly above ePoA, BH) is the truth;
  a prediction calls a state critical when its predicted sPoA exceeds ePoA. ``recall`` = found /
  truly critical, ``precision`` = truly critical / called critical (NaN with nothing to divide by).
- ``group_split``: a fixed-seed share of the distinct initial fires is held out with every state
  reached from them, so no held-out fire is ever seen in training. ``group_folds``: every fire is
  held out once, in one of k folds (cross-validation by fire), so that a score is not one draw.
- ``spearman_ceiling``: the Spearman a predictor that knew every state's true sPoA would reach
  against Monte Carlo answers this noisy: the most a score against them can show.
- ``error_budget``: how small a prediction's error must be for a wanted Spearman, given how much
  the answers spread: a low score explained as too large an error, or as too little spread.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd


def mae(pred: np.ndarray, truth: np.ndarray) -> float:
    """Mean absolute error."""
    return float(np.mean(np.abs(np.asarray(pred, float) - np.asarray(truth, float))))


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation (average ranks for ties); NaN if either side is constant."""
    ra = pd.Series(np.asarray(a, float)).rank(method="average").to_numpy()
    rb = pd.Series(np.asarray(b, float)).rank(method="average").to_numpy()
    if len(ra) < 2 or ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def spearman_ceiling(y: np.ndarray, se: np.ndarray, reps: int = 200, seed: int = 0) -> float:
    """Expected Spearman of the true values against their Monte Carlo estimates ``y`` (e.g. log
    sPoA) with standard errors ``se``, by a parametric bootstrap of the normal-noise model
    ``y = T + se * z``: the true variance is ``tau^2 = max(0, var(y) - mean(se^2))``, a proxy truth
    ``T' = mean(y) + (y - mean(y)) * tau / sd(y)`` has the ranks of ``y`` and variance ``tau^2``,
    and the ceiling is the mean over ``reps`` draws of ``spearman(T', T' + se * z)``. Rows with a
    non-finite ``se`` are left out; NaN with fewer than 3 rows or no true variance."""
    y, se = np.asarray(y, float), np.asarray(se, float)
    ok = np.isfinite(y) & np.isfinite(se)
    y, se = y[ok], se[ok]
    if len(y) < 3:
        return float("nan")
    tau2 = y.var() - float(np.mean(se**2))
    if tau2 <= 0:
        return float("nan")
    truth = y.mean() + (y - y.mean()) * math.sqrt(tau2) / y.std()
    rng = np.random.default_rng(seed)
    return float(np.mean([spearman(truth, truth + se * rng.standard_normal(len(y))) for _ in range(reps)]))


def error_budget(y: np.ndarray, target: float, reps: int = 50, seed: int = 0) -> float:
    """The SD of independent normal errors on ``y`` (e.g. Monte Carlo log sPoA) at which the
    expected Spearman of ``y + sd * z`` against ``y`` is ``target``: the largest error a prediction
    of ``y`` ranking this well can have. Bisection on the SD, with the same ``reps`` draws of ``z``
    at every SD; NaN with fewer than 3 finite rows, no spread, or ``target`` outside (0, 1)."""
    y = np.asarray(y, float)
    y = y[np.isfinite(y)]
    if len(y) < 3 or y.std() == 0 or not 0 < target < 1:
        return float("nan")
    z = np.random.default_rng(seed).standard_normal((reps, len(y)))

    def rho(sd: float) -> float:
        return float(np.mean([spearman(y + sd * zi, y) for zi in z]))

    lo, hi = 0.0, float(y.std())
    while rho(hi) > target:
        lo, hi = hi, 2 * hi
    while hi - lo > 1e-4 * y.std():
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if rho(mid) > target else (lo, mid)
    return (lo + hi) / 2


def critical_scores(pred_spoa: np.ndarray, critical: np.ndarray, epoa: float) -> dict[str, float]:
    """Recall and precision of ``pred_spoa > epoa`` against the Monte Carlo flags ``critical``."""
    called = np.asarray(pred_spoa, float) > epoa
    truth = np.asarray(critical, bool)
    tp = int((called & truth).sum())
    recall = tp / truth.sum() if truth.sum() else math.nan
    precision = tp / called.sum() if called.sum() else math.nan
    return {
        "recall": float(recall),
        "precision": float(precision),
        "n_critical": int(truth.sum()),
        "n_called": int(called.sum()),
    }


def scores(pred_spoa: np.ndarray, truth_spoa: np.ndarray, critical: np.ndarray, epoa: float) -> dict:
    """MAE, Spearman, recall and precision of a sPoA prediction."""
    return {
        "mae": mae(pred_spoa, truth_spoa),
        "spearman": spearman(pred_spoa, truth_spoa),
        **critical_scores(pred_spoa, critical, epoa),
    }


def _group_keys(groups: np.ndarray) -> np.ndarray:
    """One comparable key per row: the row itself, or its columns (e.g. a fire's x, y) as one record."""
    g = np.asarray(groups)
    return g if g.ndim == 1 else np.ascontiguousarray(g).view([("", g.dtype)] * g.shape[1]).ravel()


def group_split(groups: np.ndarray, test_fraction: float, seed: int) -> np.ndarray:
    """Bool mask of held-out rows: ``ceil(test_fraction * G)`` of the G distinct ``groups`` rows
    (e.g. initial fires ``(x, y)``), drawn with ``seed``, and every row of them."""
    if not 0 < test_fraction < 1:
        raise ValueError(f"test_fraction = {test_fraction!r} is invalid: in (0, 1)")
    keys = _group_keys(groups)
    uniq = np.unique(keys)
    if len(uniq) < 2:
        raise ValueError(f"{len(uniq)} distinct initial fire(s): a held-out split needs at least 2")
    k = min(len(uniq) - 1, math.ceil(test_fraction * len(uniq)))
    held = np.random.default_rng(seed).permutation(len(uniq))[:k]
    return np.isin(keys, uniq[held])


def group_folds(groups: np.ndarray, k: int, seed: int) -> np.ndarray:
    """Fold index (0..k-1) of each row: the distinct ``groups`` in a ``seed`` permutation, dealt to
    the folds in turn (fold sizes differ by at most one group)."""
    uniq, inverse = np.unique(_group_keys(groups), return_inverse=True)
    if not 2 <= k <= len(uniq):
        raise ValueError(f"folds = {k} is invalid: from 2 to the {len(uniq)} distinct initial fires")
    fold_of = np.empty(len(uniq), np.int64)
    fold_of[np.random.default_rng(seed).permutation(len(uniq))] = np.arange(len(uniq)) % k
    return fold_of[inverse.ravel()]
