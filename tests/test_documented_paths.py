"""Every documented path works, and no bad input costs finished work: one test per case that
once failed (tiny budgets), so none comes back."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from agents.inference.policy_format import load_policy
from agents.run_folder import CONFIG, EVAL_DIR, GAME, POLICY_META, POLICY_WEIGHTS, SUMMARY, run_dir
from agents.train import main as train_main
from evaluation.montecarlo.evaluate import main as evaluate_main
from evaluation.montecarlo.folder_names import EVAL_FILE
from evaluation.poa.spoa import main as spoa_main
from evaluation.report.build import main as report_main
from evaluation.report.figure_names import (
    BEHAVIOUR_CSV,
    FIG4_STEM,
    REPORT_DIR,
    SPOA_CSV,
    SPOA_JSON,
    TABLE3_CSV,
)
from evaluation.report.learning_curves import main as curves_main
from wildfire_spoa.cli import main as job_main

from helpers import TINY_JOB, TINY_TRAIN


def _train(root: Path, *extra: str) -> int:
    return train_main(["-f", str(root), "--block", "quick", "-n", "1024", *TINY_TRAIN, *extra])


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _one_line_error(capsys, *needles: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, (n, err)
    return err


@pytest.fixture
def job(tiny_job, tmp_path) -> Path:
    """A copy of the session's finished tiny main job, for tests that rebuild its report."""
    return shutil.copytree(tiny_job, tmp_path / "job")


# ---- documented paths -------------------------------------------------------------------------
@pytest.mark.slow
def test_paper_preset_trains_the_default_block(tmp_path):
    """--preset paper names the 'default' block, which training accepts from the start."""
    runs = tmp_path / "runs"
    tiny = [
        "--timesteps",
        "1024",
        "--episodes",
        "2",
        "--seeds",
        "0",
        "--behaviour-episodes",
        "0",
        "-params",
        "n_envs:4",
        "n_steps:32",
        "batch_size:64",
        "n_epochs:1",
    ]
    assert (
        job_main(["run", "scenario1", "--preset", "paper", "--no-progress", "--runs", str(runs), *tiny]) == 0
    )
    conf = json.loads((runs / "scenario1" / "mg" / "seed0" / CONFIG).read_text())
    assert conf["block"] == "default" and conf["hyperparams"]["n_envs"] == 4
    assert (runs / REPORT_DIR / TABLE3_CSV).exists()


def test_progress_bar_needs_no_rich(tmp_path, capsys):
    assert _train(tmp_path, "-P") == 0
    summary = json.loads(next(tmp_path.rglob(SUMMARY)).read_text())
    assert summary["agent_steps"] >= 1024
    assert "rich" not in capsys.readouterr().err


def test_recurrent_runs_say_they_export_no_policy(tmp_path, capsys):
    """recurrent_ppo trains and saves its SB3 model; the weights-only format cannot hold it, as
    documented, and evaluating it is refused with a message, not a traceback."""
    assert _train(tmp_path, "--algo", "recurrent_ppo") == 0
    (run,) = [p.parent for p in tmp_path.rglob(SUMMARY)]
    assert (run / "model.zip").exists() and not (run / POLICY_META).exists()
    capsys.readouterr()
    assert evaluate_main(["--policy", str(run), "--episodes", "2"]) == 2
    _one_line_error(capsys, POLICY_META)


def test_variants_get_their_own_run_folders(tmp_path):
    """SuperSuit and conv runs get folders of their own, not mmdp/seed0 beside the default run."""
    assert _train(tmp_path, "--setting", "mmdp") == 0
    assert _train(tmp_path, "--setting", "mmdp", "--vec-env", "supersuit") == 0
    names = sorted(p.parent.parent.name for p in tmp_path.rglob(SUMMARY))
    assert names == ["mmdp", "mmdp-supersuit"]
    sup = json.loads((tmp_path / "scenario1" / "mmdp-supersuit" / "seed0" / CONFIG).read_text())
    assert sup["vec_env"] == "supersuit"
    assert (
        run_dir("r", "s", "mmdp", "shared", "ppo", 0, policy="TorusCnnPolicy").parent.name
        == "mmdp-TorusCnnPolicy"
    )


