"""``python -m evaluation.report [--runs runs]``: Table 3 of every evaluated scenario, figures and critical states.

Layout it reads: ``<runs>/<scenario>/<setting>/seed<k>/`` is a trained run (policy.json,
policy.safetensors, game.json) and ``.../seed<k>/eval/`` its finished evaluation (written there by
``python -m evaluation.evaluate --policy <run folder>``). A scenario is reported when it has at
least one MG and one MMDP evaluation with the same states and episode counts. With several seeds
the MG side is the per-state worst of them and the MMDP side the per-state best (``--single``: the
lowest seed only). Writes into ``<runs>/report/``: ``table3.csv``/``.md``/``.tex``, ``report.md``
(sources and critical states), ``fig5_spoa.png/.pdf``, ``fig8_dpoa_vs_w.png/.pdf`` (when
scenario1-w* runs exist), and per scenario ``<scenario>/`` with spoa.csv, table3.csv, spoa.json,
heatmaps, merged evaluations (``mg_worst/``, ``mmdp_best/``) and, with ``--behaviour-episodes``,
behaviour.csv, spider and visitation figures at the states of highest and lowest sPoA; and
``explorer.html``, the page where a click on a fire replays both teams (``evaluation.explorer``).

Trust (issue 13): ``optimality.csv`` compares the MMDP side with every cooperative reference
(``evaluation.optimality``; the greedy one is evaluated when missing unless ``--no-references``),
Table 3 counts the states where it is beaten (``n_beaten``, ``beaten_by``), reads each MG run's
``nashgap/nashgap.json`` when there is one (``nashconv``, ``nashconv_ci_high``,
``nash_gap_max_agent``; each agent's gain in ``nashgap_agents.csv``), and ``trust_heatmap``
shows sPoA beside sPoS (best MG seed) and the optimality gap. ``--optimum best-of-references``
divides by the per-state best cooperative value.
An MG scenario ``<base>-w<w>`` without MMDP runs borrows the MMDP evaluation of ``<base>`` (or of
another ``<base>-w*``) when the games agree but for the altruism weight (``PAIRING_RULE``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from agents.kernels.threads import limit_threads
from wildfire.checks import MAX_BOOTSTRAP, check_int
from wildfire.files import atomic_folder, atomic_write_text, check_writable, is_part

from .behaviour_section import behaviour_section, remove_behaviour_files
from .figure_names import FIG7_STEM, TRUST_HEATMAP, fig8_stem
from .learning_curves import write_learning_curves
from .optimality import beaten_summary, collect_references, optimality_table, per_state_gap
from .pairing import PAIRING_RULE, W_FREE, W_RE, find_evaluations, mmdp_partner, side
from .poa import FDR, TABLE3_COLUMNS, compute_poa, walled_grid_cells
from .spoa import check_pair, write_spoa
from .states_section import states_section
from .store import combine_evaluations, game_key, load_evaluation
from .table3_format import both_conventions_line, fmt, table3_latex, table3_markdown
from .trust import OPTIMA, TRUST_COLUMNS, beaten_lines, nashgap_table, read_nashgap

REBASED = (".json", ".md", ".csv", ".html", ".tex")  # the report's text files, which may name its folder


class NothingToReport(ValueError):
    """No scenario of the runs folder has finished MG and MMDP evaluations (any other
    ``ValueError`` of the report is a fault in what it found)."""


def build_report(runs: Path, out: Path | None = None, *args, **kwargs) -> Path:
    """Write the report (``report_into``'s arguments) into a copy beside its folder (``<runs>/report``
    by default) and swap it in at the end, so a killed report leaves the previous one whole; returns
    its folder."""
    final = Path(out or runs / "report")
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
    scenarios = sorted(d.name for d in runs.iterdir() if d.is_dir() and d.name != "report" and not is_part(d))
    rows, panels, text = [], [], []
    for sc in scenarios:
        mg_ev = find_evaluations(runs, sc, "mg")
        if not mg_ev:
            continue
        mm_sc, mm_ev = mmdp_partner(runs, sc, mg_ev[0])
        if not mm_ev:
            continue
        so = out / sc
        used_mg = mg_ev[:1] if single else mg_ev
        used_mm = mm_ev[:1] if single else mm_ev
        mg = side(mg_ev, "worst", so / "mg_worst", single)
        mg_best = side(mg_ev, "best", so / "mg_best", single) if len(used_mg) > 1 else mg
        mm = side(mm_ev, "best", so / "mmdp_best", single)
        check_pair(mg, mm, W_FREE if mm_sc != sc else ())
        refs, ref_notes = collect_references(
            runs, mm_sc, mm, mm_ev[1:] if single else [], references, workers
        )
        opt = optimality_table(mm.centers, mm.returns, {k: v.returns for k, v in refs.items()}, level)
        for stale in ("optimality.csv", "nashgap_agents.csv", f"{TRUST_HEATMAP}.png", f"{TRUST_HEATMAP}.pdf"):
            (so / stale).unlink(missing_ok=True)
        target, opt_note, divides_by = mm, "", "mmdp"  # divides_by: the optimum sPoA divides by
        if optimum == "best-of-references" and not refs:
            opt_note = "- optimum: best-of-references asked, but no reference is evaluated: the MMDP side"
        if optimum == "best-of-references" and refs:
            key = game_key(mm.meta["game"])
            fits = {
                k: v.returns.shape == mm.returns.shape and game_key(v.meta["game"]) == key
                for k, v in refs.items()
            }
            same = [refs[k].folder for k, ok in fits.items() if ok]
            skipped = [k for k, ok in fits.items() if not ok]
            target = load_evaluation(combine_evaluations([mm.folder, *same], "best", so / "optimum_best"))
            divides_by = "best-of-references" if same else "mmdp"
            opt_note = f"- optimum: per state the best of the MMDP side and {len(same)} reference(s)" + (
                f" ({', '.join(skipped)} left out: other episode counts or game names)" if skipped else ""
            )
        res = compute_poa(
            mg.returns, target.returns, mg.centers, scenario=sc, ci=ci, n_boot=n_boot, seed=seed,
            grid_cells=walled_grid_cells(mg.config.n), mg_best_returns=mg_best.returns, level=level,
        )  # fmt: skip
        write_spoa(mg, target, so, res, plots=plots)
        row = dict(res.summary)
        row["mg_runs"] = ";".join(str(p.parent) for p in used_mg)
        row["mmdp_runs"] = ";".join(str(p.parent) for p in used_mm)
        row["optimum"] = optimum if refs else "mmdp"
        if refs:
            row["n_beaten"], row["beaten_by"] = beaten_summary(opt)
            atomic_write_text(so / "optimality.csv", opt.to_csv(index=False, float_format="%.6f"))
        else:
            row["n_beaten"], row["beaten_by"] = float("nan"), ""
        nash, nash_lines = read_nashgap([p.parent for p in used_mg])
        row |= nash
        gaps = nashgap_table([p.parent for p in used_mg])
        if gaps is not None:
            atomic_write_text(so / "nashgap_agents.csv", gaps.to_csv(index=False, float_format="%.6f"))
        rows.append(row)
        panels.append((mg.config, res.table))
        crit = res.table[res.table.critical]
        below = res.table[res.table.below_one]
        text.append(f"## {sc}\n")
        text.append(f"- MG (worst of {len(used_mg)}): {row['mg_runs']}")
        text.append(f"- MMDP (best of {len(used_mm)}): {row['mmdp_runs']}")
        if mm_sc != sc:
            text.append(f"- MMDP side from {mm_sc}: {PAIRING_RULE}")
        if opt_note:
            text.append(opt_note)
        text.append(
            f"- ePoA {fmt(row['epoa'])}, ratio of means {fmt(row['epoa_ratio_of_means'])}, {row['ci_method']}"
        )
        text.append(both_conventions_line(row, mg.config.n))
        text.append(
            f"- ePoS (price of stability, mean over S0 of sPoS = V_MG best / V_MMDP, eq. 13 order) "
            f"{fmt(row['epos'])}"
            + (f", best of {len(used_mg)} MG seeds" if len(used_mg) > 1 else ": one MG seed, so sPoS = sPoA")
        )
        cs = ", ".join(
            f"({r.x}, {r.y}) sPoA {fmt(r.spoa)} [{fmt(r.ci_low)}, {fmt(r.ci_high)}]"
            for r in crit.itertuples()
        )
        text.append(
            f"- critical states (sPoA above ePoA significantly, false discovery rate {FDR:.0%} over the "
            f"{row['n_states']} states by Benjamini-Hochberg): {cs or 'none'}; without the correction "
            f"(each state's CI of sPoA - ePoA above 0): {row['n_critical_uncorrected']}"
        )
        if len(below):
            bs = ", ".join(f"({r.x}, {r.y})" for r in below.itertuples())
            text.append(f"- sPoA significantly below 1 (MMDP policy not optimal there): {bs}")
        if refs:
            text += beaten_lines(
                row["n_beaten"], row["beaten_by"], row["n_states"], list(refs), level, divides_by
            )
        else:
            text.append("- optimality of the MMDP side: no cooperative reference evaluated")
        text += [f"- {n}" for n in ref_notes]
        text += nash_lines
        if plots:
            from .plots import trust_figure

            trust_figure(mg.config, res.table, per_state_gap(opt) if refs else None, so / TRUST_HEATMAP, sc)
            write_learning_curves(runs, sc, so)
        remove_behaviour_files(so)  # an earlier report's metrics may be of other states or runs
        if behaviour_episodes > 0 and plots:
            chosen = (behaviour_states or {}).get(sc, [])
            text += behaviour_section(mg, mm, res.table, so, behaviour_episodes, seed, chosen)
        sd = runs / sc / "states"  # sPoA mid-fire, when evaluation.states wrote there
        text += states_section(sd, so, sd / "timeline", sd / "predictor")
        text.append("")
    if not rows:
        raise NothingToReport(
            f"{runs}: no scenario has finished MG and MMDP evaluations under <scenario>/<setting>/seed<k>/eval"
        )
    t3 = pd.DataFrame(rows)[[*TABLE3_COLUMNS, *TRUST_COLUMNS, "mg_runs", "mmdp_runs"]]
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "table3.csv", t3.to_csv(index=False, float_format="%.6f"))
    atomic_write_text(out / "table3.md", table3_markdown(t3))
    atomic_write_text(out / "table3.tex", table3_latex(t3))
    fig8 = []
    if plots:
        from .plots import dpoa_vs_altruism, spoa_panels, wind_figure

        spoa_panels(panels, out / "fig5_spoa")
        for cfg_sc, table in panels:
            if cfg_sc.wind is not None:
                wind_figure(cfg_sc, table, out / cfg_sc.name / FIG7_STEM)
        for base, w_rows in altruism_families(rows, [c for c, _ in panels]).items():
            stem = fig8_stem(base)
            dpoa_vs_altruism([w for w, _ in w_rows], [r["dpoa_mean"] for _, r in w_rows],
                             [r["dpoa_std"] for _, r in w_rows], out / stem)  # fmt: skip
            used = ", ".join(f"w={w:g}: {r['scenario']}" for w, r in w_rows)
            fig8 += ["", f"Fig. 8 ({stem}): {used}; pairing rule: {PAIRING_RULE}.", ""]
    if plots:
        from .explorer import report_explorer

        fig8 += ["", *report_explorer(runs, out), ""]
    md = ["# sPoA report\n", table3_markdown(t3), *fig8, "", *text]
    atomic_write_text(out / "report.md", "\n".join(md))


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
    ap = argparse.ArgumentParser(prog="python -m evaluation.report", description=__doc__.split("\n")[0])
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
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--level", type=float, default=0.95, help="level of every CI (default 0.95)")
    ap.add_argument(
        "--no-references", action="store_true",
        help="do not evaluate the greedy reference when missing (compare only references already evaluated)",
    )  # fmt: skip
    ap.add_argument(
        "--optimum", choices=OPTIMA, default="mmdp",
        help="the optimum of sPoA: the MMDP side (default) or per state the best of it and the references",
    )  # fmt: skip
    ap.add_argument("--workers", type=int, default=1, help="processes for a reference evaluation (default 1)")
    args = ap.parse_args(argv)
    limit_threads(1)
    runs = Path(args.runs)
    try:
        if not runs.is_dir():
            raise FileNotFoundError(f"--runs {runs}: no such folder")
        if args.behaviour_episodes < 0:
            raise ValueError(
                f"--behaviour-episodes = {args.behaviour_episodes} is invalid: an integer >= 0 (0: skip)"
            )
        check_int("--bootstrap", args.bootstrap, 1, MAX_BOOTSTRAP)
        if not 0 < args.level < 1:
            raise ValueError(f"--level = {args.level} is invalid: in (0, 1)")
        if args.workers < 1:
            raise ValueError(f"--workers = {args.workers} is invalid: an integer >= 1")
        check_writable(args.out or runs / "report", "--out")
        out = build_report(
            runs, Path(args.out) if args.out else None, args.single, args.ci, args.bootstrap,
            args.behaviour_episodes, args.seed, references=not args.no_references, optimum=args.optimum,
            level=args.level, workers=args.workers,
        )  # fmt: skip
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out / 'report.md'}, {out / 'table3.csv'}, .md, .tex and figures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
