"""Run folders ``<log_folder>/<scenario>/<run_name>/seed<k>/``: layout, checkpoints, resume.

Layout: ``game.json`` (cfg.to_dict()), ``config.json`` (the resolved run config), ``model`` or
``agent{i}`` states (``.safetensors`` + ``.json``: weights, optimiser state, step counts; what
this toolkit reads back, never unpickling), the same as SB3 zips (``model.zip``, for SB3 users;
never read here), ``policy.json`` + ``policy.safetensors`` (weights-only), ``tb/`` (TensorBoard),
``checkpoints/step_<agent-steps>/`` (model states + ``state.json``), ``summary.json``. ``config.json`` lists every training session of the run (``sessions``:
commit, machine, start, agent-steps at start), since a resume rewrites the rest of it. The
paper's reductions (mg: separate, mmdp: shared, both PPO, the default network and VecEnv) use
the bare setting as folder name (``run_name``).
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from wildfire.files import atomic_write_json

from .learners.algos import DEFAULT_SHARING

DEFAULT_POLICY = "OneHotMlpPolicy"

# the files and folders of a run folder
GAME = "game.json"  # the game, cfg.to_dict()
CONFIG = "config.json"  # the resolved run config and its training sessions
SUMMARY = "summary.json"  # written last by a training session: a run folder with it finished training
PROGRESS = "progress.json"  # agent-steps done so far and in all
POLICY_META = "policy.json"  # the exported policy's description
POLICY_WEIGHTS = "policy.safetensors"  # the exported policy's weights
CHECKPOINTS = "checkpoints"  # one folder step_<agent-steps> per checkpoint
CHECKPOINT_STATE = "state.json"  # a checkpoint's step counts, written last: it marks one complete
TENSORBOARD = "tb"  # the default TensorBoard folder
EVAL_DIR = "eval"  # the run's evaluation folder (``evaluation.montecarlo.store``)
WARM_START = "warm_start.json"  # the behaviour cloning before PPO (agents.learners.warm_start), if any

SEED_NAME = re.compile(r"seed(\d+)")  # a seed's folder, seed<k>: match with fullmatch
SEED_GLOB = "seed*"


def seed_folder(seed: int) -> str:
    """The folder name of training seed ``seed``: ``seed<k>``."""
    return f"seed{seed}"


def seed_folders(base: Path) -> list[tuple[int, Path]]:
    """The folders ``seed<k>`` in ``base`` (none when it is not a folder) as ``(k, folder)``, by seed."""
    if not base.is_dir():
        return []
    return sorted((int(m.group(1)), d) for d in base.glob(SEED_GLOB) if (m := SEED_NAME.fullmatch(d.name)))


def is_trained(folder: Path) -> bool:
    """Whether the run folder finished training (its ``summary.json``, written last, exists)."""
    return (Path(folder) / SUMMARY).exists()


def run_block(folder: Path) -> str:
    """The hyperparameter block the run in ``folder`` was trained with (its ``config.json``);
    ``""`` where it is not recorded."""
    try:
        return str(json.loads((Path(folder) / CONFIG).read_text()).get("block") or "")
    except (OSError, ValueError, AttributeError):
        return ""


def initialisation(folder: Path) -> str:
    """How the run in ``folder`` began, in words: from scratch, or a behaviour clone (its expert,
    accuracy and healthy fraction, from ``warm_start.json``) fine-tuned by PPO; "not recorded" for
    a folder that is no run folder."""
    folder = Path(folder)
    if not (folder / WARM_START).exists():
        return "from scratch" if (folder / CONFIG).exists() else f"not recorded (no {CONFIG})"
    last = json.loads((folder / WARM_START).read_text())["rounds"][-1]
    conf = json.loads((folder / CONFIG).read_text()) if (folder / CONFIG).exists() else {}
    expert = ((conf.get("hyperparams") or {}).get("warm_start") or {}).get("expert", "an expert")
    return (
        f"a behaviour clone of {expert} (accuracy {last['accuracy']:.3f}, healthy fraction "
        f"{last['healthy_fraction_64']:.3f} over 64 games), then PPO"
    )


class RunFolderError(RuntimeError):
    """A run folder cannot be used as asked (exists, nothing to resume...)."""


def run_name(
    setting: str, sharing: str, algo: str, vec_env: str = "fast", policy: str = DEFAULT_POLICY
) -> str:
    """The folder name of a setting's run: the bare setting for the paper's reduction (PPO, the
    default network, the fast VecEnv), else the setting followed by what differs, so that
    variants never mix into one setting's seeds."""
    parts = [setting]
    if sharing != DEFAULT_SHARING[setting] or algo != "ppo":
        parts += [sharing, algo]
    if vec_env != "fast":
        parts.append(vec_env)
    if policy != DEFAULT_POLICY:
        parts.append(policy)
    return "-".join(parts)


