"""results/ outlives the run folders: a later collection on another machine keeps earlier scenarios."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from evaluation.poa.metrics import TABLE3_COLUMNS
from wildfire_spoa.campaign.experiments import parse_campaign
from wildfire_spoa.campaign.results import kept_curves, write_results
from wildfire_spoa.campaign.run_records import merge_ledger, merge_records

from helpers import killed

PAPER = {
    "scenario1": {"epoa": 1.22, "dpoa_mean": 0.10, "dpoa_std": 0.16, "dpoa_max": 0.85},
    "scenario2": {"epoa": 1.18, "dpoa_mean": 0.085, "dpoa_std": 0.15, "dpoa_max": 0.99},
}
CAMP = parse_campaign(
    {
        "experiments": [
            {
                "id": "table3",
                "title": "Table 3",
                "scenarios": ["scenario1", "scenario2"],
                "heatmaps": "fig5_spoa",
            }
        ],
        "paper": {"table3": PAPER},
    }
)


def _report(root: Path, scenario: str, epoa: float, seed: int = 0) -> Path:
    """A report folder with one scenario's Table 3 row, sPoA table and heatmap, made from the pair
    of ``seed``."""
    rep = root / "report"
    row = {c: 0.0 for c in TABLE3_COLUMNS} | {
        "scenario": scenario,
        "epoa": epoa,
        "epoa_ci_low": epoa - 0.01,
        "epoa_ci_high": epoa + 0.01,
        "sign": "nonpositive",
        "mg_runs": str((root / "runs" / scenario / "mg" / "seed0").resolve()),
        "mmdp_runs": "x",
    }
    (rep / scenario).mkdir(parents=True)
    pd.DataFrame([row]).to_csv(rep / "table3.csv", index=False)
    seeds = [row | {"mg_run": row["mg_runs"].replace("seed0", f"seed{k}"), "epoa": epoa + k} for k in (0, 1)]
    pd.DataFrame(seeds).to_csv(rep / scenario / "table3_seeds.csv", index=False)
    pd.DataFrame({"x": [0, 1, 2], "y": [0, 1, 2], "spoa": [1.0, 1.5, 2.0]}).to_csv(
        rep / scenario / "spoa.csv", index=False
    )
    (rep / scenario / "spoa_heatmap.png").write_bytes(b"png of " + scenario.encode())
    pair = {
        k: {"folder": str((root / "runs" / scenario / k / f"seed{seed}" / "eval").resolve()), "sources": None}
        for k in ("mg", "mmdp")
    }
    (rep / scenario / "spoa.json").write_text(json.dumps({"summary": {}, **pair}))
    return rep


def _trained_run(runs: Path, scenario: str, setting: str) -> None:
    run = runs / scenario / setting / "seed0"
    (run / "eval").mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"hyperparams": {"n_timesteps": 1000}, "block": "long"}))
    (run / "summary.json").write_text("{}")
    (run / "eval" / "eval.json").write_text(
        json.dumps(
            {
                "complete": True,
                "episodes": 10,
                "started": "2026-01-01T00:00:00",
                "finished": "2026-01-01T00:10:00",
            }
        )
    )


def test_a_later_collection_elsewhere_keeps_earlier_scenarios(tmp_path):
    dest = tmp_path / "results"
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for setting in ("mg", "mmdp"):
        _trained_run(a / "runs", "scenario1", setting)
    mg_eval = str(a / "runs" / "scenario1" / "mg" / "seed0" / "eval")  # evaluated by 5 workers for 10 min
    first = [{"experiment": "table3", "minutes": 5.0, "evaluated": [mg_eval], "eval_workers": 5}]
    write_results(CAMP, a / "runs", _report(a, "scenario1", 1.30), dest, "tiny", first)
    (dest / "notes.md").write_text("hand-written\n")

    # another machine: only scenario 2's runs exist there
    (b / "runs").mkdir(parents=True)
    second = [{"experiment": "table3", "minutes": 7.0, "evaluated": [], "eval_workers": 2}]
    write_results(CAMP, b / "runs", _report(b, "scenario2", 1.20), dest, "tiny", second)
    t3 = pd.read_csv(dest / "table3.csv")
    assert list(t3.scenario) == ["scenario1", "scenario2"] and list(t3.epoa) == [1.30, 1.20]
    assert "runs/scenario2/mg/seed0" in set(t3.mg_runs) and str(b) not in (dest / "table3.csv").read_text()
    assert (dest / "scenario1" / "spoa.csv").exists()
    per_seed = pd.read_csv(dest / "table3_seeds.csv")  # every kept scenario's seeds, in the campaign's order
    assert list(zip(per_seed.scenario, per_seed.epoa, strict=True)) == [
        ("scenario1", 1.30),
        ("scenario1", 2.30),
        ("scenario2", 1.20),
        ("scenario2", 2.20),
    ]
    assert per_seed.mg_run[1] == "runs/scenario1/mg/seed1" and str(tmp_path) not in set(per_seed.mg_run)
    assert (dest / "figures" / "scenario1" / "spoa_heatmap.png").read_bytes() == b"png of scenario1"
    assert (dest / "figures" / "fig5_spoa.png").read_bytes()[:4] == b"\x89PNG"  # both panels, rebuilt
    meta = json.loads((dest / "campaign.json").read_text())
    (exp,) = meta["experiments"]
    by_folder = {r["folder"]: r for r in exp["runs"]}
    assert by_folder["scenario1/mg/seed0"]["trained"] and by_folder["scenario1/mmdp/seed0"]["evaluated"]
    assert not by_folder["scenario2/mg/seed0"]["trained"] and exp["status"] == "partial"
    assert [le["minutes"] for le in exp["ledger"]] == [5.0, 7.0]
    assert by_folder["scenario1/mg/seed0"]["cpu_minutes"] == pytest.approx(50.0)
    assert exp["ledger"][0]["evaluated"] == ["runs/scenario1/mg/seed0/eval"]  # no machine's folders
    assert str(tmp_path) not in (dest / "campaign.json").read_text()
    assert {"scenario1/spoa.csv", "scenario2/spoa.csv", "figures/fig5_spoa.png"} <= set(exp["files"])
    md = (dest / "table3.md").read_text()
    assert "1.220 / 1.300" in md and "1.180 / 1.200" in md and "not run yet" not in md
    assert "hand-written" in (dest / "README.md").read_text()

    # a machine that has finished nothing rebuilds the README and tables from what results/ keeps
    before = (dest / "table3.csv").read_text()
    (dest / "notes.md").write_text("edited by hand\n")
    write_results(CAMP, b / "runs", None, dest, "tiny", [])
    assert (dest / "table3.csv").read_text() == before and "edited by hand" in (
        dest / "README.md"
    ).read_text()
    assert json.loads((dest / "campaign.json").read_text())["experiments"][0]["runs"][0]["trained"]

    # a newer collection of scenario 1 replaces its row; scenario 2's is kept
    (c / "runs").mkdir(parents=True)
    write_results(CAMP, c / "runs", _report(c, "scenario1", 1.25), dest, "tiny", [])
    assert list(pd.read_csv(dest / "table3.csv").epoa) == [1.25, 1.20]
    (exp,) = json.loads((dest / "campaign.json").read_text())["experiments"]
    assert (
        json.loads((dest / "scenario1" / "spoa.json").read_text())["mg"]["folder"]
        == "runs/scenario1/mg/seed0/eval"
    )
    # scenario 1's runs are not on this machine either: their record, minutes included, is kept
    assert {r["folder"]: r for r in exp["runs"]}["scenario1/mg/seed0"]["cpu_minutes"] == pytest.approx(50.0)


def test_record_and_ledger_merging_rules():
    old = [
        {"folder": "s/mg/seed0", "trained": True, "evaluated": True, "commit": "old"},
        {"folder": "s/mmdp/seed0", "trained": False, "evaluated": False, "commit": None},
    ]
    new = [
        {"folder": "s/mg/seed0", "trained": False, "evaluated": False, "commit": None},
        {"folder": "s/mmdp/seed0", "trained": True, "evaluated": False, "commit": "new"},
        {"folder": "t/mg/seed0", "trained": False, "evaluated": False, "commit": None},
    ]
    got = merge_records(new, old)
    assert [r["commit"] for r in got] == ["old", "new", None]  # kept only where this machine has nothing
    other_seed = {"folder": "s/mg/seed2", "trained": True, "evaluated": True, "commit": "paper preset"}
    got = merge_records(new, [*old, other_seed])  # a collection whose preset lists fewer seeds
    assert got[-1] == other_seed and len(got) == 4
    assert merge_ledger([{"a": 1}, {"b": 2}], [{"a": 1}]) == [{"a": 1}, {"b": 2}]
    # a run restored from results/models (no TensorBoard logs) keeps its training's minutes
    trained = {
        "folder": "s/mg/seed0",
        "trained": True,
        "evaluated": True,
        "commit": "c",
        "train_minutes": 200.0,
    }
    restored = {**trained, "train_minutes": None, "eval_minutes": 1.0}
    assert merge_records([restored], [trained])[0] == {**restored, "train_minutes": 200.0}
    retrained = {**restored, "commit": "d"}  # another training of that folder: its minutes are not carried
    assert merge_records([retrained], [trained])[0]["train_minutes"] is None
    # and its Nash gap's, where the kept manifest predates them (no candidates to read them from)
    gap = {"nashgap_train_minutes": 30.0, "nashgap_eval_minutes": 4.0, "nashgap_workers": 2}
    no_gap = dict.fromkeys(gap)
    assert merge_records([{**restored, **no_gap}], [{**trained, **gap}])[0] == {
        **restored,
        "train_minutes": 200.0,
        **gap,
    }
    assert merge_records([{**retrained, **no_gap}], [{**trained, **gap}])[0]["nashgap_train_minutes"] is None


def test_a_collection_of_other_seeds_does_not_replace_the_pair_it_lacks(tmp_path):
    dest = tmp_path / "results"
    a, b = tmp_path / "a", tmp_path / "b"
    (a / "runs").mkdir(parents=True)
    write_results(CAMP, a / "runs", _report(a, "scenario1", 1.30, seed=0), dest, "tiny", [])
    # a machine with only seed 1's pair (say Fig. 4's seeds) reports scenario 1 from that pair
    (b / "runs").mkdir(parents=True)
    write_results(CAMP, b / "runs", _report(b, "scenario1", 1.10, seed=1), dest, "tiny", [])
    assert list(pd.read_csv(dest / "table3.csv").epoa) == [1.30]
    assert json.loads((dest / "scenario1" / "spoa.json").read_text())["mg"]["folder"].endswith("seed0/eval")
    # where seed 0's pair is on the machine too, its report's choice of pair is taken
    for k in ("mg", "mmdp"):
        (b / "runs" / "scenario1" / k / "seed0" / "eval").mkdir(parents=True)
    (b / "report").rename(b / "old-report")
    write_results(CAMP, b / "runs", _report(b, "scenario1", 1.10, seed=1), dest, "tiny", [])
    assert list(pd.read_csv(dest / "table3.csv").epoa) == [1.10]


def _curves(rep: Path, scenario: str, seeds: dict[int, float], last_step: int = 1000) -> None:
    """The report's learning curves of ``scenario``: per seed a straight line to ``seeds[seed]``."""
    steps = np.linspace(0, last_step, 11)
    rows = [
        pd.DataFrame(
            {
                "setting": st,
                "seed": f"seed{sd}",
                "metric": "healthy_fraction",
                "step": steps,
                "value": end * steps / last_step,
            }
        )
        for sd, end in seeds.items()
        for st in ("mg", "mmdp")
    ]
    pd.concat(rows).to_csv(rep / scenario / "fig4_learning_curves.csv", index=False)


