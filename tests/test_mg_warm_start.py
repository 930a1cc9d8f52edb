"""A warm start on the MG side: offered only with the Nash gap measured, and said in the report."""

from __future__ import annotations

import json

import pytest

from agents.run_folder import CONFIG, WARM_START, initialisation
from wildfire_spoa.cli import build_parser
from wildfire_spoa.jobs import JobError
from wildfire_spoa.planning import plan_jobs
from wildfire_spoa.settings import load_presets, resolve_settings

PRESETS = load_presets()


def _plan(tmp_path, *argv: str):
    args = build_parser(PRESETS).parse_args(["run", "scenario1", "--runs", str(tmp_path / "runs"), *argv])
    return plan_jobs(args, resolve_settings(args, PRESETS))


def test_an_mg_clone_without_a_nash_gap_is_refused_before_any_work(tmp_path):
    """``warm-mg`` clones the MG side: with ``--nashgap-share 0`` the job is refused naming the
    block and the flag, and nothing is written; with a share, or for the MMDP side alone, it plans."""
    with pytest.raises(JobError, match=r"block 'warm-mg' warm-starts the MG side .* --nashgap-share = 0"):
        _plan(tmp_path, "--preset", "quick", "--block", "warm-mg", "--nashgap-share", "0")
    assert not (tmp_path / "runs").exists()
    train, _ = _plan(tmp_path, "--preset", "quick", "--block", "warm-mg", "--nashgap-share", "0.5")
    assert {j.setting for j in train} == {"mg", "mmdp"}
    train, _ = _plan(
        tmp_path, "--preset", "quick", "--block", "warm-mg", "--settings", "mmdp", "--nashgap-share", "0"
    )
    assert [j.setting for j in train] == ["mmdp"]


@pytest.mark.parametrize("preset", ["quick", "long"])
def test_the_presets_clone_the_mg_side_with_its_nash_gap(tmp_path, preset):
    train, _ = _plan(tmp_path, "--preset", preset, "--no-control")
    assert {j.setting: j.block for j in train} == {"mg": "warm-mg", "mmdp": "warm"}
    assert (
        resolve_settings(
            build_parser(PRESETS).parse_args(["run", "--preset", preset, "s"]), PRESETS
        ).nashgap_share
        > 0
    )
    with pytest.raises(JobError, match="--nashgap-share = 0 measures no Nash gap"):
        _plan(tmp_path, "--preset", preset, "--nashgap-share", "0")


def test_an_explicit_warm_start_override_is_taken_as_it_is(tmp_path):
    """``-params warm_start:{... settings: [mmdp]}`` on a job whose MG block clones says the MG side
    starts from scratch: planned without a Nash gap, not refused for the block's name."""
    ws = "warm_start:{expert: greedy, settings: [mmdp], games: 2, rounds: 1, epochs: 1, batch_size: 64, learning_rate: 0.001}"
    train, _ = _plan(tmp_path, "--preset", "quick", "--nashgap-share", "0", "-params", ws)
    assert {j.setting: j.block for j in train} == {"mg": "warm-mg", "mmdp": "warm"}


def test_a_control_clone_needs_no_nash_gap_of_its_own(tmp_path):
    """The w = 1 control plays the team's game (its gap to the MMDP side is measured directly), so
    only the self-interested MG runs need the Nash gap."""
    train, _ = _plan(
        tmp_path,
        "--preset",
        "quick",
        "--block",
        "warm-mg",
        "--settings",
        "mg",
        "--control",
        "--nashgap-share",
        "0.5",
    )
    assert sorted((j.scenario, j.control) for j in train) == [("scenario1", False), ("scenario1-w1.0", True)]


def test_how_a_run_began_in_words(tmp_path):
    """From scratch with a config and no clone's record; the clone's expert, accuracy and healthy
    fraction with one; "not recorded" for a folder that is no run folder."""
    assert initialisation(tmp_path).startswith("not recorded")
    (tmp_path / CONFIG).write_text(json.dumps({"hyperparams": {"warm_start": {"expert": "greedy"}}}))
    assert initialisation(tmp_path) == "from scratch"
    rounds = [
        {"accuracy": 0.5, "healthy_fraction_64": 0.1},
        {"accuracy": 0.9861, "healthy_fraction_64": 0.7187},
    ]
    (tmp_path / WARM_START).write_text(json.dumps({"rounds": rounds}))
    assert initialisation(tmp_path) == (
        "a behaviour clone of greedy (accuracy 0.986, healthy fraction 0.719 over 64 games), then PPO"
    )
