"""``wildfire-spoa report [--runs runs]``: Table 3 of every evaluated scenario, figures and critical states.

Layout it reads: ``<runs>/<scenario>/<setting>/seed<k>/`` is a trained run (policy.json,
policy.safetensors, game.json) and ``.../seed<k>/eval/`` its finished evaluation (written there by
``wildfire-spoa evaluate --policy <run folder>``). A scenario is reported when it has at
least one MG and one MMDP evaluation with the same states and episode counts. With several seeds
the MG side is the per-state worst of them and the MMDP side the per-state best (``--single``: the
lowest seed only). Writes into ``<runs>/report/``: ``table3.csv``/``.md``/``.tex``, ``report.md``
(sources and critical states), ``fig5_spoa.png/.pdf``, ``fig8_dpoa_vs_w.png/.pdf`` (when
scenario1-w* runs exist), and per scenario ``<scenario>/`` with spoa.csv, table3.csv, spoa.json,
heatmaps, merged evaluations (``mg_worst/``, ``mmdp_best/``) and, with ``--behaviour-episodes``,
behaviour.csv, spider and visitation figures at the states of highest and lowest sPoA; and
``explorer.html``, the page where a click on a fire replays both teams (``evaluation.report.explorer``).

Trust: ``optimality.csv`` compares the MMDP side with every cooperative reference
(``evaluation.trust.optimality``; the greedy one is evaluated when missing unless ``--no-references``),
Table 3 counts the states where it is beaten (``n_beaten``, ``beaten_by``), reads each MG run's
``nashgap/nashgap.json`` when there is one (``nashconv``, ``nashconv_ci_high``,
``nash_gap_max_agent``; each agent's gain in ``nashgap_agents.csv``), and ``trust_heatmap``
shows sPoA beside sPoS (best MG seed) and the optimality gap. ``--optimum best-of-references``
divides by the per-state best cooperative value.
An MG scenario ``<base>-w<w>`` without MMDP runs borrows the MMDP evaluation of ``<base>`` (or of
another ``<base>-w*``) when the games agree but for the altruism weight (``PAIRING_RULE``).
Where ``<base>-w1.0`` has MG evaluations (the w = 1 control), each of ``<base>``'s scenarios also
splits sPoA into the price of self-interest and of learning apart (``evaluation.poa.decomposition``).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from agents.kernels.threads import limit_threads
from agents.run_folder import initialisation, run_block
from wildfire.checks import MAX_BOOTSTRAP, check_int, seed_arg
from wildfire.files import atomic_folder, atomic_write_text, check_writable, is_part
from wildfire.scenarios import altruism_variant

from ..montecarlo.store import EvalData, combine_evaluations, game_key, load_evaluation
from ..poa.decomposition import TABLE3_COLUMNS as SPLIT_COLUMNS
from ..poa.decomposition import Decomposition, decompose
from ..poa.metrics import FDR, TABLE3_COLUMNS, PoAResult, compute_poa, walled_grid_cells
from ..poa.pairing import PAIRING_RULE, W_FREE, W_RE, find_evaluations, mmdp_partner, side
from ..poa.spoa import check_control, check_pair, write_spoa
from ..trust.optimality import beaten_summary, collect_references, optimality_table, per_state_gap
from ..trust.summary import (
    OPTIMA,
    TRUST_COLUMNS,
    beaten_lines,
    nashgap_candidates,
    nashgap_table,
    read_nashgap,
)
from .behaviour_section import behaviour_section, remove_behaviour_files
from .fig8 import fig8_figure, slope_words
from .figure_names import (
    FIG5_STEM,
    FIG7_STEM,
    NASHGAP_AGENTS_CSV,
    NASHGAP_CANDIDATES_CSV,
    OPTIMALITY_CSV,
    REPORT_DIR,
    REPORT_MD,
    SPOA_SEEDS_CSV,
    TABLE3_CSV,
    TABLE3_MD,
    TABLE3_SEEDS_CSV,
    TABLE3_TEX,
    TRUST_HEATMAP,
    fig8_stem,
)
from .learning_curves import write_learning_curves
from .seed_table import SEED_VALUE_COLUMNS, equilibria_lines, seed_rows, write_seed_table
from .states_section import states_section
from .table3_format import both_conventions_line, fmt, table3_latex, table3_markdown

REBASED = (".json", ".md", ".csv", ".html", ".tex")  # the report's text files, which may name its folder


class NothingToReport(ValueError):
    """No scenario of the runs folder has finished MG and MMDP evaluations (any other
    ``ValueError`` of the report is a fault in what it found)."""


def build_report(runs: Path, out: Path | None = None, *args, **kwargs) -> Path:
    """Write the report (``report_into``'s arguments) into a copy beside its folder (``<runs>/report``
    by default) and swap it in at the end, so a killed report leaves the previous one whole; returns
    its folder."""
    final = Path(out or runs / REPORT_DIR)
    with atomic_folder(final) as stage:
        report_into(runs, stage, *args, **kwargs)
        rebase_paths(stage, final)
    return final


def rebase_paths(stage: Path, final: Path) -> None:
    """The paths of ``stage`` that the report's text files name (a merged evaluation's folder in
    ``spoa.json``), named as they will be once it is moved to ``final``."""
    pairs = [(str(stage.resolve()), str(final.resolve())), (str(stage), str(final))]
    for f in stage.rglob("*"):
        if f.suffix not in REBASED or not f.is_file():
            continue
        text = f.read_text(encoding="utf-8")
        new = text
        for a, b in pairs:
            new = new.replace(a, b)
        if new != text:
            atomic_write_text(f, new)


@dataclass(frozen=True)
class _Options:
    """``report_into``'s options, as one value for the functions that write its parts."""

    single: bool
    ci: str
    n_boot: int
    behaviour_episodes: int
    seed: int
    plots: bool
    references: bool
    optimum: str
    level: float
    workers: int
    behaviour_states: dict[str, list[tuple[int, int]]] | None


