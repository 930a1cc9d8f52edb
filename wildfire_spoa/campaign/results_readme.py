"""``results/README.md`` and ``results/table3.md``: the paper's Table 3 beside ours, and the
experiments' table with their status, commits, machines, minutes and commands."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from evaluation.report.figure_names import behaviour_stem

from .experiments import DEFAULT_PRESET, TABLE3_KEYS, Campaign
from .run_records import is_collected


def comparison_table(camp: Campaign, t3: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table 3 beside ours: per scenario and quantity the paper's value, ours by eq. 18
    over S0, ours as the authors' code computes it, and whether ePoA is within the target."""
    rows = []
    for sc, paper in camp.paper_table3.items():
        ours = t3[t3.scenario == sc]
        r = ours.iloc[0] if len(ours) else None
        row = {"scenario": sc}
        for k in TABLE3_KEYS:
            row[f"paper_{k}"] = paper[k]
            row[f"ours_{k}"] = float(r[k]) if r is not None else float("nan")
            row[f"authors_{k}"] = float(r[f"authors_{k}"]) if r is not None else float("nan")
        row["epoa_ci"] = f"[{r.epoa_ci_low:.3f}, {r.epoa_ci_high:.3f}]" if r is not None else ""
        row["blocks"] = _blocks_cell(r)
        row["within_target"] = (
            bool(abs(row["ours_epoa"] - paper["epoa"]) <= camp.target_epoa_within) if r is not None else None
        )
        row["within_target_authors"] = (
            bool(abs(row["authors_epoa"] - paper["epoa"]) <= camp.target_epoa_within)
            if r is not None
            else None
        )
        rows.append(row)
    return pd.DataFrame(rows)


def _blocks_cell(r) -> str:
    """``MG block / MMDP block`` of a Table 3 row ("" for a row kept from before rows named them)."""
    if r is None:
        return ""
    mg, mm = (r.get(k) if isinstance(r.get(k), str) else "" for k in ("mg_block", "mmdp_block"))
    return f"{mg or '?'} / {mm or '?'}" if mg or mm else ""


def number_cell(v, d: int = 3) -> str:
    """A number in the README's tables; "—" for a missing one (None, NaN, inf)."""
    return "—" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.{d}f}"


