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
behaviour.csv, spider and visitation figures at the states of highest and lowest sPoA.

Trust (issue 13): ``optimality.csv`` compares the MMDP side with every cooperative reference
(``evaluation.optimality``; the greedy one is evaluated when missing unless ``--no-references``),
Table 3 counts the states where it is beaten (``n_beaten``, ``beaten_by``), reads each MG run's
``nashgap/nashgap.json`` when there is one (``nashconv``, ``nashconv_ci_high``,
``nash_gap_max_agent``), and ``trust_heatmap`` shows sPoA beside sPoS (best MG seed) and the
optimality gap. ``--optimum best-of-references`` divides by the per-state best cooperative value.
An MG scenario ``<base>-w<w>`` without MMDP runs borrows the MMDP evaluation of ``<base>`` (or of
another ``<base>-w*``) when the games agree but for the altruism weight (``PAIRING_RULE``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pandas as pd

from agents.kernels.threads import limit_threads
from wildfire.files import atomic_write_text, check_writable

from .learning_curves import write_learning_curves
from .optimality import beaten_summary, collect_references, optimality_table, per_state_gap
from .poa import FDR, TABLE3_COLUMNS, compute_poa, walled_grid_cells
from .spoa import check_pair, write_spoa
from .store import EvalData, combine_evaluations, game_key, load_evaluation

SEED_RE = re.compile(r"^seed(\d+)$")


def find_evaluations(runs: Path, scenario: str, setting: str) -> list[Path]:
    """Finished evaluation folders ``<runs>/<scenario>/<setting>/seed<k>/eval``, by seed."""
    base = runs / scenario / setting
    found = []
    for d in sorted(base.glob("seed*")) if base.is_dir() else []:
        m = SEED_RE.match(d.name)
        ev = d / "eval"
        if m and (ev / "eval.json").exists():
            try:
                load_evaluation(ev)
            except ValueError:
                continue
            found.append((int(m.group(1)), ev))
    return [p for _, p in sorted(found)]


def side(evals: list[Path], mode: str, dest: Path, single: bool) -> EvalData:
    """One evaluation, or the per-state best/worst merge of several."""
    if single or len(evals) == 1:
        return load_evaluation(evals[0])
    return load_evaluation(combine_evaluations(evals, mode, dest))


def _fmt(v: float) -> str:
    return "inf" if np.isinf(v) else f"{v:.3f}"


AUTHORS_TITLE = (
    "As the authors' code computes it (ratio of means; ΔPoA over the walled grid, zeros outside S0)"
)


def _authors_values(r) -> tuple[float, float, float, float]:
    return r.authors_epoa, r.authors_dpoa_mean, r.authors_dpoa_std, r.authors_dpoa_max


def _cells(v: float) -> str:
    return "n/a" if pd.isna(v) else str(int(v))


def table3_markdown(t: pd.DataFrame) -> str:
    """Table 3 (eq. 18 over S0) and below it the block as the authors' code computes it."""
    return _eq18_markdown(t) + "\n" + authors_markdown(t)


def _eq18_markdown(t: pd.DataFrame) -> str:
    head = (
        "| Scenario | ePoA [CI] | ePoA ratio of means | E[dPoA] | Std dPoA | Max dPoA | critical | sPoA<1 "
        "| ePoS | MMDP beaten |\n"
    )
    head += "|---|---|---|---|---|---|---|---|---|---|\n"
    rows = [
        f"| {r.scenario} | {_fmt(r.epoa)} [{_fmt(r.epoa_ci_low)}, {_fmt(r.epoa_ci_high)}] | "
        f"{_fmt(r.epoa_ratio_of_means)} | {_fmt(r.dpoa_mean)} | {_fmt(r.dpoa_std)} | {_fmt(r.dpoa_max)} | "
        f"{r.n_critical} | {r.n_below_one} | {_fmt(getattr(r, 'epos', float('nan')))} | "
        f"{_cells(getattr(r, 'n_beaten', float('nan')))} |"
        for r in t.itertuples()
    ]
    return head + "\n".join(rows) + "\n"


def authors_markdown(t: pd.DataFrame) -> str:
    """The second Table 3 block: the ``authors_*`` columns under their heading."""
    head = f"{AUTHORS_TITLE}:\n\n| Scenario | ePoA (ratio of means) | E[dPoA] | Std dPoA | Max dPoA | grid cells |\n"
    head += "|---|---|---|---|---|---|\n"
    rows = [
        f"| {r.scenario} | {' | '.join(_fmt(v) for v in _authors_values(r))} | {_cells(r.authors_grid_cells)} |"
        for r in t.itertuples()
    ]
    return head + "\n".join(rows) + "\n"


def table3_latex(t: pd.DataFrame) -> str:
    """Table 3 (eq. 18 over S0) and below it the block as the authors' code computes it."""
    return _eq18_latex(t) + "\n" + authors_latex(t)


def _eq18_latex(t: pd.DataFrame) -> str:
    lines = [
        r"\begin{tabular}{lrrrrr}",
        r"\hline",
        r"Scenario & ePoA & ePoA (ratio of means) & Expected $\Delta$PoA & Std.\ dev.\ $\Delta$PoA & Max.\ $\Delta$PoA \\",
        r"\hline",
    ]
    for r in t.itertuples():
        name = str(r.scenario).replace("_", r"\_")
        vals = " & ".join(
            _fmt(v) for v in (r.epoa, r.epoa_ratio_of_means, r.dpoa_mean, r.dpoa_std, r.dpoa_max)
        )
        lines.append(f"{name} & {vals} \\\\")
    lines += [r"\hline", r"\end{tabular}", ""]
    return "\n".join(lines)


def authors_latex(t: pd.DataFrame) -> str:
    """The second Table 3 block in LaTeX, headed by ``AUTHORS_TITLE``."""
    title = AUTHORS_TITLE.replace("ΔPoA", r"$\Delta$PoA").replace("S0", "$S_0$")
    lines = [
        r"\begin{tabular}{lrrrrr}",
        r"\hline",
        rf"\multicolumn{{6}}{{l}}{{{title}}} \\",
        r"\hline",
        r"Scenario & ePoA (ratio of means) & Expected $\Delta$PoA & Std.\ dev.\ $\Delta$PoA & Max.\ $\Delta$PoA & grid cells \\",
        r"\hline",
    ]
    for r in t.itertuples():
        name = str(r.scenario).replace("_", r"\_")
        vals = " & ".join(_fmt(v) for v in _authors_values(r))
        lines.append(f"{name} & {vals} & {_cells(r.authors_grid_cells)} \\\\")
    lines += [r"\hline", r"\end{tabular}", ""]
    return "\n".join(lines)


def both_conventions_line(row: dict, n: int) -> str:
    """One report.md line: Table 3 by eq. 18 over the evaluated states and as the authors' code computes it."""
    k, cells, side = row["n_states"], row["authors_grid_cells"], n + 2
    return (
        f"- eq. 18 over the {k} evaluated states: ePoA {_fmt(row['epoa'])}, ΔPoA mean {_fmt(row['dpoa_mean'])}, "
        f"std {_fmt(row['dpoa_std'])}, max {_fmt(row['dpoa_max'])}; as the authors' code computes it "
        f"(ePoA = ratio of means, ΔPoA against it over the {side} x {side} = {cells}-cell walled grid, "
        f"zeros in its {cells - k} cells without a state): ePoA {_fmt(row['authors_epoa'])}, "
        f"ΔPoA mean {_fmt(row['authors_dpoa_mean'])}, std {_fmt(row['authors_dpoa_std'])}, "
        f"max {_fmt(row['authors_dpoa_max'])}"
    )


def _policy_for_state(ev: EvalData, state_row: int):
    """The run folder (and policy) that produced a state's numbers in a possibly merged evaluation."""
    from .policies import build_policy

    if ev.meta["policy"].get("type") == "combined":
        src = ev.meta["sources"][int(ev.values.loc[state_row, "source"])]
        pol = src["policy"]
    else:
        pol = ev.meta["policy"]
    if pol.get("type") != "run":
        return None, pol.get("name")
    return build_policy(pol["path"], ev.config), pol["path"]


def behaviour_section(
    mg: EvalData, mm: EvalData, table: pd.DataFrame, out: Path, episodes: int, seed: int
) -> list[str]:
    """Spider and visitation figures at the highest- and lowest-sPoA states; lines for report.md."""
    from .behaviour import behaviour_table, record_trajectories, visitation
    from .plots import spider_chart, visitation_figure

    cfg = mg.config
    fin = table[np.isfinite(table.spoa)]
    if fin.empty:
        return []
    lines, rows = [], []
    for tag, idx in (("high", int(fin.spoa.idxmax())), ("low", int(fin.spoa.idxmin()))):
        c = (int(table.loc[idx, "x"]), int(table.loc[idx, "y"]))
        spider, visits = {}, {}
        for label, ev in (("MG", mg), ("MMDP", mm)):
            pol, src = _policy_for_state(ev, idx)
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
                spider, out / f"spider_{tag}_{c[0]}_{c[1]}", title=f"{cfg.name}, fire at {c} ({tag} sPoA)"
            )
            visitation_figure(cfg, visits, out / f"visitation_{tag}_{c[0]}_{c[1]}")
            lines.append(
                f"- {tag} sPoA state {c}: spider_{tag}_{c[0]}_{c[1]}.png, visitation_{tag}_{c[0]}_{c[1]}.png"
            )
    if rows:
        atomic_write_text(out / "behaviour.csv", pd.concat(rows).to_csv(index=False, float_format="%.6f"))
    return lines


