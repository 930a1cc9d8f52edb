"""``wildfire-spoa reproduce``: the campaign file, its checks, results/ and the resumable campaign."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from evaluation.report.build import altruism_families
from wildfire import load_scenario
from wildfire_spoa.campaign.experiments import load_campaign, parse_campaign
from wildfire_spoa.campaign.reproduce import PlannedExperiment
from wildfire_spoa.campaign.results_readme import comparison_markdown, comparison_table
from wildfire_spoa.campaign.run_minutes import training_minutes
from wildfire_spoa.jobs import JobError, TrainJob

PAPER = {"scenario1": {"epoa": 1.22, "dpoa_mean": 0.10, "dpoa_std": 0.16, "dpoa_max": 0.85}}


def _camp(**extra) -> dict:
    exp = {"id": "table3", "title": "Table 3", "scenarios": ["scenario1"], **extra}
    return {"experiments": [exp], "paper": {"table3": PAPER}}


def test_shipped_campaign_loads_and_converts_the_papers_coordinates():
    camp = load_campaign()
    ids = [e.id for e in camp.experiments]
    assert ids[0] == "table3" and {"fig4", "fig6", "fig7", "fig8", "fig9_10"} <= set(ids)
    assert sorted(camp.paper_table3) == [f"scenario{k}" for k in range(1, 6)]
    fig = camp.by_id("fig9_10")
    # walled (the published env's) (7, 4) and (13, 8) are forest (6, 3) and (12, 7)
    assert fig.behaviour_states["scenario3"] == ((6, 3), (12, 7))
    assert fig.paper_states["scenario3"] == ((7, 4), (13, 8))
    assert camp.by_id("fig8").settings == ("mg",)
    # Fig. 8's five points and the w = 1 control are MG runs of its own, one per w, beside one MMDP run
    fig8_w = [load_scenario(s).altruism_weight for s in camp.by_id("fig8").scenarios]
    assert fig8_w == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    # every experiment's MG runs get a Nash gap: candidates of a tenth of each agent's budget each
    assert all(e.nashgap_share == 0.1 for e in camp.experiments)
    # Fig. 5 and Fig. 6 are each one figure of their scenarios' heatmaps side by side
    assert [(e.id, e.heatmaps) for e in camp.experiments if e.heatmaps] == [
        ("table3", "fig5_spoa"),
        ("fig6", "fig6_spoa"),
    ]
    # --only fig8 brings in what it needs (scenario1's MMDP run, in table3)
    assert [e.id for e in camp.select(["fig8"])] == ["table3", "fig8"]
    # --scenarios narrows the chosen experiments to a share of their runs
    share = camp.narrow(camp.select(["table3", "fig9_10", "fig4"]), ["scenario3"])
    assert [(e.id, e.scenarios) for e in share] == [("table3", ("scenario3",)), ("fig9_10", ("scenario3",))]
    assert share[1].behaviour_states == fig.behaviour_states
    # --seeds narrows to a share of the seeds (the preset's where an experiment names none)
    share = camp.narrow(camp.select(["table3", "fig4"]), ["scenario1"], [1], (0,))
    assert [(e.id, e.scenarios, e.seeds) for e in share] == [
        ("table3", ("scenario1",), (1,)),  # Table 3's MG seeds are 0-2 (its MMDP seed is 0)
        ("fig4", ("scenario1",), (1,)),
    ]
    assert share[0].mmdp_seeds == (0,)
    with pytest.raises(
        JobError, match=r"--seeds 5 is invalid: a seed of the chosen experiments \(\[0, 1, 2\]\)"
    ):
        camp.narrow(camp.select(["fig4"]), None, [5], (0,))


@pytest.mark.parametrize(
    "extra, field",
    [
        ({"seeds": [0, 0]}, "table3.seeds"),
        ({"seeds": [-1]}, "table3.seeds"),
        ({"settings": ["coop"]}, "table3.settings"),
        ({"colour": "red"}, "key"),
        ({"needs": ["fig4"]}, "table3.needs"),
        ({"paper_coordinates": "latlon"}, "table3.paper_coordinates"),
        ({"behaviour_states": {"scenario1": [[1]]}}, "behaviour_states.scenario1"),
        ({"behaviour_states": {"scenario2": [[1, 1]]}}, "table3.behaviour_states"),
        ({"scenarios": ["nosuchscenario"]}, "table3.scenarios"),
        ({"nashgap_share": 0}, "table3.nashgap_share"),
        ({"nashgap_share": 1.5}, "table3.nashgap_share"),
        ({"nashgap_share": True}, "table3.nashgap_share"),
        ({"heatmaps": "spoa"}, "table3.heatmaps"),  # results/ lists figures/fig*.png only
        ({"heatmaps": "fig6/../x"}, "table3.heatmaps"),
        ({"heatmaps": "fig8_dpoa_vs_w"}, "table3.heatmaps"),  # Fig. 8's own file
    ],
)
def test_campaign_refuses_bad_fields_by_name(extra, field):
    with pytest.raises(JobError, match=field.replace(".", r"\.")):
        parse_campaign(_camp(**extra))


def test_comparison_against_the_paper_and_the_target():
    row = {
        "scenario": "scenario1",
        "epoa": 1.30,
        "dpoa_mean": 0.2,
        "dpoa_std": 0.1,
        "dpoa_max": 0.9,
        "epoa_ci_low": 1.25,
        "epoa_ci_high": 1.35,
        "authors_epoa": 1.35,
        "authors_dpoa_mean": 0.1,
        "authors_dpoa_std": 0.2,
        "authors_dpoa_max": 0.9,
    }
    camp = parse_campaign(_camp())
    cmp = comparison_table(camp, pd.DataFrame([row]))
    r = cmp.iloc[0]
    # |1.30 - 1.22| = 0.08 <= 0.1; |1.35 - 1.22| = 0.13 > 0.1
    assert r.within_target and not r.within_target_authors
    assert r.paper_epoa == 1.22 and r.ours_epoa == 1.30 and r.authors_dpoa_std == 0.2
    md = comparison_markdown(cmp, 0.1)
    assert "1.220 / 1.300 / 1.350" in md and "[1.250, 1.350]" in md and "yes / no" in md
    assert "| scenario1 | not recorded |" in md  # a row kept from before rows named their blocks
    blocks = comparison_table(camp, pd.DataFrame([{**row, "mg_block": "warm-mg", "mmdp_block": "warm"}]))
    assert "| scenario1 | warm-mg / warm |" in comparison_markdown(blocks, 0.1)
    empty = comparison_table(camp, pd.DataFrame([{**row, "scenario": "other"}]))
    assert "not run yet" in comparison_markdown(empty, 0.1)


def test_training_minutes_sum_within_sessions(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    w = SummaryWriter(str(tmp_path / "tb" / "agent0_0"))
    for step, t in enumerate([1000.0, 1030.0, 1090.0, 5000.0, 5060.0]):  # a stop of over an hour
        w.add_scalar("x", 1.0, step, walltime=t)
    w.close()
    # 30 + 60 s in the first session, 60 s in the second: the 3910 s stop is left out
    assert training_minutes(tmp_path) == pytest.approx(150 / 60)


def test_fig8_takes_w_from_the_games_and_prefers_the_w_variant():
    rows = [
        {"scenario": s, "dpoa_mean": k}
        for k, s in enumerate(["scenario1", "scenario1-w0.2", "scenario1-w0.6", "scenario2"])
    ]
    cfgs = [load_scenario(s) for s in ("scenario1", "scenario1-w0.2", "scenario1-w0.6", "scenario2")]
    fams = altruism_families(rows, cfgs)
    assert list(fams) == ["scenario1"]
    assert [(w, r["scenario"]) for w, r in fams["scenario1"]] == [
        (0.2, "scenario1-w0.2"),
        (0.6, "scenario1-w0.6"),
    ]
    fams = altruism_families(rows[:1] + rows[2:3], [cfgs[0], cfgs[2]])
    assert [(w, r["scenario"]) for w, r in fams["scenario1"]] == [(0.2, "scenario1"), (0.6, "scenario1-w0.6")]


def _reproduce(tmp_path: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [
        sys.executable,
        "-m",
        "wildfire_spoa",
        "reproduce",
        "--preset",
        "tiny",
        "--runs",
        str(tmp_path / "runs"),
        "--results",
        str(tmp_path / "results"),
        "--no-progress",
        *extra,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


def test_reproduce_refuses_bad_input_before_any_work(tmp_path):
    r = _reproduce(tmp_path, "--only", "fig99")
    assert r.returncode == 2 and "fig99" in r.stderr and "table3" in r.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text(json.dumps(_camp(seeds=[0, 0])))
    r = _reproduce(tmp_path, "--campaign", str(bad))
    assert r.returncode == 2 and "table3.seeds" in r.stderr
    r = _reproduce(tmp_path, "--jobs", "0")
    assert r.returncode == 2 and "--jobs" in r.stderr
    r = _reproduce(tmp_path, "--only", "table3", "--scenarios", "windy1")
    assert r.returncode == 2 and "--scenarios windy1" in r.stderr and "scenario5" in r.stderr
    assert not (tmp_path / "runs").exists() and not (tmp_path / "results").exists()
    blocker = tmp_path / "a-file"  # results/ under a file: named, not a traceback of its recovery
    blocker.write_text("")
    r = _reproduce(tmp_path, "--results", str(blocker / "results"))
    assert r.returncode == 2 and "--results" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow  # three tiny runs, their evaluations and two reports: about a minute
def test_reproduce_runs_resumes_and_writes_results(tmp_path):
    camp = {
        "experiments": [
            {
                "id": "table3",
                "title": "Table 3",
                "scenarios": ["scenario1"],
                "nashgap_share": 0.5,
                "behaviour_states": {"scenario1": [[7, 7]]},
                "paper_coordinates": "walled",
                "heatmaps": "fig5_spoa",
            },
            {
                "id": "fig8",
                "title": "Fig. 8",
                "scenarios": ["scenario1-w0.4"],
                "settings": ["mg"],
                "needs": ["table3"],
            },
        ],
        "paper": {
            "table3": {
                **PAPER,
                "scenario2": {"epoa": 1.18, "dpoa_mean": 0.085, "dpoa_std": 0.15, "dpoa_max": 0.99},
            }
        },
    }
    path = tmp_path / "camp.yaml"
    path.write_text(json.dumps(camp))
    r = _reproduce(tmp_path, "--campaign", str(path), "--only", "fig8")
    assert r.returncode == 0, r.stderr[-3000:]
    runs, res = tmp_path / "runs", tmp_path / "results"
    assert not (runs / "scenario1-w0.4" / "mmdp").exists()  # MG only: it borrows scenario1's MMDP run
    ours = pd.read_csv(res / "table3.csv")
    report = pd.read_csv(runs / "report" / "table3.csv")
    for col in ("mg_runs", "mmdp_runs"):  # results/ names the runs folder `runs`, not its absolute path
        report[col] = report[col].str.replace(str(runs.resolve()), "runs")
    assert list(ours.scenario) == ["scenario1"]  # only the paper's Table 3 scenarios
    pd.testing.assert_frame_equal(
        ours.reset_index(drop=True), report[report.scenario == "scenario1"].reset_index(drop=True)
    )
    md = (res / "table3.md").read_text()
    assert (
        f"1.220 / {report.epoa[report.scenario == 'scenario1'].iloc[0]:.3f} /" in md and "not run yet" in md
    )
    meta = json.loads((res / "campaign.json").read_text())
    assert [e["status"] for e in meta["experiments"]] == ["done", "done"]
    # table3 asks for the MG run's Nash gap (fig8 does not): its per-agent gains are kept
    gap = json.loads((runs / "scenario1" / "mg" / "seed0" / "nashgap" / "nashgap.json").read_text())
    # 0.5 * 1024 agent-steps / 2 agents; tiny's Nash-gap episodes, as the main job's
    assert gap["budget"] == 256 and gap["episodes"] == 2
    assert not (runs / "scenario1-w0.4" / "mg" / "seed0" / "nashgap").exists()
    assert len(pd.read_csv(res / "scenario1" / "nashgap_agents.csv")) == 2 and np.isfinite(
        ours.nashconv.iloc[0]
    )
    cands = pd.read_csv(res / "scenario1" / "nashgap_candidates.csv")  # every candidate, not only the chosen
    assert sorted(set(cands.agent)) == [0, 1] and (cands.candidate == "unchanged").sum() == 2
    assert all(r["commit"] for e in meta["experiments"] for r in e["runs"])
    t3_mg = next(r for r in meta["experiments"][0]["runs"] if r["setting"] == "mg")
    assert (
        t3_mg["nashgap_train_minutes"] > 0 and t3_mg["nashgap_workers"] == gap["workers"] > 0
    )  # CPU-minutes count it
    assert (res / "figures" / "fig8_dpoa_vs_w.png").exists() and (res / "figures" / "fig5_spoa.png").exists()
    assert "w=0.2: scenario1, w=0.4: scenario1-w0.4" in (runs / "report" / "report.md").read_text()
    beh = pd.read_csv(res / "scenario1" / "behaviour.csv")
    chosen = beh[beh.which == "chosen"]
    assert set(zip(chosen.state_x, chosen.state_y, strict=True)) == {(6, 6)}  # walled (7, 7)
    assert (res / "figures" / "scenario1" / "spider_chosen_6_6.png").exists()
    readme = (res / "README.md").read_text()
    assert "paper (7, 7) = ours (6, 6)" in readme and "| table3 | Table 3 | done | 2/2 |" in readme
    assert "## Beyond Table 3" in readme and "| scenario1-w0.4 | w 0.4 |" in readme  # Fig. 8's point, by w
    assert not list(res.rglob("*.npz")) and not list(res.rglob("*.safetensors"))  # small files only
    ledger = (runs / "reproduce.jsonl").read_text().splitlines()
    assert [json.loads(x)["experiment"] for x in ledger] == ["table3", "fig8"]

    # run again: nothing is trained or evaluated again, results are rebuilt the same; notes.md is kept
    (res / "notes.md").write_text("Scenario 1 differs because the runs are tiny.\n")
    before = (res / "table3.csv").read_bytes()
    r = _reproduce(tmp_path, "--campaign", str(path))
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.count("every run trained and evaluated, skipped") == 2
    assert len((runs / "reproduce.jsonl").read_text().splitlines()) == 2
    assert (res / "table3.csv").read_bytes() == before
    assert "Scenario 1 differs because the runs are tiny." in (res / "README.md").read_text()


@pytest.mark.slow  # a tiny pair trained, evaluated and collected, then evaluated again: about a minute
def test_collect_only_re_derives_results_from_the_kept_models(tmp_path):
    """On a machine whose runs/ lacks the runs, ``--collect-only`` restores them from
    results/models and evaluates them there; the same weights and evaluation seed give the same
    Table 3, and the ledger records the evaluations."""
    import shutil

    from wildfire_spoa.campaign.kept_models import keep_run

    path = tmp_path / "camp.yaml"
    path.write_text(json.dumps(_camp()))
    assert (r := _reproduce(tmp_path, "--campaign", str(path))).returncode == 0, r.stderr[-3000:]
    runs, res = tmp_path / "runs", tmp_path / "results"
    before = (res / "table3.csv").read_text()
    for setting in ("mg", "mmdp"):
        keep_run(runs / "scenario1" / setting / "seed0", res, f"scenario1/{setting}/seed0")
    shutil.rmtree(runs)
    r = _reproduce(tmp_path, "--campaign", str(path), "--collect-only")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "restored from" in r.stdout and "scenario1/mg/seed0" in r.stdout
    assert (runs / "scenario1" / "mg" / "seed0" / "eval" / "eval.json").exists()  # evaluated here again
    assert (res / "table3.csv").read_text() == before
    (entry,) = [json.loads(x) for x in (runs / "reproduce.jsonl").read_text().splitlines()]
    assert sorted(Path(f).parent.parent.name for f in entry["evaluated"]) == ["mg", "mmdp"]
    assert entry["trained"] == []


def test_runs_done_on_another_machine_are_skipped_unless_a_scenario_needs_them(tmp_path, capsys):
    from wildfire_spoa.campaign.reproduce import open_units, plan, skipped_runs
    from wildfire_spoa.cli import build_parser
    from wildfire_spoa.settings import load_presets

    camp = load_campaign()
    done = {"scenario1/mg/seed0", "scenario1/mmdp/seed0", "scenario2/mg/seed0"}
    only = lambda *ids: [(e, [0, 1, 2] if e.id == "fig4" else [0]) for e in camp.select(list(ids))]  # noqa: E731
    skipped = lambda chosen, *a: skipped_runs(chosen, done, open_units(chosen, done, *a))  # noqa: E731
    # Table 3: scenario 1's pair is done elsewhere; scenario 2 has a run to do, so its whole pair is needed
    assert skipped(only("table3")) == {"scenario1/mg/seed0", "scenario1/mmdp/seed0"}
    # Fig. 4 plots every seed's curve, Fig. 8 pairs with scenario 1's MMDP run: both need them here
    assert skipped(only("fig4")) == set()
    assert skipped(only("fig8")) == {"scenario1/mg/seed0"}  # table3's; fig8 borrows only the MMDP
    # where results/ keeps seed 0's learning curves, Fig. 4 needs only the seeds still to train
    seed0 = {"scenario1/mg/seed0", "scenario1/mmdp/seed0"}
    assert skipped(only("fig4"), seed0) == seed0
    assert skipped(only("fig4"), {"scenario1/mg/seed0"}) == set()  # one curve is not enough
    # a share of one seed still counts Fig. 4 as plotted over seeds
    assert skipped([(camp.by_id("fig4"), [0])], set(), {"fig4"}) == set()
    assert skipped([(camp.by_id("fig4"), [0])], set()) == seed0

    results = tmp_path / "results"
    results.mkdir()
    runs = [{"folder": f, "trained": True, "evaluated": True} for f in sorted(done)]
    (results / "campaign.json").write_text(json.dumps({"experiments": [{"id": "table3", "runs": runs}]}))
    presets = load_presets()
    mini = tmp_path / "camp.yaml"
    mini.write_text(
        json.dumps(
            {
                **_camp(),
                "experiments": [{"id": "table3", "title": "T", "scenarios": ["scenario1", "scenario2"]}],
            }
        )
    )
    argv = [
        "reproduce",
        "--preset",
        "tiny",
        "--campaign",
        str(mini),
        "--runs",
        str(tmp_path / "runs"),
        "--results",
        str(results),
    ]
    for extra, want in (
        ([], ["scenario2/mmdp/seed0", "scenario2/mg/seed0"]),
        (
            ["--retrain-collected"],
            ["scenario1/mmdp/seed0", "scenario1/mg/seed0", "scenario2/mmdp/seed0", "scenario2/mg/seed0"],
        ),
    ):
        _, planned = plan(build_parser(presets).parse_args(argv + extra), presets)
        (item,) = planned
        train, evals = item.train, item.evals
        assert [f"{j.scenario}/{j.setting}/seed{j.seed}" for j in train] == want
        assert len(evals) == len(want)
    # --collect-only trains nothing, so it reports no run as skipped
    capsys.readouterr()
    plan(build_parser(presets).parse_args(argv + ["--collect-only"]), presets)
    assert "skipped" not in capsys.readouterr().out


def test_a_collection_killed_mid_swap_does_not_make_the_next_plan_retrain_what_it_holds(tmp_path):
    """A kill between ``atomic_folder``'s two renames leaves results/ aside as ``.old``: the next
    campaign's plan reads it back first, so it skips the runs results/ records as collected."""
    from wildfire_spoa.campaign.reproduce import plan
    from wildfire_spoa.cli import build_parser
    from wildfire_spoa.settings import load_presets

    aside = tmp_path / "results.999999999-0123abcd.old"  # the swap's first rename, by a dead pid
    aside.mkdir()
    runs = [{"folder": f"scenario1/{s}/seed0", "trained": True, "evaluated": True} for s in ("mg", "mmdp")]
    (aside / "campaign.json").write_text(json.dumps({"experiments": [{"id": "table3", "runs": runs}]}))
    mini = tmp_path / "camp.yaml"
    mini.write_text(json.dumps(_camp()))
    presets = load_presets()
    argv = [
        "reproduce",
        "--preset",
        "tiny",
        "--campaign",
        str(mini),
        "--runs",
        str(tmp_path / "runs"),
        "--results",
        str(tmp_path / "results"),
    ]
    _, (item,) = plan(build_parser(presets).parse_args(argv), presets)
    train, evals = item.train, item.evals
    assert (train, evals) == ([], []) and (tmp_path / "results" / "campaign.json").is_file()
    assert not aside.exists()