@dataclass
class _Sides:
    """The evaluations one scenario's sPoA compares."""

    mg: EvalData  # the MG side: per state the worst of the seeds used
    mg_best: EvalData  # per state the best of the MG seeds used (sPoS)
    mm: EvalData  # the MMDP side: per state the best of the seeds used
    used_mg: list[Path]
    used_mm: list[Path]
    seeds_mg: list[Path]  # every MG seed's evaluation: each gets its own Table 3 row (``seed_rows``)
    mm_scenario: str  # the scenario folder the MMDP side comes from (``PAIRING_RULE``)
    left_out: list[Path]  # MMDP evaluations ``--single`` leaves out, compared as references


@dataclass
class _ScenarioPart:
    """One scenario's share of the report: its Table 3 row, its sPoA panel and its lines."""

    row: dict
    panel: tuple
    text: list[str]
    seeds: list[dict]  # a Table 3 row per MG seed (``seed_table``)


def report_into(
    runs: Path,
    out: Path,
    single: bool = False,
    ci: str = "bootstrap",
    n_boot: int = 1000,
    behaviour_episodes: int = 0,
    seed: int = 0,
    plots: bool = True,
    references: bool = True,
    optimum: str = "mmdp",
    level: float = 0.95,
    workers: int = 1,
    behaviour_states: dict[str, list[tuple[int, int]]] | None = None,
) -> None:
    """Write the report into ``out``. Raises ``NothingToReport`` when nothing is evaluated.

    ``references``: evaluate the greedy reference when it is missing (one more evaluation per
    scenario, ``workers`` processes); references already evaluated are compared either way.
    ``optimum``: ``mmdp`` (the MMDP side, the paper's) or ``best-of-references`` (per state the
    best of the MMDP side and the references with the same episode count: V* is at least every
    policy's value, so the best is the tighter estimate of the optimum).
    ``behaviour_states``: per scenario, initial fires (forest coordinates) whose behaviour metrics
    are computed besides those of the highest- and lowest-sPoA states."""
    if optimum not in OPTIMA:
        raise ValueError(f"optimum = {optimum!r} is invalid: one of {list(OPTIMA)}")
    opts = _Options(
        single,
        ci,
        n_boot,
        behaviour_episodes,
        seed,
        plots,
        references,
        optimum,
        level,
        workers,
        behaviour_states,
    )
    scenarios = sorted(
        d.name for d in runs.iterdir() if d.is_dir() and d.name != REPORT_DIR and not is_part(d)
    )
    parts = [part for sc in scenarios if (part := _report_scenario(runs, sc, out, opts)) is not None]
    if not parts:
        raise NothingToReport(
            f"{runs}: no scenario has finished MG and MMDP evaluations under <scenario>/<setting>/seed<k>/eval"
        )
    rows = [part.row for part in parts]
    t3 = _write_table3(out, rows)
    write_seed_table(out / TABLE3_SEEDS_CSV, [r for part in parts for r in part.seeds])
    seeds = {part.row["scenario"]: part.seeds for part in parts}
    fig8 = _report_figures(runs, out, rows, [part.panel for part in parts], seeds) if plots else []
    md = ["# sPoA report\n", table3_markdown(t3), *fig8, "", *(line for part in parts for line in part.text)]
    atomic_write_text(out / REPORT_MD, "\n".join(md))


