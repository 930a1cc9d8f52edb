"""``wildfire-spoa states --mg RUN --mmdp RUN --states N --episodes M --out DIR``: sPoA at
states visited mid-fire, not only at the initial fires.

Samples N live states from episodes that start from d0, played by the MG team and by the MMDP team
(``--sources``), at the steps ``--steps`` (``evaluation.states.sampling``), keeps them exactly
(grid, burnt trees, agent positions, step count) and Monte Carlo evaluates both joint policies M
times from each (``evaluation.montecarlo.store.run_evaluation`` with full-state starts: batched units, resumable
``parts/``, ``--workers`` processes). Critical states are those whose sPoA lies significantly above
the scenario's ePoA (``evaluation.states.poa``; ``--reference``).

Writes into ``--out``: ``states.json`` (settings), ``states.npz`` (``trees`` uint8 (K, n, n),
``positions`` int32 (K, N, 2), ``t`` int32 (K,), ``origin`` int16 (K, 2) the episode's initial fire,
``source`` int8 (K,) 0 mg / 1 mmdp, ``episode`` int32 (K,)), ``mg/`` and ``mmdp/`` (evaluation
folders, ``evaluation.montecarlo.store``), ``spoa_states.csv`` (``HEAD_COLUMNS``: ``id, t, source, v_mg,
v_mmdp, spoa, ci_low, ci_high``; then the initial fire, standard errors, ``p_critical``,
``critical``, and the descriptors of ``state_features.descriptors``) and ``spoa_states.json``
(ePoA, its reference, the summary). Rerun the same command to resume a killed run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from agents.help_format import DefaultsHelpFormatter
from agents.kernels.threads import limit_threads
from agents.run_folder import EVAL_DIR
from wildfire import GameConfig
from wildfire.checks import MAX_BOOTSTRAP, check_episodes, check_int, seed_arg
from wildfire.files import atomic_save_npz, atomic_write_text, check_writable, read_json, read_npz

from ..montecarlo.policies import build_policy, check_policy_spec
from ..montecarlo.store import EvalData, game_key, load_evaluation, run_evaluation
from ..poa.spoa import check_pair, json_safe
from .features import descriptor_names, descriptors
from .poa import state_spoa
from .sampling import SOURCES, SampledStates, from_arrays, sample_states

STATES_FORMAT = "wildfire-spoa/states-v1"
REFERENCES = ("auto", "initial", "step0")
DEFAULT_STEPS = "0,5,10,20,30,45"
HEAD_COLUMNS = ["id", "t", "source", "v_mg", "v_mmdp", "spoa", "ci_low", "ci_high"]
_SETTINGS = ("mg", "mmdp", "states", "steps", "sources", "seed", "episodes", "batch_size", "game")


def parse_steps(text: str, horizon: int) -> list[int]:
    """``"0,5,10"`` -> [0, 5, 10]: distinct steps in ``0..horizon - 1``."""
    try:
        steps = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        steps = []
    if not steps or len(set(steps)) != len(steps) or min(steps) < 0 or max(steps) >= horizon:
        raise ValueError(f"--steps = {text!r} is invalid: distinct integers in 0..{horizon - 1}, 'a,b,c'")
    return sorted(steps)


def parse_sources(text: str) -> list[str]:
    """``"mg,mmdp"`` -> the teams whose episodes give the states."""
    src = [v.strip() for v in text.split(",") if v.strip()]
    if not src or len(set(src)) != len(src) or any(s not in SOURCES for s in src):
        raise ValueError(f"--sources = {text!r} is invalid: one or both of {list(SOURCES)}, comma-separated")
    return src


def load_pair(mg_spec: str, mmdp_spec: str) -> tuple[tuple[GameConfig, dict], tuple[GameConfig, dict]]:
    """Check the two run folders (an MG run and an MMDP run of one game) before any work."""
    mg = check_policy_spec(mg_spec, None)
    mm = check_policy_spec(mmdp_spec, None)
    if mg[1]["setting"] != "mg":
        raise ValueError(f"--mg {mg_spec} holds a {mg[1]['setting']!r} run: an MG run is needed")
    if mm[1]["setting"] != "mmdp":
        raise ValueError(f"--mmdp {mmdp_spec} holds a {mm[1]['setting']!r} run: an MMDP run is needed")
    if game_key(mg[0].to_dict()) != game_key(mm[0].to_dict()):
        raise ValueError(f"--mg {mg_spec} and --mmdp {mmdp_spec} were trained on different games")
    return mg, mm


def initial_reference(mg_spec: str, mmdp_spec: str) -> tuple[EvalData, EvalData] | None:
    """The runs' finished initial-state evaluations (``<run>/eval``) when both exist and pair."""
    try:
        mg, mm = load_evaluation(Path(mg_spec) / EVAL_DIR), load_evaluation(Path(mmdp_spec) / EVAL_DIR)
        check_pair(mg, mm)
    except (ValueError, FileNotFoundError):
        return None
    return mg, mm