def test_a_collected_run_kept_for_a_later_experiment_trains_in_that_experiments_turn(tmp_path):
    """Table 3 is in results/ but its scenario 1 MMDP run is not on this machine: Fig. 8 borrows it,
    so it trains (and is evaluated) in Fig. 8's turn, after Fig. 7's pair and Fig. 4's new seeds,
    not first in Table 3's, and ahead of the w-runs that pair with it; in Fig. 4's turn instead
    where Fig. 4 still needs seed 0's curves."""
    from wildfire_spoa.campaign.reproduce import plan
    from wildfire_spoa.cli import build_parser
    from wildfire_spoa.settings import load_presets

    results = tmp_path / "results"
    results.mkdir()
    # Table 3's runs: three MG seeds and one MMDP seed per scenario
    t3 = [f"scenario{k}/{r}" for k in range(1, 6) for r in ("mmdp/seed0", "mg/seed0", "mg/seed1", "mg/seed2")]
    runs = [{"folder": f, "trained": True, "evaluated": True} for f in t3]
    (results / "campaign.json").write_text(json.dumps({"experiments": [{"id": "table3", "runs": runs}]}))
    presets = load_presets()
    argv = [
        "reproduce",
        "--preset",
        "tiny",
        "--only",
        "fig7",
        "fig4",
        "fig8",
        "--runs",
        str(tmp_path / "runs"),
        "--results",
        str(results),
    ]

    def turns() -> dict[str, tuple[list[str], list[str]]]:
        _, planned = plan(build_parser(presets).parse_args(argv), presets)
        assert [x.experiment.id for x in planned] == ["table3", "fig7", "fig4", "fig8"]
        name = lambda j: f"{j.scenario}/{j.setting}/seed{j.seed}"  # noqa: E731
        return {
            x.experiment.id: ([name(j) for j in x.train], [name(e.train) for e in x.evals]) for x in planned
        }

    s1_mmdp = "scenario1/mmdp/seed0"
    (results / "scenario1").mkdir()  # Fig. 4's seed 0 curves are kept: only Fig. 8 needs the run
    pd.DataFrame({"setting": ["mg", "mmdp"], "seed": ["seed0"] * 2}).to_csv(
        results / "scenario1" / "learning_curves.csv", index=False
    )
    t = turns()
    assert t["table3"] == ([], []) and sorted(t["fig7"][0]) == ["windy1/mg/seed0", "windy1/mmdp/seed0"]
    assert s1_mmdp not in t["fig4"][0] + t["fig4"][1]
    assert t["fig8"][0][0] == s1_mmdp and t["fig8"][1][0] == s1_mmdp
    (results / "scenario1" / "learning_curves.csv").unlink()  # now Fig. 4 needs seed 0's pair again
    t = turns()
    assert s1_mmdp in t["fig4"][0] and s1_mmdp in t["fig4"][1] and t["table3"] == ([], [])
    assert s1_mmdp not in t["fig8"][0] + t["fig8"][1]


