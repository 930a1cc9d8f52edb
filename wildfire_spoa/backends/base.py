"""``Backend``: the interface the main job's phases use (``local.LocalBackend``,
``ray_backend.RayBackend``); an ``evaluation.scheduling.Scheduler`` that also trains."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from evaluation.scheduling import Work

from ..jobs import JobError, TrainJob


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
