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
scenario or run replaces them, so a campaign can advance one scenario per machine. Learning curves
are merged run by run, so Fig. 4's seeds can be trained on different machines.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from collections.abc import Collection
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

from agents.run_folder import is_trained, listed_sessions
from evaluation import nashgap
from evaluation.poa import TABLE3_COLUMNS
from evaluation.states_section import STATES_FILES
from wildfire.files import atomic_folder, atomic_write, atomic_write_json, atomic_write_text, is_part

from .campaign import FIG8_PREFIX, TABLE3_KEYS, Campaign, Experiment
from .jobs import TRAIN_ORDER, run_key, run_key_parts

NOTES = "notes.md"  # hand-written: where and why our numbers differ; kept across regenerations
# a scenario's small report files and PNG figures, the mid-fire section's (when measured) among them
SCENARIO_FILES = ("spoa.csv", "table3.csv", "behaviour.csv", "optimality.csv", "nashgap_agents.csv", "spoa.json",
                  *(f for f in STATES_FILES if f.endswith((".csv", ".json"))))  # fmt: skip
FIGURES = ("spoa_heatmap.png", "trust_heatmap.png", "fig7_wind.png", "spider_*.png", "visitation_*.png",
           *(f for f in STATES_FILES if f.endswith(".png")))  # fmt: skip
CURVES = "learning_curves.csv"  # per scenario: every run's learning curve, merged across collections
SESSION_GAP_S = 600  # TensorBoard events further apart than this belong to different sessions


def training_minutes(run: Path) -> float | None:
    """Wall minutes a run trained, summed over its sessions: the gaps between consecutive TensorBoard
    events (every rollout logs one), leaving out gaps over ``SESSION_GAP_S`` (a stopped job)."""
    from tbparse import SummaryReader

    tb = run / "tb"
    if not tb.is_dir():
        return None
    df = SummaryReader(str(tb), extra_columns={"wall_time"}).scalars
    if df.empty:
        return None
    t = np.sort(df.wall_time.to_numpy(dtype=float))
    gaps = np.diff(t)
    return float(gaps[gaps <= SESSION_GAP_S].sum() / 60)


def evaluation_minutes(eval_meta: dict) -> float | None:
    """Wall minutes from an evaluation's start to its end (``eval.json``; a resumed one counts the pause)."""
    try:
        a = datetime.fromisoformat(eval_meta["started"])
        b = datetime.fromisoformat(eval_meta["finished"])
    except (KeyError, TypeError, ValueError):
        return None
    return (b - a).total_seconds() / 60


def nashgap_minutes(run: Path) -> dict[str, float | int | None]:
    """A run record's Nash-gap fields: wall minutes of its best responses' training summed over
    agents (one core each), of its before/after evaluations summed, and their workers; None each
    when no Nash gap was measured."""
    gap = nashgap.default_out(run)
    meta = _json(nashgap.result_file(run))
    if not meta:
        return {"nashgap_train_minutes": None, "nashgap_eval_minutes": None, "nashgap_workers": None}
    train = sum(training_minutes(f) or 0.0 for f in sorted(gap.glob("agent*")) if f.is_dir())
    evals = sum(evaluation_minutes(_json(f)) or 0.0 for f in sorted(gap.glob("agent*/eval_*/eval.json")))
    return {
        "nashgap_train_minutes": train,
        "nashgap_eval_minutes": evals,
        "nashgap_workers": meta.get("workers"),
    }


def _json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _distinct(items: list) -> list:
    """``items`` without repeats, in first-seen order (dicts too)."""
    return [x for k, x in enumerate(items) if x not in items[:k]]


