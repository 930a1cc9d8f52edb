"""States visited mid-fire: episodes from d0 played by a team, their exact states kept at chosen steps.

Each source team (``mg``, ``mmdp``) plays batches of episodes from fire centers drawn from d0
(uniform over S0) with sampled actions; each episode is given one of the chosen steps still short
of states (in turn), and its state at that step is kept if its fire still burns there (a finished
game's value is 0 for every team), until every (team, step) cell holds its share of the requested
states. One state per episode: states of one episode are strongly correlated, and many episodes
reach many initial fires. A team draws batches until its cells are full, or until ``STALL_EPISODES`` episodes
in a row add no state to a short cell (their steps are out of reach: every fire is out by then), or
after ``MAX_EPISODES_PER_STATE`` episodes per requested state. Random streams come from
``SeedSequence([seed, STREAM_TAG, team index])``: the same arguments give the same states.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from wildfire import BatchedWildfire, GameConfig, GameStates

STREAM_TAG = 0x57A7E5
SOURCES = ("mg", "mmdp")
STALL_EPISODES = 2000  # in a row without a new state: the short cells' steps are out of reach
MAX_EPISODES_PER_STATE = 100  # per team: bounds the cost of cells reached live by under about 1%


@dataclass
class SampledStates:
    """K states and where they came from."""

    states: GameStates
    origin: np.ndarray  # (K, 2) int, the initial fire center (x, y) of the episode
    source: np.ndarray  # (K,) int, index into ``SOURCES`` of the team that played the episode
    episode: np.ndarray  # (K,) int, episode number within its team's stream

    def __len__(self) -> int:
        return len(self.states)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array, for ``np.savez`` (``load_sampled`` reads them back)."""
        return {
            **self.states.arrays(),
            "origin": self.origin.astype(np.int16),
            "source": self.source.astype(np.int8),
            "episode": self.episode.astype(np.int32),
        }


def from_arrays(z) -> SampledStates:
    """``SampledStates`` from the arrays of ``SampledStates.arrays`` (``read_npz``'s dict)."""
    return SampledStates(
        GameStates(z["trees"], z["positions"], z["t"]),
        z["origin"].astype(np.int64),
        z["source"].astype(np.int64),
        z["episode"].astype(np.int64),
    )


def quotas(total: int, cells: int) -> list[int]:
    """``total`` states shared over ``cells`` (team, step) cells as evenly as possible."""
    return [total // cells + (1 if k < total % cells else 0) for k in range(cells)]


def sample_states(
    policies: dict[str, object],
    cfg: GameConfig,
    total: int,
    steps: Sequence[int],
    seed: int = 0,
    batch_size: int = 256,
) -> tuple[SampledStates, list[str]]:
    """``total`` live states from episodes of each team in ``policies`` (keys in ``SOURCES``) at
    ``steps``; also notes about cells left short (their step rarely reached with fire left)."""
    steps = sorted(int(s) for s in steps)
    names = [s for s in SOURCES if s in policies]
    q = quotas(total, len(names) * len(steps))
    parts, notes = [], []
    for si, name in enumerate(names):
        policy = policies[name]
        want = dict(zip(steps, q[si * len(steps) : (si + 1) * len(steps)], strict=True))
        got: dict[int, list] = {s: [] for s in steps}
        have = dict.fromkeys(steps, 0)
        ss = np.random.SeedSequence([int(seed), STREAM_TAG, SOURCES.index(name)])
        sim_rng, pol_rng = (np.random.default_rng(x) for x in ss.spawn(2))
        sim = BatchedWildfire(cfg, batch_size=batch_size, seed=0, autoreset=False)
        sim.rng = sim_rng
        max_batches = math.ceil(MAX_EPISODES_PER_STATE * sum(want.values()) / batch_size)
        stalled = 0  # episodes since the last new state
        for batch in range(max_batches):
            if all(have[s] >= want[s] for s in steps) or stalled >= STALL_EPISODES:
                break
            before = sum(have.values())
            centers = sim.sample_fire_centers(batch_size)
            sim.reset(fire_centers=centers)
            short = [s for s in steps if have[s] < want[s]]
            target = np.asarray(short)[np.arange(batch_size) % len(short)]
            with torch.inference_mode():
                for t in range(max(short) + 1):
                    if t in got and have[t] < want[t]:
                        live = np.flatnonzero(sim.live & (target == t))[: want[t] - have[t]]
                        if live.size:
                            got[t].append((sim.snapshot(live), centers[live], batch * batch_size + live))
                            have[t] += live.size
                    if t == max(short) or not sim.live.any():
                        break
                    sim.step(policy.act(sim, pol_rng))
            stalled = stalled + batch_size if sum(have.values()) == before else 0
        for s in steps:
            if have[s] < want[s]:
                notes.append(
                    f"{name} team, step {s}: {have[s]} of {want[s]} states (few fires still burn at step {s})"
                )
            for snap, c, ep in got[s]:
                parts.append((snap, c, np.full(len(snap), SOURCES.index(name)), ep))
    if not parts:
        raise ValueError(f"no live state was reached at steps {steps}: choose earlier --steps")
    return (
        SampledStates(
            GameStates.concat([p[0] for p in parts]),
            np.concatenate([p[1] for p in parts]).astype(np.int64),
            np.concatenate([p[2] for p in parts]).astype(np.int64),
            np.concatenate([p[3] for p in parts]).astype(np.int64),
        ),
        notes,
    )
