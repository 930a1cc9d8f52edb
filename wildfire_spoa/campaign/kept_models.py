"""The trained agents behind results/, kept in the repository: each finished run's weights-only
policy (the actors, float32 safetensors), its networks where a study needs the critics (the
Nash gap's ``mmdp`` candidates start from an MMDP team's actor and value; no optimiser state:
``model_state.save_networks_only``), the ``game.json`` and ``config.json`` that load them, and
its Nash gap's result files where it has one (so a restored run is not measured again), in
``<results>/models/<scenario>/<setting>/seed<k>/`` with a ``manifest.json`` of each file's
sha256, the commits that trained it, its agent-steps and the minutes its training and Nash gap
took (read from the run's TensorBoard logs and candidates, which the kept folder leaves out).

Such a folder is a run folder as far as evaluation goes: every command that takes a policy folder
takes it. ``restore_kept`` copies kept runs (and kept checkpoints of runs still training) back
into a runs folder that lacks them, so the campaign re-evaluates, or resumes, them there.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterable
from pathlib import Path

from agents.inference.policy_format import POLICY_META, POLICY_WEIGHTS
from agents.learners.model_state import save_networks_only
from agents.run_folder import CONFIG, GAME, SUMMARY, TENSORBOARD, WARM_START, is_trained, last_checkpoint
from wildfire.files import atomic_folder, atomic_write_json, file_sha256, read_json

from .run_minutes import NASHGAP_FIELDS, nashgap_minutes, training_minutes

MODELS = "models"  # in results/
CHECKPOINTS_KEPT = "checkpoints"  # in results/: runs still training, their newest checkpoint
MANIFEST = "manifest.json"


def kept_folder(results: Path, run_key: str) -> Path:
    """Where ``results/`` keeps the run ``<scenario>/<setting>/seed<k>``."""
    return Path(results) / MODELS / run_key


def keep_run(run: Path, results: Path, run_key: str, critics: bool = False) -> Path:
    """Copy finished run ``run`` into ``results/models/<run_key>`` (replacing an older copy at
    once): its policy, game, config and warm start's record, and with ``critics`` its model states;
    then the manifest, with the run's minutes (those its own manifest names where the run was
    restored from here and its logs are gone)."""
    run = Path(run)
    if not is_trained(run):
        raise ValueError(f"run = {str(run)!r} is invalid: not a finished run (no {SUMMARY} or policy)")
    conf = read_json(run / CONFIG)
    names = [POLICY_META, POLICY_WEIGHTS, GAME, CONFIG, SUMMARY]
    names += [WARM_START] if (run / WARM_START).exists() else []  # how the run began (the report says)
    states = []
    if critics:
        states = sorted(p.with_suffix("").name for p in run.glob("*.safetensors") if p.name != POLICY_WEIGHTS)
    dest = kept_folder(results, run_key)
    with atomic_folder(dest) as tmp:
        _clear(tmp)  # an older copy's files: its Nash gap's, or critics this copy leaves out
        for name in names:
            shutil.copy2(run / name, tmp / name)
        for stem in states:  # the networks (actor and critic) without the optimiser's moments
            save_networks_only(run / stem, tmp / stem)
        names += [f"{stem}{ext}" for stem in states for ext in (".safetensors", ".json")]
        names += _keep_nashgap(run, tmp)
        sessions = conf.get("sessions") or []
        minutes = cost_minutes(run)
        atomic_write_json(
            tmp / MANIFEST,
            {
                "run": run_key,
                "agent_steps": int(
                    read_json(run / SUMMARY).get("agent_steps") or conf["hyperparams"]["n_timesteps"]
                ),
                "trained_by_commits": [s.get("git_commit") for s in sessions],
                "minutes": minutes,
                "sha256": {name: file_sha256(tmp / name) for name in names},
            },
        )
    return dest


def cost_minutes(run: Path, trained: bool = True) -> dict:
    """``train_minutes`` (None unless ``trained``) and the Nash-gap minute fields of ``run``, each
    from the run's own files where they are there, else from the manifest it was restored with
    (a run from results/models has no TensorBoard logs or candidates; None where neither has it)."""
    kept = kept_minutes(run)
    train = training_minutes(run) if trained else None
    if trained and train is None:
        train = kept.get("train_minutes")
    gap = nashgap_minutes(run)
    if all(gap[k] is None for k in NASHGAP_FIELDS):
        gap = {k: kept.get(k) for k in NASHGAP_FIELDS}
    return {"train_minutes": train, **gap}


def kept_minutes(folder: Path) -> dict:
    """The minutes a kept run's manifest records (``keep_run``), {} for a folder without them."""
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return {}
    return read_json(path).get("minutes") or {}