def _settings(args: argparse.Namespace, cfg: GameConfig, infos: tuple[dict, dict]) -> dict:
    return json.loads(
        json.dumps(
            {
                "format": STATES_FORMAT,
                "mg": infos[0],
                "mmdp": infos[1],
                "states": args.states,
                "steps": args.steps,
                "sources": args.sources,
                "seed": args.seed,
                "episodes": args.episodes,
                "batch_size": args.batch_size,
                "game": cfg.to_dict(),
            }
        )
    )


def prepare_states(out: Path, meta: dict, policies: dict, cfg: GameConfig, say=print) -> SampledStates:
    """The sampled states of ``out`` (loaded on a resume, else sampled and written)."""
    mpath, spath = out / "states.json", out / "states.npz"
    if mpath.exists():
        old = read_json(mpath)
        diff = [k for k in _SETTINGS if old.get(k) != meta.get(k)]
        if old.get("format") != STATES_FORMAT or diff:
            raise ValueError(
                f"{out} holds a states evaluation with other settings ({', '.join(diff) or 'format'} "
                "differ): choose another --out or delete it"
            )
        if spath.exists():
            sampled = from_arrays(read_npz(spath))
            if sampled.states.sha256() == old.get("states_sha256"):
                say(f"resuming: {len(sampled)} states from {spath}")
                return sampled
    src = {k: v for k, v in policies.items() if k in meta["sources"]}
    sampled, notes = sample_states(src, cfg, meta["states"], meta["steps"], seed=meta["seed"])
    for note in notes:
        say(f"note: {note}")
    atomic_save_npz(spath, **sampled.arrays())
    meta = dict(meta, states_sha256=sampled.states.sha256(), n_sampled=len(sampled), notes=notes)
    atomic_write_text(mpath, json.dumps(meta, indent=2))
    say(f"sampled {len(sampled)} states -> {spath}")
    return sampled


