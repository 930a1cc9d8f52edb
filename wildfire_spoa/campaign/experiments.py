"""The paper's experiments as data (``campaign.yaml``): loaded and checked before any work, each one
a set of main-job runs (scenarios, seeds, settings) plus what the report computes for it."""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from evaluation.report.figure_names import (
    FIG8_PREFIX,  # results/ draws Fig. 8 itself, from the altruism points
)
from wildfire.layout import from_walled

from ..jobs import TRAIN_ORDER, JobError, run_key

COORDINATES = ("forest", "walled")  # walled: the published environment's, from the wall ring
_EXPERIMENT_KEYS = {
    "id",
    "title",
    "scenarios",
    "seeds",
    "mmdp_seeds",
    "settings",
    "behaviour_states",
    "paper_coordinates",
    "needs",
    "nashgap_share",
    "heatmaps",
    "curves",
}
TABLE3_KEYS = ("epoa", "dpoa_mean", "dpoa_std", "dpoa_max")
DEFAULT_PRESET = "long"  # reproduce's preset unless told: the least a reproduction should use
HEATMAPS_RE = re.compile(r"fig\w+")  # a figure's stem: results/ lists figures/fig*.png


@dataclass(frozen=True)
class Experiment:
    """One experiment of the paper: its runs and, for the report, behaviour states (forest coordinates)."""

    id: str
    title: str
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...] | None = None
    # the MMDP side's seeds where fewer than seeds (an MG-only Fig. 8 variant: those it borrows);
    # an MG seed without an MMDP run of its own pairs with the lowest of them; none: seeds
    mmdp_seeds: tuple[int, ...] | None = None
    settings: tuple[str, ...] = TRAIN_ORDER
    behaviour_states: dict[str, tuple[tuple[int, int], ...]] = field(default_factory=dict)
    paper_states: dict[str, tuple[tuple[int, int], ...]] = field(default_factory=dict)
    needs: tuple[str, ...] = ()
    nashgap_share: float | None = (
        None  # Nash gap of each MG run: best responses of this share of an agent's budget
    )
    heatmaps: str | None = None  # stem of one PNG in results/figures: the scenarios' sPoA side by side
    curves: bool = False  # plotted as learning curves over its seeds (Fig. 4): each run's curve is kept

    @property
    def heatmaps_png(self) -> str | None:
        """The file name of the ``heatmaps`` figure in ``results/figures``; None without one."""
        return f"{self.heatmaps}.png" if self.heatmaps else None

    def report_units(self, seeds: list[int]) -> list[set[str]]:
        """The runs (``jobs.run_key``) each scenario and seed is reported from: its
        MG/MMDP pair, and for an MG-only Fig. 8 variant the MMDP run of the game without w that it
        borrows (``evaluation.poa.pairing``)."""
        from evaluation.poa.pairing import W_RE

        units = []
        mm = self.mmdp_seeds or seeds
        for sc in self.scenarios:
            for s in seeds:
                unit = {run_key(sc, st, s) for st in self.settings if st != "mmdp"}
                partner = s if s in mm else min(mm)  # the seed's own MMDP run, else the MMDP side's first
                if "mmdp" in self.settings:
                    unit.add(run_key(sc, "mmdp", partner))
                elif m := W_RE.match(sc):
                    unit.add(run_key(m.group("base"), "mmdp", partner))
                units.append(unit)
        return units


@dataclass(frozen=True)
class Campaign:
    """Every experiment, in the order they run, and the paper's Table 3."""

    experiments: tuple[Experiment, ...]
    paper_table3: dict[str, dict[str, float]]
    target_epoa_within: float

    @property
    def scenarios(self) -> list[str]:
        """Every experiment's scenarios, each once, in campaign order."""
        return list(dict.fromkeys(sc for e in self.experiments for sc in e.scenarios))

    def by_id(self, eid: str) -> Experiment:
        for e in self.experiments:
            if e.id == eid:
                return e
        raise JobError(
            f"experiment {eid!r} is not in the campaign: one of {[e.id for e in self.experiments]}"
        )

    def select(self, only: list[str] | None) -> list[Experiment]:
        """The experiments ``only`` names (all when None) and those they need, in campaign order."""
        if not only:
            return list(self.experiments)
        want = set()
        todo = list(only)
        while todo:
            e = self.by_id(todo.pop())
            if e.id not in want:
                want.add(e.id)
                todo += list(e.needs)
        return [e for e in self.experiments if e.id in want]

    @staticmethod
    def narrow(
        chosen: list[Experiment],
        scenarios: list[str] | None,
        seeds: list[int] | None = None,
        default_seeds: tuple[int, ...] = (),
    ) -> list[Experiment]:
        """``chosen`` with only the runs of ``scenarios`` and of ``seeds`` among each experiment's
        seeds (``default_seeds``, the preset's, where it names none); all when None. Experiments
        left with no run are dropped. What a kept run needs of another run must be done already."""
        out = list(chosen)
        if scenarios:
            known = [sc for e in out for sc in e.scenarios]
            for sc in scenarios:
                if sc not in known:
                    raise JobError(
                        f"--scenarios {sc} is invalid: a scenario of the chosen experiments "
                        f"({', '.join(dict.fromkeys(known))})"
                    )
            out = [replace(e, scenarios=tuple(sc for sc in e.scenarios if sc in scenarios)) for e in out]
            out = [e for e in out if e.scenarios]
        if seeds:
            known = sorted({s for e in out for s in (e.seeds or default_seeds)})
            for s in seeds:
                if s not in known:
                    raise JobError(f"--seeds {s} is invalid: a seed of the chosen experiments ({known})")
            out = [replace(e, seeds=tuple(s for s in (e.seeds or default_seeds) if s in seeds)) for e in out]
            out = [e for e in out if e.seeds]
        return out


