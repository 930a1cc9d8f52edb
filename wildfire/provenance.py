"""Where a result came from: the commit of the code that made it and the machine it ran on, recorded
in run folders and in the reproduction ledger so that results/ can say so."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent  # the checkout this package runs from, if any


def git_commit(root: Path = _ROOT) -> str | None:
    """``HEAD``'s commit of the checkout the code runs from (``+dirty`` with uncommitted changes to
    tracked files), or None outside a git checkout."""
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def machine() -> dict[str, str | int]:
    """The machine in a few fields: host name, CPU count, processor, OS and Python."""
    return {
        "host": platform.node(),
        "cpus": os.cpu_count() or 0,
        "processor": platform.processor() or platform.machine(),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
    }


def provenance() -> dict:
    """``{"git_commit": ..., "machine": {...}}``."""
    return {"git_commit": git_commit(), "machine": machine()}