def comparison_markdown(cmp: pd.DataFrame, within: float) -> str:
    """``table3.md``: one row per scenario, each quantity as paper / ours (eq. 18) / ours (authors'),
    with the blocks that trained our pair (a warm start selects another equilibrium than a run
    from scratch, so rows of different blocks are different experiments)."""
    head = [
        "scenario",
        "trained with (MG / MMDP block)",
        *[f"{k}: paper / eq. 18 / authors'" for k in ("ePoA", "mean dPoA", "std dPoA", "max dPoA")],
        "ePoA 95% CI (eq. 18)",
        f"ePoA within {within:g} (eq. 18 / authors')",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in cmp.itertuples():
        cells = [r.scenario, r.blocks or "not recorded"]
        for k in TABLE3_KEYS:
            cells.append(
                f"{number_cell(getattr(r, f'paper_{k}'), 3)} / {number_cell(getattr(r, f'ours_{k}'))} / "
                f"{number_cell(getattr(r, f'authors_{k}'))}"
            )
        cells.append(r.epoa_ci or "not run yet")
        yn = {True: "yes", False: "no", None: "—"}
        cells.append(f"{yn[r.within_target]} / {yn[r.within_target_authors]}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _minutes(records: list[dict], key: str) -> float:
    return float(sum(r[key] for r in records if r.get(key) is not None))


def _gap_minutes(records: list[dict]) -> str:
    """The README's Nash-gap minutes of an experiment: "—" where no run recorded any (none measured,
    or records kept from before runs recorded them)."""
    if all(r.get("nashgap_train_minutes") is None for r in records):
        return "—"
    return f"{_minutes(records, 'nashgap_train_minutes') + _minutes(records, 'nashgap_eval_minutes'):.0f}"


def row_presets(records: list[dict]) -> list[str]:
    """The presets an experiment's trained runs were made with, from each run's own record."""
    return sorted({r.get("preset") or "not recorded" for r in records if r["trained"]})


def main_preset(exps: list[dict]) -> str:
    """The preset most collected runs were made with (``DEFAULT_PRESET`` while none is collected)."""
    counts = Counter(r["preset"] for e in exps for r in e["runs"] if is_collected(r) and r.get("preset"))
    return max(sorted(counts), key=counts.__getitem__) if counts else DEFAULT_PRESET


def readme(
    camp: Campaign,
    exps: list[dict],
    table_md: str,
    notes: str,
    cpu_h: float,
    beyond: str = "",
    superseded_h: float = 0.0,
) -> str:
    """``results/README.md``; ``beyond``: the section on the experiments beyond Table 3 (``figure_numbers``);
    ``superseded_h``: the part of ``cpu_h`` spent on trainings whose folders were trained again.
    Each row's preset is its runs' own (``run_records.preset_of``), never the collecting command's."""
    preset = main_preset(exps)
    out = [
        "# The paper, reproduced with wildfire-spoa",
        "",
        "Made by `wildfire-spoa reproduce` (this folder is rewritten by it; a scenario collected earlier, "
        "perhaps on another machine, is kept until it is collected again; `notes.md` is written by hand).",
        f"Each row names the preset its runs were made with, from each run's own record (most use `{preset}`); "
        "sPoA is taken from one MG/MMDP pair (seed 0), the paper's protocol. Re-run or continue the whole "
        "campaign with",
        "",
        "```bash",
        f"wildfire-spoa reproduce --preset {preset}",
        "```",
        "",
        "or one experiment with `--only ID`; it skips what is done. Minutes are wall minutes on the machine "
        "named, summed over the experiment's runs (training: one core per run; evaluation: its workers; "
        "Nash gap: its best responses, one core each, and their evaluations). "
        f"CPU-hours so far, each run counted once: {cpu_h:.1f}"
        + (
            f", of which {superseded_h:.1f} went to runs since trained again (`campaign.json`'s "
            "`superseded_runs`)."
            if superseded_h
            else "."
        ),
        "",
        *experiments_table(exps, preset),
        "",
        "## Table 3",
        "",
        "Each cell: the paper's value / ours by eq. 18 over S0 (the primary convention) / "
        "ours as the authors' code computes it (ePoA as the ratio of means, dPoA over the walled grid with "
        "zeros outside S0). Our full rows, with CIs, critical states and the trust columns: `table3.csv`.",
        "",
        table_md,
    ]
    if beyond:
        out += [beyond.rstrip("\n"), ""]
    figs = sorted({f for e in exps for f in e["files"] if f.startswith("figures/")})
    out += figures_section(figs) + behaviour_states_section(exps, figs)
    if notes.strip():
        out += ["## Where our numbers differ, and why", "", notes.strip(), ""]
    return "\n".join(out)


def experiments_table(exps: list[dict], preset: str) -> list[str]:
    """The README's experiments section: one row per experiment, its runs' commits, machines,
    minutes, presets and the command that continues it."""
    out = [
        "## Experiments",
        "",
        "| id | experiment | status | runs done | commit | machine | training min | evaluation min | Nash gap min | "
        "preset | command |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in exps:
        recs = e["runs"]
        trained = [r for r in recs if r["trained"]]
        commits = sorted(
            {c or "not recorded" for r in trained for c in r.get("commits") or [r["commit"]]}
        ) or ["—"]
        machines = sorted(
            {
                f"{m['cpus']} CPUs, {m['processor']}"
                for r in trained
                for m in r.get("machines") or [r["machine"]]
                if m
            }
        ) or (["not recorded"] if trained else ["—"])
        done = sum(is_collected(r) for r in recs)
        presets = row_presets(recs)
        again = presets[0] if len(presets) == 1 and presets[0] != "not recorded" else preset
        out.append(
            f"| {e['id']} | {e['title']} | {e['status']} | {done}/{len(recs)} | {', '.join(c[:12] for c in commits)} | "
            f"{'; '.join(machines)} | {_minutes(recs, 'train_minutes'):.0f} | {_minutes(recs, 'eval_minutes'):.0f} | "
            f"{_gap_minutes(recs)} | {', '.join(presets) or '—'} | "
            f"`wildfire-spoa reproduce --only {e['id']} --preset {again}` |"
        )
    return out


def figures_section(figs: list[str]) -> list[str]:
    """The README's links to the kept figures: the campaign's, then each scenario's."""
    if not figs:
        return []
    out = ["## Figures", ""]
    out += [f"- [{Path(f).stem}]({f})" for f in figs if f.count("/") == 1]
    by_sc: dict[str, list[str]] = {}
    for f in figs:
        if f.count("/") == 2:
            by_sc.setdefault(f.split("/")[1], []).append(f)
    out += [f"- {sc}: " + ", ".join(f"[{Path(f).stem}]({f})" for f in fs) for sc, fs in by_sc.items()]
    return out + [""]


def behaviour_states_section(exps: list[dict], figs: list[str]) -> list[str]:
    """The README's behaviour states: the paper's cells, ours, and their figures where kept."""
    states = [
        (e["id"], sc, p, q)
        for e in exps
        for sc, ps in e["behaviour_states_paper"].items()
        for p, q in zip(ps, e["behaviour_states_forest"][sc], strict=True)
    ]
    if not states:
        return []
    out = [
        "## Behaviour states",
        "",
        "The paper's cells are read in the published environment's "
        "coordinates (counted from the wall ring, as the authors' scripts configure it), so ours are "
        "theirs minus (1, 1):",
        "",
    ]
    for eid, sc, p, q in states:
        spider = f"figures/{sc}/{behaviour_stem('spider', 'chosen', q)}.png"
        what = (
            f"[spider]({spider}), [visitation](figures/{sc}/{behaviour_stem('visitation', 'chosen', q)}.png), "
            f"metrics in `{sc}/behaviour.csv`"
            if spider in figs
            else "not run yet"
        )
        out.append(f"- {eid}: {sc} paper ({p[0]}, {p[1]}) = ours ({q[0]}, {q[1]}): {what}")
    return out + [""]
