"""Replays: a few seeded episodes per initial fire, recorded compactly for the explorer page.

They are played in a pass of their own after the Monte Carlo, from the random streams of
``SeedSequence([seed, REPLAY_STREAM])`` (simulator, policy), so an evaluation's values are the
same with or without them. ``replays.npz`` in the evaluation folder (``store`` layout) holds:

- ``format`` (``REPLAYS_FORMAT``), ``seed``, ``centers`` int16 (S, 2) the fire centers (x, y);
- ``length`` int16 (S, R): steps played by replay r of state s;
- ``pos`` int8 (int16 for forests over 127 cells wide) (S, R, H + 1, N, 2): agent cells (x, y) before each step and after the last,
  frozen after the end;
- ``rewards`` float32 (S, R, H): the social reward (eq. 17) of each step, 0 after the end;
- ``changes`` int16 (K, 6): ``s, r, t, y, x, state``: cell (x, y) holds ``state`` from state t of
  the episode on; t = 0 rows are the initial fire, on an otherwise healthy forest.

``episode_summary`` turns one replay back into a ``evaluation.report.behaviour.Trajectories`` and gives its
discounted social return (``montecarlo``'s convention) and the Sec. V.C metrics
(``evaluation.report.behaviour.episode_metrics``): the explorer shows those numbers, never its own recomputation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from wildfire import BatchedWildfire, GameConfig, config_from_dict
from wildfire.checks import check_count
from wildfire.files import atomic_save_npz, read_npz
from wildfire.layout import BURNT, HEALTHY

from ..report.behaviour import METRICS, Trajectories, episode_metrics
from .episodes import needs_dense_obs
from .folder_names import EVAL_FILE, REPLAYS_FILE

REPLAYS_FORMAT = "wildfire-spoa/replays-v1"
REPLAY_EPISODES = 1  # replays per initial fire
REPLAY_STREAM = 0x5E7A  # second entropy word of the replays' SeedSequence (MC units use three words)


def replay_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The simulator and policy random streams of the replay pass."""
    a, b = np.random.SeedSequence([int(seed), REPLAY_STREAM]).spawn(2)
    return np.random.default_rng(a), np.random.default_rng(b)


@dataclass
class Replays:
    """The contents of ``replays.npz`` (see the module doc)."""

    seed: int
    centers: np.ndarray
    length: np.ndarray
    pos: np.ndarray
    rewards: np.ndarray
    changes: np.ndarray

    @property
    def episodes(self) -> int:
        return int(self.length.shape[1])