def states_table(cfg: GameConfig, sampled: SampledStates, mg: EvalData, mm: EvalData, ref, args) -> tuple:
    """``spoa_states.csv``'s table and the summary for ``spoa_states.json``."""
    kw = {"n_boot": args.bootstrap, "level": args.level, "seed": args.seed}
    if ref is not None:
        table, summary = state_spoa(mg.returns, mm.returns, ref[0].returns, ref[1].returns, **kw)
    else:
        table, summary = state_spoa(mg.returns, mm.returns, ref_rows=sampled.states.t == 0, **kw)
    table["id"] = np.arange(len(sampled))
    table["t"] = sampled.states.t.astype(int)
    table["source"] = [SOURCES[s] for s in sampled.source]
    table["origin_x"], table["origin_y"] = sampled.origin[:, 0], sampled.origin[:, 1]
    table["episode"] = sampled.episode
    rest = [
        "origin_x",
        "origin_y",
        "episode",
        *[c for c in table.columns if c not in HEAD_COLUMNS and c not in ("origin_x", "origin_y", "episode")],
    ]
    desc = descriptors(cfg, sampled.states).drop(columns=["t"])
    return table[HEAD_COLUMNS + rest].join(desc), summary


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="wildfire-spoa states",
        description=__doc__.split("\n\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    ap.add_argument("--mg", required=True, help="run folder of the MG (equilibrium) team")
    ap.add_argument("--mmdp", required=True, help="run folder of the MMDP (optimal) team")
    ap.add_argument("--states", type=int, required=True, help="N, states to sample")
    ap.add_argument("--episodes", type=int, required=True, help="M, Monte Carlo episodes per state and team")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--steps", default=DEFAULT_STEPS, help="steps at which states are kept, 'a,b,c'")
    ap.add_argument("--sources", default="mg,mmdp", help="teams whose episodes give the states")
    ap.add_argument(
        "--seed", type=seed_arg, default=0, help="seed of the sampling, the evaluation and the bootstrap"
    )
    ap.add_argument("--batch-size", type=int, default=4096, help="games stepped together")
    ap.add_argument("--workers", type=int, default=1, help="processes running evaluation units")
    ap.add_argument(
        "--reference",
        choices=REFERENCES,
        default="auto",
        help="ePoA of the critical test: initial (the runs' <run>/eval evaluations), step0 (the sampled "
        "states at step 0, drawn from d0), auto (initial when both are finished, else step0)",
    )
    ap.add_argument("--bootstrap", type=int, default=1000, help="bootstrap replicates")
    ap.add_argument("--level", type=float, default=0.95, help="level of the CIs")
    ap.add_argument("--quiet", action="store_true")
    return ap


def check_args(args: argparse.Namespace) -> tuple:
    """Every flag checked before work: the run pair, the config, and the ePoA reference."""
    for flag in ("states", "batch_size", "workers"):
        check_int(f"--{flag.replace('_', '-')}", getattr(args, flag), 1)
    check_episodes("--episodes", args.episodes)
    check_int("--bootstrap", args.bootstrap, 1, MAX_BOOTSTRAP)
    if not 0 < args.level < 1:
        raise ValueError(f"--level = {args.level} is invalid: in (0, 1)")
    args.sources = parse_sources(args.sources)
    mg, mm = load_pair(args.mg, args.mmdp)
    args.steps = parse_steps(args.steps, mg[0].horizon)
    ref = initial_reference(args.mg, args.mmdp) if args.reference in ("auto", "initial") else None
    if args.reference == "initial" and ref is None:
        raise ValueError(
            f"--reference initial: {args.mg}/eval and {args.mmdp}/eval are not both finished evaluations "
            "of the same states (wildfire-spoa evaluate --policy RUN)"
        )
    if ref is None and 0 not in args.steps:
        raise ValueError(
            f"--steps = {args.steps} has no step 0: the ePoA reference needs states from d0 "
            "(add 0) or finished initial-state evaluations (--reference initial)"
        )
    check_writable(args.out, "--out", create=False)  # made by prepare_states
    return mg, mm, ref


def main(argv: list[str] | None = None, stop_after_units: int | None = None) -> int:
    """Console entry point; returns the exit status. ``stop_after_units`` (tests) interrupts the
    Monte Carlo part after that many units per team."""
    args = build_parser().parse_args(argv)
    limit_threads(1)
    try:
        (mg_cfg, mg_info), (mm_cfg, mm_info), ref = check_args(args)
        out = Path(args.out)
        meta = _settings(args, mg_cfg, (mg_info, mm_info))
        policies = {"mg": build_policy(args.mg, mg_cfg), "mmdp": build_policy(args.mmdp, mm_cfg)}
        say = (lambda *a, **k: None) if args.quiet else print
        sampled = prepare_states(out, meta, policies, mg_cfg, say)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    origin = [tuple(int(v) for v in c) for c in sampled.origin]
    evs = {}
    for team, cfg, info in (("mg", mg_cfg, mg_info), ("mmdp", mm_cfg, mm_info)):
        say(
            f"evaluating the {team} team from {len(sampled)} states x {args.episodes} episodes -> {out / team}"
        )

        def progress(i: int, n: int) -> None:
            if i == n or i % max(1, n // 10) == 0:
                say(f"  unit {i}/{n}", flush=True)

        try:
            run_evaluation(
                policies[team],
                cfg,
                out / team,
                args.episodes,
                seed=args.seed,
                policy_info=info,
                batch_size=args.batch_size,
                centers=origin,
                progress=progress,
                workers=args.workers,
                stop_after_units=stop_after_units,
                starts=sampled.states,
            )
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        try:
            evs[team] = load_evaluation(out / team)
        except ValueError:
            say(f"stopped before the {team} evaluation finished: rerun the same command to resume")
            return 1
    table, summary = states_table(mg_cfg, sampled, evs["mg"], evs["mmdp"], ref, args)
    atomic_write_text(out / "spoa_states.csv", table.to_csv(index=False, float_format="%.6f"))
    info = {"summary": summary, "descriptors": descriptor_names(mg_cfg), "settings": meta}
    atomic_write_text(out / "spoa_states.json", json.dumps(json_safe(info), indent=2, allow_nan=False))
    say(
        f"{len(table)} states: sPoA median {np.median(table.spoa):.3f}, ePoA {summary['epoa']:.3f} "
        f"({summary['reference']}); {summary['n_critical']} critical (BH, FDR 5%) -> {out / 'spoa_states.csv'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
