"""``wildfire-spoa reproduce``: the paper's whole campaign (``campaign.yaml``) as one resumable command.

Every experiment is one main job (``main_job.main_job``, the phase sequence of ``wildfire-spoa
run``: training, Monte Carlo evaluations, Nash gaps, skipping what is done). The runs of all
experiments train ahead in one pool, and each pair (or Fig. 8 point) runs its main job as soon as
its own runs are done; its report is the one over all of them and ``results/`` (``results.py``:
the small files that a reproduction keeps in the repository), collected again after each point.
A ledger (``<runs>/reproduce.jsonl``) records each experiment's minutes, commit and machine.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, closing
from dataclasses import dataclass, replace
from pathlib import Path

from agents.help_format import DefaultsHelpFormatter
from agents.run_folder import EVAL_DIR, is_trained
from evaluation.montecarlo.folder_names import EVAL_FILE
from wildfire.checks import check_int, seed_arg
from wildfire.files import check_writable, first_missing, recover_folder
from wildfire.provenance import provenance

from ..backends import add_backend_args, check_backend_args, make_backend
from ..backends.base import Backend
from ..console import guarded, say
from ..jobs import EvalJob, JobError, TrainJob, job_lock
from ..main_job import main_job, run_parser
from ..phases import run_report, training_stream
from ..planning import JobPlan, check_nash_gaps, control_scenario, plan_jobs
from ..settings import Settings, resolve_settings
from .experiments import DEFAULT_PRESET, Campaign, Experiment, load_campaign

LEDGER = "reproduce.jsonl"


@dataclass
class PlannedExperiment:
    """One experiment as the campaign runs it: its main-job flags (``run_args``) and settings, and
    the training and evaluation jobs left for this machine."""

    experiment: Experiment
    run_args: argparse.Namespace
    settings: Settings
    train: list[TrainJob]
    evals: list[EvalJob]

    def job(self) -> JobPlan:
        """The experiment's main job (``main_job.main_job``): its runs, evaluations and Nash gaps."""
        a = self.run_args
        return JobPlan(
            self.train, self.evals, self.settings, a.eval_workers, a.eval_seed, progress=not a.no_progress
        )


