"""The main job's long phases: training runs side by side (with progress bars, and no orphan left
when the job dies), then the Monte Carlo evaluation of each trained run, then the report; each
handed to a backend (``backends``: this machine's cores, or a Ray cluster)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import closing
from pathlib import Path
from typing import TYPE_CHECKING

from evaluation.scheduling import Work

from .backends.base import Backend
from .console import say
from .jobs import EvalJob, GapJob, JobError, TrainJob

if TYPE_CHECKING:
    from evaluation.report.build import NothingToReport


# ---- training, side by side ---------------------------------------------------------------
def run_training(jobs: list[TrainJob], backend: Backend, force: bool, progress: bool) -> None:
    """Run the training jobs that are not done on ``backend``, with progress bars."""
    for _ in training_stream(jobs, backend, force, progress):
        pass


def training_stream(
    jobs: list[TrainJob], backend: Backend, force: bool, progress: bool
) -> Iterator[TrainJob]:
    """The training jobs that are not done, run on ``backend`` with progress bars; each yielded as
    it finishes. Runs already started go on while the caller works between two yields; closing
    the stream stops them (a rerun resumes them). Without bars, a log line a minute gives each
    run that has moved since the stream began: a queued run's checkpoint from an earlier job is
    not shown as if it were training."""
    from tqdm import tqdm

    todo = []
    for j in jobs:
        st = "force" if force else j.state()
        if st == "done":
            say(f"training {j.label}: done, skipped ({j.folder})")
        else:
            todo.append((j, st))
    if not todo:
        return
    bars: dict[int, tqdm] = {}
    running = {id(j): j for j, _ in todo}
    at_start = {id(j): j.progress() for j, _ in todo}  # a run's progress only grows once it trains
    last_log = time.time()

    def poll() -> None:
        nonlocal last_log
        for j in running.values():
            if progress and id(j) not in bars and j.folder.exists():
                bars[id(j)] = tqdm(
                    total=j.timesteps,
                    desc=f"train {j.label}",
                    unit="step",
                    unit_scale=True,
                    position=len(bars),
                    leave=True,
                    dynamic_ncols=True,
                )
            if id(j) in bars:
                done, total = j.progress()
                bars[id(j)].total = total
                bars[id(j)].n = min(done, total)
                bars[id(j)].refresh()
        if not progress and time.time() - last_log > 60:
            last_log = time.time()
            for j in running.values():
                d, t = j.progress()
                if (d, t) != at_start[id(j)]:
                    say(f"  {j.label}: {d}/{t} agent-steps")

    try:
        with closing(backend.train(todo, poll)) as finished:
            for j in finished:
                poll()
                running.pop(id(j), None)
                say(f"training {j.label}: finished")
                yield j
    finally:
        for b in bars.values():
            b.close()


def run_evaluations(
    jobs: list[EvalJob], workers: int, progress: bool, backend: Backend | None = None
) -> None:
    """Monte Carlo evaluation of every trained run (resumes a partial one); its units on
    ``backend`` (none: ``workers`` local processes)."""
    from tqdm import tqdm

    from evaluation.montecarlo.policies import build_policy, check_policy_spec
    from evaluation.montecarlo.store import run_evaluation

    units = workers if backend is None else backend.unit_runner(workers)
    for e in jobs:
        if e.state() == "done":
            say(f"evaluation {e.train.label}: done, skipped ({e.folder})")
            continue
        spec = str(e.train.folder)
        cfg, info = check_policy_spec(spec, None, e.train.scenario)
        say(
            f"evaluating {e.train.label}: {e.episodes} episodes x {len(cfg.initial_fire_centers())} fires -> {e.folder}"
        )
        bar = tqdm(desc=f"eval {e.train.label}", unit="unit", disable=not progress, dynamic_ncols=True)

        def tick(i: int, n: int, bar=bar) -> None:
            bar.total = n
            bar.n = i
            bar.refresh()

        try:
            run_evaluation(
                build_policy(spec, cfg),
                cfg,
                e.folder,
                e.episodes,
                seed=e.seed,
                policy_info=info,
                progress=tick,
                workers=units,
            )
        finally:
            bar.close()


def run_nashgap(gap: GapJob, episodes: int, workers: int, seed: int, backend: Backend) -> None:
    """The Nash gap of one MG run (``evaluation.trust.nashgap``: candidate best responses per agent
    for ``gap.share`` of its training, ``episodes`` per fire) into ``<run>/nashgap``, where the
    report reads it; a finished one is skipped, a partial one resumes."""
    from evaluation.trust import nashgap

    j = gap.train
    out = nashgap.default_out(j.folder)
    if nashgap.result_file(j.folder).exists():
        say(f"Nash gap {j.label}: done, skipped ({out})")
        return
    try:
        plan = nashgap.plan(
            j.folder, gap.share, episodes, seed=seed, workers=workers, mmdp=gap.mmdp, hyperparams=gap.params
        )
    except nashgap.NashGapError as e:
        raise JobError(f"Nash gap {j.label}: {e}") from None
    say(
        f"Nash gap {j.label}: candidates {', '.join(plan.kinds)} of {plan.budget} agent-steps per agent "
        f"({gap.share} of its training), {episodes} episodes per fire -> {out}"
    )
    res = nashgap.run(plan, backend)
    nc = res["nashconv"]
    say(
        f"Nash gap {j.label}: NashConv {nc['value']:.3f} [{nc['ci_low']:.3f}, {nc['ci_high']:.3f}]; {res['verdict']}"
    )


def write_report(runs: str, kwargs: dict) -> Path | NothingToReport:
    """``evaluation.report.build.build_report`` over ``runs`` (the report's work, on whichever backend).
    Nothing to report comes back as a value, not raised: a backend hands a raised error back
    wrapped (Ray's as ``WorkFailed``), and a campaign goes on without a report."""
    from evaluation.report.build import NothingToReport, build_report

    try:
        return build_report(Path(runs), **kwargs)
    except NothingToReport as e:
        return e


def run_report(runs: Path, backend: Backend, workers: int, **kwargs) -> Path:
    """The report as one piece of work on ``backend``; a missing greedy reference is evaluated
    with the backend's unit runner (``workers`` local processes). Raises
    ``evaluation.report.build.NothingToReport`` when nothing is evaluated, on every backend."""
    from evaluation.report.build import NothingToReport

    kwargs["workers"] = backend.unit_runner(workers)
    out = backend.call(Work("the report", write_report, (str(runs), kwargs)))
    if isinstance(out, NothingToReport):
        raise out
    return out