def _collect(
    root: Path,
    dest: Path,
    epoa: float,
    seed: int,
    curves: dict[int, float],
    last_step: int = 1000,
    trained: list[int] | None = None,
) -> None:
    """One machine's collection into ``dest``: a report of its seed-``seed`` pair with these curves,
    of runs that finished training (those of ``trained``' seeds; all by default)."""
    (root / "runs").mkdir(parents=True, exist_ok=True)
    shutil.rmtree(root / "report", ignore_errors=True)
    rep = _report(root, "scenario1", epoa, seed=seed)
    _curves(rep, "scenario1", curves, last_step=last_step)
    for sd in curves if trained is None else trained:  # finished runs: results/ keeps their curves
        for st in ("mg", "mmdp"):
            (root / "runs" / "scenario1" / st / f"seed{sd}").mkdir(parents=True, exist_ok=True)
            (root / "runs" / "scenario1" / st / f"seed{sd}" / "summary.json").write_text("{}")
    write_results(CAMP, root / "runs", rep, dest, "tiny", [])


def test_learning_curves_of_seeds_collected_on_different_machines_share_one_figure(tmp_path):
    dest = tmp_path / "results"
    _collect(tmp_path / "a", dest, 1.30, 0, {0: 0.5})
    assert kept_curves(dest) == {"scenario1/mg/seed0", "scenario1/mmdp/seed0"}
    # another machine trains seeds 1 and 2 (run to half the steps) and again a seed-0 pair of its own
    _collect(tmp_path / "b", dest, 1.10, 1, {1: 0.7, 2: 0.9}, last_step=500)
    got = pd.read_csv(dest / "scenario1" / "learning_curves.csv")
    assert kept_curves(dest) == {f"scenario1/{st}/seed{k}" for st in ("mg", "mmdp") for k in (0, 1, 2)}
    end = got.sort_values("step").groupby(["setting", "seed"]).last()
    assert end.loc[("mg", "seed0")].step == 1000 and end.loc[("mg", "seed0")].value == pytest.approx(0.5)
    assert end.loc[("mg", "seed2")].step <= 500 and end.loc[("mg", "seed2")].value == pytest.approx(
        0.9, abs=0.01
    )
    # one grid: every seed's points lie on seed 0's steps, so seeds average point by point
    assert set(got.step[got.seed == "seed1"]) <= set(got.step[got.seed == "seed0"])
    assert (dest / "figures" / "scenario1" / "fig4_learning_curves.png").read_bytes()[:4] == b"\x89PNG"
    (exp,) = json.loads((dest / "campaign.json").read_text())["experiments"]
    assert {"scenario1/learning_curves.csv", "figures/scenario1/fig4_learning_curves.png"} <= set(
        exp["files"]
    )
    # a later collection of seed 2 replaces that seed's curve only
    before = got.sort_values("step").groupby(["seed"]).last()
    _collect(tmp_path / "c", dest, 1.10, 2, {2: 0.2})
    end = pd.read_csv(dest / "scenario1" / "learning_curves.csv").sort_values("step").groupby(["seed"]).last()
    assert list(end.value) == pytest.approx([0.5, 0.7, 0.2], abs=0.01)  # seed 1 ends a grid step short of 500
    assert end.value.iloc[1] == before.value.iloc[1]  # a kept curve is not moved by merging


