"""Convergence per wall-clock minute: the final healthy fraction over S0 reached after 10, 20 and
30 minutes of training, per lever (hyperparameter block and overrides) and side, against the
greedy firefighter measured in the same run; on the MG side also the Nash gap at the last mark.

Sides (``--settings``): ``mmdp`` (the shared learner), ``mg`` (separate learners on their own
rewards) and ``control`` (separate learners on the team reward: the scenario's w = 1 variant, whose
gap to the MMDP side is the price of learning apart). Each (variant, side) trains in its own
process on one core, ``--parallel`` at a time (2: as the main job trains two runs side by side on
2 cores); whenever its training clock (warm start included) passes a mark it writes a run folder
(model states, policy, game and config, so ``wildfire-spoa nashgap`` takes it), and once after a
warm start (snapshot ``clone``). Learning-rate schedules follow that clock, as in a run whose
length is the last mark. After all training, every snapshot is measured as
``benchmarks/train_quality.py`` does: final healthy fraction, sampled actions, ``--episodes`` per
fire of S0, se = std / sqrt(episodes x |S0|). With ``--nashgap-share`` the last snapshot of each
MG-side run gets its Nash gap (``evaluation.trust.nashgap``: candidates trained for that share of
each agent's training, ``--nashgap-episodes`` per fire), one per core. Usage::

    python benchmarks/convergence.py [--variants quick long authors-net warm warm-mg warm-mg-lr3e-4 ...]
        [--settings mmdp mg control] [--minutes 10 20 30] [--nashgap-share 0.1]

Prints one JSON line per (variant, side, snapshot) and the greedy line; appends them to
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
    "warm-mg": ("warm-mg", []),  # warm, with the MG side (and the control) cloned too
    # the levers of N separate networks, each on warm-mg: each network sees 1/N of the samples
    "warm-mg-authors-net": ("warm-mg", ["policy_kwargs.net_arch:[128, 128]"]),
    "warm-mg-lr3e-4": ("warm-mg", ["learning_rate:lin_3e-4"]),  # a larger step per sample
    "warm-mg-batch3200": ("warm-mg", ["batch_size:3200"]),  # as many minibatches as the shared net
    "warm-mg-epochs20": ("warm-mg", ["n_epochs:20"]),  # more passes over each agent's rollout
    "warm-mg-ent0.01": ("warm-mg", ["ent_coef:0.01"]),  # Table 2's entropy bonus
    "warm-mg-lockstep": ("warm-mg", []),  # the same maths as N SB3 learners one after the other
}
# variants trained by the lockstep learner (N SB3 models in turn); every other MG side by the team
LOCKSTEP = frozenset({"warm-mg-lockstep"})
SIDES = ("mmdp", "mg", "control")  # control: separate learners on the team reward (w = 1)


def side_game(scenario: str, side: str) -> tuple[str, str]:
    """The scenario and setting that train ``side``."""
    from wildfire.scenarios import altruism_variant

    if side == "control":
        return altruism_variant(scenario, 1.0), "mg"
    return scenario, side


def child(spec: dict) -> None:
    """Train one variant, exporting its joint policy at each mark of its training clock."""
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.hyperparams import resolve, validate
    from agents.hyperparams.warm_start import applies
    from agents.kernels.threads import limit_threads
    from agents.learners import make_trainer
    from agents.learners.warm_start import warm_start_run
    from agents.run_folder import CONFIG, GAME, TENSORBOARD, write_json
    from wildfire import load_scenario

    limit_threads(1)
    out, marks = Path(spec["out"]), sorted(spec["minutes"])
    cfg = load_scenario(spec["scenario"], setting=spec["setting"])
    hp = resolve(cfg.name, spec["setting"], spec["block"], spec["overrides"])
    hp["n_timesteps"] = 10**10  # stopped by the clock
    validate(hp)
    sharing = "shared" if spec["setting"] == "mmdp" else "separate"
    if sharing == "separate" and spec.get("lockstep"):
        from agents.learners.separate import SeparateTrainer

        trainer = SeparateTrainer(
            cfg, hp, algo="ppo", seed=spec["seed"], tensorboard_log=str(out / TENSORBOARD)
        )
    else:
        trainer = make_trainer(cfg, hp, sharing, "ppo", spec["seed"], "cpu", str(out / TENSORBOARD), 0)
    budget = 60 * marks[-1]
    t0 = time.time()

    def snapshot(name: str) -> None:
        """A run folder of the training so far (what ``wildfire-spoa nashgap`` reads)."""
        folder = out / name
        folder.mkdir(parents=True, exist_ok=True)
        trainer.save(folder)
        trainer.export(folder)
        write_json(folder / GAME, cfg.to_dict())
        conf = {"scenario": cfg.name, "setting": spec["setting"], "sharing": sharing, "algo": "ppo"}
        write_json(
            folder / CONFIG,
            {
                **conf,
                "seed": spec["seed"],
                "block": spec["block"],
                "hyperparams": {**hp, "n_timesteps": trainer.agent_steps},
            },
        )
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


def run_queue(commands: list[tuple[str, list[str]]], out: Path, parallel: int) -> None:
    """Run ``(name, argv)`` child processes, ``parallel`` at a time, each logging to ``out/<name>.log``."""
    queue, running = list(commands), []
    while queue or running:
        while queue and len(running) < parallel:
            name, argv = queue.pop(0)
            log = out / f"{name}.log"
            log.parent.mkdir(parents=True, exist_ok=True)
            fh = open(log, "w")  # noqa: SIM115 (the child's, closed with it)
            running.append((subprocess.Popen(argv, stdout=fh, stderr=subprocess.STDOUT), fh, log))
        time.sleep(5)
        for job in [j for j in running if j[0].poll() is not None]:
            job[1].close()
            if job[0].returncode != 0:
                raise SystemExit(f"a child failed (exit {job[0].returncode}); see {job[2]}")
            running.remove(job)


def nashgap_figures(folder: Path) -> dict:
    """The Nash gap of a snapshot as a line's fields: each agent's best deviation's gain with its
    CI and the share of its |V_i| (upper end), and NashConv with its CI."""
    from evaluation.trust.nashgap import result_file

    data = json.loads(result_file(folder).read_text())
    agents = [
        {
            "agent": a["agent"],
            "gain": round(a["gain"], 4),
            "ci": [round(a["ci_low"], 4), round(a["ci_high"], 4)],
            "ci_high_of_abs_v": round(a["ci_high"] / abs(a["v_before"]), 4) if a["v_before"] else None,
        }
        for a in data["agents"]
    ]
    nc = data["nashconv"]
    return {
        "nash_gap": agents,
        "nashconv": [round(nc["value"], 4), round(nc["ci_low"], 4), round(nc["ci_high"], 4)],
    }


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS)[:4], help=f"of {list(VARIANTS)}")
    ap.add_argument("--settings", nargs="+", default=["mmdp"], help=f"sides, of {list(SIDES)}")
    ap.add_argument("--minutes", type=float, nargs="+", default=[10, 20, 30])
    ap.add_argument("--scenario", default="scenario1")
    ap.add_argument("--episodes", type=int, default=100, help="episodes per fire of S0")
    ap.add_argument("--parallel", type=int, default=2, help="children run at once, one core each")
    ap.add_argument("--nashgap-share", type=float, default=0.0, help="0: no Nash gap")
    ap.add_argument("--nashgap-episodes", type=int, default=50, help="episodes per fire of each stream")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/benchmarks/convergence")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    add_record_options(ap, "convergence")
    return ap


def _training_commands(
    a: argparse.Namespace, jobs: list[tuple[str, str]], out: Path
) -> list[tuple[str, list[str]]]:
    """One child per (side, variant): its name and command line."""
    children = []
    for side, name in jobs:
        scenario, setting = side_game(a.scenario, side)
        block, overrides = VARIANTS[name]
        spec = {
            "out": str(out / side / name),
            "minutes": a.minutes,
            "scenario": scenario,
            "setting": setting,
            "block": block,
            "overrides": overrides,
            "seed": a.seed,
            "lockstep": name in LOCKSTEP,
        }
        children.append((f"{side}/{name}", [sys.executable, __file__, "--child", json.dumps(spec)]))
    return children


def _nashgap_commands(a: argparse.Namespace, jobs: list[tuple[str, str]], out: Path, last: str) -> list:
    """The Nash gap of each MG-side run's last snapshot: its name and command line."""
    return [
        (
            f"{side}/{name}/nashgap",
            [
                *(sys.executable, "-m", "wildfire_spoa", "nashgap", "--run", str(out / side / name / last)),
                *(
                    "--share",
                    str(a.nashgap_share),
                    "--episodes",
                    str(a.nashgap_episodes),
                    "--seed",
                    str(a.seed),
                ),
            ],
        )
        for side, name in jobs
        if side != "mmdp"
    ]


