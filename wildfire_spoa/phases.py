"""The main job's long phases: training runs side by side as child processes (with progress bars,
and no orphan left when the job dies), then the Monte Carlo evaluation of each trained run."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from .jobs import EvalJob, JobError, TrainJob


def say(msg: str) -> None:
    """A line of the main job's log."""
    print(f"[wildfire-spoa] {msg}", flush=True)


# ---- training, side by side ---------------------------------------------------------------
def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Linux: the child gets SIGTERM if the main job dies (even by SIGKILL), so no orphan keeps
    writing into a run folder that a rerun resumes."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def run_training(jobs: list[TrainJob], parallel: int, force: bool, progress: bool) -> None:
    """Run the training jobs that are not done, ``parallel`` at a time, with progress bars."""
    from tqdm import tqdm

    todo = []
    for j in jobs:
        st = "force" if force else j.state()
        if st == "done":
            say(f"training {j.label}: done, skipped ({j.folder})")
        else:
            todo.append((j, st))
    if not todo:
        return
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    bars: dict[int, tqdm] = {}
    running: dict[int, tuple[TrainJob, subprocess.Popen, object]] = {}
    queue = list(enumerate(todo))
    last_log = time.time()
    try:
        while queue or running:
            while queue and len(running) < parallel:
                k, (j, st) = queue.pop(0)
                j.folder.parent.mkdir(parents=True, exist_ok=True)
                log = open(j.folder.parent / f"train-{j.folder.name}.log", "a")  # noqa: SIM115
                verb = {"resume": "resuming", "restart": "restarting", "force": "training again"}.get(
                    st, "training"
                )
                say(f"{verb} {j.label} -> {j.folder} (log: {log.name})")
                proc = subprocess.Popen(
                    [sys.executable, "-m", "agents.train", *j.command(st)],
                    stdout=log, stderr=subprocess.STDOUT, env=env, preexec_fn=_die_with_parent,
                )  # fmt: skip
                running[k] = (j, proc, log)
                if progress:
                    bars[k] = tqdm(total=j.timesteps, desc=f"train {j.label}", unit="step", unit_scale=True,
                                   position=len(bars), leave=True, dynamic_ncols=True)  # fmt: skip
            time.sleep(1.0)
            for k, (j, proc, log) in list(running.items()):
                done, total = j.progress()
                if k in bars:
                    bars[k].total = total
                    bars[k].n = min(done, total)
                    bars[k].refresh()
                rc = proc.poll()
                if rc is None:
                    continue
                log.close()
                del running[k]
                if rc != 0:
                    tail = Path(log.name).read_text(errors="replace").splitlines()[-15:]
                    raise JobError(
                        f"training {j.label} failed (exit {rc}); last lines of {log.name}:\n"
                        + "\n".join(tail)
                    )
                say(f"training {j.label}: finished")
            if not progress and time.time() - last_log > 60:
                last_log = time.time()
                for j, _, _ in running.values():
                    d, t = j.progress()
                    say(f"  {j.label}: {d}/{t} agent-steps")
    finally:
        for _j, proc, log in running.values():
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
            log.close()
        for b in bars.values():
            b.close()


def run_evaluations(jobs: list[EvalJob], workers: int, progress: bool) -> None:
    """Monte Carlo evaluation of every trained run (resumes a partial one)."""
    from tqdm import tqdm

    from evaluation.policies import build_policy, check_policy_spec
    from evaluation.store import run_evaluation

    for e in jobs:
        if e.state() == "done":
            say(f"evaluation {e.train.label}: done, skipped ({e.folder})")
            continue
        spec = str(e.train.folder)
        cfg, info = check_policy_spec(spec, None, e.train.scenario)
        say(
            f"evaluating {e.train.label}: {e.episodes} episodes x {len(cfg.initial_fire_centers())} fires -> {e.folder}"
        )
        bar = tqdm(desc=f"eval {e.train.label}", unit="unit", disable=not progress, dynamic_ncols=True)

        def tick(i: int, n: int, bar=bar) -> None:
            bar.total = n
            bar.n = i
            bar.refresh()

        try:
            run_evaluation(build_policy(spec, cfg), cfg, e.folder, e.episodes, seed=e.seed, policy_info=info,
                           progress=tick, workers=workers)  # fmt: skip
        finally:
            bar.close()
