"""Table 3 as the authors' code computes it, beside eq. 18, on hand-made value tables and in the report."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import torch

from agents.run_folder import EVAL_DIR
from evaluation.montecarlo.evaluate import main as evaluate_main
from evaluation.montecarlo.store import load_evaluation
from evaluation.poa.metrics import (
    AUTHORS_COLUMNS,
    TABLE3_COLUMNS,
    authors_stats,
    compute_poa,
    dpoa_stats,
    walled_grid_cells,
)
from evaluation.report.build import SIDE_COLUMNS, build_report
from evaluation.report.figure_names import REPORT_MD, TABLE3_CSV, TABLE3_MD, TABLE3_TEX
from evaluation.trust.summary import TRUST_COLUMNS
from wildfire import load_scenario

from helpers import const, fake_run

torch.set_num_threads(1)

# Four states. Non-positive rewards, eq. 13: sPoA = V_MG / V_MMDP = [1, 1.5, 1, 2].
V_MG = np.array([-1.0, -3.0, -4.0, -2.0])
V_MMDP = np.array([-1.0, -2.0, -4.0, -1.0])
CENTERS = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
CELLS = 16  # a 2 x 2 forest with its wall ring: (2 + 2)^2
# The same sPoA table for a non-negative reward, eq. 12: sPoA = V_MMDP / V_MG.
NONNEG = (-V_MMDP, -V_MG)
TRUST3 = ["epos", "n_critical_uncorrected"]

OLD_COLUMNS = [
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
]


def test_walled_grid_comes_from_the_config():
    cfg = load_scenario("scenario1", setting="mg")
    assert walled_grid_cells(cfg.n) == (cfg.n + 2) ** 2
    # n = 15, fire 3 x 3: 17 x 17 = 289 cells, 13 x 13 = 169 fire centres, 120 zeros
    assert (walled_grid_cells(cfg.n), len(cfg.initial_fire_centers())) == (289, 169)
    assert walled_grid_cells(2) == CELLS


@pytest.mark.parametrize(
    ("v_mg", "v_mmdp", "sign"), [(V_MG, V_MMDP, "nonpositive"), (*NONNEG, "nonnegative")]
)
def test_both_conventions_by_hand(v_mg, v_mmdp, sign):
    res = compute_poa(const(v_mg), const(v_mmdp), CENTERS, sign=sign, ci="delta", grid_cells=CELLS)
    s = res.summary
    np.testing.assert_allclose(res.table.spoa, [1.0, 1.5, 1.0, 2.0])
    # eq. 18 over S0: ePoA = (1 + 1.5 + 1 + 2) / 4 = 1.375; dPoA = [0.375, 0.125, 0.375, 0.625],
    # mean 1.5 / 4 = 0.375, deviations [0, -0.25, 0, 0.25], var 0.125 / 4 = 1/32, max 0.625
    assert s["epoa"] == pytest.approx(1.375)
    assert s["dpoa_mean"] == pytest.approx(0.375)
    assert s["dpoa_std"] == pytest.approx(math.sqrt(1 / 32))
    assert s["dpoa_max"] == pytest.approx(0.625)
    # the authors: ePoA = E[V_MG] / E[V_MMDP] = (-10/4) / (-8/4) = 1.25 (eq. 12: 2.5 / 2)
    # dPoA against 1.25 = [0.25, 0.25, 0.25, 0.75], sum 1.5, and 12 zero cells: mean 1.5 / 16 = 0.09375
    # sum of squares 3 * 0.0625 + 0.5625 = 0.75: var 0.75 / 16 - 0.09375^2 = 39/1024, std sqrt(39) / 32
    # max 0.75
    want = {
        "authors_epoa": 1.25,
        "authors_dpoa_mean": 0.09375,
        "authors_dpoa_std": math.sqrt(39) / 32,
        "authors_dpoa_max": 0.75,
        "authors_grid_cells": 16,
    }
    assert s["epoa_ratio_of_means"] == pytest.approx(1.25)
    assert {k: s[k] for k in AUTHORS_COLUMNS} == pytest.approx(want)
    assert authors_stats(v_mg, v_mmdp, CELLS, sign) == pytest.approx(want)
    assert isinstance(s["authors_grid_cells"], int)


def test_padding_scales_the_mean_by_states_over_cells():
    # over S0 only (cells = 4) the authors' dPoA mean is 1.5 / 4; padded to 16 it is 4/16 of that
    unpadded = authors_stats(V_MG, V_MMDP, 4, "nonpositive")
    padded = authors_stats(V_MG, V_MMDP, CELLS, "nonpositive")
    assert unpadded["authors_dpoa_mean"] == pytest.approx(0.375)
    assert padded["authors_dpoa_mean"] == pytest.approx(unpadded["authors_dpoa_mean"] * 4 / 16)
    # population std over S0: deviations of [0.25, 0.25, 0.25, 0.75] from 0.375, var 0.1875 / 4
    assert unpadded["authors_dpoa_std"] == pytest.approx(math.sqrt(0.1875 / 4))
    assert padded["authors_dpoa_max"] == unpadded["authors_dpoa_max"] == pytest.approx(0.75)


def test_infinite_spoa_gives_nan_statistics_like_eq18():
    # state 2: V_MMDP = 0 with V_MG = -4 -> sPoA inf; the ratio of means stays finite (-10/4) / (-4/4)
    v_mmdp = np.array([-1.0, -2.0, 0.0, -1.0])
    res = compute_poa(const(V_MG), const(v_mmdp), CENTERS, ci="delta", grid_cells=CELLS)
    s = res.summary
    assert np.isinf(s["epoa"]) and math.isnan(s["dpoa_mean"])
    assert s["authors_epoa"] == pytest.approx(2.5)
    for k in ("authors_dpoa_mean", "authors_dpoa_std", "authors_dpoa_max"):
        assert math.isnan(s[k]), k
    assert dpoa_stats(np.array([1.0, 2.0]), float("inf"), 4) == pytest.approx((np.nan,) * 3, nan_ok=True)


def test_grid_smaller_than_the_states_and_missing_grid():
    with pytest.raises(ValueError, match="at least the 4 evaluated states"):
        authors_stats(V_MG, V_MMDP, 3, "nonpositive")
    s = compute_poa(const(V_MG), const(V_MMDP), CENTERS, ci="delta").summary
    assert all(math.isnan(s[k]) for k in AUTHORS_COLUMNS)
    assert s["epoa"] == pytest.approx(1.375)


def test_report_carries_the_authors_columns(tmp_path):
    runs = tmp_path / "runs"
    for setting in ("mg", "mmdp"):
        cfg = load_scenario("scenario1", setting=setting)
        run = fake_run(runs / "scenario1" / setting / "seed0", cfg, seed=len(setting))
        args = ["--policy", str(run), "--episodes", "6", "--states", "7,7;10,8;2,2", "--quiet"]
        assert evaluate_main(args) == 0
    rep = build_report(runs, n_boot=20, plots=False)
    t3 = pd.read_csv(rep / TABLE3_CSV)
    # after the authors' columns: the sPoS / FDR columns of TABLE3_COLUMNS, then the report's trust columns
    report_columns = [*TRUST_COLUMNS, *SIDE_COLUMNS]
    assert list(t3.columns) == [*OLD_COLUMNS, *AUTHORS_COLUMNS, *TRUST3, *report_columns]
    assert TABLE3_COLUMNS == [*OLD_COLUMNS, *AUTHORS_COLUMNS, *TRUST3]
    mg = load_evaluation(runs / "scenario1" / "mg" / "seed0" / EVAL_DIR)
    mm = load_evaluation(runs / "scenario1" / "mmdp" / "seed0" / EVAL_DIR)
    want = authors_stats(mg.returns.mean(1), mm.returns.mean(1), walled_grid_cells(mg.config.n), t3.sign[0])
    assert want["authors_grid_cells"] == 289 and t3.authors_grid_cells[0] == 289
    got = {k: float(t3.loc[0, k]) for k in AUTHORS_COLUMNS}
    assert got == pytest.approx(want, rel=1e-5, abs=1e-6, nan_ok=True)
    assert t3.authors_epoa[0] == pytest.approx(t3.epoa_ratio_of_means[0], rel=1e-5)
    md = (rep / TABLE3_MD).read_text()
    assert (
        md.index("| ePoA [CI] |") < md.index("As the authors' code computes it") < md.index("| grid cells |")
    )
    assert (rep / TABLE3_TEX).read_text().count(r"\begin{tabular}") == 2
    line = [x for x in (rep / REPORT_MD).read_text().splitlines() if x.startswith("- eq. 18 over")]
    assert len(line) == 1 and "17 x 17 = 289-cell walled grid" in line[0] and "286 cells" in line[0]