BEHAVIOUR_FILES = ("behaviour.csv", "spider_*", "visitation_*")


def remove_behaviour_files(folder: Path) -> None:
    """Delete the behaviour-metric files of an earlier report in a scenario's folder."""
    for pattern in BEHAVIOUR_FILES:
        for f in folder.glob(pattern):
            f.unlink()


OPTIMA = ("mmdp", "best-of-references")
W_RE = re.compile(r"^(?P<base>.+)-w[0-9.]+$")
W_FREE = ("name", "altruism_weight")  # the MMDP reward (eq. 17) does not read the altruism weight
TRUST_COLUMNS = ["optimum", "n_beaten", "beaten_by", "nashconv", "nashconv_ci_high", "nash_gap_max_agent"]
BEATEN_SHARE = 0.10  # report.md and the main job's summary warn above this share of S0
PAIRING_RULE = (
    "the MMDP reward (eq. 17) does not depend on the altruism weight w, so an MG run of "
    "`<base>-w<w>` without an MMDP evaluation of its own is paired with the MMDP evaluation of "
    "`<base>` or of another `<base>-w*` folder (in that order) whose game equals the MG game with "
    "`altruism_weight` and `name` left out"
)


def mmdp_partner(runs: Path, sc: str, mg_eval: Path) -> tuple[str, list[Path]]:
    """The scenario folder and MMDP evaluations that serve MG scenario ``sc`` (``PAIRING_RULE``):
    its own, else those of ``<base>`` or ``<base>-w*`` with the same game but for w and name."""
    own = find_evaluations(runs, sc, "mmdp")
    if own:
        return sc, own
    m = W_RE.match(sc)
    base = m.group("base") if m else sc
    others = sorted(
        d.name for d in runs.iterdir()
        if d.is_dir() and d.name != sc and (mm := W_RE.match(d.name)) and mm.group("base") == base
    )  # fmt: skip
    key = game_key(load_evaluation(mg_eval).meta["game"], W_FREE)
    for cand in [c for c in (base, *others) if c != sc]:
        ev = find_evaluations(runs, cand, "mmdp")
        if ev and game_key(load_evaluation(ev[0]).meta["game"], W_FREE) == key:
            return cand, ev
    return sc, []


