"""Every command example of the README and of docs/ is valid, so the documentation cannot go stale.

The ``bash`` blocks are read line by line (set-up lines that install are CI's own job,
``tensorboard`` is another program). The fast lane parses every command with its own parser (the
command's ``main``, stopped right after its ``parse_args``), so a renamed flag or subcommand
fails in seconds. The slow lane runs the README's commands with flags that shrink their budgets
(appended, so they win over the README's own values) in one scratch folder, in README order, as a
user would type them; its ``python`` blocks run too, and its scenario file is written where the
commands expect it. A command this test does not know how to shrink fails the test.
"""

from __future__ import annotations

import argparse
import importlib
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from wildfire_spoa.settings import load_presets

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = (README, *sorted((ROOT / "docs").glob("*.md")))  # the README and the pages it points to
TINY_TRAIN = ["-n", "1024", "--n-envs", "4", "-params", "n_steps:32", "batch_size:64", "n_epochs:1"]
TINY = load_presets()["tiny"]  # its Nash-gap and clone budgets, on the main job's own blocks
TINY_WARM_START = next(a for a in TINY["train_args"] if a.startswith("warm_start:"))
TINY_JOB = [
    "--timesteps",
    "1024",
    "--episodes",
    "2",
    "--behaviour-episodes",
    "2",
    "--save-freq",
    "512",
    "--nashgap-share",
    str(TINY["nashgap_share"]),
    "--nashgap-params",
    *TINY["nashgap_params"],
    "--nashgap-episodes",
    str(TINY["nashgap_episodes"]),
    "--no-progress",
    "-params",
    "n_envs:4",
    "n_steps:32",
    "batch_size:64",
    "n_epochs:1",
    TINY_WARM_START,
]
# the campaign cut to one scenario per experiment that the README names (the shipped one is days long)
TINY_CAMPAIGN = """experiments:
  - {id: table3, title: Table 3, scenarios: [scenario1]}
  - {id: fig8, title: Fig. 8, scenarios: [scenario1-w0.4], settings: [mg], needs: [table3]}
paper:
  table3: {scenario1: {epoa: 1.22, dpoa_mean: 0.1, dpoa_std: 0.16, dpoa_max: 0.85}}
"""
TINY_REPRODUCE = [
    "--preset",
    "tiny",
    "--campaign",
    "tiny_campaign.yaml",
    "--runs",
    "reproduce",
    "--results",
    "results",
    "--no-progress",
]
SKIPPED = ("tensorboard ", "mkdir ", "cp ")  # other programs
# flags that shrink a wildfire-spoa subcommand's budget, from its argv (sys.executable -m wildfire_spoa CMD ...)
SHRINK_SUBCOMMAND = {
    "timeline": lambda a: ["--episodes", "2", "--every", "50", "--bootstrap", "20"],
    "nashgap": lambda a: [
        "--share",
        "0.5",
        "--episodes",
        "2",
        "-params",
        "n_envs:4",
        "n_steps:32",
        "batch_size:64",
    ],
    "evaluate": lambda a: ["--states", "7,7"] if "--epsilon" in a else ["--episodes", "2"],
    "report": lambda a: ["--behaviour-episodes", "2"],
    "states": lambda a: ["--states", "12", "--episodes", "2", "--bootstrap", "20"],
    "predictor": lambda a: ["--epochs", "2"] if a[4:5] == ["fit"] else [],
}
SET_UP = ("python3 -m venv",)  # the two set-up commands: CI installs and tests exactly so


def blocks(lang: str, page: Path = README) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", page.read_text(), flags=re.S)


def commands(pages: tuple[Path, ...] = (README,)) -> list[str]:
    """Every command of the pages' bash blocks, comments and set-up lines left out."""
    out = []
    for block in [b for page in pages for b in blocks("bash", page)]:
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
        return [*argv, *SHRINK_SUBCOMMAND.get(argv[3] if len(argv) > 3 else "", lambda a: [])(argv)]
    if argv[:2] != ["python", "-m"]:
        raise AssertionError(f"README command {cmd!r}: this test does not know how to run it")
    argv[0] = sys.executable
    module = argv[2]
    if module == "agents.train":
        return [*argv, *TINY_TRAIN]
    raise AssertionError(f"README command {cmd!r}: this test does not know how to shrink {module}")


def test_the_docs_have_commands_of_every_kind():
    cmds = commands(PAGES)
    for prefix in (
        "wildfire-spoa run",
        "python -m agents.train",
        "wildfire-spoa evaluate",
        "wildfire-spoa spoa",
        "wildfire-spoa report",
    ):
        assert any(c.startswith(prefix) for c in cmds), prefix
    assert all(shrink(c, 0) is not None or c.startswith(SKIPPED) for c in cmds)


class Parsed(Exception):
    """Raised right after a command's parser accepted its arguments: nothing else runs."""


def entry_point(argv: list[str]):
    """``(main, args)`` of a documented command line: the function its console script or module runs."""
    if argv[0] == "wildfire-spoa":
        from wildfire_spoa.cli import main

        return main, argv[1:]
    if argv[:2] == ["python", "-m"]:
        return importlib.import_module(argv[2]).main, argv[3:]
    if argv[0] == "python" and argv[1].endswith(".py"):
        return importlib.import_module(argv[1][:-3].replace("/", ".")).main, argv[2:]
    raise AssertionError(f"documented command {shlex.join(argv)!r}: this test does not know its entry point")


def test_every_documented_command_parses(monkeypatch, capsys):
    real = argparse.ArgumentParser.parse_args

    def parse_then_stop(self, args=None, namespace=None):
        real(self, args, namespace)
        raise Parsed

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)
    cmds = [c for c in commands(PAGES) if not c.startswith(SKIPPED)]
    assert len(cmds) >= 20
    for cmd in cmds:
        argv = shlex.split(cmd)
        if argv[:3] == ["python", "-m", "pytest"] or argv[0] in ("ray", "bash"):
            continue  # another program's command line
        main, args = entry_point(argv)
        with pytest.raises((Parsed, SystemExit)) as stop:
            main(args)
        if stop.type is SystemExit:  # --help prints and exits 0; a bad flag exits 2
            assert stop.value.code == 0, f"documented command {cmd!r} is refused: {capsys.readouterr().err}"


@pytest.mark.slow
def test_every_readme_command_runs(tmp_path):
    scenario_files = [b for page in PAGES for b in blocks("yaml", page) if b.startswith("# myscenario.yaml")]
    assert scenario_files, "the docs' scenario example is gone"
    (tmp_path / "myscenario.yaml").write_text(scenario_files[0])
    (tmp_path / "tiny_campaign.yaml").write_text(TINY_CAMPAIGN)
    ran = 0
    for k, cmd in enumerate(commands(PAGES)):
        argv = shrink(cmd, k)
        if argv is None:
            continue
        res = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=900)
        assert res.returncode == 0, (
            f"README command failed: {cmd}\n{res.stdout[-2000:]}\n{res.stderr[-3000:]}"
        )
        ran += 1
    for k, code in enumerate([b for page in PAGES for b in blocks("python", page)]):
        res = subprocess.run(
            [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
        )
        assert res.returncode == 0, f"README python block {k} failed:\n{res.stderr[-3000:]}"
    assert ran >= 15
    assert (tmp_path / "runs" / "report" / "table3.csv").exists()
    assert (tmp_path / "results" / "table3.md").exists()