def test_seeds_trained_with_different_blocks_are_separate_bands_of_fig4():
    """A warm-started seed merged beside seeds trained from scratch is not averaged with them: the
    merged curves keep each run's block, and the legend has one band per block with its seeds."""
    from evaluation.report.learning_curves import band_labels
    from wildfire_spoa.campaign.results import merge_curves

    def curve(setting: str, seed: int, block: str | None, end: float) -> pd.DataFrame:
        steps = np.linspace(0, 1000, 11)
        d = pd.DataFrame(
            {
                "setting": setting,
                "seed": f"seed{seed}",
                "metric": "healthy_fraction",
                "step": steps,
                "value": end,
            }
        )
        return d if block is None else d.assign(block=block)

    new = pd.concat([curve("mmdp", 0, "warm", 0.8), curve("mg", 0, "warm-mg", 0.7)])
    old = pd.concat(
        [curve("mmdp", k, None, 0.3) for k in (0, 1, 2)] + [curve("mg", k, None, 0.6) for k in (1, 2)]
    )
    old = old.assign(block=np.where(old.setting == "mmdp", "long", "warm-mg"))
    merged = merge_curves(new, old)
    runs = merged.groupby(["setting", "seed"]).block.first().to_dict()
    assert runs == {
        ("mmdp", "seed0"): "warm",  # the new run replaces the kept seed 0
        ("mmdp", "seed1"): "long",
        ("mmdp", "seed2"): "long",
        **{("mg", f"seed{k}"): "warm-mg" for k in (0, 1, 2)},
    }
    assert set(band_labels(merged)) == {
        "mmdp (long), 2 seeds",
        "mmdp (warm), 1 seed",
        "mg (warm-mg), 3 seeds",
    }
    # curves kept before they carried a block are labelled as such, not merged into a known one
    unknown = merge_curves(new, old.drop(columns="block"))
    assert "mmdp (block unknown), 2 seeds" in set(band_labels(unknown))


def test_a_collection_killed_midway_keeps_the_merged_learning_curves(tmp_path, monkeypatch):
    import wildfire_spoa.campaign.results as results

    dest = tmp_path / "results"
    _collect(tmp_path / "a", dest, 1.30, 0, {0: 0.5})
    _collect(tmp_path / "b", dest, 1.10, 1, {1: 0.7})  # seed 1's curve, merged in from elsewhere
    kept = (dest / "scenario1" / "learning_curves.csv").read_text()
    monkeypatch.setattr(results, "curves_into_results", killed)  # the files copied, the curves not yet merged
    with pytest.raises(KeyboardInterrupt):
        _collect(tmp_path / "a", dest, 1.25, 0, {0: 0.5})  # the first machine collects its pair again
    assert (dest / "scenario1" / "learning_curves.csv").read_text() == kept


