"""Ray's overhead against the local backend on the same main job, and the projected wall time of the
paper's whole campaign on 2, 16, 64 and 256 CPUs.

1. ``wildfire-spoa run scenario1 --preset P`` in fresh folders with ``--backend local`` (the
   baseline) and ``--backend ray`` (a local Ray instance on this machine's cores, its start
   included), ``--repeats`` times each in alternating order (local, ray, ray, local, ...); prints
   the fastest wall time of each and their ratio.
2. Task durations measured in this run: seconds per agent-step of training (each run's
   ``summary.json``), seconds per Monte Carlo episode of each trained policy and of the greedy
   reference (one unit of ``--unit-episodes`` episodes each), and the report's wall time.
3. The campaign's tasks, with those durations, list-scheduled onto N CPUs phase by phase as the
   main job runs them: 5 scenarios x 2 settings x 3 seeds training runs of 20M game-steps; every
   run's evaluation (169 states x 5000 episodes, ``plan_units``' units, one evaluation after the
   other); the report with the greedy reference per scenario; then the Nash-gap check of every MG
   run (a best response per agent of the run's game-steps, costed as one MG training run, and its
   before/after evaluations). One CPU per task, as by default: beyond the 30 training runs more
   CPUs do not shorten training. Prints one line per N.

The costs are those of the job's block (``--block``; the paper's is ``default``) on this machine.
``python benchmarks/backend_overhead.py [--preset tiny] [--block B] [--no-record]``; the README's
table is ``python benchmarks/backend_overhead.py --preset quick --timesteps 200000 --block default``'s
projection.
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.run_folder import SUMMARY, seed_folder  # noqa: E402
from benchmarks.results import add_record_options, record_lines  # noqa: E402
from wildfire.checks import int_error  # noqa: E402
from wildfire_spoa.jobs import TRAIN_ORDER  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CPUS = (2, 16, 64, 256)
CAMPAIGN = {
    "scenarios": 5,
    "settings": TRAIN_ORDER,
    "seeds": 3,
    "game_steps": 20_000_000,
    "n_agents": 2,
    "states": 169,
    "episodes": 5000,
    "batch_size": 4096,
}
LINES: list[dict] = []


def emit(line: dict) -> None:
    print(json.dumps(line), flush=True)
    LINES.append(line)


def run_job(cwd: Path, preset: str, extra: list[str]) -> float:
    """Wall seconds of one main job in ``cwd``."""
    cmd = [
        sys.executable,
        "-m",
        "wildfire_spoa",
        "run",
        "scenario1",
        "--preset",
        preset,
        "--no-progress",
        "--runs",
        "runs",
        *extra,
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_USAGE_STATS_ENABLED": "0", "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{res.stderr[-3000:]}")
    return time.perf_counter() - t0


def train_cost(runs: Path) -> dict[str, float]:
    """Seconds per agent-step of each setting's run (its summary.json)."""
    out = {}
    for setting in CAMPAIGN["settings"]:
        s = json.loads((runs / "scenario1" / setting / seed_folder(0) / SUMMARY).read_text())
        out[setting] = 60 * float(s["train_minutes_this_session"]) / int(s["agent_steps"])
    return out


