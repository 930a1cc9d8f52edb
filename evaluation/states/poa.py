"""sPoA at any states (not only S0) with CIs, and critical states against the scenario's ePoA.

The definitions are ``evaluation.poa.metrics``'s: sPoA(s) by eq. 13/12 (``spoa_values``, its zero
conventions), percentile bootstrap CIs resampling each state's episodes (``evaluation.poa.intervals``), and a
state is ``critical`` when sPoA(s) - ePoA > 0 is significant: one-sided bootstrap p-value
``p_critical`` (the share of replicates with sPoA*(s) - ePoA* not above 0), Benjamini-Hochberg at
``fdr`` over the states. ePoA is the mean of sPoA over d0, taken from a *reference*: either the
initial-state evaluations of the same pair (``ref_mg``, ``ref_mmdp``: (S0, M0) returns,
bootstrapped independently) or the rows ``ref_rows`` of the states themselves (states at step 0
drawn from d0; bootstrapped jointly with the rest). Without a reference only the CIs are given
(ePoA and ``p_critical`` NaN, nothing critical).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..poa.intervals import bootstrap_intervals, bootstrap_means, standard_error
from ..poa.metrics import FDR, benjamini_hochberg, detect_sign, spoa_values

STATE_POA_COLUMNS = [
    "v_mg",
    "v_mmdp",
    "spoa",
    "ci_low",
    "ci_high",
    "se_mg",
    "se_mmdp",
    "p_critical",
    "critical",
    "critical_uncorrected",
    "infinite",
]


def state_spoa(
    mg: np.ndarray,
    mmdp: np.ndarray,
    ref_mg: np.ndarray | None = None,
    ref_mmdp: np.ndarray | None = None,
    ref_rows: np.ndarray | None = None,
    sign: str = "auto",
    n_boot: int = 1000,
    level: float = 0.95,
    seed: int = 0,
    fdr: float = FDR,
) -> tuple[pd.DataFrame, dict]:
    """Per-state table (``STATE_POA_COLUMNS``) from returns (K, M) of both teams, and a summary
    (``epoa``, its CI, the reference used). Give ``ref_mg`` and ``ref_mmdp``, or ``ref_rows``, or
    neither (no critical test)."""
    mg, mm = np.asarray(mg, dtype=np.float64), np.asarray(mmdp, dtype=np.float64)
    ref_rows = _check_state_inputs(mg, mm, ref_mg, ref_mmdp, ref_rows, level, n_boot)
    external = ref_mg is not None and ref_mmdp is not None
    every = (mg, mm) + ((np.asarray(ref_mg), np.asarray(ref_mmdp)) if external else ())
    if sign == "auto":
        sign = detect_sign(*every)
    v_mg, v_mm = mg.mean(axis=1), mm.mean(axis=1)
    sp = spoa_values(v_mg, v_mm, sign)
    ss = np.random.SeedSequence([int(seed), 0x5B0A, 0x57])
    r1, r2, r3, r4 = (np.random.default_rng(x) for x in ss.spawn(4))
    b_sp = spoa_values(bootstrap_means(mg, n_boot, r1), bootstrap_means(mm, n_boot, r2), sign)
    if external:
        epoa, b_ep, reference = _external_epoa(ref_mg, ref_mmdp, sign, n_boot, r3, r4)
    elif ref_rows is not None:
        epoa = float(np.mean(sp[ref_rows]))
        b_ep = b_sp[:, ref_rows].mean(axis=1)
        reference = f"the {int(ref_rows.sum())} sampled states at step 0 (drawn from d0)"
    else:
        epoa, b_ep, reference = float("nan"), np.full(n_boot, np.nan), "none"
    iv = bootstrap_intervals(b_sp, b_ep, level)
    p_crit = iv.p_crit if np.isfinite(epoa) else np.full(len(sp), np.nan)
    table = pd.DataFrame(
        {
            "v_mg": v_mg,
            "v_mmdp": v_mm,
            "spoa": sp,
            "ci_low": iv.lo,
            "ci_high": iv.hi,
            "se_mg": standard_error(mg),
            "se_mmdp": standard_error(mm),
            "p_critical": p_crit,
            "critical": benjamini_hochberg(p_crit, fdr),
            "critical_uncorrected": np.nan_to_num(np.asarray(iv.d_lo, dtype=float), nan=-1.0) > 0,
            "infinite": ~np.isfinite(sp),
        }
    )
    summary = {
        "epoa": epoa,
        "epoa_ci_low": float(iv.ep_lo),
        "epoa_ci_high": float(iv.ep_hi),
        "reference": reference,
        "sign": sign,
        "ci_method": f"bootstrap({n_boot}, seed {seed})",
        "ci_level": level,
        "fdr": fdr,
        "n_states": int(mg.shape[0]),
        "n_critical": int(table.critical.sum()),
        "episodes_mg": int(mg.shape[1]),
        "episodes_mmdp": int(mm.shape[1]),
    }
    return table, summary


def _check_state_inputs(
    mg: np.ndarray,
    mm: np.ndarray,
    ref_mg: np.ndarray | None,
    ref_mmdp: np.ndarray | None,
    ref_rows: np.ndarray | None,
    level: float,
    n_boot: int,
) -> np.ndarray | None:
    """Refuse returns of other shapes than (K, M), a contradictory ePoA reference or a bad option;
    returns ``ref_rows`` as a boolean mask (or None)."""
    if mg.ndim != 2 or mg.shape[0] != mm.shape[0] or mm.ndim != 2:
        raise ValueError(f"returns of shapes {mg.shape} and {mm.shape}: (K, M) each, same K")
    if ref_mg is not None and ref_mmdp is not None and ref_rows is not None:
        raise ValueError("the ePoA reference: give ref_mg and ref_mmdp, or ref_rows, not both")
    if (ref_mg is None) != (ref_mmdp is None):
        raise ValueError("the ePoA reference: ref_mg and ref_mmdp go together")
    if not 0 < level < 1:
        raise ValueError(f"level = {level!r} is invalid: in (0, 1)")
    if n_boot < 1:
        raise ValueError(f"n_boot = {n_boot!r} is invalid: >= 1")
    if ref_rows is None:
        return None
    ref_rows = np.asarray(ref_rows, dtype=bool)
    if ref_rows.shape != (mg.shape[0],) or not ref_rows.any():
        raise ValueError("ref_rows: a mask over the states with at least one state of step 0")
    return ref_rows


def _external_epoa(
    ref_mg: np.ndarray,
    ref_mmdp: np.ndarray,
    sign: str,
    n_boot: int,
    r3: np.random.Generator,
    r4: np.random.Generator,
) -> tuple[float, np.ndarray, str]:
    """ePoA of the initial-state evaluations, its bootstrap replicates, and the reference's name."""
    rmg, rmm = np.asarray(ref_mg, dtype=np.float64), np.asarray(ref_mmdp, dtype=np.float64)
    epoa = float(np.mean(spoa_values(rmg.mean(axis=1), rmm.mean(axis=1), sign)))
    b_ep = spoa_values(bootstrap_means(rmg, n_boot, r3), bootstrap_means(rmm, n_boot, r4), sign).mean(axis=1)
    reference = f"initial-state evaluations ({rmg.shape[0]} states x {rmg.shape[1]}/{rmm.shape[1]} episodes)"
    return epoa, b_ep, reference