def add_parser(sub: argparse._SubParsersAction, presets: dict[str, dict]) -> None:
    """The ``reproduce`` subcommand's flags."""
    ap = sub.add_parser(
        "reproduce",
        help="the paper's whole campaign, resumable, and results/",
        description=__doc__.split("\n\n")[1],
        formatter_class=DefaultsHelpFormatter,
    )
    ap.add_argument(
        "--preset",
        default=DEFAULT_PRESET,
        choices=sorted(presets),
        help=f"the main job's preset for every run ({DEFAULT_PRESET}: the least a reproduction should use)",
    )
    ap.add_argument(
        "--only", nargs="+", metavar="ID", help="run only these experiments (and those they need)"
    )
    ap.add_argument(
        "--scenarios",
        nargs="+",
        metavar="NAME",
        help="run only these scenarios of the experiments (a share of the campaign for this machine)",
    )
    ap.add_argument(
        "--seeds",
        nargs="+",
        type=int,
        metavar="K",
        help="run only these training seeds of the experiments (another share: say Fig. 4's seed 1)",
    )
    ap.add_argument(
        "--campaign", help="a campaign file instead of the shipped wildfire_spoa/campaign/campaign.yaml"
    )
    ap.add_argument("--runs", default="runs", help="folder for runs, evaluations, the report and the ledger")
    ap.add_argument(
        "--results", default="results", help="folder of the kept results (CSV, Markdown, PNG, JSON)"
    )
    ap.add_argument(
        "--pairing",
        choices=("single", "pooled"),
        default="single",
        help="sPoA from the lowest seed's pair (the paper's protocol) or pooled over seeds",
    )
    ap.add_argument("--jobs", type=int, default=2, help="training runs side by side, one per core")
    ap.add_argument("--eval-workers", type=int, default=2, help="processes per Monte Carlo evaluation")
    ap.add_argument("--eval-seed", type=seed_arg, default=0, help="seed of the Monte Carlo evaluations")
    ap.add_argument(
        "--retrain-collected",
        action="store_true",
        help="train again the runs that results/ records as done on another machine",
    )
    ap.add_argument(
        "--replace-kept",
        action="store_true",
        help="let runs of another preset, or of fewer agent-steps or episodes per fire, replace the "
        "rows results/ keeps (refused otherwise)",
    )
    ap.add_argument(
        "--collect-only",
        action="store_true",
        help="train nothing, and evaluate only the runs restored from results/models (those runs/ "
        "lacked): rebuild the report and results/ from what is done",
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bars (log lines instead)")
    add_backend_args(ap, " (see wildfire-spoa run --help)")


def run_args(exp: Experiment, args: argparse.Namespace, presets: dict[str, dict]) -> argparse.Namespace:
    """The ``wildfire-spoa run`` arguments of one experiment: the main job's defaults (from its own
    parser) with this campaign's values set on them as they are."""
    a = vars(run_parser(presets).parse_args(["run", *exp.scenarios]))
    a.update(
        preset=args.preset,
        runs=args.runs,
        pairing=args.pairing,
        jobs=args.jobs,
        eval_workers=args.eval_workers,
        eval_seed=args.eval_seed,
        settings=list(exp.settings),
        seeds=list(exp.seeds) if exp.seeds else None,
        mmdp_seeds=list(exp.mmdp_seeds) if exp.mmdp_seeds else None,
        nashgap_share=exp.nashgap_share or 0,  # the experiment's Nash gap, not the preset's
        no_progress=args.no_progress,
    )
    return argparse.Namespace(**a)


def plan(
    args: argparse.Namespace, presets: dict[str, dict], hold: ExitStack | None = None
) -> tuple[Campaign, list[PlannedExperiment]]:
    """Every experiment's jobs, checked before any work: the campaign and its planned experiments.
    ``hold``: where the job's lock on --runs (``job_lock``) is
    kept, taken once the folders are checked, before the runs are read."""
    for key in ("jobs", "eval_workers"):
        check_int(f"--{key.replace('_', '-')}", getattr(args, key), 1, error=JobError)
    check_backend_args(args)
    camp = load_campaign(args.campaign)
    preset_seeds = tuple(presets[args.preset]["seeds"])
    chosen = camp.narrow(camp.select(args.only), args.scenarios, args.seeds, preset_seeds)
    recover_folder(args.results)  # before its check makes an empty one: a killed swap left it aside
    for flag, folder in (("--runs", args.runs), ("--results", args.results)):
        try:
            check_writable(folder, flag)
        except ValueError as e:
            raise JobError(str(e)) from None
    if hold is not None:
        hold.enter_context(job_lock(Path(args.runs)))
    planned = []
    for exp in chosen:
        a = run_args(exp, args, presets)
        p = resolve_settings(a, presets)
        restored = restore_runs(a, p, Path(args.results))
        if not args.collect_only:
            train, evals = plan_jobs(a, p)
        else:  # nothing trains: only the runs restored from results/ are evaluated, to re-derive them
            evals = [e for e in plan_jobs(a, p)[1] if e.train.key in restored] if restored else []
            train = []
        planned.append(PlannedExperiment(exp, a, p, train, evals))
    collected = set() if args.retrain_collected or args.collect_only else collected_runs(Path(args.results))
    over_seeds = {e.id for e in camp.experiments if e.curves and len(e.seeds or preset_seeds) > 1}
    chosen_seeds = [(x.experiment, x.settings.seeds) for x in planned]
    from .results import kept_curves  # here, after the checks: it loads pandas and torch

    curves = kept_curves(Path(args.results))
    still_open = open_units(chosen_seeds, collected, curves, over_seeds)
    skip = skipped_runs(chosen_seeds, collected, still_open)
    skip -= {j.key for x in planned for j in x.train if j.state() == "done"}  # here too
    if skip:
        say(
            f"{len(skip)} runs that {args.results}/ records as done elsewhere are skipped (--retrain-collected "
            f"trains them here): {', '.join(sorted(skip))}"
        )
    out = [
        replace(
            x,
            train=[j for j in x.train if j.key not in skip],
            evals=[e for e in x.evals if e.train.key not in skip],
        )
        for x in planned
    ]
    out = deferred_to_borrowers(out, collected, still_open)
    check_partners(out, Path(args.runs))
    for x in out:
        check_nash_gaps(x.job())
    if not args.replace_kept:
        check_kept_rows(out, args, presets)
    return camp, out


def restore_runs(a: argparse.Namespace, p: Settings, results: Path) -> set[str]:
    """The runs of one experiment (of its scenarios and their w = 1 controls) that ``results`` keeps
    and ``a.runs`` lacks, copied back there (``kept_models.restore_kept``) where they are runs this
    job would train (its preset's block and agent-steps): a finished run is then evaluated here, a
    kept checkpoint resumes. Returns their keys."""
    from wildfire import ConfigError
    from wildfire.scenario_identity import resolve_scenario

    from .kept_models import restore_kept

    names = []
    for sc in a.scenarios:
        try:
            name = resolve_scenario(sc).name
        except ConfigError:  # plan_jobs names the error
            continue
        names += [name, control_scenario(name)] if p.control and "mg" in a.settings else [name]

    def fits(conf: dict, game: dict) -> bool:  # the run this job would train: its block and length
        setting = conf.get("setting")
        return (
            setting in p.blocks
            and conf.get("block") == p.blocks[setting]
            and int((conf.get("hyperparams") or {}).get("n_timesteps", -1))
            == p.agent_steps(int(game["n_agents"]))
        )

    try:
        keys = restore_kept(results, Path(a.runs), dict.fromkeys(names), fits)
    except ValueError as e:
        raise JobError(str(e)) from None
    if keys:
        say(f"restored from {results}/ into {a.runs}/: {', '.join(keys)}")
    return set(keys)


def incoming_runs(
    planned: list[PlannedExperiment], args: argparse.Namespace, presets: dict[str, dict]
) -> dict[str, dict]:
    """The runs a collection here may put into results/, by run key, as records with their preset
    and measures: each planned run as this command makes it, and each one trained and evaluated in
    --runs as it is (``run_records.preset_of``, from this machine's ledger)."""
    from .run_records import ledger_for_results, preset_of, read_json, run_measures

    runs = Path(args.runs)
    ledger = [ledger_for_results(le) for le in read_ledger(runs)]
    out = {}
    for d in sorted({p.parent.parent for p in runs.glob("*/*/seed*/eval/eval.json")}):
        key = d.relative_to(runs).as_posix()
        if is_trained(d) and read_json(d / EVAL_DIR / EVAL_FILE).get("complete"):
            rec = {"folder": key, "scenario": d.parts[-3], **run_measures(d)}
            out[key] = rec | {"preset": preset_of(rec, ledger, presets)}
    episodes = {e.train.key: e.episodes for x in planned for e in x.evals}
    for x in planned:
        for j in x.train:
            out[j.key] = {
                "folder": j.key,
                "scenario": j.scenario,
                "preset": args.preset,
                "agent_steps": j.timesteps,
                "episodes": episodes.get(j.key),
            }
    return out


def check_kept_rows(
    planned: list[PlannedExperiment], args: argparse.Namespace, presets: dict[str, dict]
) -> None:
    """Refuse, before any work, in one line naming the row, a collection that would replace a row
    results/ keeps with a run of another preset, or of fewer agent-steps or episodes per fire
    (``run_records.kept_row_conflict``); ``--replace-kept`` lets it."""
    from .run_records import describe_run, is_collected, kept_row_conflict, preset_of, read_json

    meta = read_json(Path(args.results) / "campaign.json")
    exps = meta.get("experiments", [])
    ledger = [le for e in exps for le in e.get("ledger", [])]
    incoming = incoming_runs(planned, args, presets)
    for e in exps:
        for kept in [r for r in e.get("runs", []) if is_collected(r) and r["folder"] in incoming]:
            kept = kept | {"preset": preset_of(kept, ledger, presets)}
            new = incoming[kept["folder"]]
            why = kept_row_conflict(kept, new)
            if why:
                raise JobError(
                    f"{args.results} keeps {e.get('id')}'s row {kept['folder']}, made with {describe_run(kept)}; "
                    f"{Path(args.runs) / kept['folder']}, of {describe_run(new)}, would replace it ({why}): "
                    "pass --replace-kept to replace it, or collect into another --results"
                )


def deferred_to_borrowers(
    planned: list[PlannedExperiment], collected: set[str], still_open: list[list[set[str]]]
) -> list[PlannedExperiment]:
    """``planned`` with each collected run still to train here kept only in the turn of the first
    experiment with an open report unit (``still_open``, per experiment) that uses it, with its
    evaluation, first in that turn (no point of the borrower can be reported without it): Table 3's
    scenario 1 MMDP run, which Fig. 8 borrows, trains at the head of Fig. 8's turn. The
    pool trains runs in turn order, and the experiments that list it before (Table 3, Fig. 4 for
    its seed 0) have their report in results/ already, so it would otherwise train ahead of runs
    that finish whole experiments sooner."""
    out = [replace(x, train=list(x.train), evals=list(x.evals)) for x in planned]
    moving = {j.key: j for x in out for j in x.train if j.key in collected and j.state() != "done"}
    for f, job in moving.items():
        owner = next((i for i, units in enumerate(still_open) if any(f in u for u in units)), None)
        if owner is None:
            continue
        taken = [e for x in out for e in x.evals if e.train.key == f][:1]
        for i, x in enumerate(out):
            train, evals = x.train, x.evals
            if i != owner:
                train[:] = [t for t in train if t.key != f]
                evals[:] = [e for e in evals if e.train.key != f]
            elif not any(t.key == f for t in train):
                train.insert(0, job)
                evals[:0] = taken
    return out


def check_partners(planned: list[PlannedExperiment], runs: Path) -> None:
    """Refuse, before any work, a run to train that no report could use: every pair it belongs to
    (its MG/MMDP pair, or a Fig. 8 variant that borrows it) has a run neither trained here nor to be
    trained. Say ``--scenarios scenario1-w0.2`` alone on a machine without scenario 1's MMDP run.
    Scenario 1's MMDP run trained for Fig. 8 while its Table 3 pair is done elsewhere is used."""
    todo = {j.key for x in planned for j in x.train}
    units = [u for x in planned for u in x.experiment.report_units(list(x.settings.seeds))]
    ready = lambda f: f in todo or is_trained(runs / f)  # noqa: E731
    for f in sorted(todo):
        mine = [u for u in units if f in u]
        if mine and not any(all(ready(g) for g in u) for u in mine):
            missing = sorted({g for u in mine for g in u if not ready(g)})
            raise JobError(
                f"{f} would pair with {' or '.join(missing)}, which is neither trained in {runs} nor "
                "chosen to train: choose its scenario too (--scenarios) or run this share where that run "
                "is"
            )


def collected_runs(results: Path) -> set[str]:
    """The runs ``results/campaign.json`` records as trained, evaluated and collected (used by a
    report whose files results/ keeps), on whatever machine."""
    from .run_records import is_collected, read_json

    meta = read_json(results / "campaign.json")
    return {r["folder"] for e in meta.get("experiments", []) for r in e.get("runs", []) if is_collected(r)}


def skipped_runs(
    chosen: list[tuple[Experiment, list[int]]], collected: set[str], still_open: list[list[set[str]]]
) -> set[str]:
    """Collected runs that nothing still to report needs: none of ``still_open``'s units
    (``open_units`` of ``chosen``) lists them. A pair with a run to do needs its other run here too
    (sPoA pairs evaluations made on one machine; Fig. 8 pairs with the MMDP run), and an experiment
    plotted over several seeds (Fig. 4) needs each run whose learning curve results/ lacks."""
    needed = set().union(*(u for units in still_open for u in units))
    every = {f for exp, seeds in chosen for u in exp.report_units(list(seeds)) for f in u}
    return {f for f in every if f in collected and f not in needed}


def open_units(
    chosen: list[tuple[Experiment, list[int]]],
    collected: set[str],
    curves: set[str] = frozenset(),
    over_seeds: set[str] | None = None,
) -> list[list[set[str]]]:
    """Per experiment of ``chosen``, its report units (pairs, Fig. 8's borrowings) that results/
    does not hold whole: a run not collected, or, for an experiment plotted over seeds, a run whose
    learning curve is not among ``curves``. ``over_seeds``: the ids of the experiments plotted over
    seeds, by default those with ``curves`` given several seeds here."""
    if over_seeds is None:
        over_seeds = {exp.id for exp, seeds in chosen if exp.curves and len(seeds) > 1}
    done = lambda f, over: f in collected and (not over or f in curves)  # noqa: E731
    return [
        [u for u in exp.report_units(list(seeds)) if not all(done(f, exp.id in over_seeds) for f in u)]
        for exp, seeds in chosen
    ]


def _ledger(runs: Path, entry: dict) -> None:
    """Append one line to the ledger (a line cut by a kill is skipped by the reader)."""
    runs.mkdir(parents=True, exist_ok=True)
    with open(runs / LEDGER, "a", encoding="utf-8") as f:
        f.write(json.dumps(entry, sort_keys=True) + "\n")


def read_ledger(runs: Path) -> list[dict]:
    """The ledger's entries, skipping unreadable lines."""
    p = Path(runs) / LEDGER
    out = []
    for line in p.read_text(encoding="utf-8").splitlines() if p.exists() else []:
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def trained_in_turn(
    planned: list[PlannedExperiment], backend: Backend, progress: bool
) -> Iterator[tuple[PlannedExperiment, list[TrainJob], float, set[str] | None]]:
    """Each planned experiment as its runs are trained: ``(item, runs trained for it, when its turn
    began, unit)``. Before the turn's last run is trained, each report unit (``report_units``: a
    pair, or a Fig. 8 point with its borrowed partner) that a finished run completes comes alone
    (``unit``), to be evaluated and collected at once, so a machine lost mid-turn takes no finished
    point with it; then the turn (``unit`` None) with the runs not handed out yet. One training
    pool holds every experiment's runs (each once, in the campaign's order), so no core idles while
    an experiment's last run trains alone, and the next runs go on training while an experiment is
    evaluated."""
    todo: list[list[TrainJob]] = []
    pool: dict[str, TrainJob] = {}  # a run listed by two experiments trains for the first
    for x in planned:
        todo.append([j for j in x.train if j.key not in pool and j.state() != "done"])
        pool.update((j.key, j) for j in todo[-1])
    finished: set[str] = set()
    with closing(training_stream(list(pool.values()), backend, False, progress)) as stream:
        for item, mine in zip(planned, todo, strict=True):
            exp, a, p = item.experiment, item.run_args, item.settings
            units = exp.report_units(list(p.seeds)) if mine else []
            started, handed = time.time(), set()
            need = {j.key for j in mine} - finished
            while need:
                j = next(stream, None)
                if j is None:  # pragma: no cover - a backend that loses a run
                    raise JobError(f"training ended without {', '.join(sorted(need))}")
                finished.add(j.key)
                need.discard(j.key)
                for u in units if need else []:
                    # a run of the pool counts once the pool says so, not when its folder looks trained;
                    # so when u is ready, its runs of this turn have all finished
                    if j.key in u and all(
                        f in finished if f in pool else is_trained(Path(a.runs) / f) for f in u
                    ):
                        done = [t for t in mine if t.key in u and t.key not in handed]
                        handed.update(t.key for t in done)
                        yield item, done, started, u
            yield item, [j for j in mine if j.key not in handed], started, None


def execute(
    exp: Experiment,
    job: JobPlan,
    a: argparse.Namespace,
    trained: list[TrainJob],
    started: float,
    backend: Backend,
    report: Callable[[], bool],
) -> bool | None:
    """One experiment's main job (``main_job``) once the pool has trained its runs: its
    evaluations and its MG runs' Nash gaps (what is done is skipped), a line in the ledger, then
    ``report`` (the collection into results/), whose answer it returns; ``trained``: the runs of
    ``job`` that the pool trained for it, since its turn ``started``. None when nothing was left
    to do."""
    from evaluation.trust import nashgap

    todo_eval = [e for e in job.evals if e.state() != "done"]
    todo_gap = [g.train for g in job.gaps() if not nashgap.result_file(g.train.folder).exists()]
    if not trained and not todo_eval and not todo_gap:
        say(f"experiment {exp.id}: every run trained and evaluated, skipped")
        return None
    say(
        f"experiment {exp.id} ({exp.title}): {len(trained)} runs trained, {len(todo_eval)} evaluations, "
        f"{len(todo_gap)} Nash gaps to do"
    )

    def logged_then_reported() -> bool:
        _ledger(Path(a.runs), turn_entry(exp, a, started, backend, trained, todo_eval, todo_gap))
        return report()

    return main_job(job, backend, logged_then_reported)


def turn_entry(
    exp: Experiment,
    a: argparse.Namespace,
    started: float,
    backend: Backend,
    trained: list[TrainJob],
    evaluated: list[EvalJob],
    gaps: list[TrainJob],
) -> dict:
    """The ledger's line on one experiment's turn since ``started``: what it trained, evaluated and
    measured, on which machine and commit."""
    return {
        "experiment": exp.id,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started)),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "minutes": round((time.time() - started) / 60, 2),
        "preset": a.preset,
        "jobs": a.jobs,
        "eval_workers": a.eval_workers,
        "backend": backend.name,
        "trained": [str(j.folder) for j in trained],
        "evaluated": [str(e.folder) for e in evaluated],
        "nashgaps": [str(j.folder) for j in gaps],
        **provenance(),
    }


