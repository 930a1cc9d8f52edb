"""The Nash gap's power (``evaluation.trust.power``): it recovers a planted gain, and invents none.

The team: separate networks cloned from the greedy firefighter (``planted.cloned_team``), so that
a degraded agent has a skill to lose. Intervals: a gain over d0 is the mean over the S fires of
paired per-fire means of M episodes, se = sqrt(sum_s sd_s^2 / M) / S, CI gain +- 1.96 se.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from evaluation.trust.planted import cloned_team
from evaluation.trust.power import copies_gain, planted_recovery

BUDGET = 900_000  # agent-steps of agent i per candidate, as benchmarks/nashgap_power.py measures it
EPISODES = 16  # per fire and stream: se of a d0 gain about 0.1 on scenario 1


@pytest.fixture(scope="module")
def team(tmp_path_factory) -> Path:
    # recorded as trained for 2 x BUDGET agent-steps: a share of 1 is BUDGET per agent
    return cloned_team("scenario1", tmp_path_factory.mktemp("team"), nominal_steps=2 * BUDGET)


@pytest.mark.slow  # one best response of BUDGET agent-steps (about 8 minutes) and its evaluations
def test_a_planted_gain_is_recovered(team, tmp_path):
    r = planted_recovery(
        team, tmp_path, agent=0, temperature=4.0, share=1.0, episodes=EPISODES, kinds=["finetune"]
    )
    assert r.planted_gain > 10 * r.planted_se  # a gain the Monte Carlo sees clearly
    assert r.deviation.startswith("finetune@")
    assert r.recovered >= 0.9, r.as_dict()  # the target, at BUDGET


@pytest.mark.slow  # one evaluation per copy on the selection stream, and one on the report stream
def test_choosing_among_copies_invents_no_gain(team, tmp_path):
    c = copies_gain(team, tmp_path, agent=0, copies=8, scale=0.05, episodes=EPISODES)
    # the chosen copy's selection gain is the largest of 8; on a fresh stream its CI covers 0
    assert c.covers_zero, c.as_dict()
    assert c.report_ci_high - c.report_ci_low > 0  # a copy is not the policy itself: there is noise
