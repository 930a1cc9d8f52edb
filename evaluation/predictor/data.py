"""The predictor's data and baselines: states with their Monte Carlo answers (from
``evaluation.states.evaluate`` folders and initial-state evaluations), a descriptor-only linear model, and
the MMDP run's own critic as an estimate of V_MMDP.

Targets are in the network's units (``predictor_model``): ``V / R`` (R the return range) and
``log sPoA``. States with an infinite or undefined sPoA (V_MMDP = 0) are left out, and counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from wildfire import BatchedWildfire, GameConfig, GameStates, config_from_dict
from wildfire.files import read_json, read_npz

from ..montecarlo.hoeffding import return_range
from ..montecarlo.store import EvalData, game_key
from ..poa.intervals import standard_error
from ..states.features import descriptor_names, descriptors
from ..states.sampling import from_arrays


@dataclass
class StateData:
    """K states, their initial fires and their Monte Carlo values."""

    states: GameStates
    origin: np.ndarray  # (K, 2) initial fire (x, y): the group of the held-out split
    v_mg: np.ndarray
    v_mmdp: np.ndarray
    spoa: np.ndarray
    critical: np.ndarray  # bool, the Monte Carlo critical flag (False for initial-state rows)
    scored: np.ndarray  # bool: rows the held-out metrics may score (the scored states folders)
    se_log_spoa: np.ndarray | None = None  # (K,) Monte Carlo standard error of log sPoA (delta method)

    def __len__(self) -> int:
        return len(self.states)

    def take(self, rows: np.ndarray) -> StateData:
        r = np.flatnonzero(rows) if np.asarray(rows).dtype == bool else np.asarray(rows)
        se = None if self.se_log_spoa is None else self.se_log_spoa[r]
        return StateData(
            self.states.take(r),
            self.origin[r],
            self.v_mg[r],
            self.v_mmdp[r],
            self.spoa[r],
            self.critical[r],
            self.scored[r],
            se,
        )

    @staticmethod
    def concat(parts: list[StateData]) -> StateData:
        se = (
            None
            if any(p.se_log_spoa is None for p in parts)
            else np.concatenate([p.se_log_spoa for p in parts])
        )
        return StateData(
            GameStates.concat([p.states for p in parts]),
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ("origin", "v_mg", "v_mmdp", "spoa", "critical", "scored")
            ),
            se,
        )

    def targets(self, cfg: GameConfig) -> np.ndarray:
        """(K, 3) float32: V_MG / R, V_MMDP / R, log sPoA."""
        r = return_range(cfg)
        return np.stack([self.v_mg / r, self.v_mmdp / r, np.log(self.spoa)], axis=1).astype(np.float32)


def se_log_ratio(v_mg: np.ndarray, v_mmdp: np.ndarray, se_mg: np.ndarray, se_mmdp: np.ndarray) -> np.ndarray:
    """Standard error of ``log(V_MG / V_MMDP)`` by the delta method (independent estimates):
    ``sqrt((se_mg / V_MG)^2 + (se_mmdp / V_MMDP)^2)``; inf where a value is 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        se = np.sqrt((se_mg / v_mg) ** 2 + (se_mmdp / v_mmdp) ** 2)
    return np.where(np.isfinite(se), se, np.inf)


def usable(d: StateData) -> np.ndarray:
    """Rows with a finite, positive sPoA (V_MMDP != 0)."""
    return np.isfinite(d.spoa) & (d.spoa > 0) & (d.v_mmdp != 0)


def load_states_folder(folder: str | Path, scored: bool = True) -> tuple[StateData, GameConfig, dict]:
    """A finished ``evaluation.states.evaluate`` folder: its states, values, game and summary (``scored``:
    its held-out rows are scored, False for a training-only folder)."""
    folder = Path(folder)
    for f in ("states.npz", "spoa_states.csv", "spoa_states.json"):
        if not (folder / f).exists():
            raise FileNotFoundError(f"{folder} is no finished states evaluation: it has no {f}")
    sampled = from_arrays(read_npz(folder / "states.npz"))
    table = pd.read_csv(folder / "spoa_states.csv")
    info = read_json(folder / "spoa_states.json")
    if len(table) != len(sampled):
        raise ValueError(f"{folder}: {len(table)} rows in spoa_states.csv for {len(sampled)} states")
    cfg = config_from_dict(info["settings"]["game"])
    data = StateData(
        sampled.states,
        sampled.origin,
        table.v_mg.to_numpy(float),
        table.v_mmdp.to_numpy(float),
        table.spoa.to_numpy(float),
        table.critical.to_numpy(bool),
        np.full(len(table), scored),
        se_log_ratio(
            table.v_mg.to_numpy(float),
            table.v_mmdp.to_numpy(float),
            table.se_mg.to_numpy(float),
            table.se_mmdp.to_numpy(float),
        ),
    )
    return data, cfg, info


