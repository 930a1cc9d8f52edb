"""Episodes/s of Monte Carlo evaluation with the paper's network (obs-256-256-5, separate kind, two agents,
scenario1, random weights) and the projected wall time of 169 states x 5000 episodes x 2 policies.

Prints one JSON line per configuration (batch size, first layer sparse or dense, compaction) and a
summary line with the speed-up against the dense-first-layer baseline measured in the same run; the
lines are appended as one record to ``benchmarks/results.jsonl`` (``--no-record``: not).
``python benchmarks/eval_throughput.py [--batch-sizes 1024,4096] [--episodes-per-config 4096] [--no-record]``
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.inference.mlp import sample_categorical  # noqa: E402
from agents.inference.policy_format import load_policy, save_policy  # noqa: E402
from agents.kernels.threads import limit_threads  # noqa: E402
from benchmarks.results import add_record_options, record_lines  # noqa: E402
from evaluation.montecarlo.episodes import Unit, evaluate_unit  # noqa: E402
from wildfire import BatchedWildfire, load_scenario  # noqa: E402

PROTOCOL = 169 * 5000 * 2
LINES: list[dict] = []  # what main printed, for the record


def emit(line: dict) -> None:
    """Print one JSON line and keep it for the record."""
    print(json.dumps(line), flush=True)
    LINES.append(line)


class DenseFirstLayer:
    """Baseline: the same networks fed the dense observation (dense matmul in the first layer)."""

    needs_dense_obs = True

    def __init__(self, policy) -> None:
        self.p = policy

    def act(self, sim, rng, deterministic=False):
        b, n = sim.batch_size, sim.n_agents
        obs = torch.from_numpy(sim.obs)
        logits = torch.cat([self.p.actors[i].logits_dense(obs[:, i]) for i in range(n)])
        flat = sample_categorical(logits, rng, deterministic)
        return flat.reshape(n, b).T.copy()


def paper_policy(cfg, folder: Path):
    g = torch.Generator().manual_seed(0)
    sizes = [cfg.obs_size, 256, 256, 5]
    nets = {
        f"agent{i}": [
            (torch.randn(o, k, generator=g) * k**-0.5, torch.zeros(o))
            for k, o in zip(sizes[:-1], sizes[1:], strict=True)
        ]
        for i in range(cfg.n_agents)
    }
    save_policy(folder, "separate", nets, cfg.n_agents, cfg.obs_size, [256, 256])
    return load_policy(folder)


def check_equal(cfg, pol) -> float:
    """max |dense - sparse| logits on random states: the embedding-bag first layer is exact."""
    sim = BatchedWildfire(cfg, 64, seed=1, dense_obs=True)
    sim.reset()
    for _ in range(20):
        sim.step(np.random.default_rng(0).integers(0, 5, (64, 2)))
    idx = torch.from_numpy(sim.obs_indices().astype(np.int64))
    time_f = torch.from_numpy(sim.time_feature())
    obs = torch.from_numpy(sim.obs.copy())
    return max(
        float(
            (pol.actors[i].logits_dense(obs[:, i]) - pol.actors[i].logits_sparse(idx[:, i], time_f))
            .abs()
            .max()
        )
        for i in range(2)
    )


def measure(pol, cfg, batch: int, episodes: int, compact: bool) -> dict:
    centers = [(7, 7), (10, 8), (3, 11), (12, 2)]
    montecarlo_compact = compact
    done, steps, t0 = 0, 0, time.perf_counter()
    k = 0
    while done < episodes:
        c = centers[k % len(centers)]
        st = evaluate_unit(pol, cfg, [c], Unit((0,), 0, batch, k), seed=0, compact=montecarlo_compact)
        done += batch
        steps += int(st.length.sum())
        k += 1
    dt = time.perf_counter() - t0
    eps = done / dt
    return {
        "episodes": done,
        "seconds": round(dt, 2),
        "episodes_per_s": round(eps, 1),
        "mean_length": round(steps / done, 1),
        "projected_protocol_min": round(PROTOCOL / eps / 60, 1),
    }


def _one_process(pol, cfg, batch_sizes: list[int], m: int) -> tuple[dict, dict]:
    """The dense-first-layer baseline and every batch size of the state first layer in this
    process; returns the baseline and the fastest line."""
    base = measure(DenseFirstLayer(pol), cfg, batch_sizes[-1], m, compact=True)
    emit({"config": "baseline dense first layer, dense obs", "batch": batch_sizes[-1], **base})
    best = None
    for b in batch_sizes:
        for compact in (True, False) if b == batch_sizes[-1] else (True,):
            r = measure(pol, cfg, b, m, compact)
            r = {"config": "state first layer (numba), dense_obs=False", "batch": b, "compact": compact, **r}
            r["speedup_vs_baseline"] = round(r["episodes_per_s"] / base["episodes_per_s"], 2)
            emit(r)
            if best is None or r["episodes_per_s"] > best["episodes_per_s"]:
                best = r
    return base, best


def _timed_evaluation(pol, cfg, per_state: int, batch: int, centers) -> float:
    """Seconds of a Monte Carlo evaluation (``per_state`` episodes per fire of ``centers``) on two
    forked worker processes, as ``evaluation.montecarlo.store`` runs the protocol."""
    from evaluation.montecarlo.store import run_evaluation

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_evaluation(
            pol, cfg, Path(tmp) / "ev", per_state, seed=0, batch_size=batch, centers=centers, workers=2
        )
        return time.perf_counter() - t0


def _two_workers(pol, cfg, k: int, best: dict, base: dict) -> dict:
    """The protocol's 5000 episodes per fire on ``k`` fires in two worker processes."""
    centers = cfg.initial_fire_centers()[:: max(1, len(cfg.initial_fire_centers()) // k)][:k]
    per_state = 5000
    dt = _timed_evaluation(pol, cfg, per_state, best["batch"], centers)
    eps2 = per_state * len(centers) / dt
    r2 = {
        "config": "state first layer, 2 worker processes",
        "batch": best["batch"],
        "episodes": per_state * len(centers),
        "seconds": round(dt, 2),
        "episodes_per_s": round(eps2, 1),
        "projected_protocol_min": round(PROTOCOL / eps2 / 60, 1),
        "speedup_vs_baseline": round(eps2 / base["episodes_per_s"], 2),
    }
    emit(r2)
    return r2


def _trained_runs(runs: Path, cfg, batch: int) -> None:
    """The trained runs ``<runs>/scenario1/{mg,mmdp}/seed0`` on every 7th fire, and the protocol's
    projected minutes for both."""
    from agents.inference.policy_format import load_policy

    per = {}
    for setting in ("mg", "mmdp"):
        run = runs / "scenario1" / setting / "seed0"
        states = cfg.initial_fire_centers()[::7]
        dt = _timed_evaluation(load_policy(run), cfg, 500, batch, states)
        per[setting] = len(states) * 500 / dt
        emit(
            {
                "config": f"trained {setting} run, state first layer, 2 workers",
                "run": str(run),
                "episodes": len(states) * 500,
                "seconds": round(dt, 2),
                "episodes_per_s": round(per[setting], 1),
            }
        )
    minutes = (169 * 5000 / per["mg"] + 169 * 5000 / per["mmdp"]) / 60
    emit({"summary": "trained runs", "projected_protocol_min": round(minutes, 1), "target_min": 20})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch-sizes", default="512,2048,5000")
    ap.add_argument("--episodes-per-config", type=int, default=5000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--protocol-states", type=int, default=8, help="states x 5000 episodes in 2 workers")
    ap.add_argument(
        "--runs",
        help="also measure the trained runs <runs>/scenario1/{mg,mmdp}/seed0 (2 workers, every 7th fire x 500 episodes)",
    )
    add_record_options(ap, "eval_throughput")
    args = ap.parse_args(argv)
    LINES.clear()
    limit_threads(args.threads)
    cfg = load_scenario("scenario1", setting="mg")
    with tempfile.TemporaryDirectory() as tmp:
        pol = paper_policy(cfg, Path(tmp))
    emit({"check": "dense == sparse first layer", "max_abs_logit_diff": check_equal(cfg, pol)})
    bs = [int(b) for b in args.batch_sizes.split(",")]
    base, best = _one_process(pol, cfg, bs, args.episodes_per_config)
    r2 = _two_workers(pol, cfg, args.protocol_states, best, base)
    if r2["episodes_per_s"] > best["episodes_per_s"]:
        best = {**r2, "compact": True}
    if args.runs:
        _trained_runs(Path(args.runs), cfg, best["batch"])
    emit(
        {
            "summary": "best",
            "batch": best["batch"],
            "compact": best["compact"],
            "episodes_per_s": best["episodes_per_s"],
            "projected_protocol_min": best["projected_protocol_min"],
            "speedup_vs_baseline": best["speedup_vs_baseline"],
            "target_min": 20,
            "note": "random-weight policies; trained ones end episodes sooner or later",
        }
    )
    record_lines(args, LINES)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
