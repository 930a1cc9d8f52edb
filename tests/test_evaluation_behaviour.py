"""Each Sec. V.C behaviour metric on hand-built trajectories with known values."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.inference.baselines import make_baseline
from agents.run_folder import EVAL_DIR, seed_folder
from evaluation.report.behaviour import (
    METRICS,
    Trajectories,
    behaviour_table,
    episode_metrics,
    record_trajectories,
    visitation,
)
from evaluation.report.figure_names import REPORT_DIR
from wildfire import GameConfig, Region, load_scenario

from helpers import fake_run

torch.set_num_threads(1)
CFG = GameConfig(
    n=5,
    n_agents=2,
    teams=((0,), (1,)),
    regions=(Region((1, 1), 1, 1), Region((3, 3), 3, 3)),
    agent_starts=((0, 0), (4, 4)),
    fire_size=1,
    horizon=4,
    gamma=0.5,
)


def hand_trajectory() -> Trajectories:
    """Two episodes: the first of length 2, the second the same start but of length 1."""
    trees = np.zeros((3, 2, 5, 5), np.uint8)
    trees[:, :, 2, 2] = 1  # fire at (2, 2) throughout
    trees[1:, :, 4, 4] = 1  # and under agent 1 from t = 1
    pos = np.zeros((3, 2, 2, 2), np.int64)
    pos[:, :, 1] = (4, 4)
    pos[0, :, 0] = (0, 0)
    pos[1, :, 0] = (1, 0)
    pos[2, :, 0] = (1, 1)
    return Trajectories(trees, pos, np.array([2, 1]))


def test_metrics_known_values():
    m = episode_metrics(hand_trajectory(), CFG)
    scale = 0.5 / (1 - 0.5**4)
    # agent 0: d = 4, 3, 2 -> u = 1, 1; agent 1: d = 4, 0, 0 -> u = 1, 1 (0 == 0 counts)
    np.testing.assert_allclose(m["BA"][0], [scale * 1.5, scale * 1.5])
    np.testing.assert_allclose(m["BA"][1], [scale, scale])  # length 1: only u_0
    np.testing.assert_allclose(m["d_agents"][0], [7.5 / 8, 7.5 / 8])
    np.testing.assert_allclose(m["d_agents"][1], [1.0, 1.0])
    np.testing.assert_allclose(m["d_SR"][0], [1.5 / 8, 0.0])  # agent 1 sits inside its 3x3 region
    np.testing.assert_allclose(m["d_SR"][1], [2 / 8, 0.0])
    np.testing.assert_allclose(m["TOF"][0], [0.0, 0.5])
    np.testing.assert_allclose(m["TOF"][1], [0.0, 0.0])
    np.testing.assert_allclose(m["TOF_SR"][0], [0.0, 0.5])
    v = visitation(hand_trajectory(), CFG)
    assert v[0, 0, 0] == pytest.approx(0.75) and v[0, 0, 1] == pytest.approx(0.25)
    assert v[1, 4, 4] == pytest.approx(1.0)
    np.testing.assert_allclose(v.sum(axis=(1, 2)), [1.0, 1.0])


def test_ba_is_one_when_always_on_the_boundary():
    h = CFG.horizon
    trees = np.zeros((h + 1, 1, 5, 5), np.uint8)
    trees[:, :, 0, 0] = 1
    pos = np.zeros((h + 1, 1, 2, 2), np.int64)
    pos[:, :, 1] = (4, 4)
    m = episode_metrics(Trajectories(trees, pos, np.array([h])), CFG)
    assert m["BA"][0, 0] == pytest.approx(1.0)
    assert m["TOF"][0, 0] == 1.0 and m["TOF_SR"][0, 0] == 0.0


def test_recorded_metrics_lie_in_unit_interval():
    cfg = load_scenario("scenario1")
    tr = record_trajectories(make_baseline("random", cfg), cfg, (10, 8), 16, seed=0)
    assert tr.trees.shape[1:] == (16, 15, 15) and (tr.length >= 1).all()
    t = behaviour_table(tr, cfg, "random")
    for k in METRICS:
        assert ((t[k] >= 0) & (t[k] <= 1)).all(), k


def test_the_run_behind_a_state_of_a_merge_of_merges_is_found_after_a_move(tmp_path):
    """The behaviour section follows a merge (here a merge of a merge and a baseline) down to the run
    that won a state, and finds it where it lies now, not at the absolute folder the merge recorded."""
    import shutil

    from evaluation.montecarlo.policies import build_policy, check_policy_spec
    from evaluation.montecarlo.store import combine_evaluations, load_evaluation, run_evaluation
    from evaluation.report.behaviour_section import _policy_for_state

    cfg = load_scenario("scenario1")
    centers = [(7, 7), (2, 2), (11, 4)]

    def evaluate(spec, folder):
        _, info = check_policy_spec(str(spec), "scenario1")
        pol = make_baseline(spec, cfg) if spec == "still" else build_policy(str(spec), cfg)
        return run_evaluation(pol, cfg, folder, 8, seed=1, policy_info=info, batch_size=8, centers=centers)

    runs = tmp_path / "a" / "runs"
    evals = [
        evaluate(
            fake_run(runs / "s1/mmdp" / seed_folder(k), cfg, seed=k, kind="shared"),
            runs / "s1/mmdp" / seed_folder(k) / EVAL_DIR,
        )
        for k in range(2)
    ]
    evals.append(evaluate("still", runs / "s1/still/eval"))
    seeds = combine_evaluations(evals[:2], "best", runs / "report/mmdp_best")
    combine_evaluations([seeds, evals[2]], "best", runs / "report/optimum_best")
    outer, inner = (
        load_evaluation(runs / REPORT_DIR / f).values.source for f in ("optimum_best", "mmdp_best")
    )
    assert set(outer) == {0, 1}  # a run wins one state, the baseline another (fixed seeds)
    shutil.move(tmp_path / "a", tmp_path / "b")
    moved = tmp_path / "b" / "runs"
    merged = load_evaluation(moved / "report/optimum_best")
    for row in range(len(centers)):
        pol, src = _policy_for_state(merged, row, {})
        if outer[row] == 1:
            assert pol is None and src == "still"
        else:
            assert src == str((moved / "s1/mmdp" / seed_folder(inner[row])).resolve())
            assert pol is not None
