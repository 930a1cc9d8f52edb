"""The main job's plan: every training and evaluation job of its scenarios and seeds, checked
against what is on disk before any work."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path

from .jobs import TRAIN_ORDER, EvalJob, GapJob, JobError, TrainJob, mmdp_partner
from .settings import Settings


@dataclass(frozen=True)
class JobPlan:
    """One main job's work, planned and checked: its runs to train, their evaluations, the
    settings its Nash gaps come from, and how its phases run (workers, seed, force, bars)."""

    train: list[TrainJob]
    evals: list[EvalJob]
    settings: Settings
    workers: int
    eval_seed: int = 0
    force: bool = False
    progress: bool = True

    def gaps(self) -> list[GapJob]:
        """The Nash gap of each MG run (not the w = 1 controls, which play the team's game), with
        its MMDP partner among these runs; none when the settings' share is 0."""
        p = self.settings
        if not p.nashgap_share:
            return []
        mg = [j for j in self.train if j.setting == "mg" and not j.control]
        return [GapJob(j, p.nashgap_share, mmdp_partner(j, self.train), list(p.nashgap_params)) for j in mg]

    def narrowed(self, keys: set[str]) -> JobPlan:
        """This plan with only the runs ``keys`` (``run_key``) and their evaluations."""
        return replace(
            self,
            train=[j for j in self.train if j.key in keys],
            evals=[e for e in self.evals if e.train.key in keys],
        )


def plan_job(args: argparse.Namespace, p: Settings) -> JobPlan:
    """The main job's plan from its flags and settings (``plan_jobs``), checked before any work."""
    train, evals = plan_jobs(args, p)
    job = JobPlan(train, evals, p, args.eval_workers, args.eval_seed, args.force, not args.no_progress)
    check_nash_gaps(job)
    return job


NASHGAP_FLAGS = {"share": "--nashgap-share", "episodes": "--nashgap-episodes", "seed": "--eval-seed"}


def check_nash_gaps(job: JobPlan) -> None:
    """Refuse, before any work, an MG run whose Nash-gap folder was measured with another share,
    number of episodes or seed than this job asks: a finished one would be kept as if it were this
    job's, and a partial one refused only after the training and the evaluations."""
    from evaluation.trust.nashgap import default_out, recorded_settings

    if job.force:  # training again removes the runs' folders, their Nash gaps with them
        return
    asked = lambda g: {"share": g.share, "episodes": job.settings.nashgap_episodes, "seed": job.eval_seed}  # noqa: E731
    for g in job.gaps():
        out = default_out(g.train.folder)
        old = recorded_settings(out)
        if old is None:
            continue
        diff = [(k, old.get(k), v) for k, v in asked(g).items() if old.get(k) != v]
        if diff:
            raise JobError(
                f"{out} holds a Nash gap of other settings than this job asks (the folder's -> the asked: "
                + "; ".join(f"{NASHGAP_FLAGS[k]} {a} -> {b}" for k, a, b in diff)
                + f"): ask for the folder's settings to keep it, or move {out} away to measure it again"
            )


def plan_jobs(args: argparse.Namespace, p: Settings) -> tuple[list[TrainJob], list[EvalJob]]:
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
        for seed in dict.fromkeys([*p.seeds, *p.mmdp_seeds]):
            for setting in (s for s in TRAIN_ORDER if s in args.settings and seed in p.seeds_of(s)):
                tj = TrainJob(
                    cfg.name,
                    setting,
                    seed,
                    runs,
                    p.agent_steps(cfg.n_agents),
                    p.blocks[setting],
                    p.save_freq,
                    list(p.train_args),
                    list(p.overrides),
                    source=str(sc),
                    game=cfg.to_dict(),
                )
                train.append(tj)
                evals.append(EvalJob(tj, p.episodes, args.eval_seed))
    if p.control and "mg" in args.settings:
        for tj in control_jobs(train, p):
            train.append(tj)
            evals.append(EvalJob(tj, p.episodes, args.eval_seed))
    states = {id(j): ("force" if args.force else j.state()) for j in train}  # raises for folders in the way
    for j in train:
        if states[id(j)] != "done":
            check_train_job(j, states[id(j)])
        if j.setting == "mg" and not j.control:
            check_mg_warm_start(j, p.nashgap_share)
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


def check_mg_warm_start(job: TrainJob, nashgap_share: float) -> None:
    """Refuse an MG run warm-started by behaviour cloning unless its Nash gap is measured: a clone
    can select which equilibrium PPO finds, and only the Nash gap says how far from one it ended."""
    from agents import train as agents_train
    from agents.hyperparams.warm_start import applies

    args = agents_train.build_parser().parse_args(job.command("new"))
    try:
        spec = agents_train.plan(args)["hp"].get("warm_start")
    except (agents_train.CLIError, ValueError) as e:
        raise JobError(f"training {job.label}: {e}") from None
    if applies(spec, "mg") and not nashgap_share:
        raise JobError(
            f"training {job.label}: block {job.block!r} warm-starts the MG side (behaviour cloning of "
            f"{spec['expert']}), and --nashgap-share = {nashgap_share:g} measures no Nash gap: a clone can "
            "select the equilibrium found, so give --nashgap-share > 0, or an MG block without a warm start"
        )


def control_scenario(scenario: str) -> str:
    """The name of the w = 1 control of ``scenario`` (of its base, for an altruism variant)."""
    from wildfire.scenarios import ALTRUISM_VARIANT, altruism_variant

    m = ALTRUISM_VARIANT.match(scenario)
    return altruism_variant(m.group("base") if m else scenario, 1.0)


def control_jobs(train: list[TrainJob], p: Settings) -> list[TrainJob]:
    """The w = 1 control of every MG job's scenario (``<base>-w1.0``, one per base and MMDP seed:
    like the MMDP side it plays the team's game, and the report takes the best of its seeds): the
    same separate learners, block and length on the team reward. None for a base whose w = 1
    variant the job already trains as a scenario of its own."""
    from dataclasses import replace

    from wildfire import load_scenario

    have = {(j.scenario, j.seed) for j in train if j.setting == "mg"}
    out: list[TrainJob] = []
    for j in [j for j in train if j.setting == "mg" and j.seed in p.mmdp_seeds]:
        name = control_scenario(j.scenario)
        if (name, j.seed) in have:
            continue
        have.add((name, j.seed))
        src = Path(j.source)
        source = str(src.with_name(f"{name}{src.suffix}")) if src.suffix in (".yaml", ".yml") else name
        try:
            cfg = load_scenario(source)
        except ValueError as e:
            raise JobError(f"the w = 1 control of {j.scenario}: {e}") from None
        out.append(replace(j, scenario=cfg.name, source=source, game=cfg.to_dict(), control=True))
    return out