def episode_cost(runs: Path, episodes: int) -> dict[str, float]:
    """Seconds per Monte Carlo episode of each trained policy and of the greedy reference."""
    from agents.kernels.threads import limit_threads
    from evaluation.montecarlo.episodes import Unit, evaluate_unit
    from evaluation.montecarlo.policies import build_policy
    from wildfire import load_scenario

    limit_threads(1)
    out = {}
    for name in (*CAMPAIGN["settings"], "greedy"):
        cfg = load_scenario("scenario1", setting="mmdp" if name == "greedy" else name)
        spec = "greedy" if name == "greedy" else str(runs / "scenario1" / name / "seed0")
        pol = build_policy(spec, cfg)
        centers = cfg.initial_fire_centers()
        unit = Unit((len(centers) // 2,), 0, episodes, 0)
        t0 = time.perf_counter()
        evaluate_unit(pol, cfg, centers, unit, seed=0)
        out[name] = (time.perf_counter() - t0) / episodes
    return out


def report_seconds(runs: Path) -> float:
    """Wall seconds of the report over the local job's runs (into a fresh folder)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "evaluation.report.build", "--runs", str(runs), "--out", out],
            env=env,
            check=True,
            capture_output=True,
        )
        return time.perf_counter() - t0


def list_schedule(durations: list[float], cpus: int) -> float:
    """Makespan of tasks started in order, each on the CPU free first (greedy list scheduling)."""
    free = [0.0] * min(cpus, max(1, len(durations)))
    for d in durations:
        heapq.heappush(free, heapq.heappop(free) + d)
    return max(free) if durations else 0.0


def campaign_phases(
    train: dict[str, float], episode: dict[str, float], report_s: float
) -> list[list[list[float]]]:
    """The campaign's phases as the main job runs them, each a list of stages (one barrier after
    each), each stage a list of task durations in seconds."""
    from evaluation.montecarlo.episodes import plan_units

    c = CAMPAIGN
    agent_steps = c["game_steps"] * c["n_agents"]
    units = plan_units(c["states"], c["episodes"], c["batch_size"])

    def evaluation(cost: float) -> list[float]:
        return [u.size * cost for u in units]

    runs = [
        (sc, st, seed) for sc in range(c["scenarios"]) for seed in range(c["seeds"]) for st in c["settings"]
    ]
    training = [[agent_steps * train[st] for _sc, st, _seed in runs]]
    evaluations = [evaluation(episode[st]) for _sc, st, _seed in runs]
    report = [evaluation(episode["greedy"]) for _ in range(c["scenarios"])] + [[report_s]]
    mg_runs = [r for r in runs if r[1] == "mg"]
    best = [[agent_steps * train["mg"] for _ in mg_runs for _agent in range(c["n_agents"])]]
    br_evals = [
        evaluation(episode["mg"]) for _ in mg_runs for _agent in range(c["n_agents"]) for _side in range(2)
    ]
    return [training, evaluations, report, best, br_evals]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--preset", default="tiny", help="the main job's preset (tiny: a smoke test of the benchmark)"
    )
    ap.add_argument("--timesteps", type=int, help="agent-steps per training run (none: the preset's)")
    ap.add_argument("--block", help="hyperparameter block of the job's runs (none: the preset's)")
    ap.add_argument("--repeats", type=int, default=2, help="runs of the job per backend (the fastest counts)")
    ap.add_argument("--unit-episodes", type=int, default=256, help="episodes of the unit timed per policy")
    add_record_options(ap, "backend_overhead")
    args = ap.parse_args(argv)
    LINES.clear()
    if msg := int_error("--repeats", args.repeats, 1):
        ap.error(msg)
    extra = [] if args.timesteps is None else ["--timesteps", str(args.timesteps)]
    extra += [] if args.block is None else ["--block", args.block]
    with tempfile.TemporaryDirectory() as tmp:
        walls: dict[str, list[float]] = {"local": [], "ray": []}
        for r in range(args.repeats):
            for backend in ("local", "ray") if r % 2 == 0 else ("ray", "local"):
                cwd = Path(tmp) / f"{backend}{r}"
                cwd.mkdir()
                walls[backend].append(run_job(cwd, args.preset, [*extra, "--backend", backend]))
        t_local, t_ray = min(walls["local"]), min(walls["ray"])
        emit(
            {
                "what": f"main job scenario1 --preset {args.preset} {' '.join(extra)}, wall s (fastest of "
                f"{args.repeats})",
                "local": round(t_local, 2),
                "ray": round(t_ray, 2),
                "ratio_ray_over_local": round(t_ray / t_local, 3),
            }
        )
        local = Path(tmp) / "local0"
        train = train_cost(local / "runs")
        episode = episode_cost(local / "runs", args.unit_episodes)
        report_s = report_seconds(local / "runs")
    emit(
        {
            "what": "measured task costs",
            "train_s_per_agent_step": train,
            "eval_s_per_episode": episode,
            "report_s": round(report_s, 2),
        }
    )
    phases = campaign_phases(train, episode, report_s)
    n_tasks = sum(len(stage) for phase in phases for stage in phase)
    base = None
    for cpus in CPUS:
        per_phase = [sum(list_schedule(stage, cpus) for stage in phase) for phase in phases]
        hours = sum(per_phase) / 3600
        base = base or hours
        emit(
            {
                "what": "paper campaign, projected wall h",
                "cpus": cpus,
                "hours": round(hours, 2),
                "speedup_vs_2": round(base / hours, 2),
                "tasks": n_tasks,
                "phases_h": dict(
                    zip(
                        ("train", "evaluate", "report", "best_responses", "nashgap_eval"),
                        (round(p / 3600, 2) for p in per_phase),
                        strict=True,
                    )
                ),
            }
        )
    print("\n| CPUs | projected wall time (h) | speed-up vs 2 |\n|---:|---:|---:|")
    for line in LINES[2:]:
        print(f"| {line['cpus']} | {line['hours']} | {line['speedup_vs_2']} |")
    record_lines(args, LINES)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