def test_a_collection_killed_after_copying_leaves_results_as_they_were(tmp_path, monkeypatch):
    """Killed once table3.csv is rewritten, the scenario's files copied and the curves merged: not
    one file of results/ has changed (no scenario half-replaced), and nothing is left beside it."""
    import wildfire_spoa.campaign.results as results

    dest = tmp_path / "results"
    _collect(tmp_path / "a", dest, 1.30, 0, {0: 0.5})
    before = {f.relative_to(dest): f.read_bytes() for f in dest.rglob("*") if f.is_file()}
    monkeypatch.setattr(results, "fig8_from_results", killed)
    with pytest.raises(KeyboardInterrupt):
        _collect(tmp_path / "b", dest, 1.10, 1, {1: 0.7})
    assert {f.relative_to(dest): f.read_bytes() for f in dest.rglob("*") if f.is_file()} == before
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith("results")] == ["results"]


def test_cpu_minutes_count_the_nash_gap(tmp_path):
    """An MG run's Nash gap adds its best responses' minutes (one core each, from their TensorBoard
    events) and its evaluations' minutes times the workers its nashgap.json names."""
    from torch.utils.tensorboard import SummaryWriter

    from wildfire_spoa.settings import DEFAULT_EVAL_WORKERS

    runs = tmp_path / "runs"
    for setting in ("mg", "mmdp"):
        _trained_run(runs, "scenario1", setting)
    gap = runs / "scenario1" / "mg" / "seed0" / "nashgap"
    for agent, (before, after) in enumerate([(6, 4), (3, 2)]):
        writer = SummaryWriter(str(gap / f"agent{agent}" / "finetune" / "tb"))
        for k, t in enumerate(
            [0, 60, 120, 5000, 5060]
        ):  # 3 minutes of training; the 4880 s pause is left out
            writer.add_scalar("rollout/x", 1.0, k, walltime=1e9 + t)
        writer.close()
        for name, minutes in (("selection_before", before), ("report_after", after)):
            (gap / f"agent{agent}" / name).mkdir(parents=True)
            (gap / f"agent{agent}" / name / "eval.json").write_text(
                json.dumps(
                    {
                        "complete": True,
                        "started": "2026-01-01T00:00:00",
                        "finished": f"2026-01-01T00:{minutes:02d}:00",
                    }
                )
            )
    (gap / "nashgap.json").write_text(json.dumps({"workers": 3}))
    dest = tmp_path / "results"
    write_results(CAMP, runs, _report(tmp_path, "scenario1", 1.30), dest, "tiny", [])
    (exp,) = json.loads((dest / "campaign.json").read_text())["experiments"]
    by_folder = {r["folder"]: r for r in exp["runs"]}
    mg, mmdp = by_folder["scenario1/mg/seed0"], by_folder["scenario1/mmdp/seed0"]
    assert mg["nashgap_train_minutes"] == pytest.approx(6.0) and mg["nashgap_eval_minutes"] == pytest.approx(
        15.0
    )
    # 10 evaluation minutes x the default workers, plus 6 best-response minutes and 15 x 3 worker-minutes
    assert mg["cpu_minutes"] == pytest.approx(10 * DEFAULT_EVAL_WORKERS + 6 + 45)
    assert mmdp["nashgap_train_minutes"] is None and mmdp["cpu_minutes"] == pytest.approx(
        10 * DEFAULT_EVAL_WORKERS
    )
    readme = (dest / "README.md").read_text()
    assert (
        "| Nash gap min |" in readme and "| 0 | 20 | 21 |" in readme
    )  # training, evaluation (2 x 10), Nash gap (6 + 15)


def test_the_mid_fire_section_files_are_kept_and_replaced_with_their_scenario(tmp_path):
    dest, a = tmp_path / "results", tmp_path / "a"
    rep = _report(a, "scenario1", 1.30)
    (rep / "scenario1" / "spoa_by_step.csv").write_text("t,states\n0,5\n")
    (rep / "scenario1" / "predictor_metrics.json").write_text('{"heldout_states": 5}')
    (rep / "scenario1" / "spoa_vs_fire.png").write_bytes(b"png mid-fire")
    (rep / "scenario1" / "timeline.png").write_bytes(b"png timeline")
    (rep / "scenario1" / "spoa_vs_fire.pdf").write_bytes(b"pdf")  # not a small kept file
    write_results(CAMP, a / "runs", rep, dest, "tiny", [])
    assert (dest / "scenario1" / "spoa_by_step.csv").read_text() == "t,states\n0,5\n"
    assert json.loads((dest / "scenario1" / "predictor_metrics.json").read_text()) == {"heldout_states": 5}
    assert (dest / "figures" / "scenario1" / "timeline.png").read_bytes() == b"png timeline"
    assert "timeline" in (dest / "README.md").read_text()
    assert not list(dest.rglob("*.pdf"))
    # a later report of the scenario without the section removes the section's files
    b = tmp_path / "b"
    (b / "runs").mkdir(parents=True)
    write_results(CAMP, b / "runs", _report(b, "scenario1", 1.25), dest, "tiny", [])
    assert list(pd.read_csv(dest / "table3.csv").epoa) == [1.25]
    assert not (dest / "scenario1" / "spoa_by_step.csv").exists()
    assert not (dest / "figures" / "scenario1" / "spoa_vs_fire.png").exists()


def test_an_experiments_heatmaps_take_every_kept_scenario(tmp_path):
    """Fig. 6's one figure has a panel per scenario results/ keeps, the one collected on an earlier
    machine too; an experiment none of whose scenarios is kept has no figure."""
    from PIL import Image

    camp = parse_campaign(
        {
            "experiments": [
                {"id": "table3", "title": "Table 3", "scenarios": ["scenario1"], "heatmaps": "fig5_spoa"},
                {
                    "id": "fig6",
                    "title": "Fig. 6",
                    "scenarios": ["agents4", "agents6"],
                    "heatmaps": "fig6_spoa",
                },
            ],
            "paper": {"table3": {"scenario1": PAPER["scenario1"]}},
        }
    )
    dest, a, b = tmp_path / "results", tmp_path / "a", tmp_path / "b"
    (a / "runs").mkdir(parents=True)
    write_results(camp, a / "runs", _report(a, "agents4", 1.40), dest, "tiny", [])
    one = Image.open(dest / "figures" / "fig6_spoa.png").size
    assert not (dest / "figures" / "fig5_spoa.png").exists()  # scenario 1 is not collected yet
    (b / "runs").mkdir(parents=True)
    write_results(camp, b / "runs", _report(b, "agents6", 1.60), dest, "tiny", [])
    assert (dest / "agents4" / "spoa.csv").exists()  # kept from the first machine
    two = Image.open(dest / "figures" / "fig6_spoa.png").size
    assert two[0] > 1.8 * one[0]  # two panels side by side, each as wide as the one before
    assert "fig6_spoa" in (dest / "README.md").read_text()


