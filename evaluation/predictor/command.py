"""``wildfire-spoa predictor fit|predict``: a learned sPoA warning, from a game state to
V_MG, V_MMDP and sPoA without Monte Carlo.

``fit --states DIR [DIR ...] --out MODEL``: trains the CNNs of ``predictor_model`` (CPU, one thread,
fixed seeds, ``--ensemble`` members; the log-sPoA loss weighted by each state's Monte Carlo noise)
on the states of ``evaluation.states.evaluate`` folders, of ``--train-states`` folders (training only: many
states with few episodes each) and, with ``--initial-mg/--initial-mmdp``, initial-state
evaluations. A fixed-seed share of the initial fires of the ``--states`` folders
(``--test-fraction``) is held out with every state reached from them in any folder
(``predictor_metrics.group_split``); on their ``--states`` rows ``metrics.json`` reports, against
the Monte Carlo answer, sPoA's MAE, Spearman correlation and the recall and precision of critical
states (predicted sPoA above ePoA), for the predictor and two baselines: a descriptor-only ridge
model, and (V_MMDP only) the MMDP run's own SB3 critic. ``--folds K`` cross-validates by fire
instead: each fire is held out once, the metrics pool the K folds' held-out predictions (with each
fold's scores beside them), and the saved predictor is a last fit on every fire. A killed ``--folds``
fit resumes: each finished fold's held-out rows are kept in ``MODEL/folds/`` under a key of the data
and the settings, and a rerun with the same key skips that fold. ``--workers``
trains members in parallel. ``--train-fire-fraction F`` trains on a fixed-seed share F of the
training fires only (the held-out rows unchanged; the shares of smaller F nest in those of larger):
fits at several F are the predictor's learning curve. ``heldout.csv`` lists every held-out state
with all predictions; ``metrics.json``'s ``spoa_error_budget`` compares the predictor's log-sPoA
error with the largest one that a Spearman of ``TARGET_SPEARMAN`` allows on these answers.

``predict --model MODEL --states FILE.npz --out FILE.csv``: sPoA, V_MG and V_MMDP of the states
of a ``states.npz`` (``trees``, ``positions``, ``t``). In Python: ``predict_spoa(MODEL, states)``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from agents.help_format import DefaultsHelpFormatter
from agents.kernels.threads import limit_threads
from agents.learners.model_state import has_state
from wildfire import GameConfig, GameStates
from wildfire.checks import check_int, seed_arg
from wildfire.files import atomic_write_text, check_writable, read_npz

from ..montecarlo.hoeffding import return_range
from ..montecarlo.store import EvalData, game_key, load_evaluation
from ..poa.spoa import check_pair, json_safe
from ..states.features import state_planes
from .data import (
    DescriptorLinear,
    StateData,
    critic_values,
    initial_data,
    load_states_folder,
    usable,
)
from .metrics import error_budget, group_folds, group_split, mae, scores, spearman, spearman_ceiling
from .model import SpoaPredictor, build_net, flush_denormals, load_predictor, save_predictor

ARCH = {"c1": 16, "c2": 32, "hidden": 64, "dropout": 0.5}
# AdamW (weight decay decoupled from the gradient) and the dropout above: without them the network
# memorises its training fires, and scores worse on fires it never saw
LR, WEIGHT_DECAY, PATIENCE = 2e-3, 0.05, 25
VAL_FRACTION = 0.15  # share of the training fires held back for early stopping
TARGET_SPEARMAN = 0.9  # the held-out ranking a live warning needs; metrics.json prices it as an error


def spoa_weights(data: StateData) -> np.ndarray:
    """Per-state weights of the log-sPoA loss, ``1 / (se^2 + median se^2)`` (mean 1): the Monte
    Carlo noise of a ratio of small values (a fire nearly out) must not dominate the fit."""
    if data.se_log_spoa is None:
        return np.ones(len(data))
    v = np.asarray(data.se_log_spoa, float) ** 2
    ok = np.isfinite(v)
    if not ok.any():
        return np.ones(len(v))
    w = np.where(ok, 1.0 / (np.where(ok, v, 0.0) + np.median(v[ok]) + 1e-12), 0.0)
    return w / w.mean()


def train_net(cfg: GameConfig, data: StateData, seed: int, epochs: int, val_fraction: float = VAL_FRACTION):
    """Fit the network on ``data`` with early stopping on a held-back share of its initial fires
    (the same share for every ``seed``); returns the network (best validation epoch) and a log."""
    with flush_denormals():
        return _train_net(cfg, data, seed, epochs, val_fraction)


def _train_net(cfg: GameConfig, data: StateData, seed: int, epochs: int, val_fraction: float = VAL_FRACTION):
    torch.manual_seed(seed)
    x = torch.from_numpy(state_planes(cfg, data.states))
    y = torch.from_numpy(data.targets(cfg))
    val = group_split(data.origin, val_fraction, 1) if len(np.unique(data.origin, axis=0)) > 2 else None
    tr = np.flatnonzero(~val) if val is not None else np.arange(len(data))
    va = np.flatnonzero(val) if val is not None else tr
    scale = y[tr].var(dim=0) + 1e-6  # each target's loss in units of its variance
    w = torch.ones(len(data), 3)
    w[:, 2] = torch.from_numpy(spoa_weights(data)).float()
    net = build_net(cfg, ARCH)
    opt = torch.optim.AdamW(net.parameters(), lr=LR, weight_decay=WEIGHT_DECAY)
    gen = torch.Generator().manual_seed(seed)
    best, best_state, log, patience = float("inf"), None, [], 0
    for _ in range(epochs):
        net.train()
        perm = torch.from_numpy(tr)[torch.randperm(len(tr), generator=gen)]
        for b0 in range(0, len(perm), 64):
            idx = perm[b0 : b0 + 64]
            loss = (w[idx] * (net(x[idx]) - y[idx]) ** 2 / scale).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            v = float((w[va] * (net(x[va]) - y[va]) ** 2 / scale).mean())
        log.append(v)
        if v < best - 1e-6:
            best, best_state, patience = v, {k: t.clone() for k, t in net.state_dict().items()}, 0
        else:
            patience += 1
            if patience >= PATIENCE:
                break
    net.load_state_dict(best_state)
    return net.eval(), {"epochs_run": len(log), "best_epoch": int(np.argmin(log)) + 1, "val_loss": best}


def _train_member(job: tuple) -> tuple[dict, dict]:
    limit_threads(1)
    net, log = train_net(*job)
    return net.state_dict(), log


def train_members(cfg: GameConfig, data: StateData, seeds: list[int], epochs: int, workers: int = 1) -> list:
    """``[(net, log)]``, one ``train_net`` per seed; with ``workers > 1`` in forked processes
    (one thread each, so the weights are those of the serial run)."""
    if workers <= 1 or len(seeds) == 1:
        return [train_net(cfg, data, s, epochs) for s in seeds]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=min(workers, len(seeds)), mp_context=mp.get_context("fork")) as ex:
        done = list(ex.map(_train_member, [(cfg, data, s, epochs) for s in seeds]))
    out = []
    for state, log in done:
        net = build_net(cfg, ARCH)
        net.load_state_dict(state)
        out.append((net.eval(), log))
    return out


def initial_pair(args: argparse.Namespace) -> tuple[EvalData, EvalData] | None:
    """The ``--initial-mg`` and ``--initial-mmdp`` evaluations, checked as ``spoa`` checks its pair
    (one game, the same states, not swapped); None when not given."""
    if not args.initial_mg:
        return None
    mg, mm = load_evaluation(args.initial_mg), load_evaluation(args.initial_mmdp)
    check_pair(mg, mm)
    return mg, mm


def fit_data(args: argparse.Namespace) -> tuple[GameConfig, dict, StateData, int]:
    """The game, the scored folder's settings, every usable row of the fit's sources, and how many
    rows were dropped as non-finite."""
    folders = [load_states_folder(f) for f in args.states]
    folders += [load_states_folder(f, scored=False) for f in args.train_states]
    cfg, info = folders[0][1], folders[0][2]
    for _, c, _ in folders[1:]:
        if game_key(c.to_dict()) != game_key(cfg.to_dict()):
            raise ValueError("--states/--train-states: the folders hold states of different games")
    parts = [f[0] for f in folders]
    initial = initial_pair(args)
    if initial is not None:
        parts.append(initial_data(cfg, *initial))
    data = StateData.concat(parts)
    ok = usable(data)
    return cfg, info, data.take(ok), int((~ok).sum())


def heldout_splits(data: StateData, folds: int | None, test_fraction: float, seed: int) -> list:
    """``[(train rows, scored held-out rows)]``: one split holding out ``test_fraction`` of the
    scored rows' initial fires, or ``folds`` splits holding out each fire once. A held-out fire's
    states are never trained on, in whatever folder they lie."""
    fires = data.origin[data.scored]
    if folds:
        fold = group_folds(fires, folds, seed)
    else:
        fold = np.where(group_split(fires, test_fraction, seed), 0, -1)
    fold_of = {tuple(c): int(f) for c, f in zip(fires.tolist(), fold.tolist(), strict=True)}
    row = np.array([fold_of.get(tuple(c), -1) for c in data.origin.tolist()])
    return [(row != k, (row == k) & data.scored) for k in range(folds or 1)]


def thin_fires(data: StateData, rows: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """``rows`` (a bool mask) kept for a fixed-seed share ``fraction`` of their initial fires only;
    with one seed, the fires kept at a smaller share are among those kept at a larger one."""
    if fraction >= 1:
        return rows
    idx = np.flatnonzero(rows)
    out = np.zeros(len(rows), bool)
    out[idx[~group_split(data.origin[idx], 1 - fraction, seed)]] = True
    return out


def heldout_rows(te: StateData, pred: dict, lin: np.ndarray, cfg: GameConfig, fold: int) -> pd.DataFrame:
    """``heldout.csv``'s rows of one split: the Monte Carlo answer and every prediction."""
    return pd.DataFrame(
        {
            "fold": fold,
            "t": te.states.t,
            "origin_x": te.origin[:, 0],
            "origin_y": te.origin[:, 1],
            "v_mg": te.v_mg,
            "v_mmdp": te.v_mmdp,
            "spoa": te.spoa,
            "critical": te.critical,
            "se_log_spoa": np.nan if te.se_log_spoa is None else te.se_log_spoa,
            "pred_v_mg": pred["v_mg"],
            "pred_v_mmdp": pred["v_mmdp"],
            "pred_spoa": pred["spoa"],
            "linear_spoa": np.exp(lin[:, 2]),
            "linear_v_mmdp": lin[:, 1] * return_range(cfg),
        }
    )


