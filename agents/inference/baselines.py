"""Joint policies that act in the batched simulator, and the baselines by name.

A joint policy maps the simulator's current state to actions ``(B, N)``; anything with
``act(sim, rng, deterministic=False)`` plugs in wherever a trained policy does (evaluation,
GIFs, reports). Baselines: ``still``, ``random`` and the scripted ``greedy`` firefighter.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from wildfire import BatchedWildfire
from wildfire.layout import N_ACTIONS


@runtime_checkable
class JointPolicy(Protocol):
    """Anything that picks every agent's action in every game of a simulator. A policy that does
    not read ``sim.obs`` says so with ``needs_dense_obs = False`` (evaluation then skips writing it)."""

    def act(self, sim: BatchedWildfire, rng: np.random.Generator, deterministic: bool = False) -> np.ndarray:
        """Actions ``(B, N)`` in 0..4 for the simulator's current state."""
        ...


class StillPolicy:
    """Every agent stays put (action 0)."""

    name = "still"
    needs_dense_obs = False  # reads nothing of the simulator

    def act(self, sim: BatchedWildfire, rng: np.random.Generator, deterministic: bool = False) -> np.ndarray:
        return np.zeros((sim.batch_size, sim.n_agents), dtype=np.int64)


class RandomPolicy:
    """Uniform random actions."""

    name = "random"
    needs_dense_obs = False

    def act(self, sim: BatchedWildfire, rng: np.random.Generator, deterministic: bool = False) -> np.ndarray:
        return rng.integers(0, N_ACTIONS, size=(sim.batch_size, sim.n_agents), dtype=np.int64)


def _greedy(config=None):
    from .greedy import GreedyPolicy

    return GreedyPolicy(config)


BASELINES: dict[str, type] = {"still": StillPolicy, "random": RandomPolicy, "greedy": _greedy}


def make_baseline(name: str, config=None) -> JointPolicy:
    """A baseline joint policy by name (``still``, ``random``, ``greedy``...) for a game config."""
    if name not in BASELINES:
        raise ValueError(f"policy = {name!r} is invalid: one of {sorted(BASELINES)} or a run folder")
    cls = BASELINES[name]
    try:
        return cls(config)
    except TypeError:
        return cls()