def test_the_reports_heatmaps_figure_is_copied_unless_an_experiment_redraws_it(tmp_path):
    """The report draws Fig. 5 from the scenarios it has; results/ redraws the figure an experiment
    names from every kept scenario, and copies the report's when none names it."""
    plain = parse_campaign(
        {
            "experiments": [{"id": "table3", "title": "Table 3", "scenarios": ["scenario1"]}],
            "paper": {"table3": {"scenario1": PAPER["scenario1"]}},
        }
    )
    for camp, root in ((CAMP, "named"), (plain, "plain")):
        rep = _report(tmp_path / root, "scenario1", 1.30)
        (rep / "fig5_spoa.png").write_bytes(b"the report's fig5")
        write_results(camp, tmp_path / root / "runs", rep, tmp_path / root / "results", "tiny", [])
    named = (tmp_path / "named" / "results" / "figures" / "fig5_spoa.png").read_bytes()
    assert named.startswith(b"\x89PNG")  # drawn by results/ from spoa.csv
    assert (tmp_path / "plain" / "results" / "figures" / "fig5_spoa.png").read_bytes() == b"the report's fig5"


def test_a_figure_left_half_written_by_a_kill_is_not_collected(tmp_path):
    """A kill midway through saving a figure leaves its temporary file (``wildfire.files.part_path``),
    whose name still ends in ``.png``: results/ takes the finished figures only."""
    from wildfire.files import part_path

    dest, a = tmp_path / "results", tmp_path / "a"
    rep = _report(a, "scenario1", 1.30)
    (rep / "scenario1" / "spider_high_1_1.png").write_bytes(b"png spider")
    part_path(rep / "scenario1" / "spider_low_2_2.png", ".png").write_bytes(b"half a png")
    part_path(rep / "fig8_w.png", ".png").write_bytes(b"half a png")
    write_results(CAMP, a / "runs", rep, dest, "tiny", [])
    figures = sorted(f.name for f in (dest / "figures").rglob("*") if f.is_file())
    assert figures == ["fig5_spoa.png", "spider_high_1_1.png", "spoa_heatmap.png"]
    assert "spider_low" not in (dest / "README.md").read_text()


def test_a_run_no_report_used_is_not_recorded_as_collected(tmp_path):
    """Runs trained and evaluated here that the report did not use (no partner here, a pair that
    did not fit) are not in results/: another machine must not skip them as done."""
    from wildfire_spoa.campaign.reproduce import collected_runs

    dest, c = tmp_path / "results", tmp_path / "c"
    for sc in ("scenario1", "scenario2"):
        for setting in ("mg", "mmdp"):
            _trained_run(c / "runs", sc, setting)
    write_results(
        CAMP, c / "runs", _report(c, "scenario1", 1.30), dest, "tiny", []
    )  # reports scenario 1 only
    assert collected_runs(dest) == {"scenario1/mg/seed0", "scenario1/mmdp/seed0"}
    (exp,) = json.loads((dest / "campaign.json").read_text())["experiments"]
    by_folder = {r["folder"]: r for r in exp["runs"]}
    assert by_folder["scenario2/mg/seed0"]["evaluated"] and not by_folder["scenario2/mg/seed0"]["collected"]
    assert (
        exp["status"] == "partial"
        and "| table3 | Table 3 | partial | 2/4 |" in (dest / "README.md").read_text()
    )
    # a later machine that lacks scenario 2's runs keeps scenario 1's records and adds nothing for 2
    (tmp_path / "d" / "runs").mkdir(parents=True)
    write_results(CAMP, tmp_path / "d" / "runs", None, dest, "tiny", [])
    assert collected_runs(dest) == {"scenario1/mg/seed0", "scenario1/mmdp/seed0"}


def test_a_stale_report_folder_of_a_scenario_not_reported_is_not_collected(tmp_path):
    """A report folder keeps the subfolders of scenarios an earlier report had: only the scenarios
    of this report's Table 3 are copied, so they cannot overwrite a newer collection's files."""
    dest, a, c = tmp_path / "results", tmp_path / "a", tmp_path / "c"
    (c / "runs").mkdir(parents=True)
    earlier = _report(
        c, "scenario2", 1.50
    )  # c's earlier report of scenario 2, whose runs c has since removed
    (earlier / "scenario2" / "spoa_heatmap.png").write_bytes(b"stale png")
    write_results(
        CAMP, a / "runs", _report(a, "scenario2", 1.20), dest, "tiny", []
    )  # collected anew elsewhere
    rep = _report(c, "scenario1", 1.30)  # the same report folder: its table3.csv now has scenario 1 only
    assert (rep / "scenario2" / "spoa_heatmap.png").exists()
    write_results(CAMP, c / "runs", rep, dest, "tiny", [])
    assert (dest / "figures" / "scenario2" / "spoa_heatmap.png").read_bytes() == b"png of scenario2"
    t3 = pd.read_csv(dest / "table3.csv")
    assert dict(zip(t3.scenario, t3.epoa, strict=True)) == {"scenario1": 1.30, "scenario2": 1.20}


