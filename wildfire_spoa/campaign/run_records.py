"""The campaign's run records: which runs an experiment has, whether each is trained, evaluated and
collected, with what commit and machine, for how many minutes, and the CPU time they add up to.

``results/campaign.json`` keeps one record per run and experiment, merged across the machines that
collected them (``merge_records``), beside the ``reproduce`` ledger's entries (``merge_ledger``).
"""

from __future__ import annotations

import json
from pathlib import Path

from agents.run_folder import CONFIG, EVAL_DIR, GAME, is_trained, listed_sessions
from evaluation.montecarlo.folder_names import EVAL_FILE
from wildfire.scenario_identity import game_hash

from ..jobs import TRAIN_ORDER, run_key, run_key_parts
from .experiments import Experiment
from .kept_models import cost_minutes
from .run_minutes import NASHGAP_FIELDS, evaluation_minutes, read_json


def _distinct(items: list) -> list:
    """``items`` without repeats, in first-seen order (dicts too)."""
    return [x for k, x in enumerate(items) if x not in items[:k]]


def run_measures(folder: Path) -> dict:
    """What a kept row is compared by: the run's agent-steps (``config.json``), its evaluation's
    episodes per fire (``eval.json``) and its game (``game.json``, ``game_hash``); None where absent."""
    conf = read_json(folder / CONFIG)
    game = read_json(folder / GAME)
    return {
        "agent_steps": int(conf.get("hyperparams", {}).get("n_timesteps", 0)) or None,
        "episodes": read_json(folder / EVAL_DIR / EVAL_FILE).get("episodes"),
        "game_hash": game_hash(game) if game else None,
    }


def run_record(runs: Path, scenario: str, setting: str, seed: int) -> dict:
    """One run's state and provenance: trained, evaluated, commit, machine, minutes."""
    folder = runs / run_key(scenario, setting, seed)
    conf = read_json(folder / CONFIG)
    ev = read_json(folder / EVAL_DIR / EVAL_FILE)
    prov = conf.get("provenance", {})
    sessions = listed_sessions(conf)
    trained = is_trained(folder)
    measures = run_measures(folder)
    return {
        "scenario": scenario,
        "setting": setting,
        "seed": seed,
        "folder": str(folder.relative_to(runs)),
        "trained": trained,
        "evaluated": bool(ev.get("complete")),
        "agent_steps": measures["agent_steps"],
        "block": conf.get("block"),
        "episodes": measures["episodes"],
        "game_hash": measures["game_hash"],
        "commit": prov.get("git_commit"),
        "machine": prov.get("machine"),
        # every session's, oldest first: a run resumed by later code was trained by each commit
        "commits": _distinct([s.get("git_commit") for s in sessions]),
        "machines": _distinct([s.get("machine") for s in sessions]),
        "eval_minutes": evaluation_minutes(ev) if ev.get("complete") else None,
        **cost_minutes(folder, trained),
    }


def experiment_runs(exp: Experiment, runs: Path, seeds: list[int]) -> list[dict]:
    """Every run an experiment is reported from (``Experiment.report_units``: the MMDP run a Fig. 8
    variant borrows among them), by scenario (the experiment's first), setting and seed."""
    parts = [run_key_parts(f) for f in set().union(*exp.report_units(list(exp.seeds or seeds)))]
    order = {sc: k for k, sc in enumerate(exp.scenarios)}
    parts.sort(key=lambda p: (order.get(p[0], len(order)), p[0], TRAIN_ORDER.index(p[1]), p[2]))
    return [run_record(runs, sc, st, sd) for sc, st, sd in parts]


def is_collected(rec: dict) -> bool:
    """Whether a run record is trained, evaluated and in results/: a report used it (``collected``;
    records written before that flag existed were collected by construction)."""
    return bool(rec.get("trained") and rec.get("evaluated") and rec.get("collected", True))