def record_replays(
    policy: object,
    cfg: GameConfig,
    centers: np.ndarray,
    seed: int,
    episodes: int = REPLAY_EPISODES,
    deterministic: bool = False,
) -> Replays:
    """Play ``episodes`` episodes from every center of ``centers`` (S, 2), all in one batch and with
    the same loop as ``episodes.simulate`` (uncompacted), keeping positions, rewards and changes."""
    check_count("episodes", episodes, 1)
    centers = np.asarray(centers, dtype=np.int64).reshape(-1, 2)
    s, r, h = centers.shape[0], int(episodes), cfg.horizon
    sim_rng, pol_rng = replay_streams(seed)
    sim = BatchedWildfire(cfg, batch_size=s * r, seed=0, autoreset=False, dense_obs=needs_dense_obs(policy))
    sim.rng = sim_rng
    sim.reset(fire_centers=np.repeat(centers, r, axis=0))
    pos = np.zeros((h + 1, s * r, cfg.n_agents, 2), dtype=np.int8 if cfg.n <= 127 else np.int16)
    rewards = np.zeros((h, s * r), dtype=np.float32)
    pos[0] = sim.pos
    prev = sim.trees.copy()
    g, yy, xx = np.nonzero(prev != HEALTHY)
    rows = [np.stack([g, np.zeros_like(g), yy, xx, prev[g, yy, xx]], axis=1)]
    t_end = 0
    with torch.inference_mode():
        for t in range(h):
            if not sim.live.any():
                break
            res = sim.step(policy.act(sim, pol_rng, deterministic=deterministic))
            rewards[t] = res.social_reward
            pos[t + 1] = sim.pos
            g, yy, xx = np.nonzero(sim.trees != prev)
            rows.append(np.stack([g, np.full_like(g, t + 1), yy, xx, sim.trees[g, yy, xx]], axis=1))
            prev = sim.trees.copy()
            t_end = t + 1
    pos[t_end + 1 :] = pos[t_end]
    ch = np.concatenate(rows).astype(np.int64)
    changes = np.stack([ch[:, 0] // r, ch[:, 0] % r, *ch[:, 1:].T], axis=1).astype(np.int16)
    return Replays(
        seed=int(seed),
        centers=centers.astype(np.int16),
        length=sim.t.reshape(s, r).astype(np.int16),
        pos=pos.transpose(1, 0, 2, 3).reshape(s, r, h + 1, cfg.n_agents, 2),
        rewards=rewards.T.reshape(s, r, h),
        changes=changes,
    )


def save_replays(folder: str | Path, rep: Replays) -> Path:
    """Write ``replays.npz`` into ``folder`` atomically."""

    path = Path(folder) / REPLAYS_FILE
    atomic_save_npz(
        path,
        format=np.array(REPLAYS_FORMAT),
        seed=np.array(rep.seed, dtype=np.int64),
        centers=rep.centers,
        length=rep.length,
        pos=rep.pos,
        rewards=rep.rewards,
        changes=rep.changes,
    )
    return path


def load_replays(folder: str | Path) -> Replays:
    """Read ``replays.npz`` of an evaluation folder; ``FileNotFoundError`` when it has none."""
    path = Path(folder) / REPLAYS_FILE
    if not path.exists():
        raise FileNotFoundError(f"{folder}: no {REPLAYS_FILE} (no replays recorded)")
    z = read_npz(path, ("format", "seed", "centers", "length", "pos", "rewards", "changes"))
    if str(z["format"]) != REPLAYS_FORMAT:
        raise ValueError(f"{path}: format = {str(z['format'])!r}, expected {REPLAYS_FORMAT!r}")
    return Replays(int(z["seed"]), z["centers"], z["length"], z["pos"], z["rewards"], z["changes"])


def has_replays(folder: str | Path, meta: dict) -> bool:
    """Whether ``folder`` holds replays of the evaluation described by ``meta`` (its states and seed)."""
    try:
        rep = load_replays(folder)
    except (FileNotFoundError, ValueError, KeyError, OSError):
        return False
    return rep.seed == int(meta["seed"]) and rep.centers.tolist() == [list(c) for c in meta["states"]]


def ensure_replays(policy: object, cfg: GameConfig, folder: str | Path) -> Path:
    """Record the replays of a finished evaluation folder unless it holds them already."""
    folder = Path(folder)
    meta = json.loads((folder / EVAL_FILE).read_text())
    if not has_replays(folder, meta):
        rep = record_replays(
            policy,
            cfg,
            np.asarray(meta["states"]),
            int(meta["seed"]),
            deterministic=bool(meta.get("deterministic", False)),
        )
        save_replays(folder, rep)
    return folder / REPLAYS_FILE


def ensure_replays_from_meta(folder: str | Path) -> Path:
    """``ensure_replays`` for a folder whose policy is rebuilt from its ``eval.json`` (a run folder or
    a baseline); for evaluations written before replays existed."""
    from .policies import build_policy, recorded_run

    folder = Path(folder)
    meta = json.loads((folder / EVAL_FILE).read_text())
    cfg = config_from_dict(meta["game"])
    pol = meta["policy"]
    if pol.get("type") == "run":
        try:
            spec = str(recorded_run(pol, folder))
        except FileNotFoundError as e:
            raise FileNotFoundError(f"{e}, so no replays can be recorded") from None
    elif pol.get("type") == "baseline":
        spec = pol["name"]
    else:
        raise ValueError(f"{folder}: policy type {pol.get('type')!r} cannot be rebuilt to record replays")
    return ensure_replays(build_policy(spec, cfg), cfg, folder)


def trajectory(rep: Replays, cfg: GameConfig, state: int, episode: int = 0) -> Trajectories:
    """Replay ``episode`` of ``state`` as a one-episode ``evaluation.report.behaviour.Trajectories`` (states 0..L)."""
    length = int(rep.length[state, episode])
    trees = np.full((length + 1, cfg.n, cfg.n), HEALTHY, dtype=np.uint8)
    ch = rep.changes[(rep.changes[:, 0] == state) & (rep.changes[:, 1] == episode)].astype(np.int64)
    for t, y, x, v in ch[:, 2:]:
        trees[t:, y, x] = v
    pos = rep.pos[state, episode, : length + 1].astype(np.int64)
    return Trajectories(trees[:, None], pos[:, None], np.array([length], dtype=np.int64))


def discounted_return(rewards: np.ndarray, gamma: float) -> float:
    """``sum_t gamma^t r_t`` over the steps, in the order and precision of ``episodes.simulate``."""
    g, disc = 0.0, 1.0
    for r in np.asarray(rewards, dtype=np.float32):
        g += disc * float(r)
        disc *= gamma
    return g


def episode_summary(rep: Replays, cfg: GameConfig, state: int, episode: int = 0) -> dict:
    """One replay's social return, length, trees burnt at the end and Sec. V.C metrics per agent."""
    tr = trajectory(rep, cfg, state, episode)
    length = int(tr.length[0])
    metrics = episode_metrics(tr, cfg)
    return {
        "social_return": discounted_return(rep.rewards[state, episode, :length], cfg.gamma),
        "length": length,
        "burnt": int((tr.trees[-1, 0] == BURNT).sum()),
        "metrics": {k: [float(v) for v in metrics[k][0]] for k in METRICS},
    }
