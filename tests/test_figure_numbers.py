"""results/README.md's section on the experiments beyond Table 3: the game each scenario plays
(Fig. 6's layouts said) and its numbers, as results/ keeps them."""

from __future__ import annotations

import pandas as pd

from wildfire import load_scenario
from wildfire_spoa.campaign.experiments import parse_campaign
from wildfire_spoa.campaign.figure_numbers import figure_numbers_markdown, game_summary

PAPER = {"scenario1": {"epoa": 1.22, "dpoa_mean": 0.10, "dpoa_std": 0.16, "dpoa_max": 0.85}}


def test_the_game_is_what_differs_from_scenario_1():
    six = game_summary(load_scenario("agents6"))
    assert six.startswith("20x20 forest; 6 agents in teams {0,1} {2,3} {4,5}; selfish regions (15, 4) 3x3")
    assert "(4, 9) 3x3; starts (14, 4), (16, 4)" in six and six.endswith("alpha 0.17")
    assert game_summary(load_scenario("agents4")).startswith("4 agents in teams {0,1} {2,3}; starts")
    assert game_summary(load_scenario("windy1")) == "wind: down 0.2, cross 0.15, up 0.1"
    assert game_summary(load_scenario("scenario1-w0.0")) == "w 0.0"
    assert game_summary(load_scenario("scenario1")) == "scenario 1's game"


def _row(sc: str, epoa: float, n_states: int) -> pd.DataFrame:
    return pd.DataFrame(
        [
            {
                "scenario": sc,
                "epoa": epoa,
                "epoa_ci_low": epoa - 0.01,
                "epoa_ci_high": epoa + 0.02,
                "authors_epoa": epoa - 0.05,
                "dpoa_mean": 0.1,
                "dpoa_std": 0.2,
                "dpoa_max": 0.9,
                "n_critical": 7,
                "n_states": n_states,
            }
        ]
    )


def test_each_experiment_beyond_table3_gets_its_rows_in_the_campaigns_order(tmp_path):
    camp = parse_campaign(
        {
            "experiments": [
                {"id": "table3", "title": "Table 3", "scenarios": ["scenario1"]},
                {
                    "id": "fig8",
                    "title": "Fig. 8",
                    "scenarios": ["scenario1-w0.0", "scenario1-w0.4", "scenario1-w0.8"],
                    "settings": ["mg"],
                    "needs": ["table3"],
                },
                {"id": "fig7", "title": "Fig. 7", "scenarios": ["windy1"]},
                {"id": "fig6", "title": "Fig. 6", "scenarios": ["agents6"]},
            ],
            "paper": {"table3": PAPER},
        }
    )
    for sc, epoa, n in (
        ("scenario1", 9.0, 169),
        ("scenario1-w0.4", 1.3, 169),
        ("scenario1-w0.0", 1.1, 169),
        ("agents6", 1.25, 324),
    ):
        (tmp_path / sc).mkdir()
        _row(sc, epoa, n).to_csv(tmp_path / sc / "table3.csv", index=False)
    md = figure_numbers_markdown(camp, tmp_path)
    assert md.startswith("## Beyond Table 3") and "### table3" not in md and "9.000" not in md
    fig8 = md.split("### fig8: Fig. 8")[1].split("###")[0]
    lines = [x for x in fig8.splitlines() if x.startswith("| scenario1-")]
    assert lines == [
        "| scenario1-w0.0 | w 0.0 | 1.100 [1.090, 1.120] | 1.050 | 0.100 / 0.200 / 0.900 | 7 of 169 |",
        "| scenario1-w0.4 | w 0.4 | 1.300 [1.290, 1.320] | 1.250 | 0.100 / 0.200 / 0.900 | 7 of 169 |",
    ]
    assert "Not run yet: scenario1-w0.8." in fig8
    assert md.split("### fig7: Fig. 7")[1].split("###")[0].strip() == "Not run yet."
    assert "| agents6 | 20x20 forest; 6 agents in teams {0,1} {2,3} {4,5};" in md and "7 of 324 |" in md
    only_t3 = parse_campaign(
        {
            "experiments": [{"id": "table3", "title": "Table 3", "scenarios": ["scenario1"]}],
            "paper": {"table3": PAPER},
        }
    )
    assert figure_numbers_markdown(only_t3, tmp_path) == ""
