"""Where the main job's work runs: this machine's cores (``local``, the default) or a Ray cluster (``ray``).

The phases hand a backend named pieces of work (``evaluation.scheduling.Work``: a training run,
a best-response run, the report) and get their completions back; Monte Carlo evaluation units go
through ``unit_runner`` into ``evaluation.montecarlo.store.run_evaluation``. A backend is an
``evaluation.scheduling.Scheduler`` (``base.Backend``) that also trains. Every backend writes the same files
under ``--runs``, which stay the one truth: a killed job resumes from them whichever backend
ran it.
"""

from __future__ import annotations

import argparse
import os

from wildfire.checks import check_int

from ..jobs import JobError
from .base import Backend

BACKENDS = ("local", "ray")
RAY_EXTRA = 'pip install -e ".[ray]"'


def add_backend_args(ap: argparse.ArgumentParser, cluster_help: str = "") -> None:
    """``--backend``, ``--address``, ``--max-retries`` and ``--task-cpus``."""
    ap.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: child processes on this machine's cores; ray: Ray tasks on a cluster (needs "
        f"{RAY_EXTRA})" + cluster_help,
    )
    ap.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster to join (auto, host:port; none: $RAY_ADDRESS, else a local "
        "Ray instance on this machine's cores)",
    )
    ap.add_argument(
        "--max-retries",
        type=int,
        default=3,
        help="with --backend ray: retries of a task whose worker or node died (it resumes from its last "
        "checkpoint)",
    )
    ap.add_argument(
        "--task-cpus",
        type=int,
        default=1,
        help="with --backend ray: CPUs declared by each task, and threads of each",
    )


def check_backend_args(args: argparse.Namespace) -> None:
    """The backend flags, before any work (``JobError`` names the flag)."""
    if args.backend != "ray":
        for flag, v, default in (
            ("--address", args.address, None),
            ("--max-retries", args.max_retries, 3),
            ("--task-cpus", args.task_cpus, 1),
        ):
            if v != default:
                raise JobError(f"{flag} = {v} is only for --backend ray (this is --backend {args.backend})")
        return
    check_int("--max-retries", args.max_retries, 0, error=JobError)
    check_int("--task-cpus", args.task_cpus, 1, error=JobError)
    if args.address is not None and not args.address.strip():
        raise JobError("--address = '' is invalid: auto, or host:port of the cluster's head")
    try:
        import ray  # noqa: F401
    except ImportError:
        raise JobError(f"--backend ray needs Ray: {RAY_EXTRA}") from None


def make_backend(args: argparse.Namespace, parallel: int = 1) -> Backend:
    """The backend the flags ask for, connected (Ray); ``parallel``: training runs side by side
    on the local backend. ``JobError`` when a cluster cannot be reached."""
    if args.backend == "local":
        from .local import LocalBackend

        return LocalBackend(parallel)
    from .ray_backend import RayBackend

    address = args.address or os.environ.get("RAY_ADDRESS") or None
    return RayBackend(address, max_retries=args.max_retries, task_cpus=args.task_cpus)
