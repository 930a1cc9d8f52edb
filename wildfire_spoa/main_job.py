"""``wildfire-spoa run``, the main job: its flags, then one phase sequence (``main_job``) from a
plan to the report: training side by side, the Monte Carlo evaluations, the Nash gap of the MG
runs, the report and its summary. ``reproduce`` runs it per experiment."""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import TypeVar

from agents.help_format import DefaultsHelpFormatter
from evaluation.report.figure_names import SPOA_CSV, TABLE3_CSV
from wildfire.checks import seed_arg
from wildfire.files import check_writable, first_missing

from .backends import add_backend_args, make_backend
from .backends.base import Backend
from .console import guarded, say, timed
from .jobs import TRAIN_ORDER, JobError, job_lock
from .phases import run_evaluations, run_nashgap, run_report, run_training
from .planning import JobPlan, plan_job
from .settings import DEFAULT_EVAL_WORKERS, PAIRINGS, resolve_settings

R = TypeVar("R")

DESCRIPTION = """``wildfire-spoa run scenario1`` trains MG agents (separate learners) and MMDP agents
(one shared learner) side by side on the two cores, evaluates both by Monte Carlo from every
initial fire, and writes the report (Table 3, sPoA heatmaps, learning curves, behaviour metrics
at the states of highest and lowest sPoA) under ``runs/``. Run again, it resumes what was
interrupted and skips what is done; ``--force`` starts over."""

RAY_EPILOG = (
    "Many machines (--backend ray): start a cluster with `ray start --head --port 6379 --num-cpus N` on one "
    "machine and `ray start --address HEAD:6379 --num-cpus N` on each other one (the project installed on each, "
    "the same versions); then `wildfire-spoa run ... --backend ray --address HEAD:6379` from any of them. --runs "
    "(for a relative one, the folder the job is started from too) must be one filesystem that every node mounts at "
    "the same path: the job checks and refuses otherwise. --jobs and --eval-workers are for the local backend; on "
    "Ray each task declares --task-cpus CPUs. `ray stop` on each machine stops the cluster."
)


