"""sPoA at any states (not only S0) with CIs, and critical states against the scenario's ePoA.

The definitions are ``evaluation.poa``'s: sPoA(s) by eq. 13/12 (``spoa_values``, its zero
conventions), percentile bootstrap CIs resampling each state's episodes (``_boot_means``), and a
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

from .poa import FDR, _boot_means, benjamini_hochberg, detect_sign, spoa_values

STATE_POA_COLUMNS = [
    "v_mg", "v_mmdp", "spoa", "ci_low", "ci_high", "se_mg", "se_mmdp", "p_critical", "critical",
    "critical_uncorrected", "infinite",
]  # fmt: skip


def _se(r: np.ndarray) -> np.ndarray:
    return r.std(axis=1, ddof=1) / np.sqrt(r.shape[1]) if r.shape[1] > 1 else np.zeros(r.shape[0])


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
    if mg.ndim != 2 or mg.shape[0] != mm.shape[0] or mm.ndim != 2:
        raise ValueError(f"returns of shapes {mg.shape} and {mm.shape}: (K, M) each, same K")
    external = ref_mg is not None and ref_mmdp is not None
    if external and ref_rows is not None:
        raise ValueError("the ePoA reference: give ref_mg and ref_mmdp, or ref_rows, not both")
    if (ref_mg is None) != (ref_mmdp is None):
        raise ValueError("the ePoA reference: ref_mg and ref_mmdp go together")
    if not 0 < level < 1:
        raise ValueError(f"level = {level!r} is invalid: in (0, 1)")
    if n_boot < 1:
        raise ValueError(f"n_boot = {n_boot!r} is invalid: >= 1")
    if ref_rows is not None:
        ref_rows = np.asarray(ref_rows, dtype=bool)
        if ref_rows.shape != (mg.shape[0],) or not ref_rows.any():
            raise ValueError("ref_rows: a mask over the states with at least one state of step 0")
    every = (mg, mm) + ((np.asarray(ref_mg), np.asarray(ref_mmdp)) if external else ())
    if sign == "auto":
        sign = detect_sign(*every)
    v_mg, v_mm = mg.mean(axis=1), mm.mean(axis=1)
    sp = spoa_values(v_mg, v_mm, sign)
    ss = np.random.SeedSequence([int(seed), 0x5B0A, 0x57])
    r1, r2, r3, r4 = (np.random.default_rng(x) for x in ss.spawn(4))
    b_sp = spoa_values(_boot_means(mg, n_boot, r1), _boot_means(mm, n_boot, r2), sign)
    if external:
        rmg, rmm = np.asarray(ref_mg, dtype=np.float64), np.asarray(ref_mmdp, dtype=np.float64)
        epoa = float(np.mean(spoa_values(rmg.mean(axis=1), rmm.mean(axis=1), sign)))
        b_ep = spoa_values(_boot_means(rmg, n_boot, r3), _boot_means(rmm, n_boot, r4), sign).mean(axis=1)
        reference = (
            f"initial-state evaluations ({rmg.shape[0]} states x {rmg.shape[1]}/{rmm.shape[1]} episodes)"
        )
    elif ref_rows is not None:
        epoa = float(np.mean(sp[ref_rows]))
        b_ep = b_sp[:, ref_rows].mean(axis=1)
        reference = f"the {int(ref_rows.sum())} sampled states at step 0 (drawn from d0)"
    else:
        epoa, b_ep, reference = float("nan"), np.full(n_boot, np.nan), "none"
    a = (1 - level) / 2
    with np.errstate(invalid="ignore"):
        lo, hi = np.quantile(b_sp, [a, 1 - a], axis=0)
        ep_lo, ep_hi = np.quantile(b_ep, [a, 1 - a])
        b_d = b_sp - b_ep[:, None]
        d_lo = np.quantile(b_d, a, axis=0)
        p_crit = np.mean(~(b_d > 0), axis=0) if np.isfinite(epoa) else np.full(len(sp), np.nan)
    table = pd.DataFrame(
        {
            "v_mg": v_mg,
            "v_mmdp": v_mm,
            "spoa": sp,
            "ci_low": lo,
            "ci_high": hi,
            "se_mg": _se(mg),
            "se_mmdp": _se(mm),
            "p_critical": p_crit,
            "critical": benjamini_hochberg(p_crit, fdr),
            "critical_uncorrected": np.nan_to_num(np.asarray(d_lo, dtype=float), nan=-1.0) > 0,
            "infinite": ~np.isfinite(sp),
        }
    )
    summary = {
        "epoa": epoa,
        "epoa_ci_low": float(ep_lo),
        "epoa_ci_high": float(ep_hi),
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
