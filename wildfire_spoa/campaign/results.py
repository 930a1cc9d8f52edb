"""``results/``: what a reproduction keeps in the repository, made from the report and the run folders.

Small files only: ``table3.csv`` (the report's Table 3 columns, one row per scenario of the paper's
Table 3), ``table3.md`` (the paper's values beside ours in both conventions), ``campaign.json``
(every experiment's runs with commit, machine, minutes and whether a report collected here used
them), per scenario ``<scenario>/`` the sPoA table, behaviour metrics, optimality and every run's
learning curve (the Nash gap is in ``table3.csv``'s columns), ``figures/`` the PNGs (each
experiment's ``heatmaps`` figure, Fig. 5 and 6, and Fig. 8 drawn from every scenario kept), and
``README.md`` tying them together (with the numbers of the experiments beyond Table 3,
``figure_numbers``, and the hand-written ``notes.md``, kept, when there is one).

``results/`` outlives the run folders: a scenario collected earlier (perhaps on another machine,
whose ``runs/`` is gone) keeps its rows, files and run records until a newer collection of the same
scenario or run replaces them, so a campaign can advance one scenario per machine (``reproduce``
refuses a replacement of another preset, or of fewer agent-steps or episodes per fire, unless
``--replace-kept``). Learning curves
are merged run by run, so Fig. 4's seeds can be trained on different machines. The run records
and their minutes come from ``run_records``, the README's text and tables from ``results_readme``.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from collections.abc import Collection
from datetime import date
from pathlib import Path

import pandas as pd

from agents.run_folder import is_trained
from evaluation.poa.metrics import TABLE3_COLUMNS
from evaluation.report.figure_names import (
    BEHAVIOUR_CSV,
    BEHAVIOUR_KINDS,
    FIG4_STEM,
    FIG7_STEM,
    FIG8_PREFIX,
    NASHGAP_AGENTS_CSV,
    NASHGAP_CANDIDATES_CSV,
    OPTIMALITY_CSV,
    SPOA_CSV,
    SPOA_HEATMAP,
    SPOA_JSON,
    SPOA_SEEDS_CSV,
    TABLE3_CSV,
    TABLE3_MD,
    TABLE3_SEEDS_CSV,
    TRUST_HEATMAP,
    fig8_stem,
)
from evaluation.report.states_section import STATES_FILES
from wildfire.files import atomic_folder, atomic_write, atomic_write_json, atomic_write_text, is_part

from .experiments import Campaign
from .results_readme import comparison_markdown, comparison_table, readme
from .run_records import (
    campaign_cpu_minutes,
    cpu_minutes,
    experiment_runs,
    ledger_for_results,
    merge_ledger,
    merge_records,
    preset_of,
    read_json,
    status,
    superseded_cpu_minutes,
    superseded_trainings,
)

NOTES = "notes.md"  # hand-written: where and why our numbers differ; kept across regenerations
# a scenario's small report files and PNG figures, the mid-fire section's (when measured) among them
SCENARIO_FILES = (
    SPOA_CSV,
    TABLE3_CSV,
    TABLE3_SEEDS_CSV,
    SPOA_SEEDS_CSV,
    BEHAVIOUR_CSV,
    OPTIMALITY_CSV,
    NASHGAP_AGENTS_CSV,
    NASHGAP_CANDIDATES_CSV,
    SPOA_JSON,
    *(f for f in STATES_FILES if f.endswith((".csv", ".json"))),
)
FIGURES = (
    f"{SPOA_HEATMAP}.png",
    f"{TRUST_HEATMAP}.png",
    f"{FIG7_STEM}.png",
    *(f"{k}_*.png" for k in BEHAVIOUR_KINDS),
    *(f for f in STATES_FILES if f.endswith(".png")),
)
CURVES = "learning_curves.csv"  # per scenario: every run's learning curve, merged across collections
# per scenario: ``wildfire-spoa epoa-by-step``'s table of kept checkpoints, written by that command
EPOA_BY_STEP = "epoa_by_step.csv"
KEPT_ACROSS = (CURVES, EPOA_BY_STEP)  # no report remakes these: a collection keeps them


def _copy(src: Path, dst: Path, runs: Path | None = None) -> None:
    """Copy a file; in a text file the runs folder's absolute path becomes ``runs`` (results/ names no
    machine's folders)."""
    if runs is not None and src.suffix in (".csv", ".json", ".md"):
        text = src.read_text(encoding="utf-8").replace(str(runs.resolve()), "runs")
        atomic_write_text(dst, text)
        return
    atomic_write(dst, lambda tmp: shutil.copyfile(src, tmp), suffix=src.suffix)


