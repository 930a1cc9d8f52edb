"""The main job's console: its log lines and how a command's work ends (exit status, interrupt)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from .jobs import JobError


def say(msg: str) -> None:
    """A line of the main job's log."""
    print(f"[wildfire-spoa] {msg}", flush=True)


@contextmanager
def timed(phase: str) -> Iterator[None]:
    """Say how long ``phase`` took once it ends, so that a job's log shows where its time went."""
    t0 = time.monotonic()
    yield
    say(f"{phase}: {(time.monotonic() - t0) / 60:.1f} min")


def guarded(work: Callable[[], int]) -> int:
    """``work()``'s exit status; a ``JobError`` is printed (1), an interrupt says how to resume (130)."""
    try:
        return work()
    except JobError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("\ninterrupted: run the same command again to resume where it stopped", file=sys.stderr)
        return 130