def _fail(where: str, value, allowed: str) -> None:
    raise JobError(f"campaign {where} = {value!r} is invalid: {allowed}")


def _states(where: str, raw, coordinates: str) -> dict[str, tuple[tuple[int, int], ...]]:
    if not isinstance(raw, dict):
        _fail(where, raw, "a mapping scenario -> list of [x, y]")
    out = {}
    for sc, cells in raw.items():
        ok = isinstance(cells, list) and all(
            isinstance(c, list) and len(c) == 2 and all(isinstance(v, int) for v in c) for c in cells
        )
        if not ok:
            _fail(f"{where}.{sc}", cells, "a list of [x, y] integer pairs")
        conv = from_walled if coordinates == "walled" else (lambda x, y: (int(x), int(y)))
        out[sc] = tuple(conv(x, y) for x, y in cells)
    return out


def _check_id_and_scenarios(raw: Any, where: str, earlier: list[Experiment]) -> tuple[str, list[str]]:
    """An experiment's mapping keys, its unique id and its scenarios (each one that loads)."""
    from wildfire import ConfigError, load_scenario

    if not isinstance(raw, dict):
        _fail(where, raw, "a mapping with id, title, scenarios")
    unknown = set(raw) - _EXPERIMENT_KEYS
    if unknown:
        _fail(f"{where} key", sorted(unknown)[0], f"one of {sorted(_EXPERIMENT_KEYS)}")
    eid = raw.get("id")
    if not isinstance(eid, str) or not eid.isidentifier() or any(e.id == eid for e in earlier):
        _fail(f"{where}.id", eid, "a unique identifier (letters, digits, _)")
    scen = raw.get("scenarios")
    if not isinstance(scen, list) or not scen or not all(isinstance(s, str) for s in scen):
        _fail(f"{eid}.scenarios", scen, "a non-empty list of scenario names")
    for s in scen:
        try:
            load_scenario(s)
        except ConfigError as e:
            raise JobError(f"campaign {eid}.scenarios: {e}") from None
    return eid, scen


def _check_seeds_and_settings(raw: dict, eid: str) -> tuple[list[int] | None, list[int] | None, list[str]]:
    """An experiment's training seeds (none: the preset's), its MMDP side's (none: the same) and
    its settings."""
    for key in ("seeds", "mmdp_seeds"):
        seeds = raw.get(key)
        if seeds is not None and (
            not isinstance(seeds, list)
            or not seeds
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in seeds)
            or len(set(seeds)) != len(seeds)
        ):
            _fail(f"{eid}.{key}", seeds, "distinct integers >= 0")
    settings = raw.get("settings", list(TRAIN_ORDER))
    if not isinstance(settings, list) or not settings or not set(settings) <= set(TRAIN_ORDER):
        _fail(f"{eid}.settings", settings, f"a non-empty list of {list(TRAIN_ORDER)}")
    return raw.get("seeds"), raw.get("mmdp_seeds"), settings


def _check_states(raw: dict, eid: str, scen: list[str]) -> tuple[dict, dict]:
    """An experiment's behaviour states in forest coordinates, and as the campaign file gives them."""
    coords = raw.get("paper_coordinates", "forest")
    if coords not in COORDINATES:
        _fail(f"{eid}.paper_coordinates", coords, f"one of {list(COORDINATES)}")
    paper_states = raw.get("behaviour_states", {})
    states = _states(f"{eid}.behaviour_states", paper_states, coords)
    for sc in states:
        if sc not in scen:
            _fail(f"{eid}.behaviour_states", sc, f"a scenario of the experiment: {scen}")
    return states, paper_states


