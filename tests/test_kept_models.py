"""A finished run kept in results/models: its files and manifest, and a policy any evaluation takes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from evaluation.montecarlo.episodes import evaluate_states
from evaluation.montecarlo.policies import build_policy, check_policy_spec
from wildfire_spoa.campaign.kept_models import MANIFEST, check_kept, keep_run


def test_a_kept_run_is_a_policy_folder_with_its_manifest(tiny_runs, tmp_path):
    run = tiny_runs / "scenario1" / "mmdp" / "seed0"
    dest = keep_run(run, tmp_path / "results", "scenario1/mmdp/seed0", critics=True)
    assert dest == tmp_path / "results" / "models" / "scenario1" / "mmdp" / "seed0"
    manifest = json.loads((dest / MANIFEST).read_text())
    assert {
        "policy.json",
        "policy.safetensors",
        "game.json",
        "config.json",
        "model.safetensors",
        "model.json",
    } <= set(manifest["sha256"])
    assert manifest["agent_steps"] == 1024 and all(manifest["trained_by_commits"])
    assert check_kept(dest) == []
    cfg, _ = check_policy_spec(str(dest), "scenario1")
    a = evaluate_states(build_policy(str(dest), cfg), cfg, 4, seed=0, centers=[(7, 7)])
    b = evaluate_states(build_policy(str(run), cfg), cfg, 4, seed=0, centers=[(7, 7)])
    np.testing.assert_array_equal(a.returns, b.returns)  # the kept policy plays as the run's
    (dest / "policy.safetensors").write_bytes(b"x")
    assert check_kept(dest) == ["policy.safetensors"]


def test_a_kept_mg_run_keeps_its_nash_gaps_results_not_its_candidates(tiny_runs, tmp_path):
    import shutil

    from evaluation.trust import nashgap

    run = shutil.copytree(tiny_runs / "scenario1" / "mg" / "seed0", tmp_path / "run")
    gap = nashgap.default_out(run)
    (gap / "agent0" / "finetune").mkdir(parents=True)
    (gap / "agent0" / "finetune" / "big.safetensors").write_bytes(b"weights")
    (gap / nashgap.SETTINGS_FILE).write_text("{}")
    (gap / nashgap.TABLE).write_text("state,agent,gain\n")
    dest = keep_run(run, tmp_path / "results", "scenario1/mg/seed0")
    assert not nashgap.result_file(dest).exists()  # unfinished: nothing of it is kept
    (gap / nashgap.RESULT).write_text('{"nashconv": {}}')
    dest = keep_run(run, tmp_path / "results", "scenario1/mg/seed0")
    assert sorted(p.name for p in nashgap.default_out(dest).iterdir()) == sorted(
        [nashgap.RESULT, nashgap.SETTINGS_FILE, nashgap.TABLE]
    )
    manifest = json.loads((dest / MANIFEST).read_text())
    assert f"nashgap/{nashgap.RESULT}" in manifest["sha256"] and check_kept(dest) == []


def test_a_kept_runs_networks_warm_start_a_learner(tiny_runs, tmp_path):
    import torch

    from agents.learners import load_trained, make_trainer
    from agents.learners.model_state import load_model_state

    run = tiny_runs / "scenario1" / "mmdp" / "seed0"
    dest = keep_run(run, tmp_path / "results", "scenario1/mmdp/seed0", critics=True)
    src = load_trained(run)
    fresh = make_trainer(src.config, src.hp, "shared", seed=5)
    load_model_state(fresh.models[0], dest / "model", counters=False, optimisers=False)
    for (name, a), (_, b) in zip(
        src.models[0].policy.state_dict().items(), fresh.models[0].policy.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), name  # actor and critic, the optimiser left out
    assert (dest / "model.safetensors").stat().st_size < (run / "model.safetensors").stat().st_size / 2


def test_a_kept_runs_critic_is_read_as_the_runs_own(tiny_runs, tmp_path):
    """The predictor's critic baseline reads a kept run (networks, no optimiser) as its run."""
    from evaluation.predictor.data import critic_values, initial_states
    from wildfire import config_from_dict

    run = tiny_runs / "scenario1" / "mmdp" / "seed0"
    dest = keep_run(run, tmp_path / "results", "scenario1/mmdp/seed0", critics=True)
    cfg = config_from_dict(json.loads((run / "game.json").read_text()))
    states = initial_states(cfg, np.array([[3, 4], [7, 7], [10, 2]]))
    np.testing.assert_array_equal(critic_values(dest, cfg, states), critic_values(run, cfg, states))


def test_a_kept_checkpoint_holds_the_newest_one_with_its_manifest(tiny_runs, tmp_path):
    from agents.run_folder import last_checkpoint
    from wildfire_spoa.campaign.kept_models import drop_checkpoint, keep_checkpoint

    run = tiny_runs / "scenario1" / "mg" / "seed0"
    newest = last_checkpoint(run)
    dest = keep_checkpoint(run, tmp_path / "results", "scenario1/mg/seed0")
    assert last_checkpoint(dest).name == newest.name and len(list((dest / "checkpoints").iterdir())) == 1
    manifest = json.loads((dest / MANIFEST).read_text())
    assert manifest["checkpoint"] == newest.name and manifest["total_agent_steps"] == 1024
    assert check_kept(dest) == [] and "config.json" in manifest["sha256"]
    drop_checkpoint(tmp_path / "results", "scenario1/mg/seed0")
    assert not dest.exists()


