"""sPoA = price of self-interest x price of learning apart, on constructed returns and end to end."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from evaluation.montecarlo.store import run_evaluation
from evaluation.poa.decomposition import STATE_COLUMNS, TABLE3_COLUMNS, decompose
from evaluation.poa.metrics import compute_poa
from evaluation.poa.spoa import main as spoa_main
from evaluation.report.figure_names import DECOMPOSITION_HEATMAP, SPOA_CSV, TABLE3_CSV
from wildfire import load_scenario

CENTERS = np.array([[1, 1], [2, 1], [3, 1], [4, 2]])


def _returns(means, m: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.minimum(0.0, np.asarray(means, dtype=float)[:, None] + rng.normal(0, 0.5, (len(means), m)))


def test_the_factors_multiply_to_spoa_and_are_ratios_of_the_three_values():
    """Per state the two factors are V_MG / V_ctrl and V_ctrl / V_MMDP of the sample means, and
    their product is sPoA to float rounding; every CI holds its estimate."""
    mg, ctrl, mm = (
        _returns([-6, -5, -4, -8], 40, 0),
        _returns([-4, -5, -2, -4], 40, 1),
        _returns([-2, -4, -2, -2], 40, 2),
    )
    d = decompose(mg, ctrl, mm, CENTERS, "nonpositive", n_boot=200)
    t = d.table
    assert list(t.columns) == STATE_COLUMNS and list(d.summary) == TABLE3_COLUMNS
    v = [x.mean(axis=1) for x in (mg, ctrl, mm)]
    np.testing.assert_allclose(t.p_self_interest, v[0] / v[1], rtol=1e-12)
    np.testing.assert_allclose(t.p_learning_apart, v[1] / v[2], rtol=1e-12)
    sp = compute_poa(mg, mm, CENTERS, sign="nonpositive", n_boot=10).table.spoa
    np.testing.assert_allclose(t.p_self_interest * t.p_learning_apart, sp, rtol=1e-12)
    for f in ("p_self_interest", "p_learning_apart"):
        assert (t[f"{f}_ci_low"] <= t[f]).all() and (t[f] <= t[f"{f}_ci_high"]).all()
        assert d.summary[f] == pytest.approx(t[f].mean())
    assert d.summary["p_self_interest_ratio_of_means"] == pytest.approx(v[0].mean() / v[1].mean())
    assert d.summary["p_learning_apart_ratio_of_means"] == pytest.approx(v[1].mean() / v[2].mean())
    assert d.summary["episodes_ctrl"] == 40


def test_the_eq12_convention_inverts_each_factor():
    """For a non-negative reward each factor is the optimum's side over the other (eq. 12)."""
    mg, ctrl, mm = (np.full((2, 3), v) for v in (1.0, 2.0, 4.0))
    d = decompose(mg, ctrl, mm, CENTERS[:2], "nonnegative", n_boot=10)
    np.testing.assert_allclose(d.table.p_self_interest, [2.0, 2.0])
    np.testing.assert_allclose(d.table.p_learning_apart, [2.0, 2.0])
    with pytest.raises(ValueError, match="sign = 'auto' is invalid"):
        decompose(mg, ctrl, mm, CENTERS[:2], "auto")


def test_spoa_cli_with_a_control(tmp_path, capsys):
    """``spoa --control`` adds both factors to spoa.csv and table3.csv and draws their map; a
    control of another altruism weight is refused, naming the field."""
    from agents.inference.baselines import make_baseline

    cfg, ctrl_cfg = load_scenario("scenario1"), load_scenario("scenario1-w1.0")
    centers = [(7, 7), (1, 1), (11, 12)]
    mg = run_evaluation(make_baseline("still", cfg), cfg, tmp_path / "mg", 12, seed=0, centers=centers)
    mm = run_evaluation(make_baseline("greedy", cfg), cfg, tmp_path / "mm", 12, seed=1, centers=centers)
    ctrl = run_evaluation(
        make_baseline("random", ctrl_cfg), ctrl_cfg, tmp_path / "c", 12, seed=2, centers=centers
    )
    out = tmp_path / "s"
    args = ["--mg", str(mg), "--mmdp", str(mm), "--out", str(out), "--bootstrap", "50"]
    assert spoa_main([*args, "--control", str(ctrl)]) == 0
    sp, t3 = pd.read_csv(out / SPOA_CSV), pd.read_csv(out / TABLE3_CSV)
    np.testing.assert_allclose(sp.p_self_interest * sp.p_learning_apart, sp.spoa, rtol=1e-4)
    assert t3.loc[0, "p_learning_apart"] == pytest.approx(sp.p_learning_apart.mean(), rel=1e-5)
    assert (out / f"{DECOMPOSITION_HEATMAP}.png").exists()
    assert "price of self-interest" in capsys.readouterr().out
    w0 = load_scenario("scenario1-w0.0")
    bad = run_evaluation(make_baseline("random", w0), w0, tmp_path / "w0", 12, seed=2, centers=centers)
    assert spoa_main([*args, "--control", str(bad)]) == 2
    assert "altruism_weight = 0.0 is invalid: 1.0" in capsys.readouterr().err


def test_report_splits_spoa_where_a_control_is_evaluated(tmp_path):
    """A runs folder with MG evaluations of ``<base>-w1.0`` gives the base's report row and its
    spoa.csv both factors (per state: V_MG / V_ctrl and V_ctrl / V_MMDP); the control's own row
    (paired with the MMDP run, w-free) is its price of learning apart, and it has no control."""
    from evaluation.report.build import build_report
    from evaluation.report.figure_names import REPORT_MD

    from helpers import const, run_eval

    runs = tmp_path / "runs"
    run_eval(runs, "scenario1", "mmdp", 0, const([-2.0, -4.0]))
    run_eval(runs, "scenario1", "mg", 0, const([-6.0, -6.0]))
    ctrl = run_eval(runs, "scenario1-w1.0", "mg", 0, const([-3.0, -5.0]))
    rep = build_report(runs, n_boot=20, plots=True, references=False)
    t3 = pd.read_csv(rep / TABLE3_CSV).set_index("scenario")
    sp = pd.read_csv(rep / "scenario1" / SPOA_CSV)
    np.testing.assert_allclose(sp.p_self_interest, [6 / 3, 6 / 5], rtol=1e-5)
    np.testing.assert_allclose(sp.p_learning_apart, [3 / 2, 5 / 4], rtol=1e-5)
    assert t3.loc["scenario1", "p_learning_apart"] == pytest.approx((1.5 + 1.25) / 2, rel=1e-5)
    assert t3.loc["scenario1", "p_self_interest_ratio_of_means"] == pytest.approx(6 / 4, rel=1e-5)
    assert t3.loc["scenario1", "control_runs"] == str(ctrl.parent)
    assert t3.loc["scenario1-w1.0", "epoa"] == pytest.approx((1.5 + 1.25) / 2, rel=1e-5)
    assert np.isnan(t3.loc["scenario1-w1.0", "p_self_interest"])
    assert (rep / "scenario1" / f"{DECOMPOSITION_HEATMAP}.png").exists()
    assert "price of learning apart 1.375" in (rep / REPORT_MD).read_text()
