"""sPoA (eq. 12/13), ePoA (eq. 18), the authors' ratio of means and dPoA, with confidence intervals.

Conventions (documented in the output files):

- Sign: eq. 13 ``V_MG / V_MMDP`` for a non-positive social reward (this game: -0.5 per ignition),
  eq. 12 ``V_MMDP / V_MG`` for a non-negative one; ``auto`` reads the sign off the stored returns.
- Zeros: both values 0 -> sPoA 1; denominator 0 with a non-zero numerator (eq. 13: only the
  optimum is 0) -> ``inf``, flagged ``infinite``; then ePoA is ``inf`` too.
- sPoA below 1 is kept as is; ``below_one`` flags states whose whole CI lies below 1 (the MMDP
  policy is then measurably not optimal there).
- ePoA is the mean of sPoA over the evaluated states (d0 uniform over S0); ``epoa_ratio_of_means``
  is the authors' ``E[V_MG] / E[V_MMDP]`` (eq. 12 order for non-negative rewards).
- dPoA(s) = |sPoA(s) - ePoA|; its std is the population std over states (ddof = 0, d0 uniform).
- ``authors_*``: Table 3 as the authors' code computes it: ePoA is the ratio of means, dPoA(s) is
  taken against it, and its mean and population std run over the walled ``(n + 2)^2`` grid with
  zeros in every cell without an evaluated state (``authors_grid_cells``); the max is over S0.
- CIs: ``bootstrap`` (default) resamples each state's stored episodes with replacement
  (independently per state and policy, fixed seed), percentile intervals; ``delta`` uses the
  first-order delta method with normal quantiles. ``critical``: the CI of sPoA(s) - ePoA (same
  method, at the same level) lies above 0 is ``critical_uncorrected``; ``critical`` controls the
  false discovery rate across S0 instead: a one-sided p-value per state for H0: sPoA(s) - ePoA <= 0
  (``p_critical``: bootstrap, the share of replicates with sPoA*(s) - ePoA* not above 0, resolution
  1/B; delta, 1 - Phi(d / se_d)), then Benjamini-Hochberg's step-up at ``fdr`` (0.05) over the
  states. The uncorrected flag tests each state one-sided at (1 - level) / 2 and BH runs at
  q = ``fdr``, so with many small p-values BH may also flag a state the uncorrected test does not.
- sPoS(s) (price of stability, eq. 13 order): the best MG policy's value over V_MMDP(s)
  (``mg_best_returns``: the per-state best of several MG seeds; with one MG run sPoS = sPoA);
  ``epos`` is its mean over S0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np
import pandas as pd

from .intervals import Intervals, bootstrap_intervals, bootstrap_means, percentile_interval, standard_error

SIGNS = ("auto", "nonpositive", "nonnegative")
CI_METHODS = ("bootstrap", "delta")
SPOA_COLUMNS = [
    "x",
    "y",
    "spoa",
    "ci_low",
    "ci_high",
    "v_mg",
    "v_mmdp",
    "se_mg",
    "se_mmdp",
    "dpoa",
    "below_one",
    "infinite",
    "critical",
    "critical_uncorrected",
    "p_critical",
    "spos",
    "v_mg_best",
]
AUTHORS_COLUMNS = [
    "authors_epoa",
    "authors_dpoa_mean",
    "authors_dpoa_std",
    "authors_dpoa_max",
    "authors_grid_cells",
]
TABLE3_COLUMNS = [
    "scenario",
    "epoa",
    "epoa_ci_low",
    "epoa_ci_high",
    "epoa_ratio_of_means",
    "ratio_ci_low",
    "ratio_ci_high",
    "dpoa_mean",
    "dpoa_std",
    "dpoa_max",
    "n_states",
    "n_critical",
    "n_below_one",
    "n_infinite",
    "sign",
    "ci_method",
    "ci_level",
    "episodes_mg",
    "episodes_mmdp",
    *AUTHORS_COLUMNS,
    "epos",
    "n_critical_uncorrected",
]
FDR = 0.05  # Benjamini-Hochberg level of ``critical``


def detect_sign(*returns: np.ndarray) -> str:
    """``nonpositive`` if every stored return is <= 0, ``nonnegative`` if >= 0; mixed signs raise."""
    lo = min(float(np.min(r)) for r in returns)
    hi = max(float(np.max(r)) for r in returns)
    if hi <= 0:
        return "nonpositive"
    if lo >= 0:
        return "nonnegative"
    raise ValueError(
        f"returns range from {lo:g} to {hi:g}: sPoA (eq. 12/13) needs a social reward of one sign"
    )


def resolve_sign(sign: str, *returns: np.ndarray, flag: str = "sign") -> str:
    """The sign convention to use: ``auto`` read off the returns (``detect_sign``), or the one
    given, refused when the returns contradict it (a non-negative sign with a negative return, or
    the reverse), since the other convention's ratio, inverted, would be reported as sPoA."""
    if sign == "auto":
        return detect_sign(*returns)
    if sign not in SIGNS:
        raise ValueError(f"{flag} = {sign!r} is invalid: one of {list(SIGNS)}")
    lo = min(float(np.min(r)) for r in returns)
    hi = max(float(np.max(r)) for r in returns)
    if (sign == "nonnegative" and lo < 0) or (sign == "nonpositive" and hi > 0):
        raise ValueError(
            f"{flag} = {sign!r} is invalid for these returns (from {lo:g} to {hi:g}): it would invert sPoA; "
            "give the sign of the data or 'auto'"
        )
    return sign


def ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` with 0/0 = 1 and x/0 = inf (x != 0)."""
    num, den = np.asarray(num, dtype=np.float64), np.asarray(den, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = num / den
    r = np.where((num == 0) & (den == 0), 1.0, r)
    return np.where((den == 0) & (num != 0), np.inf, r)


def spoa_values(v_mg: np.ndarray, v_mmdp: np.ndarray, sign: str = "nonpositive") -> np.ndarray:
    """sPoA per state from the two value tables: eq. 13 (non-positive) or eq. 12 (non-negative)."""
    if sign == "nonpositive":
        return ratio(v_mg, v_mmdp)
    if sign == "nonnegative":
        return ratio(v_mmdp, v_mg)
    raise ValueError(f"sign = {sign!r} is invalid: 'nonpositive' or 'nonnegative'")


def ratio_of_means(v_mg: np.ndarray, v_mmdp: np.ndarray, sign: str) -> float:
    """The authors' state-aggregated baseline, ``E[V_MG] / E[V_MMDP]`` (or its inverse for eq. 12)."""
    return float(spoa_values(np.mean(v_mg), np.mean(v_mmdp), sign))


def dpoa_stats(sp: np.ndarray, epoa: float, cells: int | None = None) -> tuple[float, float, float]:
    """Mean, population std and max of |sPoA - ePoA|; with ``cells``, mean and std over that many
    grid cells, zeros in those without a state. NaN when ePoA or any sPoA is not finite."""
    sp = np.asarray(sp, dtype=np.float64)
    cells = len(sp) if cells is None else int(cells)
    if cells < len(sp):
        raise ValueError(f"cells = {cells} is invalid: at least the {len(sp)} evaluated states")
    if not (np.isfinite(epoa) and np.isfinite(sp).all()):
        return float("nan"), float("nan"), float("nan")
    d = np.abs(sp - epoa)
    padded = np.concatenate([d, np.zeros(cells - len(d))])
    return float(padded.mean()), float(padded.std()), float(d.max())


def walled_grid_cells(n: int) -> int:
    """Cells of the authors' grid for an ``n x n`` forest: the forest plus its wall ring, ``(n + 2)^2``."""
    return (int(n) + 2) ** 2


def authors_stats(v_mg: np.ndarray, v_mmdp: np.ndarray, grid_cells: int, sign: str) -> dict:
    """Table 3 as the authors' code computes it (``AUTHORS_COLUMNS``): ePoA = ratio of means, dPoA
    against it, mean and std over ``grid_cells`` cells with zeros outside the evaluated states."""
    epoa = ratio_of_means(v_mg, v_mmdp, sign)
    d_mean, d_std, d_max = dpoa_stats(spoa_values(v_mg, v_mmdp, sign), epoa, grid_cells)
    vals = (epoa, d_mean, d_std, d_max, int(grid_cells))
    return dict(zip(AUTHORS_COLUMNS, vals, strict=True))


def benjamini_hochberg(p: np.ndarray, q: float = FDR) -> np.ndarray:
    """Benjamini-Hochberg step-up: reject the k smallest p-values, k the largest rank with
    ``p_(k) <= k q / m``; controls the false discovery rate at ``q`` (NaN counts as 1)."""
    if not 0 < q < 1:
        raise ValueError(f"q = {q!r} is invalid: in (0, 1)")
    p = np.asarray(p, dtype=np.float64)
    p = np.where(np.isnan(p), 1.0, p)
    m = len(p)
    out = np.zeros(m, dtype=bool)
    order = np.argsort(p, kind="stable")
    ok = np.nonzero(p[order] <= q * np.arange(1, m + 1) / m)[0]
    if len(ok):
        out[order[: ok[-1] + 1]] = True
    return out


def normal_sf(z: np.ndarray) -> np.ndarray:
    """``1 - Phi(z)`` elementwise (NaN stays NaN)."""
    z = np.asarray(z, dtype=np.float64)
    flat = [0.5 * math.erfc(v / math.sqrt(2)) if not math.isnan(v) else np.nan for v in z.ravel()]
    return np.array(flat, dtype=np.float64).reshape(z.shape)


@dataclass
class PoAResult:
    """Per-state table (``SPOA_COLUMNS``) and the Table 3 row (``TABLE3_COLUMNS``)."""

    table: pd.DataFrame
    summary: dict


def compute_poa(
    mg_returns: np.ndarray,
    mmdp_returns: np.ndarray,
    centers: np.ndarray,
    scenario: str = "",
    sign: str = "auto",
    ci: str = "bootstrap",
    n_boot: int = 1000,
    level: float = 0.95,
    seed: int = 0,
    grid_cells: int | None = None,
    mg_best_returns: np.ndarray | None = None,
    fdr: float = FDR,
) -> PoAResult:
    """sPoA, ePoA, ratio of means, dPoA statistics, CIs and critical states from stored returns (S, M).

    ``grid_cells`` (``walled_grid_cells(cfg.n)``) fills the ``authors_*`` columns; None leaves them NaN.
    ``mg_best_returns`` (the best MG policy per state, same states) gives sPoS; None: sPoS = sPoA.
    ``fdr``: the Benjamini-Hochberg level of ``critical``.
    """
    mg, mm = np.asarray(mg_returns, dtype=np.float64), np.asarray(mmdp_returns, dtype=np.float64)
    _check_poa_inputs(mg, mm, centers, ci, level, fdr)
    sign = resolve_sign(sign, mg, mm)
    s = mg.shape[0]
    v_mg, v_mm = mg.mean(axis=1), mm.mean(axis=1)
    v_best = _best_values(mg_best_returns, v_mg, s)
    se_mg, se_mm = standard_error(mg), standard_error(mm)
    sp = spoa_values(v_mg, v_mm, sign)
    epoa = float(np.mean(sp))
    rom = ratio_of_means(v_mg, v_mm, sign)
    if ci == "bootstrap":
        iv, rom_ci = _bootstrap_cis(mg, mm, sign, n_boot, level, seed)
    else:
        iv, rom_ci = _delta_cis(v_mg, v_mm, se_mg, se_mm, sp, epoa, rom, sign, level)
    p_crit = np.where(np.isnan(iv.p_crit), 1.0, iv.p_crit)
    spos = spoa_values(v_best, v_mm, sign)
    table = pd.DataFrame(
        {
            "x": np.asarray(centers)[:, 0].astype(int),
            "y": np.asarray(centers)[:, 1].astype(int),
            "spoa": sp,
            "ci_low": iv.lo,
            "ci_high": iv.hi,
            "v_mg": v_mg,
            "v_mmdp": v_mm,
            "se_mg": se_mg,
            "se_mmdp": se_mm,
            "dpoa": np.abs(sp - epoa) if np.isfinite(epoa) else np.full(s, np.nan),
            "below_one": np.asarray(iv.hi) < 1.0,
            "infinite": ~np.isfinite(sp),
            "critical": benjamini_hochberg(p_crit, fdr),
            "critical_uncorrected": np.nan_to_num(np.asarray(iv.d_lo, dtype=float), nan=-1.0) > 0,
            "p_critical": p_crit,
            "spos": spos,
            "v_mg_best": v_best,
        }
    )
    authors = dict.fromkeys(AUTHORS_COLUMNS, float("nan"))
    if grid_cells is not None:
        authors = authors_stats(v_mg, v_mm, grid_cells, sign)
    run = {"scenario": scenario, "sign": sign, "ci": ci, "n_boot": n_boot, "seed": seed, "level": level}
    return PoAResult(table, _poa_summary(table, epoa, rom, iv, rom_ci, run, mg, mm, authors))


def _check_poa_inputs(
    mg: np.ndarray, mm: np.ndarray, centers: np.ndarray, ci: str, level: float, fdr: float
) -> None:
    """Refuse returns of other shapes than (S, M) for the S ``centers``, and unknown options."""
    if mg.ndim != 2 or mm.ndim != 2 or mg.shape[0] != mm.shape[0] or mg.shape[0] != len(centers):
        raise ValueError(f"returns of shapes {mg.shape} and {mm.shape} for {len(centers)} states")
    if ci not in CI_METHODS:
        raise ValueError(f"ci = {ci!r} is invalid: one of {list(CI_METHODS)}")
    if not 0 < level < 1:
        raise ValueError(f"level = {level!r} is invalid: in (0, 1)")
    if not 0 < fdr < 1:
        raise ValueError(f"fdr = {fdr!r} is invalid: in (0, 1)")


def _best_values(mg_best_returns: np.ndarray | None, v_mg: np.ndarray, s: int) -> np.ndarray:
    """The best MG policy's value per state (sPoS's numerator); the MG side's without one."""
    if mg_best_returns is None:
        return v_mg
    best = np.asarray(mg_best_returns, dtype=np.float64)
    if best.ndim != 2 or best.shape[0] != s:
        raise ValueError(f"mg_best_returns of shape {best.shape} for {s} states")
    return best.mean(axis=1)


def _bootstrap_cis(
    mg: np.ndarray, mm: np.ndarray, sign: str, n_boot: int, level: float, seed: int
) -> tuple[Intervals, np.ndarray]:
    """Percentile intervals from ``n_boot`` resamples of each state's episodes, and the ratio of
    means' interval."""
    ss = np.random.SeedSequence([int(seed), 0x5B0A])
    r1, r2 = (np.random.default_rng(x) for x in ss.spawn(2))
    b_mg, b_mm = bootstrap_means(mg, n_boot, r1), bootstrap_means(mm, n_boot, r2)
    b_sp = spoa_values(b_mg, b_mm, sign)
    b_ep = b_sp.mean(axis=1)
    b_rom = spoa_values(b_mg.mean(axis=1), b_mm.mean(axis=1), sign)
    return bootstrap_intervals(b_sp, b_ep, level), percentile_interval(b_rom, level)


def _delta_cis(
    v_mg: np.ndarray,
    v_mm: np.ndarray,
    se_mg: np.ndarray,
    se_mm: np.ndarray,
    sp: np.ndarray,
    epoa: float,
    rom: float,
    sign: str,
    level: float,
) -> tuple[Intervals, tuple[float, float]]:
    """First-order delta-method intervals with normal quantiles, and the ratio of means' interval."""
    s = len(sp)
    a = (1 - level) / 2
    z = NormalDist().inv_cdf(1 - a)
    num, den, se_num, se_den = (
        (v_mg, v_mm, se_mg, se_mm) if sign == "nonpositive" else (v_mm, v_mg, se_mm, se_mg)
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        se_sp = np.sqrt(se_num**2 / den**2 + num**2 * se_den**2 / den**4)
    lo, hi = sp - z * se_sp, sp + z * se_sp
    var = se_sp**2
    se_ep = np.sqrt(var.sum()) / s
    ep_lo, ep_hi = epoa - z * se_ep, epoa + z * se_ep
    mn, md = num.mean(), den.mean()
    vn, vd = (se_num**2).sum() / s**2, (se_den**2).sum() / s**2
    with np.errstate(divide="ignore", invalid="ignore"):
        se_rom = np.sqrt(vn / md**2 + mn**2 * vd / md**4)
    rom_ci = (rom - z * se_rom, rom + z * se_rom)
    with np.errstate(divide="ignore", invalid="ignore"):
        se_d = np.sqrt((1 - 1 / s) ** 2 * var + (var.sum() - var) / s**2)
        d_lo = (sp - epoa) - z * se_d
        p_crit = normal_sf((sp - epoa) / se_d)  # se_d = 0: 0 above ePoA, 1 below, NaN at it
    return Intervals(lo, hi, ep_lo, ep_hi, d_lo, p_crit), rom_ci


def _poa_summary(
    table: pd.DataFrame,
    epoa: float,
    rom: float,
    iv: Intervals,
    rom_ci: tuple[float, float] | np.ndarray,
    run: dict,
    mg: np.ndarray,
    mm: np.ndarray,
    authors: dict,
) -> dict:
    """The Table 3 row (``TABLE3_COLUMNS``) of a per-state table; ``run`` holds the scenario, sign
    and the CI's method, replicates, seed and level."""
    d_mean, d_std, d_max = dpoa_stats(table["spoa"].to_numpy(), epoa)
    ci, n_boot, seed = run["ci"], run["n_boot"], run["seed"]
    summary = {
        "scenario": run["scenario"],
        "epoa": epoa,
        "epoa_ci_low": float(iv.ep_lo),
        "epoa_ci_high": float(iv.ep_hi),
        "epoa_ratio_of_means": rom,
        "ratio_ci_low": float(rom_ci[0]),
        "ratio_ci_high": float(rom_ci[1]),
        "dpoa_mean": d_mean,
        "dpoa_std": d_std,
        "dpoa_max": d_max,
        "n_states": int(len(table)),
        "n_critical": int(table["critical"].sum()),
        "n_below_one": int(table["below_one"].sum()),
        "n_infinite": int(table["infinite"].sum()),
        "sign": run["sign"],
        "ci_method": ci if ci == "delta" else f"bootstrap({n_boot}, seed {seed})",
        "ci_level": run["level"],
        "episodes_mg": int(mg.shape[1]),
        "episodes_mmdp": int(mm.shape[1]),
    }
    summary |= authors
    summary["epos"] = float(np.mean(table["spos"].to_numpy()))
    summary["n_critical_uncorrected"] = int(table["critical_uncorrected"].sum())
    return summary
