"""Kept results are not replaced by lesser runs, a scenario is its content, one job per runs
folder, and a killed report leaves the previous one whole."""

from __future__ import annotations

import json
import shutil
import threading
from pathlib import Path

import pandas as pd
import pytest
import yaml

from evaluation.poa.metrics import TABLE3_COLUMNS
from wildfire import load_scenario
from wildfire_spoa.campaign.experiments import parse_campaign
from wildfire_spoa.cli import build_parser, main
from wildfire_spoa.jobs import JobError
from wildfire_spoa.settings import load_presets

from helpers import fake_run, killed

REPO = Path(__file__).resolve().parents[1]
PRESETS = load_presets()
PAPER = {
    "scenario1": {"epoa": 1.22, "dpoa_mean": 0.10, "dpoa_std": 0.16, "dpoa_max": 0.85},
    "scenario2": {"epoa": 1.18, "dpoa_mean": 0.085, "dpoa_std": 0.15, "dpoa_max": 0.99},
}
CAMP = parse_campaign(
    {
        "experiments": [{"id": "table3", "title": "Table 3", "scenarios": ["scenario1", "scenario2"]}],
        "paper": {"table3": PAPER},
    }
)


def _finished_run(runs: Path, scenario: str, setting: str, steps: int, episodes: int, game=None) -> Path:
    """A run folder trained and evaluated as results/ and the plan read one (no policy): its game,
    config (agent-steps), summary and complete ``eval.json`` (episodes per fire)."""
    run = runs / scenario / setting / "seed0"
    (run / "eval").mkdir(parents=True)
    game = game or load_scenario(scenario, setting=setting).to_dict()
    (run / "game.json").write_text(json.dumps(game))
    (run / "config.json").write_text(
        json.dumps({"setting": setting, "block": "quick", "hyperparams": {"n_timesteps": steps}})
    )
    (run / "summary.json").write_text("{}")
    (run / "eval" / "eval.json").write_text(json.dumps({"complete": True, "episodes": episodes, "seed": 0}))
    return run


def _plan(*argv: str):
    from wildfire_spoa.campaign.reproduce import plan

    return plan(build_parser(PRESETS).parse_args(["reproduce", *argv]), PRESETS)


# ---- A: kept rows ---------------------------------------------------------------------------
def test_collecting_a_tiny_run_over_a_kept_long_row_is_refused_before_any_work(tmp_path):
    """results/campaign.json's rows record their agent-steps and episodes; a tiny run of scenario 1
    in --runs would replace Table 3's long row: refused in one line naming it, unless --replace-kept."""
    res, tiny = tmp_path / "res", tmp_path / "tiny"
    res.mkdir()
    shutil.copy(REPO / "results" / "campaign.json", res / "campaign.json")
    before = (res / "campaign.json").read_bytes()
    for setting in ("mmdp", "mg"):
        _finished_run(tiny, "scenario1", setting, 1024, 4)
    with pytest.raises(JobError) as e:
        _plan("--collect-only", "--runs", str(tiny), "--results", str(res))
    msg = str(e.value)
    assert "\n" not in msg and "table3's row scenario1/mmdp/seed0" in msg
    assert "the long preset (38000000 agent-steps, 1000 episodes per fire)" in msg
    assert "the tiny preset (1024 agent-steps, 4 episodes per fire)" in msg and "--replace-kept" in msg
    assert (res / "campaign.json").read_bytes() == before
    _plan("--collect-only", "--runs", str(tiny), "--results", str(res), "--replace-kept")
    # runs this command would train (Fig. 7's, trained again) are measured as it would make them
    with pytest.raises(JobError, match=r"fig7's row windy1/mmdp/seed0, made with the long preset"):
        _plan(
            "--preset",
            "tiny",
            "--only",
            "fig7",
            "--retrain-collected",
            "--runs",
            str(tmp_path / "runs"),
            "--results",
            str(res),
        )