def test_a_report_that_fails_leaves_results_as_it_was(tmp_path, monkeypatch, capsys):
    """Only "nothing is evaluated here" lets a collection go on from what results/ keeps; any other
    fault of the report (a pair that does not fit) stops it, since this machine's runs would be
    recorded as done without their rows."""
    import argparse

    import wildfire_spoa.campaign.reproduce as rp
    from evaluation.report.build import NothingToReport

    class Local:
        name = "local"

        def check_shared(self, runs):
            pass

    camp = parse_campaign(_camp())
    results = tmp_path / "results"
    results.mkdir()
    (results / "campaign.json").write_text('{"experiments": []}')
    args = argparse.Namespace(
        runs=str(tmp_path / "runs"),
        results=str(results),
        collect_only=True,
        eval_workers=1,
        pairing="single",
        eval_seed=0,
        preset="tiny",
    )
    planned = [PlannedExperiment(camp.experiments[0], None, SimpleNamespace(behaviour_episodes=4), [], [])]

    def fails(*a, **k):
        raise ValueError("--mg and --mmdp evaluate different games")

    monkeypatch.setattr(rp, "run_report", fails)
    assert rp._reproduce(args, camp, planned, Local()) == 1
    err = capsys.readouterr().err
    assert "the report failed" in err and "different games" in err
    assert (results / "campaign.json").read_text() == '{"experiments": []}'

    def nothing(*a, **k):
        raise NothingToReport("no scenario has finished MG and MMDP evaluations")

    monkeypatch.setattr(rp, "run_report", nothing)
    assert rp._reproduce(args, camp, planned, Local()) == 0
    assert "no scenario finished on this machine" in capsys.readouterr().out
    assert json.loads((results / "campaign.json").read_text())["experiments"][0]["id"] == "table3"


