"""Algorithm 1 (MC policy evaluation) in the batched simulator: many episodes of one or more states at once.

Return of an episode: ``G = sum_{t>=0} gamma^t r_t`` with ``r_t`` the social reward (eq. 17) of
the (t+1)-th step, every step counted (also the truncating one); with ``reward_agent=i``, agent
i's own reward of the game's setting instead (``StepResult.rewards[:, i]``, eq. 23 in ``mg``).
The work is cut into *units*: either all M episodes of several consecutive states (when
``k * M <= batch_size``) or a slice of at most ``batch_size`` episodes of one state. Each unit's
simulator and action streams come from ``SeedSequence([seed, first_state_index, slice_index])``,
so units are independent of each other and of the order they run in: a resumed evaluation
reproduces an unbroken one exactly. A state is a fire center of S0 (a fresh game) or a full game
state (``wildfire.GameStates``: grid, burnt trees, positions, step t); from step t the return is
``sum_{k>=0} gamma^k r_{t+k}`` over the remaining steps, and ``length`` counts the steps played.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from wildfire import BatchedWildfire, GameConfig, GameStates

# a simulator is compacted to its live games once fewer than this fraction remain live
COMPACT_FRACTION = 0.5
COMPACT_MIN_GAMES = 32


@dataclass
class EpisodeStats:
    """Per-episode outcomes of a batch of episodes, arrays of shape (B,)."""

    returns: np.ndarray  # float64 discounted social return (or agent i's own, see reward_agent)
    burnt: np.ndarray  # int16 trees burnt at the end
    length: np.ndarray  # int16 steps played
    terminated: np.ndarray  # bool, fire out before the horizon


@dataclass(frozen=True)
class Unit:
    """One batch of work: episodes ``[e0, e1)`` of states ``states`` (indices into the list of
    fire centers or the ``GameStates``)."""

    states: tuple[int, ...]
    e0: int
    e1: int
    slice_index: int

    @property
    def size(self) -> int:
        return len(self.states) * (self.e1 - self.e0)


def plan_units(n_states: int, episodes: int, batch_size: int) -> list[Unit]:
    """Cut ``n_states x episodes`` into units of at most ``batch_size`` games (see module doc)."""
    if episodes < 1 or batch_size < 1:
        raise ValueError(f"episodes = {episodes}, batch_size = {batch_size}: both must be >= 1")
    units: list[Unit] = []
    if episodes >= batch_size:
        for s in range(n_states):
            for j, e0 in enumerate(range(0, episodes, batch_size)):
                units.append(Unit((s,), e0, min(episodes, e0 + batch_size), j))
    else:
        per = batch_size // episodes
        for s0 in range(0, n_states, per):
            units.append(Unit(tuple(range(s0, min(n_states, s0 + per))), 0, episodes, 0))
    return units


def unit_streams(seed: int, unit: Unit) -> tuple[np.random.Generator, np.random.Generator]:
    """The simulator and policy random streams of a unit."""
    ss = np.random.SeedSequence([int(seed), unit.states[0], unit.slice_index])
    a, b = ss.spawn(2)
    return np.random.default_rng(a), np.random.default_rng(b)


def needs_dense_obs(policy: object) -> bool:
    """Whether the policy reads ``sim.obs``: its ``needs_dense_obs`` attribute, True when absent."""
    return bool(getattr(policy, "needs_dense_obs", True))


def _compact(cfg: GameConfig, sim: BatchedWildfire, keep: np.ndarray, dense: bool) -> BatchedWildfire:
    """A smaller simulator holding only games ``keep`` of ``sim``, continuing its random stream."""
    small = BatchedWildfire(cfg, batch_size=int(keep.size), seed=0, autoreset=False, dense_obs=dense)
    small.set_state(None, sim.trees[keep], sim.pos[keep], sim.t[keep])
    small.rng = sim.rng
    return small


def simulate(
    policy: object,
    cfg: GameConfig,
    centers: np.ndarray | GameStates,
    sim_rng: np.random.Generator,
    policy_rng: np.random.Generator,
    deterministic: bool = False,
    compact: bool = True,
    dense_obs: bool | None = None,
    reward_agent: int | None = None,
) -> EpisodeStats:
    """Play one episode from each fire center of ``centers`` (B, 2), or from each full state of a
    ``GameStates`` of B rows, to its end; social returns, or agent ``reward_agent``'s own."""
    b = len(centers)
    dense = needs_dense_obs(policy) if dense_obs is None else dense_obs
    sim = BatchedWildfire(cfg, batch_size=b, seed=0, autoreset=False, dense_obs=dense)
    sim.rng = sim_rng
    if isinstance(centers, GameStates):
        sim.restore(None, centers)
        t0 = centers.t.astype(np.int16)
    else:
        sim.reset(fire_centers=centers)
        t0 = np.zeros(b, dtype=np.int16)
    rows = np.arange(b)  # row of the full batch held by each game of ``sim``
    g = np.zeros(b, dtype=np.float64)
    disc = 1.0
    out_t = np.zeros(b, dtype=np.int16)
    out_burnt = np.zeros(b, dtype=np.int16)
    out_alive = np.zeros(b, dtype=np.bool_)

    def flush(idx: np.ndarray) -> None:
        r = rows[idx]
        out_t[r] = sim.t[idx]
        out_burnt[r] = (sim.trees[idx] == 2).sum(axis=(1, 2))
        out_alive[r] = (sim.trees[idx] == 1).any(axis=(1, 2))

    with torch.inference_mode():
        for _ in range(cfg.horizon):
            live = sim.live
            n_live = int(live.sum())
            if n_live == 0:
                break
            if compact and n_live < COMPACT_FRACTION * sim.batch_size and sim.batch_size > COMPACT_MIN_GAMES:
                gone = np.flatnonzero(~live)
                flush(gone)
                keep = np.flatnonzero(live)
                sim = _compact(cfg, sim, keep, dense)
                rows = rows[keep]
            actions = policy.act(sim, policy_rng, deterministic=deterministic)
            res = sim.step(actions)
            r = res.social_reward if reward_agent is None else res.rewards[:, reward_agent]
            g[rows] += disc * r.astype(np.float64)
            disc *= cfg.gamma
    flush(np.arange(sim.batch_size))
    return EpisodeStats(g, out_burnt, out_t - t0, ~out_alive)