def run_record(runs: Path, scenario: str, setting: str, seed: int) -> dict:
    """One run's state and provenance: trained, evaluated, commit, machine, minutes."""
    folder = runs / run_key(scenario, setting, seed)
    conf = _json(folder / "config.json")
    ev = _json(folder / "eval" / "eval.json")
    prov = conf.get("provenance", {})
    sessions = listed_sessions(conf)
    trained = is_trained(folder)
    return {
        "scenario": scenario, "setting": setting, "seed": seed, "folder": str(folder.relative_to(runs)),
        "trained": trained, "evaluated": bool(ev.get("complete")),
        "agent_steps": int(conf.get("hyperparams", {}).get("n_timesteps", 0)) or None,
        "block": conf.get("block"), "episodes": ev.get("episodes"),
        "commit": prov.get("git_commit"), "machine": prov.get("machine"),
        # every session's, oldest first: a run resumed by later code was trained by each commit
        "commits": _distinct([s.get("git_commit") for s in sessions]),
        "machines": _distinct([s.get("machine") for s in sessions]),
        "train_minutes": training_minutes(folder) if trained else None,
        "eval_minutes": evaluation_minutes(ev) if ev.get("complete") else None,
        **nashgap_minutes(folder),
    }  # fmt: skip


def experiment_runs(exp: Experiment, runs: Path, seeds: list[int]) -> list[dict]:
    """Every run an experiment is reported from (``Experiment.report_units``: the MMDP run a Fig. 8
    variant borrows among them), by scenario (the experiment's first), setting and seed."""
    parts = [run_key_parts(f) for f in set().union(*exp.report_units(list(exp.seeds or seeds)))]
    order = {sc: k for k, sc in enumerate(exp.scenarios)}
    parts.sort(key=lambda p: (order.get(p[0], len(order)), p[0], TRAIN_ORDER.index(p[1]), p[2]))
    return [run_record(runs, sc, st, sd) for sc, st, sd in parts]


def is_collected(rec: dict) -> bool:
    """Whether a run record is trained, evaluated and in results/: a report used it (``collected``;
    records written before that flag existed were collected by construction)."""
    return bool(rec.get("trained") and rec.get("evaluated") and rec.get("collected", True))


def status(records: list[dict]) -> str:
    """``done``, ``partial`` or ``not started``."""
    if records and all(is_collected(r) for r in records):
        return "done"
    return "partial" if any(r["trained"] or r["evaluated"] for r in records) else "not started"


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


def number_cell(v, d: int = 3) -> str:
    """A number in the README's tables; "—" for a missing one (None, NaN, inf)."""
    return "—" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.{d}f}"


