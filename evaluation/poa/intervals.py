"""The interval arithmetic every sPoA estimate shares: standard errors, bootstrap means and
percentile intervals (``evaluation.poa.metrics`` and ``evaluation.states.poa`` build on them)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def standard_error(x: np.ndarray, one_episode: float = 0.0) -> np.ndarray:
    """The standard error of the mean along the last axis, ``std(ddof=1) / sqrt(M)``;
    ``one_episode`` where M = 1 (no spread to measure)."""
    x = np.asarray(x)
    m = x.shape[-1]
    if m > 1:
        return x.std(axis=-1, ddof=1) / np.sqrt(m)
    return np.full(x.shape[:-1], one_episode)


def bootstrap_means(returns: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """(n_boot, S) bootstrap means, resampling each state's episodes with replacement."""
    s, m = returns.shape
    out = np.empty((n_boot, s))
    step = max(1, 4_000_000 // max(m, 1))
    for i in range(s):
        r = returns[i]
        for b0 in range(0, n_boot, step):
            b1 = min(n_boot, b0 + step)
            idx = rng.integers(0, m, size=(b1 - b0, m), dtype=np.int32)
            out[b0:b1, i] = r[idx].mean(axis=1)
    return out


def percentile_interval(replicates: np.ndarray, level: float, axis: int | None = None) -> np.ndarray:
    """The two-sided percentile interval ``[low, high]`` at ``level`` of bootstrap ``replicates``
    (along ``axis``); NaN replicates give NaN ends."""
    a = (1 - level) / 2
    with np.errstate(invalid="ignore"):
        return np.quantile(replicates, [a, 1 - a], axis=axis)


@dataclass
class Intervals:
    """sPoA's interval per state, ePoA's, and the test of sPoA(s) - ePoA > 0 per state."""

    lo: np.ndarray
    hi: np.ndarray
    ep_lo: float
    ep_hi: float
    d_lo: np.ndarray  # the low end of the interval of sPoA(s) - ePoA
    p_crit: np.ndarray  # the one-sided p-value of H0: sPoA(s) - ePoA <= 0


def bootstrap_intervals(b_sp: np.ndarray, b_ep: np.ndarray, level: float) -> Intervals:
    """Percentile intervals from replicates ``b_sp (B, S)`` of sPoA and ``b_ep (B,)`` of ePoA; the
    p-value is the share of replicates with sPoA*(s) - ePoA* not above 0 (a NaN replicate counts as
    no evidence)."""
    lo, hi = percentile_interval(b_sp, level, axis=0)
    ep_lo, ep_hi = percentile_interval(b_ep, level)
    a = (1 - level) / 2
    with np.errstate(invalid="ignore"):
        b_d = b_sp - b_ep[:, None]
        d_lo = np.quantile(b_d, a, axis=0)
        p_crit = np.mean(~(b_d > 0), axis=0)
    return Intervals(lo, hi, ep_lo, ep_hi, d_lo, p_crit)