def heldout_metrics(rows: pd.DataFrame, epoa: float) -> dict:
    """``metrics.json``'s accuracy of the predictor and the baselines on held-out rows, and the
    Spearman ceiling that the Monte Carlo noise of their answers allows."""

    def mc(col: str, truth: str) -> dict:
        return {"mae": mae(rows[col], rows[truth]), "spearman": spearman(rows[col], rows[truth])}

    out = {
        "spoa": {
            "predictor": scores(rows.pred_spoa, rows.spoa, rows.critical, epoa),
            "descriptor_linear": scores(rows.linear_spoa, rows.spoa, rows.critical, epoa),
        },
        "v_mmdp": {
            "predictor": mc("pred_v_mmdp", "v_mmdp"),
            "descriptor_linear": mc("linear_v_mmdp", "v_mmdp"),
        },
        "v_mg": {"predictor": mc("pred_v_mg", "v_mg")},
    }
    out["spoa_spearman_ceiling"] = _ceiling(rows)
    log_mc = np.log(rows.spoa.to_numpy(float))
    out["spoa_error_budget"] = {
        "target_spearman": TARGET_SPEARMAN,
        "allowed_log_error_sd": error_budget(log_mc, TARGET_SPEARMAN),
        "predictor_log_error_sd": float(np.std(np.log(rows.pred_spoa.to_numpy(float)) - log_mc)),
    }
    out["v_mmdp"]["mmdp_critic"] = mc("critic_v_mmdp", "v_mmdp") if "critic_v_mmdp" in rows else None
    # by the step the state was taken at: how well the ordering holds as a fire grows
    out["spoa_by_step"] = [
        {
            "t": int(t),
            "states": int(len(g)),
            "spearman": spearman(g.pred_spoa, g.spoa),
            "mae": mae(g.pred_spoa, g.spoa),
            "spearman_ceiling": _ceiling(g),
        }
        for t, g in rows.groupby("t")
    ]
    return out


