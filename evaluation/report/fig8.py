"""Fig. 8: E[dPoA] of every MG seed against the altruism weight w, and the trend's slope with its
CI (``evaluation.poa.trend``); drawn the same way by the report and by results/."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..poa.trend import Slope, slope_ci


def fig8_figure(
    weights: Sequence[float], per_w: Sequence[Sequence[tuple[float, float]]], path_stem
) -> tuple[Slope | None, list[Path]]:
    """Draw Fig. 8 from ``per_w``: per weight, each MG seed's (dPoA mean, dPoA std over fires);
    returns the slope (``fig8_slope``) and the files written."""
    from .plots import dpoa_vs_altruism

    slope = fig8_slope(weights, per_w)
    drawn = dpoa_vs_altruism(
        weights,
        [[mean for mean, _ in seeds] for seeds in per_w],
        [[std for _, std in seeds] for seeds in per_w],
        path_stem,
        slope,
    )
    return slope, drawn


def fig8_slope(weights: Sequence[float], per_w: Sequence[Sequence[tuple[float, float]]]) -> Slope | None:
    """The slope of E[dPoA] on w over every (w, MG seed) point of ``per_w`` (as ``fig8_figure``'s),
    with its CI; None with fewer than 3 points at 2 weights."""
    xs = [w for w, seeds in zip(weights, per_w, strict=True) for _ in seeds]
    ys = [mean for seeds in per_w for mean, _ in seeds]
    try:
        return slope_ci(xs, ys)
    except ValueError:
        return None


def slope_words(slope: Slope | None) -> str:
    """The slope in words for report.md and results/ ("" parts spelled out when there is none)."""
    if slope is None:
        return "no slope (fewer than 3 points at 2 weights)"
    return (
        f"slope of E[dPoA] on w {slope.slope:.3f} [{slope.level:.0%} CI {slope.ci_low:.3f}, "
        f"{slope.ci_high:.3f}] over {slope.points} (w, MG seed) points"
    )
