"""The Ray backend: every training run, Monte Carlo unit, best-response run and the report is a Ray
task declaring its CPUs, on a cluster (``--address``) or a local Ray instance.

Files stay the one truth: tasks read and write ``--runs`` exactly as the local backend does, so
``--runs`` must be one filesystem that every node mounts at the same path (``check_shared``
probes each node before any work). A task whose worker or node dies is retried up to
``max_retries`` times; a training task reads its run folder again on each attempt, so a retry
resumes from the last checkpoint, and a unit writes its part file atomically, so a retried unit
writes the same bytes. Tasks run in the driver's working directory (when the node has it), so
relative paths name the same files as on the local backend.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import uuid
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import ray
from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

from evaluation.scheduling import Work

from ..console import say
from ..jobs import JobError, TrainJob
from .base import Backend, WorkFailed
from .child import VERBS, failure, log_path, start_training

# a local instance: a small object store (the objects are policies and small results), no dashboard
LOCAL_OBJECT_STORE_BYTES = 256 * 2**20
PROBE_TIMEOUT_S = 120
POLL_S = 1.0
CONNECT_TIMEOUT_S = 10


class WorkerLost(RuntimeError):
    """The task's child process was killed (its worker or node going away): retry the task."""


def check_reachable(address: str) -> None:
    """Fail fast (``JobError``) when ``host:port`` does not answer: Ray itself waits minutes."""
    host, sep, port = address.rpartition(":")
    if not sep or "://" in address or not port.isdigit():
        return  # auto, or a form Ray resolves itself
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as e:
        raise JobError(
            f"--address = {address!r}: no Ray cluster answers there ({e}); start one with "
            "`ray start --head --port PORT` and pass HOST:PORT, or leave --address out"
        ) from None


@contextlib.contextmanager
def in_dir(cwd: str | None):
    """Run in the driver's working directory when this node has it (then back)."""
    old = os.getcwd()
    if cwd and os.path.isdir(cwd):
        os.chdir(cwd)
    try:
        yield
    finally:
        os.chdir(old)


def run_work(cwd: str, threads: int, fn: Callable[..., Any], args: tuple) -> Any:
    """The body of every task: ``threads`` torch/BLAS threads, the driver's directory, ``fn(*args)``."""
    from agents.kernels.threads import limit_threads

    limit_threads(threads)
    with in_dir(cwd):
        return fn(*args)


def attempt_line(what: str) -> str:
    """The line a task writes at the start of each attempt: where it runs (node, host, worker pid)."""
    node = ray.get_runtime_context().get_node_id()
    return f"[ray] attempt on node {node[:12]} ({socket.gethostname()}), worker pid {os.getpid()}: {what}\n"


def train_task(job: TrainJob, threads: int) -> str:
    """One attempt of a training run: its state read again from the run folder (so a retry
    resumes from the last checkpoint, as a rerun does), then ``agents.train`` as a child process
    that dies with this worker. Returns the state it started from."""
    st = job.state()
    if st == "done":
        return st
    job.folder.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path(job), "a") as log:
        log.write(attempt_line(f"{VERBS.get(st, 'training')} {job.label}"))
        log.flush()
        rc = start_training(job, st, log, threads).wait()
    if rc < 0:
        raise WorkerLost(f"training {job.label}: agents.train was killed by signal {-rc}")
    if rc != 0:
        raise JobError(failure(job, rc))
    return st


def unit_task(cwd: str, threads: int, job: tuple, k: int, parts: str) -> int:
    """Monte Carlo unit ``k`` of ``job`` (handed over from the object store), written into
    ``parts`` (atomically) by this task, so a unit finished before the driver died is not run again."""
    from evaluation.montecarlo.store import job_unit, write_unit

    return run_work(cwd, threads, lambda: write_unit(Path(parts), k, job_unit(job, k)) or k, ())


