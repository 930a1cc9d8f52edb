"""The report over a runs/ folder: files exist and parse; Table 3 recomputes from the stored returns."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from agents.run_folder import CONFIG, EVAL_DIR, WARM_START, seed_folder
from evaluation.montecarlo.evaluate import main as evaluate_main
from evaluation.montecarlo.store import load_evaluation
from evaluation.poa.metrics import compute_poa
from evaluation.report.build import main as report_main
from evaluation.report.figure_names import (
    BEHAVIOUR_CSV,
    FIG5_STEM,
    REPORT_DIR,
    REPORT_MD,
    TABLE3_CSV,
    TABLE3_MD,
    TABLE3_SEEDS_CSV,
    TABLE3_TEX,
)
from wildfire import load_scenario

from helpers import fake_run

torch.set_num_threads(1)


def test_report_end_to_end(tmp_path):
    runs = tmp_path / "runs"
    states = "7,7;10,8;2,2"
    for setting, seeds in (("mg", (0, 1)), ("mmdp", (0,))):
        cfg = load_scenario("scenario1", setting=setting)
        for s in seeds:
            run = fake_run(runs / "scenario1" / setting / seed_folder(s), cfg, seed=10 * s + len(setting))
            args = ["--policy", str(run), "--episodes", "10", "--states", states, "--seed", str(s), "--quiet"]
            assert evaluate_main(args) == 0
    clone = runs / "scenario1" / "mg" / seed_folder(1)  # seed 1 began as a behaviour clone
    (clone / CONFIG).write_text(
        json.dumps({"block": "warm-mg", "hyperparams": {"warm_start": {"expert": "greedy"}}})
    )
    (clone / WARM_START).write_text(json.dumps({"rounds": [{"accuracy": 0.9, "healthy_fraction_64": 0.7}]}))
    assert report_main(["--runs", str(runs), "--bootstrap", "100", "--behaviour-episodes", "4"]) == 0
    rep = runs / REPORT_DIR
    for f in (TABLE3_CSV, TABLE3_MD, TABLE3_TEX, REPORT_MD, f"{FIG5_STEM}.png", f"{FIG5_STEM}.pdf"):
        assert (rep / f).stat().st_size > 0, f
    t3 = pd.read_csv(rep / TABLE3_CSV)
    assert t3.scenario.tolist() == ["scenario1"] and "seed1" in t3.mg_runs[0]
    # each side names its runs' blocks: the clone's, and "?" for fake runs without a config.json
    assert t3.mg_block[0].split(";") == [
        "?" if r.endswith("seed0") else "warm-mg" for r in t3.mg_runs[0].split(";")
    ]
    assert t3.mmdp_block[0] == "?"
    per_scenario = pd.read_csv(rep / "scenario1" / TABLE3_CSV)  # what results/ keeps per scenario
    assert (per_scenario.mg_block[0], per_scenario.mmdp_block[0]) == (t3.mg_block[0], t3.mmdp_block[0])
    assert "| scenario1 |" in (rep / TABLE3_MD).read_text()
    assert r"\begin{tabular}" in (rep / TABLE3_TEX).read_text()
    text = (rep / REPORT_MD).read_text()
    assert "critical states" in text
    began = next(line for line in text.splitlines() if line.startswith("- how the MG runs began"))
    assert f"{clone}: a behaviour clone of greedy (accuracy 0.900" in began
    assert "seed0: not recorded" in began  # a fake run folder has no config.json
    assert (rep / "scenario1" / BEHAVIOUR_CSV).exists()
    assert list((rep / "scenario1").glob("spider_high_*.png"))
    # recompute from the stored per-episode returns: worst of the MG seeds, per state
    mg = [load_evaluation(runs / "scenario1" / "mg" / seed_folder(s) / EVAL_DIR) for s in (0, 1)]
    mm = load_evaluation(runs / "scenario1" / "mmdp" / "seed0" / EVAL_DIR)
    pick = np.stack([e.returns.mean(1) for e in mg]).argmin(0)
    worst = np.stack([e.returns for e in mg])[pick, np.arange(3)]
    res = compute_poa(worst, mm.returns, mm.centers, ci="bootstrap", n_boot=100)
    for k in ("epoa", "epoa_ratio_of_means", "dpoa_mean", "dpoa_std", "dpoa_max", "epoa_ci_low"):
        assert t3.loc[0, k] == pytest.approx(res.summary[k], rel=1e-5, abs=1e-6), k
    # one row per MG seed against the same MMDP side; per state the worst seed bounds each seed's
    # sPoA from above and the best from below, so ePoA >= every seed's ePoA >= ePoS
    seeds = pd.read_csv(rep / TABLE3_SEEDS_CSV)
    assert [Path(r).name for r in seeds.mg_run] == ["seed0", "seed1"]
    for k, e in enumerate(mg):
        one = compute_poa(e.returns, mm.returns, mm.centers, ci="bootstrap", n_boot=100).summary
        assert seeds.loc[k, "epoa"] == pytest.approx(one["epoa"], rel=1e-5, abs=1e-6)
    assert t3.loc[0, "epos"] - 1e-9 <= seeds.epoa.min() <= seeds.epoa.max() <= t3.loc[0, "epoa"] + 1e-9
    assert "- equilibria found (2 MG seeds" in text
    # --single pairs the lowest seeds for Table 3, yet every MG seed keeps its own row
    assert (
        report_main(["--runs", str(runs), "--bootstrap", "100", "--behaviour-episodes", "4", "--single"]) == 0
    )
    t3 = pd.read_csv(rep / TABLE3_CSV)
    assert [Path(r).name for r in t3.mg_runs[0].split(";")] == ["seed0"]
    seeds = pd.read_csv(rep / TABLE3_SEEDS_CSV)
    assert [Path(r).name for r in seeds.mg_run] == ["seed0", "seed1"]
    assert seeds.loc[0, "epoa"] == pytest.approx(t3.loc[0, "epoa"], rel=1e-5, abs=1e-6)


def test_report_errors(tmp_path):
    assert report_main(["--runs", str(tmp_path / "none")]) == 2
    (tmp_path / "r" / "scenario1").mkdir(parents=True)
    assert report_main(["--runs", str(tmp_path / "r")]) == 2
