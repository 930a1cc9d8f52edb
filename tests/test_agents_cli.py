"""The training command rejects bad input before training, with messages naming value and choices."""

from __future__ import annotations

import pytest

from agents.run_folder import SUMMARY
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


def test_a_second_trainer_of_one_run_folder_is_refused(tmp_path, capsys):
    """A job started twice, or a run started by hand beside a campaign: while one process trains a
    run folder, a second trainer of it is refused, naming the folder, before it touches the folder
    (``--force`` would have deleted it); once the first ends, the folder is free again."""
    from agents.run_folder import RunFolderError, training_lock

    folder = tmp_path / "scenario1" / "mmdp" / "seed0"
    argv = [
        "-f",
        str(tmp_path),
        "--setting",
        "mmdp",
        "--block",
        "quick",
        "--force",
        "--n-envs",
        "4",
        "-n",
        "1024",
        "-params",
        "n_steps:32",
        "batch_size:64",
        "n_epochs:1",
    ]
    with training_lock(folder):
        (folder / "keep").parent.mkdir(parents=True)
        (folder / "keep").write_text("the first trainer's")
        with pytest.raises(RunFolderError, match="being trained by another process"), training_lock(folder):
            pass
        assert main(argv) == 2
        assert f"{folder} is being trained by another process" in capsys.readouterr().err
        assert (folder / "keep").read_text() == "the first trainer's"
    assert main(argv) == 0  # the lock ends with its holder
    assert not (folder / "keep").exists() and (folder / SUMMARY).exists()
