"""sPoA split in two: the price of self-interest and the price of learning apart.

The control is a separate-network team trained on the MG reward at altruism weight w = 1, which
is the MMDP's reward (eq. 23 with w = 1 is eq. 17): N learners that play the MMDP's game apart.
Per initial fire, in eq. 13's order (eq. 12 inverts each ratio),

    sPoA(s) = V_MG(s) / V_MMDP(s) = [V_MG(s) / V_ctrl(s)] x [V_ctrl(s) / V_MMDP(s)]
            = price of self-interest(s) x price of learning apart(s),

an identity wherever the three values are finite and non-zero. Each factor is a ratio of two
evaluations, so its CI, its mean over S0 (the ePoA convention), its ratio of means (the authors')
and its dPoA statistics are ``compute_poa``'s for that pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .intervals import standard_error
from .metrics import PoAResult, compute_poa

FACTORS = ("p_self_interest", "p_learning_apart")
# per state, after SPOA_COLUMNS: the control's value and each factor with its CI
STATE_COLUMNS = ["v_ctrl", "se_ctrl", *(f"{f}{s}" for f in FACTORS for s in ("", "_ci_low", "_ci_high"))]
# Table 3, after its columns: each factor's aggregates in both conventions
_AGGREGATES = {  # suffix -> the compute_poa summary key it comes from
    "": "epoa",
    "_ci_low": "epoa_ci_low",
    "_ci_high": "epoa_ci_high",
    "_dpoa_mean": "dpoa_mean",
    "_dpoa_std": "dpoa_std",
    "_dpoa_max": "dpoa_max",
    "_ratio_of_means": "epoa_ratio_of_means",
    "_ratio_ci_low": "ratio_ci_low",
    "_ratio_ci_high": "ratio_ci_high",
    "_authors_dpoa_mean": "authors_dpoa_mean",
    "_authors_dpoa_std": "authors_dpoa_std",
    "_authors_dpoa_max": "authors_dpoa_max",
}
TABLE3_COLUMNS = [f"{f}{s}" for f in FACTORS for s in _AGGREGATES] + ["episodes_ctrl"]


@dataclass(frozen=True)
class Decomposition:
    """The per-state factors (``STATE_COLUMNS``), their Table 3 aggregates (``TABLE3_COLUMNS``)
    and the two pairs' own results (self-interest: MG over control; learning apart: control over MMDP)."""

    table: pd.DataFrame
    summary: dict
    self_interest: PoAResult
    learning_apart: PoAResult


def decompose(
    mg_returns: np.ndarray,
    ctrl_returns: np.ndarray,
    mmdp_returns: np.ndarray,
    centers: np.ndarray,
    sign: str,
    **poa_options,
) -> Decomposition:
    """Both factors of sPoA per state with their CIs and aggregates, from stored returns (S, M) of
    the MG team, the w = 1 control and the MMDP team; ``poa_options`` go to ``compute_poa``
    (``ci``, ``n_boot``, ``level``, ``seed``, ``grid_cells``), each pair with its own bootstrap
    stream (seeds ``seed`` and ``seed + 1``)."""
    if sign == "auto":
        raise ValueError("sign = 'auto' is invalid here: resolve it on all three sides first (resolve_sign)")
    seed = int(poa_options.pop("seed", 0))
    ctrl = np.asarray(ctrl_returns, dtype=np.float64)
    si = compute_poa(mg_returns, ctrl, centers, sign=sign, seed=seed, **poa_options)
    la = compute_poa(ctrl, mmdp_returns, centers, sign=sign, seed=seed + 1, **poa_options)
    cols = {"v_ctrl": ctrl.mean(axis=1), "se_ctrl": standard_error(ctrl)}
    summary: dict = {"episodes_ctrl": int(ctrl.shape[1])}
    for name, res in zip(FACTORS, (si, la), strict=True):
        cols[name] = res.table["spoa"].to_numpy()
        cols[f"{name}_ci_low"] = res.table["ci_low"].to_numpy()
        cols[f"{name}_ci_high"] = res.table["ci_high"].to_numpy()
        summary |= {f"{name}{suffix}": res.summary[key] for suffix, key in _AGGREGATES.items()}
    table = pd.DataFrame(cols)[STATE_COLUMNS]
    return Decomposition(table, {c: summary[c] for c in TABLE3_COLUMNS}, si, la)
