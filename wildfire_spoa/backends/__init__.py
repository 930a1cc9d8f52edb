"""Where the main job's work runs: this machine's cores (``local``, the default) or a Ray cluster (``ray``).

The phases hand a backend named pieces of work (``Work``: a training run, a best-response run,
the report) and get their completions back; Monte Carlo evaluation units go through
``unit_runner`` into ``evaluation.store.run_evaluation``. Every backend writes the same files
under ``--runs``, which stay the one truth: a killed job resumes from them whichever backend
ran it.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..jobs import JobError, TrainJob

BACKENDS = ("local", "ray")
RAY_EXTRA = 'pip install -e ".[ray]"'


@dataclass
class Work:
    """A named piece of work: ``fn(*args)`` (a module-level function, so it can travel to another
    machine), needing ``cpus`` CPUs and run with ``threads`` torch/BLAS threads."""

    name: str
    fn: Callable[..., Any]
    args: tuple = ()
    cpus: int = 1
    threads: int = 1
    meta: dict[str, Any] = field(default_factory=dict)


class WorkFailed(JobError):
    """A piece of work failed for good (after its retries); the message names it."""


class Backend:
    """The interface the phases use; ``local.LocalBackend`` and ``ray_backend.RayBackend`` implement it."""

    name = "base"

    def check_shared(self, folder: Path) -> None:
        """Refuse (``JobError``) when a machine that may run work cannot see ``folder``."""

    def train(self, todo: list[tuple[TrainJob, str]], poll: Callable[[], None]) -> Iterator[TrainJob]:
        """Run the training jobs ``(job, state)``; yield each as it finishes; ``poll()`` about
        once a second (progress bars). ``JobError`` names a run that failed."""
        raise NotImplementedError

    def map(
        self, works: Iterable[Work], poll: Callable[[], None] | None = None
    ) -> Iterator[tuple[Work, Any]]:
        """Run ``works``; yield ``(work, result)`` as each finishes. ``WorkFailed`` names a failure."""
        raise NotImplementedError

    def call(self, work: Work) -> Any:
        """Run one piece of work and return its result."""
        return next(iter(self.map([work])))[1]

    def unit_runner(self, workers: int):
        """What ``run_evaluation(workers=...)`` gets: a process count, or a ``UnitRunner``."""
        raise NotImplementedError

    def close(self) -> None:
        """Release what the backend holds (a Ray connection)."""


def add_backend_args(ap: argparse.ArgumentParser, cluster_help: str = "") -> None:
    """``--backend``, ``--address``, ``--max-retries`` and ``--task-cpus``."""
    ap.add_argument("--backend", choices=BACKENDS, default="local",
                    help="local: child processes on this machine's cores; ray: Ray tasks on a cluster (needs "
                         f"{RAY_EXTRA})" + cluster_help)  # fmt: skip
    ap.add_argument("--address", default=None,
                    help="with --backend ray: the cluster to join (auto, host:port; none: $RAY_ADDRESS, else a local "
                         "Ray instance on this machine's cores)")  # fmt: skip
    ap.add_argument("--max-retries", type=int, default=3,
                    help="with --backend ray: retries of a task whose worker or node died (it resumes from its last "
                         "checkpoint)")  # fmt: skip
    ap.add_argument("--task-cpus", type=int, default=1,
                    help="with --backend ray: CPUs declared by each task, and threads of each")  # fmt: skip


def check_backend_args(args: argparse.Namespace) -> None:
    """The backend flags, before any work (``JobError`` names the flag)."""
    if args.backend != "ray":
        for flag, v, default in (("--address", args.address, None), ("--max-retries", args.max_retries, 3),
                                 ("--task-cpus", args.task_cpus, 1)):  # fmt: skip
            if v != default:
                raise JobError(f"{flag} = {v} is only for --backend ray (this is --backend {args.backend})")
        return
    if args.max_retries < 0:
        raise JobError(f"--max-retries = {args.max_retries} is invalid: an integer >= 0")
    if args.task_cpus < 1:
        raise JobError(f"--task-cpus = {args.task_cpus} is invalid: an integer >= 1")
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
