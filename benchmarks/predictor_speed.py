"""Speed of the learned sPoA predictor on one core: K states predicted at once, against the
baselines measured in the same run.

Prints one JSON object per line: the predictor's seconds for K states (planes built and the CNN
run, best of ``--repeats``), the networks alone with subnormal floats flushed (as the predictor
runs them) and computed (torch's default: fitted weights can be subnormal), the descriptor-only
linear model's seconds on the same states, the seconds of a Monte Carlo sPoA of *one* state
(``--episodes`` episodes of each team, what the predictor replaces), and the ratios. States come
from random play at several steps. The network is ``--model``'s (a ``wildfire-spoa predictor
fit`` folder) or, without it, one of the same architecture with fresh weights (no subnormal ones:
fitted weights are what shows the flushing's effect); the teams are ``--mg`` / ``--mmdp`` run
folders or, without them, the random baseline. The lines are appended as
one record to ``benchmarks/results.jsonl`` (``--no-record``: not).

Usage: ``python benchmarks/predictor_speed.py [--states 1000] [--episodes 200] [--model DIR]
[--mg RUN --mmdp RUN] [--no-record]``.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.inference.baselines import make_baseline  # noqa: E402
from benchmarks.results import add_record_options, record_lines  # noqa: E402
from evaluation.montecarlo.episodes import Unit, evaluate_unit  # noqa: E402
from evaluation.predictor.command import ARCH  # noqa: E402
from evaluation.predictor.data import DescriptorLinear  # noqa: E402
from evaluation.predictor.model import SpoaPredictor, build_net, load_predictor  # noqa: E402
from evaluation.states.evaluate import load_pair  # noqa: E402
from evaluation.states.features import state_planes  # noqa: E402
from evaluation.states.sampling import sample_states  # noqa: E402
from wildfire import load_scenario  # noqa: E402


def best_of(fn, repeats: int) -> float:
    """Fewest seconds of ``repeats`` calls of ``fn``."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _teams_and_model(args: argparse.Namespace) -> tuple[list, object, str, object]:
    """The two teams of the Monte Carlo baseline (trained runs, or random twice), the predictor
    (fitted, or fresh weights) and the game."""
    if args.mg:
        from evaluation.montecarlo.policies import build_policy

        (mg_cfg, _), (mm_cfg, _) = load_pair(args.mg, args.mmdp)
        teams = [(build_policy(args.mg, mg_cfg), mg_cfg), (build_policy(args.mmdp, mm_cfg), mm_cfg)]
        cfg, team_note = mg_cfg, "trained runs"
    else:
        cfg = load_scenario("scenario1")
        teams = [(make_baseline("random", cfg), cfg)] * 2
        team_note = "random baseline"
    model = (
        load_predictor(args.model)
        if args.model
        else SpoaPredictor([build_net(cfg, ARCH) for _ in range(3)], cfg, {"epoa": 1.0})
    )
    return teams, model, team_note, cfg


def _timings(
    args: argparse.Namespace, model, cfg, states, teams, team_note: str, emit
) -> tuple[float, float, float]:
    """The predictor over K states, its networks with and without flushed subnormals, the
    descriptor linear model and one state's Monte Carlo sPoA; returns those three seconds."""
    model.predict(states.take([0]))  # first-call set-up outside the timing
    t_pred = best_of(lambda: model.predict(states), args.repeats)
    weights = "fitted" if args.model else "fresh"
    emit(
        {
            "what": "predictor, K states",
            "states": len(states),
            "seconds": round(t_pred, 4),
            "weights": weights,
        }
    )
    planes = state_planes(cfg, states)
    t_raw = best_of(lambda: model.raw(planes), args.repeats)
    t_unflushed = best_of(lambda: model._raw(planes, 4096), args.repeats)  # subnormals computed
    emit(
        {
            "what": "networks only, subnormals flushed (predictor) / computed (torch default)",
            "states": len(states),
            "seconds_flushed": round(t_raw, 4),
            "seconds_default": round(t_unflushed, 4),
            "ratio_default_over_flushed": round(t_unflushed / t_raw, 1),
        }
    )
    lin = DescriptorLinear(cfg).fit(states, np.zeros((len(states), 3)))
    t_lin = best_of(lambda: lin.predict(states), args.repeats)
    emit({"what": "descriptor linear model, K states", "states": len(states), "seconds": round(t_lin, 4)})
    one = states.take([len(states) // 2])

    def monte_carlo() -> None:
        for policy, c in teams:
            evaluate_unit(policy, c, one, Unit((0,), 0, args.episodes, 0), seed=0)

    t_mc = best_of(monte_carlo, max(1, args.repeats // 2))
    emit(
        {
            "what": "Monte Carlo sPoA of one state",
            "episodes_per_team": args.episodes,
            "teams": team_note,
            "seconds": round(t_mc, 4),
        }
    )
    return t_pred, t_lin, t_mc


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--states", type=int, default=1000, help="K, states predicted at once")
    ap.add_argument("--episodes", type=int, default=200, help="Monte Carlo episodes per team of the baseline")
    ap.add_argument("--model", help="a fitted predictor folder (default: fresh weights)")
    ap.add_argument("--mg", help="MG run folder for the Monte Carlo baseline (with --mmdp)")
    ap.add_argument("--mmdp", help="MMDP run folder for the Monte Carlo baseline")
    ap.add_argument("--repeats", type=int, default=5)
    add_record_options(ap, "predictor_speed")
    args = ap.parse_args(argv)
    if args.states < 1 or args.episodes < 1 or args.repeats < 1:
        ap.error("--states, --episodes and --repeats must be >= 1")
    if bool(args.mg) != bool(args.mmdp):
        ap.error("--mg and --mmdp go together")
    torch.set_num_threads(1)
    teams, model, team_note, cfg = _teams_and_model(args)
    rand = make_baseline("random", cfg)
    sampled, _ = sample_states({"mg": rand, "mmdp": rand}, cfg, args.states, [0, 5, 10, 20, 30], seed=0)
    lines = []

    def emit(line: dict) -> None:
        print(json.dumps(line), flush=True)
        lines.append(line)

    t_pred, t_lin, t_mc = _timings(args, model, cfg, sampled.states, teams, team_note, emit)
    emit(
        {
            "ratio_mc_one_state_over_predictor_k_states": round(t_mc / t_pred, 1),
            "ratio_predictor_over_linear": round(t_pred / t_lin, 1),
        }
    )
    record_lines(args, lines)


if __name__ == "__main__":
    main()
