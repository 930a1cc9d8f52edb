"""What the report says about trusting its sPoA: the MMDP side against cooperative references
(beaten states) and the MG side's Nash gap, read from each run's ``nashgap/nashgap.json``."""

from __future__ import annotations

import json
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pandas as pd

from ..poa.metrics import FDR
from ..report.table3_format import fmt
from .nashgap import CANDIDATES_CSV, default_out, result_file

OPTIMA = ("mmdp", "best-of-references")
TRUST_COLUMNS = ["optimum", "n_beaten", "beaten_by", "nashconv", "nashconv_ci_high", "nash_gap_max_agent"]
BEATEN_SHARE = 0.10  # report.md and the main job's summary warn above this share of S0


def read_nashgap(mg_runs: list[Path]) -> tuple[dict, list[str]]:
    """Table 3's Nash-gap columns from ``<mg run>/nashgap/nashgap.json`` (written by
    ``evaluation.trust.nashgap``) of each MG run that has one, and report.md lines.

    The file holds ``nashconv`` (a number, or a mapping with ``value`` and ``ci_high``; or a
    top-level ``nashconv_ci_high``) and per agent a mapping with ``gain, ci_low, ci_high,
    relative_gain``, under ``agents`` or at the top level. Over several runs: the largest NashConv
    (with its CI bound) and the agent of largest gain, named ``<seed>:<agent>``. NaN / empty when
    no run was measured."""
    cols = {"nashconv": float("nan"), "nashconv_ci_high": float("nan"), "nash_gap_max_agent": ""}
    measured, metas, best_gain, best_who, exploitable = [], [], -np.inf, "n/a", []
    for run in mg_runs:
        f = result_file(run)
        if not f.exists():
            continue
        data = json.loads(f.read_text())
        agents = _agents(data)
        nc = data.get("nashconv", float("nan"))
        nc_hi = data.get("nashconv_ci_high", float("nan"))
        if isinstance(nc, dict):
            nc, nc_hi = nc.get("value", float("nan")), nc.get("ci_high", nc_hi)
        nc, nc_hi = float("nan" if nc is None else nc), float("nan" if nc_hi is None else nc_hi)
        measured.append(run)
        metas.append(data)
        if np.isnan(cols["nashconv"]) or nc > cols["nashconv"]:
            cols["nashconv"], cols["nashconv_ci_high"] = nc, nc_hi
        for a, v in agents.items():
            name = a if len(mg_runs) == 1 else f"{run.name}:{a}"
            label = f"agent {a}" if a.isdigit() else a  # evaluation.trust.nashgap lists agents by index
            who = label if len(mg_runs) == 1 else f"{run.name} {label}"
            gain = float(v.get("gain", float("nan")))
            if gain > best_gain:
                best_gain, best_who, cols["nash_gap_max_agent"] = gain, who, name
            lo, hi = float(v.get("ci_low", float("nan"))), float(v.get("ci_high", float("nan")))
            if lo > 0:
                exploitable.append(f"{who} gains {gain:.3f} [{lo:.3f}, {hi:.3f}]")
    if not measured:
        return cols, []
    budgets = sorted(
        {
            f"{d.get('budget')} agent-steps ({d.get('share')} of an agent's training)"
            for d in metas
            if d.get("share")
        }
    )
    near = nearest_candidate(measured, metas)
    lines = [
        f"- Nash gap ({len(measured)} of {len(mg_runs)} MG runs measured): NashConv {fmt(cols['nashconv'])} "
        f"(CI high {fmt(cols['nashconv_ci_high'])}), largest gain: {best_who if best_gain > 0 else 'none'}"
        + (f"; candidate best responses of {', '.join(budgets)} each" if budgets else "")
        + (f"; {near}" if near else "")
        + ". The gains are of the best deviations found, lower bounds on the true ones: none found "
        "is no proof of an equilibrium"
    ]
    if exploitable:
        lines.append(
            f"- **the MG side is exploitable**: {'; '.join(exploitable)} by deviating alone (gain CI above 0): "
            "the MG policies are not an equilibrium, so sPoA compares the MMDP side with them, not with an "
            "equilibrium; train the MG agents longer (--preset long) before reading sPoA as a price of anarchy"
        )
    return cols, lines


def nearest_candidate(runs: list[Path], metas: list[dict], level: float = 0.95) -> str | None:
    """Words on the learned candidate (not the unchanged policy) whose gain on the selection stream
    has the largest upper ``level`` bound (gain + z se) over ``runs`` (their ``nashgap.json`` data
    ``metas``), as a share of that agent's |V_i|: how large a gain the candidates leave possible
    where the chosen deviation is the agent's own policy, whose CI is [0, 0] by construction.
    None where no run kept its ``candidates.csv``."""
    from .best_responses import UNCHANGED

    table = nashgap_candidates(runs)
    if table is None or (table := table[table.candidate != UNCHANGED]).empty:
        return None
    z = NormalDist().inv_cdf(1 - (1 - level) / 2)
    bounds = table.gain + z * table.se
    r = table.loc[bounds.idxmax()]
    upper = float(bounds.max())
    run = [str(x) for x in runs].index(r.run)
    v = float(_agents(metas[run]).get(str(int(r.agent)), {}).get("v_before", float("nan")))
    who = f"agent {int(r.agent)}" if len(runs) == 1 else f"{runs[run].name} agent {int(r.agent)}"
    share = f", {upper / abs(v):.2%} of |V_i| = {abs(v):.2f}" if np.isfinite(v) and v != 0 else ""
    return (
        f"the nearest learned candidate, {who}'s {r.candidate} after {int(r.agent_steps)} agent-steps, "
        f"gained {fmt(float(r.gain))} on the selection stream (upper {level:.0%} bound {fmt(upper)}{share})"
    )


