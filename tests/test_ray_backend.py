"""The main job on Ray (``--backend ray``): the same files as the local backend byte for byte, on a
local instance and on a two-node cluster; retries of a killed worker; a killed driver resumed; a
node that cannot see --runs refused before any work; retries bounded and named.

Training is deterministic for a seed, and so is a resume from a given checkpoint, but a resumed
run differs from an unbroken one (the games in flight are not checkpointed). So after a kill the
expected weights are the local backend's resume from the same checkpoint: the local reference's
run folder cut back to that checkpoint and resumed with ``agents.train`` (``TrainJob.command``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from agents.run_folder import (  # noqa: E402
    CHECKPOINTS,
    EVAL_DIR,
    POLICY_META,
    POLICY_WEIGHTS,
    PROGRESS,
    SUMMARY,
    TENSORBOARD,
    last_checkpoint,
)
from evaluation.report.figure_names import REPORT_DIR  # noqa: E402
from wildfire_spoa.backends.child import child_env  # noqa: E402
from wildfire_spoa.jobs import TrainJob  # noqa: E402
from wildfire_spoa.settings import load_presets, setting_blocks  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STEPS, SAVE = 3072, 1024  # three checkpoints per run: room to kill between the first and the end
JOB = [
    "run",
    "scenario1",
    "--preset",
    "tiny",
    "--no-progress",
    "--timesteps",
    str(STEPS),
    "--save-freq",
    str(SAVE),
    "--runs",
    "runs",
]
SETTINGS = ("mmdp", "mg")
DETERMINISTIC = (".csv", ".md", ".tex", ".npz", ".safetensors")
KILLED = ["--behaviour-episodes", "0"]  # the jobs killed on the way: their report is not compared
RESUMING = re.compile(r"resuming \S+ from (step_\d+)")


def env() -> dict[str, str]:
    """The jobs' environment: this checkout importable (also by Ray workers), one thread, no usage report."""
    path = os.pathsep.join([str(ROOT), str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")])
    return {**child_env(1), "PYTHONPATH": path, "RAY_USAGE_STATS_ENABLED": "0", "MPLBACKEND": "Agg"}


def job(cwd: Path, *extra: str, timeout: float = 420) -> subprocess.CompletedProcess:
    """``wildfire-spoa run`` of the test job in ``cwd`` (``--runs runs``: the same relative paths
    in every folder, so files naming runs compare byte for byte)."""
    cwd.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "wildfire_spoa", *JOB, *extra]
    return subprocess.run(cmd, cwd=cwd, env=env(), capture_output=True, text=True, timeout=timeout)


def start_job(cwd: Path, *extra: str) -> subprocess.Popen:
    cwd.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "wildfire_spoa", *JOB, *extra]
    return subprocess.Popen(cmd, cwd=cwd, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def run_folder(cwd: Path, setting: str) -> Path:
    return cwd / "runs" / "scenario1" / setting / "seed0"


def assert_same_files(a: Path, b: Path, skip_settings: tuple[str, ...] = ()) -> int:
    """Every deterministic result file under ``a/runs`` is in ``b/runs`` with the same bytes (those
    of the runs of ``skip_settings`` and their evaluations aside); returns how many were compared."""
    files = sorted(p.relative_to(a) for p in (a / "runs").rglob("*") if p.suffix in DETERMINISTIC)
    skip = tuple(str(Path("runs") / "scenario1" / s) + os.sep for s in skip_settings)
    if "mmdp" in skip_settings:  # the MG run's Nash gap has candidates that start from the MMDP run
        skip += (str(Path("runs") / "scenario1" / "mg" / "seed0" / "nashgap") + os.sep,)
    report = [f for f in files if str(f).startswith(str(Path("runs") / REPORT_DIR))]
    assert len(report) >= 5, report  # the report is there to compare (tables, spoa, optimality)
    n = 0
    for f in files:
        if skip and (str(f).startswith(skip) or str(f).startswith(str(Path("runs") / REPORT_DIR))):
            continue
        assert (b / f).exists(), f
        # a few report files name the runs by absolute path (behaviour.csv): the folder itself aside
        got = (b / f).read_bytes().replace(str(b.resolve()).encode(), b"<cwd>")
        assert (a / f).read_bytes().replace(str(a.resolve()).encode(), b"<cwd>") == got, f"{f} differs"
        n += 1
    return n


def local_resume(ref: Path, tmp: Path, setting: str, checkpoint: str) -> bytes:
    """The policy the local backend trains from ``ref``'s run cut back to ``checkpoint``."""
    src = run_folder(ref, setting)
    dst = run_folder(tmp, setting)
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(EVAL_DIR, TENSORBOARD))
    for ck in (dst / CHECKPOINTS).iterdir():
        if ck.name > checkpoint:
            shutil.rmtree(ck)
    models = [f"{m}{ext}" for m in ("model", "agent0", "agent1") for ext in (".safetensors", ".json", ".zip")]
    for f in (SUMMARY, PROGRESS, POLICY_META, POLICY_WEIGHTS, *models):
        (dst / f).unlink(missing_ok=True)
    tiny = load_presets()["tiny"]
    block = setting_blocks(tiny["block"])[setting]
    tj = TrainJob("scenario1", setting, 0, Path("runs"), STEPS, block, SAVE, list(tiny["train_args"]))
    res = subprocess.run(
        [sys.executable, "-m", "agents.train", *tj.command("resume")],
        cwd=tmp,
        env=env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    return (dst / POLICY_WEIGHTS).read_bytes()


def resumed_from(cwd: Path, setting: str) -> list[str]:
    """The checkpoints the run's attempts resumed from (agents.train's lines in its log)."""
    return RESUMING.findall((run_folder(cwd, setting).parent / "train-seed0.log").read_text())


def wait_for(cond, timeout: float, what: str) -> None:
    deadline = time.time() + timeout
    while not cond():
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.2)