def _report_scenario(runs: Path, sc: str, out: Path, opts: _Options) -> _ScenarioPart | None:
    """Scenario ``sc``'s sPoA, trust files, figures and sections into ``out/<sc>``; None when it
    lacks a finished MG or MMDP evaluation."""
    sides = _sides(runs, sc, out / sc, opts.single)
    if sides is None:
        return None
    so = out / sc
    mg, mm = sides.mg, sides.mm
    check_pair(mg, mm, W_FREE if sides.mm_scenario != sc else ())
    refs, ref_notes = collect_references(
        runs, sides.mm_scenario, mm, sides.left_out, opts.references, opts.workers
    )
    opt = optimality_table(mm.centers, mm.returns, {k: v.returns for k, v in refs.items()}, opts.level)
    for stale in (
        OPTIMALITY_CSV,
        NASHGAP_AGENTS_CSV,
        NASHGAP_CANDIDATES_CSV,
        f"{TRUST_HEATMAP}.png",
        f"{TRUST_HEATMAP}.pdf",
    ):
        (so / stale).unlink(missing_ok=True)
    target, opt_note, divides_by = _optimum(mm, refs, opts.optimum, so)
    res = compute_poa(
        mg.returns,
        target.returns,
        mg.centers,
        scenario=sc,
        ci=opts.ci,
        n_boot=opts.n_boot,
        seed=opts.seed,
        grid_cells=walled_grid_cells(mg.config.n),
        mg_best_returns=sides.mg_best.returns,
        level=opts.level,
    )
    split = _control_split(runs, sc, mg, target, res.summary["sign"], so, opts)
    blocks = {"mg_block": blocks_of(sides.used_mg), "mmdp_block": blocks_of(sides.used_mm)}
    write_spoa(
        mg,
        target,
        so,
        res,
        plots=opts.plots,
        split=split[:2] if split else None,
        optimality=per_state_gap(opt) if refs else None,
        blocks=blocks,
    )
    row, nash_lines = _table3_row(res, sides, opts.optimum, refs, opt, so)
    row |= blocks
    seeds, seed_values = seed_rows(
        sc,
        sides.seeds_mg,
        target,
        row["n_beaten"],
        ci=opts.ci,
        n_boot=opts.n_boot,
        seed=opts.seed,
        grid_cells=walled_grid_cells(mg.config.n),
        level=opts.level,
    )
    write_seed_table(so / TABLE3_SEEDS_CSV, seeds)
    write_seed_table(so / SPOA_SEEDS_CSV, seed_values, SEED_VALUE_COLUMNS)
    if split is not None:
        row |= split[1].summary
        row["control_runs"] = ";".join(str(p.parent) for p in split[2])
    text = [
        *_sides_lines(sc, sides, row, opt_note),
        *_poa_lines(row, res, mg.config.n, len(sides.used_mg)),
        *equilibria_lines(seeds),
        *_split_lines(row, split is not None),
        *_trust_lines(row, refs, ref_notes, nash_lines, opts.level, divides_by),
    ]
    text += _scenario_sections(runs, sc, so, sides, res, opt if refs else None, opts)
    text.append("")
    return _ScenarioPart(row, (mg.config, res.table), text, seeds)