def test_fig8_keeps_the_points_collected_on_other_machines(tmp_path, monkeypatch):
    """Fig. 8 is drawn from every ``-w`` variant results/ keeps, not copied from one machine's report
    (which holds only the variants trained there)."""
    import evaluation.report.plots

    camp = parse_campaign(
        {
            "experiments": [
                {
                    "id": "fig8",
                    "title": "Fig. 8",
                    "settings": ["mg"],
                    "scenarios": ["scenario1-w0.0", "scenario1-w0.4", "scenario1-w0.8"],
                }
            ],
            "paper": {"table3": PAPER},
        }
    )
    drawn = []

    def fake_plot(weights, seed_means, seed_stds, stem, slope=None):
        drawn.append((list(weights), [list(m) for m in seed_means], [list(s) for s in seed_stds], slope))
        png = Path(stem).with_suffix(".png")
        png.write_bytes(b"fig8 of " + repr(weights).encode())
        return [png]  # what save_figure returns: the files written

    monkeypatch.setattr(evaluation.report.plots, "dpoa_vs_altruism", fake_plot)
    dest = tmp_path / "results"
    for root, variants in (
        ("a", {"scenario1-w0.0": 0.3, "scenario1-w0.4": 0.2}),
        ("b", {"scenario1-w0.8": 0.1}),
    ):
        rep = tmp_path / root / "report"
        rows = []
        for sc, mean in variants.items():
            rows.append(
                {c: 0.0 for c in TABLE3_COLUMNS} | {"scenario": sc, "dpoa_mean": mean, "sign": "nonpositive"}
            )
            (rep / sc).mkdir(parents=True)
            pd.DataFrame(rows[-1:]).to_csv(rep / sc / "table3.csv", index=False)
            # against one MMDP run, sPoA 1 and 1 + 2 mean: dPoA mean ``mean``, std 0
            pd.DataFrame(
                {"x": [0, 1], "y": [0, 0], "v_mg": [-1.0, -1.0 - 2 * mean], "v_mmdp": [-1.0, -1.0]}
            ).to_csv(rep / sc / "spoa.csv", index=False)
            mmdp = {"folder": "runs/scenario1/mmdp/seed0/eval", "policy": {"weights_sha256": "same"}}
            (rep / sc / "spoa.json").write_text(json.dumps({"mmdp": mmdp}))
            if sc == "scenario1-w0.4":  # two MG seeds kept per fire: dPoA means 0.2 and 0.4
                pd.DataFrame(
                    {"mg_run": ["s0", "s0", "s1", "s1"], "x": [0, 1] * 2, "y": [0] * 4}
                    | {"v_mg": [-1.0, -1.4, -1.0, -1.8]}
                ).to_csv(rep / sc / "spoa_seeds.csv", index=False)
        pd.DataFrame(rows).to_csv(rep / "table3.csv", index=False)
        (rep / "fig8_dpoa_vs_w.png").write_bytes(b"this machine's fig8")
        (tmp_path / root / "runs").mkdir(parents=True)
        write_results(camp, tmp_path / root / "runs", rep, dest, "tiny", [])
    weights, means, stds, slope = drawn[-1]
    assert weights == [0.0, 0.4, 0.8] and [len(m) for m in means] == [1, 2, 1]
    assert sum(means, []) == pytest.approx([0.3, 0.2, 0.4, 0.1]) and sum(stds, []) == pytest.approx([0] * 4)
    x, y = np.array([0.0, 0.4, 0.4, 0.8]), np.array([0.3, 0.2, 0.4, 0.1])
    assert slope.points == 4 and slope.slope == pytest.approx(np.polyfit(x, y, 1)[0])
    assert slope.ci_low <= slope.slope <= slope.ci_high
    assert (dest / "figures" / "fig8_dpoa_vs_w.png").read_bytes() == b"fig8 of [0.0, 0.4, 0.8]"
    (exp,) = json.loads((dest / "campaign.json").read_text())["experiments"]
    assert "figures/fig8_dpoa_vs_w.png" in exp["files"]


def test_a_run_evaluated_again_here_counts_this_machines_workers(tmp_path):
    """A run's CPU-minutes take the evaluation workers of the newest ledger entry that evaluated it:
    with one runs folder name on every machine, an earlier machine's entry names the same folder."""
    runs, dest = tmp_path / "runs", tmp_path / "results"
    for setting in ("mg", "mmdp"):
        _trained_run(runs, "scenario1", setting)
    mg_eval = str(runs / "scenario1" / "mg" / "seed0" / "eval")  # 10 evaluation minutes
    first = [{"experiment": "table3", "minutes": 5.0, "evaluated": [mg_eval], "eval_workers": 5}]
    write_results(CAMP, runs, _report(tmp_path, "scenario1", 1.30), dest, "tiny", first)
    shutil.rmtree(tmp_path / "report")
    again = [{"experiment": "table3", "minutes": 3.0, "evaluated": [mg_eval], "eval_workers": 1}]
    write_results(CAMP, runs, _report(tmp_path, "scenario1", 1.25), dest, "tiny", again)
    (exp,) = json.loads((dest / "campaign.json").read_text())["experiments"]
    assert {r["folder"]: r for r in exp["runs"]}["scenario1/mg/seed0"]["cpu_minutes"] == pytest.approx(10.0)


def test_the_campaign_counts_each_training_once_and_each_evaluation_once():
    """Two experiments listing one run count it once; the run evaluated again adds that evaluation
    only; the folder trained again on another machine is another run."""
    from wildfire_spoa.campaign.run_records import campaign_cpu_minutes

    run = {"folder": "scenario1/mmdp/seed0", "commit": "c", "machine": {"cpus": 2}, "train_minutes": 100.0}
    table3 = run | {"eval_minutes": 10.0, "cpu_minutes": 120.0}  # two evaluation workers
    fig8 = dict(table3)
    again = run | {"eval_minutes": 12.0, "cpu_minutes": 124.0}
    other = {"machine": {"cpus": 4}, "train_minutes": 90.0, "eval_minutes": 10.0, "cpu_minutes": 110.0}
    elsewhere = run | other
    assert campaign_cpu_minutes([table3, fig8]) == pytest.approx(120.0)
    assert campaign_cpu_minutes([table3, fig8, again]) == pytest.approx(100.0 + 20.0 + 24.0)
    assert campaign_cpu_minutes([table3, again, elsewhere]) == pytest.approx(144.0 + 110.0)
    untrained = {"folder": "scenario2/mg/seed0", "train_minutes": None, "cpu_minutes": 0.0}
    assert campaign_cpu_minutes([table3, untrained]) == pytest.approx(120.0)