def trainers_of(cwd: Path) -> list[int]:
    """Pids of agents.train processes started in ``cwd`` (Linux /proc)."""
    pids = []
    for p in Path("/proc").iterdir():
        try:
            if p.name.isdigit() and b"agents.train" in (p / "cmdline").read_bytes():
                if Path(os.readlink(p / "cwd")) == cwd.resolve():
                    pids.append(int(p.name))
        except OSError:
            continue
    return pids


@pytest.fixture(scope="module")
def local_ref(tmp_path_factory) -> Path:
    """The test job on the local backend."""
    cwd = tmp_path_factory.mktemp("local")
    res = job(cwd)
    assert res.returncode == 0, res.stderr[-3000:]
    return cwd


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """Two Ray nodes of one CPU each on this machine (two ``ray start`` processes, loopback); both
    run with ``--block`` so that stopping them (by their pid) takes their daemons down, and no
    other Ray on the machine is touched."""
    tmp = tmp_path_factory.mktemp("ray")
    # Ray's sockets live under its temp dir, and an AF_UNIX path has at most 107 bytes: pytest's
    # per-worker tmp paths are too deep, so the sessions go to a short folder of their own
    sessions = Path(tempfile.mkdtemp(prefix="wf-ray-"))
    port = free_port()
    common = [
        "--num-cpus",
        "1",
        "--node-ip-address",
        "127.0.0.1",
        "--object-store-memory",
        str(100 * 2**20),
        "--disable-usage-stats",
        "--block",
    ]
    ray_bin = [sys.executable, "-c", "import sys; from ray.scripts.scripts import main; sys.exit(main())"]
    procs = [
        subprocess.Popen(
            [
                *ray_bin,
                "start",
                "--head",
                "--port",
                str(port),
                "--include-dashboard=false",
                "--temp-dir",
                str(sessions),
                *common,
            ],
            env=env(),
            stdout=open(tmp / "head.log", "w"),
            stderr=subprocess.STDOUT,
        )
    ]
    address = f"127.0.0.1:{port}"
    try:
        wait_for(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, 60, "the head node")
        procs.append(
            subprocess.Popen(
                [*ray_bin, "start", "--address", address, *common],
                env=env(),
                stdout=open(tmp / "node.log", "w"),
                stderr=subprocess.STDOUT,
            )
        )
        probe = (
            f"import ray, time; ray.init(address={address!r})\n"
            "while sum(n['Alive'] for n in ray.nodes()) < 2: time.sleep(0.2)"
        )
        subprocess.run([sys.executable, "-c", probe], env=env(), timeout=90, check=True, capture_output=True)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        shutil.rmtree(sessions, ignore_errors=True)


