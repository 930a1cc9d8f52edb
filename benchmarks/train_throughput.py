"""Training throughput (agent-steps/s, rollout + update, `quick` preset) of shared-fast,
shared-SuperSuit and separate learners, with SB3's dense ``MlpPolicy`` and the exact one-hot
first layer ``OneHotMlpPolicy`` (``agents.onehot_linear``, hidden layers in numpy), on 1 and 2
torch + BLAS threads.

Each (threads, path) measures both policies back to back in the same process and prints their
ratio, so a busy machine shifts both numbers alike. Usage:
``python benchmarks/train_throughput.py [--steps 100000] [--threads 1 2] [--paths fast separate]``
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from agents.hyperparams import resolve  # noqa: E402
from agents.separate import SeparateTrainer  # noqa: E402
from agents.threads import limit_threads  # noqa: E402
from agents.trainers import SingleTrainer  # noqa: E402
from wildfire import load_scenario  # noqa: E402


def measure(path: str, policy: str, threads: int, steps: int) -> float:
    """Agent-steps per second of ``steps`` agent-steps of training (construction excluded)."""
    limit_threads(threads)  # torch's and numpy's BLAS pools (the latter runs the hidden layers)
    setting = "mg" if path == "separate" else "mmdp"
    cfg = load_scenario("scenario1", setting=setting)
    preset = "conv" if policy == "TorusCnnPolicy" else "quick"  # the conv block sets its extractor
    hp = resolve("scenario1", setting, preset, [f"policy:{policy}"])
    if path == "separate":
        tr = SeparateTrainer(cfg, hp, seed=0)
    else:
        tr = SingleTrainer(cfg, hp, "shared", seed=0, vec_env="supersuit" if path == "supersuit" else "fast")
    t = time.perf_counter()
    tr.learn(steps)
    return tr.agent_steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--paths", nargs="+", default=["fast", "separate"], help="fast, supersuit, separate")
    ap.add_argument("--policies", nargs=2, default=["MlpPolicy", "OneHotMlpPolicy"], help="baseline, new")
    a = ap.parse_args()
    base, new = a.policies
    measure("fast", new, 1, 8192)  # warm-up: numba cache, imports
    print(f"path,threads,steps,{base}_agent_steps_per_s,{new}_agent_steps_per_s,ratio")
    for th in a.threads:
        for path in a.paths:
            r0 = measure(path, base, th, a.steps)
            r1 = measure(path, new, th, a.steps)
            print(f"{path},{th},{a.steps},{r0:.0f},{r1:.0f},{r1 / r0:.2f}", flush=True)


if __name__ == "__main__":
    main()
