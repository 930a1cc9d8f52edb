"""Table 3 as Markdown and LaTeX: eq. 18's columns, then the authors' convention in a labelled
block of its own; and the one-line summary of both for report.md."""

from __future__ import annotations

import numpy as np
import pandas as pd


def fmt(v: float) -> str:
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
        f"| {r.scenario} | {fmt(r.epoa)} [{fmt(r.epoa_ci_low)}, {fmt(r.epoa_ci_high)}] | "
        f"{fmt(r.epoa_ratio_of_means)} | {fmt(r.dpoa_mean)} | {fmt(r.dpoa_std)} | {fmt(r.dpoa_max)} | "
        f"{r.n_critical} | {r.n_below_one} | {fmt(getattr(r, 'epos', float('nan')))} | "
        f"{_cells(getattr(r, 'n_beaten', float('nan')))} |"
        for r in t.itertuples()
    ]
    return head + "\n".join(rows) + "\n"


def authors_markdown(t: pd.DataFrame) -> str:
    """The second Table 3 block: the ``authors_*`` columns under their heading."""
    head = f"{AUTHORS_TITLE}:\n\n| Scenario | ePoA (ratio of means) | E[dPoA] | Std dPoA | Max dPoA | grid cells |\n"
    head += "|---|---|---|---|---|---|\n"
    rows = [
        f"| {r.scenario} | {' | '.join(fmt(v) for v in _authors_values(r))} | {_cells(r.authors_grid_cells)} |"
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
            fmt(v) for v in (r.epoa, r.epoa_ratio_of_means, r.dpoa_mean, r.dpoa_std, r.dpoa_max)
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
        vals = " & ".join(fmt(v) for v in _authors_values(r))
        lines.append(f"{name} & {vals} & {_cells(r.authors_grid_cells)} \\\\")
    lines += [r"\hline", r"\end{tabular}", ""]
    return "\n".join(lines)


def both_conventions_line(row: dict, n: int) -> str:
    """One report.md line: Table 3 by eq. 18 over the evaluated states and as the authors' code computes it."""
    k, cells, side = row["n_states"], row["authors_grid_cells"], n + 2
    return (
        f"- eq. 18 over the {k} evaluated states: ePoA {fmt(row['epoa'])}, ΔPoA mean {fmt(row['dpoa_mean'])}, "
        f"std {fmt(row['dpoa_std'])}, max {fmt(row['dpoa_max'])}; as the authors' code computes it "
        f"(ePoA = ratio of means, ΔPoA against it over the {side} x {side} = {cells}-cell walled grid, "
        f"zeros in its {cells - k} cells without a state): ePoA {fmt(row['authors_epoa'])}, "
        f"ΔPoA mean {fmt(row['authors_dpoa_mean'])}, std {fmt(row['authors_dpoa_std'])}, "
        f"max {fmt(row['authors_dpoa_max'])}"
    )