def evaluate_unit(
    policy: object,
    cfg: GameConfig,
    centers: Sequence[tuple[int, int]] | GameStates,
    unit: Unit,
    seed: int,
    deterministic: bool = False,
    compact: bool = True,
    reward_agent: int | None = None,
) -> EpisodeStats:
    """Run one unit; arrays come back state-major: ``(len(unit.states) * episodes,)``.
    ``centers``: fire centers, or full states (``GameStates``)."""
    m = unit.e1 - unit.e0
    if isinstance(centers, GameStates):
        c = centers.take(np.repeat(np.asarray(unit.states, dtype=np.int64), m))
    else:
        c = np.repeat(np.asarray([centers[s] for s in unit.states], dtype=np.int64), m, axis=0)
    sim_rng, pol_rng = unit_streams(seed, unit)
    return simulate(
        policy,
        cfg,
        c,
        sim_rng,
        pol_rng,
        deterministic=deterministic,
        compact=compact,
        reward_agent=reward_agent,
    )


def evaluate_states(
    policy: object,
    cfg: GameConfig,
    episodes: int,
    seed: int = 0,
    centers: Sequence[tuple[int, int]] | None = None,
    batch_size: int = 4096,
    deterministic: bool = False,
    reward_agent: int | None = None,
) -> EpisodeStats:
    """In-memory Algorithm 1 over ``centers`` (default S0): stats arrays of shape ``(S, M)``."""
    centers = list(cfg.initial_fire_centers() if centers is None else centers)
    s, m = len(centers), int(episodes)
    ret = np.zeros((s, m)), np.zeros((s, m), np.int16), np.zeros((s, m), np.int16), np.zeros((s, m), bool)
    for u in plan_units(s, m, batch_size):
        st = evaluate_unit(policy, cfg, centers, u, seed, deterministic, reward_agent=reward_agent)
        k = len(u.states)
        for arr, src in zip(ret, (st.returns, st.burnt, st.length, st.terminated), strict=True):
            arr[list(u.states), u.e0 : u.e1] = src.reshape(k, u.e1 - u.e0)
    return EpisodeStats(*ret)
