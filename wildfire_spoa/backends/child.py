"""A training run as a child process of ``agents.train``, the same on every backend: its command,
environment and log, and no orphan left when whoever started it dies."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import IO

from ..jobs import TrainJob

VERBS = {"resume": "resuming", "restart": "restarting", "force": "training again"}


def die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Linux: the child gets SIGTERM if its parent dies (even by SIGKILL), so no orphan keeps
    writing into a run folder that a rerun resumes."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def child_env(threads: int = 1) -> dict[str, str]:
    """The child's environment: ``threads`` OpenMP/BLAS threads, unbuffered output."""
    t = str(int(threads))
    return {
        **os.environ,
        "OMP_NUM_THREADS": t,
        "MKL_NUM_THREADS": t,
        "OPENBLAS_NUM_THREADS": t,
        "PYTHONUNBUFFERED": "1",
    }


def log_path(job: TrainJob) -> Path:
    """The run's training log, beside its folder."""
    return job.folder.parent / f"train-{job.folder.name}.log"


def start_training(
    job: TrainJob, state: str, log: IO, threads: int = 1, cwd: str | None = None
) -> subprocess.Popen:
    """``python -m agents.train`` for ``job`` in ``state``, writing into ``log``."""
    cmd = [sys.executable, "-m", "agents.train", *job.command(state)]
    if threads != 1:
        cmd += ["--threads", str(threads)]
    return subprocess.Popen(
        cmd, stdout=log, stderr=subprocess.STDOUT, env=child_env(threads), cwd=cwd, preexec_fn=die_with_parent
    )


def failure(job: TrainJob, rc: int) -> str:
    """The message of a failed run: its exit status and its log's last lines."""
    tail = log_path(job).read_text(errors="replace").splitlines()[-15:]
    return f"training {job.label} failed (exit {rc}); last lines of {log_path(job)}:\n" + "\n".join(tail)