def initial_states(cfg: GameConfig, centers: np.ndarray) -> GameStates:
    """The initial states (fire at each center, agents at their starts, step 0)."""
    sim = BatchedWildfire(cfg, batch_size=len(centers))
    sim.reset(fire_centers=np.asarray(centers))
    return sim.snapshot()


def initial_data(cfg: GameConfig, mg: EvalData, mm: EvalData) -> StateData:
    """Rows for the initial states of an MG and an MMDP evaluation of this game (sPoA, eq. 13)."""
    from ..poa.metrics import spoa_values

    if game_key(mg.meta["game"]) != game_key(cfg.to_dict()):
        raise ValueError(f"{mg.folder} evaluates another game than the states")
    if not np.array_equal(mg.centers, mm.centers):
        raise ValueError(f"{mg.folder} and {mm.folder} were evaluated on different states")
    v_mg, v_mm = mg.returns.mean(axis=1), mm.returns.mean(axis=1)
    se_mg = standard_error(mg.returns, one_episode=np.nan)
    se_mm = standard_error(mm.returns, one_episode=np.nan)
    k = len(mg.centers)
    return StateData(
        initial_states(cfg, mg.centers),
        mg.centers.astype(np.int64),
        v_mg,
        v_mm,
        spoa_values(v_mg, v_mm, "nonpositive"),
        np.zeros(k, bool),
        np.zeros(k, bool),
        se_log_ratio(v_mg, v_mm, se_mg, se_mm),
    )


class DescriptorLinear:
    """Ridge regression of the targets on standardised descriptors (``state_features``)."""

    def __init__(self, cfg: GameConfig, ridge: float = 1e-3) -> None:
        self.cfg, self.ridge = cfg, ridge

    def _x(self, states: GameStates) -> np.ndarray:
        return descriptors(self.cfg, states)[descriptor_names(self.cfg)].to_numpy(np.float64)

    def fit(self, states: GameStates, y: np.ndarray) -> DescriptorLinear:
        x = self._x(states)
        self.mu, self.sd = x.mean(axis=0), x.std(axis=0) + 1e-9
        a = np.hstack([(x - self.mu) / self.sd, np.ones((len(x), 1))])
        reg = self.ridge * len(x) * np.eye(a.shape[1])
        reg[-1, -1] = 0.0  # no penalty on the intercept
        self.w = np.linalg.solve(a.T @ a + reg, a.T @ np.asarray(y, np.float64))
        return self

    def predict(self, states: GameStates) -> np.ndarray:
        """(K, 3) predictions in target units."""
        x = (self._x(states) - self.mu) / self.sd
        return np.hstack([x, np.ones((len(x), 1))]) @ self.w


def critic_values(run: str | Path, cfg: GameConfig, states: GameStates) -> np.ndarray:
    """V_MMDP as the MMDP run's own SB3 critic sees it: the mean over agents of V(o_i) (every
    agent's reward is the social reward in the MMDP, so each V(o_i) estimates the social value)."""
    import torch

    from agents.learners import load_trained
    from agents.learners.model_state import has_state

    if not has_state(Path(run) / "model"):
        raise FileNotFoundError(
            f"{run} has no model.safetensors + model.json: the critic baseline needs the MMDP run's model state"
        )
    model = load_trained(run).models[0]
    sim = BatchedWildfire(cfg, batch_size=len(states))
    obs = sim.restore(None, states).reshape(-1, cfg.obs_size).copy()
    with torch.no_grad():
        v = model.policy.predict_values(torch.from_numpy(obs)).numpy().reshape(len(states), cfg.n_agents)
    return v.mean(axis=1).astype(np.float64)
