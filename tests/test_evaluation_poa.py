"""sPoA, ePoA, ratio of means and dPoA on constructed value tables with known answers."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from evaluation.montecarlo.store import run_evaluation
from evaluation.poa.metrics import compute_poa, detect_sign, ratio, spoa_values
from evaluation.poa.spoa import main as spoa_main
from evaluation.report.figure_names import SPOA_CSV, SPOA_HEATMAP, SPOA_JSON, TABLE3_CSV
from wildfire import load_scenario

from helpers import const

C3 = np.array([[1, 1], [2, 1], [3, 1]])


def test_eq13_nonpositive_known_answer():
    res = compute_poa(const([-2.0, -3.0, -10.0]), const([-1.0, -3.0, -5.0]), C3, ci="delta")
    np.testing.assert_allclose(res.table.spoa, [2.0, 1.0, 2.0])
    s = res.summary
    assert s["sign"] == "nonpositive"
    assert s["epoa"] == pytest.approx(5 / 3)
    assert s["epoa_ratio_of_means"] == pytest.approx(15 / 9)
    d = np.abs(np.array([2.0, 1.0, 2.0]) - 5 / 3)
    assert s["dpoa_mean"] == pytest.approx(d.mean())
    assert s["dpoa_std"] == pytest.approx(d.std())
    assert s["dpoa_max"] == pytest.approx(2 / 3)
    # zero variance: CIs collapse onto the point estimate; nothing below 1
    np.testing.assert_allclose(res.table.ci_low, res.table.spoa)
    assert not res.table.below_one.any()


def test_eq12_nonnegative_known_answer():
    res = compute_poa(const([1.0, 2.0, 4.0]), const([2.0, 2.0, 8.0]), C3, ci="delta")
    assert res.summary["sign"] == "nonnegative"
    np.testing.assert_allclose(res.table.spoa, [2.0, 1.0, 2.0])
    assert res.summary["epoa_ratio_of_means"] == pytest.approx(12 / 7)


def test_ratio_of_means_differs_from_mean_of_ratios():
    res = compute_poa(const([-1.0, -100.0]), const([-0.5, -100.0]), C3[:2], ci="delta")
    assert res.summary["epoa"] == pytest.approx(1.5)
    assert res.summary["epoa_ratio_of_means"] == pytest.approx(101 / 100.5)


def test_zero_edge_cases():
    np.testing.assert_array_equal(ratio([0.0, -1.0, -2.0], [0.0, 0.0, -1.0]), [1.0, np.inf, 2.0])
    sp = spoa_values(np.array([0.0, -1.0]), np.array([0.0, 0.0]), "nonpositive")
    assert sp[0] == 1.0 and np.isinf(sp[1])
    res = compute_poa(const([0.0, -1.0, -1.0]), const([0.0, 0.0, -1.0]), C3, ci="delta")
    assert res.table.infinite.tolist() == [False, True, False]
    assert np.isinf(res.summary["epoa"]) and res.summary["n_infinite"] == 1
    with pytest.raises(ValueError, match="one sign"):
        detect_sign(np.array([[-1.0, 1.0]]))
    assert detect_sign(np.zeros((2, 2))) == "nonpositive"


def test_below_one_is_reported_not_hidden_and_critical_states():
    rng = np.random.default_rng(0)
    noise = lambda: rng.normal(0, 0.05, (4, 400))  # noqa: E731
    v_mm = np.array([-10.0, -10.0, -10.0, -10.0])
    v_mg = np.array([-10.0, -10.0, -8.0, -20.0])  # spoa 1, 1, 0.8 (below 1), 2 (critical)
    c4 = np.array([[1, 1], [2, 1], [3, 1], [4, 1]])
    for ci in ("bootstrap", "delta"):
        res = compute_poa(v_mg[:, None] + noise(), v_mm[:, None] + noise(), c4, ci=ci, n_boot=300)
        t = res.table
        assert t.spoa[2] == pytest.approx(0.8, abs=0.01)
        assert t.below_one.tolist() == [False, False, True, False]
        assert t.critical.tolist() == [False, False, False, True]
        assert (t.ci_low <= t.spoa).all() and (t.spoa <= t.ci_high).all()
        assert res.summary["epoa_ci_low"] <= res.summary["epoa"] <= res.summary["epoa_ci_high"]


def test_bootstrap_and_delta_agree_and_bootstrap_is_reproducible():
    rng = np.random.default_rng(1)
    mg = -20 + rng.normal(0, 3, (5, 500))
    mm = -15 + rng.normal(0, 3, (5, 500))
    c = np.array([[1, k] for k in range(1, 6)])
    b1 = compute_poa(mg, mm, c, ci="bootstrap", n_boot=400, seed=3)
    b2 = compute_poa(mg, mm, c, ci="bootstrap", n_boot=400, seed=3)
    d = compute_poa(mg, mm, c, ci="delta")
    assert b1.table.equals(b2.table)
    w_b = (b1.table.ci_high - b1.table.ci_low).to_numpy()
    w_d = (d.table.ci_high - d.table.ci_low).to_numpy()
    np.testing.assert_allclose(w_b, w_d, rtol=0.25)


def test_spoa_cli_and_mismatch_errors(tmp_path, capsys):
    cfg = load_scenario("scenario1")
    from agents.inference.baselines import make_baseline

    centers = [(7, 7), (1, 1), (11, 12)]
    a = run_evaluation(make_baseline("still", cfg), cfg, tmp_path / "a", 12, seed=0, centers=centers)
    b = run_evaluation(make_baseline("random", cfg), cfg, tmp_path / "b", 12, seed=1, centers=centers)
    assert (
        spoa_main(["--mg", str(a), "--mmdp", str(b), "--out", str(tmp_path / "s"), "--bootstrap", "50"]) == 0
    )
    sp = pd.read_csv(tmp_path / "s" / SPOA_CSV)
    assert list(sp.columns[:5]) == ["x", "y", "spoa", "ci_low", "ci_high"]
    t3 = pd.read_csv(tmp_path / "s" / TABLE3_CSV)
    assert t3.loc[0, "epoa"] == pytest.approx(sp.spoa.mean(), rel=1e-5)
    assert (tmp_path / "s" / f"{SPOA_HEATMAP}.png").exists() and (
        tmp_path / "s" / f"{SPOA_HEATMAP}.pdf"
    ).exists()
    assert json.loads((tmp_path / "s" / SPOA_JSON).read_text())["mg"]["folder"] == str(a)
    cfg2 = load_scenario("scenario2")
    c = run_evaluation(make_baseline("still", cfg2), cfg2, tmp_path / "c", 12, seed=0, centers=centers)
    out = str(tmp_path / "x")
    assert spoa_main(["--mg", str(a), "--mmdp", str(c), "--out", out]) == 2
    assert spoa_main(["--mg", str(a), "--mmdp", str(tmp_path / "nope"), "--out", out]) == 2
    assert spoa_main(["--mg", str(a), "--mmdp", str(tmp_path), "--out", out]) == 2
    err = capsys.readouterr().err
    assert "different games" in err and "no such evaluation folder" in err and "no eval.json" in err