def preset_of(rec: dict, ledger: list[dict], presets: dict[str, dict]) -> str | None:
    """The preset a run record was made with: the one it records, else the one preset whose agent-steps
    and episodes per fire it has, else that of the newest ``ledger`` entry (results/ naming) that
    trained it; None when nothing says."""
    if rec.get("preset"):
        return rec["preset"]
    fits = matching_presets(rec, presets)
    if len(fits) == 1:
        return fits[0]
    if not rec.get("trained", True):  # a run not trained (here) was made with no preset yet
        return None
    folder = f"runs/{rec['folder']}"
    return next((le.get("preset") for le in reversed(ledger) if folder in le.get("trained", [])), None)


def matching_presets(rec: dict, presets: dict[str, dict]) -> list[str]:
    """The presets whose agent-steps a trained run record has, and whose episodes per fire, where it
    records them."""
    from wildfire import ConfigError, load_scenario

    from ..settings import agent_steps

    if not rec.get("agent_steps"):
        return []
    try:
        n_agents = load_scenario(rec.get("scenario") or run_key_parts(rec["folder"])[0]).n_agents
    except ConfigError:  # a scenario no longer shipped: no preset's length can be told
        return []
    return [
        name
        for name, p in presets.items()
        if agent_steps(p, n_agents) == rec["agent_steps"]
        and rec.get("episodes") in (None, int(p["episodes"]))
    ]


MEASURES = (("agent_steps", "agent-steps"), ("episodes", "episodes per fire"))  # a kept row's, at least


def kept_row_conflict(kept: dict, new: dict) -> str | None:
    """Why run record ``new`` may not replace ``kept``, a row results/ keeps (both with their
    ``preset``): another preset than the kept row's, or fewer agent-steps or episodes per fire;
    None when it may. What the kept row does not record is not compared."""
    if kept.get("preset") and new.get("preset") != kept["preset"]:
        return "another preset"
    for key, what in MEASURES:
        if kept.get(key) and (new.get(key) or 0) < kept[key]:
            return f"fewer {what}"
    return None


def describe_run(rec: dict) -> str:
    """A record's preset and measures, as a refusal names them."""
    what = ", ".join(f"{rec.get(key) or 'unrecorded'} {name}" for key, name in MEASURES)
    return f"the {rec.get('preset') or 'no known'} preset ({what})"


def status(records: list[dict]) -> str:
    """``done``, ``partial`` or ``not started``."""
    if records and all(is_collected(r) for r in records):
        return "done"
    return "partial" if any(r["trained"] or r["evaluated"] for r in records) else "not started"


def merge_records(new: list[dict], old: list[dict]) -> list[dict]:
    """Each run's record from this collection, or the earlier collection's one where that one is
    in results/ and this one is not (the files results/ keeps are its run's), or where this machine
    has no trace of the run and the earlier one had trained or evaluated it; then the earlier
    records of runs this collection does not list (another preset's seeds), as they were. A run
    restored from results/models without its minutes in its manifest (kept before manifests had
    them) takes its training's and Nash gap's minutes from the earlier record of the same training
    (same commit)."""
    before = {r["folder"]: r for r in old}
    out = []
    for r in new:
        o = before.get(r["folder"])
        absent = not (r["trained"] or r["evaluated"])
        keep_old = o is not None and (
            (is_collected(o) and not is_collected(r)) or (absent and (o["trained"] or o["evaluated"]))
        )
        if not keep_old and o is not None and r.get("trained") and o.get("commit") == r.get("commit"):
            if r.get("train_minutes") is None and o.get("train_minutes") is not None:
                r = {**r, "train_minutes": o["train_minutes"]}
            if r.get("nashgap_train_minutes") is None and o.get("nashgap_train_minutes") is not None:
                r = {**r, **{k: o.get(k) for k in NASHGAP_FIELDS}}
        out.append(o if keep_old else r)
    listed = {r["folder"] for r in new}
    return out + [o for o in old if o["folder"] not in listed]


LEDGER_FOLDERS = ("trained", "evaluated", "nashgaps")  # a ledger entry's lists of run folders


def ledger_for_results(entry: dict) -> dict:
    """A ledger entry with its run folders named as results/ names runs,
    ``runs/<scenario>/<setting>/seed<k>[/eval]``, whatever machine's runs folder held them."""

    def name(path: str) -> str:
        parts = Path(path).parts
        return "/".join(("runs", *parts[-4 if parts[-1] == "eval" else -3 :]))

    return entry | {k: [name(f) for f in entry[k]] for k in LEDGER_FOLDERS if isinstance(entry.get(k), list)}


