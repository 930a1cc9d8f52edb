"""The training command rejects bad input before training, with messages naming value and choices."""

from __future__ import annotations

import pytest

from agents.train import main


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--scenario", "nope"], "--scenario = 'nope' is invalid"),
        (["--setting", "coop"], "--setting = 'coop' is invalid"),
        (["--sharing", "half"], "--sharing = 'half' is invalid"),
        (["--algo", "dqn"], "--algo = 'dqn' is invalid"),
        (["--setting", "mg", "--sharing", "central"], "--sharing central is invalid with --setting mg"),
        (["--algo", "recurrent_ppo", "--setting", "mg"], "not supported"),
        (["-n", "0"], "--n-timesteps = 0 is invalid"),
        (["--n-envs", "-2"], "--n-envs = -2 is invalid"),
        (["--seed", "-1"], "--seed = -1 is invalid"),
        (["--device", "tpu"], "--device = 'tpu' is invalid"),
        (["--block", "fast"], "--block = 'fast' is invalid"),
        (["--conf-file", "/nonexistent.yml"], "no such file"),
        (["-params", "learning_rate"], "expected key:value"),
        (["-params", "learning_rate:-1"], "learning_rate = -1 is invalid"),
        (["-params", "batch_size:many"], "batch_size = 'many' is invalid"),
        (["-params", "bogus_key:1"], "'bogus_key' is not an argument"),
        (["--resume"], "no checkpoint"),
        (["--resume", "--force"], "contradict each other"),
    ],
)
def test_cli_rejects_bad_input(tmp_path, capsys, args, needle):
    assert main(["-f", str(tmp_path), *args]) == 2
    assert needle in capsys.readouterr().err
    assert not list(tmp_path.rglob("*.zip"))
