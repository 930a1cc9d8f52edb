"""The README's numbers for the experiments that the paper shows only as figures (Fig. 6, 7, 8).

For every scenario outside the paper's Table 3 that ``results/`` keeps, the row gives the game it
plays (what differs from scenario 1, so Fig. 6's layouts are stated) and its ePoA and dPoA, read
from ``results/<scenario>/table3.csv``, in the campaign's order (Fig. 8's by w), and the Fig. 8
points that the figure re-pairs with its one MMDP run.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pandas as pd

from evaluation.report.figure_names import TABLE3_CSV
from wildfire import load_scenario
from wildfire.config import GameConfig

from .experiments import Campaign
from .fig8_partner import family_points, left_out_note, of_one_block, on_one_partner, repairing_note
from .results_readme import number_cell

NOT_GAME = {"n_agents", "setting", "name", "description"}  # config fields that do not tell two games apart


def _cells(cells) -> str:
    return ", ".join(f"({x}, {y})" for x, y in cells)


def game_summary(cfg: GameConfig) -> str:
    """What ``cfg`` changes from scenario 1 (the defaults of ``GameConfig``), in the README's words."""
    base = GameConfig()
    said = []
    for f in fields(GameConfig):
        v = getattr(cfg, f.name)
        if f.name in NOT_GAME or v == getattr(base, f.name):
            continue
        if f.name == "n":
            said.append(f"{v}x{v} forest")
        elif f.name == "teams":
            said.append(
                f"{cfg.n_agents} agents in teams " + " ".join("{" + ",".join(map(str, t)) + "}" for t in v)
            )
        elif f.name == "regions":
            said.append(
                "selfish regions "
                + ", ".join(f"({r.center[0]}, {r.center[1]}) {r.width}x{r.height}" for r in v)
            )
        elif f.name == "agent_starts":
            said.append(f"starts {_cells(v)}")
        elif f.name == "wind":
            said.append(f"wind: down {v.alpha_down:g}, cross {v.alpha_cross:g}, up {v.alpha_up:g}")
        elif f.name == "altruism_weight":
            said.append(f"w {v}")
        else:
            said.append(f"{f.name} {v:g}")
    return "; ".join(said) or "scenario 1's game"


def _row(sc: str, r: pd.Series) -> str:
    n = number_cell
    return (
        f"| {sc} | {game_summary(load_scenario(sc))} | {n(r.epoa)} [{n(r.epoa_ci_low)}, {n(r.epoa_ci_high)}] | "
        f"{n(r.authors_epoa)} | {n(r.dpoa_mean)} / {n(r.dpoa_std)} / {n(r.dpoa_max)} | "
        f"{int(r.n_critical)} of {int(r.n_states)} |"
    )


def figure_numbers_markdown(camp: Campaign, dest: Path) -> str:
    """The README section: one table per experiment with scenarios outside the paper's Table 3;
    "not run yet" for one whose scenarios ``dest`` does not keep yet ("" without such experiments)."""
    exps = [e for e in camp.experiments if any(sc not in camp.paper_table3 for sc in e.scenarios)]
    if not exps:
        return ""
    out = [
        "## Beyond Table 3",
        "",
        "The paper shows these experiments as figures only, so there is no number of its own to set beside "
        "ours. ePoA by eq. 18 over S0 with its 95% CI, ePoA as the authors' code computes it (the ratio of "
        "means), dPoA by eq. 18, and the critical fires (FDR 5%); each scenario's full row is "
        "`<scenario>/table3.csv`. The game column says what differs from scenario 1.",
        "",
    ]
    families = list(family_points(dest, camp.scenarios).values())  # as fig8_from_results draws them
    for e in exps:
        scs = [sc for sc in e.scenarios if sc not in camp.paper_table3]
        have = [sc for sc in scs if (dest / sc / TABLE3_CSV).exists()]
        out += [f"### {e.id}: {e.title}", ""]
        if not have:
            out += ["Not run yet.", ""]
            continue
        rows = {sc: pd.read_csv(dest / sc / TABLE3_CSV).iloc[0] for sc in have}
        out += [
            "| scenario | game | ePoA, eq. 18 [95% CI] | ePoA, authors' | dPoA mean / std / max | critical fires |",
            "|---|---|---|---|---|---|",
            *(_row(sc, rows[sc]) for sc in have),
        ]
        missing = [sc for sc in scs if sc not in have]
        out += ["", f"Not run yet: {', '.join(missing)}.", ""] if missing else [""]
        for family in (f for f in families if any(p.scenario in scs for p in f)):
            points, left_out = of_one_block(family)
            repaired = on_one_partner(points)
            if note := repairing_note(points, repaired):
                out += [note, ""]
            if note := left_out_note(left_out, points):
                out += [note, ""]
            out += [f"Fig. 8's trend on that MMDP run: {trend_words(repaired)}.", ""]
    return "\n".join(out)


def trend_words(repaired: list) -> str:
    """The slope of every (w, MG seed) point's E[dPoA] on w with its CI, as the figure draws it."""
    from evaluation.report.fig8 import fig8_slope, slope_words

    return slope_words(fig8_slope([r.w for r in repaired], [r.seeds for r in repaired]))
