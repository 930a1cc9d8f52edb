"""The trend of a statistic against the altruism weight w (Fig. 8): the least-squares slope over
every (w, MG seed) point, with a pairs-bootstrap CI.

The fires of S0 are the whole population of initial states, not a sample, so the slope's
uncertainty comes from the MG seeds (which equilibrium each training found) and the Monte Carlo
noise within each seed's value: the bootstrap draws the (w, seed) points with replacement, and a
draw with a single w (no slope) is drawn again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Slope:
    """A least-squares slope with its percentile-bootstrap CI over ``points`` points."""

    slope: float
    ci_low: float
    ci_high: float
    points: int
    level: float


def _slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares slopes of each row of ``x`` and ``y`` (NaN where a row's x are all equal)."""
    dx = x - x.mean(axis=-1, keepdims=True)
    var = (dx**2).sum(axis=-1)
    cov = (dx * (y - y.mean(axis=-1, keepdims=True))).sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(var > 0, cov / np.where(var > 0, var, 1.0), np.nan)


def slope_ci(x, y, level: float = 0.95, n_boot: int = 2000, seed: int = 0) -> Slope:
    """The slope of ``y`` on ``x`` and its ``level`` CI (``n_boot`` pairs-bootstrap replicates,
    fixed ``seed``). ``ValueError`` for fewer than 3 points or fewer than 2 distinct x."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"x {x.shape} and y {y.shape} are invalid: two 1-d arrays of one length")
    if len(x) < 3 or len(np.unique(x)) < 2:
        raise ValueError(
            f"{len(x)} points at {len(np.unique(x))} distinct w are too few: a slope needs 3 at 2"
        )
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    boot = _slopes(x[idx], y[idx])
    while np.isnan(boot).any():  # a draw of one w has no slope: draw it again
        bad = np.isnan(boot)
        idx = rng.integers(0, len(x), size=(int(bad.sum()), len(x)))
        boot[bad] = _slopes(x[idx], y[idx])
    alpha = (1 - level) / 2
    lo, hi = np.quantile(boot, [alpha, 1 - alpha])
    return Slope(float(_slopes(x, y)), float(lo), float(hi), len(x), level)
