"""The sPoA predictor: metrics on hand-made inputs, the held-out split, learning a known signal,
fit/predict round trip without pickle, and the critic baseline on a tiny trained MMDP run."""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from agents.inference.baselines import make_baseline
from evaluation.predictor.command import main as predictor_main
from evaluation.predictor.command import train_net
from evaluation.predictor.data import DescriptorLinear, StateData, critic_values
from evaluation.predictor.metrics import (
    critical_scores,
    error_budget,
    group_folds,
    group_split,
    mae,
    spearman,
    spearman_ceiling,
)
from evaluation.predictor.model import flush_denormals, predict_spoa
from evaluation.states.evaluate import main as states_main
from evaluation.states.sampling import sample_states
from wildfire import BatchedWildfire, GameStates, load_scenario, parallel_env

from helpers import fake_run

torch.set_num_threads(1)
CFG = load_scenario("scenario1")


def test_metrics_on_hand_made_inputs():
    assert mae([1, 2, 3], [1, 1, 5]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    # ranks (1, 2, 3, 4) against (1, 3, 2, 4): 1 - 6 * sum(d^2) / (n (n^2 - 1)) = 1 - 6 * 2 / 60
    assert spearman([1, 2, 3, 4], [1, 3, 2, 4]) == pytest.approx(0.8)
    # ties share the mean rank: (1, 2.5, 2.5, 4) against (1, 2, 3, 4)
    r = np.array([1, 2.5, 2.5, 4])
    expect = np.corrcoef(r, [1, 2, 3, 4])[0, 1]
    assert spearman([0, 5, 5, 9], [1, 2, 3, 4]) == pytest.approx(expect)
    assert math.isnan(spearman([1, 1, 1], [1, 2, 3]))
    s = critical_scores([1.5, 0.9, 1.3, 1.25], [True, True, False, False], epoa=1.2)
    assert s == {"recall": 0.5, "precision": pytest.approx(1 / 3), "n_critical": 2, "n_called": 3}
    assert math.isnan(critical_scores([1.0], [False], 2.0)["precision"])


def test_spearman_ceiling_is_what_the_truth_scores_against_noisy_answers():
    # truth T, Monte Carlo answers y = T + se * z with known se: the ceiling, estimated from (y, se)
    # alone, must match spearman(T, y). Tolerance: 3 * sqrt(2) * (1 - rho^2) / sqrt(n - 3), three SEs
    # of the difference of two correlation estimates of n rows (Fisher's SE of r times 1 - rho^2)
    rng = np.random.default_rng(0)
    n = 2000
    truth = 0.5 * rng.standard_normal(n)
    se = rng.uniform(0.1, 0.6, n)
    y = truth + se * rng.standard_normal(n)
    real = spearman(truth, y)
    assert spearman_ceiling(y, se) == pytest.approx(
        real, abs=3 * math.sqrt(2) * (1 - real**2) / math.sqrt(n - 3)
    )
    # rows without a standard error are left out; exact answers leave a ceiling of 1; pure noise: none
    assert spearman_ceiling(np.append(y, 5.0), np.append(se, np.inf)) == spearman_ceiling(y, se)
    assert spearman_ceiling(y, np.zeros(n)) == pytest.approx(1.0)
    assert math.isnan(spearman_ceiling(se * rng.standard_normal(n), 2 * se))


def test_error_budget_is_the_error_at_which_the_ranking_falls_to_the_target():
    # normal answers y (SD s_y) and normal errors (SD b): Pearson r = s_y / sqrt(s_y^2 + b^2) and
    # Spearman = (6 / pi) asin(r / 2). The bisection's mean of `reps` Spearman draws has SE about
    # (1 - rho^2) / sqrt((n - 3) reps): three of them, on the exact formula at the returned budget
    rng = np.random.default_rng(5)
    n, reps = 2000, 50
    y = 0.3 * rng.standard_normal(n)
    tol = 3 * (1 - 0.9**2) / math.sqrt((n - 3) * reps)
    b = error_budget(y, 0.9, reps=reps)
    r = y.std() / math.sqrt(y.std() ** 2 + b**2)
    assert 6 / math.pi * math.asin(r / 2) == pytest.approx(0.9, abs=tol)
    # fresh noise draws at the budget score the target too (the SEs of both means, three of them)
    fresh = np.mean([spearman(y + b * rng.standard_normal(n), y) for _ in range(200)])
    assert fresh == pytest.approx(
        0.9, abs=3 * (1 - 0.9**2) / math.sqrt(n - 3) * math.sqrt(1 / reps + 1 / 200)
    )
    # a looser target allows a larger error; twice the spread allows twice the error
    assert error_budget(y, 0.7, reps=reps) > b
    assert error_budget(2 * y, 0.9, reps=reps) == pytest.approx(2 * b, rel=1e-3)
    assert math.isnan(error_budget(np.ones(10), 0.9)) and math.isnan(error_budget(y, 1.0))


def test_heldout_metrics_report_the_ceiling_overall_and_by_step():
    from evaluation.predictor.command import heldout_metrics

    rng = np.random.default_rng(1)
    n = 400
    truth, se = 0.4 * rng.standard_normal(n), rng.uniform(0.05, 0.3, n)
    log_spoa = truth + se * rng.standard_normal(n)
    rows = pd.DataFrame(
        {
            "t": np.repeat([0, 10], n // 2),
            "spoa": np.exp(log_spoa),
            "se_log_spoa": se,
            "critical": False,
            "pred_spoa": np.exp(truth),
            "linear_spoa": 1.0,
            "v_mg": -1.0,
            "v_mmdp": -1.0,
            "pred_v_mg": -1.0,
            "pred_v_mmdp": -1.0,
            "linear_v_mmdp": -1.0,
        }
    )
    m = heldout_metrics(rows, epoa=1.2)
    assert m["spoa_spearman_ceiling"] == spearman_ceiling(log_spoa, se)
    budget = m["spoa_error_budget"]
    assert budget["allowed_log_error_sd"] == error_budget(log_spoa, budget["target_spearman"])
    assert budget["predictor_log_error_sd"] == pytest.approx(np.std(truth - log_spoa))
    late = rows.t == 10
    assert m["spoa_by_step"][1]["spearman_ceiling"] == spearman_ceiling(log_spoa[late], se[late])
    # a predictor that knows the truth scores about the ceiling (tolerance as in the test above)
    rho = m["spoa"]["predictor"]["spearman"]
    assert rho == pytest.approx(
        m["spoa_spearman_ceiling"], abs=3 * math.sqrt(2) * (1 - rho**2) / math.sqrt(n - 3)
    )


def test_group_split_holds_out_whole_initial_fires():
    rng = np.random.default_rng(0)
    groups = rng.integers(0, 6, size=(200, 2))
    held = group_split(groups, 0.25, seed=3)
    train_fires = {tuple(g) for g in groups[~held].tolist()}
    test_fires = {tuple(g) for g in groups[held].tolist()}
    assert train_fires and test_fires and not train_fires & test_fires
    assert len(test_fires) == math.ceil(0.25 * len(train_fires | test_fires))
    assert (group_split(groups, 0.25, seed=3) == held).all()
    assert not (group_split(groups, 0.25, seed=4) == held).all()
    with pytest.raises(ValueError, match="test_fraction"):
        group_split(groups, 1.0, 0)


def test_group_folds_hold_out_every_fire_once():
    rng = np.random.default_rng(0)
    groups = rng.integers(0, 6, size=(300, 2))  # up to 36 distinct fires
    fold = group_folds(groups, 5, seed=2)
    fires_of = [{tuple(g) for g in groups[fold == k].tolist()} for k in range(5)]
    n_fires = len({tuple(g) for g in groups.tolist()})
    assert sum(len(f) for f in fires_of) == n_fires  # disjoint, and every fire in one fold
    assert max(map(len, fires_of)) - min(map(len, fires_of)) <= 1
    assert (group_folds(groups, 5, seed=2) == fold).all() and not (
        group_folds(groups, 5, seed=3) == fold
    ).all()
    for k in (1, n_fires + 1):
        with pytest.raises(ValueError, match=f"folds = {k}"):
            group_folds(groups, k, 0)


def test_training_reads_subnormal_floats_as_zero_and_restores_the_default():
    tiny = torch.tensor([1e-40])  # below float32's smallest normal (1.2e-38)
    with flush_denormals():
        assert (tiny * 1.0).item() == 0.0
    assert (tiny * 1.0).item() > 0.0


def _synthetic(n_states: int) -> StateData:
    """Random-play states whose 'values' are a known function of the fire: the predictor must
    recover the ordering of sPoA = 1 + burning / 50 on fires it never saw."""
    pol = {"mg": make_baseline("random", CFG), "mmdp": make_baseline("still", CFG)}
    s, _ = sample_states(pol, CFG, n_states, [0, 6, 12, 20], seed=1, batch_size=64)
    burning = (s.states.trees == 1).sum(axis=(1, 2)).astype(float)
    v_mm = -0.5 * burning - 1.0
    spoa = 1.0 + burning / 50.0
    k = len(s)
    return StateData(s.states, s.origin, v_mm * spoa, v_mm, spoa, spoa > 1.4, np.ones(k, bool))


def test_the_network_learns_a_known_signal_on_held_out_fires():
    data = _synthetic(240)
    held = group_split(data.origin, 0.25, seed=0)
    tr, te = data.take(~held), data.take(held)
    net, log = train_net(CFG, tr, seed=0, epochs=60)
    from evaluation.predictor.model import SpoaPredictor

    pred = SpoaPredictor([net], CFG, {"epoa": 1.4}).predict(te.states)
    # a Spearman of 0.9 on ~60 states is far above chance (its null std is 1/sqrt(n - 1) ~ 0.13)
    assert spearman(pred["spoa"], te.spoa) > 0.9
    lin = DescriptorLinear(CFG).fit(tr.states, tr.targets(CFG)).predict(te.states)
    assert spearman(np.exp(lin[:, 2]), te.spoa) > 0.9  # burning is a descriptor: linear finds it too
    assert log["best_epoch"] <= log["epochs_run"]


def _states(mg, mm, out, n: int, seed: int):
    argv = [
        "--mg",
        str(mg),
        "--mmdp",
        str(mm),
        "--states",
        str(n),
        "--episodes",
        "4",
        "--steps",
        "0,4,8",
        "--bootstrap",
        "50",
        "--seed",
        str(seed),
        "--quiet",
        "--out",
        str(out),
    ]
    assert states_main(argv) == 0
    return out


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    root = tmp_path_factory.mktemp("pred")
    mg = fake_run(root / "mg", load_scenario("scenario1", setting="mg"), seed=0)
    mm = fake_run(root / "mmdp", load_scenario("scenario1", setting="mmdp"), seed=1, kind="shared")
    return root, mg, mm


@pytest.fixture(scope="module")
def states_folder(pair):
    root, mg, mm = pair
    return _states(mg, mm, root / "states", 60, 0)


def test_training_only_states_are_trained_on_but_never_scored(pair, states_folder, tmp_path):
    root, mg, mm = pair
    extra = _states(mg, mm, root / "extra", 40, 7)
    model = tmp_path / "model"
    argv = [
        "fit",
        "--states",
        str(states_folder),
        "--train-states",
        str(extra),
        "--epochs",
        "2",
        "--ensemble",
        "1",
        "--no-critic",
        "--out",
        str(model),
    ]
    assert predictor_main(argv) == 0
    conf = json.loads((model / "predictor.json").read_text())
    metrics = json.loads((model / "metrics.json").read_text())
    held = {tuple(c) for c in conf["held_out_fires"]}
    origins = {}
    for name, folder in (("scored", states_folder), ("extra", extra)):
        with np.load(folder / "states.npz") as z:
            origins[name] = [tuple(c) in held for c in z["origin"].tolist()]
    # held-out fires are drawn from the scored folder; their states in either folder are not trained on
    assert held and sum(origins["scored"]) == conf["test_rows"] == metrics["heldout_states"]
    assert sum(origins["extra"]) > 0  # the training-only folder reaches some held-out fires too
    n_train = sum(not h for h in origins["scored"]) + sum(not h for h in origins["extra"])
    assert conf["train_rows"] == n_train - conf["dropped_non_finite"]
    assert conf["train_only_sources"] == [str(extra)]
    assert len(pd.read_csv(model / "heldout.csv")) == conf["test_rows"]


def test_a_learning_curve_point_trains_on_a_share_of_the_fires_and_scores_the_same_rows(
    states_folder, tmp_path
):
    runs = {}
    for share in (1.0, 0.5):
        model = tmp_path / f"share{share}"
        argv = [
            "fit",
            "--states",
            str(states_folder),
            "--epochs",
            "2",
            "--ensemble",
            "1",
            "--no-critic",
            "--train-fire-fraction",
            str(share),
            "--out",
            str(model),
        ]
        assert predictor_main(argv) == 0
        conf = json.loads((model / "predictor.json").read_text())
        runs[share] = conf, pd.read_csv(model / "heldout.csv")
        assert json.loads((model / "metrics.json").read_text())["train_fire_fraction"] == share
    (full, full_rows), (half, half_rows) = runs[1.0], runs[0.5]
    assert half["held_out_fires"] == full["held_out_fires"] and len(half_rows) == len(full_rows)
    # the same held-out states, scored against the same answers; fewer (whole) fires trained on
    pd.testing.assert_frame_equal(
        half_rows[["origin_x", "origin_y", "t", "spoa"]], full_rows[["origin_x", "origin_y", "t", "spoa"]]
    )
    assert 0 < half["train_rows"] < full["train_rows"]


def test_thin_fires_keeps_whole_fires_and_nests_the_shares():
    from evaluation.predictor.command import thin_fires

    data = _synthetic(400)
    rows = np.ones(len(data), bool)
    fires = {tuple(c) for c in data.origin.tolist()}
    kept = {f: thin_fires(data, rows, f, seed=0) for f in (0.25, 0.5, 1.0)}
    assert kept[1.0].all()
    for f in (0.25, 0.5):
        kept_fires = {tuple(c) for c in data.origin[kept[f]].tolist()}
        dropped = {tuple(c) for c in data.origin[~kept[f]].tolist()}
        assert not kept_fires & dropped  # whole fires in or out
        assert len(dropped) == math.ceil((1 - f) * len(fires))
    assert not (kept[0.25] & ~kept[0.5]).any()  # the smaller share's fires are among the larger's
    some = rows.copy()
    some[: len(some) // 2] = False
    assert not (thin_fires(data, some, 0.5, 0) & ~some).any()  # never adds a row


def test_cross_validation_scores_every_scored_state_once(states_folder, tmp_path):
    model = tmp_path / "model"
    argv = [
        "fit",
        "--states",
        str(states_folder),
        "--folds",
        "3",
        "--epochs",
        "2",
        "--ensemble",
        "1",
        "--no-critic",
        "--out",
        str(model),
    ]
    assert predictor_main(argv) == 0
    conf = json.loads((model / "predictor.json").read_text())
    metrics = json.loads((model / "metrics.json").read_text())
    rows = pd.read_csv(model / "heldout.csv")
    with np.load(states_folder / "states.npz") as z:
        n_scored = len(z["t"])
    assert (
        len(rows) == metrics["heldout_states"] == conf["test_rows"] == n_scored - conf["dropped_non_finite"]
    )
    assert conf["train_rows"] == len(rows)  # the saved predictor learned from every fire
    fires = [{tuple(c) for c in f} for f in conf["fold_fires"]]
    assert len(fires) == 3 and sum(map(len, fires)) == len(set().union(*fires)) == metrics["heldout_fires"]
    for k, f in enumerate(fires):  # each fold's rows are the states of its fires
        assert set(zip(rows.origin_x[rows.fold == k], rows.origin_y[rows.fold == k], strict=True)) == f
    assert [f["fold"] for f in metrics["per_fold"]] == [0, 1, 2]
    pooled = spearman(rows.pred_spoa, rows.spoa)
    assert metrics["spoa"]["predictor"]["spearman"] == pytest.approx(pooled, abs=1e-5)
    by = {r["t"]: r for r in metrics["spoa_by_step"]}
    assert sorted(by) == [0, 4, 8] and sum(r["states"] for r in by.values()) == len(rows)
    late = rows[rows.t == 8]
    assert by[8]["spearman"] == pytest.approx(spearman(late.pred_spoa, late.spoa), abs=1e-4)
    # heldout.csv keeps each answer's standard error, which the Spearman ceiling is computed from
    assert np.isfinite(rows.se_log_spoa).all() and "spoa_spearman_ceiling" in metrics
    with np.load(states_folder / "states.npz") as z:
        states = GameStates(z["trees"], z["positions"], z["t"])
    assert np.isfinite(predict_spoa(model, states)).all()
    from evaluation.report.states_section import predictor_lines

    lines = predictor_lines(metrics)
    assert any(x.startswith("- Spearman ceiling ") for x in lines)
    assert any(x.startswith("- error budget: a Spearman of 0.9") for x in lines)
    assert "cross-validated by fire in 3 folds" in lines[0] and any(
        "by step" in x and "8: " in x for x in lines
    )


def test_fit_predict_round_trip_without_pickle(states_folder, tmp_path, monkeypatch):
    model = tmp_path / "model"
    assert (
        predictor_main(
            ["fit", "--states", str(states_folder), "--epochs", "3", "--ensemble", "2", "--out", str(model)]
        )
        == 0
    )
    conf = json.loads((model / "predictor.json").read_text())
    metrics = json.loads((model / "metrics.json").read_text())
    assert set(metrics["spoa"]) == {"predictor", "descriptor_linear"}
    assert metrics["v_mmdp"]["mmdp_critic"] is None  # a fake run has no SB3 model
    # the held-out rows are exactly the states of the held-out fires, none of them trained on
    with np.load(states_folder / "states.npz") as z:
        origin = z["origin"]
    held = {tuple(c) for c in conf["held_out_fires"]}
    n_held = sum(tuple(c) in held for c in origin.tolist())
    assert n_held == conf["test_rows"] == metrics["heldout_states"] > 0
    assert conf["train_rows"] == len(origin) - n_held - conf["dropped_non_finite"]
    heldout = pd.read_csv(model / "heldout.csv")
    assert {tuple(c) for c in heldout[["origin_x", "origin_y"]].to_numpy().tolist()} <= held

    def refuse(*a, **k):
        raise AssertionError("the predictor's files must load without unpickling")

    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(torch, "load", refuse)
    with np.load(states_folder / "states.npz") as z:
        states = GameStates(z["trees"], z["positions"], z["t"])
    direct = predict_spoa(model, states)
    assert direct.shape == (len(states),) and np.isfinite(direct).all() and (direct > 0).all()
    out = tmp_path / "pred.csv"
    assert (
        predictor_main(
            [
                "predict",
                "--model",
                str(model),
                "--states",
                str(states_folder / "states.npz"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    np.testing.assert_allclose(pd.read_csv(out).spoa, direct, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["fit", "--states", "nowhere", "--out", "OUT"], "no finished states evaluation"),
        (["fit", "--states", "S", "--initial-mg", "x", "--out", "OUT"], "--initial-mg and --initial-mmdp"),
        (["fit", "--states", "S", "--test-fraction", "0", "--out", "OUT"], "--test-fraction = 0.0"),
        (["fit", "--states", "S", "--folds", "1", "--out", "OUT"], "--folds = 1"),
        (
            ["fit", "--states", "S", "--train-fire-fraction", "0", "--out", "OUT"],
            "--train-fire-fraction = 0.0",
        ),
        (["fit", "--states", "S", "--folds", "999", "--out", "OUT"], "folds = 999 is invalid"),
        (
            ["predict", "--model", "nowhere", "--states", "S/states.npz", "--out", "OUT/p.csv"],
            "predictor folder",
        ),
    ],
)
def test_predictor_cli_refuses_bad_input(states_folder, tmp_path, capsys, argv, message):
    argv = [
        a.replace("OUT", str(tmp_path / "o")).replace("S", str(states_folder))
        if a in ("OUT", "S") or a.startswith(("OUT/", "S/"))
        else a
        for a in argv
    ]
    assert predictor_main(argv) == 2
    assert message in capsys.readouterr().err


def test_critic_baseline_reads_the_sb3_value_of_each_agents_observation(tiny_runs):
    run = tiny_runs / "scenario1" / "mmdp" / "seed0"
    cfg = load_scenario("scenario1", setting="mmdp")
    sim = BatchedWildfire(cfg, batch_size=3, seed=2)
    for _ in range(5):
        sim.step(np.random.default_rng(1).integers(0, 5, (3, 2)))
    states = sim.snapshot()
    mine = critic_values(run, cfg, states)
    from agents.learners.algos import algo_class

    model = algo_class("ppo").load(run / "model.zip", device="cpu")
    env = parallel_env(cfg, setting="mmdp")  # an independent route to the observations
    for k in range(3):
        st = states.take([k])
        obs, _ = env.reset(
            options={"state": {"trees": st.trees[0], "positions": st.positions[0], "t": int(st.t[0])}}
        )
        o = torch.from_numpy(np.stack([obs[a] for a in env.possible_agents]))
        with torch.no_grad():
            v = model.policy.predict_values(o).numpy().ravel()
        assert mine[k] == pytest.approx(float(v.mean()), rel=1e-5, abs=1e-6)


def test_ensemble_members_trained_in_processes_equal_the_serial_ones():
    from evaluation.predictor.command import train_members

    data = _synthetic(80)
    serial = train_members(CFG, data, [0, 1000], epochs=3, workers=1)
    forked = train_members(CFG, data, [0, 1000], epochs=3, workers=2)
    for (a, la), (b, lb) in zip(serial, forked, strict=True):
        assert la == lb
        for (k, x), y in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
            assert torch.equal(x, y), k


def test_noise_weights_of_the_spoa_loss():
    from evaluation.predictor.command import spoa_weights
    from evaluation.predictor.data import se_log_ratio

    se = se_log_ratio(
        np.array([-10.0, -4.0, -1.0]),
        np.array([-5.0, -2.0, 0.0]),
        np.array([1.0, 0.4, 0.1]),
        np.array([0.5, 0.2, 0.1]),
    )
    np.testing.assert_allclose(se[:2], [math.sqrt(0.02), math.sqrt(0.02)])
    assert se[2] == np.inf  # V_MMDP = 0: no finite log sPoA
    d = _synthetic(14)
    d.se_log_spoa = np.r_[np.full(len(d) - 2, 0.1), 0.3, np.inf]
    w = spoa_weights(d)
    assert w.mean() == pytest.approx(1.0) and w[-1] == 0.0
    # 1 / (se^2 + median se^2): a state three times as noisy weighs (0.01 + 0.01) / (0.09 + 0.01)
    assert w[-2] / w[0] == pytest.approx(0.02 / 0.10)


def test_a_killed_cross_validation_resumes_from_its_finished_folds(states_folder, tmp_path, monkeypatch):
    import evaluation.predictor.command as predictor

    model = tmp_path / "model"
    argv = [
        "fit",
        "--states",
        str(states_folder),
        "--folds",
        "3",
        "--epochs",
        "2",
        "--ensemble",
        "1",
        "--no-critic",
        "--out",
        str(model),
    ]
    assert predictor_main(argv) == 0
    first = json.loads((model / "metrics.json").read_text())
    calls = []
    real = predictor.train_members
    monkeypatch.setattr(predictor, "train_members", lambda *a, **k: calls.append(len(a[1])) or real(*a, **k))
    (model / "folds" / "fold1.json").unlink()  # killed while fold 1 was training
    assert predictor_main(argv) == 0
    assert len(calls) == 2  # fold 1 again, then the last fit on every fire
    again = json.loads((model / "metrics.json").read_text())
    assert again["heldout_states"] == first["heldout_states"]
    assert again["spoa"]["predictor"]["spearman"] == pytest.approx(
        first["spoa"]["predictor"]["spearman"], abs=1e-9
    )
    # other settings (here: more epochs) retrain every fold
    calls.clear()
    assert predictor_main([*argv[:-2], "--epochs", "3", "--out", str(model)]) == 0
    assert len(calls) == 4


def test_a_fold_key_never_vouches_for_rows_of_another_fit(tmp_path, monkeypatch):
    import evaluation.predictor.command as predictor

    first = pd.DataFrame({"spoa": [1.0, 1.5, 2.0]})
    predictor.keep_fold(tmp_path, 0, "K1", first)
    pd.testing.assert_frame_equal(predictor.kept_fold(tmp_path, 0, "K1"), first)
    assert predictor.kept_fold(tmp_path, 0, "K2") is None
    # a fit with another key, killed after its rows were written and before its key
    real, writes = predictor.atomic_write_text, []

    def killed_after_rows(path, text):
        if Path(path).suffix == ".json":
            raise KeyboardInterrupt
        writes.append(path)
        real(path, text)

    monkeypatch.setattr(predictor, "atomic_write_text", killed_after_rows)
    with pytest.raises(KeyboardInterrupt):
        predictor.keep_fold(tmp_path, 0, "K2", pd.DataFrame({"spoa": [9.0]}))
    assert writes and predictor.kept_fold(tmp_path, 0, "K1") is None
    monkeypatch.undo()
    # rows that do not match the count their key recorded are not taken either
    predictor.keep_fold(tmp_path, 1, "K1", first)
    (tmp_path / "folds" / "fold1.csv").write_text("spoa\n1.0\n")
    assert predictor.kept_fold(tmp_path, 1, "K1") is None