def _ceiling(rows: pd.DataFrame) -> float:
    return spearman_ceiling(np.log(rows.spoa.to_numpy(float)), rows.se_log_spoa.to_numpy(float))


def fold_key(cfg: GameConfig, data: StateData, settings: dict) -> str:
    """SHA-256 of the fit's rows (states, targets, groups, scored flags) and its settings: a kept
    fold is reused only by a fit of the same data and settings."""
    h = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode())
    for a in (
        data.states.trees,
        data.states.positions,
        data.states.t,
        data.targets(cfg),
        data.origin,
        data.scored,
    ):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def kept_fold(out: Path, k: int, key: str) -> pd.DataFrame | None:
    """Fold ``k``'s held-out rows from an earlier fit with this ``key``; None when there are none."""
    meta, rows = out / "folds" / f"fold{k}.json", out / "folds" / f"fold{k}.csv"
    if not (meta.exists() and rows.exists()):
        return None
    m = json.loads(meta.read_text())
    if m.get("key") != key:
        return None
    kept = pd.read_csv(rows)
    return kept if len(kept) == m.get("rows") else None


def keep_fold(out: Path, k: int, key: str, rows: pd.DataFrame) -> None:
    """Write fold ``k``'s held-out rows, then the key that marks them finished (both atomically;
    an older key goes first, so that it never vouches for rows of another fit)."""
    (out / "folds").mkdir(parents=True, exist_ok=True)
    (out / "folds" / f"fold{k}.json").unlink(missing_ok=True)
    atomic_write_text(out / "folds" / f"fold{k}.csv", rows.to_csv(index=False))
    atomic_write_text(out / "folds" / f"fold{k}.json", json.dumps({"key": key, "rows": int(len(rows))}))