def test_main_job_refuses_less_than_a_rollout_and_repeated_scenarios(tmp_path, capsys):
    runs = tmp_path / "runs"
    # the quick preset's MMDP run (block warm, checked first) rolls out 128 games x 100 steps x 2
    # agents = 25600 agent-steps
    assert job_main(["run", "scenario1", "--timesteps", "2048", "--runs", str(runs), "--no-progress"]) == 2
    _one_line_error(capsys, "less than one rollout", "25600")
    assert job_main(["run", "scenario1", "scenario1", *TINY_JOB, "--runs", str(runs)]) == 2
    _one_line_error(capsys, "given twice")
    assert not list(runs.rglob(CONFIG))  # nothing started


def test_report_alone_writes_the_learning_curves(job):
    shutil.rmtree(job / REPORT_DIR)
    assert report_main(["--runs", str(job)]) == 0
    import pandas as pd

    curves = pd.read_csv(job / REPORT_DIR / "scenario1" / f"{FIG4_STEM}.csv")
    assert set(curves.setting) == {"mg", "mmdp"}
    assert (job / REPORT_DIR / "scenario1" / f"{FIG4_STEM}.png").stat().st_size > 0


@pytest.mark.slow  # a whole tiny main job of its own
def test_main_job_runs_a_scenario_file(tmp_path):
    """A .yaml scenario runs directly in the main job."""
    spec = tmp_path / "small.yaml"
    spec.write_text(
        "n: 9\nteams: [[0], [1]]\nregions:\n  - {center: [2, 2], size: [3, 3]}\n"
        "  - {center: [6, 6], size: [3, 3]}\nagent_starts: [[2, 2], [6, 6]]\n"
    )
    runs = tmp_path / "runs"
    assert job_main(["run", str(spec), *TINY_JOB, "--runs", str(runs)]) == 0
    game = json.loads((runs / "small" / "mg" / "seed0" / GAME).read_text())
    assert game["n"] == 9 and game["name"] == "small"
    assert (runs / REPORT_DIR / "small" / SPOA_CSV).exists()


# ---- bad input that could cost work or end in a traceback -------------------------------------
def test_a_typo_with_force_keeps_the_finished_run(tmp_path, capsys):
    assert _train(tmp_path) == 0
    run = tmp_path / "scenario1" / "mmdp" / "seed0"
    before = _snapshot(run)
    assert _train(tmp_path, "--force", "-params", "policy_kwargs.bogus:1") == 2
    _one_line_error(capsys, "bogus")
    assert _snapshot(run) == before


def test_corrupt_weights_are_refused_before_any_work(tiny_job, tmp_path, capsys):
    runs = tmp_path / "runs"
    shutil.copytree(tiny_job, runs)
    w = runs / "scenario1" / "mg" / "seed0" / POLICY_WEIGHTS
    w.write_bytes(b"\x00" * 64)
    capsys.readouterr()
    assert evaluate_main(["--policy", str(w.parent), "--episodes", "2", "--out", str(tmp_path / "ev")]) == 2
    _one_line_error(capsys, POLICY_WEIGHTS, "corrupt")
    assert not (tmp_path / "ev" / EVAL_FILE).exists()
    before = _snapshot(runs / REPORT_DIR)
    assert job_main(["run", "scenario1", *TINY_JOB, "--runs", str(runs)]) == 2
    _one_line_error(capsys, "cannot be loaded")
    assert _snapshot(runs / REPORT_DIR) == before
    with pytest.raises(ValueError, match="corrupt"):
        load_policy(w.parent)


def test_unwritable_or_file_outputs_are_refused(tiny_job, tmp_path, capsys):
    job = tiny_job
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    assert _train(a_file) == 2
    _one_line_error(capsys, "--log-folder", "not writable")
    run = job / "scenario1" / "mg" / "seed0"
    assert evaluate_main(["--policy", str(run), "--episodes", "2", "--out", str(a_file)]) == 2
    _one_line_error(capsys, "--out", "not writable")
    mg, mm = run / EVAL_DIR, job / "scenario1" / "mmdp" / "seed0" / EVAL_DIR
    assert spoa_main(["--mg", str(mg), "--mmdp", str(mm), "--out", str(a_file / "sub")]) == 2
    _one_line_error(capsys, "--out", "not writable")