def finished(paths) -> list[Path]:
    """``paths`` sorted, without the temporary files of writes under way or killed (``is_part``)."""
    return sorted(f for f in paths if not is_part(f))


def copy_scenario_files(
    report: Path, dest: Path, scenarios: list[str], runs: Path | None = None, redrawn: Collection[str] = ()
) -> None:
    """The report's small per-scenario files and PNG figures into ``dest`` (``kept_files`` lists them),
    but for the figures results/ draws itself from every kept scenario: ``redrawn`` (file names) and
    Fig. 8's."""
    for sc in scenarios:
        src = report / sc
        if not src.is_dir():
            continue
        for stale in [
            f
            for f in [*(dest / sc).glob("*"), *(dest / "figures" / sc).glob("*.png")]
            if f.is_file() and f.name not in KEPT_ACROSS  # curves_into_results merges the curves
        ]:
            stale.unlink()  # an earlier collection's files of other states or runs
        for name in SCENARIO_FILES:
            if (src / name).exists():
                _copy(src / name, dest / sc / name, runs)
        for pattern in FIGURES:
            for f in finished(src.glob(pattern)):
                _copy(f, dest / "figures" / sc / f.name)
    for f in finished(report.glob("fig*.png")):
        # rebuilt from every kept scenario by heatmaps_from_results and fig8_from_results
        if f.name not in redrawn and not f.name.startswith(FIG8_PREFIX):
            _copy(f, dest / "figures" / f.name)


def merge_table3(new: pd.DataFrame, old_csv: Path) -> pd.DataFrame:
    """``new``'s rows, then the rows of ``old_csv`` (an earlier collection) for scenarios ``new``
    lacks, their trust columns recomputed from the files kept beside them (``refresh_trust``)."""
    if not old_csv.exists():
        return new
    old = pd.read_csv(old_csv)
    kept = old[~old.scenario.isin(set(new.scenario))]
    kept = pd.DataFrame(
        [refresh_trust(r, old_csv.parent / r.scenario) for _, r in kept.iterrows()], columns=old.columns
    )
    if new.empty:
        return kept.reset_index(drop=True)
    return pd.concat([new, kept], ignore_index=True) if len(kept) else new


def refresh_trust(row: pd.Series, folder: Path) -> pd.Series:
    """A kept Table 3 row with its trust columns as the report computes them now, from the
    scenario's kept files: NashConv (the sum of max(0, gain_i), the largest over runs) from
    ``nashgap_agents.csv``, the beaten states (Benjamini-Hochberg across fires) from
    ``optimality.csv``, which is rewritten with those columns where it lacks them. Without a
    scenario's ``nashgap_agents.csv`` its Nash-gap columns are emptied: no file backs them."""
    from evaluation.trust.optimality import beaten_summary, corrected_flags
    from evaluation.trust.summary import nashconv_of_table

    row = row.copy()
    gaps = folder / NASHGAP_AGENTS_CSV
    if gaps.exists():
        by_run = [nashconv_of_table(g) for _, g in pd.read_csv(gaps).groupby("run", sort=False)]
        top = max(by_run, key=lambda nc: nc["value"])
        row["nashconv"], row["nashconv_ci_high"] = top["value"], top["ci_high"]
    else:  # no file holds the gains it would come from
        row["nashconv"], row["nashconv_ci_high"], row["nash_gap_max_agent"] = float("nan"), float("nan"), ""
    opt = folder / OPTIMALITY_CSV
    if opt.exists():
        table = pd.read_csv(opt)
        if "p_beaten" not in table:
            table = corrected_flags(table)
            atomic_write_text(opt, table.to_csv(index=False, float_format="%.6f"))
        row["n_beaten"], row["beaten_by"] = beaten_summary(table)
    return row


def _pair(spoa_json: Path, runs: Path | None) -> tuple[list, list] | None:
    """The MG and MMDP evaluations a scenario's ``spoa.json`` was made from (folder and pooled
    sources), with ``runs``'s absolute path written ``runs``; None without the file."""
    d = read_json(spoa_json)
    if not d:
        return None

    def side(key: str) -> list:
        s = d.get(key) or {}
        names = [s.get("folder"), *(s.get("sources") or [])]
        return [n.replace(str(runs.resolve()), "runs") if runs is not None and n else n for n in names]

    return side("mg"), side("mmdp")