def read_nashgap(mg_runs: list[Path]) -> tuple[dict, list[str]]:
    """Table 3's Nash-gap columns from ``<mg run>/nashgap/nashgap.json`` (written by
    ``evaluation.nashgap``) of each MG run that has one, and report.md lines.

    The file holds ``nashconv`` (a number, or a mapping with ``value`` and ``ci_high``; or a
    top-level ``nashconv_ci_high``) and per agent a mapping with ``gain, ci_low, ci_high,
    relative_gain``, under ``agents`` or at the top level. Over several runs: the largest NashConv
    (with its CI bound) and the agent of largest gain, named ``<seed>:<agent>``. NaN / empty when
    no run was measured."""
    cols = {"nashconv": float("nan"), "nashconv_ci_high": float("nan"), "nash_gap_max_agent": ""}
    measured, best_gain, exploitable = [], -np.inf, []
    for run in mg_runs:
        f = run / "nashgap" / "nashgap.json"
        if not f.exists():
            continue
        data = json.loads(f.read_text())
        agents = data.get("agents", {k: v for k, v in data.items() if isinstance(v, dict) and "gain" in v})
        if isinstance(agents, list):
            agents = {str(a.get("agent", i)): a for i, a in enumerate(agents)}
        nc = data.get("nashconv", float("nan"))
        nc_hi = data.get("nashconv_ci_high", float("nan"))
        if isinstance(nc, dict):
            nc, nc_hi = nc.get("value", float("nan")), nc.get("ci_high", nc_hi)
        nc, nc_hi = float("nan" if nc is None else nc), float("nan" if nc_hi is None else nc_hi)
        measured.append(run)
        if np.isnan(cols["nashconv"]) or nc > cols["nashconv"]:
            cols["nashconv"], cols["nashconv_ci_high"] = nc, nc_hi
        for a, v in agents.items():
            name = a if len(mg_runs) == 1 else f"{run.name}:{a}"
            gain = float(v.get("gain", float("nan")))
            if gain > best_gain:
                best_gain, cols["nash_gap_max_agent"] = gain, name
            lo, hi = float(v.get("ci_low", float("nan"))), float(v.get("ci_high", float("nan")))
            if lo > 0:
                exploitable.append(f"{name} gains {gain:.3f} [{lo:.3f}, {hi:.3f}]")
    if not measured:
        return cols, []
    lines = [
        f"- Nash gap ({len(measured)} of {len(mg_runs)} MG runs measured): NashConv {_fmt(cols['nashconv'])} "
        f"(CI high {_fmt(cols['nashconv_ci_high'])}), largest gain: {cols['nash_gap_max_agent'] or 'n/a'}"
    ]
    if exploitable:
        lines.append(
            f"- **the MG side is exploitable**: {'; '.join(exploitable)} by deviating alone (gain CI above 0): "
            "the MG policies are not an equilibrium, so sPoA compares the MMDP side with them, not with an "
            "equilibrium; train the MG agents longer (--preset long) before reading sPoA as a price of anarchy"
        )
    return cols, lines