def _sides(runs: Path, sc: str, so: Path, single: bool) -> _Sides | None:
    """The MG and MMDP sides of scenario ``sc`` (merged into ``so`` when several seeds are used);
    None when it lacks a finished MG or MMDP evaluation."""
    mg_ev = find_evaluations(runs, sc, "mg")
    if not mg_ev:
        return None
    mm_sc, mm_ev = mmdp_partner(runs, sc, mg_ev[0])
    if not mm_ev:
        return None
    used_mg = mg_ev[:1] if single else mg_ev
    used_mm = mm_ev[:1] if single else mm_ev
    mg = side(mg_ev, "worst", so / "mg_worst", single)
    mg_best = side(mg_ev, "best", so / "mg_best", single) if len(used_mg) > 1 else mg
    mm = side(mm_ev, "best", so / "mmdp_best", single)
    return _Sides(mg, mg_best, mm, used_mg, used_mm, mg_ev, mm_sc, mm_ev[1:] if single else [])


def _control_split(
    runs: Path, sc: str, mg: EvalData, target: EvalData, sign: str, so: Path, opts: _Options
) -> tuple[EvalData, Decomposition, list[Path]] | None:
    """The w = 1 control of ``sc`` (the MG evaluations of ``<base>-w1.0``, per state the best of
    its seeds, as the MMDP side: it plays the MMDP's game), the decomposition of sPoA it gives and
    its evaluations; None without one, or for ``sc`` itself the control."""
    m = W_RE.match(sc)
    name = altruism_variant(m.group("base") if m else sc, 1.0)
    ev = [] if name == sc else find_evaluations(runs, name, "mg")
    if not ev:
        return None
    used = ev[:1] if opts.single else ev
    ctrl = side(ev, "best", so / "control_best", opts.single)
    check_control(ctrl, mg, target)
    options = {"ci": opts.ci, "n_boot": opts.n_boot, "level": opts.level, "seed": opts.seed}
    split = decompose(
        mg.returns,
        ctrl.returns,
        target.returns,
        mg.centers,
        sign,
        grid_cells=walled_grid_cells(mg.config.n),
        **options,
    )
    return ctrl, split, used


def began_line(what: str, runs: list[Path]) -> str:
    """How each of ``runs`` began (``run_folder.initialisation``): a warm start can select the
    equilibrium the MG side finds, so the report says which runs had one."""
    return f"- how the {what} runs began: " + "; ".join(f"{r}: {initialisation(r)}" for r in runs)


def _split_lines(row: dict, has_control: bool) -> list[str]:
    """The report's line on the price of self-interest and of learning apart (none without a control)."""
    if not has_control:
        return []
    f = "{:.3f} [{:.3f}, {:.3f}]".format
    si = f(row["p_self_interest"], row["p_self_interest_ci_low"], row["p_self_interest_ci_high"])
    la = f(row["p_learning_apart"], row["p_learning_apart_ci_low"], row["p_learning_apart_ci_high"])
    return [
        f"- w = 1 control ({row['control_runs']}): price of self-interest {si}, price of learning apart {la} "
        f"(means over S0; ratios of means {row['p_self_interest_ratio_of_means']:.3f} and "
        f"{row['p_learning_apart_ratio_of_means']:.3f}); their product per fire is sPoA",
        began_line("control", [Path(r) for r in row["control_runs"].split(";")]),
    ]


