"""The Nash gap's candidate deviations of one agent: PPO best responses of several kinds, each
kept at several points of its budget.

Kinds (``KINDS``): ``finetune`` and ``finetune_slow`` (the same at a lower rate, which keeps a
converged start) start from the agent's own policy (the run's ``agent{i}`` state), ``mmdp`` from
the MMDP team's shared network, ``scratch`` from a fresh one. Each trains on agent
i's own MG reward against the others' frozen policies with its block of
``agents/hyperparams/best_response.yml`` (the run's network and discount kept), and exports the
deviation (the frozen joint policy with agent i's actor replaced) at each ``MILESTONES`` share of
its budget: a candidate at a quarter, half and all of it. The agent's unchanged policy, the
fourth kind, is never trained: it is always a candidate, with a gain of exactly 0.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.hyperparams import DEFAULT_FILE
from agents.run_folder import GAME, TENSORBOARD
from wildfire.files import atomic_write_json, read_json

# the trained kinds, in the order they are tried; a kind's index seeds it, so new kinds go last
KINDS = ("finetune", "mmdp", "scratch", "finetune_slow")
OWN_START = ("finetune", "finetune_slow")  # the kinds that start from the agent's own policy
UNCHANGED = "unchanged"  # the agent's own policy: a candidate with gain 0 by construction
MILESTONES = (0.25, 0.5, 1.0)  # shares of a candidate's budget at which it is a deviation
BLOCKS_FILE = DEFAULT_FILE.with_name("best_response.yml")
RUN_KEYS = ("policy", "policy_kwargs", "gamma")  # what a best response keeps of the tested run's settings
DONE = "done.json"


@dataclass(frozen=True)
class CandidateJob:
    """One trained candidate of one agent: its kind, PPO settings, budget and folder."""

    agent: int
    kind: str
    hp: dict[str, Any]
    budget: int  # agent-steps of agent i
    folder: Path
    start: Path | None  # the model state it starts from (none: a fresh network)
    seed: int
    save_freq: int

    @property
    def label(self) -> str:
        return f"agent {self.agent} {self.kind}"


def kind_hyperparams(run_hp: dict[str, Any], kind: str) -> dict[str, Any]:
    """``kind``'s block of ``best_response.yml`` with the tested run's network and discount."""
    from agents.hyperparams import load_blocks

    blocks = load_blocks(BLOCKS_FILE)
    hp = copy.deepcopy(blocks[kind])
    for key in RUN_KEYS:
        if key in run_hp:
            hp[key] = copy.deepcopy(run_hp[key])
    return hp


def milestone_steps(budget: int, rollout: int) -> list[int]:
    """The agent-steps at which a candidate of ``budget`` is exported: each ``MILESTONES`` share
    rounded up to whole rollouts (training stops only between them), duplicates dropped; the last
    is where training ends, the first whole rollout at or past ``budget``."""
    return sorted({-(-max(1, round(m * budget)) // rollout) * rollout for m in MILESTONES})


def deviation_folder(job: CandidateJob, steps: int) -> Path:
    """Where the deviation exported at ``steps`` agent-steps lies."""
    return job.folder / f"at_{steps:012d}"


def exported_deviations(job: CandidateJob) -> list[Path]:
    """The deviation folders of a finished candidate, in step order."""
    done = read_json(job.folder / DONE)
    return [deviation_folder(job, s) for s in done["exported"]]


def say(msg: str) -> None:
    print(f"[nashgap] {msg}", flush=True)


def train_candidate(job: CandidateJob, config, frozen) -> list[Path]:
    """Train ``job`` resumably and export its deviation at each milestone; the deviation folders.
    A finished candidate (its ``done.json``) is skipped."""
    from agents.learners.best_response import BestResponseTrainer
    from agents.learners.callbacks import PeriodicCallback
    from agents.run_folder import last_checkpoint, save_checkpoint

    if (job.folder / DONE).exists():
        say(f"{job.label}: done, skipped ({job.folder})")
        return exported_deviations(job)
    ck = last_checkpoint(job.folder)
    trainer = BestResponseTrainer(
        config,
        {**job.hp, "n_timesteps": job.budget},
        frozen,
        job.agent,
        seed=job.seed,
        warm_start=None if ck is not None else job.start,
        tensorboard_log=str(job.folder / TENSORBOARD),
    )
    if ck is not None:
        trainer.resume(ck)
        say(f"{job.label}: resuming from {ck.name} ({trainer.agent_steps} agent-steps)")
    else:
        start = "a fresh network" if job.start is None else str(job.start)
        say(f"{job.label}: best response from {start}, {job.budget} agent-steps")
    rollout = int(job.hp["n_envs"]) * int(job.hp["n_steps"])
    marks = milestone_steps(job.budget, rollout)
    exported: list[int] = []

    def export_due(steps: int) -> None:
        for m in [m for m in marks if m <= steps and m not in exported]:
            dest = deviation_folder(job, m)
            if not (dest / GAME).exists():  # kept from before a kill: it holds the weights at m
                trainer.export(dest)
                atomic_write_json(dest / GAME, config.to_dict())
            exported.append(m)

    def checkpoint(steps: int = 0) -> None:
        export_due(steps)  # first, so a resume from this checkpoint never lacks an export before it
        save_checkpoint(job.folder, trainer, {"stats": trainer.stats.state_dict()})

    t0 = time.time()
    export_due(trainer.agent_steps)
    steps = lambda: trainer.agent_steps  # noqa: E731
    trainer.learn(
        job.budget,
        [
            PeriodicCallback(rollout, steps, export_due, True),
            PeriodicCallback(job.save_freq, steps, checkpoint, True),
        ],
    )
    save_checkpoint(job.folder, trainer, {"stats": trainer.stats.state_dict(), "final": True})
    for m in marks:  # the last milestone, and any a resume skipped past: the final weights stand for them
        if m not in exported:
            dest = deviation_folder(job, m)
            if not (dest / GAME).exists():
                trainer.export(dest)
                atomic_write_json(dest / GAME, config.to_dict())
            exported.append(m)
    s = trainer.stats
    atomic_write_json(
        job.folder / DONE,
        {
            "agent": job.agent,
            "kind": job.kind,
            "agent_steps": trainer.agent_steps,
            "exported": sorted(exported),
            "minutes_this_session": round((time.time() - t0) / 60, 3),
            "return_last100": float(sum(s.returns[0]) / len(s.returns[0])) if s.returns[0] else None,
        },
    )
    return exported_deviations(job)
