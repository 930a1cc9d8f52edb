"""``wildfire-spoa``: the main job, from a scenario name to an sPoA report, and the toolkit's commands.

``wildfire-spoa run scenario1`` trains MG agents (separate learners) and MMDP agents (one shared
learner) side by side on the two cores, evaluates both by Monte Carlo from every initial fire,
and writes the report (Table 3, sPoA heatmaps, learning curves, behaviour metrics at the states
of highest and lowest sPoA) under ``runs/``. Run again, it resumes what was interrupted and
skips what is done; ``--force`` starts over.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from contextlib import ExitStack
from importlib import resources
from pathlib import Path

import yaml

# One thread per process for torch, OpenMP and BLAS (set before numpy and torch load): these
# networks are small and the job already runs one process per core; two threads per process are
# many times slower on two cores.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from agents.help_format import DefaultsHelpFormatter  # noqa: E402
from wildfire.checks import MAX_TIMESTEPS, check_episodes, check_int  # noqa: E402
from wildfire.files import check_writable, first_missing  # noqa: E402

from .backends import add_backend_args, check_backend_args, make_backend  # noqa: E402
from .jobs import TRAIN_ORDER, EvalJob, JobError, TrainJob, job_lock  # noqa: E402
from .phases import guarded, run_evaluations, run_nashgaps, run_report, run_training, say  # noqa: E402

SUBCOMMANDS = {
    "train": ("agents.train", "train learners (python -m agents.train)"),
    "evaluate": ("evaluation.evaluate", "Monte Carlo evaluation of a policy (python -m evaluation.evaluate)"),
    "spoa": ("evaluation.spoa", "sPoA/ePoA/dPoA of an MG and an MMDP evaluation (python -m evaluation.spoa)"),
    "report": ("evaluation.report", "the report over a runs/ folder (python -m evaluation.report)"),
    "nashgap": ("evaluation.nashgap", "Nash gap of an MG run, best responses (python -m evaluation.nashgap)"),
    "states": ("evaluation.states", "sPoA at states sampled mid-fire (python -m evaluation.states)"),
    "timeline": (
        "evaluation.timeline",
        "sPoA along one episode: timeline.png and .gif (python -m evaluation.timeline)",
    ),
    "predictor": (
        "evaluation.predictor",
        "learned sPoA predictor: fit | predict (python -m evaluation.predictor)",
    ),
    "explore": ("evaluation.explorer", "the report's explorer.html page (python -m evaluation.explorer)"),
    "curves": (
        "evaluation.learning_curves",
        "Fig. 4 learning curves from TensorBoard logs (python -m evaluation.learning_curves)",
    ),
}


RAY_EPILOG = (
    "Many machines (--backend ray): start a cluster with `ray start --head --port 6379 --num-cpus N` on one "
    "machine and `ray start --address HEAD:6379 --num-cpus N` on each other one (the project installed on each, "
    "the same versions); then `wildfire-spoa run ... --backend ray --address HEAD:6379` from any of them. --runs "
    "(for a relative one, the folder the job is started from too) must be one filesystem that every node mounts at "
    "the same path: the job checks and refuses otherwise. --jobs and --eval-workers are for the local backend; on "
    "Ray each task declares --task-cpus CPUs. `ray stop` on each machine stops the cluster."
)


def load_presets() -> dict[str, dict]:
    """The presets of ``presets.yaml``."""
    text = (resources.files("wildfire_spoa") / "presets.yaml").read_text(encoding="utf-8")
    return yaml.safe_load(text)


PAIRINGS = ("single", "pooled")
DEFAULT_EVAL_WORKERS = 2  # one per core of a 2-core machine


def agent_steps(p: dict, n_agents: int) -> int:
    """A run's training length in agent-steps: ``timesteps`` as given, or the preset's
    ``game_steps`` (RLlib's and so the paper's count: environment steps) times the agents."""
    return int(p["game_steps"]) * n_agents if "game_steps" in p else int(p["timesteps"])


def build_parser(presets: dict[str, dict]) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="wildfire-spoa",
        description=__doc__.split("\n\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help="train, evaluate and report one or more scenarios (the main job)",
        description=__doc__.split("\n\n")[1],
        epilog=RAY_EPILOG,
        formatter_class=DefaultsHelpFormatter,
    )
    run.add_argument(
        "scenarios",
        nargs="+",
        metavar="SCENARIO",
        help="scenario names (wildfire-spoa scenarios) or .yaml files",
    )
    run.add_argument(
        "--preset",
        default="quick",
        choices=sorted(presets),
        help="; ".join(f"{k}: {v['description']}" for k, v in presets.items()),
    )
    run.add_argument("--timesteps", type=int, help="agent-steps of training per run (none: the preset's)")
    run.add_argument(
        "--episodes", type=int, help="Monte Carlo episodes per initial fire (none: the preset's)"
    )
    run.add_argument("--seeds", type=int, nargs="+", help="training seeds per setting (none: the preset's)")
    run.add_argument("--settings", nargs="+", choices=TRAIN_ORDER, default=list(TRAIN_ORDER),
                     help="settings to train and evaluate (mg alone: a scenario <base>-w<w> borrows the MMDP "
                          "run of <base>, whose reward does not read w)")  # fmt: skip
    run.add_argument(
        "--behaviour-episodes", type=int, help="episodes for the behaviour metrics (none: the preset's)"
    )
    run.add_argument("--save-freq", type=int, help="checkpoint interval in agent-steps (none: the preset's)")
    run.add_argument(
        "--nashgap-timesteps",
        type=int,
        help="agent-steps of each best response of the MG runs' Nash gap (0: none; none: the preset's)",
    )
    run.add_argument(
        "--nashgap-episodes",
        type=int,
        help="Monte Carlo episodes per fire of the Nash gap's evaluations (none: the preset's)",
    )
    run.add_argument("--pairing", choices=PAIRINGS,
                     help="single: sPoA from the lowest seed's MG and MMDP runs (the paper's one pair); pooled: the "
                          "per-state worst MG and best MMDP over seeds (none: the preset's)")  # fmt: skip
    run.add_argument(
        "--block", help="hyperparameter block of agents/hyperparams/ppo.yml (none: the preset's)"
    )
    run.add_argument(
        "-params",
        "--hyperparams",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="hyperparameter overrides passed to every training run (as agents.train -params)",
    )
    run.add_argument("--runs", default="runs", help="folder for runs, evaluations and the report")
    run.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="training runs side by side, one per core (1 on a one-core machine)",
    )
    run.add_argument("--eval-workers", type=int, default=DEFAULT_EVAL_WORKERS,
                     help="processes per Monte Carlo evaluation, one per core (1 on a one-core machine)")  # fmt: skip
    run.add_argument("--eval-seed", type=int, default=0, help="seed of the Monte Carlo evaluation")
    run.add_argument(
        "--force", action="store_true", help="train and evaluate again, replacing earlier results"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bars (log lines instead)")
    add_backend_args(run, " (see below)")
    from .reproduce import add_parser as add_reproduce

    add_reproduce(sub, presets)
    sub.add_parser("scenarios", help="list the shipped scenarios")
    for name, (_, helptext) in SUBCOMMANDS.items():
        sub.add_parser(name, help=helptext, add_help=False)
    return ap


# ---- checks before any work ---------------------------------------------------------------
def resolve_settings(args: argparse.Namespace, presets: dict[str, dict]) -> dict:
    """The preset with the flags applied, validated."""
    p = dict(presets[args.preset])
    for key in ("timesteps", "episodes", "seeds", "behaviour_episodes", "save_freq", "block", "pairing",
                "nashgap_timesteps", "nashgap_episodes"):  # fmt: skip
        v = getattr(args, key)
        if v is not None:
            p[key] = v
    if args.timesteps is not None:
        p.pop("game_steps", None)  # --timesteps counts agent-steps and wins over the preset's unit
    for key in ("timesteps", "game_steps"):
        if key in p:
            check_int(f"--{key.replace('_', '-')}", p[key], 1, MAX_TIMESTEPS, error=JobError)
    if "save_freq" in p:
        check_int("--save-freq", p["save_freq"], 1, error=JobError)
    check_episodes("--episodes", p["episodes"], error=JobError)
    p.setdefault("nashgap_timesteps", 0)
    p.setdefault("nashgap_episodes", 2)
    check_int(
        "--nashgap-timesteps", p["nashgap_timesteps"], 0, MAX_TIMESTEPS, why="0: no Nash gap", error=JobError
    )
    check_episodes("--nashgap-episodes", p["nashgap_episodes"], error=JobError)
    check_int("--behaviour-episodes", p["behaviour_episodes"], 0, error=JobError)
    if any(s < 0 for s in p["seeds"]) or len(set(p["seeds"])) != len(p["seeds"]):
        raise JobError(f"--seeds = {p['seeds']} is invalid: distinct integers >= 0")
    for key in ("jobs", "eval_workers"):
        check_int(f"--{key.replace('_', '-')}", getattr(args, key), 1, error=JobError)
    from agents.hyperparams import block_names

    p["block"] = setting_blocks(p["block"])
    for setting, block in p["block"].items():
        if block not in block_names():
            which = "" if len(set(p["block"].values())) == 1 else f" (the {setting} runs')"
            raise JobError(f"--block = {block!r}{which} is invalid: one of {block_names()}")
    check_backend_args(args)
    p["overrides"] = list(args.hyperparams)
    return p


def setting_blocks(block: str | dict) -> dict[str, str]:
    """The preset's ``block`` per setting: one name for both, or a mapping ``{mg: ..., mmdp: ...}``."""
    if isinstance(block, str):
        return {s: block for s in TRAIN_ORDER}
    if not isinstance(block, dict) or sorted(block) != sorted(TRAIN_ORDER):
        raise JobError(
            f"block = {block!r} is invalid: a block name, or one per setting {{mg: ..., mmdp: ...}}"
        )
    return {s: str(block[s]) for s in TRAIN_ORDER}


