"""Evaluation folders on disk: resumable Monte Carlo runs, their files, and best-of/worst-of merges.

Layout of an evaluation folder (every file written atomically, via a ``.part`` file and rename):

- ``eval.json``: ``format`` (``wildfire-spoa/eval-v1``), ``scenario``, ``game`` (GameConfig.to_dict),
  ``policy`` (type run/baseline/combined, name, setting, weights hash), ``episodes`` M, ``seed``,
  ``batch_size``, ``deterministic``, ``gamma``, ``return_range``, ``states`` ([x, y] in S0 order),
  ``complete``, and for combined folders ``sources`` and ``mode``; ``reward`` (``agent<i>``) when
  the returns are agent i's own rather than the social reward. An evaluation from full game states
  (``starts``) adds ``start`` = ``states`` and ``states_sha256`` (``GameStates.sha256``); its
  ``states`` and ``centers`` are then the initial fires the states were reached from.
- ``episodes.npz``: ``returns`` float32 (S, M) discounted social returns, ``burnt`` int16 (S, M)
  trees burnt at the end, ``length`` int16 (S, M) steps, ``terminated`` bool (S, M) fire out before
  the horizon, ``centers`` int16 (S, 2) fire centers (x, y); combined folders add ``source`` (S,).
- ``values.csv``: one row per state, ``x, y, mean, std, n, se, burnt_mean, length_mean,
  terminated_frac`` (std with ddof=1, se = std / sqrt(n)); combined folders add ``source``.
- ``replays.npz``: a few seeded episodes per state for the explorer page, recorded after the
  Monte Carlo from a random stream of their own (the values do not depend on them): per step the
  agents' cells, the social reward and the cells whose state changed (``evaluation.montecarlo.replays``).
  A finished evaluation without it gets it recorded when its run is asked again.
- ``parts/``: one ``unit_#####.npz`` per finished unit while the run is going; removed at the end.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import pandas as pd

from agents.run_folder import EVAL_DIR
from wildfire import GameConfig, GameStates, config_from_dict
from wildfire.checks import check_count
from wildfire.files import atomic_save_npz, atomic_write_text, read_json, read_npz
from wildfire.scenario_identity import NOT_THE_GAME

from ..poa.intervals import standard_error
from .episodes import EpisodeStats, evaluate_unit, plan_units
from .folder_names import BASELINES_DIR, EPISODES_FILE, EVAL_FILE, PARTS_DIR, VALUES_FILE
from .hoeffding import return_range

EVAL_FORMAT = "wildfire-spoa/eval-v1"
VALUE_COLUMNS = ["x", "y", "mean", "std", "n", "se", "burnt_mean", "length_mean", "terminated_frac"]
_RESUME_KEYS = (
    "game",
    "policy",
    "episodes",
    "seed",
    "batch_size",
    "deterministic",
    "states",
    "reward",
    "start",
    "states_sha256",
)


def baseline_eval_folder(runs_root: str | Path, scenario: str, name: str) -> Path:
    """Where baseline ``name``'s evaluation on ``scenario`` lies in a runs folder."""
    return Path(runs_root) / scenario / BASELINES_DIR / name / EVAL_DIR


def unit_path(parts: Path, k: int) -> Path:
    """The file of finished unit ``k`` in an evaluation's ``parts/``."""
    return Path(parts) / f"unit_{k:05d}.npz"


def write_unit(parts: Path, k: int, st: EpisodeStats) -> None:
    """Unit ``k``'s outcomes into ``parts/``, atomically (rewriting a unit writes the same bytes)."""
    atomic_save_npz(
        unit_path(parts, k), returns=st.returns, burnt=st.burnt, length=st.length, terminated=st.terminated
    )


@runtime_checkable
class UnitRunner(Protocol):
    """Runs an evaluation's units elsewhere (a cluster); ``run_evaluation(workers=runner)``.

    ``job`` is ``(policy, cfg, centers, units, seed, deterministic, reward_agent)``; it yields
    ``(k, stats)`` as units finish, or ``(k, None)`` when it wrote the unit into ``parts`` itself
    (with ``write_unit``)."""

    def run_units(
        self, job: tuple, todo: list[int], parts: Path
    ) -> Iterator[tuple[int, EpisodeStats | None]]: ...


@dataclass
class EvalData:
    """A loaded evaluation folder."""

    folder: Path
    meta: dict[str, Any]
    returns: np.ndarray  # (S, M) float64
    burnt: np.ndarray
    length: np.ndarray
    terminated: np.ndarray
    centers: np.ndarray  # (S, 2)
    values: pd.DataFrame

    @property
    def config(self) -> GameConfig:
        return config_from_dict(self.meta["game"])

    @property
    def scenario(self) -> str:
        return str(self.meta["scenario"])