def reported_runs(report: Path, runs: Path, scenarios: set[str]) -> dict[str, set[str]]:
    """Per scenario the report has a row of (``scenarios``), the runs (``<scenario>/<setting>/seed<k>``)
    it made that row from: every run of the scenario (its pair, and the seeds it pooled or plotted)
    and the runs its pair names in other scenarios (Fig. 8's borrowed MMDP run)."""
    root = runs.resolve()
    out = {}
    for sc in scenarios:
        used = {d.relative_to(runs).as_posix() for d in (runs / sc).glob("*/seed*") if d.is_dir()}
        for name in [n for side in _pair(report / sc / SPOA_JSON, None) or () for n in side if n]:
            folder = Path(name).resolve()  # as the report named it: absolute, or relative like --runs
            if folder.is_relative_to(root):
                used.add(folder.relative_to(root).as_posix().removesuffix("/eval"))
        out[sc] = used
    return out


def kept_scenarios(report: Path, dest: Path, runs: Path, scenarios: list[str]) -> list[str]:
    """Scenarios whose earlier collection stays although this report has them: it paired other
    runs (say seeds 1 and 2 of Fig. 4, without seed 0's pair) while the pair the kept files were
    made from is not on this machine. A collection replaces a scenario only with its own pair, or
    where it holds the earlier pair too."""
    keep = []
    for sc in scenarios:
        old, new = _pair(dest / sc / SPOA_JSON, None), _pair(report / sc / SPOA_JSON, runs)
        if old is None or new is None or old == new:
            continue
        folders = [f for side in old for f in (side[1:] or side[:1]) if f]
        if not all((runs / Path(f).relative_to("runs")).is_dir() for f in folders if f.startswith("runs/")):
            keep.append(sc)
    return keep


def kept_files(dest: Path, scenarios: list[str]) -> list[str]:
    """The files ``dest`` holds for these scenarios (this collection's and earlier ones')."""
    names = [
        f"{sc}/{n}" for sc in scenarios for n in (*SCENARIO_FILES, *KEPT_ACROSS) if (dest / sc / n).exists()
    ]
    names += [
        f"figures/{sc}/{f.name}" for sc in scenarios for f in finished((dest / "figures" / sc).glob("*.png"))
    ]
    names += [f"figures/{f.name}" for f in finished((dest / "figures").glob("fig*.png"))]
    return names


def heatmaps_from_results(dest: Path, scenarios: list[str], png: str) -> Path | None:
    """``figures/<png>`` (``Experiment.heatmaps_png``): one sPoA panel per scenario whose ``spoa.csv``
    ``dest`` keeps (Fig. 5, Fig. 6), wherever each was collected; None if it keeps none."""
    from evaluation.report.plots import spoa_panels
    from wildfire import load_scenario

    items = [
        (load_scenario(sc), pd.read_csv(dest / sc / SPOA_CSV))
        for sc in scenarios
        if (dest / sc / SPOA_CSV).exists()
    ]
    if not items:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        _copy(_png(spoa_panels(items, Path(tmp) / Path(png).stem)), dest / "figures" / png)
    return dest / "figures" / png


def _png(drawn: list[Path]) -> Path:
    """The PNG among the files a figure function wrote (``evaluation.report.plots.save_figure``)."""
    return next(p for p in drawn if p.suffix == ".png")


def fig8_from_results(dest: Path, scenarios: list[str]) -> list[Path]:
    """Fig. 8 of each altruism family from the points ``dest`` keeps for its scenarios (a ``-w``
    variant collected on another machine stays a point of the figure), every point and MG seed on
    one MMDP run (``fig8_partner``); the PNGs written."""
    from evaluation.report.fig8 import fig8_figure

    from .fig8_partner import family_points, of_one_block, on_one_partner

    written = []
    for base, points in family_points(dest, scenarios).items():
        pts = on_one_partner(of_one_block(points)[0])
        with tempfile.TemporaryDirectory() as tmp:
            _, drawn = fig8_figure([p.w for p in pts], [p.seeds for p in pts], Path(tmp) / "fig8")
            _copy(_png(drawn), dest / "figures" / f"{fig8_stem(base)}.png")
        written.append(dest / "figures" / f"{fig8_stem(base)}.png")
    return written


def seed_table_from_results(dest: Path, scenarios: list[str]) -> Path | None:
    """``results/table3_seeds.csv``: the per-MG-seed Table 3 rows of every scenario of ``scenarios``
    that results/ keeps (those collected on other machines too), in that order."""
    tables = [pd.read_csv(f) for sc in scenarios if (f := dest / sc / TABLE3_SEEDS_CSV).exists()]
    if not tables:
        return None
    atomic_write_text(dest / TABLE3_SEEDS_CSV, pd.concat(tables).to_csv(index=False, float_format="%.6f"))
    return dest / TABLE3_SEEDS_CSV


