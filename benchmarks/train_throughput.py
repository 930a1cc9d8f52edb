"""Training throughput (agent-steps/s, rollout + update) of shared-fast, shared-SuperSuit and
separate, with the dense and the embedding-bag first layer, on 1 and 2 torch threads.

Usage: ``python benchmarks/train_throughput.py [--steps 40000] [--threads 1 2]``
"""

from __future__ import annotations

import argparse
import time

import torch

from agents.hyperparams import resolve
from agents.separate import SeparateTrainer
from agents.trainers import SingleTrainer
from wildfire import load_scenario


def measure(path: str, policy: str, threads: int, steps: int) -> float:
    torch.set_num_threads(threads)
    setting = "mg" if path == "separate" else "mmdp"
    cfg = load_scenario("scenario1", setting=setting)
    hp = resolve("scenario1", setting, "quick", [f"policy:{policy}"])
    if path == "separate":
        tr = SeparateTrainer(cfg, hp, seed=0)
    else:
        tr = SingleTrainer(cfg, hp, "shared", seed=0, vec_env="supersuit" if path == "supersuit" else "fast")
    t = time.perf_counter()
    tr.learn(steps)
    return tr.agent_steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40_000)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--paths", nargs="+", default=["fast", "supersuit", "separate"])
    ap.add_argument("--policies", nargs="+", default=["MlpPolicy", "OneHotMlpPolicy"])
    a = ap.parse_args()
    print("path,policy,threads,agent_steps_per_s")
    for th in a.threads:
        for path in a.paths:
            for pol in a.policies:
                print(f"{path},{pol},{th},{measure(path, pol, th, a.steps):.0f}", flush=True)


if __name__ == "__main__":
    main()