def value_table(centers: np.ndarray, returns: np.ndarray, burnt, length, terminated) -> pd.DataFrame:
    """``values.csv`` rows computed from the stored (float32) returns."""
    r = returns.astype(np.float64)
    n = r.shape[1]
    std = r.std(axis=1, ddof=1) if n > 1 else np.zeros(r.shape[0])
    return pd.DataFrame(
        {
            "x": centers[:, 0].astype(int),
            "y": centers[:, 1].astype(int),
            "mean": r.mean(axis=1),
            "std": std,
            "n": np.full(r.shape[0], n, dtype=int),
            "se": standard_error(r),
            "burnt_mean": burnt.mean(axis=1),
            "length_mean": length.mean(axis=1),
            "terminated_frac": terminated.mean(axis=1),
        }
    )


def _write_final(folder: Path, meta: dict, centers: np.ndarray, arrays: dict, extra_cols=None) -> None:
    returns32 = arrays["returns"].astype(np.float32)
    save = {
        "returns": returns32,
        "burnt": arrays["burnt"].astype(np.int16),
        "length": arrays["length"].astype(np.int16),
        "terminated": arrays["terminated"].astype(bool),
        "centers": centers.astype(np.int16),
    }
    if "source" in arrays:
        save["source"] = arrays["source"].astype(np.int16)
    atomic_save_npz(folder / EPISODES_FILE, **save)
    vt = value_table(centers, returns32, save["burnt"], save["length"], save["terminated"])
    for k, v in (extra_cols or {}).items():
        vt[k] = v
    atomic_write_text(folder / VALUES_FILE, vt.to_csv(index=False, float_format="%.6f"))
    meta = dict(meta, complete=True, finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
    atomic_write_text(folder / EVAL_FILE, json.dumps(meta, indent=2))


def run_evaluation(
    policy: object,
    cfg: GameConfig,
    out: str | Path,
    episodes: int,
    seed: int = 0,
    policy_info: dict[str, Any] | None = None,
    batch_size: int = 4096,
    deterministic: bool = False,
    centers: Sequence[tuple[int, int]] | None = None,
    progress: Callable[[int, int], None] | None = None,
    stop_after_units: int | None = None,
    extra_meta: dict[str, Any] | None = None,
    workers: int | UnitRunner = 1,
    reward_agent: int | None = None,
    starts: GameStates | None = None,
) -> Path:
    """Evaluate ``policy`` from every state of ``centers`` (default S0) into folder ``out``, resumably.
    With ``starts`` (full game states) the episodes start from those states instead, and
    ``centers`` (required, one per state) names the initial fire each was reached from.

    A folder with an unfinished run of the same settings is continued; one with other settings
    raises ``ValueError``. ``stop_after_units`` stops early (tests of resumption). ``workers > 1``
    runs units in that many forked processes; units carry their own random streams, so the
    numbers do not depend on ``workers``; a ``UnitRunner`` runs them where it puts them (a Ray
    cluster). ``reward_agent=i`` records agent i's own discounted return instead of the social
    one (``episodes.simulate``).
    """
    runner = workers if isinstance(workers, UnitRunner) else None
    if runner is None:
        check_count("workers", workers, 1)
    check_count("episodes", episodes, 1)
    out = Path(out)
    if starts is not None and (centers is None or len(centers) != len(starts)):
        raise ValueError(f"starts: {len(starts)} states need as many centers (their initial fires)")
    centers = [tuple(int(v) for v in c) for c in (cfg.initial_fire_centers() if centers is None else centers)]
    settings = {
        "policy": policy_info or {"type": "object", "name": type(policy).__name__},
        "episodes": int(episodes),
        "seed": int(seed),
        "batch_size": int(batch_size),
        "deterministic": bool(deterministic),
    }
    meta = _eval_meta(cfg, centers, settings, extra_meta, reward_agent, starts)
    if _open_folder(out, meta, policy, cfg):
        return out
    parts = out / PARTS_DIR
    parts.mkdir(exist_ok=True)
    units = plan_units(len(centers), int(episodes), int(batch_size))
    origin = centers if starts is None else starts  # what each unit's games start from
    job = (policy, cfg, origin, units, seed, deterministic, reward_agent)
    if not _run_units(job, parts, workers, runner, progress, stop_after_units):
        return out
    arrays = _gather_units(parts, units, len(centers), int(episodes))
    _write_final(out, meta, np.asarray(centers), arrays)
    shutil.rmtree(parts, ignore_errors=True)
    _record_replays(policy, cfg, out)
    return out


def _eval_meta(
    cfg: GameConfig,
    centers: list[tuple[int, ...]],
    settings: dict[str, Any],
    extra_meta: dict[str, Any] | None,
    reward_agent: int | None,
    starts: GameStates | None,
) -> dict[str, Any]:
    """The ``eval.json`` of a run not yet started, as JSON reads it back (tuples as lists);
    ``settings`` holds its policy, episodes, seed, batch size and ``deterministic``."""
    meta = {
        "format": EVAL_FORMAT,
        "scenario": cfg.name,
        "game": cfg.to_dict(),
        **settings,
        "gamma": cfg.gamma,
        "return_range": return_range(cfg),
        "states": [list(c) for c in centers],
        "complete": False,
        **(extra_meta or {}),
    }
    if reward_agent is not None:
        meta["reward"] = f"agent{int(reward_agent)}"
    if starts is not None:
        meta["start"], meta["states_sha256"] = "states", starts.sha256()
    return json.loads(json.dumps(meta))  # normalise tuples to lists for comparison


def _open_folder(out: Path, meta: dict[str, Any], policy: object, cfg: GameConfig) -> bool:
    """Start or continue the evaluation in ``out`` (setting ``meta["started"]``); True when it is
    already finished. Refuses a folder holding an evaluation with other settings."""
    mpath = out / EVAL_FILE
    if not mpath.exists():
        out.mkdir(parents=True, exist_ok=True)
        meta["started"] = time.strftime("%Y-%m-%dT%H:%M:%S")
        atomic_write_text(mpath, json.dumps(meta, indent=2))
        return False
    from .policies import policy_identity

    old = read_json(mpath)
    same = lambda k, a, b: policy_identity(a or {}) == policy_identity(b) if k == "policy" else a == b  # noqa: E731
    diff = [k for k in _RESUME_KEYS if not same(k, old.get(k), meta.get(k))]
    if old.get("format") != EVAL_FORMAT or diff:
        raise ValueError(
            f"{out} holds an evaluation with other settings ({', '.join(diff) or 'format'} differ): "
            "choose another --out or delete it"
        )
    if old.get("complete"):
        if old.get("policy") != meta["policy"]:  # the same run, its folder moved: record where it is now
            atomic_write_text(mpath, json.dumps(old | {"policy": meta["policy"]}, indent=2))
        _record_replays(policy, cfg, out)
        return True
    meta["started"] = old.get("started")
    return False


def _run_units(
    job: tuple,
    parts: Path,
    workers: int | UnitRunner,
    runner: UnitRunner | None,
    progress: Callable[[int, int], None] | None,
    stop_after_units: int | None,
) -> bool:
    """Run the units of ``job`` not yet in ``parts`` (the first ``stop_after_units`` of them if
    given), saving each; whether every unit is done."""
    units = job[3]
    todo = [k for k in range(len(units)) if not unit_path(parts, k).exists()]
    n_done = len(units) - len(todo)
    if stop_after_units is not None:
        todo = todo[:stop_after_units]
    for k, st in _unit_results(job, todo, parts, workers, runner):
        if st is not None:
            write_unit(parts, k, st)
        n_done += 1
        if progress is not None:
            progress(n_done, len(units))
    return stop_after_units is None or n_done >= len(units)


def _unit_results(
    job: tuple, todo: list[int], parts: Path, workers: int | UnitRunner, runner: UnitRunner | None
) -> Iterator[tuple[int, EpisodeStats | None]]:
    """``(k, stats)`` of units ``todo`` as they finish: on the runner, in this process, or in forked workers."""
    if runner is not None:
        return runner.run_units(job, todo, parts)
    if workers == 1 or len(todo) <= 1:
        return ((k, job_unit(job, k)) for k in todo)
    return _run_units_in_processes(job, todo, workers)


def _gather_units(parts: Path, units: list, s: int, m: int) -> dict[str, np.ndarray]:
    """The (S, M) outcome arrays assembled from the finished units in ``parts``."""
    arrays = {
        "returns": np.zeros((s, m)),
        "burnt": np.zeros((s, m), np.int16),
        "length": np.zeros((s, m), np.int16),
        "terminated": np.zeros((s, m), bool),
    }
    for k, u in enumerate(units):
        z = read_npz(unit_path(parts, k), tuple(arrays))
        for name, arr in arrays.items():
            arr[list(u.states), u.e0 : u.e1] = z[name].reshape(len(u.states), u.e1 - u.e0)
    return arrays


def _record_replays(policy: object, cfg: GameConfig, out: Path) -> None:
    """The replays of a finished evaluation, unless it has them (a pass of its own: ``evaluation.montecarlo.replays``)."""
    from .replays import ensure_replays

    ensure_replays(policy, cfg, out)


_WORKER_JOB: tuple | None = None  # set in the parent before forking; read by the workers


def _init_worker() -> None:
    """Once per worker process: one torch and one BLAS thread (the workers are the parallelism)."""
    from agents.kernels.threads import limit_threads

    limit_threads(1)


def job_unit(job: tuple, k: int) -> EpisodeStats:
    """Unit ``k`` of a ``UnitRunner`` job (see there)."""
    policy, cfg, centers, units, seed, deterministic, reward_agent = job
    return evaluate_unit(policy, cfg, centers, units[k], seed, deterministic, reward_agent=reward_agent)


def _worker_unit(k: int):
    return k, job_unit(_WORKER_JOB, k)


def _run_units_in_processes(job: tuple, todo: list[int], workers: int):
    """Yield ``(k, stats)`` for units ``todo`` as forked workers finish them; ``job`` is
    ``(policy, cfg, centers, units, seed, deterministic, reward_agent)``."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    global _WORKER_JOB
    _WORKER_JOB = job
    try:
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=mp.get_context("fork"), initializer=_init_worker
        ) as ex:
            futures = [ex.submit(_worker_unit, k) for k in todo]
            try:
                for f in as_completed(futures):
                    yield f.result()
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
    finally:
        _WORKER_JOB = None


def load_evaluation(folder: str | Path) -> EvalData:
    """Load a finished evaluation folder; clear errors for missing, unfinished or foreign folders."""
    folder = Path(folder)
    mpath = folder / EVAL_FILE
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such evaluation folder")
    if not mpath.exists():
        raise FileNotFoundError(f"{folder} is not an evaluation folder: it has no {EVAL_FILE}")
    meta = read_json(mpath)
    if not isinstance(meta, dict) or meta.get("format") != EVAL_FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{mpath}: format = {got!r}, expected {EVAL_FORMAT!r}")
    if not meta.get("complete") or not (folder / EPISODES_FILE).exists():
        raise ValueError(f"{folder}: the evaluation is not finished (rerun the same command to resume it)")
    arrs = read_npz(folder / EPISODES_FILE, ("returns", "burnt", "length", "terminated", "centers"))
    values = pd.read_csv(folder / VALUES_FILE)
    return EvalData(
        folder,
        meta,
        arrs["returns"].astype(np.float64),
        arrs["burnt"],
        arrs["length"],
        arrs["terminated"],
        arrs["centers"].astype(int),
        values,
    )


def game_key(meta_game: dict, ignore: Sequence[str] = ()) -> dict:
    """The game's dynamics and layout, without its reward setting (social returns ignore it) and
    without the fields named in ``ignore`` (e.g. ``name`` and ``altruism_weight`` for an MMDP run
    shared by every altruism weight)."""
    drop = (*NOT_THE_GAME, *ignore)
    return {k: v for k, v in meta_game.items() if k not in drop}


def combine_evaluations(folders: Sequence[str | Path], mode: str, out: str | Path) -> Path:
    """Per state, keep the run with the highest (``best``) or lowest (``worst``) mean return.

    The optimum is a max over policies and the worst equilibrium a min over equilibria, so several
    seeds tighten both; note that a max/min of noisy means is biased upwards/downwards by the noise.
    """
    if mode not in ("best", "worst"):
        raise ValueError(f"mode = {mode!r} is invalid: 'best' or 'worst'")
    if not folders:
        raise ValueError("combine_evaluations needs at least one evaluation folder")
    evs = [load_evaluation(f) for f in folders]
    first = evs[0]
    for e in evs[1:]:
        if game_key(e.meta["game"]) != game_key(first.meta["game"]):
            raise ValueError(f"{e.folder} and {first.folder} evaluate different games")
        if not np.array_equal(e.centers, first.centers) or e.returns.shape != first.returns.shape:
            raise ValueError(f"{e.folder} and {first.folder} have different states or episode counts")
    means = np.stack([e.returns.mean(axis=1) for e in evs])  # (R, S)
    pick = means.argmax(axis=0) if mode == "best" else means.argmin(axis=0)
    rows = np.arange(first.returns.shape[0])
    arrays = {
        name: np.stack([getattr(e, name) for e in evs])[pick, rows]
        for name in ("returns", "burnt", "length", "terminated")
    }
    arrays["source"] = pick
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(first.meta)
    meta.update(
        policy={
            "type": "combined",
            "name": f"{mode} of {len(evs)}",
            "setting": first.meta["policy"].get("setting"),
        },
        mode=mode,
        sources=[{"folder": str(e.folder), "policy": e.meta["policy"]} for e in evs],
    )
    _write_final(out, meta, first.centers, arrays, extra_cols={"source": pick})
    return out
