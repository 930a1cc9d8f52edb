"""A scripted greedy firefighter: each agent heads for the nearest burning tree on the fire boundary.

Boundary trees are burning trees with a healthy 4-neighbour (those that can still spread);
without any, every burning tree counts. Agents pick targets in index order, each the nearest
(Manhattan) boundary tree not already taken by an earlier agent, step along the longer axis
first, switch axis or wait rather than walk into another agent, and stay on their target (where
standing raises the burn-out probability). Vectorised over games; deterministic.
"""

from __future__ import annotations

import numpy as np

from wildfire import BatchedWildfire
from wildfire.layout import ACTION_DELTAS, EAST, NORTH, ON_FIRE, SOUTH, STILL, WEST, fire_boundary


def boundary_fires(trees: np.ndarray) -> np.ndarray:
    """(B, n, n) bool: the fire boundary, or every burning tree in games that have none."""
    edge = fire_boundary(trees)
    none = ~edge.any(axis=(1, 2))
    edge[none] = trees[none] == ON_FIRE
    return edge


class GreedyPolicy:
    """The greedy firefighter baseline (a ``JointPolicy``)."""

    name = "greedy"
    needs_dense_obs = False  # reads trees and positions only

    def __init__(self, config=None) -> None:
        self.config = config

    def act(self, sim: BatchedWildfire, rng: np.random.Generator, deterministic: bool = False) -> np.ndarray:
        trees, pos = sim.trees, sim.pos.astype(np.int64)
        b, n_agents, n = sim.batch_size, sim.n_agents, sim.n
        games = np.arange(b)
        targets = boundary_fires(trees)
        ys, xs = np.mgrid[0:n, 0:n]
        actions = np.zeros((b, n_agents), dtype=np.int64)
        for i in range(n_agents):
            x, y = pos[:, i, 0], pos[:, i, 1]
            dist = np.abs(xs[None] - x[:, None, None]) + np.abs(ys[None] - y[:, None, None])
            dist = np.where(targets, dist, np.iinfo(np.int64).max)
            flat = dist.reshape(b, -1).argmin(axis=1)
            has = dist.reshape(b, -1)[games, flat] < np.iinfo(np.int64).max
            ty, tx = np.divmod(flat, n)
            targets[games[has], ty[has], tx[has]] = False  # claimed: later agents pick another tree
            dx, dy = tx - x, ty - y
            along_x = np.where(dx > 0, EAST, WEST)
            along_y = np.where(dy > 0, SOUTH, NORTH)
            first = np.where(np.abs(dx) >= np.abs(dy), along_x, along_y)
            second = np.where(np.abs(dx) >= np.abs(dy), along_y, along_x)
            second_ok = np.where(np.abs(dx) >= np.abs(dy), dy != 0, dx != 0)
            others = np.delete(pos, i, axis=1)
            a = np.where(self._free(first, x, y, others), first, STILL)
            a = np.where((a == STILL) & second_ok & self._free(second, x, y, others), second, a)
            a[~has | ((dx == 0) & (dy == 0))] = STILL
            actions[:, i] = a
        return actions

    @staticmethod
    def _free(action: np.ndarray, x: np.ndarray, y: np.ndarray, others: np.ndarray) -> np.ndarray:
        nx, ny = x + ACTION_DELTAS[action, 0], y + ACTION_DELTAS[action, 1]
        return ~((others[:, :, 0] == nx[:, None]) & (others[:, :, 1] == ny[:, None])).any(axis=1)