def test_a_run_with_fewer_episodes_or_steps_may_not_replace_a_kept_row():
    from wildfire_spoa.campaign.run_records import kept_row_conflict

    kept = {"preset": "long", "agent_steps": 38_000_000, "episodes": 1000}
    assert kept_row_conflict(kept, dict(kept)) is None
    assert kept_row_conflict(kept, kept | {"episodes": 500}) == "fewer episodes per fire"
    assert kept_row_conflict(kept, kept | {"agent_steps": 5_500_000}) == "fewer agent-steps"
    assert kept_row_conflict(kept, kept | {"episodes": 5000}) is None
    assert kept_row_conflict(kept, kept | {"preset": "paper"}) == "another preset"
    assert kept_row_conflict({"folder": "s/mg/seed0"}, {"preset": "tiny"}) is None  # the row records nothing


def _report(root: Path, scenario: str) -> Path:
    """A report folder with one scenario's Table 3 row, sPoA table and pair (``spoa.json``)."""
    rep = root / "report"
    row = {c: 0.0 for c in TABLE3_COLUMNS} | {"scenario": scenario, "epoa": 1.3, "sign": "nonpositive"}
    (rep / scenario).mkdir(parents=True)
    pd.DataFrame([row]).to_csv(rep / "table3.csv", index=False)
    pd.DataFrame({"x": [0, 1], "y": [0, 1], "spoa": [1.0, 1.5]}).to_csv(
        rep / scenario / "spoa.csv", index=False
    )
    pair = {
        k: {"folder": str((root / "runs" / scenario / k / "seed0" / "eval").resolve()), "sources": None}
        for k in ("mg", "mmdp")
    }
    (rep / scenario / "spoa.json").write_text(json.dumps({"summary": {}, **pair}))
    return rep


def test_the_readme_states_each_rows_preset_from_its_own_records(tmp_path):
    """A machine that trains nothing (``reproduce --only fig7 --preset tiny`` with Fig. 7 done
    elsewhere) rebuilds README.md and campaign.json from what results/ keeps: each row keeps the
    preset its runs were made with, whatever the command's."""
    from wildfire_spoa.campaign.results import write_results

    dest, a, b = tmp_path / "results", tmp_path / "a", tmp_path / "b"
    for setting in ("mmdp", "mg"):
        _finished_run(a / "runs", "scenario1", setting, 38_000_000, 1000)
    write_results(CAMP, a / "runs", _report(a, "scenario1"), dest, "long", [])
    (tmp_path / "empty").mkdir()
    write_results(CAMP, tmp_path / "empty", None, dest, "tiny", [])
    readme = (dest / "README.md").read_text()
    assert "tiny" not in readme and "most use `long`" in readme
    assert "| long | `wildfire-spoa reproduce --only table3 --preset long` |" in readme
    meta = json.loads((dest / "campaign.json").read_text())
    assert "preset" not in meta  # no campaign-wide preset: each run's is in its record
    recs = {r["folder"]: r for r in meta["experiments"][0]["runs"]}
    assert recs["scenario1/mg/seed0"]["preset"] == "long" and recs["scenario2/mg/seed0"]["preset"] is None
    # another machine collects scenario 2 from tiny runs: the row names both presets
    for setting in ("mmdp", "mg"):
        _finished_run(b / "runs", "scenario2", setting, 1024, 4)
    write_results(CAMP, b / "runs", _report(b, "scenario2"), dest, "tiny", [])
    row = next(x for x in (dest / "README.md").read_text().splitlines() if x.startswith("| table3"))
    assert "| long, tiny | `wildfire-spoa reproduce --only table3 --preset long` |" in row


# ---- B: a scenario is its content ------------------------------------------------------------
def _other_scenario1(folder: Path, **changes) -> Path:
    """``folder/scenario1.yaml``: the shipped scenario 1's file with ``changes``."""
    data = yaml.safe_load((REPO / "wildfire" / "scenarios" / "scenario1.yaml").read_text()) | changes
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scenario1.yaml").write_text(yaml.safe_dump(data))
    return folder / "scenario1.yaml"