def beaten_lines(n_beaten: int, beaten_by: str, n_states: int, refs: list[str], level: float) -> list[str]:
    """report.md lines on the MMDP side's optimality against the references."""
    z = NormalDist().inv_cdf(1 - (1 - level) / 2)
    lines = [
        f"- optimality of the MMDP side (optimality.csv) against {', '.join(refs)}: beaten at {n_beaten} of "
        f"{n_states} states ({beaten_by or 'by none'}); diff = V_ref - V_MMDP, CI diff ± z sqrt(se_ref² + "
        f"se_MMDP²), independent samples, normal approximation, z = {z:.3f} ({level:.0%})"
    ]
    if n_beaten > BEATEN_SHARE * n_states:
        lines.append(
            f"- **the MMDP team loses to a cooperative reference at {n_beaten} of {n_states} initial fires "
            f"(more than {BEATEN_SHARE:.0%} of S0)**: V_MMDP is not the optimum there, so sPoA is "
            "underestimated at those states and this report cannot be trusted as a price of anarchy. "
            "Train longer (--preset long), add seeds (--seeds 0 1 2), or take the per-state best "
            "cooperative policy as the optimum (--optimum best-of-references)"
        )
    return lines


def build_report(
    runs: Path,
    out: Path | None = None,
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
) -> Path:
    """Write the report; returns its folder. Raises ``ValueError`` when nothing is evaluated.

    ``references``: evaluate the greedy reference when it is missing (one more evaluation per
    scenario, ``workers`` processes); references already evaluated are compared either way.
    ``optimum``: ``mmdp`` (the MMDP side, the paper's) or ``best-of-references`` (per state the
    best of the MMDP side and the references with the same episode count: V* is at least every
    policy's value, so the best is the tighter estimate of the optimum)."""
    if optimum not in OPTIMA:
        raise ValueError(f"optimum = {optimum!r} is invalid: one of {list(OPTIMA)}")
    out = out or runs / "report"
    scenarios = sorted(d.name for d in runs.iterdir() if d.is_dir() and d.name != "report")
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
        for stale in ("optimality.csv", "trust_heatmap.png", "trust_heatmap.pdf"):
            (so / stale).unlink(missing_ok=True)
        target, opt_note = mm, ""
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
            f"- ePoA {_fmt(row['epoa'])}, ratio of means {_fmt(row['epoa_ratio_of_means'])}, {row['ci_method']}"
        )
        text.append(both_conventions_line(row, mg.config.n))
        text.append(
            f"- ePoS (price of stability, mean over S0 of sPoS = V_MG best / V_MMDP, eq. 13 order) "
            f"{_fmt(row['epos'])}"
            + (f", best of {len(used_mg)} MG seeds" if len(used_mg) > 1 else ": one MG seed, so sPoS = sPoA")
        )
        cs = ", ".join(
            f"({r.x}, {r.y}) sPoA {_fmt(r.spoa)} [{_fmt(r.ci_low)}, {_fmt(r.ci_high)}]"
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
            text += beaten_lines(row["n_beaten"], row["beaten_by"], row["n_states"], list(refs), level)
        else:
            text.append("- optimality of the MMDP side: no cooperative reference evaluated")
        text += [f"- {n}" for n in ref_notes]
        text += nash_lines
        if plots:
            from .plots import trust_figure

            trust_figure(mg.config, res.table, per_state_gap(opt) if refs else None, so / "trust_heatmap", sc)
            write_learning_curves(runs, sc, so)
        remove_behaviour_files(so)  # an earlier report's metrics may be of other states or runs
        if behaviour_episodes > 0 and plots:
            text += behaviour_section(mg, mm, res.table, so, behaviour_episodes, seed)
        text.append("")
    if not rows:
        raise ValueError(
            f"{runs}: no scenario has finished MG and MMDP evaluations under <scenario>/<setting>/seed<k>/eval"
        )
    t3 = pd.DataFrame(rows)[[*TABLE3_COLUMNS, *TRUST_COLUMNS, "mg_runs", "mmdp_runs"]]
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "table3.csv", t3.to_csv(index=False, float_format="%.6f"))
    atomic_write_text(out / "table3.md", table3_markdown(t3))
    atomic_write_text(out / "table3.tex", table3_latex(t3))
    fig8 = []
    if plots:
        from .plots import dpoa_vs_altruism, spoa_panels

        spoa_panels(panels, out / "fig5_spoa")
        w_rows = [
            (float(r["scenario"].split("-w")[1]), r)
            for r in rows
            if re.match(r"^scenario1-w[0-9.]+$", r["scenario"])
        ]
        if w_rows:
            w_rows.sort(key=lambda p: p[0])
            dpoa_vs_altruism(
                [w for w, _ in w_rows],
                [r["dpoa_mean"] for _, r in w_rows],
                [r["dpoa_std"] for _, r in w_rows],
                out / "fig8_dpoa_vs_w",
            )
            fig8 = [
                "",
                f"Fig. 8 (fig8_dpoa_vs_w): {len(w_rows)} altruism weights; pairing rule: {PAIRING_RULE}.",
                "",
            ]
    md = ["# sPoA report\n", table3_markdown(t3), *fig8, "", *text]
    atomic_write_text(out / "report.md", "\n".join(md))
    return out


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
        if args.bootstrap < 1:
            raise ValueError(f"--bootstrap = {args.bootstrap} is invalid: an integer >= 1")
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