def _optimum(mm: EvalData, refs: dict[str, EvalData], optimum: str, so: Path) -> tuple[EvalData, str, str]:
    """What sPoA divides by: the evaluation, the report's line on it (or "") and its name
    (``mmdp`` or ``best-of-references``)."""
    if optimum != "best-of-references":
        return mm, "", "mmdp"
    if not refs:
        return mm, "- optimum: best-of-references asked, but no reference is evaluated: the MMDP side", "mmdp"
    key = game_key(mm.meta["game"])
    fits = {
        k: v.returns.shape == mm.returns.shape and game_key(v.meta["game"]) == key for k, v in refs.items()
    }
    same = [refs[k].folder for k, ok in fits.items() if ok]
    skipped = [k for k, ok in fits.items() if not ok]
    target = load_evaluation(combine_evaluations([mm.folder, *same], "best", so / "optimum_best"))
    note = f"- optimum: per state the best of the MMDP side and {len(same)} reference(s)" + (
        f" ({', '.join(skipped)} left out: other episode counts or game names)" if skipped else ""
    )
    return target, note, "best-of-references" if same else "mmdp"


# Table 3's columns on where each side comes from: its runs and the blocks that trained them
SIDE_COLUMNS = ["mg_runs", "mmdp_runs", "mg_block", "mmdp_block"]


def blocks_of(evals: list[Path]) -> str:
    """The hyperparameter blocks of the runs behind ``evals`` (their evaluation folders), in
    order, each once, ``;``-joined (``?`` for a run that records none): Table 3 says how each side
    was trained, so that pairs of different protocols are never read as one."""
    return ";".join(dict.fromkeys(run_block(e.parent) or "?" for e in evals))


def _table3_row(
    res: PoAResult, sides: _Sides, optimum: str, refs: dict[str, EvalData], opt: pd.DataFrame, so: Path
) -> tuple[dict, list[str]]:
    """The scenario's Table 3 row and the report's lines on the Nash gap; writes the optimality
    table and each agent's Nash gain into ``so`` when there are any."""
    row = dict(res.summary)
    row["mg_runs"] = ";".join(str(p.parent) for p in sides.used_mg)
    row["mmdp_runs"] = ";".join(str(p.parent) for p in sides.used_mm)
    row["optimum"] = optimum if refs else "mmdp"
    if refs:
        row["n_beaten"], row["beaten_by"] = beaten_summary(opt)
        atomic_write_text(so / OPTIMALITY_CSV, opt.to_csv(index=False, float_format="%.6f"))
    else:
        row["n_beaten"], row["beaten_by"] = float("nan"), ""
    nash, nash_lines = read_nashgap([p.parent for p in sides.used_mg])
    row |= nash
    gaps = nashgap_table([p.parent for p in sides.used_mg])
    if gaps is not None:
        atomic_write_text(so / NASHGAP_AGENTS_CSV, gaps.to_csv(index=False, float_format="%.6f"))
    candidates = nashgap_candidates([p.parent for p in sides.used_mg])
    if candidates is not None:
        atomic_write_text(so / NASHGAP_CANDIDATES_CSV, candidates.to_csv(index=False, float_format="%.6f"))
    return row, nash_lines


def _sides_lines(sc: str, sides: _Sides, row: dict, opt_note: str) -> list[str]:
    """The scenario's heading and where its two sides and its optimum come from."""
    text = [f"## {sc}\n"]
    text.append(f"- MG (worst of {len(sides.used_mg)}): {row['mg_runs']}")
    text.append(f"- MMDP (best of {len(sides.used_mm)}): {row['mmdp_runs']}")
    text.append(began_line("MG", [p.parent for p in sides.used_mg]))
    if sides.mm_scenario != sc:
        text.append(f"- MMDP side from {sides.mm_scenario}: {PAIRING_RULE}")
    if opt_note:
        text.append(opt_note)
    return text


