"""The batched simulator: B independent wildfire games held as arrays and stepped together.

Semantics follow the published environment (``wildfire-environment`` 0.2.1; README.md,
"Differences from the paper and from the published env") and, where they differ, the paper: every ignition is rewarded (also on the final step), wind is read at
the burning neighbour (eq. 22), and reset-to-state keeps agent order, burnt trees and the step.

One ``numpy.random.Generator`` per simulator: the same seed and B give the same trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .checks import check_count
from .config import GameConfig, fire_center_error
from .states import GameStates

DIRECTIONS = ("north", "east", "south", "west")


def wind_field(cfg: GameConfig) -> np.ndarray:
    """Wind vector ``W[y, x] = (wx, wy)`` per forest cell, as the published env builds it.

    Computed over the walled grid of side ``S = n + 2`` (published coordinates), then read at
    the forest cells: east everywhere, west in the central block, ``(0, +1)`` in the top and
    bottom bands (scenarios.md).
    """
    s = cfg.n + 2
    s6, s3, s23 = s // 6, s // 3, 2 * s // 3
    w = np.zeros((s, s, 2), dtype=np.int64)  # indexed [Y, X]
    w[:, :] = (1, 0)
    w[s3:s23, s3:s23] = (-1, 0)
    w[:s6, :] = (0, 1)
    w[s - s6 :, :] = (0, 1)
    return w[1:-1, 1:-1].copy()


def survival_table(cfg: GameConfig) -> np.ndarray:
    """``q[d, y, x]``: probability that a burning neighbour in direction d spares tree (x, y).

    Without wind ``1 - alpha``. With wind, eq. 22 with ``v`` the direction from the burning
    neighbour j to the tree and ``W(j)`` the wind at the neighbour (the paper's choice).
    """
    n = cfg.n
    q = np.ones((4, n, n), dtype=np.float64)
    if cfg.wind is None:
        q[:] = 1.0 - cfg.alpha
        return q
    w = wind_field(cfg)
    rate = {1: cfg.wind.alpha_down, 0: cfg.wind.alpha_cross, -1: cfg.wind.alpha_up}
    for d, (dx, dy) in enumerate(kernels.NEIGHBOUR_DELTAS):
        for y in range(n):
            for x in range(n):
                jx, jy = x + dx, y + dy
                if 0 <= jx < n and 0 <= jy < n:
                    dot = int(w[jy, jx, 0] * (-dx) + w[jy, jx, 1] * (-dy))
                    q[d, y, x] = 1.0 - rate[dot]
    return q


def region_masks(cfg: GameConfig) -> np.ndarray:
    """Boolean ``(R, n, n)`` masks of the selfish regions, indexed ``[region, y, x]``."""
    masks = np.zeros((len(cfg.regions), cfg.n, cfg.n), dtype=np.bool_)
    for k, r in enumerate(cfg.regions):
        (x0, x1), (y0, y1) = r.x_range, r.y_range
        masks[k, y0 : y1 + 1, x0 : x1 + 1] = True
    return masks


@dataclass
class StepResult:
    """What one step reports per game (arrays of length B, or (B, N) / (B, R)).

    ``obs`` (and ``final_obs``) are the simulator's own buffers, overwritten by the next call:
    copy them to keep them. With auto-reset, ``obs`` of a finished game is already the first
    observation of its next episode; its last observation is in ``final_obs`` and the counts,
    ``t`` and flags describe the finished episode's last state.
    """

    obs: np.ndarray  # (B, N, obs_size) float32
    rewards: np.ndarray  # (B, N) float32, the chosen setting's reward
    social_reward: np.ndarray  # (B,) float32, eq. 17
    new_fires: np.ndarray  # (B,) int32
    new_fires_region: np.ndarray  # (B, R) int32
    healthy: np.ndarray  # (B,) int32
    on_fire: np.ndarray  # (B,) int32
    burnt: np.ndarray  # (B,) int32
    t: np.ndarray  # (B,) int32, the step count after this step
    terminated: np.ndarray  # (B,) bool, no tree burns any more
    truncated: np.ndarray  # (B,) bool, horizon reached with fire left
    final_obs: np.ndarray | None  # (B, N, obs_size) with auto-reset; rows of finished games valid

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated


class BatchedWildfire:
    """B games of one ``GameConfig``, stepped together with no Python loop over games or cells.

    ``autoreset=True`` (training) restarts a finished game from d0 inside ``step``, keeping its
    final observation; ``autoreset=False`` (evaluation) freezes finished games: they stay put and
    report zero reward until reset.
    """

    def __init__(
        self,
        config: GameConfig,
        batch_size: int = 1,
        seed: int | None = None,
        autoreset: bool = False,
        dense_obs: bool = True,
    ) -> None:
        check_count("batch_size", batch_size, 1)
        self.config = config
        self.batch_size = int(batch_size)
        self.autoreset = autoreset
        self.dense_obs = dense_obs  # False: skip writing obs (use obs_indices); for fast evaluation
        cfg = config
        self.n, self.n_agents, self.n_regions = cfg.n, cfg.n_agents, len(cfg.regions)
        self.obs_size, self.state_size = cfg.obs_size, cfg.state_size
        b, n, na = self.batch_size, cfg.n, cfg.n_agents
        self.rng = np.random.default_rng(seed)
        # constant tables
        self._q = survival_table(cfg)
        self._region_masks = region_masks(cfg)
        self._agent_team = np.asarray(cfg.agent_team, dtype=np.int64)
        self._starts = np.asarray(cfg.agent_starts, dtype=np.int32)
        self._p_out_free = 1.0 - cfg.beta
        self._p_out_agent = 1.0 - cfg.beta + cfg.delta_beta
        self._cooperative = cfg.setting == "mmdp"
        self._all = np.arange(b, dtype=np.int64)
        h = (cfg.fire_size - 1) // 2
        self._fire_offsets = np.arange(-h, h + 1)
        # game state
        self.trees = np.zeros((b, n, n), dtype=np.uint8)
        self.pos = np.zeros((b, na, 2), dtype=np.int32)
        self.t = np.zeros(b, dtype=np.int32)
        self.live = np.zeros(b, dtype=np.bool_)
        # output buffers
        self._obs = np.zeros((b, na, self.obs_size), dtype=np.float32)
        self._final_obs = np.zeros_like(self._obs) if autoreset else None
        self._rewards = np.zeros((b, na), dtype=np.float32)
        self._social = np.zeros(b, dtype=np.float32)
        self._new = np.zeros(b, dtype=np.int32)
        self._new_region = np.zeros((b, self.n_regions), dtype=np.int32)
        self._counts = np.zeros((b, 3), dtype=np.int32)
        self._term = np.zeros(b, dtype=np.bool_)
        self._trunc = np.zeros(b, dtype=np.bool_)
        self.reset()

    # ---- resets -------------------------------------------------------------------------
    def _games(self, games: np.ndarray | list[int] | None) -> np.ndarray:
        if games is None:
            return self._all
        g = np.asarray(games)
        if g.dtype == np.bool_:
            if g.shape != (self.batch_size,):
                raise ValueError(f"games mask has shape {g.shape}, expected ({self.batch_size},)")
            return np.flatnonzero(g)
        g = g.astype(np.int64).ravel()
        if g.size and (g.min() < 0 or g.max() >= self.batch_size):
            raise ValueError(f"games = {g.tolist()} is invalid: indices in 0..{self.batch_size - 1}")
        return g

    def seed(self, seed: int | None) -> None:
        """Restart the random stream."""
        self.rng = np.random.default_rng(seed)

    def sample_fire_centers(self, k: int) -> np.ndarray:
        """``k`` fire centers ``(x, y)`` drawn from d0 (uniform over S0)."""
        lo, hi = self.config.fire_center_range
        return self.rng.integers(lo, hi + 1, size=(k, 2), dtype=np.int64)

    def reset(
        self,
        games: np.ndarray | list[int] | None = None,
        fire_centers: np.ndarray | list | tuple | None = None,
        seed: int | None = None,
    ) -> np.ndarray:
        """Reset games (all by default) with the fire at ``fire_centers`` ((k, 2) or one (x, y)),
        or drawn from d0; agents at their starts, step 0. Returns the observation buffer."""
        if seed is not None:
            self.seed(seed)
        g = self._games(games)
        if fire_centers is None:
            centers = self.sample_fire_centers(g.size)
        else:
            centers = np.asarray(fire_centers, dtype=np.int64)
            if centers.ndim == 1:
                centers = np.broadcast_to(centers, (g.size, 2))
            if centers.shape != (g.size, 2):
                raise ValueError(f"fire_centers has shape {centers.shape}, expected ({g.size}, 2)")
            lo, hi = self.config.fire_center_range
            bad = np.flatnonzero(((centers < lo) | (centers > hi)).any(axis=1))
            if bad.size:
                raise ValueError(fire_center_error(self.config, tuple(centers[bad[0]].tolist())))
        self._reset_games(g, centers)
        if self.dense_obs:
            kernels.write_observations(self.trees, self.pos, self.t, self.config.horizon, g, self._obs)
        return self._obs

    def _reset_games(self, g: np.ndarray, centers: np.ndarray) -> None:
        self.trees[g] = kernels.HEALTHY
        off = self._fire_offsets
        ys = (centers[:, 1, None, None] + off[None, :, None]) * np.ones_like(off)[None, None, :]
        xs = (centers[:, 0, None, None] + off[None, None, :]) * np.ones_like(off)[None, :, None]
        gg = np.broadcast_to(g[:, None, None], ys.shape)
        self.trees[gg, ys, xs] = kernels.ON_FIRE
        self.pos[g] = self._starts
        self.t[g] = 0
        self.live[g] = True

    def set_state(
        self,
        games: np.ndarray | list[int] | None,
        trees: np.ndarray,
        positions: np.ndarray,
        t: int | np.ndarray = 0,
    ) -> np.ndarray:
        """Put games into a full state: tree grid ``[y, x]`` (0/1/2), agent ``(x, y)`` in index
        order, and step count. Returns the observation buffer."""
        g = self._games(games)
        n, na = self.n, self.n_agents
        trees = np.broadcast_to(np.asarray(trees, dtype=np.uint8), (g.size, n, n))
        positions = np.broadcast_to(np.asarray(positions, dtype=np.int32), (g.size, na, 2))
        tt = np.broadcast_to(np.asarray(t, dtype=np.int32), (g.size,))
        if trees.max(initial=0) > 2:
            raise ValueError("trees: states must be 0 (healthy), 1 (on fire) or 2 (burnt)")
        if (positions < 0).any() or (positions >= n).any():
            raise ValueError(f"positions: agent cells must lie inside the {n} x {n} forest")
        for p in positions:
            if len({tuple(c) for c in p.tolist()}) != na:
                raise ValueError(f"positions: two agents share a cell in {p.tolist()}")
        if (tt < 0).any() or (tt > self.config.horizon).any():
            raise ValueError(f"t: step counts must lie in 0..{self.config.horizon}")
        self.trees[g] = trees
        self.pos[g] = positions
        self.t[g] = tt
        self.live[g] = (trees == kernels.ON_FIRE).any(axis=(1, 2)) & (tt < self.config.horizon)
        if self.dense_obs:
            kernels.write_observations(self.trees, self.pos, self.t, self.config.horizon, g, self._obs)
        return self._obs

    def snapshot(self, games: np.ndarray | list[int] | None = None) -> GameStates:
        """Copies of the full states of ``games`` (all by default), for ``restore``."""
        g = self._games(games)
        return GameStates(self.trees[g].copy(), self.pos[g].copy(), self.t[g].copy())

    def restore(self, games: np.ndarray | list[int] | None, states: GameStates) -> np.ndarray:
        """Reset ``games`` to these exact states (one per game, or one for all); stepping on gives
        the same game as stepping the original would. Returns the observation buffer."""
        return self.set_state(games, states.trees, states.positions, states.t)

    # ---- stepping -----------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> StepResult:
        """One step of every game with ``actions`` of shape (B, N), values 0..4."""
        a = np.asarray(actions)
        if a.shape != (self.batch_size, self.n_agents):
            a = a.reshape(self.batch_size, self.n_agents)
        a = a.astype(np.int64, copy=False)
        if a.size and (a.min() < 0 or a.max() > 4):
            raise ValueError("actions must be integers in 0..4 (still, north, east, south, west)")
        cfg = self.config
        order_keys = self.rng.random((self.batch_size, self.n_agents))
        fire_u = self.rng.random((self.batch_size, self.n, self.n), dtype=np.float32)
        kernels.step_games(
            self.trees,
            self.pos,
            self.t,
            self.live,
            a,
            order_keys,
            fire_u,
            self._q,
            self._p_out_free,
            self._p_out_agent,
            cfg.horizon,
            self._region_masks,
            self._agent_team,
            self._cooperative,
            cfg.altruism_weight,
            self._rewards,
            self._social,
            self._new,
            self._new_region,
            self._counts,
            self._term,
            self._trunc,
        )
        t_final = self.t.copy()
        if self.dense_obs:
            kernels.write_observations(self.trees, self.pos, self.t, cfg.horizon, self._all, self._obs)
        if self.autoreset:
            done = np.flatnonzero(self._term | self._trunc)
            if done.size:
                self._final_obs[done] = self._obs[done]
                self._reset_games(done, self.sample_fire_centers(done.size))
                if self.dense_obs:
                    kernels.write_observations(self.trees, self.pos, self.t, cfg.horizon, done, self._obs)
        return StepResult(
            obs=self._obs,
            rewards=self._rewards,
            social_reward=self._social,
            new_fires=self._new,
            new_fires_region=self._new_region,
            healthy=self._counts[:, 0],
            on_fire=self._counts[:, 1],
            burnt=self._counts[:, 2],
            t=t_final,
            terminated=self._term,
            truncated=self._trunc,
            final_obs=self._final_obs,
        )

    # ---- views --------------------------------------------------------------------------
    @property
    def obs(self) -> np.ndarray:
        """Current observations (B, N, obs_size); the simulator's buffer."""
        return self._obs

    @property
    def n_obs_indices(self) -> int:
        """K, the number of ones in every agent's observation: ``(n+1)^2 + N - 1``."""
        return (self.n + 1) ** 2 + self.n_agents - 1

    def obs_indices(self, out: np.ndarray | None = None) -> np.ndarray:
        """(B, N, K) int32 flat indices of the ones of each observation (the time feature,
        ``t / horizon``, is the last entry and not included): the sparse form of ``obs``."""
        if out is None:
            out = np.empty((self.batch_size, self.n_agents, self.n_obs_indices), dtype=np.int32)
        kernels.write_observation_indices(self.trees, self.pos, self._all, out)
        return out

    def time_feature(self) -> np.ndarray:
        """(B,) float32 ``t / horizon``, the last observation entry."""
        return (self.t / self.config.horizon).astype(np.float32)

    def global_state(self) -> np.ndarray:
        """Global state per game (B, state_size): for centralised learners and critics."""
        out = np.empty((self.batch_size, self.state_size), dtype=np.float32)
        kernels.write_states(self.trees, self.pos, self.t, self.config.horizon, out)
        return out

    def counts(self) -> np.ndarray:
        """(B, 3) counts of healthy, burning and burnt trees, recounted from the grid."""
        return np.stack([(self.trees == s).sum(axis=(1, 2)) for s in range(3)], axis=1)