def fit_config(args: argparse.Namespace, epoa: float, dropped: int) -> dict:
    """What a fit records of its settings and sources in the saved predictor."""
    return {
        "arch": ARCH,
        "epoa": epoa,
        "seed": args.seed,
        "folds": args.folds,
        "test_fraction": None if args.folds else args.test_fraction,
        "dropped_non_finite": dropped,
        "train_fire_fraction": args.train_fire_fraction,
        "sources": [str(f) for f in args.states],
        "train_only_sources": [str(f) for f in args.train_states],
        "initial": [args.initial_mg, args.initial_mmdp] if args.initial_mg else None,
    }


def fit_metrics(
    rows: pd.DataFrame, fold_fires: list, epoa: float, folds: int | None, share: float, train_rows: int
) -> dict:
    """``metrics.json``: the held-out accuracy (``heldout_metrics``) with the fit's counts, and per
    fold when cross-validated."""
    metrics = {
        "heldout_states": int(len(rows)),
        "heldout_fires": sum(len(f) for f in fold_fires),
        "train_states": train_rows,
        "epoa": epoa,
        "folds": folds,
        "train_fire_fraction": share,
        **heldout_metrics(rows, epoa),
    }
    if folds:
        per = [
            scores(r.pred_spoa, r.spoa, r.critical, epoa) | {"fold": k, "fires": len(fold_fires[k])}
            for k, r in rows.groupby("fold")
        ]
        rho = np.array([f["spearman"] for f in per])
        metrics |= {
            "per_fold": per,
            "spearman_fold_mean": float(np.nanmean(rho)),
            "spearman_fold_sd": float(np.nanstd(rho, ddof=1)),
        }
    return metrics


def _fold(
    args: argparse.Namespace,
    cfg,
    data,
    split: tuple,
    k: int,
    key: str,
    seeds: list[int],
    epoa: float,
    config: dict,
) -> tuple[pd.DataFrame, StateData, list[tuple[int, int]]]:
    """Fold ``k`` of the fit (or, without ``--folds``, the one held-out split, whose predictor is
    saved with ``config``, updated in place): its held-out rows, its test states and their fires.
    A fold an earlier fit of the same key kept is read back, not trained again."""
    out = Path(args.out)
    tr, te = data.take(split[0]), data.take(split[1])
    fires = sorted({tuple(c) for c in te.origin.tolist()})
    kept = kept_fold(out, k, key) if args.folds else None
    if kept is not None:
        print(f"fold {k + 1}/{args.folds}: kept from an earlier fit", flush=True)
        return kept, te, fires
    members = train_members(cfg, tr, seeds, args.epochs, args.workers)
    nets = [m[0] for m in members]
    if args.folds:
        model = SpoaPredictor(nets, cfg, {"epoa": epoa})
        print(f"fold {k + 1}/{args.folds}: {len(te)} held-out states of {len(fires)} fires", flush=True)
    else:  # what is reported is what was saved
        config |= {"train_rows": int(len(tr)), "test_rows": int(len(te)), "training": [m[1] for m in members]}
        save_predictor(out, nets, cfg, {**config, "held_out_fires": [list(c) for c in fires]})
        model = load_predictor(out)
    lin = DescriptorLinear(cfg).fit(tr.states, tr.targets(cfg)).predict(te.states)
    part = heldout_rows(te, model.predict(te.states), lin, cfg, k)
    if args.folds:
        keep_fold(out, k, key, part)
    return part, te, fires