def merge_ledger(new: list[dict], old: list[dict]) -> list[dict]:
    """The earlier collections' ledger entries, then this machine's ones not among them."""
    seen = {json.dumps(e, sort_keys=True) for e in old}
    return [*old, *(e for e in new if json.dumps(e, sort_keys=True) not in seen)]


def cpu_minutes(rec: dict, ledger: list[dict]) -> float:
    """A run's CPU-minutes: its training minutes (one core) plus its evaluation minutes times the
    evaluation workers the ledger's newest entry for it names (the main job's default when none
    does; a run evaluated again here takes this machine's entry, which comes last), plus its
    Nash gap's: best-response minutes (one core each) and evaluation minutes times its workers."""
    from ..settings import DEFAULT_EVAL_WORKERS

    folder = f"runs/{rec['folder']}/eval"  # as ledger_for_results names it
    workers = next(
        (
            int(le.get("eval_workers", DEFAULT_EVAL_WORKERS))
            for le in reversed(ledger)
            if folder in le.get("evaluated", [])
        ),
        DEFAULT_EVAL_WORKERS,
    )
    gap = (rec.get("nashgap_train_minutes") or 0.0) + (rec.get("nashgap_eval_minutes") or 0.0) * int(
        rec.get("nashgap_workers") or DEFAULT_EVAL_WORKERS
    )
    return (rec["train_minutes"] or 0.0) + (rec["eval_minutes"] or 0.0) * workers + gap


TRAINING_KEYS = ("folder", "commit", "machine", "train_minutes")  # what tells one training from another


def _identity(rec: dict, keys: tuple[str, ...]) -> str:
    return json.dumps([rec.get(k) for k in keys], sort_keys=True, default=str)


def campaign_cpu_minutes(records: list[dict]) -> float:
    """The CPU-minutes of all ``records`` (each with its ``cpu_minutes``), every training counted
    once and every evaluation of it once: two experiments list one run alike, a run evaluated
    again keeps its one training, and a folder trained again on another machine is another run."""
    trainings = {_identity(r, TRAINING_KEYS): r["train_minutes"] or 0.0 for r in records}
    rest = {
        _identity(r, (*TRAINING_KEYS, "cpu_minutes")): r["cpu_minutes"] - (r["train_minutes"] or 0.0)
        for r in records
    }
    return sum(trainings.values()) + sum(rest.values())


SUPERSEDED_KEYS = (
    "folder",
    "commit",
    "machine",
    "agent_steps",
    "block",
    "preset",
    "train_minutes",
    "cpu_minutes",
)


def _training_of(rec: dict) -> tuple[str, float] | None:
    """What tells one training of a folder from another across collections: its folder and its
    training minutes (a record kept or restored carries its training's minutes unchanged); None for
    a record of no training. A superseded entry, which has no ``trained`` flag, is a training."""
    minutes = rec.get("train_minutes")
    return (rec["folder"], round(float(minutes), 6)) if rec.get("trained", True) and minutes else None


def superseded_trainings(
    earlier: list[dict], old_records: list[dict], new_records: list[dict], when: str
) -> list[dict]:
    """The trainings a campaign paid for whose folders were trained again since: ``earlier`` (the
    kept list), then each of ``old_records`` whose training no record of ``new_records`` or of
    ``earlier`` carries, trimmed to ``SUPERSEDED_KEYS`` and dated ``when``. Without them a run trained
    twice would count once, and the campaign's CPU-hours would shrink with every retraining."""
    out = list(earlier)
    seen = {_training_of(r) for r in (*earlier, *new_records)} - {None}
    for r in old_records:
        key = _training_of(r)
        if key is not None and key not in seen:
            seen.add(key)
            out.append({k: r.get(k) for k in SUPERSEDED_KEYS} | {"superseded_on": when})
    return out


def superseded_cpu_minutes(superseded: list[dict]) -> float:
    """The CPU-minutes of superseded trainings: each one's whole record (training, evaluation, Nash
    gap) where it was kept, its training minutes where only they were."""
    return sum(r.get("cpu_minutes") or r.get("train_minutes") or 0.0 for r in superseded)
