"""The main job's one phase sequence (``main_job.main_job``): its order, its Nash gaps, and
``reproduce`` running it per experiment, with the ledger line ahead of the collection."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

import wildfire_spoa.main_job as mj
from agents.run_folder import SUMMARY
from wildfire_spoa.campaign import reproduce as rp
from wildfire_spoa.campaign.experiments import parse_campaign
from wildfire_spoa.jobs import EvalJob, TrainJob, mmdp_partner
from wildfire_spoa.planning import JobPlan


def _jobs(runs: Path) -> tuple[list[TrainJob], list[EvalJob]]:
    """Scenario 1's MMDP run, its MG run and its w = 1 control (not trained: plan objects only)."""

    def make(sc: str, setting: str, control: bool = False) -> TrainJob:
        return TrainJob(sc, setting, 0, runs, 1024, "quick", 512, control=control)

    train = [make("scenario1", "mmdp"), make("scenario1", "mg"), make("scenario1-w1.0", "mg", control=True)]
    return train, [EvalJob(j, 4) for j in train]


def _settings(share: float) -> SimpleNamespace:
    return SimpleNamespace(nashgap_share=share, nashgap_params=("n_envs:4",), nashgap_episodes=3, episodes=7)


def _record_phases(monkeypatch, events: list) -> None:
    """Each phase of ``main_job`` replaced by a line in ``events``."""
    monkeypatch.setattr(
        mj,
        "run_training",
        lambda train, backend, force, progress: events.append(("train", [j.key for j in train])),
    )
    monkeypatch.setattr(
        mj,
        "run_evaluations",
        lambda evals, workers, progress, backend: events.append(("eval", [e.train.key for e in evals])),
    )
    monkeypatch.setattr(
        mj,
        "run_nashgap",
        lambda gap, episodes, workers, seed, backend: events.append(
            ("gap", gap.train.key, gap.share, episodes)
        ),
    )


def test_the_phases_run_in_their_one_order_and_the_report_answers(tmp_path, monkeypatch):
    events: list = []
    _record_phases(monkeypatch, events)
    train, evals = _jobs(tmp_path)
    job = JobPlan(train, evals, _settings(0.2), workers=1)
    out = mj.main_job(job, SimpleNamespace(), lambda: events.append(("report",)) or "the report")
    keys = [j.key for j in train]
    assert out == "the report"
    assert events == [
        ("train", keys),
        ("eval", keys),
        ("gap", "scenario1/mg/seed0", 0.2, 3),  # the control plays the team's game: no Nash gap
        ("report",),
    ]


def test_the_log_says_how_long_each_phase_took(tmp_path, monkeypatch, capsys):
    _record_phases(monkeypatch, [])
    train, evals = _jobs(tmp_path)
    for share, phases in (
        (0.2, ["training", "evaluation", "Nash gap", "report"]),
        (0, ["training", "evaluation", "report"]),
    ):
        mj.main_job(JobPlan(train, evals, _settings(share), workers=1), SimpleNamespace(), lambda: None)
        lines = capsys.readouterr().out.splitlines()
        assert [line.split("] ")[1].rsplit(": ", 1)[0] for line in lines] == phases
        assert all(line.endswith(" min") and float(line.rsplit(" ", 2)[1]) >= 0 for line in lines)


def test_no_nash_gap_without_a_share_and_a_plan_narrows_to_one_point(tmp_path):
    train, evals = _jobs(tmp_path)
    assert JobPlan(train, evals, _settings(0), workers=1).gaps() == []
    job = JobPlan(train, evals, _settings(0.1), workers=1)
    (gap,) = job.gaps()
    assert (gap.train.key, gap.share, gap.params, gap.mmdp) == ("scenario1/mg/seed0", 0.1, ["n_envs:4"], None)
    point = job.narrowed({"scenario1/mmdp/seed0"})
    assert [j.key for j in point.train] == [e.train.key for e in point.evals] == ["scenario1/mmdp/seed0"]
    assert point.gaps() == []


