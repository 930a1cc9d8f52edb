"""How an evaluation's pieces of work run: a small protocol, ``Scheduler``, with a serial default.

The Nash gap hands a scheduler its best responses as ``Work`` and gets the results back; Monte
Carlo units go through ``unit_runner`` into ``evaluation.montecarlo.store.run_evaluation``. ``Serial`` runs everything
here, one piece after another; the main job's backends (this machine's cores, a Ray cluster)
implement the same two methods, so the library never imports the job that runs it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol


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


class Scheduler(Protocol):
    """Where pieces of work and Monte Carlo units run."""

    def map(
        self, works: Iterable[Work], poll: Callable[[], None] | None = None
    ) -> Iterator[tuple[Work, Any]]:
        """Run ``works``; yield ``(work, result)`` as each finishes."""
        ...

    def unit_runner(self, workers: int) -> Any:
        """What ``store.run_evaluation(workers=...)`` gets: a process count, or a ``UnitRunner``."""
        ...


class Serial:
    """Every piece of work in this process, in order; Monte Carlo units in ``workers`` forked
    processes (``run_evaluation``'s own)."""

    def map(
        self, works: Iterable[Work], poll: Callable[[], None] | None = None
    ) -> Iterator[tuple[Work, Any]]:
        for w in works:
            yield w, w.fn(*w.args)

    def unit_runner(self, workers: int) -> int:
        return int(workers)
