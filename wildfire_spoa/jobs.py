"""What the main job does for one scenario, phase by phase, and how it knows what is already done.

A training job is a run folder of ``agents.train``; an evaluation job is that run's ``eval/``
folder. Each can be *done* (skip), *resumable* (continue), *new*, or *in the way* (a foreign
or corrupt folder: refuse before any work, never overwrite).
"""

from __future__ import annotations

import fcntl
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from agents.learners.algos import DEFAULT_SHARING
from agents.run_folder import (
    CONFIG,
    EVAL_DIR,
    GAME,
    PROGRESS,
    is_trained,
    last_checkpoint,
    run_dir,
    seed_folder,
)
from evaluation.montecarlo.folder_names import EVAL_FILE
from wildfire.config import SETTINGS
from wildfire.scenario_identity import game_differences

TRAIN_ORDER = tuple(sorted(SETTINGS, key=lambda s: s != "mmdp"))  # the MMDP run first, then MG


def run_key(scenario: str, setting: str, seed: int) -> str:
    """How the campaign and ``results/campaign.json`` name a run: its folder under the runs
    folder, ``<scenario>/<setting>/seed<k>`` (the setting's default reduction)."""
    return run_dir("", scenario, setting, DEFAULT_SHARING[setting], "ppo", seed).as_posix()


def run_key_parts(key: str) -> tuple[str, str, int]:
    """The scenario, setting and seed that ``run_key`` names."""
    scenario, setting, seed = key.split("/")
    return scenario, setting, int(seed.removeprefix("seed"))


class JobError(RuntimeError):
    """A job cannot run as asked; the message says why and what to do."""


JOB_LOCK = ".wildfire-spoa.lock"  # in the runs folder: held by the one job using it, naming its pid


@contextmanager
def job_lock(runs: Path) -> Iterator[None]:
    """Hold the runs folder (which must exist) for this job: a second job on it is refused at its
    start, naming the first one's pid, instead of failing halfway on a run that job trains. An OS
    lock (``fcntl``), released however the process ends."""
    fh = open(Path(runs) / JOB_LOCK, "a+")  # noqa: SIM115
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.seek(0)
        pid = fh.read().strip() or "unknown"
        fh.close()
        raise JobError(
            f"another wildfire-spoa job is using {runs} (pid {pid}): let it finish, or stop it first"
        ) from None
    try:
        fh.truncate(0)
        fh.write(str(os.getpid()))
        fh.flush()
        yield
    finally:
        fh.close()