def _agents(data: dict) -> dict[str, dict]:
    """A ``nashgap.json``'s per-agent records by agent name (a list under ``agents``, or mappings
    with a ``gain`` at the top level)."""
    agents = data.get("agents", {k: v for k, v in data.items() if isinstance(v, dict) and "gain" in v})
    if isinstance(agents, list):
        agents = {str(a.get("agent", i)): a for i, a in enumerate(agents)}
    return agents


NASHGAP_COLUMNS = [
    "run",
    "agent",
    "deviation",
    "gain",
    "se",
    "ci_low",
    "ci_high",
    "relative_gain",
    "v_before",
    "v_after",
    "budget",
    "share",
    "episodes",
]


def nashgap_table(mg_runs: list[Path]) -> pd.DataFrame | None:
    """``nashgap_agents.csv``: one row per measured MG run and agent (the chosen deviation, its gain
    over S0 with its CI, the values before and after, the candidates' budget and share of the
    agent's training, and the episodes per fire);
    None when no run was measured."""
    rows = []
    for run in mg_runs:
        f = result_file(run)
        if f.exists():
            data = json.loads(f.read_text())
            for a, v in _agents(data).items():
                rows.append(
                    {
                        "run": str(run),
                        "agent": a,
                        **{k: v.get(k, np.nan) for k in NASHGAP_COLUMNS[2:10]},
                        "budget": data.get("budget", np.nan),
                        "share": data.get("share", np.nan),
                        "episodes": data.get("episodes", np.nan),
                    }
                )
    return pd.DataFrame(rows, columns=NASHGAP_COLUMNS) if rows else None


def nashgap_candidates(mg_runs: list[Path]) -> pd.DataFrame | None:
    """``nashgap_candidates.csv``: every candidate best response of every measured MG run, with
    its gain on the selection stream (how near each came to a deviation, not only the chosen
    one); None when no run wrote one."""
    tables = []
    for run in mg_runs:
        f = default_out(run) / CANDIDATES_CSV
        if result_file(run).exists() and f.exists():
            tables.append(pd.read_csv(f).assign(run=str(run)))
    if not tables:
        return None
    out = pd.concat(tables, ignore_index=True)
    return out[["run", *[c for c in out.columns if c != "run"]]]


def nashconv_of_table(agents: pd.DataFrame) -> dict[str, float]:
    """NashConv with its interval (``nashgap_stats.nash_conv``) from one run's rows of
    ``nashgap_agents.csv`` (each agent's ``gain`` and ``se``)."""
    from .nashgap_stats import nash_conv

    return nash_conv([{"gain": float(r.gain), "se": float(r.se)} for r in agents.itertuples()])


def beaten_warning(n_beaten: int, n_states: int, optimum: str = "mmdp") -> tuple[str, str] | None:
    """``(what, so what)`` when the MMDP team loses to a cooperative reference at more than
    ``BEATEN_SHARE`` of S0 (None when it does not): the words of report.md and the main job alike."""
    if n_beaten <= BEATEN_SHARE * n_states:
        return None
    head = (
        f"the MMDP team loses to a cooperative reference at {n_beaten} of {n_states} initial fires "
        f"(more than {BEATEN_SHARE:.0%} of S0)"
    )
    if optimum == "best-of-references":
        tail = (
            "at those states sPoA divides by the reference's value (--optimum best-of-references), which "
            "is only the best cooperative team tried, not the optimum; train the MMDP side longer or add "
            "seeds to tighten it"
        )
    else:
        tail = (
            "V_MMDP is not the optimum there, so sPoA is underestimated at those states and this report "
            "cannot be trusted as a price of anarchy. Train longer (--preset long), add seeds (--seeds 0 1 "
            "2), or take the per-state best cooperative policy as the optimum (wildfire-report --optimum "
            "best-of-references)"
        )
    return head, tail


def beaten_lines(
    n_beaten: int, beaten_by: str, n_states: int, refs: list[str], level: float, optimum: str = "mmdp"
) -> list[str]:
    """report.md lines on the MMDP side's optimality against the references, and the warning when
    it is beaten too often (``beaten_warning``)."""
    z = NormalDist().inv_cdf(1 - (1 - level) / 2)
    lines = [
        f"- optimality of the MMDP side (optimality.csv) against {', '.join(refs)}: beaten at {n_beaten} of "
        f"{n_states} states ({beaten_by or 'by none'}), the false discovery rate over the states held at "
        f"{FDR:.0%} (Benjamini-Hochberg on the one-sided p-values of H0: V_ref <= V_MMDP; `beaten_uncorrected` "
        f"is the per-state test alone); diff = V_ref - V_MMDP, CI diff ± z sqrt(se_ref² + se_MMDP²), "
        f"independent samples, normal approximation, z = {z:.3f} ({level:.0%})"
    ]
    warning = beaten_warning(n_beaten, n_states, optimum)
    if warning is not None:
        lines.append(f"- **{warning[0]}**: {warning[1]}")
    return lines