def plan_jobs(args: argparse.Namespace, p: dict) -> tuple[list[TrainJob], list[EvalJob]]:
    """Every training and evaluation job, checked against what is on disk and, for the runs still
    to train, by ``agents.train``'s own checks (and its learners built once), before any work."""
    from wildfire import ConfigError
    from wildfire.scenario_identity import resolve_scenario

    runs = Path(args.runs)
    train, evals, names = [], [], {}
    for sc in args.scenarios:
        try:
            cfg = resolve_scenario(sc)
        except ConfigError as e:
            raise JobError(str(e)) from None
        if cfg.name in names:
            raise JobError(
                f"scenario {sc!r} is given twice (as {names[cfg.name]!r} too): name each scenario once"
            )
        names[cfg.name] = sc
        for seed in p["seeds"]:
            for setting in (s for s in TRAIN_ORDER if s in args.settings):
                tj = TrainJob(cfg.name, setting, seed, runs, agent_steps(p, cfg.n_agents), p["block"][setting], int(p["save_freq"]),
                              list(p.get("train_args", [])), p["overrides"], source=str(sc), game=cfg.to_dict())  # fmt: skip
                train.append(tj)
                evals.append(EvalJob(tj, int(p["episodes"]), args.eval_seed))
    states = {id(j): ("force" if args.force else j.state()) for j in train}  # raises for folders in the way
    for j in train:
        if states[id(j)] != "done":
            check_train_job(j, states[id(j)])
    if not args.force:
        for e in evals:
            if states[id(e.train)] == "done":
                e.state()
    return train, evals


