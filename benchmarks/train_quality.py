"""Training quality on a scenario: the mean final healthy fraction over S0 of trained MMDP and MG
runs against the still, random and greedy baselines measured in the same run, with standard
errors, and the training minutes of each run.

Usage (after ``wildfire-spoa run scenario1`` or ``python -m agents.train ...`` wrote runs)::

    python benchmarks/train_quality.py --runs runs --scenario scenario1 [--episodes 20]

Prints one JSON line per policy: ``{"policy", "healthy_fraction", "se", "episodes",
"train_minutes", "agent_steps", "ratio_vs_random"}``. The healthy fraction is n_0,H / n^2 at the
end of each episode (Fig. 4's metric), averaged uniformly over the fires of S0 (d0), ``episodes``
per fire, actions sampled (the paper's protocol); se = std / sqrt(episodes x |S0|). With
``--argmax`` each trained run is measured a second time with its most likely actions (line
``"actions": "argmax"``): how much of the gap to a scripted policy is the sampling's noise. The
lines are appended as one record to ``benchmarks/results.jsonl`` (``--no-record``: not); record a
preset other than the main one under its own name (``--record-as "train_quality quick"``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.inference.baselines import make_baseline  # noqa: E402
from agents.inference.policy_format import load_policy  # noqa: E402
from agents.kernels.threads import limit_threads  # noqa: E402
from agents.run_folder import POLICY_META, SEED_GLOB, SUMMARY  # noqa: E402
from benchmarks.results import add_record_options, record_lines  # noqa: E402
from evaluation.montecarlo.episodes import needs_dense_obs  # noqa: E402
from evaluation.poa.intervals import standard_error  # noqa: E402
from wildfire import BatchedWildfire, GameConfig, load_scenario  # noqa: E402


def healthy_fractions(
    policy, cfg: GameConfig, episodes: int, seed: int, deterministic: bool = False
) -> np.ndarray:
    """Final healthy fraction of ``episodes`` episodes from every fire of S0 (all at once)."""
    centers = np.repeat(np.asarray(cfg.initial_fire_centers()), episodes, axis=0)
    sim = BatchedWildfire(cfg, len(centers), seed=seed, autoreset=False, dense_obs=needs_dense_obs(policy))
    sim.reset(fire_centers=centers)
    rng = np.random.default_rng(seed + 1)
    for _ in range(cfg.horizon):
        if not sim.live.any():
            break
        sim.step(policy.act(sim, rng, deterministic=deterministic))
    return (sim.trees == 0).sum(axis=(1, 2)) / cfg.n**2


def mean_se(h: np.ndarray) -> dict[str, float]:
    """``healthy_fraction`` (mean) and ``se`` (std / sqrt(n)) of final healthy fractions."""
    return {
        "healthy_fraction": round(float(h.mean()), 4),
        "se": round(float(standard_error(h, one_episode=np.nan)), 4),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", default="runs")
    ap.add_argument("--scenario", default="scenario1")
    ap.add_argument("--episodes", type=int, default=20, help="episodes per fire of S0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--settings",
        nargs="+",
        default=["mmdp", "mg"],
        help="run folders <runs>/<scenario>/<setting>/seed* to measure (e.g. mmdp-conv)",
    )
    ap.add_argument("--argmax", action="store_true", help="also measure trained runs with argmax actions")
    add_record_options(ap, "train_quality")
    a = ap.parse_args(argv)
    limit_threads(1)
    cfg = load_scenario(a.scenario, setting="mmdp")
    policies: list[tuple[str, object, dict]] = [
        (b, make_baseline(b, cfg), {}) for b in ("still", "random", "greedy")
    ]
    for setting in a.settings:
        for run in sorted((Path(a.runs) / a.scenario / setting).glob(SEED_GLOB)):
            if (run / POLICY_META).exists():
                summary = json.loads((run / SUMMARY).read_text()) if (run / SUMMARY).exists() else {}
                policies.append((f"{setting}/{run.name}", load_policy(run), summary))
    random_mean = None
    modes = [False, True] if a.argmax else [False]
    lines = []
    for (name, pol, summary), argmax in ((p, m) for p in policies for m in modes):
        if argmax and not summary:
            continue  # baselines: argmax of still / random / greedy says nothing new
        h = healthy_fractions(pol, cfg, a.episodes, a.seed, deterministic=argmax)
        line = {
            "policy": name,
            **mean_se(h),
            "episodes": int(h.size),
            "actions": "argmax" if argmax else "sampled",
        }
        if name == "random":
            random_mean = float(h.mean())
        if summary:
            line["train_minutes"] = summary.get("train_minutes_this_session")
            line["agent_steps"] = summary.get("agent_steps")
        if random_mean:
            line["ratio_vs_random"] = round(float(h.mean()) / random_mean, 2)
        print(json.dumps(line), flush=True)
        lines.append(line)
    record_lines(a, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