def test_the_curve_of_a_run_under_way_is_not_collected(tmp_path):
    """The report plots runs still training; results/ keeps a run's curve once it is whole, so a
    machine with seed 1 half-trained keeps the complete seed-1 curve collected elsewhere."""
    dest = tmp_path / "results"
    _collect(tmp_path / "a", dest, 1.30, 0, {0: 0.5, 1: 0.7})
    _collect(tmp_path / "b", dest, 1.25, 0, {0: 0.4, 1: 0.1}, last_step=500, trained=[0])
    end = pd.read_csv(dest / "scenario1" / "learning_curves.csv").sort_values("step").groupby(["seed"]).last()
    assert list(end.value) == pytest.approx([0.4, 0.7], abs=0.01)  # seed 0 replaced, seed 1 kept whole


def test_the_mmdp_run_a_fig8_variant_borrows_is_collected_with_it(tmp_path):
    """A Fig. 8 variant's report names the MMDP run of its base scenario: that run is collected
    too (its own scenario has no report here), whether the report named it absolute or relative."""
    import os

    from wildfire_spoa.campaign.reproduce import collected_runs

    camp = parse_campaign(
        {
            "experiments": [
                {"id": "table3", "title": "Table 3", "scenarios": ["scenario1"]},
                {"id": "fig8", "title": "Fig. 8", "scenarios": ["scenario1-w0.4"], "settings": ["mg"]},
            ],
            "paper": {"table3": PAPER},
        }
    )
    for relative in (False, True):
        root = tmp_path / f"relative{relative}"
        _trained_run(root / "runs", "scenario1", "mmdp")
        _trained_run(root / "runs", "scenario1-w0.4", "mg")
        rep = _report(root, "scenario1-w0.4", 1.30)
        pair = json.loads((rep / "scenario1-w0.4" / "spoa.json").read_text())
        mmdp = root / "runs" / "scenario1" / "mmdp" / "seed0" / "eval"
        pair["mmdp"]["folder"] = os.path.relpath(mmdp) if relative else str(mmdp.resolve())
        (rep / "scenario1-w0.4" / "spoa.json").write_text(json.dumps(pair))
        dest = root / "results"
        write_results(camp, Path(os.path.relpath(root / "runs")), rep, dest, "tiny", [])
        assert collected_runs(dest) == {"scenario1-w0.4/mg/seed0", "scenario1/mmdp/seed0"}


def test_fig8s_own_mmdp_run_leaves_table3s_record_of_that_folder_alone(tmp_path):
    """Machine A collects scenario 1's pair; machine B trains the MMDP run of scenario 1 again for a
    Fig. 8 variant (sPoA pairs evaluations of one machine) and reports only that variant. Table 3's
    record of scenario1/mmdp/seed0 stays A's (its row is A's pair), Fig. 8's names B's, and the
    CPU-hours count both runs."""
    from wildfire_spoa.settings import DEFAULT_EVAL_WORKERS

    camp = parse_campaign(
        {
            "experiments": [
                {"id": "table3", "title": "Table 3", "scenarios": ["scenario1"]},
                {"id": "fig8", "title": "Fig. 8", "scenarios": ["scenario1-w0.4"], "settings": ["mg"]},
            ],
            "paper": {"table3": PAPER},
        }
    )

    def trained(root: Path, scenario: str, setting: str, commit: str) -> None:
        _trained_run(root / "runs", scenario, setting)
        conf = root / "runs" / scenario / setting / "seed0" / "config.json"
        conf.write_text(json.dumps(json.loads(conf.read_text()) | {"provenance": {"git_commit": commit}}))

    dest = tmp_path / "results"
    a, b = tmp_path / "a", tmp_path / "b"
    for setting in ("mg", "mmdp"):
        trained(a, "scenario1", setting, "A")
    write_results(camp, a / "runs", _report(a, "scenario1", 1.30), dest, "tiny", [])
    trained(b, "scenario1", "mmdp", "B")
    trained(b, "scenario1-w0.4", "mg", "B")
    rep = _report(b, "scenario1-w0.4", 1.10)
    pair = json.loads((rep / "scenario1-w0.4" / "spoa.json").read_text())
    pair["mmdp"]["folder"] = str((b / "runs" / "scenario1" / "mmdp" / "seed0" / "eval").resolve())
    (rep / "scenario1-w0.4" / "spoa.json").write_text(json.dumps(pair))
    write_results(camp, b / "runs", rep, dest, "tiny", [])
    meta = json.loads((dest / "campaign.json").read_text())
    recs = {e["id"]: {r["folder"]: r for r in e["runs"]} for e in meta["experiments"]}
    assert recs["table3"]["scenario1/mmdp/seed0"]["commit"] == "A"
    assert recs["fig8"]["scenario1/mmdp/seed0"]["commit"] == "B" and set(recs["fig8"]) == {
        "scenario1-w0.4/mg/seed0",
        "scenario1/mmdp/seed0",
    }
    assert all(r["collected"] for e in recs.values() for r in e.values())
    assert meta["cpu_hours"] == pytest.approx(
        4 * 10 * DEFAULT_EVAL_WORKERS / 60
    )  # 4 runs, 10 eval minutes each


def test_the_readme_names_the_machines_of_trained_runs_only():
    """A run that has only started training (its config names the machine) is no machine of the
    experiment's yet: a row that is not started says so."""
    from wildfire_spoa.campaign.results_readme import readme

    machine = {"cpus": 2, "processor": "x86_64"}
    started = {
        "folder": "scenario1/mmdp/seed0",
        "trained": False,
        "evaluated": False,
        "commit": "c",
        "machine": machine,
        "train_minutes": None,
        "eval_minutes": None,
    }
    exp = {
        "id": "table3",
        "title": "T",
        "status": "not started",
        "runs": [started],
        "files": [],
        "behaviour_states_paper": {},
        "behaviour_states_forest": {},
    }
    row = next(line for line in readme(CAMP, [exp], "", "", 0.0).splitlines() if line.startswith("| table3"))
    assert "| not started | 0/1 | — | — |" in row
    exp["runs"] = [started | {"trained": True}]
    row = next(line for line in readme(CAMP, [exp], "", "", 0.0).splitlines() if line.startswith("| table3"))
    assert "2 CPUs, x86_64" in row


