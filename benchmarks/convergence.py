"""Convergence per wall-clock minute: the final healthy fraction over S0 reached after 10, 20 and
30 minutes of training, per lever (hyperparameter block and overrides), against the greedy
firefighter measured in the same run.

Each variant trains one run (``--setting``, default the MMDP team) in its own process on one core,
``--parallel`` at a time (2: as the main job trains MG and MMDP side by side on 2 cores); its
joint policy is exported whenever its training clock (warm start included) passes a mark, and
once after a warm start (snapshot ``clone``). Learning-rate schedules follow that clock, as in a
run whose length is the last mark. After all training, every snapshot is measured as
``benchmarks/train_quality.py`` does: final healthy fraction, sampled actions, ``--episodes`` per
fire of S0, se = std / sqrt(episodes x |S0|). Usage::

    python benchmarks/convergence.py [--variants quick long authors-net warm] [--minutes 10 20 30]

Prints one JSON line per (variant, snapshot) and the greedy line; appends them to
``benchmarks/results.jsonl`` as one record (``--no-record``: not).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.results import add_record_options, record_lines  # noqa: E402

# lever -> (block of agents/hyperparams/ppo.yml, overrides); the first listed is the baseline
VARIANTS: dict[str, tuple[str, list[str]]] = {
    "quick": ("quick", []),  # the main job's block before this benchmark
    "long": ("long", []),  # + bfloat16 hidden products and target_kl 0.02
    "authors-net": ("long", ["policy_kwargs.net_arch:[128, 128]"]),  # long with the authors' MLP
    "warm": ("warm", []),  # long + behaviour cloning of the greedy firefighter + fine-tuning PPO
}


def child(spec: dict) -> None:
    """Train one variant, exporting its joint policy at each mark of its training clock."""
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.hyperparams import resolve, validate
    from agents.hyperparams.warm_start import applies
    from agents.kernels.threads import limit_threads
    from agents.learners import make_trainer
    from agents.learners.warm_start import warm_start_run
    from agents.run_folder import TENSORBOARD, write_json
    from wildfire import load_scenario

    limit_threads(1)
    out, marks = Path(spec["out"]), sorted(spec["minutes"])
    cfg = load_scenario(spec["scenario"], setting=spec["setting"])
    hp = resolve(cfg.name, spec["setting"], spec["block"], spec["overrides"])
    hp["n_timesteps"] = 10**10  # stopped by the clock
    validate(hp)
    sharing = "shared" if spec["setting"] == "mmdp" else "separate"
    trainer = make_trainer(cfg, hp, sharing, "ppo", spec["seed"], "cpu", str(out / TENSORBOARD), 0)
    budget = 60 * marks[-1]
    t0 = time.time()

    def snapshot(name: str) -> None:
        folder = out / name
        trainer.export(folder)
        write_json(
            folder / "snapshot.json", {"minutes": (time.time() - t0) / 60, "agent_steps": trainer.agent_steps}
        )

    if applies(hp.get("warm_start"), spec["setting"]):
        warm_start_run(trainer, hp, out, spec["seed"])
        snapshot("clone")
    for m in trainer.models:
        # schedules (lin_...) follow the clock: a run whose length is the last mark, as a preset's
        m._update_current_progress_remaining = lambda _n, _total, m=m: setattr(
            m, "_current_progress_remaining", max(0.0, 1.0 - (time.time() - t0) / budget)
        )

    class Marks(BaseCallback):
        def _on_step(self) -> bool:
            minutes = (time.time() - t0) / 60
            while marks and minutes >= marks[0]:
                snapshot(f"{marks.pop(0):g}min")
            return bool(marks)

    trainer.learn(hp["n_timesteps"], [Marks()])


def measure(policy: str | Path, scenario: str, episodes: int, seed: int) -> dict:
    """Healthy fraction of a baseline (by name) or of the policy exported in a folder
    (train_quality's protocol)."""
    from agents.inference.baselines import make_baseline
    from agents.inference.policy_format import load_policy
    from benchmarks.train_quality import healthy_fractions, mean_se
    from wildfire import load_scenario

    cfg = load_scenario(scenario, setting="mmdp")
    pol = make_baseline(policy, cfg) if isinstance(policy, str) else load_policy(policy)
    return mean_se(healthy_fractions(pol, cfg, episodes, seed))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), help=f"of {list(VARIANTS)}")
    ap.add_argument("--minutes", type=float, nargs="+", default=[10, 20, 30])
    ap.add_argument("--scenario", default="scenario1")
    ap.add_argument("--setting", default="mmdp", help="mmdp | mg")
    ap.add_argument("--episodes", type=int, default=100, help="episodes per fire of S0")
    ap.add_argument("--parallel", type=int, default=2, help="variants trained at once, one core each")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/benchmarks/convergence")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    add_record_options(ap, "convergence")
    a = ap.parse_args(argv)
    if a.child:
        child(json.loads(a.child))
        return 0
    bad = [v for v in a.variants if v not in VARIANTS]
    if bad:
        ap.error(f"--variants {bad} are unknown: choose from {list(VARIANTS)}")
    if a.setting not in ("mg", "mmdp"):
        ap.error(f"--setting = {a.setting!r} is invalid: 'mg' or 'mmdp'")
    from agents.kernels.threads import limit_threads

    limit_threads(1)
    out = Path(a.out)
    queue = list(a.variants)
    running: list[subprocess.Popen] = []
    while queue or running:
        while queue and len(running) < a.parallel:
            name = queue.pop(0)
            block, overrides = VARIANTS[name]
            spec = {
                "out": str(out / name),
                "minutes": a.minutes,
                "scenario": a.scenario,
                "setting": a.setting,
                "block": block,
                "overrides": overrides,
                "seed": a.seed,
            }
            out.mkdir(parents=True, exist_ok=True)
            log = open(out / f"{name}.log", "w")  # noqa: SIM115 (the child's, closed with it)
            running.append(
                subprocess.Popen(
                    [sys.executable, __file__, "--child", json.dumps(spec)],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
            )
        time.sleep(5)
        for p in [p for p in running if p.poll() is not None]:
            if p.returncode != 0:
                raise SystemExit(f"a variant's training failed (exit {p.returncode}); see {out}/*.log")
            running.remove(p)
    lines = [{"policy": "greedy", **measure("greedy", a.scenario, a.episodes, a.seed)}]
    print(json.dumps(lines[0]), flush=True)
    for name in a.variants:
        block, overrides = VARIANTS[name]
        names = (["clone"] if (out / name / "clone").exists() else []) + [f"{m:g}min" for m in a.minutes]
        for snap_name in names:
            folder = out / name / snap_name
            snap = json.loads((folder / "snapshot.json").read_text())
            line = {
                "variant": name,
                "block": block,
                "overrides": overrides,
                "setting": a.setting,
                "snapshot": snap_name,
                "minutes": round(snap["minutes"], 2),
                "agent_steps": snap["agent_steps"],
                **measure(folder, a.scenario, a.episodes, a.seed),
            }
            line["vs_greedy"] = round(line["healthy_fraction"] - lines[0]["healthy_fraction"], 4)
            print(json.dumps(line), flush=True)
            lines.append(line)
    record_lines(a, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
