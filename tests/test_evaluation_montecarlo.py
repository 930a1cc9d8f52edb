"""Monte Carlo evaluation: Hoeffding's M, returns, agreement with the PettingZoo env, resumption, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from agents.inference.baselines import make_baseline
from agents.run_folder import EVAL_DIR
from evaluation.montecarlo.episodes import evaluate_states, plan_units
from evaluation.montecarlo.evaluate import main as evaluate_main
from evaluation.montecarlo.folder_names import EVAL_FILE, PARTS_DIR
from evaluation.montecarlo.hoeffding import hoeffding_episodes, return_range
from evaluation.montecarlo.store import combine_evaluations, load_evaluation, run_evaluation
from wildfire import load_scenario, parallel_env

from helpers import fake_run

torch.set_num_threads(1)
CFG = load_scenario("scenario1")


def test_hoeffding_m_and_range():
    assert return_range(CFG) == 0.5 * (225 - 9)
    plan = hoeffding_episodes(CFG, epsilon=2.0, delta=0.05)
    assert plan.episodes == math.ceil(108**2 * math.log(2 / 0.05) / (2 * 4.0))
    assert "M = " in plan.describe()
    assert hoeffding_episodes(CFG, 2.0, 0.05, "all-states").episodes > plan.episodes
    d0 = hoeffding_episodes(CFG, 2.0, 0.05, "d0-mean").episodes
    assert d0 == math.ceil(108**2 * math.log(2 / 0.05) / (2 * 4.0 * 169))
    with pytest.raises(ValueError):
        hoeffding_episodes(CFG, 0.0, 0.05)


def test_plan_units_cover_everything_once():
    for s, m, b in [(5, 7, 20), (3, 50, 16), (4, 16, 16), (1, 1, 1)]:
        seen = np.zeros((s, m), int)
        for u in plan_units(s, m, b):
            assert u.size <= max(b, m if m < b else b)
            seen[list(u.states), u.e0 : u.e1] += 1
        assert (seen == 1).all()


def test_undiscounted_return_counts_every_ignition():
    cfg = CFG.replace(gamma=1.0)
    st = evaluate_states(
        make_baseline("random", cfg), cfg, 40, seed=3, centers=[(7, 7), (2, 11)], batch_size=64
    )
    # G = -0.5 * ignitions = -0.5 * (trees no longer healthy - initial fire); for terminated games
    # no tree burns at the end, so ignitions = burnt - 9
    term = st.terminated
    assert term.any()
    np.testing.assert_allclose(st.returns[term], -0.5 * (st.burnt[term] - 9.0))
    assert (st.length[~term] == cfg.horizon).all()


def _env_returns(cfg, center, episodes, seed, policy_name):
    env = parallel_env(cfg, setting="mmdp")
    rng = np.random.default_rng(seed + 1000)
    out = []
    for e in range(episodes):
        env.reset(seed=seed * 100000 + e, options={"fire_center": center})
        g, disc, done = 0.0, 1.0, False
        while not done:
            acts = {a: (0 if policy_name == "still" else int(rng.integers(5))) for a in env.agents}
            _, rew, term, trunc, info = env.step(acts)
            g += disc * next(iter(info.values()))["social_reward"]
            disc *= cfg.gamma
            done = all(term.values()) or all(trunc.values())
        out.append(g)
    return np.asarray(out)


@pytest.mark.parametrize("name", ["still", "random"])
def test_mc_matches_independent_env_loop(name):
    """|mean_batched - mean_env| <= 5 * sqrt(s1^2/m1 + s2^2/m2) per state (5-sigma, two-sample)."""
    centers = [(7, 7), (1, 12)]
    st = evaluate_states(make_baseline(name, CFG), CFG, 400, seed=11, centers=centers, batch_size=800)
    for k, c in enumerate(centers):
        ref = _env_returns(CFG, c, 120, seed=5 + k, policy_name=name)
        a = st.returns[k]
        bound = 5 * math.sqrt(a.var(ddof=1) / a.size + ref.var(ddof=1) / ref.size)
        assert abs(a.mean() - ref.mean()) <= bound, (c, a.mean(), ref.mean(), bound)


def test_resume_gives_identical_numbers(tmp_path):
    pol = make_baseline("random", CFG)
    centers = [(7, 7), (1, 1), (13, 13), (5, 9)]
    full = run_evaluation(pol, CFG, tmp_path / "full", 30, seed=4, batch_size=64, centers=centers)
    part = tmp_path / "part"
    run_evaluation(pol, CFG, part, 30, seed=4, batch_size=64, centers=centers, stop_after_units=1)
    assert not json.loads((part / EVAL_FILE).read_text())["complete"]
    assert len(list((part / PARTS_DIR).glob("unit_*.npz"))) == 1
    with pytest.raises(ValueError, match="not finished"):
        load_evaluation(part)
    run_evaluation(pol, CFG, part, 30, seed=4, batch_size=64, centers=centers)
    a, b = load_evaluation(full), load_evaluation(part)
    np.testing.assert_array_equal(a.returns, b.returns)
    np.testing.assert_array_equal(a.burnt, b.burnt)
    assert a.values.equals(b.values)
    with pytest.raises(ValueError, match="other settings"):
        run_evaluation(pol, CFG, part, 30, seed=5, batch_size=64, centers=centers)


def test_state_numbers_do_not_depend_on_other_states():
    pol = make_baseline("random", CFG)
    both = evaluate_states(pol, CFG, 32, seed=2, centers=[(7, 7), (3, 3)], batch_size=32)
    one = evaluate_states(pol, CFG, 32, seed=2, centers=[(7, 7)], batch_size=32)
    np.testing.assert_array_equal(both.returns[0], one.returns[0])


def test_cli_run_folder_baseline_combine_and_errors(tmp_path, capsys):
    run = fake_run(tmp_path / "runs" / "scenario1" / "mg" / "seed0", CFG)
    args = ["--scenario", "scenario1", "--episodes", "8", "--states", "7,7;2,2", "--quiet"]
    assert evaluate_main([*args, "--policy", str(run)]) == 0
    ev = load_evaluation(run / EVAL_DIR)
    assert list(ev.values.columns[:5]) == ["x", "y", "mean", "std", "n"]
    assert ev.returns.shape == (2, 8) and ev.meta["policy"]["type"] == "run"
    out = tmp_path / "still"
    assert evaluate_main([*args, "--policy", "still", "--out", str(out)]) == 0
    best = combine_evaluations([run / EVAL_DIR, out], "best", tmp_path / "best")
    b = load_evaluation(best)
    m = np.maximum(ev.returns.mean(1), load_evaluation(out).returns.mean(1))
    np.testing.assert_allclose(b.returns.mean(1), m)
    assert "source" in b.values.columns
    # errors before any work
    assert evaluate_main([*args, "--policy", "still", "--out", str(out), "--episodes", "0"]) == 2
    assert evaluate_main(["--scenario", "nope", "--policy", "still", "--episodes", "3"]) == 2
    assert evaluate_main(["--scenario", "scenario2", "--policy", str(run), "--episodes", "3"]) == 2
    assert evaluate_main(["--scenario", "scenario1", "--policy", str(tmp_path), "--episodes", "3"]) == 2
    assert evaluate_main([*args, "--policy", "still", "--out", str(out), "--seed", "9"]) == 2
    err = capsys.readouterr().err
    assert "not 'scenario2'" in err and "not a run folder" in err and "other settings" in err


def test_worker_processes_give_the_same_numbers(tmp_path):
    """Units carry their own random streams: 2 forked workers reproduce a 1-process run exactly."""
    pol = make_baseline("random", CFG)
    centers = [(7, 7), (1, 1), (13, 13), (5, 9)]
    one = run_evaluation(pol, CFG, tmp_path / "one", 20, seed=3, batch_size=32, centers=centers)
    two = run_evaluation(pol, CFG, tmp_path / "two", 20, seed=3, batch_size=32, centers=centers, workers=2)
    a, b = load_evaluation(one), load_evaluation(two)
    np.testing.assert_array_equal(a.returns, b.returns)
    np.testing.assert_array_equal(a.length, b.length)


def test_a_moved_runs_folder_resumes_its_evaluation_and_is_found_again(tmp_path):
    """An evaluation records its run's absolute folder. Moving the runs folder (to another disk or
    machine) must not make a half-done evaluation "of other settings", and readers of a finished one
    find the run where it lies now, by its weights. Another policy in the folder is still refused."""
    import shutil

    from evaluation.montecarlo.policies import build_policy, check_policy_spec, recorded_run

    def evaluate(run, **kw):
        _, info = check_policy_spec(str(run), None)
        pol = build_policy(str(run), CFG)
        return run_evaluation(
            pol,
            CFG,
            run / EVAL_DIR,
            8,
            seed=1,
            policy_info=info,
            batch_size=8,
            centers=[(7, 7), (2, 2)],
            **kw,
        )

    rel = "runs/scenario1/mg/seed0"
    first = fake_run(tmp_path / "a" / rel, CFG)
    assert len(plan_units(2, 8, 8)) == 2
    evaluate(first, stop_after_units=1)
    shutil.move(tmp_path / "a", tmp_path / "b")
    moved = tmp_path / "b" / rel
    evaluate(moved)  # resumes rather than refusing a changed path
    ev = load_evaluation(moved / EVAL_DIR)
    assert ev.meta["complete"] and ev.meta["policy"]["path"] == str(moved.resolve())
    shutil.move(tmp_path / "b", tmp_path / "c")
    again = tmp_path / "c" / rel
    assert recorded_run(load_evaluation(again / EVAL_DIR).meta["policy"], again / EVAL_DIR) == again.resolve()
    evaluate(again)  # finished: nothing to do but record where the run lies now
    assert load_evaluation(again / EVAL_DIR).meta["policy"]["path"] == str(again.resolve())
    np.testing.assert_array_equal(load_evaluation(again / EVAL_DIR).returns, ev.returns)
    # other weights in the folder: not the evaluated policy, neither to resume nor to read back
    fake_run(again, CFG, seed=5)
    with pytest.raises(ValueError, match="policy differ"):
        evaluate(again)
    with pytest.raises(FileNotFoundError, match="holds the weights"):
        recorded_run(load_evaluation(again / EVAL_DIR).meta["policy"], again / EVAL_DIR)