def test_a_file_named_like_a_shipped_scenario_but_another_game_is_refused(tmp_path, monkeypatch, capsys):
    import wildfire_spoa.main_job as main_job
    from evaluation.montecarlo.evaluate import main as evaluate_main

    other = _other_scenario1(tmp_path / "other", alpha=0.3)
    monkeypatch.setattr(main_job, "main_job", lambda *a: 99)  # the work, never reached
    assert (
        main(["run", str(other), "--preset", "tiny", "--no-progress", "--runs", str(tmp_path / "runs")]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(other) in err and "alpha 0.15 -> 0.3" in err
    run = fake_run(tmp_path / "runs" / "scenario1" / "mg" / "seed0", load_scenario("scenario1"))
    assert evaluate_main(["--scenario", str(other), "--policy", str(run), "--episodes", "2", "--quiet"]) == 2
    assert "alpha 0.15 -> 0.3" in capsys.readouterr().err and not (run / "eval").exists()
    from wildfire.scenario_identity import resolve_scenario

    same = _other_scenario1(tmp_path / "same")  # the shipped game under its own name is that game
    assert resolve_scenario(same) == load_scenario("scenario1")


def test_a_run_of_another_game_is_never_reused_nor_evaluated_as_it(tmp_path):
    """``mygame.yaml`` edited after its runs: the done run is of the old game, so the job refuses it
    (it is neither done nor resumed), as it refuses an evaluation of another game and ``evaluate``
    refuses to evaluate that run as the new game."""
    from evaluation.montecarlo.evaluate import main as evaluate_main
    from wildfire_spoa.jobs import EvalJob, TrainJob
    from wildfire_spoa.planning import plan_jobs
    from wildfire_spoa.settings import resolve_settings

    path = tmp_path / "mygame.yaml"
    path.write_text("alpha: 0.15\n")
    old = load_scenario(path)
    runs = tmp_path / "runs"
    _finished_run(runs, "mygame", "mmdp", 1024, 4, old.replace(setting="mmdp").to_dict())
    path.write_text("alpha: 0.3\n")
    args = build_parser(PRESETS).parse_args(["run", str(path), "--preset", "tiny", "--runs", str(runs)])
    with pytest.raises(
        JobError, match=r"runs/mygame/mmdp/seed0 holds a run of another game .*alpha 0.15 -> 0.3"
    ):
        plan_jobs(args, resolve_settings(args, PRESETS))
    new = load_scenario(path)
    job = TrainJob("mygame", "mmdp", 0, runs, 1024, "warm", 512, game=new.to_dict())
    ev = job.folder / "eval" / "eval.json"
    ev.write_text(json.dumps({"complete": True, "episodes": 4, "seed": 0, "game": old.to_dict()}))
    with pytest.raises(JobError, match="holds an evaluation of another game"):
        EvalJob(job, 4).state()
    policy = fake_run(tmp_path / "mine" / "mygame" / "mg" / "seed0", old)
    assert (
        evaluate_main(["--scenario", str(path), "--policy", str(policy), "--episodes", "2", "--quiet"]) == 2
    )
    assert not (policy / "eval").exists()


def test_the_game_hash_is_the_games_content():
    from wildfire.scenario_identity import game_hash

    cfg = load_scenario("scenario1")
    h = game_hash(cfg)
    assert h == game_hash(cfg.to_dict()) == game_hash(cfg.replace(setting="mmdp"))  # one game, both settings
    assert h == game_hash(cfg.replace(description="another text"))
    assert h == game_hash(cfg.to_dict() | {"horizon": float(cfg.horizon)})  # 100 and 100.0: one game
    partial = {k: v for k, v in cfg.to_dict().items() if k != "gamma"}  # a field at its default
    assert h == game_hash(partial) and h != game_hash(cfg.replace(alpha=0.3))


# ---- C: one job per runs folder ---------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, work",
    [
        (["run", "scenario1", "--preset", "tiny", "--no-progress"], "main_job"),
        (["reproduce", "--preset", "tiny", "--only", "fig7", "--no-progress"], "_reproduce"),
    ],
)
def test_a_second_job_on_the_same_runs_folder_is_refused_at_its_start(
    tmp_path, monkeypatch, capsys, argv, work
):
    """Two identical jobs at once: the second is refused in one line before any work, naming the
    first one's pid (not halfway, on a run the first trains); once the first ends, a job may start."""
    import os

    import wildfire_spoa.campaign.reproduce as rp
    import wildfire_spoa.main_job as main_job

    entered, release = threading.Event(), threading.Event()

    def first_work(*a) -> int:  # the first job's work, under way until released; a second one's: 99
        if entered.is_set():
            return 99
        entered.set()
        release.wait(120)
        return 0

    monkeypatch.setattr(main_job if work == "main_job" else rp, work, first_work)
    argv = [*argv, "--runs", str(tmp_path / "runs")]
    if argv[0] == "reproduce":
        argv += ["--results", str(tmp_path / "results")]
    got: list[int] = []
    first = threading.Thread(target=lambda: got.append(main(argv)))
    first.start()
    try:
        assert entered.wait(300)
        assert main(argv) == 2
        err = [x for x in capsys.readouterr().err.splitlines() if x.startswith("error")]
        assert err == [
            f"error: another wildfire-spoa job is using {tmp_path / 'runs'} (pid {os.getpid()}): "
            "let it finish, or stop it first"
        ]
    finally:
        release.set()
        first.join(120)
    assert got == [0]
    monkeypatch.setattr(main_job if work == "main_job" else rp, work, lambda *a: 0)
    assert main(argv) == 0  # the lock went with the first job


# ---- D: a killed report -----------------------------------------------------------------------
def test_a_report_killed_midway_leaves_the_previous_report_whole(tmp_path, monkeypatch):
    """The report is written beside its folder and swapped in: killed after its Table 3 is written,
    the previous report is there byte for byte, and a copy a kill -9 left is cleared by the next
    report. Paths it records name the report's own folder, not the copy's."""
    import evaluation.report.build as report
    from evaluation.montecarlo.evaluate import main as evaluate_main

    runs = tmp_path / "runs"
    for setting, seeds in (("mg", (0, 1)), ("mmdp", (0,))):
        cfg = load_scenario("scenario1", setting=setting)
        for s in seeds:
            run = fake_run(runs / "scenario1" / setting / f"seed{s}", cfg, seed=10 * s + len(setting))
            args = [
                "--policy",
                str(run),
                "--episodes",
                "4",
                "--states",
                "7,7;2,2",
                "--seed",
                str(s),
                "--quiet",
            ]
            assert evaluate_main(args) == 0
    rep = report.build_report(runs, n_boot=20, plots=False, references=False)
    spoa = (rep / "scenario1" / "spoa.json").read_text()
    assert ".part" not in spoa and json.loads(spoa)["mg"]["folder"] == str(rep / "scenario1" / "mg_worst")
    for name in ("report.md", "table3.csv"):  # the previous report differs from what a rebuild writes
        (rep / name).write_text((rep / name).read_text() + "\nprevious\n")
    before = {f.relative_to(rep): f.read_bytes() for f in rep.rglob("*") if f.is_file()}
    monkeypatch.setattr(report, "table3_markdown", killed)  # killed once table3.csv is written
    with pytest.raises(KeyboardInterrupt):
        report.build_report(runs, n_boot=20, plots=False, references=False)
    assert {f.relative_to(rep): f.read_bytes() for f in rep.rglob("*") if f.is_file()} == before
    assert sorted(f.name for f in runs.iterdir()) == ["report", "scenario1"]
    monkeypatch.undo()
    left = runs / "report.999999999-0123abcd.part"  # what a kill -9 of pid 999999999 leaves
    shutil.copytree(rep, left)
    (left / "table3.csv").unlink()
    report.build_report(runs, n_boot=20, plots=False, references=False)
    assert not left.exists() and "previous" not in (rep / "report.md").read_text()
