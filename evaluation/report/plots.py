"""Figures (PNG and PDF): sPoA / value heatmaps (Fig. 3/5), the wind field (Fig. 7), dPoA vs altruism
(Fig. 8), spider charts (Fig. 9/10) and state visitation heatmaps. Headless (Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import seaborn as sns  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from wildfire import GameConfig  # noqa: E402
from wildfire.files import atomic_write  # noqa: E402
from wildfire.render import team_colour_hex  # noqa: E402

# colour ramps and marks of the heatmaps, shared with the explorer page (evaluation.report.explorer)
SPOA_CMAP = "rocket_r"  # sPoA, sPoS, optimality and Nash gaps: sequential, luminance monotone
VALUE_CMAP = "mako"  # V_MG, V_MMDP
CRITICAL_MARK = "white"  # star with a black edge: sPoA above ePoA significantly
BELOW_ONE_MARK = "cyan"  # ring: sPoA below 1 significantly (and X: MMDP beaten by a reference)


def save_figure(fig: plt.Figure, path_stem: str | Path) -> list[Path]:
    """Save ``fig`` as ``<stem>.png`` and ``<stem>.pdf``, each written atomically; close it; return the paths."""
    stem = Path(path_stem)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    for p in paths:
        save = lambda tmp, fmt=p.suffix[1:]: fig.savefig(tmp, dpi=150, bbox_inches="tight", format=fmt)  # noqa: E731
        atomic_write(p, save, suffix=p.suffix)
    plt.close(fig)
    return paths


def grid_of(cfg: GameConfig, xs: Sequence[int], ys: Sequence[int], values: Sequence[float]) -> np.ndarray:
    """An ``(n, n)`` array indexed ``[y, x]``: ``values`` at their cells, NaN elsewhere."""
    g = np.full((cfg.n, cfg.n), np.nan)
    g[np.asarray(ys, int), np.asarray(xs, int)] = np.asarray(values, dtype=float)
    return g


def draw_layout(ax: plt.Axes, cfg: GameConfig) -> None:
    """Outline selfish regions in team colours and mark agent starts on a heatmap axis."""
    for k, r in enumerate(cfg.regions):
        (x0, x1), (y0, y1) = r.x_range, r.y_range
        c = team_colour_hex(k)
        ax.add_patch(Rectangle((x0, y0), x1 - x0 + 1, y1 - y0 + 1, fill=False, ec=c, lw=2.5))
    for i, (x, y) in enumerate(cfg.agent_starts):
        c = team_colour_hex(cfg.agent_team[i])
        ax.plot(x + 0.5, y + 0.5, marker="^", ms=9, mfc=c, mec="black", ls="none")


def heatmap(
    ax: plt.Axes,
    cfg: GameConfig,
    grid: np.ndarray,
    title: str,
    vmin: float | None = None,
    vmax: float | None = None,
    cmap: str = SPOA_CMAP,
    label: str = "",
) -> None:
    """One forest heatmap: NaN cells blank, infinite cells hatched, regions and starts drawn."""
    finite = np.where(np.isfinite(grid), grid, np.nan)
    sns.heatmap(
        finite,
        ax=ax,
        mask=np.isnan(finite),
        vmin=vmin,
        vmax=vmax,
        cmap=cmap,
        square=True,
        cbar_kws={"label": label, "shrink": 0.8},
        linewidths=0.2,
        linecolor="white",
    )
    for y, x in zip(*np.nonzero(np.isinf(grid)), strict=True):
        ax.add_patch(Rectangle((x, y), 1, 1, fill=False, hatch="xxx", ec="black", lw=0))
    draw_layout(ax, cfg)
    ax.set_title(title)
    ax.set_xlabel("x (east)")
    ax.set_ylabel("y (south)")
    ax.set_xlim(0, cfg.n)
    ax.set_ylim(cfg.n, 0)


def spoa_figure(cfg: GameConfig, table: pd.DataFrame, path_stem: str | Path, title: str = "") -> list[Path]:
    """Fig. 3/5 style: sPoA heatmap (colour bar from 1) beside V_MG and V_MMDP heatmaps."""
    sp = grid_of(cfg, table.x, table.y, table.spoa)
    vmg = grid_of(cfg, table.x, table.y, table.v_mg)
    vmm = grid_of(cfg, table.x, table.y, table.v_mmdp)
    fin = table.spoa[np.isfinite(table.spoa)]
    top = max(1.0 + 1e-6, float(fin.max()) if len(fin) else 1.0 + 1e-6)
    vals = np.concatenate([table.v_mg, table.v_mmdp])
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.2))
    heatmap(axes[0], cfg, sp, f"sPoA {title}".strip(), vmin=1.0, vmax=top, label="sPoA")
    for ax, g, name in ((axes[1], vmg, "V_MG"), (axes[2], vmm, "V_MMDP")):
        lo, hi = float(vals.min()), float(vals.max())
        heatmap(ax, cfg, g, name, vmin=lo, vmax=hi, cmap=VALUE_CMAP, label="value")
    below = table[table.below_one]
    for _, r in below.iterrows():
        axes[0].plot(r.x + 0.5, r.y + 0.5, marker="o", mfc="none", mec=BELOW_ONE_MARK, ms=10)
    crit = table[table.critical]
    for _, r in crit.iterrows():
        axes[0].plot(r.x + 0.5, r.y + 0.5, marker="*", color=CRITICAL_MARK, mec="black", ms=9, ls="none")
    fig.suptitle(f"{cfg.name}: * critical (sPoA > ePoA significantly, FDR 5%), o sPoA < 1 significantly")
    return save_figure(fig, path_stem)


def decomposition_figure(
    cfg: GameConfig, table: pd.DataFrame, path_stem: str | Path, title: str = ""
) -> list[Path]:
    """sPoA beside the price of self-interest and of learning apart (its two factors), on one
    colour scale from 1 (``evaluation.poa.decomposition``)."""
    cols = (("spoa", "sPoA"), ("p_self_interest", "self-interest"), ("p_learning_apart", "learning apart"))
    grids = [grid_of(cfg, table.x, table.y, table[c]) for c, _ in cols]
    fin = np.concatenate([table[c][np.isfinite(table[c])].to_numpy() for c, _ in cols])
    lo = min(1.0, float(fin.min())) if len(fin) else 1.0
    top = max(1.0 + 1e-6, float(fin.max()) if len(fin) else 1.0 + 1e-6)
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.2))
    for ax, g, (_, name) in zip(axes, grids, cols, strict=True):
        heatmap(ax, cfg, g, f"{name} {title}".strip(), vmin=lo, vmax=top, label="ratio")
    fig.suptitle(f"{cfg.name}: sPoA = price of self-interest x price of learning apart (w = 1 control)")
    return save_figure(fig, path_stem)


def trust_figure(
    cfg: GameConfig, table: pd.DataFrame, gap: pd.DataFrame | None, path_stem: str | Path, title: str = ""
) -> list[Path]:
    """sPoA (worst MG) beside sPoS (best MG) on one colour scale from 1, and, with ``gap``
    (``evaluation.trust.optimality.per_state_gap``: x, y, gap, beaten), the MMDP side's optimality gap
    max_r V_r(s) - V_MMDP(s) with the states where a reference beats it significantly marked."""
    sp = grid_of(cfg, table.x, table.y, table.spoa)
    ps = grid_of(cfg, table.x, table.y, table.spos)
    both = np.concatenate([table.spoa, table.spos])
    fin = both[np.isfinite(both)]
    top = max(1.0 + 1e-6, float(fin.max()) if len(fin) else 1.0 + 1e-6)
    k = 3 if gap is not None and len(gap) else 2
    fig, axes = plt.subplots(1, k, figsize=(5.7 * k, 5.2))
    heatmap(axes[0], cfg, sp, "sPoA (worst MG seed)", vmin=1.0, vmax=top, label="sPoA")
    for _, r in table[table.critical].iterrows():
        axes[0].plot(r.x + 0.5, r.y + 0.5, marker="*", color=CRITICAL_MARK, mec="black", ms=9, ls="none")
    heatmap(axes[1], cfg, ps, "sPoS (best MG seed)", vmin=1.0, vmax=top, label="sPoS")
    if k == 3:
        g = grid_of(cfg, gap.x, gap.y, gap.gap)
        heatmap(axes[2], cfg, g, "optimality gap max_r V_r - V_MMDP", label="value gap")
        for _, r in gap[gap.beaten].iterrows():
            axes[2].plot(r.x + 0.5, r.y + 0.5, marker="X", mfc=BELOW_ONE_MARK, mec="black", ms=9, ls="none")
    head = f"{title}: " if title else f"{cfg.name}: "
    fig.suptitle(head + "* critical (BH, FDR 5%), x MMDP beaten by a reference significantly")
    return save_figure(fig, path_stem)


def spoa_panels(items: Sequence[tuple[GameConfig, pd.DataFrame]], path_stem: str | Path) -> list[Path]:
    """Fig. 5: one sPoA panel per scenario."""
    k = len(items)
    fig, axes = plt.subplots(1, k, figsize=(5.6 * k, 5.2), squeeze=False)
    for ax, (cfg, t) in zip(axes[0], items, strict=True):
        g = grid_of(cfg, t.x, t.y, t.spoa)
        fin = t.spoa[np.isfinite(t.spoa)]
        top = max(1.0 + 1e-6, float(fin.max()) if len(fin) else 1.0 + 1e-6)
        heatmap(ax, cfg, g, cfg.name, vmin=1.0, vmax=top, label="sPoA")
    return save_figure(fig, path_stem)


def wind_figure(cfg: GameConfig, table: pd.DataFrame, path_stem: str | Path) -> list[Path]:
    """Fig. 7: the wind field (arrows per forest cell, grid directions) beside the sPoA heatmap."""
    return save_figure(wind_panels(cfg, table), path_stem)


def wind_panels(cfg: GameConfig, table: pd.DataFrame) -> plt.Figure:
    """Fig. 7's two panels, the wind axis labelled at cell centres as the heatmap beside it is."""
    from wildfire.simulator import wind_field

    w = wind_field(cfg)  # [y, x] -> (wx, wy), y pointing south
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.2))
    ys, xs = np.mgrid[0 : cfg.n, 0 : cfg.n]
    axes[0].quiver(
        xs + 0.5, ys + 0.5, w[..., 0], w[..., 1], angles="xy", scale_units="xy", scale=1.6, color="0.25"
    )
    draw_layout(axes[0], cfg)
    axes[0].set_xlim(0, cfg.n)
    axes[0].set_ylim(cfg.n, 0)
    axes[0].set_aspect("equal")
    axes[0].set_title(
        f"wind field (downwind {cfg.wind.alpha_down}, cross {cfg.wind.alpha_cross}, "
        f"upwind {cfg.wind.alpha_up})"
    )
    axes[0].set_xlabel("x (east)")
    axes[0].set_ylabel("y (south)")
    sp = grid_of(cfg, table.x, table.y, table.spoa)
    fin = table.spoa[np.isfinite(table.spoa)]
    top = max(1.0 + 1e-6, float(fin.max()) if len(fin) else 1.0 + 1e-6)
    heatmap(axes[1], cfg, sp, f"sPoA {cfg.name}", vmin=1.0, vmax=top, label="sPoA")
    axes[0].set_xticks(axes[1].get_xticks(), [t.get_text() for t in axes[1].get_xticklabels()])
    axes[0].set_yticks(axes[1].get_yticks(), [t.get_text() for t in axes[1].get_yticklabels()])
    axes[0].set_xticks(range(cfg.n + 1), minor=True)
    axes[0].set_yticks(range(cfg.n + 1), minor=True)
    axes[0].tick_params(which="minor", length=0)
    axes[0].grid(which="minor", color="0.88", lw=0.5)
    axes[0].set_axisbelow(True)
    return fig