def probe_task(folder: str, token: str) -> dict[str, Any]:
    """On one node: read the driver's token in ``folder`` and write this node's."""
    node = ray.get_runtime_context().get_node_id()
    f = Path(folder)
    out: dict[str, Any] = {"node": node, "host": socket.gethostname(), "saw": None, "error": None}
    try:
        out["saw"] = (f / "driver").read_text()
        (f / f"node-{node}").write_text(node)
    except OSError as e:
        out["error"] = f"{type(e).__name__}: {e}"
    return out


def node_view(node: dict[str, Any], folder: str) -> str:
    """The folder the probe on ``node`` is told to look in: the same path on every node (the
    point of the check; tests replace this to simulate a node that sees another filesystem)."""
    return folder


def _failure(name: str, e: BaseException, attempts: int) -> WorkFailed:
    """The message of a task that failed for good."""
    if isinstance(e, ray.exceptions.RayTaskError):
        cause = e.cause
        if isinstance(cause, WorkerLost):
            return WorkFailed(f"{name} failed after {attempts} attempts: {cause}")
        if isinstance(cause, JobError):
            return WorkFailed(str(cause))
        return WorkFailed(f"{name} failed: {type(cause).__name__}: {cause}")
    return WorkFailed(
        f"{name} failed after {attempts} attempts: its worker or node died ({type(e).__name__}: "
        f"{str(e).splitlines()[0] if str(e) else ''})"
    )


def completions(refs: dict, poll: Callable[[], None] | None, attempts: int) -> Iterator[tuple[Any, Any]]:
    """Yield ``(refs[ref], result)`` as tasks finish; ``poll()`` about once a second. The tasks
    still pending are cancelled (their workers killed) when the caller stops early."""
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=len(pending), timeout=POLL_S)
            if poll is not None:
                poll()
            for r in done:
                item = refs[r]
                try:
                    result = ray.get(r)
                except ray.exceptions.RayError as e:
                    name = item.name if isinstance(item, Work) else str(item)
                    raise _failure(name, e, attempts) from e
                yield item, result
    finally:
        for r in pending:
            ray.cancel(r, force=True)


@dataclass
class RayUnits:
    """``evaluation.montecarlo.store.UnitRunner`` on Ray: one task per unit (the policy put once into the
    object store); usable from inside a task too (the report's reference evaluation)."""

    cwd: str
    cpus: int = 1
    max_retries: int = 3

    def run_units(self, job: tuple, todo: list[int], parts: Path) -> Iterator[tuple[int, None]]:
        if not todo:
            return
        ref = ray.put(job)
        remote = ray.remote(unit_task).options(
            num_cpus=self.cpus, max_retries=self.max_retries, retry_exceptions=[WorkerLost]
        )
        refs = {
            remote.remote(self.cwd, self.cpus, ref, k, str(parts)): f"evaluation unit {k} of "
            f"{Path(parts).parent}"
            for k in todo
        }
        for _name, k in completions(refs, None, self.max_retries + 1):
            yield k, None


