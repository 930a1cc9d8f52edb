"""The game's fixed encodings, defined once: tree states, actions, the observation layout, the
fire boundary. The simulator's kernels, the networks' one-hot layers, the state-based first
layer, the greedy script and the behaviour metrics all read them from here.

Observation of agent i (the published env's, ego-centric and toroidal): ``C = 4 + N - 1``
planes of ``P = (n + 1)^2`` cells (the walled grid folded onto an ``(n+1) x (n+1)`` torus with
agent i at its top-left corner), flattened ``[plane, row, column]``, then ``t / horizon``:
planes 0..3 are healthy / on fire / burnt / wall (exactly one set per cell), planes 4.. one cell
per other agent in index order.
"""

from __future__ import annotations

import math

import numpy as np

# tree states (the grid's values)
HEALTHY, ON_FIRE, BURNT = 0, 1, 2

# actions: 0 still, 1 north, 2 east, 3 south, 4 west; (dx, dy) with y pointing south
STILL, NORTH, EAST, SOUTH, WEST = range(5)
N_ACTIONS = 5
ACTION_DELTAS = np.array([[0, 0], [0, -1], [1, 0], [0, 1], [-1, 0]], dtype=np.int64)

# observation planes
WALL_PLANE = 3
FIRST_AGENT_PLANE = 4
N_CELL_PLANES = 4  # healthy, on fire, burnt, wall: one of them per cell

# the published environment (and the authors' scripts) count cells from the wall ring around the
# forest: their (x, y) is ours plus (WALL_OFFSET, WALL_OFFSET)
WALL_OFFSET = 1


def from_walled(x: int, y: int) -> tuple[int, int]:
    """Forest coordinates of the published environment's cell ``(x, y)``."""
    return int(x) - WALL_OFFSET, int(y) - WALL_OFFSET


def obs_side(n: int) -> int:
    """Side of the observation torus of an ``n x n`` forest: the two wall rings fold onto one."""
    return n + 1


def obs_planes(n_agents: int) -> int:
    """Planes C of an observation: the four cell planes, then one per other agent."""
    return N_CELL_PLANES + n_agents - 1


def obs_size(n: int, n_agents: int) -> int:
    """Length of one flat observation: ``C * (n+1)^2 + 1`` (the time last)."""
    return obs_planes(n_agents) * obs_side(n) ** 2 + 1


def infer_layout(in_features: int, n_planes: int | None = None) -> tuple[int, int]:
    """``(C, P)`` of an observation of ``in_features = C * P + 1`` floats.

    Given ``n_planes`` it is checked; else the largest square ``P`` dividing ``D - 1`` with at
    least four planes (the grid is much larger than the number of agents in every game here).
    """
    d = in_features - 1
    if n_planes is not None:
        p = d // n_planes if n_planes > 0 else 0
        if n_planes < N_CELL_PLANES or d % n_planes or p < 4 or math.isqrt(p) ** 2 != p:
            raise ValueError(
                f"onehot_planes = {n_planes} does not fit {in_features} = C * (n+1)^2 + 1 inputs"
            )
        return n_planes, p
    for m in range(math.isqrt(d // N_CELL_PLANES), 1, -1):
        if d % (m * m) == 0:
            return d // (m * m), m * m
    raise ValueError(
        f"{in_features} inputs is no one-hot observation layout (C >= 4 planes of (n+1)^2 cells + 1)"
    )


def wall_action_masks(pos: np.ndarray, n: int) -> np.ndarray:
    """``(..., N, 5)`` bool from positions ``(..., N, 2)``: which actions stay inside the forest."""
    nxt = pos[..., :, None, :].astype(np.int64) + ACTION_DELTAS
    return ((nxt >= 0) & (nxt < n)).all(axis=-1)


def fire_boundary(trees: np.ndarray) -> np.ndarray:
    """Bool array like ``trees (..., n, n)``: burning trees with a healthy 4-neighbour (the trees
    that can still spread; the paper's fire boundary, Sec. V.C)."""
    healthy = trees == HEALTHY
    near = np.zeros_like(healthy)
    near[..., 1:, :] |= healthy[..., :-1, :]
    near[..., :-1, :] |= healthy[..., 1:, :]
    near[..., :, 1:] |= healthy[..., :, :-1]
    near[..., :, :-1] |= healthy[..., :, 1:]
    return (trees == ON_FIRE) & near