def add_run_parser(sub, presets: dict[str, dict]) -> argparse.ArgumentParser:
    """The ``run`` subcommand and its flags, on ``sub`` (an ``add_subparsers`` result)."""
    run = sub.add_parser(
        "run",
        help="train, evaluate and report one or more scenarios (the main job)",
        description=DESCRIPTION,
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
    _budget_flags(run.add_argument_group("what to train and evaluate (each: none = the preset's)"))
    _nashgap_flags(run.add_argument_group("the Nash gap of the MG runs (each: none = the preset's)"))
    _machine_flags(run.add_argument_group("folders, cores and output"))
    add_backend_args(run, " (see below)")
    return run


def _budget_flags(g: argparse._ArgumentGroup) -> None:
    """Training and evaluation budgets, settings, seeds and hyperparameters."""
    g.add_argument("--timesteps", type=int, help="agent-steps of training per run")
    g.add_argument("--episodes", type=int, help="Monte Carlo episodes per initial fire")
    g.add_argument("--seeds", type=int, nargs="+", help="training seeds per setting")
    g.add_argument(
        "--mmdp-seeds",
        type=int,
        nargs="+",
        help="training seeds of the MMDP side, when it needs fewer than the MG side (none: --seeds)",
    )
    g.add_argument(
        "--settings",
        nargs="+",
        choices=TRAIN_ORDER,
        default=list(TRAIN_ORDER),
        help="settings to train and evaluate (mg alone: a scenario <base>-w<w> borrows the MMDP "
        "run of <base>, whose reward does not read w)",
    )
    g.add_argument(
        "--control",
        action=argparse.BooleanOptionalAction,
        help="train and evaluate each scenario's w = 1 control beside its MG side, and split sPoA into "
        "the price of self-interest and of learning apart (long and paper do)",
    )
    g.add_argument("--behaviour-episodes", type=int, help="episodes for the behaviour metrics")
    g.add_argument("--save-freq", type=int, help="checkpoint interval in agent-steps")
    g.add_argument(
        "--pairing",
        choices=PAIRINGS,
        help="single: sPoA from the lowest seed's MG and MMDP runs (the paper's one pair); pooled: the "
        "per-state worst MG and best MMDP over seeds",
    )
    g.add_argument("--block", help="hyperparameter block of agents/hyperparams/ppo.yml")
    g.add_argument(
        "-params",
        "--hyperparams",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="hyperparameter overrides passed to every training run (as agents.train -params)",
    )


def _nashgap_flags(g: argparse._ArgumentGroup) -> None:
    """The Nash gap's budget, settings and episodes."""
    g.add_argument(
        "--nashgap-share",
        type=float,
        help="best responses trained for this share of each agent's own training (0: no Nash gap)",
    )
    g.add_argument(
        "--nashgap-params",
        nargs="+",
        metavar="KEY:VALUE",
        help="overrides of the best responses' settings (agents/hyperparams/best_response.yml)",
    )
    g.add_argument("--nashgap-episodes", type=int, help="Monte Carlo episodes per fire of its evaluations")


def _machine_flags(g: argparse._ArgumentGroup) -> None:
    """Where the job writes, how many cores it uses, and what it prints."""
    g.add_argument("--runs", default="runs", help="folder for runs, evaluations and the report")
    g.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="training runs side by side, one per core (1 on a one-core machine)",
    )
    g.add_argument(
        "--eval-workers",
        type=int,
        default=DEFAULT_EVAL_WORKERS,
        help="processes per Monte Carlo evaluation, one per core (1 on a one-core machine)",
    )
    g.add_argument("--eval-seed", type=seed_arg, default=0, help="seed of the Monte Carlo evaluation")
    g.add_argument("--force", action="store_true", help="train and evaluate again, replacing earlier results")
    g.add_argument("--no-progress", action="store_true", help="no progress bars (log lines instead)")


def run_parser(presets: dict[str, dict]) -> argparse.ArgumentParser:
    """A parser of ``wildfire-spoa run``'s flags alone (``reproduce`` reads each experiment's with it)."""
    ap = argparse.ArgumentParser(prog="wildfire-spoa", formatter_class=DefaultsHelpFormatter)
    add_run_parser(ap.add_subparsers(dest="command", required=True), presets)
    return ap


def summarise(report: Path, scenarios: list[str]) -> None:
    """ePoA, max dPoA, critical states, whether the report can be trusted, and where everything is."""
    import pandas as pd

    from evaluation.report.figure_names import FIG4_STEM, SPOA_HEATMAP, TRUST_HEATMAP
    from evaluation.trust.summary import beaten_warning

    t3 = pd.read_csv(report / TABLE3_CSV)
    for sc in scenarios:
        row = t3[t3.scenario == sc]
        if row.empty:
            continue
        r = row.iloc[0]
        spoa = pd.read_csv(report / sc / SPOA_CSV)
        crit = spoa[spoa.critical.astype(bool)]
        cs = ", ".join(f"({x}, {y})" for x, y in zip(crit.x, crit.y, strict=True)) or "none"
        hi = spoa.loc[spoa.spoa.idxmax()]
        say(
            f"{sc}: ePoA {r.epoa:.3f} [{r.epoa_ci_low:.3f}, {r.epoa_ci_high:.3f}] "
            f"(ratio of means {r.epoa_ratio_of_means:.3f}); dPoA mean {r.dpoa_mean:.3f}, std {r.dpoa_std:.3f}, "
            f"max {r.dpoa_max:.3f}"
        )
        say(f"  highest sPoA {hi.spoa:.3f} at fire ({hi.x}, {hi.y}); critical states (FDR 5%): {cs}")
        n_beaten = r.get("n_beaten", float("nan"))
        if pd.notna(n_beaten):
            by = r.get("beaten_by", "")
            by = "" if pd.isna(by) else str(by)
            say(
                f"  MMDP team beaten by a cooperative reference at {int(n_beaten)} of {r.n_states} states"
                + (f" ({by})" if by else "")
            )
            warning = beaten_warning(int(n_beaten), int(r.n_states))
            if warning is not None:
                say(f"  WARNING: {warning[0]}: {warning[1]} (optimality.csv)")
        if pd.notna(r.get("nashconv", float("nan"))):
            found = (
                f"largest gain by agent {r.nash_gap_max_agent}"
                if r.nashconv > 0
                else "no learned deviation gains: a lower bound on the gap, no proof of an equilibrium"
            )
            say(f"  Nash gap: NashConv {r.nashconv:.3f} (CI high {r.nashconv_ci_high:.3f}), {found}")
        say(
            f"  heatmaps: {report / sc} ({SPOA_HEATMAP}, {TRUST_HEATMAP}); learning curves: "
            f"{report / sc / FIG4_STEM}.png"
        )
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
            job = plan_job(args, p)
            backend = make_backend(args, parallel=args.jobs)
        except JobError as e:
            if made is not None:  # made by this job, which holds its lock: no other job is in it
                shutil.rmtree(made, ignore_errors=True)
            print(f"error: {e}", file=sys.stderr)
            return 2
        limit_threads(1)  # after the checks, which are quick without torch
        try:
            return _run(args, job, backend)
        finally:
            backend.close()