def test_results_are_collected_after_each_experiment_that_did_work(tmp_path, monkeypatch, capsys):
    """A campaign of many sessions must not hold its finished experiments back until its last one
    ends: results/ is collected after every turn that trained or evaluated something (not after a
    skipped one, nor again at the end when the last collection holds everything). A collection
    that fails mid-campaign lets the next experiments go on and is tried again at the end, where
    its failure stops the campaign."""
    import argparse

    import wildfire_spoa.campaign.reproduce as rp
    import wildfire_spoa.campaign.results as results_mod

    class Local:
        name = "local"

        def check_shared(self, runs):
            pass

    ids = ["table3", "fig7", "fig4"]
    camp = parse_campaign(
        {
            "experiments": [{"id": i, "title": i, "scenarios": ["scenario1"]} for i in ids],
            "paper": {"table3": PAPER},
        }
    )
    a = SimpleNamespace(eval_workers=1, eval_seed=0, no_progress=True)
    planned = [
        PlannedExperiment(e, a, SimpleNamespace(behaviour_episodes=4), [], []) for e in camp.experiments
    ]
    args = argparse.Namespace(
        runs=str(tmp_path / "runs"),
        results=str(tmp_path / "results"),
        collect_only=False,
        eval_workers=1,
        pairing="single",
        eval_seed=0,
        preset="tiny",
        no_progress=True,
    )
    events: list[str] = []

    def turns(planned, backend, progress):
        for item in planned:
            events.append(f"turn {item.experiment.id}")
            yield item, [], 0.0, None

    def report(*a, **k):
        events.append("report")
        if failing:
            failing.pop()
            raise ValueError("--mg and --mmdp evaluate different games")
        return tmp_path / "runs" / "report"

    monkeypatch.setattr(rp, "trained_in_turn", turns)
    monkeypatch.setattr(  # fig7: all done, skipped
        rp,
        "execute",
        lambda exp, job, a, trained, started, backend, report: None if exp.id == "fig7" else report(),
    )
    monkeypatch.setattr(rp, "run_report", report)
    monkeypatch.setattr(
        results_mod, "write_results", lambda camp, runs, rep, dest, *a: events.append("write") or dest
    )

    failing = [True]  # table3's collection fails; fig4's holds everything: no collection at the end
    assert rp._reproduce(args, camp, planned, Local()) == 0
    assert events == ["turn table3", "report", "turn fig7", "turn fig4", "report", "write"]
    out = capsys.readouterr().out
    assert (
        "collecting after table3 failed (JobError: " in out
        and "different games); the campaign goes on" in out
    )
    assert "experiment fig4: collected into" in out

    events.clear()
    planned = planned[:1]  # the last turn's collection fails: the one at the end fails too, and says so
    failing = [True, True]
    assert rp._reproduce(args, camp, planned, Local()) == 1
    assert events == ["turn table3", "report", "report"]
    assert "the report failed" in capsys.readouterr().err