def run_dir(
    log_folder: str | Path,
    scenario: str,
    setting: str,
    sharing: str,
    algo: str,
    seed: int,
    vec_env: str = "fast",
    policy: str = DEFAULT_POLICY,
) -> Path:
    """Where a run lives: ``<log_folder>/<scenario>/<run_name>/seed<k>``."""
    return Path(log_folder) / scenario / run_name(setting, sharing, algo, vec_env, policy) / seed_folder(seed)


def write_json(path: Path, obj: Any) -> None:
    """Write strict JSON atomically (temporary file, then rename)."""
    atomic_write_json(path, obj)


@contextmanager
def training_lock(folder: Path) -> Iterator[None]:
    """Hold the run folder for this trainer: a second one of the same folder (a job started twice,
    or a run started by hand beside a campaign) is refused before it touches the folder. An OS lock
    on a file beside the folder (``--force`` deletes the folder), released however the process ends."""
    lock = folder.parent / f".{folder.name}.lock"
    lock.parent.mkdir(parents=True, exist_ok=True)
    fh = open(lock, "a")  # noqa: SIM115
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise RunFolderError(
            f"{folder} is being trained by another process: let it finish, or stop it first"
        ) from None
    try:
        yield
    finally:
        fh.close()


def prepare(folder: Path, resume: bool, force: bool) -> None:
    """Refuse to start over an existing run unless ``resume`` or ``force`` (which deletes it)."""
    if resume and force:
        raise RunFolderError("--resume and --force are exclusive: resume keeps the run, force deletes it")
    exists = folder.exists() and any(folder.iterdir())
    if resume:
        if last_checkpoint(folder) is None:
            raise RunFolderError(f"--resume: {folder} has no checkpoint to resume from")
        return
    if exists:
        if not force:
            raise RunFolderError(
                f"{folder} already holds a run: pass --resume to continue it or --force to overwrite"
            )
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)


CHECKPOINT_NAME = re.compile(r"step_(\d+)")  # a finished checkpoint; one being written ends in .part


def listed_sessions(conf: dict) -> list[dict]:
    """The training sessions a run's ``config.json`` lists, oldest first. One from before sessions
    were listed gives its one commit and machine, with start and steps unknown."""
    if "sessions" in conf:
        return conf["sessions"]
    prov = conf.get("provenance")
    return [{**prov, "started": None, "from_agent_steps": None}] if prov else []


def training_sessions(folder: Path, resume: bool, provenance: dict, agent_steps: int) -> list[dict]:
    """The run's training sessions, ending with this one (``provenance``, started now at
    ``agent_steps``): a resumed run keeps those its ``config.json`` lists, read while this trainer
    holds the folder (``training_lock``), so a session that ended meanwhile is not lost."""
    now = {
        **provenance,
        "started": datetime.now(UTC).isoformat(timespec="seconds"),
        "from_agent_steps": int(agent_steps),
    }
    if not resume:
        return [now]
    try:
        old = json.loads((folder / CONFIG).read_text())
    except (OSError, json.JSONDecodeError):
        old = {}
    return [*listed_sessions(old), now]


def checkpoint_dirs(folder: Path) -> list[Path]:
    """Complete checkpoints, oldest first: renamed from ``.part`` (so not one being written, nor one
    a kill left half-renamed), with their ``state.json``."""
    root = folder / CHECKPOINTS
    if not root.exists():
        return []
    done = [
        (int(m.group(1)), p)
        for p in root.iterdir()
        if (m := CHECKPOINT_NAME.fullmatch(p.name)) and p.is_dir() and (p / CHECKPOINT_STATE).exists()
    ]
    return [p for _, p in sorted(done)]


def last_checkpoint(folder: Path) -> Path | None:
    ck = checkpoint_dirs(folder)
    return ck[-1] if ck else None


def save_checkpoint(folder: Path, trainer, state: dict[str, Any], keep: int = 3) -> Path:
    """Models + ``state.json`` into ``checkpoints/step_<n>`` (written aside, then renamed), keeping the last ``keep``."""
    steps = trainer.agent_steps
    final = folder / CHECKPOINTS / f"step_{steps:012d}"
    tmp = final.with_name(final.name + ".part")
    if tmp.exists():
        shutil.rmtree(tmp)
    trainer.save(tmp)
    write_json(tmp / CHECKPOINT_STATE, {"agent_steps": steps, **state})
    if final.exists():
        discard_checkpoint(final)
    os.replace(tmp, final)
    for old in checkpoint_dirs(folder)[:-keep]:
        discard_checkpoint(old)
    return final


def discard_checkpoint(path: Path) -> None:
    """Delete a checkpoint, its ``state.json`` first: a kill midway leaves a folder that no longer
    counts as complete, never one that does with its models half gone."""
    (path / CHECKPOINT_STATE).unlink(missing_ok=True)
    shutil.rmtree(path)