def test_a_seed_without_its_own_mmdp_run_gets_the_mmdp_sides_lowest_seed(tmp_path):
    """The report pairs MG seed k with MMDP seed k, else the MMDP side's lowest seed; the Nash
    gap's mmdp candidates start from that same run (planned, then on disk), only once trained."""

    def make(setting: str, seed: int) -> TrainJob:
        return TrainJob("scenario1", setting, seed, tmp_path, 1024, "quick", 512)

    mg1, mm0, mm2 = make("mg", 1), make("mmdp", 0), make("mmdp", 2)
    assert mmdp_partner(mg1, [mg1, mm2, mm0]) is None  # MMDP seed 0 planned, not trained yet
    mm0.folder.mkdir(parents=True)
    (mm0.folder / SUMMARY).write_text("{}")
    assert mmdp_partner(mg1, [mg1, mm2, mm0]) == mm0.folder
    assert mmdp_partner(mg1, [mg1]) == mm0.folder  # not planned: the runs folder's lowest seed
    mm1 = make("mmdp", 1)
    mm1.folder.mkdir(parents=True)
    assert mmdp_partner(mg1, [mg1]) is None  # its own seed's run exists, untrained: not another's
    assert mmdp_partner(make("mg", 2), [make("mg", 2)]) == mm0.folder  # no seed 2 on disk
    (mm1.folder / SUMMARY).write_text("{}")
    assert mmdp_partner(mg1, [mg1, mm0, mm1]) == mm1.folder


def test_reproduce_runs_the_main_job_per_experiment_and_logs_before_it_collects(tmp_path, monkeypatch):
    """A campaign point runs the same phases as ``wildfire-spoa run`` (its Nash gap with the
    preset's Nash-gap episodes, not its Monte Carlo ones); its ledger line is written before the
    collection, which reads the ledger, and the collection's answer comes back."""
    events: list = []
    _record_phases(monkeypatch, events)
    runs = tmp_path / "runs"
    train, evals = _jobs(runs)
    camp = parse_campaign(
        {
            "experiments": [{"id": "table3", "title": "Table 3", "scenarios": ["scenario1"]}],
            "paper": {
                "table3": {"scenario1": {"epoa": 1.22, "dpoa_mean": 0.10, "dpoa_std": 0.16, "dpoa_max": 0.85}}
            },
        }
    )
    a = argparse.Namespace(
        runs=str(runs), preset="tiny", jobs=2, eval_workers=1, eval_seed=0, no_progress=True
    )
    item = rp.PlannedExperiment(camp.experiments[0], a, _settings(0.2), train, evals)

    def report() -> bool:
        ledger = rp.read_ledger(runs)
        events.append(("report", [e["experiment"] for e in ledger]))
        return False

    backend = SimpleNamespace(name="local")
    assert rp.execute(camp.experiments[0], item.job(), a, train, 0.0, backend, report) is False
    keys = [j.key for j in train]
    assert events == [
        ("train", keys),
        ("eval", keys),
        ("gap", "scenario1/mg/seed0", 0.2, 3),
        ("report", ["table3"]),
    ]
    (line,) = rp.read_ledger(runs)
    assert line["nashgaps"] == [str(runs / "scenario1/mg/seed0")] and line["preset"] == "tiny"
    assert json.loads((runs / rp.LEDGER).read_text())["trained"] == [str(j.folder) for j in train]


def test_a_nash_gap_of_other_settings_is_refused_when_planned(tmp_path):
    """An MG run whose Nash-gap folder was measured with another share, episodes or seed is refused
    at the plan, naming each difference and the folder; the same settings, or --force, pass."""
    from wildfire_spoa.jobs import JobError
    from wildfire_spoa.planning import check_nash_gaps

    train, evals = _jobs(tmp_path)
    out = train[1].folder / "nashgap"
    out.mkdir(parents=True)
    (out / "settings.json").write_text(json.dumps({"share": 0.1, "episodes": 3, "seed": 0}))
    check_nash_gaps(JobPlan(train, evals, _settings(0.1), workers=1))  # its own settings
    with pytest.raises(JobError) as e:
        check_nash_gaps(JobPlan(train, evals, _settings(0.2), workers=1, eval_seed=4))
    msg = str(e.value)
    assert "--nashgap-share 0.1 -> 0.2" in msg and "--eval-seed 0 -> 4" in msg and str(out) in msg
    assert "--nashgap-episodes" not in msg  # the episodes agree
    check_nash_gaps(JobPlan(train, evals, _settings(0.2), workers=1, force=True))  # --force trains it again


def test_the_main_job_refuses_another_share_than_its_finished_nash_gap_before_any_work(
    tiny_job, tmp_path, capsys
):
    import shutil

    from wildfire_spoa.cli import main

    from helpers import TINY_JOB

    runs = shutil.copytree(tiny_job, tmp_path / "runs")
    settings = runs / "scenario1" / "mg" / "seed0" / "nashgap" / "settings.json"
    before = settings.read_text()
    share = json.loads(before)["share"]
    assert main(["run", "scenario1", *TINY_JOB, "--runs", str(runs), "--nashgap-share", "0.25"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"--nashgap-share {share} -> 0.25" in err
    assert settings.read_text() == before
