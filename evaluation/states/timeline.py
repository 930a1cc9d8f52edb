"""``wildfire-spoa timeline``: sPoA along one episode, a live warning as the fire evolves.

One episode from the initial fire ``--fire X Y`` is played by ``--team`` (sampled actions, fixed
seed); every ``--every`` steps its state is kept exactly and both teams are Monte Carlo evaluated
``--episodes`` times from it (``evaluation.montecarlo.store.run_evaluation`` with full-state starts: resumable), giving
sPoA with bootstrap CIs (``state_poa``; against the runs' initial-state ePoA when ``<run>/eval``
of both are finished). Writes into ``--out``: ``episode.npz`` (every state of the episode),
``timeline.csv`` (``t, spoa, ci_low, ci_high, v_mg, v_mmdp, critical, burning, burnt``),
``timeline.json``, ``timeline.png`` (sPoA and fire size against the step) and ``timeline.gif``
(the episode with the timeline under it, a cursor at the current step).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from agents.help_format import DefaultsHelpFormatter
from agents.kernels.threads import limit_threads
from wildfire import BatchedWildfire, GameConfig, GameStates, render_frame, save_gif
from wildfire.checks import MAX_BOOTSTRAP, check_episodes, check_int, seed_arg
from wildfire.config import fire_center_error
from wildfire.files import atomic_save_npz, atomic_write, atomic_write_text, check_writable

from ..montecarlo.store import load_evaluation, run_evaluation
from ..poa.spoa import json_safe
from .evaluate import initial_reference, load_pair
from .poa import state_spoa

TIMELINE_FORMAT = "wildfire-spoa/timeline-v1"
EPISODE_TAG = 0x71AE


def play_episode(policy: object, cfg: GameConfig, fire: tuple[int, int], seed: int) -> GameStates:
    """Every state of one episode from ``fire`` (step 0 to the last), played by ``policy``."""
    ss = np.random.SeedSequence([int(seed), EPISODE_TAG])
    sim_rng, pol_rng = (np.random.default_rng(x) for x in ss.spawn(2))
    sim = BatchedWildfire(cfg, batch_size=1, seed=0)
    sim.rng = sim_rng
    sim.reset(fire_centers=np.asarray(fire))
    frames = [sim.snapshot()]
    with torch.inference_mode():
        while sim.live[0]:
            sim.step(policy.act(sim, pol_rng))
            frames.append(sim.snapshot())
    return GameStates.concat(frames)


def timeline_figure(table: pd.DataFrame, epoa: float, horizon: int, ax=None, cursor: int | None = None):
    """sPoA with its CI band against the step, ePoA dashed, burning trees on a second axis."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 2.6))
    ax.fill_between(table.t, table.ci_low, table.ci_high, color="#1f77b4", alpha=0.25, lw=0)
    ax.plot(table.t, table.spoa, "o-", color="#1f77b4", ms=3, label="sPoA (95% CI)")
    crit = table[table.critical.astype(bool)]
    if len(crit):
        ax.plot(crit.t, crit.spoa, "o", color="#d62728", ms=5, label="critical")
    if np.isfinite(epoa):
        ax.axhline(epoa, color="k", ls="--", lw=0.8, label=f"ePoA {epoa:.2f}")
    ax.set_xlim(0, max(int(table.t.max()) + 1, 1))
    ax.set_xlabel("step")
    ax.set_ylabel("sPoA")
    ax2 = ax.twinx()
    ax2.plot(table.t, table.burning, color="#ff7f0e", lw=1, alpha=0.8)
    ax2.set_ylabel("burning trees", color="#ff7f0e")
    ax.legend(loc="upper left", fontsize=7, frameon=False)
    line = ax.axvline(cursor if cursor is not None else -1, color="#444", lw=1)
    return ax.figure, line