def _snapshot_lines(
    a: argparse.Namespace, side: str, name: str, out: Path, greedy: float, last: str
) -> list[dict]:
    """Every snapshot of one (side, variant) run measured, with its Nash gap at ``last``."""
    block, overrides = VARIANTS[name]
    base = out / side / name
    lines = []
    for snap_name in (["clone"] if (base / "clone").exists() else []) + [f"{m:g}min" for m in a.minutes]:
        folder = base / snap_name
        snap = json.loads((folder / "snapshot.json").read_text())
        line = {
            "variant": name,
            "block": block,
            "overrides": overrides,
            "setting": side,
            "learner": "shared" if side == "mmdp" else ("lockstep" if name in LOCKSTEP else "team"),
            "snapshot": snap_name,
            "minutes": round(snap["minutes"], 2),
            "agent_steps": snap["agent_steps"],
            **measure(folder, a.scenario, a.episodes, a.seed),
        }
        line["vs_greedy"] = round(line["healthy_fraction"] - greedy, 4)
        if a.nashgap_share and side != "mmdp" and snap_name == last:
            line.update(nashgap_figures(folder))
        print(json.dumps(line), flush=True)
        lines.append(line)
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    a = ap.parse_args(argv)
    if a.child:
        child(json.loads(a.child))
        return 0
    bad = [v for v in a.variants if v not in VARIANTS]
    if bad:
        ap.error(f"--variants {bad} are unknown: choose from {list(VARIANTS)}")
    bad = [s for s in a.settings if s not in SIDES]
    if bad:
        ap.error(f"--settings {bad} are unknown: choose from {list(SIDES)}")
    if not 0 <= a.nashgap_share <= 1:
        ap.error(f"--nashgap-share = {a.nashgap_share} is invalid: a number in [0, 1] (0: no Nash gap)")
    from agents.kernels.threads import limit_threads

    limit_threads(1)
    out = Path(a.out)
    jobs = [(side, name) for name in a.variants for side in a.settings]
    run_queue(_training_commands(a, jobs, out), out, a.parallel)
    last = f"{max(a.minutes):g}min"
    if a.nashgap_share:
        run_queue(_nashgap_commands(a, jobs, out, last), out, a.parallel)
    lines = [{"policy": "greedy", **measure("greedy", a.scenario, a.episodes, a.seed)}]
    print(json.dumps(lines[0]), flush=True)
    for side, name in jobs:
        lines += _snapshot_lines(a, side, name, out, lines[0]["healthy_fraction"], last)
    record_lines(a, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