def test_a_point_finished_ahead_of_its_turn_is_evaluated_and_collected_alone(tmp_path, monkeypatch):
    """A report unit that the pool completes mid-turn is evaluated with only its own runs and
    collected at once; the turn's end then gets the experiment's whole lists (what is done is
    skipped there)."""
    import argparse

    import wildfire_spoa.campaign.reproduce as rp

    class Local:
        name = "local"

        def check_shared(self, runs):
            pass

    camp = parse_campaign(
        {
            "experiments": [
                {"id": "fig8", "title": "Fig. 8", "scenarios": ["scenario1-w0.6"], "settings": ["mg"]}
            ],
            "paper": {"table3": PAPER},
        }
    )
    run = lambda key: SimpleNamespace(key=key)  # noqa: E731
    train = [run("scenario1/mmdp/seed0"), run("scenario1-w0.6/mg/seed0"), run("scenario1-w0.8/mg/seed0")]
    evals = [SimpleNamespace(train=j) for j in train]
    a = SimpleNamespace(eval_workers=1, eval_seed=0, no_progress=True)
    item = PlannedExperiment(camp.experiments[0], a, SimpleNamespace(), train, evals)
    unit = {"scenario1/mmdp/seed0", "scenario1-w0.6/mg/seed0"}
    events: list = []

    def turns(planned, backend, progress):
        yield item, train[:2], 0.0, unit
        yield item, train[2:], 0.0, None

    def execute(exp, job, a, trained, started, backend, report):
        events.append(
            (
                "execute",
                [j.key for j in trained],
                [j.key for j in job.train],
                [e.train.key for e in job.evals],
            )
        )
        return report()

    monkeypatch.setattr(rp, "trained_in_turn", turns)
    monkeypatch.setattr(rp, "execute", execute)
    monkeypatch.setattr(rp, "collect", lambda *a: events.append(("collect",)) or tmp_path)
    args = argparse.Namespace(
        runs=str(tmp_path / "runs"), collect_only=False, no_progress=True, results=str(tmp_path / "results")
    )
    assert rp._reproduce(args, camp, [item], Local()) == 0
    every = [j.key for j in train]
    assert events == [
        ("execute", every[:2], every[:2], every[:2]),
        ("collect",),
        ("execute", every[2:], every, every),
        ("collect",),
    ]