@dataclass
class TrainJob:
    """One ``agents.train`` run: scenario, setting (with its default reduction) and seed.
    ``scenario`` is the game's name (its folder); ``source`` what ``--scenario`` is given
    (the same name, or a .yaml file); ``game`` the game it gives (``GameConfig.to_dict()``): a run
    folder of another game is never reused (none: not checked)."""

    scenario: str
    setting: str
    seed: int
    runs: Path
    timesteps: int
    block: str
    save_freq: int
    extra: list[str] = field(default_factory=list)
    overrides: list[str] = field(default_factory=list)
    source: str = ""
    game: dict = field(default_factory=dict)
    control: bool = False  # the w = 1 control of another scenario's MG side (no Nash gap of its own)

    @property
    def key(self) -> str:
        """The run's name in the campaign (``run_key``)."""
        return run_key(self.scenario, self.setting, self.seed)

    @property
    def folder(self) -> Path:
        return self.runs / self.key

    @property
    def label(self) -> str:
        return f"{self.scenario} {self.setting} {seed_folder(self.seed)}"

    def state(self) -> str:
        """``done``, ``resume``, ``restart`` (our own run killed before its first checkpoint) or ``new``;
        raises ``JobError`` for a folder that is not a run of this job."""
        f = self.folder
        if not f.exists() or not any(f.iterdir()):
            return "new"
        if not (f / CONFIG).exists() or not (f / GAME).exists():
            raise JobError(
                f"{f} exists but is not a run folder of agents.train: move it away or pass --force"
            )
        try:
            game = json.loads((f / GAME).read_text())
            conf = json.loads((f / CONFIG).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise JobError(f"{f}: unreadable run files ({e}): move the folder away or pass --force") from None
        if game.get("name") != self.scenario or conf.get("setting") != self.setting:
            raise JobError(
                f"{f} holds a run of {game.get('name')!r}/{conf.get('setting')!r}, not "
                f"{self.scenario!r}/{self.setting!r}: move it away or pass --force"
            )
        if self.game and (diff := game_differences(game, self.game)):
            raise JobError(
                f"{f} holds a run of another game than {self.source or self.scenario} gives (the run's -> the "
                f"asked: {'; '.join(diff)}): move it away or pass --force"
            )
        if conf.get("block", self.block) != self.block:
            raise JobError(
                f"{f} was trained with --block {conf.get('block')}, this job asks {self.block}: "
                f"pass --block {conf.get('block')} to use it, or --force to train again"
            )
        trained_for = int(conf.get("hyperparams", {}).get("n_timesteps", -1))
        if trained_for != self.timesteps:
            raise JobError(
                f"{f} is a run of {trained_for} agent-steps, this job asks {self.timesteps}: "
                f"pass --timesteps {trained_for} to use it, or --force to train again"
            )
        if is_trained(f):
            from agents.inference.policy_format import PolicyFileError, load_policy

            try:
                load_policy(f)
            except (OSError, PolicyFileError) as e:
                raise JobError(
                    f"{f} is a finished run whose policy cannot be loaded ({e}); pass --force to train again"
                ) from None
            return "done"
        return "resume" if last_checkpoint(f) is not None else "restart"

    def command(self, state: str) -> list[str]:
        """The ``agents.train`` arguments for this job in ``state``."""
        args = [
            "--scenario",
            self.source or self.scenario,
            "--setting",
            self.setting,
            "--seed",
            str(self.seed),
            "-n",
            str(self.timesteps),
            "--block",
            self.block,
            "--save-freq",
            str(self.save_freq),
            "-f",
            str(self.runs),
            *self.extra,
        ]
        if self.overrides:
            args += ["-params", *self.overrides]
        if state == "resume":
            args.append("--resume")
        elif state in ("restart", "force"):
            args.append("--force")
        return args

    def progress(self) -> tuple[int, int]:
        """(agent-steps done, total) from the run's ``progress.json``."""
        try:
            p = json.loads((self.folder / PROGRESS).read_text())
            return int(p["agent_steps"]), int(p["total"])
        except (OSError, ValueError, KeyError):
            return 0, self.timesteps


@dataclass
class EvalJob:
    """Monte Carlo evaluation of one trained run over S0."""

    train: TrainJob
    episodes: int
    seed: int = 0

    @property
    def folder(self) -> Path:
        return self.train.folder / EVAL_DIR

    def state(self) -> str:
        """``done``, ``resume`` (also: finished, but without replays) or ``new``; ``JobError`` for an
        evaluation with other settings."""
        meta = self.folder / EVAL_FILE
        if not meta.exists():
            return "new"
        try:
            m = json.loads(meta.read_text())
        except (OSError, json.JSONDecodeError):
            raise JobError(f"{meta} is unreadable: move {self.folder} away or pass --force") from None
        if self.train.game and m.get("game") and (diff := game_differences(m["game"], self.train.game)):
            raise JobError(
                f"{self.folder} holds an evaluation of another game than {self.train.source or self.train.scenario} "
                f"gives (the evaluation's -> the asked: {'; '.join(diff)}): move {self.folder} away or pass --force"
            )
        if m.get("episodes") != self.episodes or m.get("seed") != self.seed:
            raise JobError(
                f"{self.folder} holds an evaluation with {m.get('episodes')} episodes and seed {m.get('seed')}, "
                f"this job asks {self.episodes} and {self.seed}: pass --episodes {m.get('episodes')} to use it, "
                "or --force"
            )
        recorded = (m.get("policy") or {}).get("weights_sha256")
        if recorded:
            from evaluation.montecarlo.policies import weights_sha256

            try:
                current = weights_sha256(self.train.folder)
            except FileNotFoundError:  # no policy here yet: nothing to compare
                current = recorded
            if recorded != current:
                raise JobError(
                    f"{self.folder} is an evaluation of other weights than {self.train.folder}'s policy now "
                    f"(trained further since?): move {self.folder} away to evaluate this policy"
                )
        if not m.get("complete"):
            return "resume"
        from evaluation.montecarlo.replays import has_replays

        return "done" if has_replays(self.folder, m) else "resume"  # resume: record the replays only


@dataclass
class GapJob:
    """The Nash gap of one MG run: best responses for ``share`` of each agent's training, ``mmdp``
    the MMDP run whose network starts the ``mmdp`` candidates (none: no such candidates)."""

    train: TrainJob
    share: float
    mmdp: Path | None = None
    params: list[str] = field(default_factory=list)  # -params overrides of the best responses' settings


def mmdp_partner(job: TrainJob, jobs: list[TrainJob]) -> Path | None:
    """The trained MMDP run that ``job``'s Nash gap starts its ``mmdp`` candidates from, for its
    game's layout (its own scenario's, or a Fig. 8 variant's base ``<base>-w<w>``): as the report
    pairs them, the MMDP run of ``job``'s seed, else the MMDP side's lowest seed; among ``jobs``
    first, then in the runs folder. None when that run is not trained."""
    from agents.run_folder import is_trained, seed_folders
    from wildfire.scenarios import ALTRUISM_VARIANT

    m = ALTRUISM_VARIANT.match(job.scenario)
    base = m.group("base") if m else job.scenario
    planned = sorted(
        (j for j in jobs if j.setting == "mmdp" and j.scenario in (job.scenario, base)),
        key=lambda j: (j.seed != job.seed, j.seed),
    )
    if planned:
        return planned[0].folder if is_trained(planned[0].folder) else None
    on_disk = seed_folders(job.runs / Path(run_key(base, "mmdp", job.seed)).parent)
    chosen = next((d for k, d in on_disk if k == job.seed), on_disk[0][1] if on_disk else None)
    return chosen if chosen is not None and is_trained(chosen) else None