class RayBackend(Backend):
    """Ray tasks, on the cluster at ``address`` (``auto``, ``host:port``) or a local instance."""

    name = "ray"

    def __init__(self, address: str | None, max_retries: int = 3, task_cpus: int = 1) -> None:
        self.max_retries = int(max_retries)
        self.task_cpus = int(task_cpus)
        self.cwd = os.getcwd()
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report over the network
        if address:
            check_reachable(address)
        try:
            if address:
                ray.init(address=address, log_to_driver=True)
            else:
                ray.init(
                    num_cpus=len(os.sched_getaffinity(0)),
                    include_dashboard=False,
                    object_store_memory=LOCAL_OBJECT_STORE_BYTES,
                    _node_ip_address="127.0.0.1",
                    log_to_driver=True,
                )
        except (ConnectionError, RuntimeError, ValueError) as e:
            where = f"--address = {address!r}" if address else "a local Ray instance"
            raise JobError(
                f"{where}: cannot start or join Ray ({type(e).__name__}: {e}); start a cluster with "
                "`ray start --head` and pass its address (host:port), or leave --address out"
            ) from None
        cpus = ray.cluster_resources().get("CPU", 0)
        if cpus < self.task_cpus:
            ray.shutdown()
            raise JobError(f"--task-cpus = {self.task_cpus} is more than the cluster's {cpus:g} CPUs")
        self._remote = ray.remote(run_work)

    @property
    def cpus(self) -> float:
        """The cluster's CPUs."""
        return float(ray.cluster_resources().get("CPU", 0))

    def check_shared(self, folder: Path) -> None:
        """A probe task on each alive node writes and reads a token under ``folder``; refuse
        before any work when a node cannot see what the driver wrote (or the driver what it wrote)."""
        probe = Path(folder) / f".ray-probe-{uuid.uuid4().hex[:12]}"
        token = uuid.uuid4().hex
        probe.mkdir(parents=True)
        try:
            (probe / "driver").write_text(token)
            nodes = [n for n in ray.nodes() if n.get("Alive")]
            remote = ray.remote(run_work)
            refs = [
                remote.options(
                    num_cpus=0,
                    max_retries=0,
                    scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False),
                ).remote(self.cwd, 1, probe_task, (node_view(n, str(probe)), token))
                for n in nodes
            ]
            try:
                results = ray.get(refs, timeout=PROBE_TIMEOUT_S)
            except (ray.exceptions.RayError, TimeoutError) as e:
                raise JobError(
                    f"--runs = {str(folder)!r}: the probe of the shared filesystem failed on a node "
                    f"({type(e).__name__}: {e})"
                ) from None
            for n, r in zip(nodes, results, strict=True):
                node = n["NodeID"]
                mine = probe / f"node-{node}"
                why = None
                if r["error"] or r["saw"] != token:
                    why = f"it cannot read the driver's token there ({r['error'] or 'another file is there'})"
                elif not mine.exists() or mine.read_text() != node:
                    why = "the driver cannot read the token it wrote there"
                if why:
                    raise JobError(
                        f"--runs = {str(folder)!r} is not shared with every node: node {node[:12]} "
                        f"({n.get('NodeManagerAddress')}, host {r['host']}): {why}. Put --runs on a filesystem "
                        "that every node mounts at the same path (NFS or a cluster filesystem) and start the "
                        "job from a folder that every node sees at the same path"
                    )
        finally:
            shutil.rmtree(probe, ignore_errors=True)

    def map(
        self, works: Iterable[Work], poll: Callable[[], None] | None = None
    ) -> Iterator[tuple[Work, Any]]:
        refs = {}
        for w in works:
            opts = {"num_cpus": w.cpus, "max_retries": self.max_retries, "retry_exceptions": [WorkerLost]}
            refs[self._remote.options(**opts).remote(self.cwd, w.threads, w.fn, w.args)] = w
        yield from completions(refs, poll, self.max_retries + 1)

    def train(self, todo: list[tuple[TrainJob, str]], poll: Callable[[], None]) -> Iterator[TrainJob]:

        works = []
        for j, st in todo:
            if st == "force":  # what agents.train --force does, once here, so that a retry resumes
                shutil.rmtree(j.folder, ignore_errors=True)
            say(f"{VERBS.get(st, 'training')} {j.label} -> {j.folder} (log: {log_path(j)}; a Ray task)")
            works.append(
                Work(
                    f"training {j.label}",
                    train_task,
                    (j, self.task_cpus),
                    cpus=self.task_cpus,
                    meta={"job": j},
                )
            )
        for w, _ in self.map(works, poll):
            yield w.meta["job"]

    def unit_runner(self, workers: int) -> RayUnits:
        return RayUnits(self.cwd, self.task_cpus, self.max_retries)

    def close(self) -> None:
        ray.shutdown()
