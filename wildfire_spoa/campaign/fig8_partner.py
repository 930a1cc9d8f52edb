"""Fig. 8 on one MMDP run: its points re-paired, from the per-fire values results/ keeps.

The paper draws Fig. 8 against one MMDP run. A point collected against another MMDP run (say its
partner's folder was lost with a machine and the partner trained again) is re-paired with the
figure's run by eq. 18 from the per-fire values both ``spoa.csv`` files keep: the MG run's
``v_mg`` and the figure's MMDP run's ``v_mmdp``, Monte Carlo means of the same fires. The
figure's run is the one of the lowest seed among the points' partners (the report's pairing of
a single seed), then the one most points were paired with.

The figure compares w under one training protocol: its points are those whose MG runs were
trained with the family's most common block (``of_one_block``); a point of another block (say a
warm-started w = 1 control beside points trained from scratch) stays in results/ but not in the
figure or its trend, and the README names it.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from agents.run_folder import SEED_NAME
from evaluation.poa.metrics import dpoa_stats, spoa_values
from evaluation.report.figure_names import SPOA_CSV, SPOA_JSON, SPOA_SEEDS_CSV, TABLE3_CSV


@dataclass(frozen=True)
class Point:
    """One w of Fig. 8 as results/ keeps it: its scenario, its MMDP partner and per-fire values."""

    w: float
    scenario: str
    partner: str  # the MMDP evaluation's folder as spoa.json names it
    identity: str  # that run's weights digest (its folder when none is recorded)
    sign: str
    values: pd.DataFrame  # v_mg and v_mmdp indexed by (x, y)
    seeds: pd.DataFrame | None = None  # each MG seed's v_mg (spoa_seeds.csv), columns mg_run, v_mg by (x, y)
    block: str = ""  # the block that trained its MG runs (table3.csv's mg_block; "" if not recorded)


@dataclass(frozen=True)
class Repaired:
    """A point of the figure against its one MMDP run; ``repaired_from``: the MMDP run it was
    collected against, when that is another (None when it is the figure's)."""

    w: float
    scenario: str
    epoa: float
    dpoa_mean: float
    dpoa_std: float
    repaired_from: str | None
    seeds: tuple[tuple[float, float], ...] = ()  # each MG seed's (dPoA mean, std) on the figure's run


def load_point(w: float, folder: Path) -> Point:
    """The point ``folder`` (``results/<scenario>``) keeps: ``spoa.csv``, ``spoa.json``, ``table3.csv``,
    and each MG seed's values from ``spoa_seeds.csv`` when kept."""
    mmdp = json.loads((folder / SPOA_JSON).read_text(encoding="utf-8"))["mmdp"]
    digest = (mmdp.get("policy") or {}).get("weights_sha256")
    row = pd.read_csv(folder / TABLE3_CSV).iloc[0]
    sign = str(row["sign"])
    block = row.get("mg_block") if isinstance(row.get("mg_block"), str) else ""
    values = pd.read_csv(folder / SPOA_CSV).set_index(["x", "y"]).sort_index()[["v_mg", "v_mmdp"]]
    seeds = None
    if (folder / SPOA_SEEDS_CSV).exists():
        seeds = pd.read_csv(folder / SPOA_SEEDS_CSV).set_index(["x", "y"]).sort_index()[["mg_run", "v_mg"]]
    return Point(w, folder.name, mmdp["folder"], digest or mmdp["folder"], sign, values, seeds, block)


def of_one_block(points: list[Point]) -> tuple[list[Point], list[Point]]:
    """``(drawn, left_out)``: the points whose MG block is the family's most common one (ties: the
    block of the lowest w), and the others, in w order."""
    if not points:
        return [], []
    ordered = sorted(points, key=lambda p: p.w)
    # most_common keeps equal counts in the order first met: a tie goes to the lowest w's block
    block = Counter(p.block for p in ordered).most_common(1)[0][0]
    return [p for p in ordered if p.block == block], [p for p in ordered if p.block != block]


def left_out_note(left_out: list[Point], drawn: list[Point]) -> str:
    """A sentence for the README on the points ``of_one_block`` left out of the figure ("" if none)."""
    if not left_out:
        return ""
    names = "; ".join(f"w = {p.w:g} ({p.scenario}, block {p.block or 'not recorded'})" for p in left_out)
    return (
        f"Left out of Fig. 8 and its trend, as trained with another block than its "
        f"{len(drawn)} points' ({drawn[0].block or 'not recorded'}): {names}. Each stays in its own folder."
    )


def family_points(dest: Path, scenarios: list[str]) -> dict[str, list[Point]]:
    """Fig. 8's points of each altruism family among ``scenarios`` that ``dest`` keeps whole
    (``evaluation.report.build.altruism_families``: one per w, the ``-w`` variant first)."""
    from evaluation.report.build import altruism_families
    from wildfire import load_scenario

    have = [
        sc for sc in scenarios if all((dest / sc / f).exists() for f in (TABLE3_CSV, SPOA_CSV, SPOA_JSON))
    ]
    rows = [pd.read_csv(dest / sc / TABLE3_CSV).iloc[0].to_dict() for sc in have]
    families = altruism_families(rows, [load_scenario(sc) for sc in have])
    return {
        base: [load_point(w, dest / r["scenario"]) for w, r in w_rows] for base, w_rows in families.items()
    }


def figure_partner(points: list[Point]) -> Point:
    """The point whose MMDP run the figure uses: the lowest seed, then the most points, then the lowest w."""

    def seed(p: Point) -> int:
        m = SEED_NAME.search(p.partner)
        return int(m.group(1)) if m else 1 << 30

    count = {p.identity: sum(q.identity == p.identity for q in points) for p in points}
    return min(points, key=lambda p: (seed(p), -count[p.identity], p.w))


def on_one_partner(points: list[Point]) -> list[Repaired]:
    """Every point against ``figure_partner``'s MMDP run, by eq. 18 over the fires both keep.
    ``ValueError`` when a point's fires differ from the partner's."""
    if not points:
        return []
    ref = figure_partner(points)
    out = []
    for p in sorted(points, key=lambda q: q.w):
        if not p.values.index.equals(ref.values.index):
            raise ValueError(
                f"results/{p.scenario}/spoa.csv's {len(p.values)} fires are not results/{ref.scenario}/spoa.csv's "
                f"{len(ref.values)}: Fig. 8 pairs its points with one MMDP run over the same fires"
            )
        epoa, d_mean, d_std = _against(p.values.v_mg, ref, p.sign)
        per_seed = [(d_mean, d_std)]  # without spoa_seeds.csv: the point as reported, one MG side
        if p.seeds is not None:
            per_seed = [_against(g.v_mg, ref, p.sign)[1:] for _, g in p.seeds.groupby("mg_run", sort=True)]
        out.append(
            Repaired(
                p.w,
                p.scenario,
                epoa,
                d_mean,
                d_std,
                None if p.identity == ref.identity else p.partner,
                tuple(per_seed),
            )
        )
    return out


def _against(v_mg: pd.Series, ref: Point, sign: str) -> tuple[float, float, float]:
    """ePoA, dPoA mean and std of MG values ``v_mg`` (by fire) against ``ref``'s MMDP run, by eq. 18."""
    v = v_mg.reindex(ref.values.index)
    if v.isna().any():
        raise ValueError(f"{int(v.isna().sum())} fires of results/{ref.scenario}/spoa.csv lack an MG value")
    sp = spoa_values(v.to_numpy(), ref.values.v_mmdp.to_numpy(), sign)
    epoa = float(np.mean(sp))
    d_mean, d_std, _ = dpoa_stats(sp, epoa)
    return epoa, d_mean, d_std


def repairing_note(points: list[Point], repaired: list[Repaired]) -> str:
    """A sentence for the README: the figure's MMDP run and the points re-paired with it ("" if none)."""
    moved = [r for r in repaired if r.repaired_from]
    if not moved:
        return ""
    ref = figure_partner(points)
    rows = "; ".join(
        f"w = {r.w:g} ({r.scenario}, collected against `{r.repaired_from}`): ePoA {r.epoa:.3f}, "
        f"dPoA mean / std {r.dpoa_mean:.3f} / {r.dpoa_std:.3f}"
        for r in moved
    )
    return (
        f"The figure pairs every w with one MMDP run, `{ref.partner}`'s (the lowest seed its points were "
        "evaluated against). The points collected against another MMDP run are re-paired with it by eq. 18 "
        f"from the per-fire values both `spoa.csv` files keep (the table above gives them as collected): {rows}."
    )