def test_every_run_kept_in_the_repository_matches_its_manifest_within_the_budget():
    """Each folder of results/models and results/checkpoints is intact (every file its manifest
    names has that sha256, and no file is there unnamed), and the kept weights fit their budgets:
    100 MB of finished runs in all, 50 MB of checkpoints (the most one submission may add)."""
    results = Path(__file__).resolve().parents[1] / "results"
    sizes = {"models": 0, "checkpoints": 0}
    for part in sizes:
        for manifest in sorted((results / part).rglob(MANIFEST)):
            folder = manifest.parent
            assert check_kept(folder) == [], folder
            named = set(json.loads(manifest.read_text())["sha256"]) | {MANIFEST}
            present = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
            assert present == named, folder
            sizes[part] += sum((folder / n).stat().st_size for n in named)
    assert sizes["models"] <= 100e6 and sizes["checkpoints"] <= 50e6, sizes


def test_kept_runs_and_checkpoints_are_restored_where_runs_lacks_them(tiny_runs, tmp_path):
    """``restore_kept``: a kept finished run comes back as a trained run folder, a kept checkpoint
    as a run that resumes; a run already in runs/ is left alone, and a damaged copy is refused."""
    from agents.run_folder import is_trained, last_checkpoint
    from wildfire_spoa.campaign.kept_models import keep_checkpoint, restore_kept

    results, runs = tmp_path / "results", tmp_path / "runs"
    keep_run(tiny_runs / "scenario1" / "mmdp" / "seed0", results, "scenario1/mmdp/seed0")
    keep_checkpoint(tiny_runs / "scenario1" / "mg" / "seed0", results, "scenario1-w1.0/mg/seed0")
    keep_run(tiny_runs / "scenario1" / "mg" / "seed0", results, "scenario2/mg/seed0")  # not asked for
    assert restore_kept(results, runs, ["scenario1", "scenario1-w1.0"]) == [
        "scenario1/mmdp/seed0",
        "scenario1-w1.0/mg/seed0",
    ]
    assert is_trained(runs / "scenario1" / "mmdp" / "seed0") and not (runs / "scenario2").exists()
    ck = last_checkpoint(runs / "scenario1-w1.0" / "mg" / "seed0")
    assert ck is not None and not is_trained(ck.parent.parent)
    cfg, _ = check_policy_spec(str(runs / "scenario1" / "mmdp" / "seed0"), "scenario1")  # a policy again
    assert restore_kept(results, runs, ["scenario1", "scenario1-w1.0"]) == []  # runs/ has them now
    only_mg = restore_kept(
        results, tmp_path / "other", ["scenario1", "scenario1-w1.0"], lambda c, g: c["setting"] == "mg"
    )
    assert only_mg == ["scenario1-w1.0/mg/seed0"]  # a run the job would not take stays in results/
    (results / "models" / "scenario2" / "mg" / "seed0" / "policy.safetensors").write_bytes(b"x")
    with pytest.raises(ValueError, match=r"seed0 is damaged: policy.safetensors differ from the sha256"):
        restore_kept(results, runs, ["scenario2"])
    assert not (runs / "scenario2").exists()


def test_a_restored_run_keeps_the_minutes_its_logs_no_longer_hold(tiny_runs, tmp_path):
    """A kept folder has no TensorBoard logs or Nash-gap candidates: the minutes read from them at
    keep time travel in the manifest, so a run restored from results/models is recorded with its
    training's and Nash gap's minutes, and keeping it again keeps them."""
    import shutil

    from evaluation.trust import nashgap
    from wildfire_spoa.campaign.run_minutes import training_minutes
    from wildfire_spoa.campaign.run_records import run_record

    run = shutil.copytree(
        tiny_runs / "scenario1" / "mg" / "seed0", tmp_path / "runs" / "scenario1" / "mg" / "seed0"
    )
    gap = nashgap.default_out(run)
    shutil.copytree(run / "tb", gap / "agent0" / "finetune" / "tb")  # a candidate that trained
    (gap / nashgap.RESULT).write_text('{"nashconv": {}, "workers": 2}')
    trained = training_minutes(run)
    assert trained and trained > 0
    dest = keep_run(run, tmp_path / "results", "scenario1/mg/seed0")
    minutes = json.loads((dest / MANIFEST).read_text())["minutes"]
    assert minutes["train_minutes"] == pytest.approx(trained)
    assert minutes["nashgap_train_minutes"] == pytest.approx(trained) and minutes["nashgap_workers"] == 2
    restored = tmp_path / "elsewhere" / "scenario1" / "mg" / "seed0"
    shutil.copytree(dest, restored)
    assert not (restored / "tb").exists() and not nashgap.candidate_folders(nashgap.default_out(restored))
    rec = run_record(tmp_path / "elsewhere", "scenario1", "mg", 0)
    assert rec["train_minutes"] == pytest.approx(trained)
    assert rec["nashgap_train_minutes"] == pytest.approx(trained) and rec["nashgap_workers"] == 2
    again = keep_run(restored, tmp_path / "results", "scenario1/mg/seed0")  # replaces the first copy
    assert json.loads((again / MANIFEST).read_text())["minutes"] == minutes and check_kept(again) == []
