"""The w = 1 control: any scenario's ``<base>-w<w>`` variant, and the main job's control runs."""

from __future__ import annotations

import pytest

from wildfire import ConfigError, load_scenario
from wildfire.scenarios import altruism_variant
from wildfire_spoa.cli import build_parser
from wildfire_spoa.planning import plan_jobs
from wildfire_spoa.settings import load_presets, resolve_settings

PRESETS = load_presets()


def test_a_variant_is_its_base_at_that_altruism_weight(tmp_path):
    """``scenario3-w1.0`` (no file) is scenario 3 at w = 1; a shipped variant file still wins; a
    user's ``foo-w0.5.yaml`` derives from ``foo.yaml`` beside it; an unknown base is refused."""
    base, ctrl = load_scenario("scenario3"), load_scenario(altruism_variant("scenario3", 1.0))
    assert ctrl.name == "scenario3-w1.0" and ctrl.altruism_weight == 1.0
    assert ctrl.replace(name=base.name, altruism_weight=base.altruism_weight) == base
    assert load_scenario("scenario1-w0.2").altruism_weight == 0.2  # the shipped file
    (tmp_path / "foo.yaml").write_text("alpha: 0.2\n")
    mine = load_scenario(tmp_path / "foo-w0.5.yaml")
    assert (mine.name, mine.alpha, mine.altruism_weight) == ("foo-w0.5", 0.2, 0.5)
    with pytest.raises(ConfigError, match="'nope-w1.0' is invalid"):
        load_scenario("nope-w1.0")
    with pytest.raises(ConfigError, match="altruism_weight"):
        load_scenario("scenario3-w2.0")


def _plan(*argv: str):
    args = build_parser(PRESETS).parse_args(["run", *argv])
    return plan_jobs(args, resolve_settings(args, PRESETS))


def test_the_main_job_trains_one_control_per_base_when_asked(tmp_path):
    """``--control`` adds an MG run of ``<base>-w1.0`` per base and seed (Fig. 8 variants share
    their base's), with the MG side's block and length and an evaluation; without the flag the
    tiny preset trains none, and an MMDP-only job none; long and paper train it by default."""
    runs = ["--runs", str(tmp_path / "runs"), "--preset", "tiny"]
    train, evals = _plan("scenario3", "scenario1", "scenario1-w0.4", *runs, "--control")
    ctrl = [j for j in train if j.control]
    assert sorted(j.scenario for j in ctrl) == ["scenario1-w1.0", "scenario3-w1.0"]
    mg3 = next(j for j in train if j.scenario == "scenario3" and j.setting == "mg")
    c3 = next(j for j in ctrl if j.scenario == "scenario3-w1.0")
    assert (c3.setting, c3.block, c3.timesteps, c3.game["altruism_weight"]) == (
        "mg",
        mg3.block,
        mg3.timesteps,
        1.0,
    )
    assert {e.train.scenario for e in evals} >= {"scenario1-w1.0", "scenario3-w1.0"}
    assert not any(j.control for j in _plan("scenario3", *runs)[0])
    assert not any(j.control for j in _plan("scenario3", *runs, "--control", "--settings", "mmdp")[0])
    train, _ = _plan("scenario1-w1.0", "scenario1", *runs, "--control")
    assert [j.scenario for j in train if j.setting == "mg"] == [
        "scenario1-w1.0",
        "scenario1",
    ]  # no second copy
    for preset in ("long", "paper"):
        args = build_parser(PRESETS).parse_args(["run", "scenario1", "--preset", preset])
        assert resolve_settings(args, PRESETS).control
