"""Shared test set-up.

Helpers that several test modules use (observation samples, tolerances, tiny policies, fake run
folders, short training runs) live in ``tests/helpers.py`` as plain functions and constants; a
test imports them with ``from helpers import ...``. No test module imports from another test
module. This file puts ``tests/`` on ``sys.path`` so that import works whatever pytest's
``--import-mode`` (the default ``prepend`` mode would add it anyway; ``importlib`` would not).

The expensive fixtures are built once per test run (session scope): ``tiny_runs`` (scenario1's
MG and MMDP runs, trained briefly) and ``tiny_job`` (a finished tiny main job). Tests read them;
a test that changes one works on a copy (``shutil.copytree`` into its ``tmp_path``).
"""

from __future__ import annotations

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


import pytest  # noqa: E402

from helpers import TINY_JOB, TINY_TRAIN  # noqa: E402


@pytest.fixture(scope="session")
def tiny_runs(tmp_path_factory) -> Path:
    """A runs folder with scenario1's MG and MMDP runs of 1024 agent-steps (the tiny preset's
    learners, a checkpoint every 512), trained once per test run."""
    from agents.train import main as train_main

    runs = tmp_path_factory.mktemp("tiny_runs") / "runs"
    for setting in ("mg", "mmdp"):
        argv = [
            "--scenario",
            "scenario1",
            "--setting",
            setting,
            "--block",
            "quick",
            "-n",
            "1024",
            "-f",
            str(runs),
            "--save-freq",
            "512",
            *TINY_TRAIN,
        ]
        assert train_main(argv) == 0
    return runs


@pytest.fixture(scope="session")
def tiny_job(tmp_path_factory) -> Path:
    """A runs folder holding one finished tiny main job over scenario1 (both runs trained,
    evaluated, their Nash gap measured, the report written), run once per test run."""
    from wildfire_spoa.cli import main as job_main

    runs = tmp_path_factory.mktemp("tiny_job") / "runs"
    assert job_main(["run", "scenario1", *TINY_JOB, "--runs", str(runs)]) == 0
    return runs
