"""Fig. 4: learning curves over seeds from TensorBoard logs, MG beside MMDP (seaborn PNG + CSV).

``wildfire-spoa curves --scenario scenario1 -f runs``: for each setting folder
(``mg``, ``mmdp``) under ``runs/<scenario>/``, reads every ``seed*/tb`` event file, takes
``wildfire/healthy_fraction`` and ``wildfire/return_agent{i}`` (already means of the last 100
episodes), aligns seeds on a common step grid and plots mean +- std over seeds. The report
writes the same figure into each scenario's folder (``write_learning_curves``). Each curve carries
its run's hyperparameter block: seeds trained with different blocks (a warm start beside a run
from scratch) are separate bands, never one mean.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from agents.run_folder import CONFIG, GAME, SEED_GLOB, TENSORBOARD, run_block
from wildfire.config import SETTINGS
from wildfire.files import atomic_write, atomic_write_text

from .figure_names import FIG4_STEM


def _steps_per_logged_step(run: Path) -> int:
    """Agent-steps per logged SB3 timestep of a run: N for a central learner (one slot per game)
    and for separate learners (each of the N learners has one slot per game; the statistics are
    logged at learner 0's count), so both count game-steps; 1 for a shared learner (one slot per
    game and agent). Read from the run's config.json and game.json."""
    import json

    try:
        sharing = json.loads((run / CONFIG).read_text()).get("sharing")
        n_agents = int(json.loads((run / GAME).read_text())["n_agents"])
    except (OSError, ValueError, KeyError):
        return 1
    return n_agents if sharing in ("central", "separate") else 1


def read_curves(root: Path, scenario: str, settings=SETTINGS, points: int = 200) -> pd.DataFrame:
    """Long table: setting, block, seed, metric, step, value (interpolated to a common grid)."""
    from tbparse import SummaryReader

    rows = []
    for setting in settings:
        for seed_dir in sorted(
            d for d in (root / scenario / setting).glob(SEED_GLOB) if (d / TENSORBOARD).is_dir()
        ):
            df = SummaryReader(str(seed_dir / TENSORBOARD)).scalars
            scale = _steps_per_logged_step(seed_dir)
            df = df[
                df.tag.str.startswith("wildfire/healthy_fraction")
                | df.tag.str.startswith("wildfire/return_agent")
            ]
            for tag, d in df.groupby("tag"):
                d = d.sort_values("step").drop_duplicates("step", keep="last")
                rows.append(
                    pd.DataFrame(
                        {
                            "setting": setting,
                            "block": run_block(seed_dir),
                            "seed": seed_dir.name,
                            "metric": tag.split("/")[1],
                            "step": d.step.to_numpy() * scale,
                            "value": d.value.to_numpy(),
                        }
                    )
                )
    if not rows:
        raise FileNotFoundError(f"no TensorBoard logs under {root / scenario}/<setting>/seed*/tb")
    return on_grid(pd.concat(rows), points)


def on_grid(curves: pd.DataFrame, points: int = 200) -> pd.DataFrame:
    """``curves`` (setting, block, seed, metric, step, value) interpolated onto one step grid shared
    by every seed, each curve up to its own last step, so that seeds average point by point (also
    seeds read on different machines, as ``results/`` merges them). A table without ``block``
    (kept before curves carried it) gets ``""``, unknown."""
    curves = curves.assign(block=_blocks(curves))
    grid = np.linspace(0, curves.step.max(), points)
    res = []
    for (s, b, seed, m), d in curves.groupby(["setting", "block", "seed", "metric"]):
        d = d.sort_values("step")
        g = grid[grid <= d.step.max()]
        res.append(
            pd.DataFrame(
                {
                    "setting": s,
                    "block": b,
                    "seed": seed,
                    "metric": m,
                    "step": g,
                    "value": np.interp(g, d.step, d.value),
                }
            )
        )
    return pd.concat(res, ignore_index=True)


def _blocks(curves: pd.DataFrame) -> pd.Series:
    """Each row's block as text, ``""`` where it is unknown (no column, or an empty cell)."""
    if "block" not in curves:
        return pd.Series("", index=curves.index)
    return curves["block"].fillna("").astype(str)


def band_labels(curves: pd.DataFrame) -> pd.Series:
    """Per row, the legend entry of its band: the setting and its runs' block, and the band's
    number of seeds (``mmdp (warm), 1 seed``); ``block unknown`` for curves kept without one."""
    name = curves.setting + " (" + _blocks(curves).replace("", "block unknown") + ")"
    seeds = curves.groupby(name).seed.transform("nunique")
    return name + ", " + seeds.astype(str) + np.where(seeds == 1, " seed", " seeds")


def plot(curves: pd.DataFrame, out: Path) -> None:
    """One panel per metric; one band per setting and block; mean +- std over seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import seaborn as sns
    from matplotlib import pyplot as plt

    curves = curves.assign(band=band_labels(curves))
    metrics = sorted(curves.metric.unique())
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4), squeeze=False)
    for ax, m in zip(axes[0], metrics, strict=True):
        sns.lineplot(
            curves[curves.metric == m],
            x="step",
            y="value",
            hue="band",
            hue_order=sorted(curves.band.unique()),
            errorbar="sd",
            ax=ax,
        )
        ax.legend(title=None)
        ax.set_title(m.replace("_", " "))
        ax.set_xlabel("agent-steps")
    fig.tight_layout()
    atomic_write(Path(out), lambda tmp: fig.savefig(tmp, dpi=120), suffix=Path(out).suffix)
    plt.close(fig)


def write_learning_curves(runs: Path, scenario: str, out: Path) -> Path | None:
    """``fig4_learning_curves.png`` + ``.csv`` of a scenario into ``out``; None without logs."""
    try:
        curves = read_curves(runs, scenario)
    except FileNotFoundError:
        return None
    png = out / f"{FIG4_STEM}.png"
    atomic_write_text(png.with_suffix(".csv"), curves.to_csv(index=False))
    plot(curves, png)
    return png


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wildfire-spoa curves", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenario1")
    ap.add_argument("-f", "--log-folder", default="runs", help="root of the run folders")
    ap.add_argument(
        "--out", default=None, help=f"folder (default <log-folder>/<scenario>); writes {FIG4_STEM}.png + .csv"
    )
    a = ap.parse_args(argv)
    out = Path(a.out or Path(a.log_folder) / a.scenario)
    png = write_learning_curves(Path(a.log_folder), a.scenario, out)
    if png is None:
        print(
            f"error: no TensorBoard logs under {Path(a.log_folder) / a.scenario}/<setting>/seed*/tb",
            file=sys.stderr,
        )
        return 2
    print(png)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