def test_resume_with_fewer_steps_keeps_the_config(tmp_path, capsys):
    assert (
        train_main(
            [
                "-f",
                str(tmp_path),
                "--block",
                "quick",
                "--n-envs",
                "4",
                "-n",
                "3072",
                "-params",
                "n_steps:32",
                "batch_size:64",
                "n_epochs:1",
            ]
        )
        == 0
    )
    conf = tmp_path / "scenario1" / "mmdp" / "seed0" / CONFIG
    before = conf.read_bytes()
    capsys.readouterr()
    assert train_main(["-f", str(tmp_path), "--block", "quick", "--resume", "-n", "1024"]) == 2
    _one_line_error(capsys, "--n-timesteps = 1024", "already")
    assert conf.read_bytes() == before


def test_learning_curves_without_logs(tmp_path, capsys):
    assert curves_main(["-f", str(tmp_path)]) == 2
    _one_line_error(capsys, "no TensorBoard logs")


def test_contradictions_are_refused(tiny_job, tmp_path, capsys):
    job = tiny_job
    mg = job / "scenario1" / "mg" / "seed0"
    mm = job / "scenario1" / "mmdp" / "seed0"
    assert evaluate_main(["--policy", str(mg), "--episodes", "2", "--epsilon", "1"]) == 2
    _one_line_error(capsys, "contradict")
    assert (
        evaluate_main(
            [
                "--policy",
                str(mg),
                "--policy",
                str(mm),
                "--combine",
                "worst",
                "--episodes",
                "2",
                "--out",
                str(tmp_path / "c"),
            ]
        )
        == 2
    )
    _one_line_error(capsys, "different settings")
    assert (
        spoa_main(["--mg", str(mm / EVAL_DIR), "--mmdp", str(mg / EVAL_DIR), "--out", str(tmp_path / "s")])
        == 2
    )
    _one_line_error(capsys, "swap")
    assert report_main(["--runs", str(job), "--behaviour-episodes", "-1"]) == 2
    _one_line_error(capsys, "--behaviour-episodes = -1")


def test_a_rebuilt_report_drops_stale_behaviour_files(job):
    sc = job / REPORT_DIR / "scenario1"
    assert report_main(["--runs", str(job), "--behaviour-episodes", "2"]) == 0
    assert list(sc.glob("spider_*")) and (sc / BEHAVIOUR_CSV).exists()
    assert report_main(["--runs", str(job)]) == 0
    assert not list(sc.glob("spider_*")) and not list(sc.glob("visitation_*"))
    assert not (sc / BEHAVIOUR_CSV).exists()


@pytest.mark.slow  # a whole tiny main job of its own
def test_spoa_json_is_strict_json_with_two_episodes(tmp_path):
    """With M = 2 some statistics are NaN; spoa.json holds no bare NaN."""
    runs = tmp_path / "runs"
    assert (
        job_main(
            [
                "run",
                "scenario1",
                *TINY_JOB,
                "--episodes",
                "2",
                "--behaviour-episodes",
                "0",
                "--runs",
                str(runs),
            ]
        )
        == 0
    )

    def refuse(token: str):
        raise AssertionError(f"{token} in spoa.json")

    text = (runs / REPORT_DIR / "scenario1" / SPOA_JSON).read_text()
    json.loads(text, parse_constant=refuse)


# ---- help that stays current ------------------------------------------------------------------
def test_help_is_current(capsys):
    from agents.hyperparams import block_names

    with pytest.raises(SystemExit):
        train_main(["--help"])
    out = capsys.readouterr().out
    assert all(b in out for b in block_names()) and ".yaml" in out
    with pytest.raises(SystemExit):
        job_main(["run", "--help"])
    out = capsys.readouterr().out
    assert "default: None" not in out and "(default: from the preset)" not in out
    assert "110 minutes" not in out
    assert "--jobs" in out and "--eval-workers" in out


def test_no_traceback_for_a_missing_scenario_file(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert job_main(["run", "missing.yaml", *TINY_JOB]) == 2
    _one_line_error(capsys, "missing.yaml")


def test_paper_preset_counts_game_steps_and_pairs_one_seed():
    """The paper's 20M steps are RLlib's environment steps: 20M game-steps, i.e. 20M x N
    agent-steps; its sPoA comes from one trained pair (the lowest seed)."""
    from wildfire_spoa.settings import agent_steps, load_presets

    paper = load_presets()["paper"]
    assert paper["game_steps"] == 20_000_000 and paper["pairing"] == "single"
    assert agent_steps(paper, 2) == 40_000_000 and agent_steps(paper, 4) == 80_000_000
    assert agent_steps({"timesteps": 1024}, 2) == 1024
