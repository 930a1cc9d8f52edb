"""results/table3.csv recomputed from the per-state values results/ keeps: every kept Table 3 row
follows from its scenario's spoa.csv, in eq. 18's convention and in the authors'.

Computed here with numpy from ``v_mg`` and ``v_mmdp`` alone (the toolkit's functions are not
called). The CSVs hold 6 decimals: values near 10 are off by at most 5e-7, so each sPoA by about
1e-7 and each aggregate by less; the tables' own rounding adds 5e-7. Tolerance 2e-6, absolute.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wildfire import load_scenario

RESULTS = Path(__file__).resolve().parents[1] / "results"
TOL = 2e-6
TABLE = pd.read_csv(RESULTS / "table3.csv") if (RESULTS / "table3.csv").exists() else pd.DataFrame()
KEPT = [sc for sc in TABLE.get("scenario", []) if (RESULTS / sc / "spoa.csv").exists()]


def test_results_keep_table3_with_its_per_state_files():
    assert len(KEPT) >= 5 and {"scenario1", "scenario3"} <= set(KEPT)


@pytest.mark.parametrize("scenario", KEPT)
def test_a_kept_table3_row_follows_from_its_states(scenario):
    row = TABLE.set_index("scenario").loc[scenario]
    states = pd.read_csv(RESULTS / scenario / "spoa.csv")
    assert row.sign == "nonpositive" and len(states) == row.n_states
    v_mg, v_mm = states.v_mg.to_numpy(), states.v_mmdp.to_numpy()
    sp = v_mg / v_mm  # eq. 13, the social reward being non-positive
    np.testing.assert_allclose(sp, states.spoa, atol=TOL)
    # eq. 18 over S0: ePoA the mean of sPoA, dPoA = |sPoA - ePoA| with its mean, population std, max
    epoa = sp.mean()
    d = np.abs(sp - epoa)
    got = [row.epoa, row.dpoa_mean, row.dpoa_std, row.dpoa_max]
    np.testing.assert_allclose(got, [epoa, d.mean(), d.std(), d.max()], atol=TOL)
    # the authors' convention: ePoA the ratio of means, dPoA against it over the walled grid, zeros
    # in the cells outside S0
    cells = (load_scenario(scenario).n + 2) ** 2
    ratio = v_mg.mean() / v_mm.mean()
    da = np.concatenate([np.abs(sp - ratio), np.zeros(cells - len(sp))])
    got = [
        row.epoa_ratio_of_means,
        row.authors_epoa,
        row.authors_dpoa_mean,
        row.authors_dpoa_std,
        row.authors_dpoa_max,
        row.authors_grid_cells,
    ]
    np.testing.assert_allclose(
        got, [ratio, ratio, da.mean(), da.std(), np.abs(sp - ratio).max(), cells], atol=TOL
    )


@pytest.mark.parametrize("scenario", KEPT)
def test_a_kept_rows_trust_columns_follow_from_its_files(scenario):
    """NashConv = sum_i max(0, gain_i) from nashgap_agents.csv (empty without the file), at least 0;
    the beaten fires are optimality.csv's Benjamini-Hochberg flags, with the per-fire flag beside."""
    row = TABLE.set_index("scenario").loc[scenario]
    gaps = RESULTS / scenario / "nashgap_agents.csv"
    if gaps.exists():
        g = pd.read_csv(gaps)
        by_run = g.groupby("run").gain.apply(lambda x: np.maximum(x, 0).sum())
        assert row.nashconv == pytest.approx(by_run.max(), abs=TOL) and row.nashconv >= 0
        assert row.nashconv_ci_high >= row.nashconv - TOL
    else:
        assert np.isnan(row.nashconv) and np.isnan(row.nashconv_ci_high)
    opt = pd.read_csv(RESULTS / scenario / "optimality.csv")
    beaten = opt.groupby(["x", "y"]).beaten.any()
    assert row.n_beaten == int(beaten.sum())
    # BH at 5% over one-sided p-values: p_(k) <= 0.05 k / m for the largest flagged rank k
    for _, ref in opt.groupby("reference"):
        p = np.sort(ref.p_beaten.to_numpy())
        k = int(ref.beaten.sum())
        m = len(p)
        ok = np.flatnonzero(p <= 0.05 * np.arange(1, m + 1) / m)
        assert k == (ok.max() + 1 if ok.size else 0)
    assert {"beaten_uncorrected", "p_beaten"} <= set(opt.columns)


@pytest.mark.parametrize(
    "scenario", [sc for sc in KEPT if (RESULTS / sc / "nashgap_candidates.csv").exists()] or ["none"]
)
def test_a_kept_nash_gaps_choice_follows_from_its_candidates(scenario):
    """Each agent's kept deviation is its candidate of largest gain on the selection stream (the
    first of equal ones: the unchanged policy, gain 0 by definition, unless a trained one gains)."""
    if scenario == "none":
        pytest.skip("no scenario of results/ keeps its Nash gap's candidates yet")
    cands = pd.read_csv(RESULTS / scenario / "nashgap_candidates.csv")
    chosen = pd.read_csv(RESULTS / scenario / "nashgap_agents.csv")
    for r in chosen.itertuples():
        mine = cands[(cands.run == r.run) & (cands.agent == r.agent)].reset_index(drop=True)
        assert mine.candidate.iloc[0] == "unchanged" and mine.gain.iloc[0] == 0
        best = mine.iloc[int(np.argmax(mine.gain.to_numpy()))]  # argmax: the first of equal ones
        name = "unchanged" if best.candidate == "unchanged" else f"{best.candidate}@{best.agent_steps}"
        assert r.deviation == name, (r.run, r.agent)
