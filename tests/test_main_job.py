"""The main job end to end on the tiny preset: every promised file, consistency, resume, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from agents.inference.policy_format import load_policy
from agents.run_folder import (
    CHECKPOINT_STATE,
    CHECKPOINTS,
    CONFIG,
    EVAL_DIR,
    GAME,
    POLICY_META,
    POLICY_WEIGHTS,
    PROGRESS,
    SUMMARY,
    checkpoint_dirs,
    discard_checkpoint,
    last_checkpoint,
)
from evaluation.montecarlo.folder_names import VALUES_FILE
from evaluation.report.figure_names import (
    BEHAVIOUR_CSV,
    FIG4_STEM,
    FIG5_STEM,
    REPORT_DIR,
    REPORT_MD,
    SPOA_CSV,
    SPOA_HEATMAP,
    TABLE3_CSV,
    TABLE3_MD,
    TABLE3_TEX,
)
from wildfire import BatchedWildfire, load_scenario
from wildfire_spoa.cli import main

from helpers import killed

TINY = ["--preset", "tiny", "--no-progress"]


@pytest.fixture
def finished(tiny_job) -> Path:
    """The session's finished tiny main job over scenario1 (trained, evaluated, reported)."""
    return tiny_job


def test_every_promised_file_is_there(finished):
    rep = finished / REPORT_DIR
    for f in [REPORT_MD, TABLE3_CSV, TABLE3_MD, TABLE3_TEX, f"{FIG5_STEM}.png", f"{FIG5_STEM}.pdf"]:
        assert (rep / f).stat().st_size > 0, f
    sc = rep / "scenario1"
    for f in [
        SPOA_CSV,
        TABLE3_CSV,
        f"{SPOA_HEATMAP}.png",
        f"{FIG4_STEM}.png",
        f"{FIG4_STEM}.csv",
        BEHAVIOUR_CSV,
    ]:
        assert (sc / f).stat().st_size > 0, f
    assert list(sc.glob("spider_high_*.png")) and list(sc.glob("spider_low_*.png"))
    assert list(sc.glob("visitation_high_*.png")) and list(sc.glob("visitation_low_*.png"))
    # the MG run's Nash gap, where the report reads it, and in Table 3
    nash = json.loads((finished / "scenario1" / "mg" / "seed0" / "nashgap" / "nashgap.json").read_text())
    assert nash["budget"] == 256 and nash["episodes"] == 2 and len(nash["agents"]) == 2
    assert nash["kinds"] == ["finetune", "mmdp", "scratch", "finetune_slow"]  # the job's MMDP run starts mmdp
    t3 = pd.read_csv(rep / TABLE3_CSV).iloc[0]
    np.testing.assert_allclose(t3.nashconv, nash["nashconv"]["value"], atol=1e-6)  # the CSV keeps 6 decimals
    for setting, sharing in (("mg", "separate"), ("mmdp", "shared")):
        run = finished / "scenario1" / setting / "seed0"
        for f in [POLICY_META, POLICY_WEIGHTS, GAME, CONFIG, SUMMARY]:
            assert (run / f).exists(), (setting, f)
        assert (run / EVAL_DIR / VALUES_FILE).exists()
        # and they hold what they promise: the asked run, trained to its length, a policy that plays
        conf = json.loads((run / CONFIG).read_text())
        assert (conf["setting"], conf["sharing"]) == (setting, sharing)
        assert conf["hyperparams"]["n_timesteps"] == 1024
        # the preset's block per setting: the MMDP team alone is warm-started from the greedy script
        assert conf["block"] == {"mg": "quick", "mmdp": "warm"}[setting]
        assert (run / "warm_start.json").exists() == (setting == "mmdp")
        assert json.loads((run / SUMMARY).read_text())["agent_steps"] >= 1024
        cfg = load_scenario("scenario1", setting=setting)
        sim = BatchedWildfire(cfg, 8, seed=0)
        sim.reset()
        acts = load_policy(run).act(sim, np.random.default_rng(0))
        assert acts.shape == (8, 2) and acts.min() >= 0 and acts.max() <= 4