def check_train_job(job: TrainJob, state: str) -> None:
    """``agents.train``'s checks of the job's command, and its learners built (not trained), so a
    bad block or override fails here rather than in a child process after other work began."""
    from agents import train as agents_train

    args = agents_train.build_parser().parse_args(job.command(state))
    try:
        plan = agents_train.plan(args)
        agents_train.build_trainer(args, plan)
    except (agents_train.CLIError, ValueError) as e:
        raise JobError(f"training {job.label}: {e}") from None


def summarise(report: Path, scenarios: list[str]) -> None:
    """ePoA, max dPoA, critical states, whether the report can be trusted, and where everything is."""
    import pandas as pd

    from evaluation.figure_names import FIG4_STEM, SPOA_HEATMAP, TRUST_HEATMAP
    from evaluation.trust import beaten_warning

    t3 = pd.read_csv(report / "table3.csv")
    for sc in scenarios:
        row = t3[t3.scenario == sc]
        if row.empty:
            continue
        r = row.iloc[0]
        spoa = pd.read_csv(report / sc / "spoa.csv")
        crit = spoa[spoa.critical.astype(bool)]
        cs = ", ".join(f"({x}, {y})" for x, y in zip(crit.x, crit.y, strict=True)) or "none"
        hi = spoa.loc[spoa.spoa.idxmax()]
        say(f"{sc}: ePoA {r.epoa:.3f} [{r.epoa_ci_low:.3f}, {r.epoa_ci_high:.3f}] "
            f"(ratio of means {r.epoa_ratio_of_means:.3f}); dPoA mean {r.dpoa_mean:.3f}, std {r.dpoa_std:.3f}, "
            f"max {r.dpoa_max:.3f}")  # fmt: skip
        say(f"  highest sPoA {hi.spoa:.3f} at fire ({hi.x}, {hi.y}); critical states (FDR 5%): {cs}")
        n_beaten = r.get("n_beaten", float("nan"))
        if pd.notna(n_beaten):
            by = r.get("beaten_by", "")
            by = "" if pd.isna(by) else str(by)
            say(f"  MMDP team beaten by a cooperative reference at {int(n_beaten)} of {r.n_states} states"
                + (f" ({by})" if by else ""))  # fmt: skip
            warning = beaten_warning(int(n_beaten), int(r.n_states))
            if warning is not None:
                say(f"  WARNING: {warning[0]}: {warning[1]} (optimality.csv)")
        if pd.notna(r.get("nashconv", float("nan"))):
            say(f"  Nash gap: NashConv {r.nashconv:.3f} (CI high {r.nashconv_ci_high:.3f}), "
                f"largest gain by agent {r.nash_gap_max_agent}")  # fmt: skip
        say(f"  heatmaps: {report / sc} ({SPOA_HEATMAP}, {TRUST_HEATMAP}); learning curves: "
            f"{report / sc / FIG4_STEM}.png")  # fmt: skip
    say(f"report: {report / 'report.md'} (Table 3: table3.csv, .md, .tex)")


