"""The campaign projection of benchmarks/backend_overhead.py: list scheduling and the task list."""

from __future__ import annotations

import pytest

from benchmarks.backend_overhead import CAMPAIGN, campaign_phases, list_schedule
from evaluation.montecarlo.episodes import plan_units


def test_list_schedule_puts_each_task_on_the_cpu_free_first():
    assert list_schedule([3, 3, 2, 2, 2], 2) == 7  # 3 | 3, then 2 + 2 on one CPU (5, 7), 2 on the other (5)
    assert list_schedule([3, 3, 2, 2, 2], 1) == 12
    assert list_schedule([5, 1, 1], 64) == 5  # never shorter than the longest task
    assert list_schedule([], 4) == 0


def test_campaign_has_the_papers_tasks_with_their_measured_costs():
    train = {"mg": 2e-6, "mmdp": 1e-6}
    episode = {"mg": 3e-3, "mmdp": 2e-3, "greedy": 1e-3}
    training, evaluations, report, best, br_evals = campaign_phases(train, episode, report_s=7.0)
    runs = CAMPAIGN["scenarios"] * CAMPAIGN["seeds"] * len(CAMPAIGN["settings"])
    steps = CAMPAIGN["game_steps"] * CAMPAIGN["n_agents"]
    assert len(training) == 1 and sorted(set(training[0])) == [steps * 1e-6, steps * 2e-6]
    assert len(training[0]) == runs
    units = plan_units(CAMPAIGN["states"], CAMPAIGN["episodes"], CAMPAIGN["batch_size"])
    assert len(evaluations) == runs and all(len(e) == len(units) for e in evaluations)
    per_policy = CAMPAIGN["states"] * CAMPAIGN["episodes"]
    assert sum(evaluations[0]) == pytest.approx(per_policy * episode["mmdp"])  # MMDP first, as trained
    assert report[-1] == [7.0] and len(report) == CAMPAIGN["scenarios"] + 1
    mg_runs = runs // 2
    assert len(best[0]) == mg_runs * CAMPAIGN["n_agents"] and len(br_evals) == 2 * len(best[0])
