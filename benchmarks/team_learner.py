"""Training throughput of separate learners, batched as a team against in lockstep, beside the
shared (MMDP) learner, at N = 2, 4 and 8 agents (block `long`, agent-steps/s of rollout + update).

Per N the three learners run back to back in one process, each for one warm-up rollout and then
``--rollouts`` timed ones, and their ratios are printed, so a busy machine shifts them alike.
`long` stops each learner's epochs at its own ``target_kl``, so the learners may do different
work per rollout; ``--params target_kl:null`` gives every learner all its epochs (equal work).
Usage: ``python benchmarks/team_learner.py [--rollouts 2] [--scenarios scenario1 agents4 agents8]
[--threads 1] [--params KEY:VALUE ...] [--record-as NAME] [--no-record]``; the rows are appended
as one record to ``benchmarks/results.jsonl``.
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
from agents.learners.team import TeamTrainer  # noqa: E402
from benchmarks.results import add_record_options, record_lines  # noqa: E402
from wildfire import load_scenario  # noqa: E402

LEARNERS = ("shared", "lockstep", "team")


def measure(scenario: str, learner: str, rollouts: int, block: str, params: list[str]) -> float:
    """Agent-steps per second over ``rollouts`` rollouts and updates, after one warm-up rollout."""
    setting = "mmdp" if learner == "shared" else "mg"
    cfg = load_scenario(scenario, setting=setting)
    hp = resolve(scenario, setting, block, params)
    if learner == "shared":
        tr = SingleTrainer(cfg, hp, "shared", seed=0)
    else:
        tr = (TeamTrainer if learner == "team" else SeparateTrainer)(cfg, hp, seed=0)
    per = int(hp["n_envs"]) * int(hp["n_steps"]) * cfg.n_agents
    tr.learn(per)
    start, t = tr.agent_steps, time.perf_counter()
    tr.learn(start + rollouts * per)
    return (tr.agent_steps - start) / (time.perf_counter() - t)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--scenarios", nargs="+", default=["scenario1", "agents4", "agents8"])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--block", default="long")
    ap.add_argument("--params", nargs="*", default=[], metavar="KEY:VALUE", help="hyperparameter overrides")
    add_record_options(ap, "team_learner")
    a = ap.parse_args(argv)
    limit_threads(a.threads)
    print("scenario,n_agents,learner,agent_steps_per_s,ratio_to_shared,ratio_to_lockstep")
    rows = []
    for scenario in a.scenarios:
        rates = {name: measure(scenario, name, a.rollouts, a.block, a.params) for name in LEARNERS}
        n = load_scenario(scenario).n_agents
        for name, r in rates.items():
            row = {
                "scenario": scenario,
                "n_agents": n,
                "learner": name,
                "block": a.block,
                "params": " ".join(a.params),
                "threads": a.threads,
                "agent_steps_per_s": round(r),
                "ratio_to_shared": round(r / rates["shared"], 2),
                "ratio_to_lockstep": round(r / rates["lockstep"], 2),
            }
            rows.append(row)
            print(
                f"{scenario},{n},{name},{r:.0f},{row['ratio_to_shared']},{row['ratio_to_lockstep']}",
                flush=True,
            )
    record_lines(a, rows)


if __name__ == "__main__":
    main()