def test_report_is_consistent_with_the_evaluations(finished):
    """Table 3 recomputes from the per-state sPoA, and sPoA from the two value tables (eq. 13)."""
    rep = finished / REPORT_DIR
    spoa = pd.read_csv(rep / "scenario1" / SPOA_CSV)
    mg = pd.read_csv(finished / "scenario1" / "mg" / "seed0" / EVAL_DIR / VALUES_FILE)
    mm = pd.read_csv(finished / "scenario1" / "mmdp" / "seed0" / EVAL_DIR / VALUES_FILE)
    assert len(spoa) == len(mg) == len(mm) == 169
    vals = mg[["x", "y", "mean"]].merge(mm[["x", "y", "mean"]], on=["x", "y"], suffixes=("_mg", "_mmdp"))
    merged = spoa[["x", "y", "spoa"]].merge(vals, on=["x", "y"])
    finite = np.isfinite(merged.spoa)
    # non-positive social reward: eq. 13, V_MG / V_MMDP
    np.testing.assert_allclose(merged.spoa[finite], (merged.mean_mg / merged.mean_mmdp)[finite], rtol=1e-6)
    t3 = pd.read_csv(rep / TABLE3_CSV).iloc[0]
    assert t3.scenario == "scenario1"
    np.testing.assert_allclose(t3.epoa, spoa.spoa.mean(), rtol=1e-6)
    np.testing.assert_allclose(t3.dpoa_max, (spoa.spoa - t3.epoa).abs().max(), rtol=1e-6)
    np.testing.assert_allclose(t3.epoa_ratio_of_means, mg["mean"].mean() / mm["mean"].mean(), rtol=1e-6)


def test_a_second_run_skips_what_is_done(finished, capsys):
    before = {p: p.stat().st_mtime_ns for p in (finished / "scenario1").rglob(POLICY_WEIGHTS)}
    assert main(["run", "scenario1", *TINY, "--runs", str(finished)]) == 0
    out = capsys.readouterr().out
    assert "training scenario1 mg seed0: done, skipped" in out
    assert "evaluation scenario1 mmdp seed0: done, skipped" in out
    assert "Nash gap scenario1 mg seed0: done, skipped" in out
    assert before == {p: p.stat().st_mtime_ns for p in (finished / "scenario1").rglob(POLICY_WEIGHTS)}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "scenari1"], "Did you mean 'scenario1'"),
        (["run", "scenario1", "--timesteps", "0"], "--timesteps = 0 is invalid"),
        (["run", "scenario1", "--seeds", "1", "1"], "--seeds = [1, 1] is invalid"),
        (["run", "scenario1", "--block", "nope"], "--block = 'nope' is invalid"),
        (["run", "scenario1", "--nashgap-share", "-1"], "--nashgap-share = -1.0 is invalid"),
        (["run", "scenario1", "--nashgap-episodes", "1"], "--nashgap-episodes = 1 is invalid"),
    ],
)
def test_bad_input_fails_before_any_work(tmp_path, capsys, argv, message):
    runs = tmp_path / "runs"
    assert main([*argv, *TINY, "--runs", str(runs)]) == 2
    assert message in capsys.readouterr().err
    assert not any(runs.rglob("*.json")) if runs.exists() else True


def test_the_summary_names_files_that_exist(finished, capsys):
    """The closing summary points the user at the report, the heatmaps' folder and the learning
    curves: every path it prints is there."""
    import re

    from wildfire_spoa.main_job import summarise

    summarise(finished / REPORT_DIR, ["scenario1"])
    out = capsys.readouterr().out
    paths = re.findall(r"(/\S+?\.(?:png|md))\b", out)
    assert any(p.endswith(f"{FIG4_STEM}.png") for p in paths), out
    assert all(Path(p).exists() for p in paths), out