def test_nothing_to_report_reaches_the_campaign_on_a_backend_that_wraps_errors(monkeypatch):
    """Ray hands a task's exception back as ``WorkFailed``; "nothing is evaluated here" must still
    reach ``reproduce`` as ``NothingToReport`` (a collect-only run on a machine that finished
    nothing goes on from results/), while any other fault stays the backend's failure."""
    import evaluation.report.build as report
    from evaluation.report.build import NothingToReport
    from wildfire_spoa.backends.base import WorkFailed
    from wildfire_spoa.phases import run_report

    class Wrapping:
        def unit_runner(self, workers):
            return workers

        def call(self, work):
            try:
                return work.fn(*work.args)
            except Exception as e:
                raise WorkFailed(f"{work.name} failed: {type(e).__name__}: {e}") from None

    def nothing(runs, **kwargs):
        raise NothingToReport("no scenario has finished MG and MMDP evaluations")

    monkeypatch.setattr(report, "build_report", nothing)
    with pytest.raises(NothingToReport, match="no scenario has finished"):
        run_report(Path("runs"), Wrapping(), 1)

    def unfit(runs, **kwargs):
        raise ValueError("--mg and --mmdp evaluate different games")

    monkeypatch.setattr(report, "build_report", unfit)
    with pytest.raises(WorkFailed, match="different games"):
        run_report(Path("runs"), Wrapping(), 1)


