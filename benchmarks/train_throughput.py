"""Training throughput (agent-steps/s, rollout + update, `quick` preset) of shared-fast,
shared-SuperSuit and separate learners, with SB3's dense ``MlpPolicy`` and the exact one-hot
first layer ``OneHotMlpPolicy`` (``agents.kernels.onehot_linear``, hidden layers in numpy), on 1 and 2
torch + BLAS threads; ``OneHotMlpPolicy:bfloat16`` names the same policy with bfloat16 hidden
products (``policy_kwargs.hidden_dtype``, ``agents.kernels.bf16_layers``).

Each (threads, path) measures the baseline and every other policy back to back in the same
process and prints their ratios, so a busy machine shifts all numbers alike. Usage:
``python benchmarks/train_throughput.py [--steps 100000] [--threads 1 2] [--paths fast separate]
[--policies MlpPolicy OneHotMlpPolicy OneHotMlpPolicy:bfloat16] [--no-record]``; the rows are
appended as one record to ``benchmarks/results.jsonl`` unless ``--no-record``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.hyperparams import resolve  # noqa: E402
from agents.kernels.threads import limit_threads  # noqa: E402
from agents.learners.separate import SeparateTrainer  # noqa: E402
from agents.learners.single import SingleTrainer  # noqa: E402
from benchmarks.results import add_record_options, record_lines  # noqa: E402
from wildfire import load_scenario  # noqa: E402


def measure(path: str, policy: str, threads: int, steps: int) -> float:
    """Agent-steps per second of ``steps`` agent-steps of training (construction excluded)."""
    limit_threads(threads)  # torch's and numpy's BLAS pools (the latter runs the hidden layers)
    setting = "mg" if path == "separate" else "mmdp"
    cfg = load_scenario("scenario1", setting=setting)
    policy, _, dtype = policy.partition(":")
    preset = "conv" if policy == "TorusCnnPolicy" else "quick"  # the conv block sets its extractor
    overrides = [f"policy:{policy}"] + ([f"policy_kwargs.hidden_dtype:{dtype}"] if dtype else [])
    hp = resolve("scenario1", setting, preset, overrides)
    if path == "separate":
        tr = SeparateTrainer(cfg, hp, seed=0)
    else:
        tr = SingleTrainer(cfg, hp, "shared", seed=0, vec_env="supersuit" if path == "supersuit" else "fast")
    t = time.perf_counter()
    tr.learn(steps)
    return tr.agent_steps / (time.perf_counter() - t)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--paths", nargs="+", default=["fast", "separate"], help="fast, supersuit, separate")
    ap.add_argument(
        "--policies",
        nargs="+",
        default=["MlpPolicy", "OneHotMlpPolicy", "OneHotMlpPolicy:bfloat16"],
        help="the baseline first, then the policies compared with it (POLICY or POLICY:hidden_dtype)",
    )
    add_record_options(ap, "train_throughput")
    a = ap.parse_args(argv)
    base, *others = a.policies
    for p in others:
        measure("fast", p, 1, 8192)  # warm-up: numba cache, imports
    print("path,threads,steps,policy,agent_steps_per_s,ratio_to_" + base)
    rows = []
    for th in a.threads:
        for path in a.paths:
            r0 = None
            for p in a.policies:  # the baseline first: r0
                r1 = measure(path, p, th, a.steps)
                r0 = r0 or r1
                print(f"{path},{th},{a.steps},{p},{r1:.0f},{r1 / r0:.2f}", flush=True)
                rows.append(
                    {
                        "path": path,
                        "threads": th,
                        "steps": a.steps,
                        "policy": p,
                        "agent_steps_per_s": round(r1),
                        f"ratio_to_{base}": round(r1 / r0, 2),
                    }
                )
    record_lines(a, rows)


if __name__ == "__main__":
    main()
