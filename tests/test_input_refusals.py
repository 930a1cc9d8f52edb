"""Bad input is refused before any work, in one line on stderr naming the field, the value and
what is allowed: one test per kind of input that could otherwise end in a traceback, be
accepted silently, or be refused with an unclear message. Nothing is trained; the runs are fake."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

import agents.train as agents_train
import evaluation.poa.spoa as spoa_module
import wildfire_spoa.cli as cli
import wildfire_spoa.main_job as main_job
from agents.hyperparams import resolve
from agents.inference.policy_format import PolicyFileError, load_policy
from agents.learners.model_state import FORMAT as MODEL_STATE_FORMAT
from agents.run_folder import CONFIG, EVAL_DIR, GAME, POLICY_META, POLICY_WEIGHTS
from evaluation.montecarlo.evaluate import main as evaluate_main
from evaluation.montecarlo.folder_names import EVAL_FILE
from evaluation.poa.metrics import compute_poa
from evaluation.poa.spoa import main as spoa_main
from evaluation.predictor.command import ARCH
from evaluation.predictor.command import main as predictor_main
from evaluation.predictor.model import build_net, save_predictor
from evaluation.report.build import main as report_main
from evaluation.states.evaluate import main as states_main
from wildfire import BatchedWildfire, ConfigError, GameConfig, load_scenario
from wildfire.config import MAX_N
from wildfire_spoa.nashgap_command import main as nashgap_main

from helpers import const, fake_run

torch.set_num_threads(1)
MG, MMDP = load_scenario("scenario1", setting="mg"), load_scenario("scenario1", setting="mmdp")
FIRES = "7,7;3,3;10,4"


def refused(capsys, rc: int, *needles: str) -> str:
    """``rc`` is 2 and stderr has no traceback and one ``error:`` line, holding every needle (a
    library's import-time notice may come before it)."""
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [line for line in err.splitlines() if line.startswith("error: ")]
    assert "Traceback" not in err and len(lines) == 1, err
    for n in needles:
        assert n in lines[0], (n, err)
    return lines[0]


def no_work(*a, **k):
    """Stand-in for the first step of real work: reaching it means the input was accepted."""
    raise AssertionError("the input was accepted and work started")


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Fake MG and MMDP runs and 2-episode evaluations of them and of the greedy baseline."""
    root = tmp_path_factory.mktemp("refusals")
    found = {
        "mg": fake_run(root / "mg", MG, seed=0),
        "mmdp": fake_run(root / "mmdp", MMDP, seed=1, kind="shared"),
    }
    for name, policy in (("mg", str(found["mg"])), ("mmdp", str(found["mmdp"])), ("greedy", "greedy")):
        out = root / f"ev_{name}"
        argv = [
            "--scenario",
            "scenario1",
            "--policy",
            policy,
            "--episodes",
            "2",
            "--states",
            FIRES,
            "--out",
            str(out),
            "--quiet",
        ]
        assert evaluate_main(argv) == 0
        found[f"ev_{name}"] = out
    return found


@pytest.fixture(scope="module")
def states_folder(runs, tmp_path_factory) -> Path:
    """A small finished ``evaluation.states.evaluate`` folder of the fake runs."""
    out = tmp_path_factory.mktemp("states") / "states"
    argv = [
        "--mg",
        str(runs["mg"]),
        "--mmdp",
        str(runs["mmdp"]),
        "--states",
        "16",
        "--episodes",
        "2",
        "--steps",
        "0,3",
        "--bootstrap",
        "20",
        "--quiet",
        "--out",
        str(out),
    ]
    assert states_main(argv) == 0
    return out


def mg_run_folder(folder: Path) -> Path:
    """An MG run folder that passes the Nash gap's checks (policy, config, agent states), untrained."""
    fake_run(folder, MG)
    hp = resolve("scenario1", "mg", "quick", ["n_envs:4", "n_steps:32"])
    conf = {"setting": "mg", "sharing": "separate", "algo": "ppo", "hyperparams": hp}
    (folder / CONFIG).write_text(json.dumps(conf))
    for i in range(MG.n_agents):
        (folder / f"agent{i}.safetensors").write_bytes(b"")  # the input check reads the JSON half only
        (folder / f"agent{i}.json").write_text(json.dumps({"format": MODEL_STATE_FORMAT}))
    return folder


def train(root: Path, *argv: str) -> int:
    return agents_train.main(["-f", str(root), *argv])


# ---- 1-8: tracebacks -------------------------------------------------------------------------
def test_a_scenario_file_with_a_syntax_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("n: 9\nteams: [[0], [1]\n")
    rc = train(tmp_path / "runs", "--scenario", str(bad))
    refused(capsys, rc, f"--scenario = {str(bad)!r} is invalid", "not valid YAML", "line 3")
    assert not (tmp_path / "runs").exists()


def test_folders_given_where_files_are_expected(runs, tmp_path, capsys):
    folder = tmp_path / "scenario.yaml"
    folder.mkdir()
    refused(capsys, train(tmp_path / "runs", "--scenario", str(folder)), "--scenario", "(it is a folder)")
    refused(capsys, train(tmp_path / "runs", "--conf-file", str(tmp_path)), "--conf-file", "(it is a folder)")
    run = shutil.copytree(runs["mg"], tmp_path / "run")
    (run / POLICY_WEIGHTS).unlink()
    (run / POLICY_WEIGHTS).mkdir()
    rc = evaluate_main(["--policy", str(run), "--episodes", "2", "--out", str(tmp_path / "ev")])
    refused(capsys, rc, "policy.safetensors is a folder")
    assert not (tmp_path / "runs").exists() and not (tmp_path / "ev").exists()


@pytest.mark.parametrize("n", [100_000, 2000, MAX_N + 1])
def test_the_forest_size_has_an_upper_bound(tmp_path, capsys, monkeypatch, n):
    monkeypatch.setattr(agents_train, "build_trainer", no_work)  # the learners of such a game fill the memory
    spec = tmp_path / "big.yaml"
    spec.write_text(f"n: {n}\n")
    refused(
        capsys, train(tmp_path / "runs", "--scenario", str(spec)), f"n = {n} is invalid", f"from 2 to {MAX_N}"
    )
    with pytest.raises(ConfigError, match=r"\(n \+ 1\)\^2"):
        GameConfig(n=n)
    assert GameConfig(n=MAX_N).n == MAX_N


@pytest.mark.parametrize("threads", ["0", "-2"])
def test_training_threads_below_one(tmp_path, capsys, threads):
    refused(
        capsys, train(tmp_path / "runs", "--threads", threads), f"--threads = {threads} is invalid", ">= 1"
    )


def test_bootstrap_replicates_have_an_upper_bound(runs, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(spoa_module, "compute_poa", no_work)  # 10^9 replicates would fill the memory
    out = tmp_path / "s"
    argv = ["--mg", str(runs["ev_mg"]), "--mmdp", str(runs["ev_mmdp"]), "--out", str(out), "--bootstrap"]
    refused(capsys, spoa_main([*argv, "1000000000"]), "--bootstrap = 1000000000 is invalid", "100,000")
    assert not out.exists()
    rc = report_main(["--runs", str(tmp_path), "--bootstrap", "1000000000"])
    refused(capsys, rc, "--bootstrap = 1000000000 is invalid", "100,000")


def test_an_unknown_hyperparameter_of_the_nash_gap(tmp_path, capsys):
    run, out = mg_run_folder(tmp_path / "run"), tmp_path / "ng"
    argv = [
        "--run",
        str(run),
        "--share",
        "0.5",
        "--episodes",
        "2",
        "--out",
        str(out),
        "-params",
        "n_epochz:3",
    ]
    words = "hyperparameter 'n_epochz' is not an argument of PPO"  # agents.train's refusal: one check
    refused(capsys, nashgap_main(argv), words)
    assert not out.exists()
    refused(capsys, train(tmp_path / "runs", "-params", "n_epochz:3"), words)


def test_predict_refuses_bad_files_before_any_work(tmp_path, capsys):
    model = save_predictor(tmp_path / "model", [build_net(MG, ARCH)], MG, {"epoa": 1.0, "arch": ARCH})
    sim = BatchedWildfire(MG, batch_size=2)
    sim.reset(fire_centers=np.array([[7, 7], [3, 3]]))
    states = tmp_path / "states.npz"
    np.savez(states, **sim.snapshot().arrays())
    truncated = shutil.copytree(model, tmp_path / "truncated")
    w = truncated / "predictor.safetensors"
    w.write_bytes(w.read_bytes()[:100])
    as_folder = shutil.copytree(model, tmp_path / "as_folder")
    (as_folder / "predictor.safetensors").unlink()
    (as_folder / "predictor.safetensors").mkdir()
    unrelated = tmp_path / "unrelated.npz"
    np.savez(unrelated, a=np.zeros(3))
    (tmp_path / "folder.npz").mkdir()
    out = tmp_path / "p.csv"

    def predict(m: Path, s: Path, o: Path = out) -> int:
        return predictor_main(["predict", "--model", str(m), "--states", str(s), "--out", str(o)])

    refused(capsys, predict(truncated, states), "predictor.safetensors is corrupt")
    refused(capsys, predict(as_folder, states), "predictor.safetensors is a folder")
    refused(capsys, predict(model, tmp_path / "folder.npz"), "--states", "(it is a folder)")
    refused(capsys, predict(model, unrelated), "--states", "no array trees")
    refused(capsys, predict(model, states, tmp_path / "as_folder"), "--out", "a folder")
    assert not out.exists()
    assert predict(model, states) == 0 and len(pd.read_csv(out)) == 2


def test_timesteps_have_an_upper_bound(tmp_path, capsys, monkeypatch):
    huge = "99999999999999999999999"
    monkeypatch.setattr(agents_train, "build_trainer", no_work)
    refused(
        capsys, train(tmp_path / "runs", "-n", huge), f"--n-timesteps = {huge} is invalid", "10,000,000,000"
    )
    monkeypatch.setattr(main_job, "main_job", no_work)
    rc = cli.main(
        ["run", "scenario1", "--timesteps", huge, "--runs", str(tmp_path / "runs"), "--no-progress"]
    )
    refused(capsys, rc, f"--timesteps = {huge} is invalid")
    assert not (tmp_path / "runs").exists()


# ---- 9-14: nonsense that was accepted ----------------------------------------------------------
def test_a_sign_the_returns_contradict(runs, tmp_path, capsys):
    out = tmp_path / "s"
    argv = [
        "--mg",
        str(runs["ev_mg"]),
        "--mmdp",
        str(runs["ev_mmdp"]),
        "--out",
        str(out),
        "--sign",
        "nonnegative",
    ]
    refused(capsys, spoa_main(argv), "--sign = 'nonnegative' is invalid", "invert")
    assert not out.exists()
    with pytest.raises(ValueError, match="'nonpositive' is invalid"):
        compute_poa(const([1.0, 2.0]), const([2.0, 2.0]), np.array([[1, 1], [2, 2]]), sign="nonpositive")


def test_a_baseline_evaluation_as_the_mg_side(runs, tmp_path, capsys):
    out = tmp_path / "s"
    rc = spoa_main(["--mg", str(runs["ev_greedy"]), "--mmdp", str(runs["ev_mmdp"]), "--out", str(out)])
    refused(capsys, rc, "'greedy'", "setting 'baseline'", "MG-setting run")
    assert not out.exists()


def test_predictor_fit_with_the_initial_evaluations_swapped(runs, states_folder, tmp_path, capsys):
    out = tmp_path / "model"
    argv = [
        "fit",
        "--states",
        str(states_folder),
        "--initial-mg",
        str(runs["ev_mmdp"]),
        "--initial-mmdp",
        str(runs["ev_mg"]),
        "--epochs",
        "1",
        "--ensemble",
        "1",
        "--no-critic",
        "--out",
        str(out),
    ]
    refused(capsys, predictor_main(argv), "did you swap --mg and --mmdp?")
    assert not out.exists()


def test_the_warm_block_for_an_mg_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(agents_train, "build_trainer", no_work)
    rc = train(tmp_path / "runs", "--setting", "mg", "--block", "warm")
    refused(capsys, rc, "--block warm is invalid with --setting mg", "bias which equilibrium")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("text", ["", "# only a comment\n"])
def test_an_empty_scenario_file(tmp_path, capsys, monkeypatch, text):
    spec = tmp_path / "empty.yaml"
    spec.write_text(text)
    with pytest.raises(ConfigError, match="is empty"):
        load_scenario(spec)
    monkeypatch.setattr(agents_train, "build_trainer", no_work)
    refused(capsys, train(tmp_path / "runs", "--scenario", str(spec)), "--scenario", "is empty")


@pytest.mark.parametrize("arch, needle", [([16], "no layer for agent0.1"), ([32, 32], "has shape (16,")])
def test_a_net_arch_that_does_not_match_the_weights(runs, tmp_path, capsys, arch, needle):
    run = shutil.copytree(runs["mg"], tmp_path / "run")
    meta = json.loads((run / POLICY_META).read_text())
    (run / POLICY_META).write_text(json.dumps(meta | {"net_arch": arch}))
    with pytest.raises(PolicyFileError, match="policy.json does not describe policy.safetensors"):
        load_policy(run)
    rc = evaluate_main(["--policy", str(run), "--episodes", "2", "--out", str(tmp_path / "ev")])
    refused(capsys, rc, str(run / POLICY_META), f"net_arch {arch}", needle)
    assert not (tmp_path / "ev").exists()


# ---- 15-19: unclear messages and leftovers ------------------------------------------------------
def test_a_corrupt_json_file_is_named(runs, tmp_path, capsys):
    ev = shutil.copytree(runs["ev_mg"], tmp_path / "ev")
    (ev / EVAL_FILE).write_text('{"format": ')
    rc = spoa_main(["--mg", str(ev), "--mmdp", str(runs["ev_mmdp"]), "--out", str(tmp_path / "s")])
    refused(capsys, rc, str(ev / EVAL_FILE), "not valid JSON", "line 1")
    run = shutil.copytree(runs["mg"], tmp_path / "run")
    (run / GAME).write_text("{")
    rc = evaluate_main(["--policy", str(run), "--episodes", "2", "--out", str(tmp_path / "e")])
    refused(capsys, rc, str(run / GAME), "not valid JSON")
    ng = mg_run_folder(tmp_path / "ng")
    (ng / CONFIG).write_text("[1, 2")
    rc = nashgap_main(["--run", str(ng), "--share", "0.5", "--episodes", "2", "--out", str(tmp_path / "o")])
    refused(capsys, rc, str(ng / CONFIG), "not valid JSON")
    assert not any((tmp_path / d).exists() for d in ("s", "e", "o"))


def test_a_recurrent_run_says_what_it_is(tmp_path, capsys):
    run = tmp_path / "runs" / "scenario1" / "mmdp-shared-recurrent_ppo" / "seed0"
    run.mkdir(parents=True)
    (run / GAME).write_text(json.dumps(MMDP.to_dict()))
    (run / CONFIG).write_text(json.dumps({"algo": "recurrent_ppo", "setting": "mmdp"}))
    (run / "model.zip").write_bytes(b"")
    rc = evaluate_main(["--policy", str(run), "--episodes", "2"])
    err = refused(capsys, rc, "is a recurrent_ppo run", POLICY_META)
    assert "not a run folder" not in err and not (run / EVAL_DIR).exists()


def test_a_fit_without_critical_states_says_so(states_folder, tmp_path, capsys):
    folder = shutil.copytree(states_folder, tmp_path / "states")
    table = pd.read_csv(folder / "spoa_states.csv")
    table["critical"] = False
    table.to_csv(folder / "spoa_states.csv", index=False)
    argv = [
        "fit",
        "--states",
        str(folder),
        "--epochs",
        "1",
        "--ensemble",
        "1",
        "--no-critic",
        "--out",
        str(tmp_path / "model"),
    ]
    assert predictor_main(argv) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "recall: no critical states" in line and "nan" not in line, line


def test_refused_commands_leave_no_runs_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(main_job, "main_job", no_work)
    runs = tmp_path / "new" / "runs"
    refused(capsys, train(runs, "-params", "bogus_key:1"), "'bogus_key' is not an argument")
    assert not (tmp_path / "new").exists()
    # the quick preset's MMDP run rolls out 25600 agent-steps: the plan refuses after --runs is checked
    rc = cli.main(["run", "scenario1", "--timesteps", "2048", "--runs", str(runs), "--no-progress"])
    refused(capsys, rc, "less than one rollout")
    assert not (tmp_path / "new").exists()
    # reproduce makes --runs and --results for its checks: a refusal removes them again
    rc = cli.main(
        [
            "reproduce",
            "--runs",
            str(runs),
            "--results",
            str(tmp_path / "new" / "res"),
            "--only",
            "nosuch",
            "--no-progress",
        ]
    )
    assert rc == 2 and "nosuch" in capsys.readouterr().err
    rc = cli.main(
        [
            "reproduce",
            "--runs",
            str(runs),
            "--results",
            str(tmp_path / "new" / "res"),
            "--jobs",
            "0",
            "--no-progress",
        ]
    )
    refused(capsys, rc, "--jobs = 0 is invalid")
    assert not (tmp_path / "new").exists()


def test_at_least_two_episodes_where_a_ci_is_computed(runs, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(main_job, "main_job", no_work)
    needle = "--episodes = 1 is invalid: an integer >= 2"
    out = tmp_path / "out"
    refused(
        capsys, evaluate_main(["--policy", str(runs["mg"]), "--episodes", "1", "--out", str(out)]), needle
    )
    rc = cli.main(["run", "scenario1", "--episodes", "1", "--runs", str(out), "--no-progress"])
    refused(capsys, rc, needle)
    argv = [
        "--mg",
        str(runs["mg"]),
        "--mmdp",
        str(runs["mmdp"]),
        "--states",
        "4",
        "--episodes",
        "1",
        "--out",
        str(out),
    ]
    refused(capsys, states_main(argv), needle)
    rc = evaluate_main(
        ["--scenario", "scenario1", "--policy", "still", "--epsilon", "500", "--out", str(out)]
    )
    refused(capsys, rc, "from --epsilon 500) = 1 is invalid: an integer >= 2")
    assert not out.exists()


def test_a_negative_seed_is_refused_while_the_flags_are_read(runs, tmp_path, capsys):
    out = tmp_path / "ev"
    with pytest.raises(SystemExit) as stop:
        evaluate_main(["--policy", str(runs["mg"]), "--episodes", "2", "--seed", "-1", "--out", str(out)])
    assert (
        stop.value.code == 2 and "argument --seed: -1 is invalid: an integer >= 0" in capsys.readouterr().err
    )
    assert not out.exists()
    with pytest.raises(SystemExit):
        cli.main(["run", "scenario1", "--eval-seed", "-3", "--runs", str(tmp_path / "r")])
    assert "--eval-seed: -3 is invalid" in capsys.readouterr().err and not (tmp_path / "r").exists()