def dpoa_vs_altruism(
    weights: Sequence[float],
    seed_means: Sequence[Sequence[float]],
    seed_stds: Sequence[Sequence[float]],
    path_stem,
    slope=None,
) -> list[Path]:
    """Fig. 8: per altruism weight w, each MG seed's E[dPoA] (dots), their mean with 1-sigma bars
    over seeds (dark) and over fires (light, the paper's: the seeds' mean SD over S0), and with
    ``slope`` (``evaluation.poa.trend.Slope``) the least-squares trend and its CI in the legend."""
    w = np.asarray(weights, dtype=float)
    means = np.array([np.mean(m) for m in seed_means])
    over_seeds = np.array([np.std(m, ddof=1) if len(m) > 1 else 0.0 for m in seed_means])
    over_fires = np.array([np.mean(s) for s in seed_stds])
    gap = 0.012 * (np.ptp(w) or 1.0)
    fig, ax = plt.subplots(figsize=(5.4, 3.8))
    ax.errorbar(
        w + gap,
        means,
        yerr=over_fires,
        fmt="none",
        ecolor="C0",
        alpha=0.35,
        capsize=3,
        label="1 sigma over fires",
    )
    ax.errorbar(
        w,
        means,
        yerr=over_seeds,
        marker="o",
        color="C0",
        capsize=4,
        label=f"mean of {max(len(m) for m in seed_means)} MG seeds, 1 sigma over seeds",
    )
    for wi, m in zip(w, seed_means, strict=True):
        ax.scatter(np.full(len(m), wi - gap), m, s=12, color="C1", zorder=3)
    if slope is not None:  # the least-squares line over every (w, seed) point
        px = np.concatenate([np.full(len(m), wi) for wi, m in zip(w, seed_means, strict=True)])
        py = np.concatenate([np.asarray(m, dtype=float) for m in seed_means])
        xs = np.linspace(w.min(), w.max(), 2)
        ax.plot(
            xs,
            py.mean() + slope.slope * (xs - px.mean()),
            "--",
            color="C2",
            label=f"slope {slope.slope:.3f} [{slope.ci_low:.3f}, {slope.ci_high:.3f}] ({slope.level:.0%})",
        )
    ax.set_xlabel("altruism weight w")
    ax.set_ylabel("E[dPoA]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path_stem)


def spider_chart(metrics: dict[str, dict[str, float]], path_stem: str | Path, title: str = "") -> list[Path]:
    """Fig. 9/10: one polygon per label (e.g. 'MG agent 0'), axes = metric names, radius in [0, 1]."""
    names = list(next(iter(metrics.values())))
    ang = np.linspace(0, 2 * np.pi, len(names), endpoint=False)
    fig = plt.figure(figsize=(5.2, 5.2))
    ax = fig.add_subplot(projection="polar")
    for k, (label, vals) in enumerate(metrics.items()):
        v = np.array([vals[m] for m in names])
        ax.plot(np.r_[ang, ang[0]], np.r_[v, v[0]], label=label, color=f"C{k}")
        ax.fill(np.r_[ang, ang[0]], np.r_[v, v[0]], alpha=0.12, color=f"C{k}")
    ax.set_xticks(ang)
    ax.set_xticklabels(names)
    ax.set_ylim(0, 1)
    ax.set_title(title)
    ax.legend(loc="upper right", bbox_to_anchor=(1.35, 1.1), fontsize=8)
    return save_figure(fig, path_stem)


def visitation_figure(cfg: GameConfig, visits: dict[str, np.ndarray], path_stem: str | Path) -> list[Path]:
    """State visitation heatmaps, one panel per label (each an (n, n) array of fractions)."""
    k = len(visits)
    fig, axes = plt.subplots(1, k, figsize=(4.8 * k, 4.4), squeeze=False)
    vmax = max(float(v.max()) for v in visits.values()) or 1.0
    for ax, (label, v) in zip(axes[0], visits.items(), strict=True):
        heatmap(ax, cfg, v, label, vmin=0.0, vmax=vmax, cmap="viridis", label="fraction of steps")
    return save_figure(fig, path_stem)
