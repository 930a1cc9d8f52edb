"""``wildfire-spoa explore [--runs runs]``: the report's sPoA explorer, one self-contained HTML page.

``<report>/explorer.html`` (no server, no network: data, script and style inline) shows per
scenario Table 3's row and the sPoA heatmap (selfish regions, agents' starts, critical and
below-1 states; V_MG, V_MMDP and the CI on hover), switches to the V_MG, V_MMDP, optimality-gap
and (when measured) Nash-gap maps, and, for a clicked initial fire, an MG and an MMDP episode
side by side with play, pause, step and a scrubber. It reads the report's files (``table3.csv``,
``<scenario>/spoa.csv``, ``spoa.json``, ``optimality.csv``), each MG run's
``nashgap/nashgap.csv`` and the evaluations' ``replays.npz`` (``evaluation.montecarlo.replays``); an
evaluation written before replays existed gets them recorded here (its policy is rebuilt from
its ``eval.json``; ``--no-record`` refuses instead). The report writes the page too.
"""

from __future__ import annotations

import argparse
import base64
import json
import math
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wildfire import GameConfig
from wildfire.files import atomic_write_text
from wildfire.render import TREE_COLOURS, WALL_COLOUR, team_colour_hex

from ..montecarlo.folder_names import EVAL_FILE, REPLAYS_FILE
from ..montecarlo.replays import Replays, ensure_replays_from_meta, episode_summary, has_replays, load_replays
from ..montecarlo.sources import find_evaluation, state_evaluation
from ..montecarlo.store import EvalData, load_evaluation
from ..trust import nashgap
from .figure_names import OPTIMALITY_CSV, REPORT_DIR, SPOA_CSV, SPOA_JSON, TABLE3_CSV

EXPLORER_FILE = "explorer.html"
RAMP_STEPS = 64  # colours sampled from each matplotlib ramp
SIDES = ("mg", "mmdp")


def _hex(rgb) -> str:
    return "#" + "".join(f"{int(v):02x}" for v in rgb)


def palette() -> dict[str, Any]:
    """The figures' colours (``wildfire.render`` and ``evaluation.report.plots``), sampled for the page."""
    import matplotlib

    from .plots import BELOW_ONE_MARK, CRITICAL_MARK, SPOA_CMAP, VALUE_CMAP

    def ramp(name: str) -> list[str]:
        cmap = matplotlib.colormaps[name]
        return [matplotlib.colors.to_hex(cmap(i / (RAMP_STEPS - 1))) for i in range(RAMP_STEPS)]

    return {
        "ramps": {"spoa": ramp(SPOA_CMAP), "value": ramp(VALUE_CMAP)},
        "trees": [_hex(c) for c in TREE_COLOURS],
        "wall": _hex(WALL_COLOUR),
        "critical": matplotlib.colors.to_hex(CRITICAL_MARK),
        "below_one": matplotlib.colors.to_hex(BELOW_ONE_MARK),
    }


