"""Throughput of the batched simulator (and of the published env, when installed), one thread.

Prints one JSON object per line:
``{"impl": "batched", "scenario": ..., "batch": B, "agent_steps_per_s": ...}`` for B = 1, 64, 1024,
8192 (dense observations written every step, uniform random actions drawn every step, auto-reset
on), then ``{"impl": "published", ...}`` measured in the same run when ``wildfire_environment`` is
importable, then ``{"ratio": ...}`` (batched at B = 1024 over published), then the peak memory at
B = 8192. The lines are appended as one record to ``benchmarks/results.jsonl`` (``--no-record``:
not).

Peak memory is measured two ways for a fresh simulator at B = 8192 that is built and stepped:
``tracemalloc_peak_mib`` (Python and numpy allocations traced by ``tracemalloc``, numba's compiled
code excluded) and ``maxrss_delta_mib`` (growth of the process's peak resident set,
``resource.getrusage``; 0 when an earlier phase already reached a higher peak, so it is measured
first).

Usage: ``python benchmarks/env_throughput.py [--scenario scenario1] [--seconds 2.0] [--no-record]``.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import random  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.results import add_record_options, record_lines  # noqa: E402
from wildfire import BatchedWildfire, GameConfig, load_scenario  # noqa: E402
from wildfire.published import published_env  # noqa: E402

BATCHES = (1, 64, 1024, 8192)
RATIO_BATCH = 1024


def batched_agent_steps_per_s(cfg: GameConfig, batch: int, seconds: float, seed: int = 0) -> float:
    """Agent-steps per second of ``BatchedWildfire`` with random actions and dense observations."""
    sim = BatchedWildfire(cfg, batch_size=batch, seed=seed, autoreset=True)
    rng = np.random.default_rng(seed + 1)
    for _ in range(3):  # warm-up (numba dispatch, page faults)
        sim.step(rng.integers(0, 5, size=(batch, cfg.n_agents)))
    steps = 0
    start = time.perf_counter()
    while True:
        for _ in range(10):
            sim.step(rng.integers(0, 5, size=(batch, cfg.n_agents)))
        steps += 10
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            break
    return steps * batch * cfg.n_agents / elapsed


def published_agent_steps_per_s(cfg: GameConfig, seconds: float, seed: int = 0) -> float:
    """Agent-steps per second of the published env, one env, random actions, resets included."""
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - the published env draws from the global stream
    env = published_env(cfg)
    rng = np.random.default_rng(seed)
    env.reset()
    keys = [str(i) for i in range(cfg.n_agents)]
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        act = rng.integers(0, 5, size=cfg.n_agents)
        _, _, done, _ = env.step({k: int(a) for k, a in zip(keys, act, strict=True)})
        steps += 1
        if done:
            env.reset()
    return steps * cfg.n_agents / (time.perf_counter() - start)


def peak_memory(cfg: GameConfig, batch: int, n_steps: int = 20) -> dict:
    """Peak memory of building and stepping a simulator of ``batch`` games (see module doc)."""
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    tracemalloc.start()
    sim = BatchedWildfire(cfg, batch_size=batch, seed=0, autoreset=True)
    rng = np.random.default_rng(1)
    for _ in range(n_steps):
        sim.step(rng.integers(0, 5, size=(batch, cfg.n_agents)))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "peak_memory": {
            "batch": batch,
            "tracemalloc_peak_mib": round(peak / 2**20, 1),
            "maxrss_delta_mib": round((rss1 - rss0) / 1024, 1),
            "maxrss_mib": round(rss1 / 1024, 1),
        }
    }


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print its JSON lines."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenario1")
    ap.add_argument("--seconds", type=float, default=2.0, help="timed seconds per measurement")
    add_record_options(ap, "env_throughput")
    args = ap.parse_args(argv)
    cfg = load_scenario(args.scenario)
    # compile the kernels (cached on disk) before any measurement, then memory first (see doc)
    BatchedWildfire(cfg, batch_size=2, seed=0, autoreset=True).step(np.zeros((2, cfg.n_agents)))
    memory = peak_memory(cfg, 8192)
    lines = []

    def emit(line: dict) -> None:
        print(json.dumps(line), flush=True)
        lines.append(line)

    rates = {}
    for b in BATCHES:
        rates[b] = batched_agent_steps_per_s(cfg, b, args.seconds)
        emit({"impl": "batched", "scenario": cfg.name, "batch": b, "agent_steps_per_s": round(rates[b])})
    try:
        import wildfire_environment  # noqa: F401
    except ImportError:
        emit({"impl": "published", "skipped": "wildfire_environment not installed"})
    else:
        pub = published_agent_steps_per_s(cfg, args.seconds)
        emit({"impl": "published", "scenario": cfg.name, "batch": 1, "agent_steps_per_s": round(pub)})
        emit({"ratio": round(rates[RATIO_BATCH] / pub, 1), "batch": RATIO_BATCH})
    emit(memory)
    record_lines(args, lines)


if __name__ == "__main__":
    main()
