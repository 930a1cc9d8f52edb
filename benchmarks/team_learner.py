"""Training throughput of separate learners, batched as a team against in lockstep, beside the
shared (MMDP) learner, at N = 2, 4 and 8 agents (block `long`, agent-steps/s of rollout + update).

Per N the three learners are built in one process, each warmed up by one rollout and update; then
``--rounds`` rounds each time one rollout and update of every learner, in an order that rotates
from round to round. A ratio is taken within a round, where the three ran seconds apart, and the
record gives its median over rounds with its range, so that a machine whose speed drifts (another
process, a noisy neighbour) moves the range, not the median. Each learner's seconds are split
into rollout (acting and stepping the games) and update (the PPO epochs), medians over rounds: the
profile that says which of the two a faster learner must batch.
`long` stops each learner's epochs at its own ``target_kl``, so the learners may do different
work per rollout; ``--params target_kl:null`` gives every learner all its epochs (equal work).
Usage: ``python benchmarks/team_learner.py [--rounds 7] [--scenarios scenario1 agents4 agents8]
[--threads 1] [--params KEY:VALUE ...] [--record-as NAME] [--no-record]``; the rows are appended
as one record to ``benchmarks/results.jsonl``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.hyperparams import resolve  # noqa: E402
from agents.kernels.threads import limit_threads  # noqa: E402
from agents.learners.base import Trainer  # noqa: E402
from agents.learners.separate import SeparateTrainer  # noqa: E402
from agents.learners.single import SingleTrainer  # noqa: E402
from agents.learners.team import TeamTrainer  # noqa: E402
from benchmarks.results import add_record_options, record_lines  # noqa: E402
from wildfire import load_scenario  # noqa: E402

LEARNERS = ("shared", "lockstep", "team")


class Timed:
    """A trainer whose rollout and update phases are timed: their seconds since the last ``lap``."""

    def __init__(self, trainer: Trainer, per_rollout: int) -> None:
        self.trainer, self.per_rollout = trainer, per_rollout
        self.phases = {"rollout": 0.0, "update": 0.0}
        if isinstance(trainer, SingleTrainer):  # SB3's own loop: time the model's two phases
            owner, names = trainer.model, {"rollout": "collect_rollouts", "update": "train"}
        else:  # the lockstep loop (the team learner's too)
            owner, names = trainer, {"rollout": "_collect", "update": "_update"}
        for phase, name in names.items():
            setattr(owner, name, self._timer(phase, getattr(owner, name)))

    def _timer(self, phase: str, fn: Callable) -> Callable:
        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.phases[phase] += time.perf_counter() - t

        return timed

    def step(self) -> tuple[float, dict[str, float]]:
        """One more rollout and update: ``(agent-steps/s, seconds per phase)``."""
        self.phases = dict.fromkeys(self.phases, 0.0)
        start, t = self.trainer.agent_steps, time.perf_counter()
        self.trainer.learn(start + self.per_rollout)
        rate = (self.trainer.agent_steps - start) / (time.perf_counter() - t)
        return rate, dict(self.phases)


def build(scenario: str, learner: str, block: str, params: list[str]) -> Timed:
    """``learner`` on ``scenario``, warmed up by one rollout and update."""
    setting = "mmdp" if learner == "shared" else "mg"
    cfg = load_scenario(scenario, setting=setting)
    hp = resolve(scenario, setting, block, params)
    if learner == "shared":
        tr = SingleTrainer(cfg, hp, "shared", seed=0)
    else:
        tr = (TeamTrainer if learner == "team" else SeparateTrainer)(cfg, hp, seed=0)
    timed = Timed(tr, int(hp["n_envs"]) * int(hp["n_steps"]) * cfg.n_agents)
    timed.step()
    return timed


def spread(values: list[float]) -> dict[str, float]:
    """Median and range of ``values``, rounded for the record."""
    return {
        "median": round(statistics.median(values), 3),
        "min": round(min(values), 3),
        "max": round(max(values), 3),
    }


def measure(scenario: str, rounds: int, block: str, params: list[str]) -> dict[str, dict]:
    """Per learner: its rates and phase seconds over ``rounds`` interleaved rounds."""
    timed = {name: build(scenario, name, block, params) for name in LEARNERS}
    out = {name: {"rates": [], "rollout": [], "update": []} for name in LEARNERS}
    for r in range(rounds):
        for k in range(len(LEARNERS)):
            name = LEARNERS[(r + k) % len(LEARNERS)]
            rate, phases = timed[name].step()
            out[name]["rates"].append(rate)
            for phase, s in phases.items():
                out[name][phase].append(s)
    return out


def rows_of(scenario: str, a: argparse.Namespace, got: dict[str, dict]) -> list[dict]:
    """The record's rows: per learner its median rate, phase seconds and ratios within rounds."""
    n = load_scenario(scenario).n_agents
    rows = []
    for name, g in got.items():
        ratios = {
            base: [x / y for x, y in zip(g["rates"], got[base]["rates"], strict=True)]
            for base in ("shared", "lockstep")
        }
        rows.append(
            {
                "scenario": scenario,
                "n_agents": n,
                "learner": name,
                "block": a.block,
                "params": " ".join(a.params),
                "threads": a.threads,
                "rounds": a.rounds,
                "agent_steps_per_s": round(statistics.median(g["rates"])),
                "rollout_s": round(statistics.median(g["rollout"]), 3),
                "update_s": round(statistics.median(g["update"]), 3),
                "ratio_to_shared": spread(ratios["shared"]),
                "ratio_to_lockstep": spread(ratios["lockstep"]),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=7, help="interleaved timed rounds per N (>= 1)")
    ap.add_argument("--scenarios", nargs="+", default=["scenario1", "agents4", "agents8"])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--block", default="long")
    ap.add_argument("--params", nargs="*", default=[], metavar="KEY:VALUE", help="hyperparameter overrides")
    add_record_options(ap, "team_learner")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error(f"--rounds {a.rounds} is invalid: at least 1 timed round")
    limit_threads(a.threads)
    print("scenario,n_agents,learner,agent_steps_per_s,rollout_s,update_s,ratio_to_shared,ratio_to_lockstep")
    rows = []
    for scenario in a.scenarios:
        for row in rows_of(scenario, a, measure(scenario, a.rounds, a.block, a.params)):
            rows.append(row)
            fmt = "{median} [{min}, {max}]".format
            print(
                f"{scenario},{row['n_agents']},{row['learner']},{row['agent_steps_per_s']},{row['rollout_s']},"
                f"{row['update_s']},{fmt(**row['ratio_to_shared'])},{fmt(**row['ratio_to_lockstep'])}",
                flush=True,
            )
    record_lines(a, rows)


if __name__ == "__main__":
    main()