def merge_curves(new: pd.DataFrame | None, old: pd.DataFrame | None) -> pd.DataFrame | None:
    """``new``'s learning curves, then ``old``'s (an earlier collection) for the runs (setting and
    seed) ``new`` lacks, on one step grid; None if neither has any."""
    from evaluation.report.learning_curves import on_grid

    if new is not None and old is not None:
        have = set(zip(new.setting, new.seed, strict=True))
        old = old[[k not in have for k in zip(old.setting, old.seed, strict=True)]]
    parts = [d for d in (new, old) if d is not None and len(d)]
    return on_grid(pd.concat(parts, ignore_index=True)) if parts else None


def finished_curves(curves: pd.DataFrame, runs: Path, scenario: str) -> pd.DataFrame:
    """The learning curves of the runs that finished training in ``runs`` (the report also plots
    runs under way; results/ keeps a run's curve only once it is whole)."""
    keys = list(zip(curves.setting, curves.seed, strict=True))
    done = {k for k in set(keys) if is_trained(runs / scenario / k[0] / k[1])}
    return curves[[k in done for k in keys]]


def curves_into_results(
    report: Path | None,
    dest: Path,
    scenarios: list[str],
    old: dict[str, pd.DataFrame],
    reported: set[str],
    runs: Path,
) -> None:
    """Per scenario ``<scenario>/learning_curves.csv`` (the finished runs of this report's scenarios,
    ``reported``, merged with ``old``, the curves kept before) and Fig. 4's plot of it, so seeds
    trained on different machines share one figure."""
    from evaluation.report.learning_curves import plot

    for sc in scenarios:
        src = report / sc / f"{FIG4_STEM}.csv" if report is not None and sc in reported else None
        new = finished_curves(pd.read_csv(src), runs, sc) if src is not None and src.exists() else None
        curves = merge_curves(new, old.get(sc))
        if curves is None:
            continue
        atomic_write_text(dest / sc / CURVES, curves.to_csv(index=False))
        plot(curves, dest / "figures" / sc / f"{FIG4_STEM}.png")


def kept_curves(dest: Path) -> set[str]:
    """The runs (``<scenario>/<setting>/seed<k>``) whose learning curve ``dest`` keeps."""
    out = set()
    for f in dest.glob(f"*/{CURVES}"):
        d = pd.read_csv(f, usecols=["setting", "seed"]).drop_duplicates()
        out |= {f"{f.parent.name}/{st}/{sd}" for st, sd in zip(d.setting, d.seed, strict=True)}
    return out


def write_results(
    camp: Campaign, runs: Path, report: Path | None, dest: Path, preset: str, ledger: list[dict]
) -> Path:
    """Write ``dest`` (results/) from the report and the run folders, keeping what an earlier
    collection put there for scenarios and runs this machine lacks (all of it with no report: a
    machine that has finished no scenario rebuilds the README and tables from ``dest``); returns
    ``dest``. One change: a collection killed midway leaves ``dest`` as it was. ``preset``: the
    command's, whose seeds an experiment lists; each run's own preset is in its record (``preset_of``)."""
    with atomic_folder(dest) as stage:
        _write_results(camp, runs, report, stage, preset, ledger)
    return Path(dest)


def experiment_records(
    camp: Campaign,
    runs: Path,
    dest: Path,
    used_by: dict[str, set[str]],
    seeds: list[int],
    ledger: list[dict],
    presets: dict[str, dict],
    old_exps: dict[str, dict],
) -> tuple[list[dict], list[dict]]:
    """``campaign.json``'s experiments (status, run records, kept files, CPU-hours, ledger) and
    every run record, this machine's merged into those kept from earlier collections."""
    exps, every_record = [], []
    for exp in camp.experiments:
        old_recs = old_exps.get(exp.id, {}).get("runs", [])
        here = experiment_runs(exp, runs, seeds)
        # collected: used by this report's rows of this experiment (a run trained and evaluated here
        # that they do not use, say scenario 1's MMDP run for Fig. 8 alone, leaves the other
        # experiments' records of that folder, made elsewhere, as they were)
        used = set().union(*(used_by.get(sc, set()) for sc in exp.scenarios))
        for r in here:
            r["collected"] = r["trained"] and r["evaluated"] and r["folder"] in used
        recs = merge_records(here, old_recs)
        for r in recs:  # a kept record keeps the CPU-minutes its own machine's ledger gave it, and its preset
            r.setdefault("cpu_minutes", cpu_minutes(r, ledger))
            r["preset"] = preset_of(r, ledger, presets)
        every_record += recs
        exps.append(
            {
                "id": exp.id,
                "title": exp.title,
                "status": status(recs),
                "runs": recs,
                "files": kept_files(dest, list(exp.scenarios)),
                "cpu_hours": sum(r["cpu_minutes"] for r in recs) / 60,
                "behaviour_states_paper": {k: [list(c) for c in v] for k, v in exp.paper_states.items()},
                "behaviour_states_forest": {k: [list(c) for c in v] for k, v in exp.behaviour_states.items()},
                "ledger": [le for le in ledger if le.get("experiment") == exp.id],
            }
        )
    return exps, every_record