def _figure_pixels(fig) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def write_figures(
    out: Path, cfg: GameConfig, episode: GameStates, table: pd.DataFrame, epoa: float, fps: int
) -> None:
    """``timeline.png`` and ``timeline.gif``: each GIF frame is the game (``wildfire.render``) above
    the timeline, drawn once, with a cursor column at the frame's step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, _ = timeline_figure(table, epoa, cfg.horizon)
    fig.tight_layout()
    atomic_write(out / "timeline.png", lambda tmp: fig.savefig(tmp, dpi=130, format="png"), suffix=".png")
    plt.close(fig)
    fig, line = timeline_figure(table, epoa, cfg.horizon)
    fig.set_dpi(70)
    fig.tight_layout()
    line.set_visible(False)
    strip = _figure_pixels(fig)
    ax = fig.axes[0]
    h = strip.shape[0]
    (_, y_top), (_, y_bottom) = ax.transAxes.transform([(0, 1), (0, 0)])
    rows = slice(int(h - y_top), int(h - y_bottom))  # the axes' rows (display y points up)
    cols = np.rint(ax.transData.transform(np.c_[episode.t, np.zeros(len(episode))])[:, 0]).astype(int)
    plt.close(fig)
    frames = []
    for k in range(len(episode)):
        game = render_frame(cfg, episode.trees[k], episode.positions[k])
        width = max(game.shape[1], strip.shape[1])
        top = np.full((game.shape[0], width, 3), 255, np.uint8)
        left = (width - game.shape[1]) // 2
        top[:, left : left + game.shape[1]] = game
        bottom = np.full((h, width, 3), 255, np.uint8)
        bottom[:, : strip.shape[1]] = strip
        c = int(np.clip(cols[k], 0, strip.shape[1] - 2))
        bottom[rows, c : c + 2] = (40, 40, 40)
        frames.append(np.concatenate([top, bottom]))
    save_gif(frames, out / "timeline.gif", fps=fps)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="wildfire-spoa timeline",
        description=__doc__.split("\n\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    ap.add_argument("--mg", required=True, help="run folder of the MG (equilibrium) team")
    ap.add_argument("--mmdp", required=True, help="run folder of the MMDP (optimal) team")
    ap.add_argument("--team", choices=("mg", "mmdp"), default="mg", help="the team that plays the episode")
    ap.add_argument(
        "--fire", type=int, nargs=2, required=True, metavar=("X", "Y"), help="initial fire center"
    )
    ap.add_argument("--every", type=int, default=5, help="K: sPoA at every K-th step of the episode")
    ap.add_argument("--episodes", type=int, required=True, help="M, Monte Carlo episodes per state and team")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument(
        "--seed", type=seed_arg, default=0, help="seed of the episode, the evaluation and the bootstrap"
    )
    ap.add_argument("--batch-size", type=int, default=4096, help="games stepped together")
    ap.add_argument("--workers", type=int, default=1, help="processes running evaluation units")
    ap.add_argument("--bootstrap", type=int, default=1000, help="bootstrap replicates")
    ap.add_argument("--fps", type=int, default=6, help="frames per second of the GIF")
    ap.add_argument("--quiet", action="store_true")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    limit_threads(1)
    try:
        for flag in ("every", "batch_size", "workers", "fps"):
            check_int(f"--{flag.replace('_', '-')}", getattr(args, flag), 1)
        check_episodes("--episodes", args.episodes)
        check_int("--bootstrap", args.bootstrap, 1, MAX_BOOTSTRAP)
        (mg_cfg, mg_info), (mm_cfg, mm_info) = load_pair(args.mg, args.mmdp)
        err = fire_center_error(mg_cfg, tuple(args.fire))
        if err:
            raise ValueError(f"--fire: {err}")
        check_writable(args.out, "--out", create=False)  # made by the first file written
        from ..montecarlo.policies import build_policy

        policies = {"mg": build_policy(args.mg, mg_cfg), "mmdp": build_policy(args.mmdp, mm_cfg)}
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    say = (lambda *a, **k: None) if args.quiet else print
    out = Path(args.out)
    cfg = mg_cfg if args.team == "mg" else mm_cfg
    episode = play_episode(policies[args.team], cfg, tuple(args.fire), args.seed)
    atomic_save_npz(out / "episode.npz", **episode.arrays())
    keep = np.arange(0, len(episode), args.every)
    live = (episode.trees[keep] == 1).any(axis=(1, 2)) & (episode.t[keep] < cfg.horizon)
    keep = keep[live]  # states with fire left and steps to go (elsewhere every value is 0)
    starts = episode.take(keep)
    say(f"{args.team} episode from {tuple(args.fire)}: {len(episode) - 1} steps; sPoA at {len(keep)} states")
    origin = [tuple(args.fire)] * len(keep)
    evs = {}
    for team, c, info in (("mg", mg_cfg, mg_info), ("mmdp", mm_cfg, mm_info)):
        run_evaluation(
            policies[team],
            c,
            out / team,
            args.episodes,
            seed=args.seed,
            policy_info=info,
            batch_size=args.batch_size,
            centers=origin,
            workers=args.workers,
            starts=starts,
        )
        evs[team] = load_evaluation(out / team)
    ref = initial_reference(args.mg, args.mmdp)
    kw = {"n_boot": args.bootstrap, "seed": args.seed}
    if ref is not None:
        table, summary = state_spoa(
            evs["mg"].returns, evs["mmdp"].returns, ref[0].returns, ref[1].returns, **kw
        )
    else:
        table, summary = state_spoa(evs["mg"].returns, evs["mmdp"].returns, **kw)
    table.insert(0, "t", starts.t.astype(int))
    table["burning"] = (starts.trees == 1).sum(axis=(1, 2))
    table["burnt"] = (starts.trees == 2).sum(axis=(1, 2))
    cols = ["t", "spoa", "ci_low", "ci_high", "v_mg", "v_mmdp", "critical", "burning", "burnt"]
    atomic_write_text(out / "timeline.csv", table[cols].to_csv(index=False, float_format="%.6f"))
    meta = {
        "format": TIMELINE_FORMAT,
        "team": args.team,
        "fire": list(args.fire),
        "every": args.every,
        "episodes": args.episodes,
        "seed": args.seed,
        "episode_steps": len(episode) - 1,
        "summary": summary,
        "mg": mg_info,
        "mmdp": mm_info,
    }
    atomic_write_text(out / "timeline.json", json.dumps(json_safe(meta), indent=2, allow_nan=False))
    write_figures(out, cfg, episode, table, summary["epoa"], args.fps)
    say(f"wrote {out / 'timeline.png'}, {out / 'timeline.gif'} and {out / 'timeline.csv'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