def _poa_lines(row: dict, res: PoAResult, n: int, n_mg: int) -> list[str]:
    """ePoA, ePoS, the critical states and the states of sPoA below 1."""
    crit = res.table[res.table.critical]
    below = res.table[res.table.below_one]
    text = [
        f"- ePoA {fmt(row['epoa'])}, ratio of means {fmt(row['epoa_ratio_of_means'])}, {row['ci_method']}"
    ]
    text.append(both_conventions_line(row, n))
    text.append(
        f"- ePoS (price of stability, mean over S0 of sPoS = V_MG best / V_MMDP, eq. 13 order) "
        f"{fmt(row['epos'])}"
        + (f", best of {n_mg} MG seeds" if n_mg > 1 else ": one MG seed, so sPoS = sPoA")
    )
    cs = ", ".join(
        f"({r.x}, {r.y}) sPoA {fmt(r.spoa)} [{fmt(r.ci_low)}, {fmt(r.ci_high)}]" for r in crit.itertuples()
    )
    text.append(
        f"- critical states (sPoA above ePoA significantly, false discovery rate {FDR:.0%} over the "
        f"{row['n_states']} states by Benjamini-Hochberg): {cs or 'none'}; without the correction "
        f"(each state's CI of sPoA - ePoA above 0): {row['n_critical_uncorrected']}"
    )
    if len(below):
        bs = ", ".join(f"({r.x}, {r.y})" for r in below.itertuples())
        text.append(f"- sPoA significantly below 1 (MMDP policy not optimal there): {bs}")
    return text


def _trust_lines(
    row: dict, refs: dict, ref_notes: list[str], nash_lines: list[str], level: float, divides_by: str
) -> list[str]:
    """How the MMDP side compares with the references, and the MG side's Nash gap."""
    if refs:
        text = beaten_lines(row["n_beaten"], row["beaten_by"], row["n_states"], list(refs), level, divides_by)
    else:
        text = ["- optimality of the MMDP side: no cooperative reference evaluated"]
    return [*text, *(f"- {n}" for n in ref_notes), *nash_lines]


def _scenario_sections(
    runs: Path, sc: str, so: Path, sides: _Sides, res: PoAResult, opt: pd.DataFrame | None, opts: _Options
) -> list[str]:
    """The scenario's figures, and its behaviour and mid-fire sections; ``opt`` the optimality
    table when references were compared."""
    text = []
    if opts.plots:
        from .plots import trust_figure

        trust_figure(
            sides.mg.config,
            res.table,
            per_state_gap(opt) if opt is not None else None,
            so / TRUST_HEATMAP,
            sc,
        )
        write_learning_curves(runs, sc, so)
    remove_behaviour_files(so)  # an earlier report's metrics may be of other states or runs
    if opts.behaviour_episodes > 0 and opts.plots:
        chosen = (opts.behaviour_states or {}).get(sc, [])
        text += behaviour_section(
            sides.mg, sides.mm, res.table, so, opts.behaviour_episodes, opts.seed, chosen
        )
    sd = runs / sc / "states"  # sPoA mid-fire, when evaluation.states.evaluate wrote there
    text += states_section(sd, so, sd / "timeline", sd / "predictor")
    return text


def _write_table3(out: Path, rows: list[dict]) -> pd.DataFrame:
    """Table 3 of every reported scenario, as CSV, Markdown and LaTeX."""
    split = [*SPLIT_COLUMNS, "control_runs"] if any("control_runs" in r for r in rows) else []
    t3 = pd.DataFrame(rows).reindex(columns=[*TABLE3_COLUMNS, *TRUST_COLUMNS, *SIDE_COLUMNS, *split])
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / TABLE3_CSV, t3.to_csv(index=False, float_format="%.6f"))
    atomic_write_text(out / TABLE3_MD, table3_markdown(t3))
    atomic_write_text(out / TABLE3_TEX, table3_latex(t3))
    return t3


