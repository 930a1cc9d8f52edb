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
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from agents.kernels.threads import limit_threads
from wildfire.files import atomic_write_text, check_writable

from .learning_curves import write_learning_curves
from .poa import TABLE3_COLUMNS, compute_poa, walled_grid_cells
from .spoa import check_pair, write_spoa
from .store import EvalData, combine_evaluations, load_evaluation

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
        "| Scenario | ePoA [CI] | ePoA ratio of means | E[dPoA] | Std dPoA | Max dPoA | critical | sPoA<1 |\n"
    )
    head += "|---|---|---|---|---|---|---|---|\n"
    rows = [
        f"| {r.scenario} | {_fmt(r.epoa)} [{_fmt(r.epoa_ci_low)}, {_fmt(r.epoa_ci_high)}] | "
        f"{_fmt(r.epoa_ratio_of_means)} | {_fmt(r.dpoa_mean)} | {_fmt(r.dpoa_std)} | {_fmt(r.dpoa_max)} | "
        f"{r.n_critical} | {r.n_below_one} |"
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


def build_report(
    runs: Path,
    out: Path | None = None,
    single: bool = False,
    ci: str = "bootstrap",
    n_boot: int = 1000,
    behaviour_episodes: int = 0,
    seed: int = 0,
    plots: bool = True,
) -> Path:
    """Write the report; returns its folder. Raises ``ValueError`` when nothing is evaluated."""
    out = out or runs / "report"
    scenarios = sorted(d.name for d in runs.iterdir() if d.is_dir() and d.name != "report")
    rows, panels, text = [], [], []
    for sc in scenarios:
        mg_ev, mm_ev = find_evaluations(runs, sc, "mg"), find_evaluations(runs, sc, "mmdp")
        if not mg_ev or not mm_ev:
            continue
        so = out / sc
        mg = side(mg_ev, "worst", so / "mg_worst", single)
        mm = side(mm_ev, "best", so / "mmdp_best", single)
        check_pair(mg, mm)
        res = compute_poa(
            mg.returns, mm.returns, mg.centers, scenario=sc, ci=ci, n_boot=n_boot, seed=seed,
            grid_cells=walled_grid_cells(mg.config.n),
        )  # fmt: skip
        write_spoa(mg, mm, so, res, plots=plots)
        row = dict(res.summary)
        used_mg = mg_ev[:1] if single else mg_ev
        used_mm = mm_ev[:1] if single else mm_ev
        row["mg_runs"] = ";".join(str(p.parent) for p in used_mg)
        row["mmdp_runs"] = ";".join(str(p.parent) for p in used_mm)
        rows.append(row)
        panels.append((mg.config, res.table))
        crit = res.table[res.table.critical]
        below = res.table[res.table.below_one]
        text.append(f"## {sc}\n")
        text.append(f"- MG (worst of {len(used_mg)}): {row['mg_runs']}")
        text.append(f"- MMDP (best of {len(used_mm)}): {row['mmdp_runs']}")
        text.append(
            f"- ePoA {_fmt(row['epoa'])}, ratio of means {_fmt(row['epoa_ratio_of_means'])}, {row['ci_method']}"
        )
        text.append(both_conventions_line(row, mg.config.n))
        cs = ", ".join(
            f"({r.x}, {r.y}) sPoA {_fmt(r.spoa)} [{_fmt(r.ci_low)}, {_fmt(r.ci_high)}]"
            for r in crit.itertuples()
        )
        text.append(f"- critical states (sPoA above ePoA significantly): {cs or 'none'}")
        if len(below):
            bs = ", ".join(f"({r.x}, {r.y})" for r in below.itertuples())
            text.append(f"- sPoA significantly below 1 (MMDP policy not optimal there): {bs}")
        if plots:
            write_learning_curves(runs, sc, so)
        remove_behaviour_files(so)  # an earlier report's metrics may be of other states or runs
        if behaviour_episodes > 0 and plots:
            text += behaviour_section(mg, mm, res.table, so, behaviour_episodes, seed)
        text.append("")
    if not rows:
        raise ValueError(
            f"{runs}: no scenario has finished MG and MMDP evaluations under <scenario>/<setting>/seed<k>/eval"
        )
    t3 = pd.DataFrame(rows)[[*TABLE3_COLUMNS, "mg_runs", "mmdp_runs"]]
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "table3.csv", t3.to_csv(index=False, float_format="%.6f"))
    atomic_write_text(out / "table3.md", table3_markdown(t3))
    atomic_write_text(out / "table3.tex", table3_latex(t3))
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
    md = ["# sPoA report\n", table3_markdown(t3), "", *text]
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
        check_writable(args.out or runs / "report", "--out")
        out = build_report(
            runs, Path(args.out) if args.out else None, args.single, args.ci, args.bootstrap,
            args.behaviour_episodes, args.seed,
        )  # fmt: skip
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out / 'report.md'}, {out / 'table3.csv'}, .md, .tex and figures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