def test_a_share_whose_runs_would_have_no_partner_is_refused_before_any_work(tmp_path):
    """Fig. 8's variant alone on a machine without scenario 1's MMDP run: no report could use its
    MG run, so the plan is refused (naming the missing run) instead of training it for nothing."""
    from wildfire_spoa.campaign.reproduce import plan
    from wildfire_spoa.cli import build_parser
    from wildfire_spoa.settings import load_presets

    presets = load_presets()
    argv = [
        "reproduce",
        "--preset",
        "tiny",
        "--runs",
        str(tmp_path / "runs"),
        "--results",
        str(tmp_path / "res"),
        "--only",
        "fig8",
        "--scenarios",
    ]
    with pytest.raises(JobError, match="scenario1/mmdp/seed0, which is neither trained"):
        plan(build_parser(presets).parse_args([*argv, "scenario1-w0.2"]), presets)
    _, planned = plan(build_parser(presets).parse_args([*argv, "scenario1-w0.2", "scenario1"]), presets)
    todo = {f"{j.scenario}/{j.setting}" for x in planned for j in x.train}
    assert {"scenario1-w0.2/mg", "scenario1/mmdp"} <= todo
    done = tmp_path / "runs" / "scenario1" / "mmdp" / "seed0"  # trained here already: the share may go on
    done.mkdir(parents=True)
    (done / "summary.json").write_text("{}")
    plan(build_parser(presets).parse_args([*argv, "scenario1-w0.2"]), presets)