def _report_figures(
    runs: Path, out: Path, rows: list[dict], panels: list[tuple], seeds: dict[str, list[dict]]
) -> list[str]:
    """Fig. 5, the wind figures, Fig. 8 of every altruism family (each w's MG seeds from ``seeds``,
    the per-seed rows by scenario) and the explorer page; returns the report's lines on Fig. 8 and
    the explorer."""
    from .explorer import report_explorer
    from .plots import spoa_panels, wind_figure

    spoa_panels(panels, out / FIG5_STEM)
    for cfg_sc, table in panels:
        if cfg_sc.wind is not None:
            wind_figure(cfg_sc, table, out / cfg_sc.name / FIG7_STEM)
    fig8 = []
    for base, w_rows in altruism_families(rows, [c for c, _ in panels]).items():
        stem = fig8_stem(base)
        per_w = [[(r["dpoa_mean"], r["dpoa_std"]) for r in seeds[row["scenario"]]] for _, row in w_rows]
        slope, _ = fig8_figure([w for w, _ in w_rows], per_w, out / stem)
        used = ", ".join(f"w={w:g}: {r['scenario']}" for w, r in w_rows)
        fig8 += ["", f"Fig. 8 ({stem}): {used}; pairing rule: {PAIRING_RULE}; {slope_words(slope)}.", ""]
    return [*fig8, "", *report_explorer(runs, out), ""]


def altruism_families(rows: list[dict], configs: list) -> dict[str, list[tuple[float, dict]]]:
    """Fig. 8's points: for each ``<base>`` with ``<base>-w<w>`` rows, the Table 3 rows of ``<base>``
    and of its ``-w`` variants by the altruism weight of their games (one row per w, the
    ``-w`` variant first)."""
    names = {r["scenario"] for r in rows}
    bases = {m.group("base") for n in names if (m := W_RE.match(n))}
    fams: dict[str, dict[float, dict]] = {}
    for r, cfg in sorted(zip(rows, configs, strict=True), key=lambda p: p[0]["scenario"] in bases):
        m = W_RE.match(r["scenario"])
        base = m.group("base") if m else r["scenario"]
        if base in bases:
            fams.setdefault(base, {}).setdefault(float(cfg.altruism_weight), r)
    return {b: sorted(f.items(), key=lambda p: p[0]) for b, f in fams.items()}


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status."""
    ap = argparse.ArgumentParser(prog="wildfire-spoa report", description=__doc__.split("\n")[0])
    ap.add_argument("--runs", default="runs", help="runs folder (default runs)")
    ap.add_argument("--out", help="report folder (default <runs>/report)")
    ap.add_argument(
        "--single", action="store_true", help="lowest seed per setting instead of worst/best of all"
    )
    ap.add_argument("--ci", choices=("bootstrap", "delta"), default="bootstrap")
    ap.add_argument("--bootstrap", type=int, default=1000)
    ap.add_argument(
        "--behaviour-episodes", type=int, default=0, help="episodes for behaviour metrics (0: skip)"
    )
    ap.add_argument("--seed", type=seed_arg, default=0)
    ap.add_argument("--level", type=float, default=0.95, help="level of every CI (default 0.95)")
    ap.add_argument(
        "--no-references",
        action="store_true",
        help="do not evaluate the greedy reference when missing (compare only references already evaluated)",
    )
    ap.add_argument(
        "--optimum",
        choices=OPTIMA,
        default="mmdp",
        help="the optimum of sPoA: the MMDP side (default) or per state the best of it and the references",
    )
    ap.add_argument("--workers", type=int, default=1, help="processes for a reference evaluation (default 1)")
    args = ap.parse_args(argv)
    limit_threads(1)
    runs = Path(args.runs)
    try:
        if not runs.is_dir():
            raise FileNotFoundError(f"--runs {runs}: no such folder")
        check_int("--behaviour-episodes", args.behaviour_episodes, 0, why="0: skip")
        check_int("--bootstrap", args.bootstrap, 1, MAX_BOOTSTRAP)
        if not 0 < args.level < 1:
            raise ValueError(f"--level = {args.level} is invalid: in (0, 1)")
        check_int("--workers", args.workers, 1)
        check_writable(args.out or runs / REPORT_DIR, "--out")
        out = build_report(
            runs,
            Path(args.out) if args.out else None,
            args.single,
            args.ci,
            args.bootstrap,
            args.behaviour_episodes,
            args.seed,
            references=not args.no_references,
            optimum=args.optimum,
            level=args.level,
            workers=args.workers,
        )
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out / REPORT_MD}, {out / TABLE3_CSV}, .md, .tex and figures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