def _check_extras(raw: dict, eid: str, earlier: list[Experiment]) -> tuple[list[str], Any, Any]:
    """An experiment's ``needs``, ``nashgap_share`` and ``heatmaps``."""
    needs = raw.get("needs", [])
    known = [e.id for e in earlier]
    if not isinstance(needs, list) or not all(n in known for n in needs):
        _fail(f"{eid}.needs", needs, f"ids of earlier experiments: {known}")
    share = raw.get("nashgap_share")
    if share is not None and (
        isinstance(share, bool) or not isinstance(share, int | float) or not 0 < share <= 1
    ):
        _fail(f"{eid}.nashgap_share", share, "a number in (0, 1]: a share of each agent's training budget")
    if not isinstance(raw.get("curves", False), bool):
        _fail(f"{eid}.curves", raw["curves"], "true or false")
    heatmaps = raw.get("heatmaps")
    if heatmaps is not None and (
        not isinstance(heatmaps, str)
        or not HEATMAPS_RE.fullmatch(heatmaps)
        or heatmaps.startswith(FIG8_PREFIX)
    ):
        _fail(
            f"{eid}.heatmaps",
            heatmaps,
            f"a file stem starting with 'fig' (letters, digits, _), not '{FIG8_PREFIX}' (Fig. 8's)",
        )
    return needs, share, heatmaps


def parse_experiment(raw: Any, k: int, earlier: list[Experiment]) -> Experiment:
    """Experiment ``k`` of the campaign file, every field checked (``JobError`` names it)."""
    eid, scen = _check_id_and_scenarios(raw, f"experiments[{k}]", earlier)
    seeds, mmdp_seeds, settings = _check_seeds_and_settings(raw, eid)
    states, paper_states = _check_states(raw, eid, scen)
    needs, share, heatmaps = _check_extras(raw, eid, earlier)
    return Experiment(
        eid,
        str(raw.get("title", eid)),
        tuple(scen),
        tuple(seeds) if seeds else None,
        tuple(mmdp_seeds) if mmdp_seeds else None,
        tuple(s for s in TRAIN_ORDER if s in settings),
        states,
        {sc: tuple((int(x), int(y)) for x, y in c) for sc, c in paper_states.items()},
        tuple(needs),
        None if share is None else float(share),
        heatmaps,
        bool(raw.get("curves", False)),
    )


def parse_paper(paper: Any) -> tuple[dict[str, dict[str, float]], float]:
    """The paper's Table 3 rows and the ePoA target of the campaign file, checked."""
    paper = paper or {}
    t3 = paper.get("table3", {}) or {}
    if not isinstance(t3, dict):
        _fail("paper.table3", t3, "a mapping scenario -> {epoa, dpoa_mean, dpoa_std, dpoa_max}")
    for sc, row in t3.items():
        if (
            not isinstance(row, dict)
            or set(row) != set(TABLE3_KEYS)
            or not all(isinstance(v, int | float) for v in row.values())
        ):
            _fail(f"paper.table3.{sc}", row, f"a mapping with the numbers {list(TABLE3_KEYS)}")
    within = paper.get("target_epoa_within", 0.1)
    if not isinstance(within, int | float) or within <= 0:
        _fail("paper.target_epoa_within", within, "a number > 0")
    return {k: {kk: float(vv) for kk, vv in v.items()} for k, v in t3.items()}, float(within)


def parse_campaign(data: dict, source: str = "campaign.yaml") -> Campaign:
    """A ``Campaign`` from the YAML's mapping; every field is checked (``JobError`` names it)."""
    if not isinstance(data, dict) or not isinstance(data.get("experiments"), list) or not data["experiments"]:
        _fail(
            f"{source}: experiments",
            (data or {}).get("experiments") if isinstance(data, dict) else data,
            "a non-empty list of experiments",
        )
    exps: list[Experiment] = []
    for k, raw in enumerate(data["experiments"]):
        exps.append(parse_experiment(raw, k, exps))
    table3, within = parse_paper(data.get("paper", {}))
    return Campaign(tuple(exps), table3, within)


def load_campaign(path: str | Path | None = None) -> Campaign:
    """The shipped campaign (``wildfire_spoa/campaign/campaign.yaml``) or the one in ``path``."""
    if path is None:
        text, source = (
            (resources.files("wildfire_spoa.campaign") / "campaign.yaml").read_text(encoding="utf-8"),
            "campaign.yaml",
        )
    else:
        p = Path(path)
        if not p.is_file():
            raise JobError(f"--campaign {p}: no such file")
        text, source = p.read_text(encoding="utf-8"), str(p)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise JobError(f"--campaign {source}: not valid YAML ({e})") from None
    return parse_campaign(data, source)