@pytest.mark.slow  # two tiny jobs (local, then a local Ray instance)
def test_local_ray_instance_writes_the_local_backends_files(local_ref, tmp_path):
    res = job(tmp_path, "--backend", "ray")
    assert res.returncode == 0, res.stderr[-3000:]
    assert "a Ray task" in res.stdout and "ePoA" in res.stdout  # the driver's summary, as the local one
    n = assert_same_files(local_ref, tmp_path)
    assert n >= 12  # policies, values, episodes and the report's tables
    for setting in SETTINGS:
        assert (
            "[ray] attempt on node" in (run_folder(tmp_path, setting).parent / "train-seed0.log").read_text()
        )


@pytest.mark.slow  # a tiny job on the two-node cluster, one worker killed, one training resumed
def test_two_node_cluster_retries_a_killed_worker_from_its_checkpoint(local_ref, cluster, tmp_path):
    proc = start_job(tmp_path, "--backend", "ray", "--address", cluster, *KILLED)
    mmdp = run_folder(tmp_path, "mmdp")
    log = mmdp.parent / "train-seed0.log"
    try:
        wait_for(lambda: last_checkpoint(mmdp) is not None, 240, "the first checkpoint")
        pid = int(re.findall(r"worker pid (\d+)", log.read_text())[-1])
        os.kill(pid, signal.SIGKILL)  # the Ray worker running the task; its agents.train dies with it
        assert proc.wait(timeout=420) == 0
    finally:
        proc.kill()
    text = log.read_text()
    assert text.count("[ray] attempt on node") == 2, text[-3000:]
    assert "resuming scenario1 mmdp seed0" in text.split("[ray] attempt on node")[-1]
    (ck,) = resumed_from(tmp_path, "mmdp")
    assert (mmdp / POLICY_WEIGHTS).read_bytes() == local_resume(local_ref, tmp_path / "ref", "mmdp", ck)
    assert_same_files(local_ref, tmp_path, skip_settings=("mmdp",))  # the MG run untouched, the same bytes


@pytest.mark.slow  # a tiny job on the cluster, its driver killed, run again
def test_driver_killed_then_rerun_resumes(local_ref, cluster, tmp_path):
    proc = start_job(tmp_path, "--backend", "ray", "--address", cluster, *KILLED)
    wait_for(
        lambda: any(
            last_checkpoint(run_folder(tmp_path, s)) for s in SETTINGS if run_folder(tmp_path, s).exists()
        ),
        240,
        "a first checkpoint",
    )
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    wait_for(lambda: not trainers_of(tmp_path), 60, "the trainers to die with the driver's job")
    res = job(tmp_path, "--backend", "ray", "--address", cluster, *KILLED)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "resuming scenario1" in res.stdout
    for setting in SETTINGS:
        hops = resumed_from(tmp_path, setting)
        assert len(hops) <= 1, hops
        got = (run_folder(tmp_path, setting) / POLICY_WEIGHTS).read_bytes()
        want = (
            local_resume(local_ref, tmp_path / f"ref-{setting}", setting, hops[0])
            if hops
            else (run_folder(local_ref, setting) / POLICY_WEIGHTS).read_bytes()
        )
        assert got == want, setting
    assert json.loads((run_folder(tmp_path, "mmdp") / SUMMARY).read_text())["agent_steps"] >= STEPS


