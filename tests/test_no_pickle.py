"""Nothing in a run folder is ever unpickled: crafted SB3 zips, ``.pt`` and ``.npz`` files planted
in trained runs run no code in any command that reads run folders.

Each crafted file is first shown to be live (the loader that would unpickle it does run its code),
so a test that passes cannot be passing on a harmless file.
"""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from agents.learners.model_state import has_state
from agents.run_folder import EVAL_DIR
from agents.train import main as train_main
from evaluation.montecarlo.evaluate import main as evaluate_main
from evaluation.montecarlo.folder_names import EPISODES_FILE
from evaluation.montecarlo.store import load_evaluation
from evaluation.poa.spoa import main as spoa_main
from evaluation.predictor.data import critic_values
from wildfire import BatchedWildfire, load_scenario
from wildfire_spoa.nashgap_command import main as nashgap_main

from helpers import TINY_TRAIN


class _Payload:
    """Unpickling this runs ``exec``, which writes ``marker``: the proof that code ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('ran')",))


def crafted_zip(path: Path, marker: Path) -> None:
    """An SB3 model zip whose ``data`` entry and ``policy.pth`` carry the payload."""
    blob = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": blob}}
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps(data))
        z.writestr("policy.pth", pickle.dumps(_Payload(marker)))
        z.writestr("_stable_baselines3_version", "2.9.2")


def crafted_npz(path: Path, marker: Path, names: tuple[str, ...]) -> None:
    """An ``.npz`` whose arrays are object arrays holding the payload."""
    np.savez(path, **{n: np.array([_Payload(marker)], dtype=object) for n in names})


def plant(folder: Path, marker: Path) -> None:
    """A crafted zip over every SB3 zip and a crafted ``.pt`` beside every model state in ``folder``."""
    stems = [p.with_suffix("") for p in folder.rglob("*.safetensors") if has_state(p.with_suffix(""))]
    for stem in stems:
        crafted_zip(stem.with_suffix(".zip"), marker)
        stem.with_suffix(".pt").write_bytes(pickle.dumps(_Payload(marker)))


def test_the_crafted_files_are_live(tmp_path):
    """The loaders this toolkit avoids would run each payload: SB3's load, torch.load, np.load."""
    import torch
    from stable_baselines3 import PPO

    def ran(make, load) -> bool:
        marker, path = tmp_path / "ran", tmp_path / "crafted.npz"
        marker.unlink(missing_ok=True)
        make(path, marker)
        try:
            load(path)
        except Exception:  # noqa: BLE001 - the payload runs before the load fails
            pass
        return marker.exists()

    assert ran(crafted_zip, lambda p: PPO.load(p))
    assert ran(
        lambda p, m: p.write_bytes(pickle.dumps(_Payload(m))), lambda p: torch.load(p, weights_only=False)
    )
    assert ran(
        lambda p, m: crafted_npz(p, m, ("returns",)), lambda p: np.load(p, allow_pickle=True)["returns"]
    )


def test_no_command_runs_code_from_crafted_files(tiny_runs, tmp_path, capsys):
    marker = tmp_path / "ran"
    work = shutil.copytree(tiny_runs, tmp_path / "runs")
    mg, mmdp = work / "scenario1" / "mg" / "seed0", work / "scenario1" / "mmdp" / "seed0"
    plant(work, marker)

    # training resumes from its checkpoint (crafted zips and .pt files in it)
    argv = [
        "--scenario",
        "scenario1",
        "--setting",
        "mg",
        "--block",
        "quick",
        "-n",
        "1536",
        "-f",
        str(work),
        "--save-freq",
        "512",
        "--resume",
        *TINY_TRAIN,
    ]
    assert train_main(argv) == 0
    plant(work, marker)  # the resumed run wrote SB3's own zips again
    # the Nash gap's warm starts from the run's agent states and from the MMDP run's model state
    ng = [
        "--run",
        str(mg),
        "--mmdp",
        str(mmdp),
        "--kinds",
        "finetune",
        "mmdp",
        "--share",
        "0.25",  # of 1536 agent-steps over 2 agents: 192, one rollout of 4 x 32 and more
        "--episodes",
        "2",
        "--out",
        str(tmp_path / "ng"),
        "--workers",
        "1",
        "-params",
        "n_envs:4",
        "n_steps:32",
        "batch_size:64",
    ]
    assert nashgap_main(ng) == 0
    # the predictor's critic baseline from the MMDP run
    cfg = load_scenario("scenario1", setting="mmdp")
    states = BatchedWildfire(cfg, batch_size=2, seed=0).snapshot()
    assert np.isfinite(critic_values(mmdp, cfg, states)).all()
    # evaluations of both runs, then a crafted episodes.npz in one of them
    for run in (mg, mmdp):
        assert evaluate_main(["--policy", str(run), "--episodes", "2", "--workers", "1"]) == 0
    bad = mmdp / EVAL_DIR / EPISODES_FILE
    crafted_npz(bad, marker, ("returns", "burnt", "length", "terminated", "centers"))
    with pytest.raises(ValueError, match=EPISODES_FILE):
        load_evaluation(mmdp / EVAL_DIR)
    capsys.readouterr()
    assert (
        spoa_main(["--mg", str(mg / EVAL_DIR), "--mmdp", str(mmdp / EVAL_DIR), "--out", str(tmp_path / "s")])
        == 2
    )
    err = capsys.readouterr().err
    assert EPISODES_FILE in err and "Traceback" not in err
    assert not marker.exists()


def test_the_main_job_report_and_state_commands_run_no_crafted_code(tiny_job, tmp_path):
    """The same files planted in a finished main job: the job run again, the report, the explorer,
    mid-fire states, a timeline and the predictor with the MMDP run's critic."""
    from evaluation.predictor.command import main as predictor_main
    from evaluation.report.build import main as report_main
    from evaluation.report.explorer import main as explorer_main
    from evaluation.states.evaluate import main as states_main
    from evaluation.states.timeline import main as timeline_main
    from wildfire_spoa.cli import main as job_main

    from helpers import TINY_JOB

    marker = tmp_path / "ran"
    work = shutil.copytree(tiny_job, tmp_path / "runs")
    mg, mmdp = work / "scenario1" / "mg" / "seed0", work / "scenario1" / "mmdp" / "seed0"
    plant(work, marker)
    assert job_main(["run", "scenario1", *TINY_JOB, "--runs", str(work)]) == 0
    assert report_main(["--runs", str(work)]) == 0
    assert explorer_main(["--runs", str(work)]) == 0
    states = work / "scenario1" / "states"
    pair = ["--mg", str(mg), "--mmdp", str(mmdp)]
    assert (
        states_main([*pair, "--states", "12", "--episodes", "2", "--bootstrap", "20", "--out", str(states)])
        == 0
    )
    assert (
        timeline_main(
            [
                *pair,
                "--team",
                "mg",
                "--fire",
                "7",
                "7",
                "--every",
                "50",
                "--episodes",
                "2",
                "--bootstrap",
                "20",
                "--out",
                str(states / "timeline"),
            ]
        )
        == 0
    )
    fit = [
        "fit",
        "--states",
        str(states),
        "--initial-mg",
        str(mg / "eval"),
        "--initial-mmdp",
        str(mmdp / "eval"),
        "--critic",
        str(mmdp),
        "--epochs",
        "2",
        "--out",
        str(states / "predictor"),
    ]
    assert predictor_main(fit) == 0
    assert not marker.exists()
