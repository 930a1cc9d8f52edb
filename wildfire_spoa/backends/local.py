"""The local backend (the default): training runs as child processes on this machine's cores,
``parallel`` at a time; Monte Carlo units in forked processes; pieces of work (``map``) ``parallel``
at a time in spawned processes; the report in this process."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from evaluation.scheduling import Work

from ..console import say
from ..jobs import JobError, TrainJob
from .base import Backend
from .child import VERBS, failure, log_path, start_training


def _limited(threads: int, fn: Callable[..., Any], args: tuple) -> Any:
    """``fn(*args)`` with ``threads`` torch/BLAS threads (a spawned process starts with all cores)."""
    from agents.kernels.threads import limit_threads

    limit_threads(threads)
    return fn(*args)


class LocalBackend(Backend):
    """Child processes of this machine, no cluster."""

    name = "local"

    def __init__(self, parallel: int = 1) -> None:
        self.parallel = int(parallel)

    def train(self, todo: list[tuple[TrainJob, str]], poll: Callable[[], None]) -> Iterator[TrainJob]:
        running: dict[int, tuple[TrainJob, subprocess.Popen, object]] = {}
        queue = list(enumerate(todo))
        try:
            while queue or running:
                while queue and len(running) < self.parallel:
                    k, (j, st) = queue.pop(0)
                    j.folder.parent.mkdir(parents=True, exist_ok=True)
                    log = open(log_path(j), "a")  # noqa: SIM115
                    say(f"{VERBS.get(st, 'training')} {j.label} -> {j.folder} (log: {log.name})")
                    running[k] = (j, start_training(j, st, log), log)
                time.sleep(1.0)
                poll()
                for k, (j, proc, log) in list(running.items()):
                    rc = proc.poll()
                    if rc is None:
                        continue
                    log.close()
                    del running[k]
                    if rc != 0:
                        raise JobError(failure(j, rc))
                    yield j
        finally:
            for _j, proc, log in running.values():
                proc.terminate()
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                log.close()

    def map(
        self, works: Iterable[Work], poll: Callable[[], None] | None = None
    ) -> Iterator[tuple[Work, Any]]:
        """With ``parallel`` 1, one after another in this process; else ``parallel`` at a time in
        spawned processes (fresh interpreters: no forked thread pools), in the order given.
        Errors are raised as they are."""
        works = list(works)
        if self.parallel == 1 or len(works) < 2:
            for w in works:
                yield w, w.fn(*w.args)
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(min(self.parallel, len(works)), mp_context=ctx) as pool:
            futures = [pool.submit(_limited, w.threads, w.fn, w.args) for w in works]
            for w, f in zip(works, futures, strict=True):
                yield w, f.result()

    def unit_runner(self, workers: int) -> int:
        return int(workers)