def main_job(job: JobPlan, backend: Backend, report: Callable[[], R]) -> R:
    """The main job's one phase sequence on ``backend``: the training runs side by side, every
    run's Monte Carlo evaluation, the Nash gap of each MG run, then ``report``; what is done is
    skipped, what was cut resumes. ``wildfire-spoa run`` reports on its runs folder; ``reproduce``
    calls it per experiment (or point of one) once its training pool has the runs, and collects
    results/ as its report."""
    with timed("training"):
        run_training(job.train, backend, job.force, job.progress)
    if job.force:
        for e in job.evals:  # training --force removed the old evaluations with the run folders
            assert e.state() == "new" or not e.folder.exists()
    with timed("evaluation"):
        run_evaluations(job.evals, job.workers, job.progress, backend)
    if gaps := job.gaps():
        with timed("Nash gap"):
            for gap in gaps:
                run_nashgap(gap, job.settings.nashgap_episodes, job.workers, job.eval_seed, backend)
    with timed("report"):
        return report()


def _run(args: argparse.Namespace, job: JobPlan, backend: Backend) -> int:
    """``wildfire-spoa run`` after its checks: the shared-folder check, then ``main_job`` with the
    report over the runs folder and its summary."""
    try:
        backend.check_shared(Path(args.runs))
    except JobError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    runs, p = Path(args.runs), job.settings
    say(
        f"preset {p.preset}: {p.length()} per run, {p.episodes} episodes per fire, seeds {list(p.seeds)}"
        + (f" (MMDP {list(p.mmdp_seeds)})" if p.mmdp_seeds != p.seeds else "")
        + " "
        f"({p.pairing} pairing); outputs under {runs}/"
    )
    t0 = time.time()

    from evaluation.report.build import NothingToReport

    def report() -> None:
        say("writing the report (first evaluating the greedy reference, if missing)")
        try:
            out = run_report(
                runs,
                backend,
                args.eval_workers,
                single=p.pairing == "single",
                behaviour_episodes=p.behaviour_episodes,
                seed=args.eval_seed,
                references=True,
            )
        except NothingToReport as e:  # one setting alone (--settings mmdp) has no pair to report yet
            say(f"trained and evaluated; no report yet: {e}")
        else:
            summarise(out, list(dict.fromkeys(j.scenario for j in job.train)))

    def work() -> int:
        main_job(job, backend, report)
        say(f"done in {(time.time() - t0) / 60:.1f} min")
        return 0

    return guarded(work)