def evaluate_restored(planned: list[PlannedExperiment], backend: Backend) -> None:
    """``--collect-only``'s one kind of work: the Monte Carlo evaluations of the runs restored from
    results/ (the only jobs it plans), each experiment's logged in the ledger as a turn."""
    from ..phases import run_evaluations

    for x in planned:
        todo = [e for e in x.evals if e.state() != "done"]
        if todo:
            started = time.time()
            run_evaluations(todo, x.run_args.eval_workers, not x.run_args.no_progress, backend)
            _ledger(
                Path(x.run_args.runs), turn_entry(x.experiment, x.run_args, started, backend, [], todo, [])
            )


def behaviour_states(camp: Campaign) -> dict[str, list[tuple[int, int]]]:
    """Every experiment's behaviour states by scenario (forest coordinates)."""
    out: dict[str, list[tuple[int, int]]] = {}
    for e in camp.experiments:
        for sc, cells in e.behaviour_states.items():
            out.setdefault(sc, []).extend(c for c in cells if c not in out.get(sc, []))
    return out


def cmd_reproduce(args: argparse.Namespace, presets: dict[str, dict]) -> int:
    from agents.kernels.threads import limit_threads

    with ExitStack() as held:  # the job's lock on --runs, from its plan to its end
        made = [f for f in (first_missing(args.runs), first_missing(args.results)) if f is not None]
        try:
            camp, planned = plan(args, presets, held)
            backend = make_backend(args, parallel=args.jobs)
        except JobError as e:
            for f in made:  # made by this job's checks, which hold the lock: a refusal leaves nothing
                shutil.rmtree(f, ignore_errors=True)
            print(f"error: {e}", file=sys.stderr)
            return 2
        limit_threads(1)  # after the checks, which are quick without torch
        try:
            return _reproduce(args, camp, planned, backend)
        finally:
            backend.close()


