"""A training checkpoint exported as a policy folder: the run's own policy at that step, and the
ePoA of a run by step from such exports."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import torch
from safetensors.torch import load_file

from agents.checkpoint_export import CHECKPOINT_RECORD, export_checkpoint, main
from agents.run_folder import checkpoint_dirs
from evaluation.montecarlo.evaluate import main as evaluate_main
from evaluation.montecarlo.policies import check_policy_spec
from evaluation.poa.by_step import main as by_step_main
from evaluation.poa.spoa import main as spoa_main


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


def test_epoa_by_step_puts_each_exported_step_against_the_mmdp_evaluation(tiny_runs, tmp_path):
    def evaluate(policy, out):
        argv = [
            "--policy",
            str(policy),
            "--episodes",
            "8",
            "--states",
            "7,7;3,12",
            "--out",
            str(out),
            "--quiet",
        ]
        assert evaluate_main(argv) == 0
        return out

    mg_run = tiny_runs / "scenario1" / "mg" / "seed0"
    mmdp = evaluate(tiny_runs / "scenario1" / "mmdp" / "seed0", tmp_path / "mmdp")
    evals = [evaluate(mg_run, tmp_path / "final")]  # the run's own policy: its summary's steps
    evals.append(evaluate(export_checkpoint(mg_run, tmp_path / "p512", step=512), tmp_path / "e512"))
    out = tmp_path / "by_step.csv"
    assert by_step_main(["--mmdp", str(mmdp), "--mg", *map(str, evals), "--out", str(out)]) == 0
    table = pd.read_csv(out)
    assert table.agent_steps.tolist() == [512, 1024]  # sorted by step
    assert (
        spoa_main(["--mg", str(evals[0]), "--mmdp", str(mmdp), "--out", str(tmp_path / "s"), "--no-plots"])
        == 0
    )
    t3 = pd.read_csv(tmp_path / "s" / "table3.csv").iloc[0]
    final = table.iloc[1]
    for col in ("epoa", "epoa_ci_low", "epoa_ci_high", "authors_epoa"):
        assert final[col] == pytest.approx(t3[col], rel=1e-5), col  # the spoa command's numbers
    assert table.v_mmdp.nunique() == 1
    assert by_step_main(["--mmdp", str(mmdp), "--mg", str(tmp_path / "nowhere"), "--out", str(out)]) == 2
