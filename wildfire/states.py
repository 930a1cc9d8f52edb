"""Full game states held as arrays: what ``BatchedWildfire.snapshot`` returns and ``restore`` puts
back exactly (tree grid, agent positions in index order, step count).

A ``GameStates`` of K states: ``trees`` uint8 (K, n, n) indexed ``[y, x]`` (``layout`` tree
states), ``positions`` int32 (K, N, 2) agent ``(x, y)``, ``t`` int32 (K,) steps already played.
The step count is part of the state: the horizon is finite, so a value from step t is the
discounted return over the remaining ``horizon - t`` steps.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GameStates:
    """K full game states (see the module doc)."""

    trees: np.ndarray
    positions: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        trees = np.ascontiguousarray(self.trees, dtype=np.uint8)
        pos = np.ascontiguousarray(self.positions, dtype=np.int32)
        t = np.ascontiguousarray(self.t, dtype=np.int32).reshape(-1)
        if trees.ndim != 3 or trees.shape[1] != trees.shape[2]:
            raise ValueError(f"trees has shape {trees.shape}, expected (K, n, n)")
        k = trees.shape[0]
        if pos.ndim != 3 or pos.shape[0] != k or pos.shape[2] != 2:
            raise ValueError(f"positions has shape {pos.shape}, expected ({k}, N, 2)")
        if t.shape != (k,):
            raise ValueError(f"t has shape {t.shape}, expected ({k},)")
        object.__setattr__(self, "trees", trees)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "t", t)

    def __len__(self) -> int:
        return int(self.trees.shape[0])

    def take(self, rows: np.ndarray | list[int]) -> GameStates:
        """The states at ``rows`` (repeats allowed), as a new ``GameStates``."""
        r = np.asarray(rows, dtype=np.int64)
        return GameStates(self.trees[r], self.positions[r], self.t[r])

    @staticmethod
    def concat(parts: list[GameStates]) -> GameStates:
        """The states of ``parts`` one after the other."""
        return GameStates(
            np.concatenate([p.trees for p in parts]),
            np.concatenate([p.positions for p in parts]),
            np.concatenate([p.t for p in parts]),
        )

    def arrays(self) -> dict[str, np.ndarray]:
        """``{"trees", "positions", "t"}``, for ``np.savez``."""
        return {"trees": self.trees, "positions": self.positions, "t": self.t}

    def sha256(self) -> str:
        """A digest of the exact states (dtype, shape and bytes of every array)."""
        h = hashlib.sha256()
        for name, a in self.arrays().items():
            h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
            h.update(a.tobytes())
        return h.hexdigest()
