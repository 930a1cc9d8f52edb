"""sPoA you can trust: the MMDP side's optimality gap, BH-controlled critical states,
sPoS beside sPoA, Fig. 8 with one MMDP run, the Nash-gap hook and the main job's warning."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pandas as pd
import pytest

from agents.run_folder import EVAL_DIR
from evaluation.montecarlo.folder_names import BASELINES_DIR
from evaluation.montecarlo.store import load_evaluation
from evaluation.poa.metrics import benjamini_hochberg, compute_poa
from evaluation.report.build import build_report
from evaluation.report.figure_names import (
    NASHGAP_AGENTS_CSV,
    OPTIMALITY_CSV,
    REPORT_DIR,
    REPORT_MD,
    SPOA_CSV,
    TABLE3_CSV,
)
from evaluation.trust.optimality import (
    OPTIMALITY_COLUMNS,
    beaten_summary,
    optimality_table,
    per_state_gap,
)
from wildfire import load_scenario
from wildfire_spoa.cli import main as job_main

from helpers import C2, const, fake_eval, run_eval

Z95 = NormalDist().inv_cdf(0.975)  # 1.959964...


def greedy_eval(runs: Path, scenario: str, returns) -> Path:
    policy = {"type": "baseline", "name": "greedy", "setting": "baseline"}
    return fake_eval(
        runs / scenario / BASELINES_DIR / "greedy" / EVAL_DIR, load_scenario(scenario), returns, policy
    )


# ---- 2. optimality gap --------------------------------------------------------------------
# MMDP: state 0 episodes (-10, -12): mean -11, std sqrt(2), se 1; state 1 (-5, -5): mean -5, se 0
MMDP = [[-10.0, -12.0], [-5.0, -5.0]]
# greedy: means -7, -6, se 1, 1 -> diff 4, -1; half widths z sqrt(2), z sqrt(1)
GREEDY = [[-6.0, -8.0], [-5.0, -7.0]]
# central learner: means -11, -4, se 0 -> diff 0, 1; half widths z * 1, 0
CENTRAL = [[-11.0, -11.0], [-4.0, -4.0]]


def test_optimality_table_by_hand():
    t = optimality_table(C2, np.array(MMDP), {"greedy": np.array(GREEDY), "c": np.array(CENTRAL)})
    assert list(t.columns) == OPTIMALITY_COLUMNS
    assert t.reference.tolist() == ["greedy", "greedy", "c", "c"]
    np.testing.assert_allclose(t.v_mmdp, [-11, -5, -11, -5])
    np.testing.assert_allclose(t.v_reference, [-7, -6, -11, -4])
    np.testing.assert_allclose(t["diff"], [4, -1, 0, 1])
    half = Z95 * np.array([np.sqrt(2), 1.0, 1.0, 0.0])
    np.testing.assert_allclose(t.ci_low, [4 - half[0], -1 - half[1], -half[2], 1.0])
    np.testing.assert_allclose(t.ci_high, [4 + half[0], -1 + half[1], half[2], 1.0])
    assert t.beaten_uncorrected.tolist() == [True, False, False, True]  # 4 - 2.77 > 0; 1 - 0 > 0
    # one-sided p of diff / se: 4 / sqrt(2), -1 / 1, 0 / 1, and 1 with se 0 (exact)
    np.testing.assert_allclose(
        t.p_beaten, [1 - NormalDist().cdf(4 / np.sqrt(2)), NormalDist().cdf(1.0), 0.5, 0.0]
    )
    # BH per reference at 5% over its 2 states: greedy 0.0023 <= 0.025, 0.84 > 0.05; c: 0 <= 0.025, 0.5 > 0.05
    assert t.beaten.tolist() == [True, False, False, True]
    gap = per_state_gap(t)
    assert gap.gap.tolist() == [4.0, 1.0] and gap.beaten.tolist() == [True, True]
    assert beaten_summary(t) == (2, "greedy:1;c:1")
    # the report's level sets z: at 50%, z = 0.674
    t50 = optimality_table(C2, np.array(MMDP), {"greedy": np.array(GREEDY)}, level=0.5)
    assert t50.ci_high[1] == pytest.approx(-1 + NormalDist().inv_cdf(0.75))


def test_beaten_holds_the_false_discovery_rate_over_the_states():
    """One state of 20 at diff / se = 2 (one-sided p 0.023) passes the per-state test but not
    Benjamini-Hochberg, whose smallest threshold is 0.05 / 20; 20 such states all pass both."""
    centers = np.array([[k, k] for k in range(20)])
    mmdp = np.tile([-1.0, 1.0], (20, 1)) * np.sqrt(2) / 2  # mean 0, sd 1, se 1/sqrt(2) per state
    lone = np.zeros((20, 2)) + mmdp
    lone[0] += 2.0  # diff 2, se sqrt(1/2 + 1/2) = 1: z = 2
    t = optimality_table(centers, mmdp, {"r": lone})
    assert t.beaten_uncorrected.sum() == 1 and t.beaten.sum() == 0
    every = mmdp + 2.0
    t = optimality_table(centers, mmdp, {"r": every})
    assert t.beaten_uncorrected.all() and t.beaten.all()


def test_a_greedy_folder_holding_only_a_killed_write_is_evaluated_again(tmp_path):
    """A kill while ``eval.json`` was first written leaves its ``.part`` alone in the folder: that
    is no evaluation to keep, so the greedy reference is evaluated, not skipped for ever."""
    from evaluation.trust.optimality import collect_references

    runs = tmp_path / "runs"
    mm = load_evaluation(run_eval(runs, "scenario1", "mmdp", 0, MMDP))
    greedy = runs / "scenario1" / BASELINES_DIR / "greedy" / EVAL_DIR
    greedy.mkdir(parents=True)
    (greedy / "eval.json.part").write_text('{"format": ')
    refs, notes = collect_references(runs, "scenario1", mm, [], evaluate=True)
    assert "greedy" in refs and not notes
    assert load_evaluation(greedy).returns.shape == np.asarray(MMDP).shape


def test_report_writes_optimality_and_best_of_references(tmp_path):
    runs = tmp_path / "runs"
    run_eval(runs, "scenario1", "mg", 0, [[-20.0, -22.0], [-10.0, -10.0]])
    run_eval(runs, "scenario1", "mmdp", 0, MMDP)
    run_eval(runs, "scenario1", "mmdp-central-ppo", 0, CENTRAL)
    greedy_eval(runs, "scenario1", GREEDY)
    rep = build_report(runs, n_boot=20, plots=False)
    opt = pd.read_csv(rep / "scenario1" / OPTIMALITY_CSV)
    assert opt.reference.tolist() == ["greedy"] * 2 + ["mmdp-central-ppo/seed0"] * 2
    assert opt.beaten.tolist() == [True, False, False, True]
    t3 = pd.read_csv(rep / TABLE3_CSV).iloc[0]
    assert (t3.n_beaten, t3.beaten_by, t3.optimum) == (2, "greedy:1;mmdp-central-ppo/seed0:1", "mmdp")
    md = (rep / REPORT_MD).read_text()
    assert "loses to a cooperative reference at 2 of 2 initial fires" in md and "--preset long" in md
    sp = pd.read_csv(rep / "scenario1" / SPOA_CSV)
    np.testing.assert_allclose(sp.v_mmdp, [-11, -5])
    # beside each sPoA the best reference's gain over the MMDP side: max(-7, -11) + 11, max(-6, -4) + 5
    np.testing.assert_allclose(sp.opt_gap, [4, 1])
    assert sp.opt_beaten.tolist() == [True, True]
    # the optimum as the per-state best cooperative value: max(-11, -7, -11) = -7, max(-5, -6, -4) = -4
    rep = build_report(runs, n_boot=20, plots=False, optimum="best-of-references")
    sp = pd.read_csv(rep / "scenario1" / SPOA_CSV)
    np.testing.assert_allclose(sp.v_mmdp, [-7, -4])
    np.testing.assert_allclose(sp.spoa, [21 / 7, 10 / 4])
    assert pd.read_csv(rep / TABLE3_CSV).optimum[0] == "best-of-references"
    md = (rep / REPORT_MD).read_text()  # the warning does not ask for the option it was made with
    assert "loses to a cooperative reference at 2 of 2 initial fires" in md
    assert "divides by the reference" in md
    assert "take the per-state best cooperative policy as the optimum" not in md


def test_report_evaluates_a_missing_greedy_reference_like_the_mmdp_side(tmp_path):
    runs = tmp_path / "runs"
    run_eval(runs, "scenario1", "mg", 0, [[-20.0, -22.0, -21.0]])
    mm = run_eval(runs, "scenario1", "mmdp", 0, [[-10.0, -12.0, -11.0]])
    build_report(runs, n_boot=20, plots=False, references=False)
    assert not (runs / "scenario1" / BASELINES_DIR).exists()
    assert not (runs / REPORT_DIR / "scenario1" / OPTIMALITY_CSV).exists()
    build_report(runs, n_boot=20, plots=False)
    g = load_evaluation(runs / "scenario1" / BASELINES_DIR / "greedy" / EVAL_DIR)
    m = load_evaluation(mm)
    assert (g.meta["episodes"], g.meta["seed"], g.meta["states"]) == (3, 0, m.meta["states"])
    assert g.meta["policy"]["name"] == "greedy"
    opt = pd.read_csv(runs / REPORT_DIR / "scenario1" / OPTIMALITY_CSV)
    assert opt["diff"][0] == pytest.approx(g.returns.mean() - m.returns.mean(), rel=1e-5)


# ---- 7b. Benjamini-Hochberg ---------------------------------------------------------------
def test_benjamini_hochberg_by_hand():
    # m = 4, q = 0.05: sorted p 0.005, 0.03, 0.035, 0.9 against k q / m = 0.0125, 0.025, 0.0375, 0.05:
    # ranks 1 and 3 pass, 2 does not; step-up rejects ranks 1..3 (the largest passing rank)
    assert benjamini_hochberg([0.9, 0.035, 0.005, 0.03]).tolist() == [False, True, True, True]
    # m = 10: sorted thresholds 0.005 k; only 0.001 <= 0.005 and 0.008 <= 0.010 pass
    p = [0.039, 0.001, 0.041, 0.008, 0.042, 0.06, 0.074, 0.205, 0.212, 0.216]
    assert np.flatnonzero(benjamini_hochberg(p)).tolist() == [1, 3]
    assert benjamini_hochberg([np.nan, 0.01]).tolist() == [False, True]  # NaN counts as 1
    assert not benjamini_hochberg([0.2, 0.3]).any() and len(benjamini_hochberg([])) == 0


@pytest.mark.parametrize(("states", "bh"), [(40, False), (4, True)])
def test_critical_is_fdr_controlled_uncorrected_kept(states, bh):
    # delta method: state 0 has V_MG -11 (se 0.4), the rest V_MG = V_MMDP = -10 exactly, so
    # sPoA(0) = 1.1 with se 0.04 and z = (sPoA - ePoA) / se_d = 2.5 whatever the number of states:
    # p = 1 - Phi(2.5) = 0.0062 < 0.025 (uncorrected, one-sided at 95%) but above BH's 0.05 / 40
    mg = const([-10.0] * states, 2)
    mg[0] = [-11.4, -10.6]
    centers = np.array([[1, k] for k in range(states)])
    res = compute_poa(mg, const([-10.0] * states, 2), centers, ci="delta")
    t = res.table
    assert t.p_critical[0] == pytest.approx(1 - NormalDist().cdf(2.5), rel=1e-6)
    assert t.critical_uncorrected[0] and not t.critical_uncorrected[1:].any()
    assert t.critical[0] == bh and not t.critical[1:].any()
    assert (res.summary["n_critical"], res.summary["n_critical_uncorrected"]) == (int(bh), 1)


# ---- 4. sPoS ------------------------------------------------------------------------------
def test_spos_from_two_fake_mg_seeds(tmp_path):
    # MMDP -2, -4; MG seeds (-4, -5) and (-2, -6): worst -4, -6 -> sPoA 2, 1.5; best -2, -5 -> sPoS 1, 1.25
    runs = tmp_path / "runs"
    run_eval(runs, "scenario1", "mg", 0, const([-4.0, -5.0]))
    run_eval(runs, "scenario1", "mg", 1, const([-2.0, -6.0]))
    run_eval(runs, "scenario1", "mmdp", 0, const([-2.0, -4.0]))
    rep = build_report(runs, n_boot=20, plots=True, references=False)
    sp = pd.read_csv(rep / "scenario1" / SPOA_CSV)
    np.testing.assert_allclose(sp.spoa, [2.0, 1.5])
    np.testing.assert_allclose(sp.spos, [1.0, 1.25])
    np.testing.assert_allclose(sp.v_mg_best, [-2.0, -5.0])
    assert pd.read_csv(rep / TABLE3_CSV).epos[0] == pytest.approx(1.125)
    assert (rep / "scenario1" / "trust_heatmap.png").stat().st_size > 0
    # one MG seed: sPoS = sPoA, and the report says so
    rep = build_report(runs, n_boot=20, plots=False, references=False, single=True)
    sp = pd.read_csv(rep / "scenario1" / SPOA_CSV)
    np.testing.assert_allclose(sp.spos, sp.spoa)
    assert "one MG seed, so sPoS = sPoA" in (rep / REPORT_MD).read_text()


# ---- 6. Fig. 8 with one MMDP run ----------------------------------------------------------
def test_fig8_pairs_every_w_with_the_one_mmdp_run(tmp_path):
    runs = tmp_path / "runs"
    mm = run_eval(runs, "scenario1", "mmdp", 0, const([-2.0, -4.0]))
    run_eval(runs, "scenario1-w0.0", "mg", 0, const([-4.0, -4.0]))
    run_eval(runs, "scenario1-w0.4", "mg", 0, const([-3.0, -8.0]))
    run_eval(runs, "scenario1-w0.6", "mg", 0, const([-3.0, -8.0]), alpha=0.3)  # another game: unpaired
    rep = build_report(runs, n_boot=20, plots=True, references=False)
    t3 = pd.read_csv(rep / TABLE3_CSV).set_index("scenario")
    assert sorted(t3.index) == ["scenario1-w0.0", "scenario1-w0.4"]
    assert set(t3.mmdp_runs) == {str(mm.parent)}
    assert t3.loc["scenario1-w0.4", "epoa"] == pytest.approx((1.5 + 2.0) / 2)
    assert (rep / "fig8_dpoa_vs_w.png").stat().st_size > 0
    md = (rep / REPORT_MD).read_text()
    assert "MMDP side from scenario1: the MMDP reward (eq. 17) does not depend on the altruism weight" in md
    assert "pairing rule" in md


# ---- 3. the Nash-gap hook -----------------------------------------------------------------
def test_nashgap_json_fills_table3_and_warns(tmp_path):
    runs = tmp_path / "runs"
    mg = run_eval(runs, "scenario1", "mg", 0, const([-4.0, -5.0]))
    run_eval(runs, "scenario1", "mmdp", 0, const([-2.0, -4.0]))
    rep = build_report(runs, n_boot=20, plots=False, references=False)
    t3 = pd.read_csv(rep / TABLE3_CSV).iloc[0]
    assert np.isnan(t3.nashconv) and np.isnan(t3.nashconv_ci_high) and pd.isna(t3.nash_gap_max_agent)
    assert "exploitable" not in (rep / REPORT_MD).read_text()
    assert not (rep / "scenario1" / NASHGAP_AGENTS_CSV).exists()
    (mg.parent / "nashgap").mkdir()
    (mg.parent / "nashgap" / "nashgap.json").write_text(
        json.dumps(
            {
                "uav_0": {"gain": 0.5, "ci_low": -0.1, "ci_high": 1.1, "relative_gain": 0.1},
                "uav_1": {"gain": 2.0, "ci_low": 0.5, "ci_high": 3.5, "relative_gain": 0.4},
                "nashconv": {"value": 2.5, "ci_low": 1.0, "ci_high": 4.0},
            }
        )
    )
    rep = build_report(runs, n_boot=20, plots=False, references=False)
    t3 = pd.read_csv(rep / TABLE3_CSV).iloc[0]
    assert (t3.nashconv, t3.nashconv_ci_high, t3.nash_gap_max_agent) == (2.5, 4.0, "uav_1")
    md = (rep / REPORT_MD).read_text()
    assert "the MG side is exploitable**: uav_1 gains 2.000 [0.500, 3.500]" in md
    gaps = pd.read_csv(rep / "scenario1" / NASHGAP_AGENTS_CSV)  # each agent's gain, kept by results/
    assert gaps.agent.tolist() == ["uav_0", "uav_1"] and gaps.gain.tolist() == [0.5, 2.0]
    assert gaps.ci_low.tolist() == [-0.1, 0.5] and gaps.run.tolist() == [str(mg.parent)] * 2
    # as evaluation.trust.nashgap writes it: agents listed by index, named "agent <i>" in the text
    (mg.parent / "nashgap" / "nashgap.json").write_text(
        json.dumps(
            {
                "agents": [
                    {"agent": 0, "gain": 0.3, "ci_low": 0.1, "ci_high": 0.5},
                    {"agent": 1, "gain": -0.2},
                ],
                "nashconv": {"value": 0.1, "ci_high": 0.4},
            }
        )
    )
    rep = build_report(runs, n_boot=20, plots=False, references=False)
    assert pd.read_csv(rep / TABLE3_CSV).nash_gap_max_agent[0] == 0
    md = (rep / REPORT_MD).read_text()
    assert "largest gain: agent 0" in md and "exploitable**: agent 0 gains 0.300 [0.100, 0.500]" in md
    shutil.rmtree(mg.parent / "nashgap")  # a later report without the measurement drops the file
    rep = build_report(runs, n_boot=20, plots=False, references=False)
    assert not (rep / "scenario1" / NASHGAP_AGENTS_CSV).exists()


def test_nash_gap_line_names_the_nearest_candidate_where_none_gains(tmp_path):
    """Where each agent's chosen deviation is its own policy (CI [0, 0] by construction), the line
    says no agent gains and gives the largest upper 95% bound among the learned candidates, as a
    share of that agent's |V_i|: gain + 1.96 se, from candidates.csv's selection stream."""
    from evaluation.trust.summary import read_nashgap

    run = tmp_path / "mg" / "seed0"
    (run / "nashgap").mkdir(parents=True)
    agents = [
        {
            "agent": i,
            "deviation": "unchanged",
            "gain": 0.0,
            "se": 0.0,
            "ci_low": 0.0,
            "ci_high": 0.0,
            "v_before": v,
        }
        for i, v in enumerate([-4.0, -2.0])
    ]
    (run / "nashgap" / "nashgap.json").write_text(
        json.dumps({"agents": agents, "nashconv": {"value": 0.0, "ci_high": 0.0}})
    )
    pd.DataFrame(
        {
            "agent": [0, 0, 1, 1],
            "candidate": ["unchanged", "finetune", "unchanged", "scratch"],
            "agent_steps": [0, 1000, 0, 2000],
            "gain": [0.0, -0.01, 0.0, -0.5],
            "se": [0.0, 0.01, 0.0, 0.1],
        }
    ).to_csv(run / "nashgap" / "candidates.csv", index=False)
    cols, lines = read_nashgap([run])
    assert cols["nashconv"] == 0.0 and "largest gain: none" in lines[0]
    upper = -0.01 + 1.959964 * 0.01  # agent 0's finetune; agent 1's scratch bound is below 0
    assert "agent 0's finetune after 1000 agent-steps, gained -0.010" in lines[0]
    assert f"upper 95% bound {upper:.3f}, {upper / 4.0:.2%} of |V_i| = 4.00" in lines[0]
    (run / "nashgap" / "candidates.csv").unlink()  # an older measurement without the file
    assert "nearest learned candidate" not in read_nashgap([run])[1][0]


# ---- 3. the main job says when the MMDP team is beaten -------------------------------------
@pytest.mark.slow  # the tiny preset end to end: about 30 s
def test_main_job_summary_names_beaten_states(tmp_path, capsys):
    runs = tmp_path / "runs"
    assert job_main(["run", "scenario1", "--preset", "tiny", "--no-progress", "--runs", str(runs)]) == 0
    out = capsys.readouterr().out
    assert "MMDP team beaten by a cooperative reference at" in out and "(greedy:" in out
    assert "WARNING: the MMDP team loses to a cooperative reference" in out and "--preset long" in out
    greedy = load_evaluation(runs / "scenario1" / BASELINES_DIR / "greedy" / EVAL_DIR)
    assert greedy.meta["episodes"] == 4 and len(greedy.centers) == 169
    assert (runs / REPORT_DIR / "scenario1" / OPTIMALITY_CSV).exists()


# ---- 7a. Hoeffding's scope ----------------------------------------------------------------
def test_evaluate_defaults_to_the_d0_scope_and_prints_both_m(tmp_path, capsys):
    from evaluation.montecarlo.evaluate import main as evaluate_main

    args = [
        "--scenario",
        "scenario1",
        "--policy",
        "still",
        "--epsilon",
        "20",
        "--states",
        "7,7;2,2",
        "--out",
        str(tmp_path / "ev"),
    ]
    assert evaluate_main(args) == 0
    out = capsys.readouterr().out
    # R = 108: per state M = ceil(108^2 ln(40) / 800) = 54; the d0-mean of 2 states halves it: 27
    assert "error of the d0-mean of 2 states" in out and "M = 27 (used)" in out
    assert "per state, R = 108" in out and "M = 54 (--hoeffding-scope state)" in out
    assert load_evaluation(tmp_path / "ev").meta["episodes"] == 27