def test_help_and_bad_input_load_no_torch():
    """``--help`` and refusing bad input stay quick: neither loads torch, SB3 or pandas (seconds of
    imports on a small machine); the first import of each is what is checked, in a fresh process."""
    code = (
        "import sys\n"
        "from wildfire_spoa.cli import main\n"
        "for argv in (['--help'], ['run', 'scenari1'], ['run', 'scenario1', '--block', 'nope'],\n"
        "             ['reproduce', '--only', 'nope']):\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(sorted(m for m in ('torch', 'stable_baselines3', 'pandas') if m in sys.modules))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "[]"
    assert "--block = 'nope' is invalid" in res.stderr


def test_evaluation_exports_load_on_first_use():
    """``from evaluation import compute_poa`` and the rest still work, each name from its module;
    a name the package does not export is an AttributeError, as for any module."""
    import importlib

    import evaluation

    for name in evaluation.__all__:
        module = importlib.import_module(f"evaluation.{evaluation._EXPORTS[name]}")
        assert getattr(evaluation, name) is getattr(module, name)
    with pytest.raises(AttributeError, match="no attribute 'compute_spoa'"):
        evaluation.compute_spoa  # noqa: B018


def test_unwritable_runs_folder_is_refused(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["run", "scenario1", *TINY, "--runs", str(blocker / "runs")]) == 2
    assert "not writable" in capsys.readouterr().err


def test_foreign_run_folder_is_refused_and_left_alone(tmp_path, capsys):
    folder = tmp_path / "runs" / "scenario1" / "mg" / "seed0"
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("someone else's")
    assert main(["run", "scenario1", *TINY, "--runs", str(tmp_path / "runs")]) == 2
    assert "is not a run folder" in capsys.readouterr().err
    assert (folder / "notes.txt").read_text() == "someone else's"


def test_a_run_of_other_length_is_not_silently_reused(finished, capsys):
    assert main(["run", "scenario1", *TINY, "--timesteps", "2048", "--runs", str(finished)]) == 2
    assert "pass --timesteps 1024 to use it" in capsys.readouterr().err


def test_only_renamed_checkpoints_with_their_state_are_complete(tmp_path):
    """A checkpoint being written (``.part``, its ``state.json`` already there, or left so by a kill)
    or one without ``state.json`` is not resumed from; the rest sort by agent-steps, not by name."""
    ck = tmp_path / CHECKPOINTS
    for name in ("step_2048", "step_512", "step_000000004096.part", "step_8192", "stepx_9999"):
        (ck / name).mkdir(parents=True)
        (ck / name / CHECKPOINT_STATE).write_text("{}")
    (ck / "step_8192" / CHECKPOINT_STATE).unlink()
    assert [p.name for p in checkpoint_dirs(tmp_path)] == ["step_512", "step_2048"]
    assert last_checkpoint(tmp_path) == ck / "step_2048"
    assert checkpoint_dirs(tmp_path / "nowhere") == [] and last_checkpoint(tmp_path / "nowhere") is None


def test_a_checkpoint_deleted_halfway_no_longer_counts(tmp_path, monkeypatch):
    """Replacing or rotating a checkpoint removes its ``state.json`` before its models: a kill in
    the middle leaves nothing that a resume would take for complete and then fail to load."""
    import agents.run_folder as rf

    ck = tmp_path / CHECKPOINTS / "step_512"
    ck.mkdir(parents=True)
    (ck / CHECKPOINT_STATE).write_text("{}")
    (ck / "model.safetensors").write_bytes(b"weights")
    monkeypatch.setattr(rf.shutil, "rmtree", killed)
    with pytest.raises(KeyboardInterrupt):
        discard_checkpoint(ck)
    assert (ck / "model.safetensors").exists() and last_checkpoint(tmp_path) is None


def test_an_evaluation_of_other_weights_is_not_taken_for_done(tmp_path):
    """A run trained further after its evaluation (``agents.train --resume -n`` more) has new
    weights: the main job names the stale evaluation instead of reporting from it."""
    from evaluation.montecarlo.evaluate import main as evaluate_main
    from wildfire_spoa.jobs import EvalJob, JobError, TrainJob

    from helpers import fake_run

    job = EvalJob(TrainJob("scenario1", "mg", 0, tmp_path / "runs", 1024, "quick", 512), episodes=2)
    fake_run(job.train.folder, load_scenario("scenario1", setting="mg"))
    assert evaluate_main(["--policy", str(job.train.folder), "--episodes", "2", "--quiet"]) == 0
    assert job.state() == "done"
    fake_run(job.train.folder, load_scenario("scenario1", setting="mg"), seed=1)  # other weights
    with pytest.raises(JobError, match="evaluation of other weights"):
        job.state()


def test_a_resumed_run_is_unfinished_until_it_ends(tmp_path, monkeypatch):
    """``--resume`` to more agent-steps removes the old ``summary.json`` first: a kill before the
    end leaves a run the main job resumes, not one it takes for finished."""
    from agents.learners.single import SingleTrainer
    from wildfire_spoa.jobs import TrainJob

    from helpers import train_cli

    train_cli(tmp_path, "--setting", "mmdp", "-n", "512")
    run = tmp_path / "scenario1" / "mmdp" / "seed0"
    assert (run / SUMMARY).exists()
    monkeypatch.setattr(SingleTrainer, "learn", killed)
    with pytest.raises(KeyboardInterrupt):
        train_cli(tmp_path, "--setting", "mmdp", "-n", "1024", "--resume")
    assert not (run / SUMMARY).exists()
    block = json.loads((run / CONFIG).read_text())["block"]
    assert TrainJob("scenario1", "mmdp", 0, tmp_path, 1024, block, 256).state() == "resume"


@pytest.mark.slow
def test_sigkill_during_training_then_rerun_resumes(tmp_path):
    """Kill the main job hard after the first checkpoint; the rerun resumes from it and finishes."""
    runs = tmp_path / "runs"
    cmd = [
        sys.executable,
        "-m",
        "wildfire_spoa",
        "run",
        "scenario1",
        *TINY,
        "--timesteps",
        "8192",
        "--save-freq",
        "1024",
        "--runs",
        str(runs),
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ck = runs / "scenario1" / "mmdp" / "seed0" / CHECKPOINTS
    deadline = time.time() + 240
    while time.time() < deadline and last_checkpoint(ck.parent) is None:  # a complete one, not a .part
        time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert last_checkpoint(ck.parent) is not None, "no checkpoint was written before the deadline"
    time.sleep(2)  # the trainers die with the main job (PR_SET_PDEATHSIG)
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "resuming scenario1 mmdp seed0" in res.stdout
    summary = json.loads((runs / "scenario1" / "mmdp" / "seed0" / SUMMARY).read_text())
    assert summary["agent_steps"] >= 8192
    assert (runs / REPORT_DIR / TABLE3_CSV).exists()


def test_a_preset_names_one_block_or_one_per_setting():
    from wildfire_spoa.jobs import JobError
    from wildfire_spoa.settings import setting_blocks

    assert setting_blocks("long") == {"mg": "long", "mmdp": "long"}
    assert setting_blocks({"mmdp": "warm", "mg": "long"}) == {"mmdp": "warm", "mg": "long"}
    with pytest.raises(
        JobError, match=r"block = \{'mg': 'long'\} is invalid: a block name, or one per setting"
    ):
        setting_blocks({"mg": "long"})


def test_a_bad_block_of_one_setting_is_named(tmp_path, capsys, monkeypatch):
    from wildfire_spoa import cli

    presets = cli.load_presets()
    presets["tiny"] = {**presets["tiny"], "block": {"mg": "quick", "mmdp": "nope"}}
    monkeypatch.setattr(cli, "load_presets", lambda: presets)
    assert main(["run", "scenario1", *TINY, "--runs", str(tmp_path / "runs")]) == 2
    assert "--block = 'nope' (the mmdp runs') is invalid" in capsys.readouterr().err


def test_the_progress_log_leaves_out_a_queued_run_left_by_an_earlier_job(tmp_path, monkeypatch, capsys):
    """A run waiting for a core whose folder holds an earlier job's checkpoint must not be logged
    as if it were training: only runs whose progress moved since the stream began are."""
    import wildfire_spoa.phases as phases
    from wildfire_spoa.jobs import TrainJob

    running, queued = (
        TrainJob("scenario1", st, 0, tmp_path / "runs", 1000, "tiny", 500) for st in ("mg", "mmdp")
    )
    for j, steps in ((running, 100), (queued, 300)):
        j.folder.mkdir(parents=True)
        (j.folder / PROGRESS).write_text(json.dumps({"agent_steps": steps, "total": 1000}))
    clock = iter(range(0, 10_000, 61))  # a minute passes between two polls
    monkeypatch.setattr(phases.time, "time", lambda: next(clock))

    class Pool:
        def train(self, todo, poll):
            (running.folder / PROGRESS).write_text(json.dumps({"agent_steps": 400, "total": 1000}))
            poll()
            yield from (j for j, _ in todo)

    list(phases.training_stream([running, queued], Pool(), True, progress=False))  # force: no run files
    out = capsys.readouterr().out
    assert "scenario1 mg seed0: 400/1000 agent-steps" in out
    assert "scenario1 mmdp seed0: 300" not in out


def test_a_runs_campaign_name_is_its_folder_and_reads_back():
    """``run_key`` names the folder a training job writes, and ``run_key_parts`` gives it back."""
    from wildfire_spoa.jobs import TrainJob, run_key, run_key_parts

    job = TrainJob("scenario1-w0.4", "mg", 12, Path("runs"), 1024, "tiny", 512)
    assert job.key == run_key("scenario1-w0.4", "mg", 12) == "scenario1-w0.4/mg/seed12"
    assert job.folder == Path("runs") / "scenario1-w0.4" / "mg" / "seed12"
    assert run_key_parts(job.key) == ("scenario1-w0.4", "mg", 12)


@pytest.mark.parametrize(
    "nashconv, words", [(0.0, "no learned deviation gains"), (0.2, "largest gain by agent 1")]
)
def test_the_summary_names_a_gaining_agent_only_where_one_gains(tmp_path, capsys, nashconv, words):
    """NashConv 0 (every agent's best deviation found is its own policy) names no agent as gaining."""
    import pandas as pd

    from wildfire_spoa.main_job import summarise

    row = {"scenario": "scenario1", "epoa": 1.1, "epoa_ci_low": 1.0, "epoa_ci_high": 1.2}
    row |= {"epoa_ratio_of_means": 1.1, "dpoa_mean": 0.1, "dpoa_std": 0.1, "dpoa_max": 0.3}
    row |= {"nashconv": nashconv, "nashconv_ci_high": nashconv + 0.1, "nash_gap_max_agent": 1}
    pd.DataFrame([row]).to_csv(tmp_path / "table3.csv", index=False)
    (tmp_path / "scenario1").mkdir()
    pd.DataFrame({"x": [1], "y": [1], "spoa": [1.1], "critical": [False]}).to_csv(
        tmp_path / "scenario1" / "spoa.csv", index=False
    )
    summarise(tmp_path, ["scenario1"])
    out = capsys.readouterr().out
    assert f"Nash gap: NashConv {nashconv:.3f}" in out and words in out