def test_fig8s_mmdp_run_is_trained_where_table3s_pair_is_done_elsewhere(tmp_path):
    """Fig. 8 needs Table 3, whose scenario 1 pair results/ records as collected on another machine:
    the MG run is skipped, the MMDP run is trained again for Fig. 8 (sPoA pairs evaluations made on
    one machine), and the plan is not refused for the MMDP run's Table 3 partner being elsewhere."""
    from wildfire_spoa.campaign.reproduce import plan
    from wildfire_spoa.cli import build_parser
    from wildfire_spoa.settings import load_presets

    results = tmp_path / "res"
    results.mkdir()
    t3 = ("mmdp/seed0", "mg/seed0", "mg/seed1", "mg/seed2")  # Table 3's MG seeds 0-2 against MMDP seed 0
    done = [{"folder": f"scenario1/{r}", "trained": True, "evaluated": True} for r in t3]
    (results / "campaign.json").write_text(json.dumps({"experiments": [{"id": "table3", "runs": done}]}))
    presets = load_presets()
    argv = [
        "reproduce",
        "--preset",
        "tiny",
        "--runs",
        str(tmp_path / "runs"),
        "--results",
        str(results),
        "--only",
        "fig8",
        "--scenarios",
        "scenario1",
        "scenario1-w0.2",
    ]
    _, planned = plan(build_parser(presets).parse_args(argv), presets)
    todo = {f"{j.scenario}/{j.setting}" for x in planned for j in x.train}
    assert todo == {"scenario1-w0.2/mg", "scenario1/mmdp"}


def test_every_experiments_runs_train_in_one_pool_each_evaluated_when_its_own_are_done(tmp_path):
    """Fig. 8 needs Table 3: Table 3's last run must not train alone while a core idles. One pool
    gets every experiment's runs (a run two experiments list, once, for the first); an experiment
    goes on to its evaluation once its own runs are done, while the pool's other runs train on, and
    each of its points as soon as that point's runs are (w = 0.6 with the MMDP run it borrows,
    while w = 0.8 trains on); an experiment that stops the campaign stops the pool."""
    import argparse

    from wildfire_spoa.campaign.reproduce import trained_in_turn

    events: list = []

    class Pool:
        def train(self, todo, poll):
            events.append(("pool", [j.key for j, _ in todo]))
            try:
                for j, _ in todo:  # they finish in the order given
                    events.append(("finished", j.key))
                    yield j
            finally:
                events.append(("pool closed",))

    def job(sc: str, setting: str) -> TrainJob:
        return TrainJob(sc, setting, 0, tmp_path / "runs", 1024, "tiny", 512)

    camp = parse_campaign(
        {
            "experiments": [
                {"id": "table3", "title": "Table 3", "scenarios": ["scenario1"]},
                {
                    "id": "fig8",
                    "title": "Fig. 8",
                    "scenarios": ["scenario1-w0.6", "scenario1-w0.8"],
                    "settings": ["mg"],
                    "needs": ["table3"],
                },
            ],
            "paper": {"table3": PAPER},
        }
    )
    a, p = argparse.Namespace(runs=str(tmp_path / "runs")), SimpleNamespace(seeds=(0,))
    s1_mmdp, s1_mg, w_mg, w2_mg = (
        job("scenario1", "mmdp"),
        job("scenario1", "mg"),
        job("scenario1-w0.6", "mg"),
        job("scenario1-w0.8", "mg"),
    )
    planned = [
        PlannedExperiment(camp.by_id("table3"), a, p, [s1_mmdp, s1_mg], []),
        PlannedExperiment(camp.by_id("fig8"), a, p, [s1_mmdp, w_mg, w2_mg], []),
    ]
    for item, trained, _, unit in trained_in_turn(planned, Pool(), progress=False):
        events.append(("evaluate", item.experiment.id, [j.key for j in trained], sorted(unit or [])))
    s1_mmdp, s1_mg, w_mg, w2_mg = (j.key for j in (s1_mmdp, s1_mg, w_mg, w2_mg))
    assert events == [
        ("pool", [s1_mmdp, s1_mg, w_mg, w2_mg]),
        ("finished", s1_mmdp),
        ("finished", s1_mg),
        ("evaluate", "table3", [s1_mmdp, s1_mg], []),
        ("finished", w_mg),
        ("evaluate", "fig8", [w_mg], sorted([w_mg, s1_mmdp])),
        ("finished", w2_mg),
        ("evaluate", "fig8", [w2_mg], []),
        ("pool closed",),
    ]
    events.clear()
    turns = trained_in_turn(planned, Pool(), progress=False)
    next(turns)
    turns.close()  # table3's evaluation failed: fig8's runs stop (a rerun resumes them)
    assert events[-1] == ("pool closed",) and ("finished", w2_mg) not in events