def _keep_nashgap(run: Path, dest: Path) -> list[str]:
    """Copy a finished Nash gap's result files (not its candidates' networks) into ``dest``, where
    the report and the campaign read them, so a run restored from results/ is not measured again;
    returns their paths in ``dest``."""
    from evaluation.trust import nashgap

    src = nashgap.default_out(run)
    if not (src / nashgap.RESULT).is_file():
        return []
    out = nashgap.default_out(dest)
    out.mkdir()
    kept = []
    for name in (nashgap.SETTINGS_FILE, nashgap.TABLE, nashgap.CANDIDATES_CSV, nashgap.RESULT):
        if (src / name).is_file():
            shutil.copy2(src / name, out / name)
            kept.append((out / name).relative_to(dest).as_posix())
    return kept


def check_kept(folder: Path) -> list[str]:
    """The files of a kept run whose sha256 differs from its manifest's (none: all intact)."""
    manifest = json.loads((Path(folder) / MANIFEST).read_text())
    return [n for n, digest in manifest["sha256"].items() if file_sha256(Path(folder) / n) != digest]


def keep_checkpoint(run: Path, results: Path, run_key: str) -> Path:
    """Copy what a resume of unfinished run ``run`` needs into ``results/checkpoints/<run_key>``
    (replacing an older copy at once): its config, game, warm start's record, TensorBoard logs and
    newest checkpoint, with a manifest; copy it back into runs/ and rerun the job to continue."""
    run = Path(run)
    ck = last_checkpoint(run)
    if ck is None:
        raise ValueError(f"run = {str(run)!r} is invalid: it has no finished checkpoint")
    conf = read_json(run / CONFIG)
    dest = Path(results) / CHECKPOINTS_KEPT / run_key
    with atomic_folder(dest) as tmp:
        _clear(tmp)  # an older copy's files: only the newest checkpoint is kept
        for name in (CONFIG, GAME, WARM_START):
            if (run / name).exists():
                shutil.copy2(run / name, tmp / name)
        if (run / TENSORBOARD).is_dir():
            shutil.copytree(run / TENSORBOARD, tmp / TENSORBOARD)
        shutil.copytree(ck, tmp / ck.relative_to(run))
        files = sorted(p.relative_to(tmp).as_posix() for p in tmp.rglob("*") if p.is_file())
        steps = int(ck.name.split("_")[-1])
        atomic_write_json(
            tmp / MANIFEST,
            {
                "run": run_key,
                "checkpoint": ck.name,
                "agent_steps": steps,
                "total_agent_steps": int(conf["hyperparams"]["n_timesteps"]),
                "trained_by_commits": [x.get("git_commit") for x in conf.get("sessions") or []],
                "sha256": {f: file_sha256(tmp / f) for f in files},
            },
        )
    return dest


def _clear(folder: Path) -> None:
    """Empty ``folder`` (an ``atomic_folder`` stage, which starts as a copy of the older folder)."""
    for old in folder.iterdir():
        shutil.rmtree(old) if old.is_dir() else old.unlink()


def drop_checkpoint(results: Path, run_key: str) -> None:
    """Remove a kept checkpoint once its run is kept whole (``keep_run``)."""
    shutil.rmtree(Path(results) / CHECKPOINTS_KEPT / run_key, ignore_errors=True)


def restore_kept(
    results: Path, runs: Path, scenarios: Iterable[str], fits: Callable[[dict, dict], bool] | None = None
) -> list[str]:
    """Copy back into ``runs`` each run of ``scenarios`` that ``results`` keeps and ``runs`` lacks:
    a finished run from ``models/`` (the campaign then evaluates it as if trained here), else an
    unfinished run's checkpoint from ``checkpoints/`` (its training resumes). ``fits(config,
    game)``: whether the job at hand would take a run of that ``config.json`` and ``game.json``
    (none: every one). Each is checked against its manifest first (``ValueError`` naming the files
    that differ). Returns the run keys (``<scenario>/<setting>/seed<k>``) restored."""
    restored = []
    for part in (MODELS, CHECKPOINTS_KEPT):
        root = Path(results) / part
        for sc in scenarios:
            for src in sorted((root / sc).glob("*/seed*")):
                key, dest = src.relative_to(root).as_posix(), Path(runs) / src.relative_to(root)
                if dest.exists() or not (src / MANIFEST).is_file():
                    continue
                if fits is not None and not fits(read_json(src / CONFIG), read_json(src / GAME)):
                    continue  # another preset's run: this job trains its own
                if bad := check_kept(src):
                    raise ValueError(
                        f"{src} is damaged: {', '.join(bad)} differ from the sha256 of its {MANIFEST}; "
                        "restore the folder from git"
                    )
                with atomic_folder(dest) as tmp:
                    shutil.copytree(src, tmp, dirs_exist_ok=True)
                restored.append(key)
    return restored
