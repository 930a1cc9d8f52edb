"""The report's behaviour section (Sec. V.C, Fig. 9/10): metrics, spider and visitation charts
of MG and MMDP agents at the states of highest and lowest sPoA, and at chosen states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from wildfire.files import atomic_write_text

from ..montecarlo.store import EvalData
from .figure_names import BEHAVIOUR_CSV, BEHAVIOUR_KINDS, behaviour_stem


def _policy_for_state(ev: EvalData, state_row: int, loaded: dict[str, EvalData]):
    """The policy and run folder that produced a state's numbers in a possibly merged evaluation,
    found where they lie now; ``(None, name)`` for a baseline."""
    from ..montecarlo.policies import build_policy, recorded_run
    from ..montecarlo.sources import state_evaluation

    leaf = state_evaluation(ev, state_row, list(ev.folder.resolve().parents), loaded)
    pol = leaf.meta["policy"]
    if pol.get("type") != "run":
        return None, pol.get("name")
    run = str(recorded_run(pol, leaf.folder))
    return build_policy(run, ev.config), run


def chosen_rows(table: pd.DataFrame, states: list[tuple[int, int]]) -> list[tuple[str, int]]:
    """``("chosen", row)`` for each ``(x, y)`` in ``states``; a state outside S0 raises ``ValueError``."""
    out = []
    for x, y in states:
        hit = table.index[(table.x == x) & (table.y == y)]
        if len(hit) == 0:
            raise ValueError(f"behaviour state ({x}, {y}) is not an initial fire of S0 of this scenario")
        out.append(("chosen", int(hit[0])))
    return out


def behaviour_section(
    mg: EvalData,
    mm: EvalData,
    table: pd.DataFrame,
    out: Path,
    episodes: int,
    seed: int,
    states: list[tuple[int, int]] = (),
) -> list[str]:
    """Spider and visitation figures at the highest- and lowest-sPoA states and at ``states``
    (forest coordinates); lines for report.md."""
    from .behaviour import behaviour_table, record_trajectories, visitation
    from .plots import spider_chart, visitation_figure

    cfg = mg.config
    fin = table[np.isfinite(table.spoa)]
    if fin.empty:
        return []
    lines, rows, loaded = [], [], {}
    picks = [
        ("high", int(fin.spoa.idxmax())),
        ("low", int(fin.spoa.idxmin())),
        *chosen_rows(table, list(states)),
    ]
    for tag, idx in picks:
        c = (int(table.loc[idx, "x"]), int(table.loc[idx, "y"]))
        spider, visits = {}, {}
        for label, ev in (("MG", mg), ("MMDP", mm)):
            pol, src = _policy_for_state(ev, idx, loaded)
            if pol is None:
                lines.append(f"- behaviour at {c}: {label} policy {src} is not a run folder, skipped")
                continue
            tr = record_trajectories(pol, cfg, c, episodes, seed=seed)
            bt = behaviour_table(tr, cfg, label)
            bt["state_x"], bt["state_y"], bt["which"], bt["source"] = c[0], c[1], tag, src
            rows.append(bt)
            vis = visitation(tr, cfg)
            for a in range(cfg.n_agents):
                spider[f"{label} agent {a}"] = {
                    k: float(bt.loc[a, k]) for k in ("BA", "d_agents", "d_SR", "TOF", "TOF_SR")
                }
                visits[f"{label} agent {a}"] = vis[a]
        if spider:
            spider_chart(
                spider, out / behaviour_stem("spider", tag, c), title=f"{cfg.name}, fire at {c} ({tag} sPoA)"
            )
            visitation_figure(cfg, visits, out / behaviour_stem("visitation", tag, c))
            what = (
                f"{tag} sPoA state"
                if tag != "chosen"
                else f"chosen state (sPoA {table.loc[idx, 'spoa']:.3f})"
            )
            lines.append(
                f"- {what} {c}: {behaviour_stem('spider', tag, c)}.png, {behaviour_stem('visitation', tag, c)}.png"
            )
    if rows:
        atomic_write_text(out / BEHAVIOUR_CSV, pd.concat(rows).to_csv(index=False, float_format="%.6f"))
    return lines


BEHAVIOUR_FILES = (BEHAVIOUR_CSV, *(f"{kind}_*" for kind in BEHAVIOUR_KINDS))


def remove_behaviour_files(folder: Path) -> None:
    """Delete the behaviour-metric files of an earlier report in a scenario's folder."""
    for pattern in BEHAVIOUR_FILES:
        for f in folder.glob(pattern):
            f.unlink()