def _write_results(
    camp: Campaign, runs: Path, report: Path | None, dest: Path, preset: str, ledger: list[dict]
) -> None:
    from ..settings import load_presets

    presets = load_presets()
    seeds = list(presets[preset]["seeds"])
    t3 = pd.read_csv(report / TABLE3_CSV) if report is not None else pd.DataFrame(columns=TABLE3_COLUMNS)
    dest.mkdir(parents=True, exist_ok=True)
    before = read_json(dest / "campaign.json")
    old_exps = {e["id"]: e for e in before.get("experiments", [])}
    ledger = merge_ledger(
        [ledger_for_results(le) for le in ledger],
        [ledger_for_results(le) for e in old_exps.values() for le in e.get("ledger", [])],
    )
    ours = t3[t3.scenario.isin(list(camp.paper_table3))][
        TABLE3_COLUMNS + [c for c in t3.columns if c not in TABLE3_COLUMNS]
    ]
    scenarios = camp.scenarios
    if report is None:  # nothing collected here: every scenario stays as kept
        keep = scenarios
    else:
        keep = kept_scenarios(report, dest, runs, scenarios)
        for sc in keep:
            print(
                f"results/: {sc} kept from its earlier collection: this machine lacks the pair it was made "
                "from, and its report pairs other runs",
                file=sys.stderr,
            )
    ours = merge_table3(ours[~ours.scenario.isin(keep)], dest / TABLE3_CSV)
    order = {sc: k for k, sc in enumerate(camp.paper_table3)}
    ours = ours.sort_values("scenario", key=lambda c: c.map(order), kind="stable").reset_index(drop=True)
    text = ours.to_csv(index=False, float_format="%.6f")
    atomic_write_text(dest / TABLE3_CSV, text.replace(str(runs.resolve()), "runs"))
    cmp = comparison_table(camp, ours)
    table_md = comparison_markdown(cmp, camp.target_epoa_within)
    atomic_write_text(dest / TABLE3_MD, table_md)
    old_curves = {sc: pd.read_csv(dest / sc / CURVES) for sc in scenarios if (dest / sc / CURVES).exists()}
    reported = set(t3.scenario)  # a report folder of another scenario is an earlier report's, stale
    if report is not None:
        redrawn = {exp.heatmaps_png for exp in camp.experiments if exp.heatmaps_png}
        copy_scenario_files(
            report, dest, [sc for sc in scenarios if sc not in keep and sc in reported], runs, redrawn
        )
    curves_into_results(report, dest, scenarios, old_curves, reported, runs)
    seed_table_from_results(dest, list(camp.paper_table3))
    for exp in camp.experiments:
        if exp.heatmaps_png:
            heatmaps_from_results(dest, list(exp.scenarios), exp.heatmaps_png)
    fig8_from_results(dest, scenarios)
    used_by = reported_runs(report, runs, reported) if report is not None else {}
    exps, every_record = experiment_records(camp, runs, dest, used_by, seeds, ledger, presets, old_exps)
    old_records = [r for e in old_exps.values() for r in e.get("runs", [])]
    superseded = superseded_trainings(
        before.get("superseded_runs", []), old_records, every_record, date.today().isoformat()
    )
    gone = superseded_cpu_minutes(superseded) / 60
    total = campaign_cpu_minutes(every_record) / 60 + gone  # each run once, though experiments share runs
    atomic_write_json(
        dest / "campaign.json",
        {
            "cpu_hours": total,
            "cpu_hours_superseded": gone,
            "experiments": exps,
            "superseded_runs": superseded,
            "paper_table3": camp.paper_table3,
        },
    )
    notes = (dest / NOTES).read_text(encoding="utf-8") if (dest / NOTES).exists() else ""
    from .figure_numbers import figure_numbers_markdown  # it formats numbers as this module does

    beyond = figure_numbers_markdown(camp, dest)
    atomic_write_text(dest / "README.md", readme(camp, exps, table_md, notes, total, beyond, gone))