def cmd_run(args: argparse.Namespace, presets: dict[str, dict]) -> int:
    """The main job, holding its runs folder (``job_lock``) from its plan to its end."""
    from agents.kernels.threads import limit_threads

    with ExitStack() as held:
        made = first_missing(args.runs)  # what a refusal below removes again: it must leave nothing
        try:
            p = resolve_settings(args, presets)
            try:
                check_writable(args.runs, "--runs")
            except ValueError as e:
                raise JobError(str(e)) from None
            held.enter_context(job_lock(Path(args.runs)))
            train, evals = plan_jobs(args, p)
            backend = make_backend(args, parallel=args.jobs)
        except JobError as e:
            if made is not None:  # made by this job, which holds its lock: no other job is in it
                shutil.rmtree(made, ignore_errors=True)
            print(f"error: {e}", file=sys.stderr)
            return 2
        limit_threads(1)  # after the checks, which are quick without torch
        try:
            return _run_phases(args, p, train, evals, backend)
        finally:
            backend.close()


def _run_phases(
    args: argparse.Namespace, p: dict, train: list[TrainJob], evals: list[EvalJob], backend
) -> int:
    """Training, evaluation and the report on ``backend`` (after the shared-folder check)."""
    try:
        backend.check_shared(Path(args.runs))
    except JobError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    runs = Path(args.runs)
    progress = not args.no_progress
    length = (f"{p['game_steps']} game-steps (x agents = agent-steps)" if "game_steps" in p
              else f"{p['timesteps']} agent-steps")  # fmt: skip
    say(f"preset {args.preset}: {length} per run, {p['episodes']} episodes per fire, seeds {p['seeds']} "
        f"({p['pairing']} pairing); outputs under {runs}/")  # fmt: skip
    t0 = time.time()

    def work() -> int:
        run_training(train, backend, args.force, progress)
        if args.force:
            for e in evals:  # training --force removed the old evaluations with the run folders
                assert e.state() == "new" or not e.folder.exists()
        run_evaluations(evals, args.eval_workers, progress, backend)
        if int(p["nashgap_timesteps"]):
            run_nashgaps(train, int(p["nashgap_timesteps"]), int(p["nashgap_episodes"]), args.eval_workers,
                         args.eval_seed, backend)  # fmt: skip
        say("writing the report (first evaluating the greedy reference, if missing)")
        report = run_report(runs, backend, args.eval_workers, single=p["pairing"] == "single",
                            behaviour_episodes=int(p["behaviour_episodes"]), seed=args.eval_seed, references=True)  # fmt: skip
        summarise(report, list(dict.fromkeys(j.scenario for j in train)))
        say(f"done in {(time.time() - t0) / 60:.1f} min")
        return 0

    return guarded(work)


def main(argv: list[str] | None = None) -> int:
    """Console entry point of ``wildfire-spoa``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    presets = load_presets()
    if argv and argv[0] in SUBCOMMANDS:
        import importlib

        module = importlib.import_module(SUBCOMMANDS[argv[0]][0])
        return int(module.main(argv[1:]) or 0)
    args = build_parser(presets).parse_args(argv)
    if args.command == "scenarios":
        from wildfire import scenario_names

        print("\n".join(scenario_names()))
        return 0
    if args.command == "reproduce":
        from .reproduce import cmd_reproduce

        return cmd_reproduce(args, presets)
    return cmd_run(args, presets)


if __name__ == "__main__":
    raise SystemExit(main())