def _num(v: Any) -> Any:
    """A JSON-safe number: NaN as null, infinities as the strings "inf"/"-inf", 6 decimals (as the CSVs)."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
    if math.isnan(f):
        return None
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    return round(f, 6)


def _b64(a: np.ndarray, dtype) -> str:
    """``a`` as little-endian ``dtype`` bytes in base64 (the page decodes it into a typed array)."""
    return base64.b64encode(np.asarray(a).astype(np.dtype(dtype).newbyteorder("<")).tobytes()).decode()


def encode_episode(rep: Replays, cfg: GameConfig, state: int, episode: int = 0) -> dict[str, Any]:
    """One replay for the page: positions, changed cells per step (base64 little-endian) and the
    numbers of ``evaluation.montecarlo.replays.episode_summary``."""
    n, na = cfg.n, cfg.n_agents
    if n * n * 3 > 65535:
        raise ValueError(f"n = {n}: the explorer encodes cells in 16 bits, forests of at most 147 x 147")
    summ = episode_summary(rep, cfg, state, episode)
    length = summ["length"]
    ch = rep.changes[(rep.changes[:, 0] == state) & (rep.changes[:, 1] == episode)].astype(np.int64)
    ch = ch[np.argsort(ch[:, 2], kind="stable")]
    t, y, x, v = ch[:, 2], ch[:, 3], ch[:, 4], ch[:, 5]
    offsets = np.searchsorted(t, np.arange(length + 2))
    pos = rep.pos[state, episode, : length + 1].reshape(length + 1, na, 2)
    return {
        "L": length,
        "ret": _num(summ["social_return"]),
        "burnt": summ["burnt"],
        "metrics": {k: [_num(a) for a in vals] for k, vals in summ["metrics"].items()},
        "pos": _b64(pos, np.uint8),
        "off": _b64(offsets, np.uint16),
        "code": _b64((y * n + x) * 3 + v, np.uint16),
    }


def _run_label(folder: Path) -> str:
    """``<setting>/seed<k>`` (or the baseline's name) of an evaluation folder ``.../<setting>/seed<k>/eval``."""
    return f"{folder.parent.parent.name}/{folder.parent.name}"


def _replays_of(folder: Path, record: bool, cache: dict[Path, Replays]) -> Replays:
    if folder not in cache:
        meta = json.loads((folder / EVAL_FILE).read_text())
        if not has_replays(folder, meta):
            if not record:
                raise FileNotFoundError(f"{folder}: no replays (rerun without --no-record to record them)")
            ensure_replays_from_meta(folder)
        cache[folder] = load_replays(folder)
    return cache[folder]


def _nash_per_state(mg_source: list[Path], centers: np.ndarray) -> list[Any] | None:
    """Per state, the sum over agents of the learned best responses' gains (the state's NashConv)
    of the MG run behind that state (``<run>/nashgap/nashgap.csv``); None when no run was measured."""
    tables: dict[Path, pd.DataFrame | None] = {}
    out, any_measured = [], False
    for folder, (x, y) in zip(mg_source, centers, strict=True):
        run = folder.parent
        if run not in tables:
            f = nashgap.default_out(run) / nashgap.TABLE
            tables[run] = pd.read_csv(f).groupby(["x", "y"]).gain.sum() if f.exists() else None
        t = tables[run]
        if t is not None and (int(x), int(y)) in t.index:
            out.append(_num(t.loc[(int(x), int(y))]))
            any_measured = True
        else:
            out.append(None)
    return out if any_measured else None


def _map(key: str, label: str, values, ramp: str, lo: float | None = None) -> dict[str, Any]:
    vals = np.asarray([np.nan if v is None else v for v in values], dtype=float)
    fin = vals[np.isfinite(vals)]
    vmin = float(fin.min()) if fin.size else 0.0
    vmax = float(fin.max()) if fin.size else 1.0
    if lo is not None:  # the figures' sPoA scale starts at 1
        vmin, vmax = lo, max(lo + 1e-6, vmax)
    return {
        "key": key,
        "label": label,
        "ramp": ramp,
        "vmin": _num(vmin),
        "vmax": _num(vmax),
        "values": [_num(v) for v in vals],
    }


def scenario_data(
    report: Path, runs: Path, row: pd.Series, record: bool, cache: dict[Path, Replays]
) -> dict[str, Any]:
    """Everything the page shows of one scenario of the report."""
    sc = str(row["scenario"])
    so = report / sc
    table = pd.read_csv(so / SPOA_CSV)
    info = json.loads((so / SPOA_JSON).read_text())
    bases = [runs, report, runs.parent]
    evs = {
        side: load_evaluation(find_evaluation(info[side]["folder"], bases, info[side].get("policy")))
        for side in SIDES
    }
    cfg = evs["mg"].config
    centers = table[["x", "y"]].to_numpy()
    for ev in evs.values():
        if not np.array_equal(centers, ev.centers):
            raise ValueError(f"{so / SPOA_CSV} and {ev.folder} list different states")
    loaded: dict[str, EvalData] = {}
    sources = {
        side: [state_evaluation(evs[side], i, bases, loaded).folder for i in range(len(table))]
        for side in SIDES
    }
    replays = []
    for i, (x, y) in enumerate(centers):
        pair = {}
        for side in SIDES:
            folder = sources[side][i]
            rep = _replays_of(folder, record, cache)
            k = np.flatnonzero((rep.centers[:, 0] == x) & (rep.centers[:, 1] == y))
            if k.size == 0:
                raise ValueError(f"{folder / REPLAYS_FILE} has no replay of the fire at ({x}, {y})")
            pair[side] = {
                "run": _run_label(folder),
                "episodes": [encode_episode(rep, cfg, int(k[0]), e) for e in range(rep.episodes)],
            }
        replays.append(pair)
    maps = [
        _map("spoa", "sPoA = V_MG / V_MMDP", table.spoa, "spoa", lo=1.0),
        _map("v_mg", "V_MG (social value, MG agents)", table.v_mg, "value"),
        _map("v_mmdp", "V_MMDP (social value, MMDP agents)", table.v_mmdp, "value"),
    ]
    opt = so / OPTIMALITY_CSV
    if opt.exists():
        from ..trust.optimality import per_state_gap

        gap = per_state_gap(pd.read_csv(opt)).set_index(["x", "y"]).gap
        maps.append(
            _map("gap", "optimality gap max_r V_r - V_MMDP", [gap.get((x, y)) for x, y in centers], "spoa")
        )
    nash = _nash_per_state(sources["mg"], centers)
    if nash is not None:
        maps.append(_map("nash", "Nash gap: sum of the agents' best-response gains", nash, "spoa"))
    cols = ["spoa", "ci_low", "ci_high", "v_mg", "v_mmdp", "se_mg", "se_mmdp", "dpoa"]
    return {
        "name": sc,
        "n": cfg.n,
        "gamma": cfg.gamma,
        "horizon": cfg.horizon,
        "n_agents": cfg.n_agents,
        "regions": [
            {"x": list(r.x_range), "y": list(r.y_range), "colour": team_colour_hex(k)}
            for k, r in enumerate(cfg.regions)
        ],
        "agents": [
            {"start": list(p), "colour": team_colour_hex(cfg.agent_team[i])}
            for i, p in enumerate(cfg.agent_starts)
        ],
        "table3": {k: _num(v) for k, v in row.items()},
        "states": {
            "x": table.x.astype(int).tolist(),
            "y": table.y.astype(int).tolist(),
            **{c: [_num(v) for v in table[c]] for c in cols},
            **{c: table[c].astype(bool).tolist() for c in ("critical", "below_one", "infinite")},
        },
        "maps": maps,
        "replays": replays,
    }


def page(data: dict[str, Any]) -> str:
    """The HTML page: the template with the style, the script and ``data`` inlined."""
    assets = resources.files("evaluation.report") / "explorer_assets"
    html = (assets / "explorer.html").read_text(encoding="utf-8")
    css = (assets / "explorer.css").read_text(encoding="utf-8")
    js = (assets / "explorer.js").read_text(encoding="utf-8")
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    return html.replace("/*STYLE*/", css).replace("/*DATA*/", blob).replace("/*SCRIPT*/", js)


def write_explorer(runs: str | Path, report: str | Path | None = None, record: bool = True) -> Path:
    """Write ``<report>/explorer.html`` for every scenario of the report's ``table3.csv``; its path."""
    runs = Path(runs)
    report = Path(report) if report is not None else runs / REPORT_DIR
    t3 = report / TABLE3_CSV
    if not t3.exists():
        raise FileNotFoundError(f"{report} holds no report (no table3.csv): run wildfire-spoa report first")
    rows = pd.read_csv(t3)
    cache: dict[Path, Replays] = {}
    data = {
        "palette": palette(),
        "scenarios": [scenario_data(report, runs, r, record, cache) for _, r in rows.iterrows()],
    }
    return atomic_write_text(report / EXPLORER_FILE, page(data))


def report_explorer(runs: Path, report: Path) -> list[str]:
    """The report's call: write the page; report.md lines saying where, or why it was not written
    (an evaluation without replays whose policy cannot be rebuilt)."""
    try:
        path = write_explorer(runs, report)
    except (ValueError, FileNotFoundError) as e:
        return [f"Explorer: not written ({e})."]
    return [f"Explorer: {path.name} (open it in a browser: click an initial fire to watch both teams)."]


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status."""
    from agents.help_format import DefaultsHelpFormatter

    ap = argparse.ArgumentParser(
        prog="wildfire-spoa explore",
        description=__doc__.split("\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    ap.add_argument("--runs", default="runs", help="runs folder")
    ap.add_argument("--report", help="report folder (none: <runs>/report)")
    ap.add_argument(
        "--no-record",
        action="store_true",
        help="fail on an evaluation without replays instead of recording them",
    )
    args = ap.parse_args(argv)
    runs = Path(args.runs)
    try:
        if not runs.is_dir():
            raise FileNotFoundError(f"--runs {runs}: no such folder")
        if args.report is not None and not Path(args.report).is_dir():
            raise FileNotFoundError(f"--report {args.report}: no such folder")
        path = write_explorer(runs, args.report, record=not args.no_record)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