def _reproduce(
    args: argparse.Namespace, camp: Campaign, planned: list[PlannedExperiment], backend: Backend
) -> int:
    """The experiments, the report and results/ on ``backend`` (after the shared-folder check).
    results/ is collected after each experiment, or point of one, that did work, so a campaign of
    many sessions holds every finished point while the next ones train. A collection that fails
    there, for whatever reason, does not stop the runs training beside it: it is reported and
    tried again at the end, where it stops the campaign."""
    runs = Path(args.runs)
    try:
        backend.check_shared(runs)
    except JobError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t0 = time.time()

    def work() -> int:
        current = False  # results/ holds every experiment's turn so far
        if args.collect_only:
            evaluate_restored(planned, backend)
        else:
            with closing(trained_in_turn(planned, backend, not args.no_progress)) as turns:
                for item, trained, started, unit in turns:
                    exp, job = item.experiment, item.job()
                    if unit is not None:  # one point of the experiment, ahead of the rest of its turn
                        job = job.narrowed(unit)

                    def collected(exp: Experiment = exp) -> bool:
                        try:
                            collect(args, camp, planned, backend)
                        except Exception as e:  # any fault: the runs training beside it go on
                            say(
                                f"collecting after {exp.id} failed ({type(e).__name__}: {e}); the campaign goes on, "
                                "and collects again at its end"
                            )
                            return False
                        say(f"experiment {exp.id}: collected into {args.results}/")
                        return True

                    done = execute(exp, job, item.run_args, trained, started, backend, collected)
                    if done is not None:
                        current = done
        out = Path(args.results) if current else collect(args, camp, planned, backend)
        say(
            f"results: {out / 'README.md'} (table3.csv, table3.md, figures/); done in {(time.time() - t0) / 60:.1f} min"
        )
        return 0

    return guarded(work)


def collect(
    args: argparse.Namespace, camp: Campaign, planned: list[PlannedExperiment], backend: Backend
) -> Path:
    """The report over every scenario of the campaign evaluated here, and results/ from it and
    from what results/ keeps; ``JobError`` (results/ left as it was) when the report fails."""
    from evaluation.report.build import NothingToReport

    from .results import write_results

    runs, p = Path(args.runs), planned[0].settings
    say("writing the report over every scenario of the campaign")
    try:
        report = run_report(
            runs,
            backend,
            args.eval_workers,
            single=args.pairing == "single",
            behaviour_episodes=p.behaviour_episodes,
            seed=args.eval_seed,
            references=True,
            behaviour_states=behaviour_states(camp),
        )
    except NothingToReport as e:
        if not (Path(args.results) / "campaign.json").exists():
            raise JobError(f"no report yet: {e}") from None
        say(f"no scenario finished on this machine: {args.results}/ rebuilt from what it keeps")
        report = None
    except ValueError as e:  # a pair that does not fit: collecting now would lose its runs
        raise JobError(f"the report failed, so {args.results}/ is left as it was: {e}") from None
    return write_results(camp, runs, report, Path(args.results), args.preset, read_ledger(runs))
