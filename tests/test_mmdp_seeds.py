"""Fewer MMDP seeds than MG seeds: one optimum for several equilibria, in the main job and the campaign."""

from __future__ import annotations

import pytest

from wildfire_spoa.campaign.experiments import parse_campaign
from wildfire_spoa.cli import build_parser
from wildfire_spoa.jobs import JobError
from wildfire_spoa.planning import plan_jobs
from wildfire_spoa.settings import load_presets, resolve_settings

PRESETS = load_presets()


def _plan(tmp_path, *argv: str):
    args = build_parser(PRESETS).parse_args(["run", "scenario1", "--runs", str(tmp_path / "runs"), *argv])
    return plan_jobs(args, resolve_settings(args, PRESETS))


def test_the_main_job_trains_the_mmdp_side_at_its_own_seeds(tmp_path):
    train, evals = _plan(tmp_path, "--preset", "tiny", "--seeds", "0", "1", "2", "--mmdp-seeds", "0")
    assert sorted((j.setting, j.seed) for j in train) == [("mg", 0), ("mg", 1), ("mg", 2), ("mmdp", 0)]
    assert len(evals) == 4
    train, _ = _plan(tmp_path, "--preset", "tiny", "--seeds", "1", "--mmdp-seeds", "0")  # its partner too
    assert sorted((j.setting, j.seed) for j in train) == [("mg", 1), ("mmdp", 0)]
    train, _ = _plan(tmp_path, "--preset", "tiny", "--seeds", "0", "1", "2", "--mmdp-seeds", "0", "--control")
    assert sorted(j.seed for j in train if j.control) == [0]  # the control plays the team's game, as MMDP
    train, _ = _plan(tmp_path, "--preset", "tiny", "--seeds", "0", "1")  # none given: the same seeds
    assert sorted((j.setting, j.seed) for j in train) == [("mg", 0), ("mg", 1), ("mmdp", 0), ("mmdp", 1)]


@pytest.mark.parametrize("bad", [["-1"], ["0", "0"]])
def test_bad_mmdp_seeds_are_refused_naming_the_flag(tmp_path, bad):
    with pytest.raises(JobError, match=r"--mmdp-seeds = .* is invalid: distinct integers >= 0"):
        _plan(tmp_path, "--preset", "tiny", "--mmdp-seeds", *bad)


def _camp(**extra):
    exp = {"id": "table3", "title": "t", "scenarios": ["scenario1"], "seeds": [0, 1, 2]} | extra
    fig8 = {"id": "fig8", "title": "f", "scenarios": ["scenario1-w0.2"], "settings": ["mg"], "seeds": [0, 1]}
    return parse_campaign({"experiments": [exp, fig8 | extra], "paper": {"table3": {}}})


def test_each_mg_seed_is_reported_with_the_mmdp_side_it_pairs_with():
    """An MG seed without an MMDP run of its own pairs with the MMDP side's lowest seed, for a
    scenario's own pair and for a Fig. 8 variant's borrowed MMDP run alike."""
    camp = _camp(mmdp_seeds=[0])
    t3, fig8 = camp.experiments
    assert t3.report_units([0, 1, 2]) == [
        {"scenario1/mg/seed0", "scenario1/mmdp/seed0"},
        {"scenario1/mg/seed1", "scenario1/mmdp/seed0"},
        {"scenario1/mg/seed2", "scenario1/mmdp/seed0"},
    ]
    assert fig8.report_units([1]) == [{"scenario1-w0.2/mg/seed1", "scenario1/mmdp/seed0"}]
    plain = _camp().experiments[1]  # without mmdp_seeds each seed borrows its own
    assert plain.report_units([1]) == [{"scenario1-w0.2/mg/seed1", "scenario1/mmdp/seed1"}]
    with pytest.raises(JobError, match=r"table3.mmdp_seeds"):
        _camp(mmdp_seeds=[])