def fit(args: argparse.Namespace) -> int:
    cfg, info, data, dropped = fit_data(args)
    epoa = float(info["summary"]["epoa"])
    share = args.train_fire_fraction
    splits = [
        (thin_fires(data, trm, share, args.seed), tem)
        for trm, tem in heldout_splits(data, args.folds, args.test_fraction, args.seed)
    ]
    seeds = [args.seed + 1000 * k for k in range(args.ensemble)]
    out = Path(args.out)
    config = fit_config(args, epoa, dropped)
    parts, tests, fold_fires = [], [], []
    key = fold_key(
        cfg,
        data,
        {
            "arch": ARCH,
            "seeds": seeds,
            "epochs": args.epochs,
            "folds": args.folds,
            "lr": LR,
            "weight_decay": WEIGHT_DECAY,
            "patience": PATIENCE,
            "epoa": epoa,
            "train_fire_fraction": share,
        },
    )
    for k, (trm, tem) in enumerate(splits):
        part, te, fires = _fold(args, cfg, data, (trm, tem), k, key, seeds, epoa, config)
        parts.append(part)
        tests.append(te)
        fold_fires.append(fires)
    if args.folds:  # the saved predictor learns from every fire; its accuracy is the folds' estimate
        every = data.take(thin_fires(data, np.ones(len(data), bool), share, args.seed))
        members = train_members(cfg, every, seeds, args.epochs, args.workers)
        config |= {
            "train_rows": int(len(every)),
            "test_rows": int(sum(len(t) for t in tests)),
            "training": [m[1] for m in members],
            "fold_fires": [[list(c) for c in f] for f in fold_fires],
            "held_out_fires": sorted(list(c) for f in fold_fires for c in f),
        }
        save_predictor(out, [m[0] for m in members], cfg, config)
    rows = pd.concat(parts, ignore_index=True)
    critic = args.critic or info["settings"]["mmdp"].get("path")
    if critic and has_state(Path(critic) / "model") and not args.no_critic:
        rows["critic_v_mmdp"] = critic_values(critic, cfg, StateData.concat(tests).states)
    metrics = fit_metrics(rows, fold_fires, epoa, args.folds, share, config["train_rows"])
    n_fires = metrics["heldout_fires"]
    atomic_write_text(out / "heldout.csv", rows.to_csv(index=False, float_format="%.6f"))
    atomic_write_text(out / "metrics.json", json.dumps(json_safe(metrics), indent=2, allow_nan=False))
    p, b = metrics["spoa"]["predictor"], metrics["spoa"]["descriptor_linear"]
    how = f"{args.folds}-fold cross-validated by fire" if args.folds else "held out"
    print(
        f"{how}: {len(rows)} states of {n_fires} initial fires: sPoA MAE {p['mae']:.4f} "
        f"(linear {b['mae']:.4f}), Spearman {p['spearman']:.3f} (linear {b['spearman']:.3f}), "
        f"{critical_summary(p, b)} -> {out}"
    )
    return 0


def critical_summary(p: dict, b: dict) -> str:
    """The fit's line on critical states: recall and precision of the predictor (and of the linear
    baseline), or what leaves them undefined (no critical state held out, none called critical)."""
    if not p["n_critical"]:
        return "recall: no critical states among the held-out ones"

    def rates(s: dict) -> str:
        precision = f"{s['precision']:.2f}" if s["n_called"] else "none called critical"
        return f"recall {s['recall']:.2f} precision {precision}"

    return f"critical {rates(p)} (linear {rates(b)})"


