"""Fig. 8 on one MMDP run: points kept against another MMDP run are re-paired from their per-fire values."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from wildfire_spoa.campaign.fig8_partner import (
    family_points,
    figure_partner,
    left_out_note,
    of_one_block,
    on_one_partner,
    repairing_note,
)

FIRES = [(1, 1), (2, 1), (1, 2)]


def _point(dest, sc: str, v_mg, v_mmdp, partner: str, digest: str, fires=FIRES, block=None) -> None:
    """A point as results/ keeps it: spoa.csv, spoa.json naming its MMDP partner, table3.csv."""
    d = dest / sc
    d.mkdir(parents=True)
    pd.DataFrame(
        {"x": [f[0] for f in fires], "y": [f[1] for f in fires], "v_mg": v_mg, "v_mmdp": v_mmdp}
    ).to_csv(d / "spoa.csv", index=False)
    policy = {"type": "run", "weights_sha256": digest}
    (d / "spoa.json").write_text(json.dumps({"mmdp": {"folder": partner, "policy": policy}}))
    row = {"scenario": sc, "sign": "nonpositive", "dpoa_mean": 9.0, "dpoa_std": 9.0}
    pd.DataFrame([row if block is None else {**row, "mg_block": block}]).to_csv(d / "table3.csv", index=False)


SEED0, SEED1 = "runs/scenario1/mmdp/seed0/eval", "runs/scenario1/mmdp/seed1/eval"


def test_points_on_another_mmdp_run_are_repaired_with_the_lowest_seeds(tmp_path):
    """Two points kept against seed 1 and one against seed 0: the figure takes seed 0's values (the
    lowest seed, though fewer points use it) and recomputes eq. 18 for the other two."""
    _point(tmp_path, "scenario1-w0.0", [-4.0, -6.0, -3.0], [-1.0, -1.0, -1.0], SEED1, "b")
    _point(tmp_path, "scenario1-w0.4", [-2.0, -2.0, -2.0], [-1.0, -1.0, -1.0], SEED1, "b")
    _point(tmp_path, "scenario1-w0.6", [-3.0, -3.0, -3.0], [-2.0, -3.0, -1.0], SEED0, "a")
    (points,) = family_points(tmp_path, ["scenario1-w0.0", "scenario1-w0.4", "scenario1-w0.6"]).values()
    assert figure_partner(points).partner == SEED0
    w0, w4, w6 = on_one_partner(points)
    # w = 0 against seed 0's [-2, -3, -1]: sPoA [2, 2, 3], ePoA 7/3, |sPoA - ePoA| = [1/3, 1/3, 2/3]
    assert (w0.w, w0.epoa, w0.dpoa_mean) == (0.0, pytest.approx(7 / 3), pytest.approx(4 / 9))
    assert w0.dpoa_std == pytest.approx(pd.Series([1 / 3, 1 / 3, 2 / 3]).std(ddof=0))
    # w = 0.4: sPoA [1, 2/3, 2], mean 11/9
    assert w4.epoa == pytest.approx(11 / 9) and w4.repaired_from == SEED1
    # w = 0.6 is the figure's own pair: as collected, sPoA [1.5, 1, 3]
    assert w6.repaired_from is None and w6.epoa == pytest.approx(5.5 / 3)
    note = repairing_note(points, [w0, w4, w6])
    assert f"`{SEED0}`'s" in note and "w = 0 (scenario1-w0.0" in note and "w = 0.6" not in note


def test_points_on_one_run_are_drawn_as_collected_and_need_no_note(tmp_path):
    """The weights digest names the MMDP run: points that share it are not re-paired."""
    _point(tmp_path, "scenario1-w0.0", [-4.0, -6.0, -3.0], [-2.0, -3.0, -1.0], SEED0, "a")
    _point(tmp_path, "scenario1-w0.4", [-2.0, -2.0, -2.0], [-2.0, -3.0, -1.0], SEED0, "a")
    (points,) = family_points(tmp_path, ["scenario1-w0.0", "scenario1-w0.4"]).values()
    pts = on_one_partner(points)
    assert [p.repaired_from for p in pts] == [None, None]
    assert repairing_note(points, pts) == ""


def test_a_folder_retrained_under_the_same_name_is_another_run(tmp_path):
    """A partner trained again after a machine loss keeps its folder's name but not its weights: the
    figure uses the run most points were paired with, and re-pairs the other."""
    _point(tmp_path, "scenario1-w0.0", [-4.0, -6.0, -3.0], [-1.0, -1.0, -1.0], SEED0, "old")
    _point(tmp_path, "scenario1-w0.4", [-2.0, -2.0, -2.0], [-2.0, -3.0, -1.0], SEED0, "new")
    _point(tmp_path, "scenario1-w0.6", [-3.0, -3.0, -3.0], [-2.0, -3.0, -1.0], SEED0, "new")
    (points,) = family_points(tmp_path, ["scenario1-w0.0", "scenario1-w0.4", "scenario1-w0.6"]).values()
    assert figure_partner(points).identity == "new"
    assert [p.repaired_from for p in on_one_partner(points)] == [SEED0, None, None]


def test_points_over_different_fires_are_refused(tmp_path):
    _point(tmp_path, "scenario1-w0.0", [-4.0, -6.0, -3.0], [-1.0, -1.0, -1.0], SEED1, "b")
    _point(
        tmp_path,
        "scenario1-w0.4",
        [-2.0, -2.0, -2.0],
        [-2.0, -3.0, -1.0],
        SEED0,
        "a",
        fires=[(1, 1), (2, 1), (3, 3)],
    )
    (points,) = family_points(tmp_path, ["scenario1-w0.0", "scenario1-w0.4"]).values()
    with pytest.raises(ValueError, match="scenario1-w0.0/spoa.csv.s 3 fires are not results/scenario1-w0.4"):
        on_one_partner(points)


def test_the_figure_draws_the_points_of_one_block_and_names_the_others(tmp_path):
    """A warm-started w = 1 control beside points trained from scratch is left out of the figure
    (and its trend), and named; points kept without a block count as one block of their own."""
    v = [-2.0, -2.0, -2.0]
    for sc in ("scenario1-w0.0", "scenario1-w0.4", "scenario1-w0.6"):
        _point(tmp_path, sc, v, v, SEED0, "a", block="long")
    _point(tmp_path, "scenario1-w1.0", v, v, SEED0, "a", block="warm-mg")
    scs = ["scenario1-w0.0", "scenario1-w0.4", "scenario1-w0.6", "scenario1-w1.0"]
    (points,) = family_points(tmp_path, scs).values()
    drawn, left = of_one_block(points)
    assert [p.w for p in drawn] == [0.0, 0.4, 0.6] and [p.scenario for p in left] == ["scenario1-w1.0"]
    note = left_out_note(left, drawn)
    assert "w = 1 (scenario1-w1.0, block warm-mg)" in note and "3 points' (long)" in note
    assert left_out_note([], drawn) == ""
    # a tie goes to the block of the lowest w
    (two,) = family_points(tmp_path, ["scenario1-w0.4", "scenario1-w1.0"]).values()
    assert [p.block for p in of_one_block(two)[0]] == ["long"]
