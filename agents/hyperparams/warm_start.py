"""The ``warm_start`` hyperparameter: its fields and their check (the cloning itself is
``agents.learners.warm_start``).

``expert`` (a baseline of ``agents.inference.baselines``), ``settings`` (the settings it applies
to, of ``mmdp`` and ``mg``), ``games``, ``rounds``, ``epochs``, ``batch_size``, ``learning_rate``.
On the MG side a clone can select which equilibrium PPO finds, so the main job accepts it there only
with the MG run's Nash gap measured beside it (``wildfire_spoa.settings``).
"""

from __future__ import annotations

from typing import Any

from wildfire.checks import check_int

from .errors import HyperparamError

WARM_START_KEYS = {
    "expert": str,
    "settings": list,
    "games": int,
    "rounds": int,
    "epochs": int,
    "batch_size": int,
    "learning_rate": float,
}


WARM_START_SETTINGS = ("mmdp", "mg")

_KINDS = {str: "a string", list: "a list", int: "an integer", float: "a number"}


class WarmStartError(HyperparamError):
    """The ``warm_start`` hyperparameter is invalid; the message names the field."""


def check_warm_start(spec: Any) -> None:
    """Refuse a malformed ``warm_start`` (``None`` is off) before any work."""
    from ..inference.baselines import BASELINES

    if spec is None:
        return
    if not isinstance(spec, dict):
        raise WarmStartError(
            f"warm_start = {spec!r} is invalid: a mapping of {sorted(WARM_START_KEYS)} or null"
        )
    for k, v in spec.items():
        if k not in WARM_START_KEYS:
            raise WarmStartError(f"warm_start.{k} is unknown: the keys are {sorted(WARM_START_KEYS)}")
        want = WARM_START_KEYS[k]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) if want is float else isinstance(v, want)
        if not ok or (want is int and isinstance(v, bool)):
            raise WarmStartError(f"warm_start.{k} = {v!r} is invalid: {_KINDS[want]}")
    missing = sorted(set(WARM_START_KEYS) - set(spec))
    if missing:
        raise WarmStartError(f"warm_start is missing {missing}")
    if spec["expert"] not in BASELINES or spec["expert"] in ("still", "random"):
        raise WarmStartError(f"warm_start.expert = {spec['expert']!r} is invalid: 'greedy'")
    settings = spec["settings"]
    if any(s not in WARM_START_SETTINGS for s in settings) or len(set(settings)) != len(settings):
        raise WarmStartError(
            f"warm_start.settings = {settings!r} is invalid: distinct settings of {list(WARM_START_SETTINGS)}, "
            "or []"
        )
    for k in ("games", "epochs", "batch_size"):
        check_int(f"warm_start.{k}", spec[k], 1, error=WarmStartError)
    check_int("warm_start.rounds", spec["rounds"], 1, why="1: no DAgger", error=WarmStartError)
    if spec["learning_rate"] <= 0:
        raise WarmStartError(f"warm_start.learning_rate = {spec['learning_rate']!r} is invalid: a number > 0")


def applies(spec: dict | None, setting: str) -> bool:
    """Whether ``spec`` warm-starts a run of ``setting``."""
    return bool(spec) and setting in spec["settings"]
