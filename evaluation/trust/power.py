"""The Nash gap's power, measured: does it find a deviation whose gain is known, and does it
invent none where there is none? (The benchmark ``benchmarks/nashgap_power.py`` and the slow
tests run these.)

``planted_recovery``: agent i of a trained MG team is degraded (``planted.plant_temperature``); its
original policy is then a deviation of gain G = V_i(original) - V_i(planted) on the report stream.
The Nash gap of the planted team reports a gain g for agent i; ``recovered = g / G``.

``copies_gain``: every candidate is a perturbed copy of agent i's own policy
(``planted.perturbed_copies``), chosen on the selection stream as the Nash gap chooses, and its
gain reported on the report stream: its 95% CI should cover 0, while the selection stream's gain
of the chosen copy, the maximum of several noisy ones, is biased upwards.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from ..scheduling import Scheduler
from . import nashgap
from .nashgap_stats import Z95, paired_gain
from .planted import perturbed_copies, plant_temperature


@dataclass(frozen=True)
class Recovery:
    """A planted deviation and what the Nash gap found (gains in agent i's own return, report stream)."""

    agent: int
    temperature: float
    planted_gain: float
    planted_se: float
    found_gain: float
    found_ci_low: float
    found_ci_high: float
    deviation: str
    budget: int
    share: float

    @property
    def recovered(self) -> float:
        """The share of the planted gain that the found deviation gains."""
        return self.found_gain / self.planted_gain

    def as_dict(self) -> dict:
        return {**asdict(self), "recovered": self.recovered}


def planted_recovery(
    run: Path,
    out: Path,
    agent: int = 0,
    temperature: float = 4.0,
    share: float = 0.2,
    episodes: int = 32,
    seed: int = 0,
    workers: int = 1,
    kinds: list[str] | None = None,
    hyperparams: list[str] = (),
    scheduler: Scheduler | None = None,
) -> Recovery:
    """Plant a degraded agent ``agent`` into MG run ``run`` (in ``out/planted``), measure the Nash gap
    of the planted team (in ``out/nashgap``) and the planted gain on its report stream."""
    out = Path(out)
    planted = out / "planted"
    if not (planted / "planted.json").exists():
        plant_temperature(Path(run), agent, temperature, planted)
    p = nashgap.plan(
        planted,
        share,
        episodes,
        out=out / "nashgap",
        seed=seed,
        workers=workers,
        kinds=kinds,
        hyperparams=hyperparams,
        agents=[agent],
    )
    res = nashgap.run(p, scheduler)
    before, _ = nashgap.evaluate_own(
        p, agent, planted, p.out / f"agent{agent}" / "report_before", nashgap.REPORT
    )
    original, _ = nashgap.evaluate_own(p, agent, Path(run), out / "original_report", nashgap.REPORT)
    _, _, truth = paired_gain(original - before)
    a = next(a for a in res["agents"] if a["agent"] == agent)
    return Recovery(
        agent,
        float(temperature),
        truth["gain"],
        truth["se"],
        a["gain"],
        a["ci_low"],
        a["ci_high"],
        a["deviation"],
        p.budget,
        p.share,
    )


@dataclass(frozen=True)
class CopiesGain:
    """The chosen copy's gain on the selection stream (biased) and on the report stream."""

    agent: int
    copies: int
    scale: float
    chosen: str
    selection_gain: float
    report_gain: float
    report_ci_low: float
    report_ci_high: float

    @property
    def covers_zero(self) -> bool:
        return self.report_ci_low <= 0 <= self.report_ci_high

    def as_dict(self) -> dict:
        return {**asdict(self), "covers_zero": self.covers_zero}


def copies_gain(
    run: Path,
    out: Path,
    agent: int = 0,
    copies: int = 8,
    scale: float = 0.05,
    episodes: int = 32,
    seed: int = 0,
    workers: int = 1,
) -> CopiesGain:
    """Choose among ``copies`` perturbed copies of agent ``agent``'s policy (not the unchanged one:
    a copy is always chosen) on the selection stream, and report its gain on the report stream."""
    out = Path(out)
    p = nashgap.plan(
        run,
        1.0,
        episodes,
        out=out / "nashgap",
        seed=seed,
        workers=workers,
        kinds=["finetune"],
        agents=[agent],
    )
    folders = perturbed_copies(Path(run), agent, copies, scale, out / "copies", seed=seed)
    devs = [(f"copy@{c}", f) for c, f in enumerate(folders)]
    _, _, rows = nashgap.select_deviation(p, agent, devs, p.workers)
    k = max(range(copies), key=lambda c: rows[1 + c]["gain"])  # rows[0]: the unchanged policy, left out
    folder = folders[k]
    base = p.out / f"agent{agent}"
    before, _ = nashgap.evaluate_own(p, agent, Path(run), base / "report_before", nashgap.REPORT)
    after, _ = nashgap.evaluate_own(p, agent, folder, folder / "report", nashgap.REPORT)
    _, _, s = paired_gain(after - before)
    return CopiesGain(
        agent,
        copies,
        scale,
        f"copy{k}",
        rows[1 + k]["gain"],
        s["gain"],
        s["gain"] - Z95 * s["se"],
        s["gain"] + Z95 * s["se"],
    )
