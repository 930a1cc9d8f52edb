"""A training checkpoint exported as a policy folder: the run's own policy at that step."""

from __future__ import annotations

import json

import pytest
import torch
from safetensors.torch import load_file

from agents.checkpoint_export import CHECKPOINT_RECORD, export_checkpoint, main
from agents.run_folder import checkpoint_dirs
from evaluation.montecarlo.policies import check_policy_spec


def _weights(folder) -> dict[str, torch.Tensor]:
    return load_file(str(folder / "policy.safetensors"))


@pytest.mark.parametrize("setting", ["mg", "mmdp"])
def test_the_final_checkpoint_exports_the_runs_policy_and_an_earlier_one_differs(
    tiny_runs, tmp_path, setting
):
    run = tiny_runs / "scenario1" / setting / "seed0"
    steps = [int(json.loads((p / "state.json").read_text())["agent_steps"]) for p in checkpoint_dirs(run)]
    assert steps == [512, 1024]  # the tiny runs checkpoint every 512 agent-steps
    last = export_checkpoint(run, tmp_path / "last")
    final, exported = _weights(run), _weights(last)
    assert final.keys() == exported.keys()
    assert all(torch.equal(final[k], exported[k]) for k in final)
    assert json.loads((last / CHECKPOINT_RECORD).read_text())["agent_steps"] == 1024
    cfg, info = check_policy_spec(str(last), "scenario1")  # evaluation takes it as a policy folder
    assert cfg.name == "scenario1" and info["type"] == "run"
    first = _weights(export_checkpoint(run, tmp_path / "first", step=512))
    assert any(not torch.equal(first[k], final[k]) for k in final)  # 512 updates later, it moved


def test_a_step_the_run_lacks_is_refused_naming_the_steps_it_has(tiny_runs, tmp_path, capsys):
    run = tiny_runs / "scenario1" / "mg" / "seed0"
    assert main([str(run), "--step", "700", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "step = 700" in err and "[512, 1024]" in err
    assert not (tmp_path / "x").exists()
    assert main([str(tmp_path), "--out", str(tmp_path / "y")]) == 2
    assert "no complete checkpoint" in capsys.readouterr().err