def predict_inputs(args: argparse.Namespace) -> tuple[SpoaPredictor, GameStates]:
    """``predict``'s inputs, every one checked before any work: the CSV path (not a folder, in a
    writable folder), the predictor and the states of its game."""
    out = Path(args.out)
    if out.is_dir():
        raise ValueError(f"--out = {args.out!r} is invalid: a folder; give the path of the CSV file to write")
    check_writable(out.parent, "--out", create=False)
    model = load_predictor(args.model)
    try:
        z = read_npz(args.states, ("trees", "positions", "t"))
        states = GameStates(z["trees"], z["positions"], z["t"])
    except (OSError, ValueError, TypeError) as e:
        raise ValueError(f"--states = {args.states!r} is invalid: {e}") from None
    if states.trees.shape[1] != model.cfg.n or states.positions.shape[1] != model.cfg.n_agents:
        raise ValueError(f"--states {args.states}: states of another game than the predictor's")
    return model, states


def predict(args: argparse.Namespace) -> int:
    model, states = predict_inputs(args)
    p = model.predict(states)
    table = pd.DataFrame({"id": np.arange(len(states)), "t": states.t, **p})
    table["critical"] = table.spoa > model.epoa
    atomic_write_text(args.out, table.to_csv(index=False, float_format="%.6f"))
    print(f"predicted {len(states)} states -> {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="wildfire-spoa predictor",
        description=__doc__.split("\n\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    sub = ap.add_subparsers(dest="command", required=True)
    f = sub.add_parser(
        "fit",
        help="train on states evaluations, report held-out accuracy",
        formatter_class=DefaultsHelpFormatter,
    )
    f.add_argument("--states", nargs="+", required=True, help="evaluation.states.evaluate output folders")
    f.add_argument(
        "--train-states",
        nargs="*",
        default=[],
        help="evaluation.states.evaluate folders for training only (few episodes), never scored",
    )
    f.add_argument("--initial-mg", help="initial-state evaluation folder of the MG run (with --initial-mmdp)")
    f.add_argument("--initial-mmdp", help="initial-state evaluation folder of the MMDP run")
    f.add_argument(
        "--critic", help="MMDP run folder with model.safetensors + model.json (default: the states' MMDP run)"
    )
    f.add_argument("--no-critic", action="store_true", help="skip the critic baseline")
    f.add_argument("--test-fraction", type=float, default=0.2, help="share of initial fires held out")
    f.add_argument(
        "--folds",
        type=int,
        default=None,
        help="k: cross-validate by fire instead (each fire held out once; k + 1 fits, the last on all)",
    )
    f.add_argument(
        "--train-fire-fraction",
        type=float,
        default=1.0,
        help="train on this share of the training fires only (a learning curve's point)",
    )
    f.add_argument("--epochs", type=int, default=300, help="most training epochs (early stopping)")
    f.add_argument("--ensemble", type=int, default=3, help="networks trained with other seeds, averaged")
    f.add_argument("--workers", type=int, default=1, help="processes training ensemble members")
    f.add_argument("--seed", type=seed_arg, default=0)
    f.add_argument("--out", required=True, help="predictor folder")
    p = sub.add_parser("predict", help="predict sPoA of states", formatter_class=DefaultsHelpFormatter)
    p.add_argument("--model", required=True, help="predictor folder (fit --out)")
    p.add_argument("--states", required=True, help="a states.npz (trees, positions, t)")
    p.add_argument("--out", required=True, help="CSV to write")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    limit_threads(1)
    try:
        if args.command == "fit":
            if bool(args.initial_mg) != bool(args.initial_mmdp):
                raise ValueError("--initial-mg and --initial-mmdp go together: give both or neither")
            if not 0 < args.test_fraction < 1:
                raise ValueError(f"--test-fraction = {args.test_fraction} is invalid: in (0, 1)")
            if not 0 < args.train_fire_fraction <= 1:
                raise ValueError(f"--train-fire-fraction = {args.train_fire_fraction} is invalid: in (0, 1]")
            for flag in ("epochs", "ensemble", "workers"):
                check_int(f"--{flag}", getattr(args, flag), 1)
            if args.folds is not None:
                check_int("--folds", args.folds, 2)
            initial_pair(args)
            check_writable(args.out, "--out", create=False)  # made once the fit has data to save
            return fit(args)
        return predict(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