def comparison_markdown(cmp: pd.DataFrame, within: float) -> str:
    """``table3.md``: one row per scenario, each quantity as paper / ours (eq. 18) / ours (authors')."""
    head = ["scenario", *[f"{k}: paper / eq. 18 / authors'" for k in ("ePoA", "mean dPoA", "std dPoA", "max dPoA")],
            "ePoA 95% CI (eq. 18)", f"ePoA within {within:g} (eq. 18 / authors')"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in cmp.itertuples():
        cells = [r.scenario]
        for k in TABLE3_KEYS:
            cells.append(f"{number_cell(getattr(r, f'paper_{k}'), 3)} / {number_cell(getattr(r, f'ours_{k}'))} / "
                         f"{number_cell(getattr(r, f'authors_{k}'))}")  # fmt: skip
        cells.append(r.epoa_ci or "not run yet")
        yn = {True: "yes", False: "no", None: "—"}
        cells.append(f"{yn[r.within_target]} / {yn[r.within_target_authors]}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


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
            if f.is_file() and f.name != CURVES  # merged across machines: curves_into_results rewrites it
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
    """``new``'s rows, then the rows of ``old_csv`` (an earlier collection) for scenarios ``new`` lacks."""
    if not old_csv.exists():
        return new
    old = pd.read_csv(old_csv)
    kept = old[~old.scenario.isin(set(new.scenario))]
    if new.empty:
        return kept.reset_index(drop=True)
    return pd.concat([new, kept], ignore_index=True) if len(kept) else new


def merge_records(new: list[dict], old: list[dict]) -> list[dict]:
    """Each run's record from this collection, or the earlier collection's one where that one is
    in results/ and this one is not (the files results/ keeps are its run's), or where this machine
    has no trace of the run and the earlier one had trained or evaluated it; then the earlier
    records of runs this collection does not list (another preset's seeds), as they were."""
    before = {r["folder"]: r for r in old}
    out = []
    for r in new:
        o = before.get(r["folder"])
        absent = not (r["trained"] or r["evaluated"])
        keep_old = o is not None and (
            (is_collected(o) and not is_collected(r)) or (absent and (o["trained"] or o["evaluated"]))
        )
        out.append(o if keep_old else r)
    listed = {r["folder"] for r in new}
    return out + [o for o in old if o["folder"] not in listed]


LEDGER_FOLDERS = ("trained", "evaluated", "nashgaps")  # a ledger entry's lists of run folders


def ledger_for_results(entry: dict) -> dict:
    """A ledger entry with its run folders named as results/ names runs,
    ``runs/<scenario>/<setting>/seed<k>[/eval]``, whatever machine's runs folder held them."""

    def name(path: str) -> str:
        parts = Path(path).parts
        return "/".join(("runs", *parts[-4 if parts[-1] == "eval" else -3 :]))

    return entry | {k: [name(f) for f in entry[k]] for k in LEDGER_FOLDERS if isinstance(entry.get(k), list)}


def merge_ledger(new: list[dict], old: list[dict]) -> list[dict]:
    """The earlier collections' ledger entries, then this machine's ones not among them."""
    seen = {json.dumps(e, sort_keys=True) for e in old}
    return [*old, *(e for e in new if json.dumps(e, sort_keys=True) not in seen)]


def _pair(spoa_json: Path, runs: Path | None) -> tuple[list, list] | None:
    """The MG and MMDP evaluations a scenario's ``spoa.json`` was made from (folder and pooled
    sources), with ``runs``'s absolute path written ``runs``; None without the file."""
    d = _json(spoa_json)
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
        for name in [n for side in _pair(report / sc / "spoa.json", None) or () for n in side if n]:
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
        old, new = _pair(dest / sc / "spoa.json", None), _pair(report / sc / "spoa.json", runs)
        if old is None or new is None or old == new:
            continue
        folders = [f for side in old for f in (side[1:] or side[:1]) if f]
        if not all((runs / Path(f).relative_to("runs")).is_dir() for f in folders if f.startswith("runs/")):
            keep.append(sc)
    return keep


def kept_files(dest: Path, scenarios: list[str]) -> list[str]:
    """The files ``dest`` holds for these scenarios (this collection's and earlier ones')."""
    names = [f"{sc}/{n}" for sc in scenarios for n in (*SCENARIO_FILES, CURVES) if (dest / sc / n).exists()]
    names += [
        f"figures/{sc}/{f.name}" for sc in scenarios for f in finished((dest / "figures" / sc).glob("*.png"))
    ]
    names += [f"figures/{f.name}" for f in finished((dest / "figures").glob("fig*.png"))]
    return names


def heatmaps_from_results(dest: Path, scenarios: list[str], stem: str) -> Path | None:
    """``figures/<stem>.png``: one sPoA panel per scenario whose ``spoa.csv`` ``dest`` keeps (Fig. 5,
    Fig. 6), wherever each was collected; None if it keeps none."""
    from evaluation.plots import spoa_panels
    from wildfire import load_scenario

    items = [(load_scenario(sc), pd.read_csv(dest / sc / "spoa.csv")) for sc in scenarios
             if (dest / sc / "spoa.csv").exists()]  # fmt: skip
    if not items:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        spoa_panels(items, Path(tmp) / stem)
        _copy(Path(tmp) / f"{stem}.png", dest / "figures" / f"{stem}.png")
    return dest / "figures" / f"{stem}.png"


def fig8_from_results(dest: Path, scenarios: list[str]) -> list[Path]:
    """Fig. 8 of each altruism family from the points ``dest`` keeps for its scenarios (a ``-w``
    variant collected on another machine stays a point of the figure), every point on one MMDP run
    (``fig8_partner``); the PNGs written."""
    from evaluation.plots import dpoa_vs_altruism
    from evaluation.report import fig8_stem

    from .fig8_partner import family_points, on_one_partner

    written = []
    for base, points in family_points(dest, scenarios).items():
        pts = on_one_partner(points)
        with tempfile.TemporaryDirectory() as tmp:
            dpoa_vs_altruism([p.w for p in pts], [p.dpoa_mean for p in pts], [p.dpoa_std for p in pts],
                             Path(tmp) / "fig8")  # fmt: skip
            _copy(Path(tmp) / "fig8.png", dest / "figures" / f"{fig8_stem(base)}.png")
        written.append(dest / "figures" / f"{fig8_stem(base)}.png")
    return written


def merge_curves(new: pd.DataFrame | None, old: pd.DataFrame | None) -> pd.DataFrame | None:
    """``new``'s learning curves, then ``old``'s (an earlier collection) for the runs (setting and
    seed) ``new`` lacks, on one step grid; None if neither has any."""
    from evaluation.learning_curves import on_grid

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
    from evaluation.learning_curves import FIG4_STEM, plot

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


def cpu_minutes(rec: dict, ledger: list[dict]) -> float:
    """A run's CPU-minutes: its training minutes (one core) plus its evaluation minutes times the
    evaluation workers the ledger's newest entry for it names (the main job's default when none
    does; a run evaluated again here takes this machine's entry, which comes last), plus its
    Nash gap's: best-response minutes (one core each) and evaluation minutes times its workers."""
    from .cli import DEFAULT_EVAL_WORKERS

    folder = f"runs/{rec['folder']}/eval"  # as ledger_for_results names it
    workers = next((int(le.get("eval_workers", DEFAULT_EVAL_WORKERS)) for le in reversed(ledger)
                    if folder in le.get("evaluated", [])), DEFAULT_EVAL_WORKERS)  # fmt: skip
    gap = (rec.get("nashgap_train_minutes") or 0.0) + (rec.get("nashgap_eval_minutes") or 0.0) * int(
        rec.get("nashgap_workers") or DEFAULT_EVAL_WORKERS
    )
    return (rec["train_minutes"] or 0.0) + (rec["eval_minutes"] or 0.0) * workers + gap


TRAINING_KEYS = ("folder", "commit", "machine", "train_minutes")  # what tells one training from another


def _identity(rec: dict, keys: tuple[str, ...]) -> str:
    return json.dumps([rec.get(k) for k in keys], sort_keys=True, default=str)


def campaign_cpu_minutes(records: list[dict]) -> float:
    """The CPU-minutes of all ``records`` (each with its ``cpu_minutes``), every training counted
    once and every evaluation of it once: two experiments list one run alike, a run evaluated
    again keeps its one training, and a folder trained again on another machine is another run."""
    trainings = {_identity(r, TRAINING_KEYS): r["train_minutes"] or 0.0 for r in records}
    rest = {_identity(r, (*TRAINING_KEYS, "cpu_minutes")): r["cpu_minutes"] - (r["train_minutes"] or 0.0)
            for r in records}  # fmt: skip
    return sum(trainings.values()) + sum(rest.values())


def _minutes(records: list[dict], key: str) -> float:
    return float(sum(r[key] for r in records if r.get(key) is not None))


def _gap_minutes(records: list[dict]) -> str:
    """The README's Nash-gap minutes of an experiment: "—" where no run recorded any (none measured,
    or records kept from before runs recorded them)."""
    if all(r.get("nashgap_train_minutes") is None for r in records):
        return "—"
    return f"{_minutes(records, 'nashgap_train_minutes') + _minutes(records, 'nashgap_eval_minutes'):.0f}"


def readme(
    camp: Campaign, exps: list[dict], table_md: str, preset: str, notes: str, cpu_h: float, beyond: str = ""
) -> str:
    """``results/README.md``; ``beyond``: the section on the experiments beyond Table 3 (``figure_numbers``)."""
    out = [
        "# The paper, reproduced with wildfire-spoa",
        "",
        "Made by `wildfire-spoa reproduce` (this folder is rewritten by it; a scenario collected earlier, "
        "perhaps on another machine, is kept until it is collected again; `notes.md` is written by hand).",
        f"Every run uses the `{preset}` preset unless a row says otherwise; sPoA is taken from one MG/MMDP pair "
        "(seed 0), the paper's protocol. Re-run or continue the whole campaign with",
        "",
        "```bash",
        f"wildfire-spoa reproduce --preset {preset}",
        "```",
        "",
        "or one experiment with `--only ID`; it skips what is done. Minutes are wall minutes on the machine "
        "named, summed over the experiment's runs (training: one core per run; evaluation: its workers; "
        "Nash gap: its best responses, one core each, and their evaluations). "
        f"CPU-hours so far, each run counted once: {cpu_h:.1f}.",
        "",
        "## Experiments",
        "",
        "| id | experiment | status | runs done | commit | machine | training min | evaluation min | Nash gap min | command |",
        "|---|---|---|---|---|---|---|---|---|---|",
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
        out.append(
            f"| {e['id']} | {e['title']} | {e['status']} | {done}/{len(recs)} | {', '.join(c[:12] for c in commits)} | "
            f"{'; '.join(machines)} | {_minutes(recs, 'train_minutes'):.0f} | {_minutes(recs, 'eval_minutes'):.0f} | "
            f"{_gap_minutes(recs)} | "
            f"`wildfire-spoa reproduce --only {e['id']} --preset {preset}` |"
        )
    out += ["", "## Table 3", "", "Each cell: the paper's value / ours by eq. 18 over S0 (the primary convention) / "
            "ours as the authors' code computes it (ePoA as the ratio of means, dPoA over the walled grid with "
            "zeros outside S0). Our full rows, with CIs, critical states and the trust columns: `table3.csv`.", "",
            table_md]  # fmt: skip
    if beyond:
        out += [beyond.rstrip("\n"), ""]
    figs = sorted({f for e in exps for f in e["files"] if f.startswith("figures/")})
    if figs:
        out += ["## Figures", ""]
        top = [f for f in figs if f.count("/") == 1]
        out += [f"- [{Path(f).stem}]({f})" for f in top]
        by_sc: dict[str, list[str]] = {}
        for f in figs:
            if f.count("/") == 2:
                by_sc.setdefault(f.split("/")[1], []).append(f)
        out += [f"- {sc}: " + ", ".join(f"[{Path(f).stem}]({f})" for f in fs) for sc, fs in by_sc.items()]
        out.append("")
    states = [(e["id"], sc, p, q) for e in exps for sc, ps in e["behaviour_states_paper"].items()
              for p, q in zip(ps, e["behaviour_states_forest"][sc], strict=True)]  # fmt: skip
    if states:
        out += ["## Behaviour states", "", "The paper's cells are read in the published environment's "
                "coordinates (counted from the wall ring, as the authors' scripts configure it), so ours are "
                "theirs minus (1, 1):", ""]  # fmt: skip
        for eid, sc, p, q in states:
            spider = f"figures/{sc}/spider_chosen_{q[0]}_{q[1]}.png"
            what = (f"[spider]({spider}), [visitation](figures/{sc}/visitation_chosen_{q[0]}_{q[1]}.png), "
                    f"metrics in `{sc}/behaviour.csv`" if spider in figs else "not run yet")  # fmt: skip
            out.append(f"- {eid}: {sc} paper ({p[0]}, {p[1]}) = ours ({q[0]}, {q[1]}): {what}")
        out.append("")
    if notes.strip():
        out += ["## Where our numbers differ, and why", "", notes.strip(), ""]
    return "\n".join(out)


def write_results(
    camp: Campaign, runs: Path, report: Path | None, dest: Path, preset: str, ledger: list[dict]
) -> Path:
    """Write ``dest`` (results/) from the report and the run folders, keeping what an earlier
    collection put there for scenarios and runs this machine lacks (all of it with no report: a
    machine that has finished no scenario rebuilds the README and tables from ``dest``); returns
    ``dest``. One change: a collection killed midway leaves ``dest`` as it was."""
    with atomic_folder(dest) as stage:
        _write_results(camp, runs, report, stage, preset, ledger)
    return Path(dest)


def _write_results(
    camp: Campaign, runs: Path, report: Path | None, dest: Path, preset: str, ledger: list[dict]
) -> None:
    from .cli import load_presets

    seeds = list(load_presets()[preset]["seeds"])
    t3 = pd.read_csv(report / "table3.csv") if report is not None else pd.DataFrame(columns=TABLE3_COLUMNS)
    dest.mkdir(parents=True, exist_ok=True)
    before = _json(dest / "campaign.json")
    old_exps = {e["id"]: e for e in before.get("experiments", [])}
    ledger = merge_ledger([ledger_for_results(le) for le in ledger],
                          [ledger_for_results(le) for e in old_exps.values() for le in e.get("ledger", [])])  # fmt: skip
    ours = t3[t3.scenario.isin(list(camp.paper_table3))][
        TABLE3_COLUMNS + [c for c in t3.columns if c not in TABLE3_COLUMNS]
    ]
    scenarios = camp.scenarios
    if report is None:  # nothing collected here: every scenario stays as kept
        keep = scenarios
    else:
        keep = kept_scenarios(report, dest, runs, scenarios)
        for sc in keep:
            print(f"results/: {sc} kept from its earlier collection: this machine lacks the pair it was made "
                  "from, and its report pairs other runs", file=sys.stderr)  # fmt: skip
    ours = merge_table3(ours[~ours.scenario.isin(keep)], dest / "table3.csv")
    order = {sc: k for k, sc in enumerate(camp.paper_table3)}
    ours = ours.sort_values("scenario", key=lambda c: c.map(order), kind="stable").reset_index(drop=True)
    text = ours.to_csv(index=False, float_format="%.6f")
    atomic_write_text(dest / "table3.csv", text.replace(str(runs.resolve()), "runs"))
    cmp = comparison_table(camp, ours)
    table_md = comparison_markdown(cmp, camp.target_epoa_within)
    atomic_write_text(dest / "table3.md", table_md)
    old_curves = {sc: pd.read_csv(dest / sc / CURVES) for sc in scenarios if (dest / sc / CURVES).exists()}
    reported = set(t3.scenario)  # a report folder of another scenario is an earlier report's, stale
    if report is not None:
        redrawn = {f"{exp.heatmaps}.png" for exp in camp.experiments if exp.heatmaps}
        copy_scenario_files(report, dest, [sc for sc in scenarios if sc not in keep and sc in reported], runs,
                            redrawn)  # fmt: skip
    curves_into_results(report, dest, scenarios, old_curves, reported, runs)
    for exp in camp.experiments:
        if exp.heatmaps:
            heatmaps_from_results(dest, list(exp.scenarios), exp.heatmaps)
    fig8_from_results(dest, scenarios)
    used_by = reported_runs(report, runs, reported) if report is not None else {}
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
        for r in recs:  # a kept record keeps the CPU-minutes its own machine's ledger gave it
            r.setdefault("cpu_minutes", cpu_minutes(r, ledger))
        every_record += recs
        exps.append({
            "id": exp.id, "title": exp.title, "status": status(recs), "runs": recs,
            "files": kept_files(dest, list(exp.scenarios)),
            "cpu_hours": sum(r["cpu_minutes"] for r in recs) / 60,
            "behaviour_states_paper": {k: [list(c) for c in v] for k, v in exp.paper_states.items()},
            "behaviour_states_forest": {k: [list(c) for c in v] for k, v in exp.behaviour_states.items()},
            "ledger": [le for le in ledger if le.get("experiment") == exp.id],
        })  # fmt: skip
    total = campaign_cpu_minutes(every_record) / 60  # each run once, though experiments share runs
    atomic_write_json(dest / "campaign.json", {"preset": preset, "cpu_hours": total, "experiments": exps,
                                               "paper_table3": camp.paper_table3})  # fmt: skip
    notes = (dest / NOTES).read_text(encoding="utf-8") if (dest / NOTES).exists() else ""
    from .figure_numbers import figure_numbers_markdown  # it formats numbers as this module does

    beyond = figure_numbers_markdown(camp, dest)
    atomic_write_text(dest / "README.md", readme(camp, exps, table_md, preset, notes, total, beyond))
