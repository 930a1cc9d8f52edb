"""Every command example of the README runs, with tiny budgets, so the README cannot go stale.

The README's ``bash`` blocks are read line by line (set-up lines that install are CI's own job,
``tensorboard`` is another program); each command gets flags that shrink its budget (appended,
so they win over the README's own values) and runs in one scratch folder, in README order, as a
user would type them. Its ``python`` blocks run too, and its scenario file is written where the
commands expect it. A command this test does not know how to shrink fails the test.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from wildfire_spoa.cli import load_presets

README = Path(__file__).resolve().parents[1] / "README.md"
TINY_TRAIN = ["-n", "1024", "--n-envs", "4", "-params", "n_steps:32", "batch_size:64", "n_epochs:1"]
TINY = load_presets()["tiny"]  # its Nash-gap and clone budgets, on the main job's own blocks
TINY_WARM_START = next(a for a in TINY["train_args"] if a.startswith("warm_start:"))
TINY_JOB = ["--timesteps", "1024", "--episodes", "2", "--behaviour-episodes", "2", "--save-freq", "512",
            "--nashgap-timesteps", str(TINY["nashgap_timesteps"]), "--nashgap-episodes", str(TINY["nashgap_episodes"]),
            "--no-progress", "-params", "n_envs:4", "n_steps:32", "batch_size:64", "n_epochs:1",
            TINY_WARM_START]  # fmt: skip
# the campaign cut to one scenario per experiment that the README names (the shipped one is days long)
TINY_CAMPAIGN = """experiments:
  - {id: table3, title: Table 3, scenarios: [scenario1]}
  - {id: fig8, title: Fig. 8, scenarios: [scenario1-w0.4], settings: [mg], needs: [table3]}
paper:
  table3: {scenario1: {epoa: 1.22, dpoa_mean: 0.1, dpoa_std: 0.16, dpoa_max: 0.85}}
"""
TINY_REPRODUCE = ["--preset", "tiny", "--campaign", "tiny_campaign.yaml", "--runs", "reproduce",
                  "--results", "results", "--no-progress"]  # fmt: skip
SKIPPED = ("tensorboard ",)  # another program
SET_UP = ("python3 -m venv",)  # the two set-up commands: CI installs and tests exactly so


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(), flags=re.S)


def commands() -> list[str]:
    """Every command of the README's bash blocks, comments and set-up lines left out."""
    out = []
    for block in blocks("bash"):
        for line in block.splitlines():
            line = line.split(" # ")[0].strip()
            if not line or line.startswith("#") or line.startswith(SET_UP):
                continue
            out += [c.strip() for c in line.split(" ; ") if c.strip()]
    return out


def shrink(cmd: str, k: int) -> list[str] | None:
    """The argv of a README command with tiny budgets; None for one this test skips."""
    if cmd.startswith(SKIPPED):
        return None
    argv = shlex.split(cmd)
    if argv[0] == "wildfire-spoa":
        argv = [sys.executable, "-m", "wildfire_spoa", *argv[1:]]
        if argv[3:4] == ["run"] and "--help" not in argv:
            return [*argv, *TINY_JOB, "--runs", f"main{k}"]
        if argv[3:4] == ["reproduce"] and "--help" not in argv:
            return [*argv, *TINY_REPRODUCE]
        if argv[3:4] == ["timeline"]:
            return [*argv, "--episodes", "2", "--every", "50", "--bootstrap", "20"]
        return argv
    if argv[:2] != ["python", "-m"]:
        raise AssertionError(f"README command {cmd!r}: this test does not know how to run it")
    argv[0] = sys.executable
    module = argv[2]
    if module == "agents.train":
        return [*argv, *TINY_TRAIN]
    if module == "evaluation.evaluate":
        return [*argv, "--states", "7,7"] if "--epsilon" in argv else [*argv, "--episodes", "2"]
    if module == "evaluation.report":
        return [*argv, "--behaviour-episodes", "2"]
    if module == "evaluation.nashgap":
        return [*argv, "--timesteps", "128", "--episodes", "2"]
    if module == "evaluation.states":
        return [*argv, "--states", "12", "--episodes", "2", "--bootstrap", "20"]
    if module == "evaluation.predictor":
        return [*argv, "--epochs", "2"] if argv[3] == "fit" else argv
    if module in ("evaluation.spoa", "evaluation.learning_curves"):
        return argv
    raise AssertionError(f"README command {cmd!r}: this test does not know how to shrink {module}")


def test_the_readme_has_commands_of_every_kind():
    cmds = commands()
    for prefix in ("wildfire-spoa run", "python -m agents.train", "python -m evaluation.evaluate",
                   "python -m evaluation.spoa", "python -m evaluation.report"):  # fmt: skip
        assert any(c.startswith(prefix) for c in cmds), prefix
    assert all(shrink(c, 0) is not None or c.startswith(SKIPPED) for c in cmds)


@pytest.mark.slow
def test_every_readme_command_runs(tmp_path):
    scenario_files = [b for b in blocks("yaml") if b.startswith("# myscenario.yaml")]
    assert scenario_files, "the README's scenario example is gone"
    (tmp_path / "myscenario.yaml").write_text(scenario_files[0])
    (tmp_path / "tiny_campaign.yaml").write_text(TINY_CAMPAIGN)
    ran = 0
    for k, cmd in enumerate(commands()):
        argv = shrink(cmd, k)
        if argv is None:
            continue
        res = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=900)
        assert res.returncode == 0, (
            f"README command failed: {cmd}\n{res.stdout[-2000:]}\n{res.stderr[-3000:]}"
        )
        ran += 1
    for k, code in enumerate(blocks("python")):
        res = subprocess.run(
            [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
        )
        assert res.returncode == 0, f"README python block {k} failed:\n{res.stderr[-3000:]}"
    assert ran >= 15
    assert (tmp_path / "runs" / "report" / "table3.csv").exists()
    assert (tmp_path / "results" / "table3.md").exists()
