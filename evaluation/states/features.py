"""What a game state looks like to the sPoA predictor and the tables: input planes and simple
descriptors (fire size, burnt trees, distance of the fire to each selfish region, ...).

Planes (``state_planes``, float32 ``(K, C, n, n)``, ``[y, x]``): the global state's planes
(``wildfire.kernels.write_states``: healthy, on fire, burnt, one per agent in index order), then one per
selfish region (its mask), then ``t / horizon`` everywhere: ``C = 3 + N + R + 1``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from wildfire import GameConfig, GameStates
from wildfire.kernels import write_states
from wildfire.layout import BURNT, HEALTHY, ON_FIRE, fire_boundary
from wildfire.simulator import region_masks


def n_planes(cfg: GameConfig) -> int:
    """C, the planes of ``state_planes`` for this game."""
    return 3 + cfg.n_agents + len(cfg.regions) + 1


def state_planes(cfg: GameConfig, states: GameStates) -> np.ndarray:
    """``(K, C, n, n)`` float32 input planes of K states (module doc)."""
    k, n = len(states), cfg.n
    flat = np.empty((k, cfg.state_size), dtype=np.float32)
    write_states(states.trees, states.positions, states.t, cfg.horizon, flat)
    base = flat[:, :-1].reshape(k, 3 + cfg.n_agents, n, n)
    regions = np.broadcast_to(region_masks(cfg).astype(np.float32), (k, len(cfg.regions), n, n))
    tplane = np.broadcast_to(flat[:, -1, None, None, None], (k, 1, n, n))
    return np.ascontiguousarray(np.concatenate([base, regions, tplane], axis=1))


def _distance_to_mask(cells: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per state, the smallest Manhattan distance from a ``cells`` (K, n, n) cell to a ``mask``
    (n, n) cell; 0 when they meet, ``2n`` when ``cells`` is empty."""
    n = mask.shape[0]
    yy, xx = np.mgrid[0:n, 0:n]
    my, mx = np.nonzero(mask)
    d = (np.abs(yy[..., None] - my) + np.abs(xx[..., None] - mx)).min(axis=-1)  # (n, n) to the mask
    big = np.where(cells, d[None], 2 * n)
    return big.reshape(len(cells), -1).min(axis=1)


def descriptor_names(cfg: GameConfig) -> list[str]:
    """The columns of ``descriptors``, in order."""
    r, a = range(len(cfg.regions)), range(cfg.n_agents)
    return [
        "t",
        "healthy",
        "burning",
        "burnt",
        "boundary",
        *[f"fire_dist_region{k}" for k in r],
        *[f"lost_region{k}" for k in r],
        *[f"agent{i}_fire_dist" for i in a],
    ]


def descriptors(cfg: GameConfig, states: GameStates) -> pd.DataFrame:
    """Simple descriptors of each state: step, tree counts, fire boundary length, Manhattan distance
    of the fire to each selfish region (0: burning inside it) and trees of it lost (burning or
    burnt), each agent's distance to the nearest burning tree (``2n`` when none burns)."""
    trees = states.trees
    fire = trees == ON_FIRE
    masks = region_masks(cfg)
    out: dict[str, np.ndarray] = {
        "t": states.t.astype(int),
        "healthy": (trees == HEALTHY).sum(axis=(1, 2)),
        "burning": fire.sum(axis=(1, 2)),
        "burnt": (trees == BURNT).sum(axis=(1, 2)),
        "boundary": fire_boundary(trees).sum(axis=(1, 2)),
    }
    for k, m in enumerate(masks):
        out[f"fire_dist_region{k}"] = _distance_to_mask(fire, m)
    for k, m in enumerate(masks):
        out[f"lost_region{k}"] = ((trees != HEALTHY) & m).sum(axis=(1, 2))
    n = cfg.n
    yy, xx = np.mgrid[0:n, 0:n]
    for i in range(cfg.n_agents):
        ax, ay = states.positions[:, i, 0], states.positions[:, i, 1]
        d = np.abs(yy[None] - ay[:, None, None]) + np.abs(xx[None] - ax[:, None, None])
        out[f"agent{i}_fire_dist"] = np.where(fire, d, 2 * n).reshape(len(states), -1).min(axis=1)
    return pd.DataFrame(out)[descriptor_names(cfg)]