def test_the_readme_names_every_commit_and_machine_that_trained_a_run(tmp_path):
    """A run resumed by later code on another machine lists both sessions in its config; its record
    and the experiment's row name both commits and both machines, not only the last session's."""
    from wildfire_spoa.campaign.results_readme import readme
    from wildfire_spoa.campaign.run_records import run_record

    _trained_run(tmp_path, "scenario1", "mmdp")
    conf = tmp_path / "scenario1" / "mmdp" / "seed0" / "config.json"
    a, b = {"cpus": 2, "processor": "x86_64"}, {"cpus": 8, "processor": "arm64"}
    sessions = [
        {"git_commit": "aaaa", "machine": a},
        {"git_commit": "bbbb", "machine": a},
        {"git_commit": "aaaa", "machine": b},
    ]
    conf.write_text(json.dumps({"provenance": sessions[-1], "sessions": sessions}))
    rec = run_record(tmp_path, "scenario1", "mmdp", 0)
    assert rec["commit"] == "aaaa" and rec["commits"] == ["aaaa", "bbbb"] and rec["machines"] == [a, b]
    exp = {
        "id": "table3",
        "title": "T",
        "status": "partial",
        "runs": [rec],
        "files": [],
        "behaviour_states_paper": {},
        "behaviour_states_forest": {},
    }
    row = next(line for line in readme(CAMP, [exp], "", "", 0.0).splitlines() if line.startswith("| table3"))
    assert "| aaaa, bbbb |" in row and "2 CPUs, x86_64; 8 CPUs, arm64" in row


def test_a_collection_keeps_the_epoa_by_step_table(tmp_path):
    """``epoa_by_step.csv`` is written by ``wildfire-spoa epoa-by-step`` from checkpoints no report
    has: a newer collection of its scenario drops the report's stale files but keeps it."""
    dest, a, c = tmp_path / "results", tmp_path / "a", tmp_path / "c"
    for root in (a, c):
        (root / "runs").mkdir(parents=True)
    write_results(CAMP, a / "runs", _report(a, "scenario1", 1.30), dest, "tiny", [])
    (dest / "scenario1" / "epoa_by_step.csv").write_text("agent_steps,epoa\n100,1.5\n")
    (dest / "scenario1" / "old_report_file.csv").write_text("x\n")
    write_results(CAMP, c / "runs", _report(c, "scenario1", 1.25), dest, "tiny", [])
    assert (dest / "scenario1" / "epoa_by_step.csv").read_text() == "agent_steps,epoa\n100,1.5\n"
    assert not (dest / "scenario1" / "old_report_file.csv").exists()
    (exp,) = json.loads((dest / "campaign.json").read_text())["experiments"]
    assert "scenario1/epoa_by_step.csv" in exp["files"]


def test_superseded_trainings_keep_each_earlier_training_once():
    """A folder trained again leaves its earlier training in the list, once, however often it is
    collected; a training still listed, or kept or restored with its minutes, is not superseded."""
    from wildfire_spoa.campaign.run_records import superseded_cpu_minutes, superseded_trainings

    old = {"folder": "scenario1/mg/seed0", "trained": True, "train_minutes": 100.0, "cpu_minutes": 110.0}
    same = old | {"cpu_minutes": 112.0}  # evaluated again: the same training
    new = old | {"train_minutes": 90.0, "cpu_minutes": 95.0}
    assert superseded_trainings([], [old], [same], "d") == []
    first = superseded_trainings([], [old], [new], "d")
    assert [(r["train_minutes"], r["superseded_on"]) for r in first] == [(100.0, "d")]
    again = superseded_trainings(first, [new, old], [new | {"train_minutes": 80.0}], "e")
    assert [r["train_minutes"] for r in again] == [100.0, 90.0]
    assert superseded_cpu_minutes(again) == pytest.approx(110.0 + 95.0)
    untrained = {"folder": "scenario2/mg/seed0", "trained": False, "train_minutes": None}
    assert superseded_trainings([], [untrained], [], "d") == []


def test_a_folder_trained_again_keeps_its_first_trainings_cpu_hours(tmp_path):
    """Collecting a retrained run moves the record it replaces to ``superseded_runs``, and the
    campaign's CPU-hours still count that first training."""
    runs, dest = tmp_path / "runs", tmp_path / "results"
    for setting in ("mg", "mmdp"):
        _trained_run(runs, "scenario1", setting)
    write_results(CAMP, runs, _report(tmp_path, "scenario1", 1.30), dest, "tiny", [])
    meta = json.loads((dest / "campaign.json").read_text())
    first_hours = meta["cpu_hours"]
    (exp,) = meta["experiments"]
    mg = next(r for r in exp["runs"] if r["folder"] == "scenario1/mg/seed0")
    mg |= {"train_minutes": 120.0, "cpu_minutes": mg["cpu_minutes"] + 120.0, "commit": "first"}
    (dest / "campaign.json").write_text(json.dumps(meta))
    shutil.rmtree(tmp_path / "report")
    write_results(CAMP, runs, _report(tmp_path, "scenario1", 1.25), dest, "tiny", [])
    meta = json.loads((dest / "campaign.json").read_text())
    assert [(r["folder"], r["commit"], r["train_minutes"]) for r in meta["superseded_runs"]] == [
        ("scenario1/mg/seed0", "first", 120.0)
    ]
    assert meta["cpu_hours_superseded"] == pytest.approx(mg["cpu_minutes"] / 60)
    assert meta["cpu_hours"] == pytest.approx(first_hours + mg["cpu_minutes"] / 60)
    assert "went to runs since trained again" in (dest / "README.md").read_text()