@pytest.mark.slow  # a two-node Ray cluster (about a minute to start)
def test_a_node_that_cannot_see_runs_is_refused_before_any_work(cluster, tmp_path, monkeypatch, capsys):
    """One node's probe is told another folder (as if it mounted another filesystem at that path):
    it cannot read the driver's token there, so the job stops before training anything."""
    from wildfire_spoa.backends import ray_backend
    from wildfire_spoa.cli import main

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    def node_view(node: dict, folder: str) -> str:
        return folder if "node:__internal_head__" in node["Resources"] else str(elsewhere / Path(folder).name)

    monkeypatch.setattr(ray_backend, "node_view", node_view)
    runs = tmp_path / "runs"
    argv = [a if a != "runs" else str(runs) for a in JOB]
    assert main([*argv, "--backend", "ray", "--address", cluster]) == 2
    err = capsys.readouterr().err
    assert "is not shared with every node" in err and "cannot read the driver's token" in err, err
    assert not (runs / "scenario1").exists()
    assert not list(runs.glob(".ray-probe-*"))  # the probe cleans up after itself


def die_once(marker: str) -> int:
    """A task that kills its own worker on its first attempt and succeeds on the next."""
    if not os.path.exists(marker):
        Path(marker).write_text("died")
        os.kill(os.getpid(), signal.SIGKILL)
    return 42


def always_die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.slow  # a two-node Ray cluster (about a minute to start)
def test_a_dead_worker_is_retried_a_bounded_number_of_times_then_named(cluster, tmp_path):
    from evaluation.scheduling import Work
    from wildfire_spoa.backends.base import WorkFailed
    from wildfire_spoa.backends.ray_backend import RayBackend

    b = RayBackend(cluster, max_retries=1)
    try:
        assert b.call(Work("comes back", die_once, (str(tmp_path / "marker"),))) == 42
        with pytest.raises(WorkFailed, match=r"doomed task failed after 2 attempts: its worker or node died"):
            b.call(Work("doomed task", always_die))
    finally:
        b.close()


def test_backend_flags_are_checked_before_any_work(tmp_path, capsys):
    from wildfire_spoa.cli import main

    runs = tmp_path / "runs"
    for extra, msg in (
        (["--address", "auto"], "--address = auto is only for --backend ray"),
        (["--backend", "ray", "--max-retries", "-1"], "--max-retries = -1 is invalid"),
        (["--backend", "ray", "--task-cpus", "0"], "--task-cpus = 0 is invalid"),
    ):
        assert main(["run", "scenario1", "--preset", "tiny", "--runs", str(runs), *extra]) == 2
        assert msg in capsys.readouterr().err
    nobody = f"127.0.0.1:{free_port()}"  # a port nothing listens on (Ray itself would wait minutes)
    assert (
        main(
            [
                "run",
                "scenario1",
                "--preset",
                "tiny",
                "--runs",
                str(runs),
                "--backend",
                "ray",
                "--address",
                nobody,
            ]
        )
        == 2
    )
    assert f"--address = '{nobody}': no Ray cluster answers there" in capsys.readouterr().err
    assert not (runs / "scenario1").exists()


@pytest.mark.slow  # two Nash-gap checks of a tiny run (local, then on the cluster)
def test_nashgap_best_responses_on_ray_give_the_local_numbers(local_ref, cluster):
    """The per-agent best responses as Ray tasks (side by side), their evaluations' units too."""
    # 0.25 of 1536 agent-steps per agent: 384, in rollouts of 4 x 32
    args = ["--run", "runs/scenario1/mg/seed0", "--share", "0.25", "--episodes", "2", "--save-freq", "128"]
    args += ["--kinds", "finetune", "scratch", "-params", "n_envs:4", "n_steps:32", "batch_size:64"]
    outs = {}
    for name, extra in (("local", []), ("ray", ["--backend", "ray", "--address", cluster])):
        out = f"ng-{name}"
        res = subprocess.run(
            [sys.executable, "-m", "wildfire_spoa.nashgap_command", *args, "--out", out, *extra],
            cwd=local_ref,
            env=env(),
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 0, res.stderr[-3000:]
        outs[name] = local_ref / out
    files = ["nashgap.csv", "candidates.csv", "nashgap.json"]
    files += [
        str(p.relative_to(outs["local"]))
        for p in sorted(outs["local"].glob("agent*/*/at_*/policy.safetensors"))
    ]
    assert len(files) == 3 + 2 * 2 * 3  # 2 agents x 2 kinds x 3 milestones
    for f in files:
        assert (outs["local"] / f).read_bytes() == (outs["ray"] / f).read_bytes(), f
