"""Checks of single input values that several commands share: one wording, and one bound, per fact.

A refusal reads ``<name> = <value> is invalid: <what is allowed>``, as ``ConfigError``'s do; each
command raises it as its own error class (``error=``), which its entry point prints on one line.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

# Agent-steps of one training run: 500 times the paper's 20M game-steps of 2 agents, far beyond any
# run that fits a machine; a larger number is a typo (and overflows the step counters' arithmetic).
MAX_TIMESTEPS = 10**10
# Bootstrap replicates: percentile intervals settle long before this, and the replicates of every
# state are held at once (replicates x states floats), so 10^9 would ask for terabytes.
MAX_BOOTSTRAP = 100_000
# Monte Carlo episodes per state wherever a confidence interval or a test is computed: a standard
# deviation needs two.
MIN_EPISODES = 2
EPISODES_WHY = "the confidence intervals need a standard deviation"


def int_error(name: str, value: Any, lo: int, hi: int | None = None, why: str = "") -> str | None:
    """Why ``value`` is not an integer in ``[lo, hi]`` (``hi`` None: no upper bound), or None."""
    ok = isinstance(value, int) and not isinstance(value, bool)
    if ok and value >= lo and (hi is None or value <= hi):
        return None
    allowed = f"an integer >= {lo}" if hi is None else f"an integer from {lo} to {hi:,}"
    return f"{name} = {value!r} is invalid: {allowed}" + (f" ({why})" if why else "")


def check_int(
    name: str, value: Any, lo: int, hi: int | None = None, why: str = "", error: type[Exception] = ValueError
) -> None:
    """Raise ``error`` naming ``name``, ``value`` and the allowed range unless ``value`` is an
    integer in ``[lo, hi]``."""
    msg = int_error(name, value, lo, hi, why)
    if msg is not None:
        raise error(msg)


def check_count(name: str, value: Any, lo: int, error: type[Exception] = ValueError) -> None:
    """``check_int`` for a count that may also be a NumPy integer (read from an array)."""
    check_int(name, int(value) if isinstance(value, np.integer) else value, lo, error=error)


def check_episodes(name: str, value: Any, error: type[Exception] = ValueError) -> None:
    """Refuse fewer than ``MIN_EPISODES`` Monte Carlo episodes per state (``check_int``)."""
    check_int(name, value, MIN_EPISODES, why=EPISODES_WHY, error=error)


def seed_arg(text: str) -> int:
    """``argparse`` type of a seed: an integer >= 0, refused while the flags are read, before any work."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: an integer >= 0") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is invalid: an integer >= 0")
    return value
