"""Behaviour metrics of Sec. V.C per agent and initial state, from trajectories recorded in the batched simulator.

An episode of length L has decision states ``s_0 .. s_{L-1}`` (trees and agent positions before
each step) and the final state ``s_L``. All metrics lie in [0, 1]:

- visitation: fraction of the L decision states the agent spent at each cell;
- BA (eq. 19-20): ``d_t`` is the Manhattan distance to the nearest fire-boundary tree (on fire
  with a healthy 4-neighbour) in ``s_t``; ``u_t = 1`` if ``d_{t+1} < d_t`` or ``d_{t+1} = d_t = 0``,
  else 0 (also 0 if either state has no boundary, and for ``t >= L``). We use the exponent
  ``gamma^t`` (t from 0): with eq. 20's printed ``gamma^(t-1)`` the maximum would be ``1/gamma > 1``;
  ``BA = (1 - gamma) / (1 - gamma^H) * sum_{t=0}^{H-1} gamma^t u_t`` with H the horizon.
- d_agents: per step the mean Manhattan distance to every other agent, averaged over the L
  decision states, divided by ``2 (n - 1)`` (0 with one agent);
- d_SR: Manhattan distance to the agent's team region (0 inside), averaged, divided by ``2 (n - 1)``;
- TOF / TOF_SR: fraction of decision states with the agent over a burning tree (inside its region).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch

from wildfire import BatchedWildfire, GameConfig
from wildfire.layout import fire_boundary

from ..montecarlo.episodes import needs_dense_obs

METRICS = ("BA", "d_agents", "d_SR", "TOF", "TOF_SR")


@dataclass
class Trajectories:
    """Recorded episodes: ``trees (T+1, B, n, n)`` uint8 [y, x], ``pos (T+1, B, N, 2)`` (x, y), ``length (B,)``."""

    trees: np.ndarray
    pos: np.ndarray
    length: np.ndarray


def record_trajectories(
    policy: object,
    cfg: GameConfig,
    center: tuple[int, int],
    episodes: int,
    seed: int = 0,
    deterministic: bool = False,
) -> Trajectories:
    """Play ``episodes`` episodes from fire ``center`` and keep every state (frozen after the end)."""
    ss = np.random.SeedSequence([int(seed), 0xBE4A])
    r_sim, r_pol = (np.random.default_rng(x) for x in ss.spawn(2))
    sim = BatchedWildfire(
        cfg, batch_size=episodes, seed=0, autoreset=False, dense_obs=needs_dense_obs(policy)
    )
    sim.rng = r_sim
    sim.reset(fire_centers=np.asarray(center))
    trees = [sim.trees.copy()]
    pos = [sim.pos.copy()]
    with torch.inference_mode():
        for _ in range(cfg.horizon):
            if not sim.live.any():
                break
            sim.step(policy.act(sim, r_pol, deterministic=deterministic))
            trees.append(sim.trees.copy())
            pos.append(sim.pos.copy())
    return Trajectories(np.stack(trees), np.stack(pos).astype(np.int64), sim.t.astype(np.int64).copy())


def _step_mask(traj: Trajectories) -> np.ndarray:
    """(T, B) True for the decision states t < L of each episode (T = recorded states - 1, at least 1)."""
    t = np.arange(max(1, traj.trees.shape[0] - 1))[:, None]
    return t < traj.length[None, :]


def boundary_distance(trees: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """(T, B, N) Manhattan distance to the nearest fire-boundary tree; inf where there is none."""
    bnd = fire_boundary(trees)  # (T, B, n, n)
    n = trees.shape[-1]
    ys, xs = np.mgrid[0:n, 0:n]
    out = np.empty(pos.shape[:-1])
    for a in range(pos.shape[2]):
        d = np.abs(xs - pos[:, :, a, 0, None, None]) + np.abs(ys - pos[:, :, a, 1, None, None])
        out[:, :, a] = np.where(bnd, d, np.inf).min(axis=(-2, -1))
    return out


def episode_metrics(traj: Trajectories, cfg: GameConfig) -> dict[str, np.ndarray]:
    """Each metric per episode and agent, arrays (B, N)."""
    t_states = max(1, traj.trees.shape[0] - 1)
    trees, pos = traj.trees[:t_states], traj.pos[:t_states]
    mask = _step_mask(traj)  # (T, B)
    steps = np.maximum(mask.sum(axis=0), 1)[:, None].astype(float)  # (B, 1)
    m3 = mask[:, :, None]
    n, na, gamma, h = cfg.n, cfg.n_agents, cfg.gamma, cfg.horizon
    norm = 2.0 * (n - 1)
    # BA
    d = boundary_distance(traj.trees, traj.pos)  # (T+1, B, N)
    if d.shape[0] > 1:
        d0, d1 = d[:-1], d[1:]
        with np.errstate(invalid="ignore"):
            u = (np.isfinite(d0) & np.isfinite(d1)) & ((d1 < d0) | ((d1 == 0) & (d0 == 0)))
        u &= m3
        disc = gamma ** np.arange(u.shape[0], dtype=float)
        scale = (1 - gamma) / (1 - gamma**h) if gamma < 1 else 1.0 / h
        ba = scale * np.einsum("t,tba->ba", disc, u.astype(float))
    else:
        ba = np.zeros((traj.length.size, na))
    # d_agents
    if na > 1:
        diff = np.abs(pos[:, :, :, None, :] - pos[:, :, None, :, :]).sum(-1)  # (T, B, N, N)
        pair = diff.sum(-1) / (na - 1)
        d_agents = (pair * m3).sum(0) / steps / norm
    else:
        d_agents = np.zeros((traj.length.size, na))
    # d_SR, TOF, TOF_SR
    team = np.asarray(cfg.agent_team)
    x0 = np.array([cfg.regions[k].x_range[0] for k in team])
    x1 = np.array([cfg.regions[k].x_range[1] for k in team])
    y0 = np.array([cfg.regions[k].y_range[0] for k in team])
    y1 = np.array([cfg.regions[k].y_range[1] for k in team])
    px, py = pos[..., 0], pos[..., 1]
    dsr = np.maximum(np.maximum(x0 - px, px - x1), 0) + np.maximum(np.maximum(y0 - py, py - y1), 0)
    d_sr = (dsr * m3).sum(0) / steps / norm
    tb = np.arange(trees.shape[0])[:, None, None], np.arange(trees.shape[1])[None, :, None]
    over = trees[tb[0], tb[1], py, px] == 1  # (T, B, N)
    inside = (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
    tof = (over & m3).sum(0) / steps
    tof_sr = (over & inside & m3).sum(0) / steps
    return {"BA": ba, "d_agents": d_agents, "d_SR": d_sr, "TOF": tof, "TOF_SR": tof_sr}


def visitation(traj: Trajectories, cfg: GameConfig) -> np.ndarray:
    """(N, n, n) [agent, y, x]: per-episode fraction of decision states at each cell, averaged over episodes."""
    t_states = max(1, traj.trees.shape[0] - 1)
    pos = traj.pos[:t_states]
    mask = _step_mask(traj)
    steps = np.maximum(mask.sum(axis=0), 1).astype(float)
    out = np.zeros((cfg.n_agents, cfg.n, cfg.n))
    for a in range(cfg.n_agents):
        w = (mask / steps[None, :]).ravel()
        np.add.at(out[a], (pos[:, :, a, 1].ravel(), pos[:, :, a, 0].ravel()), w)
    return out / traj.length.size


def behaviour_table(traj: Trajectories, cfg: GameConfig, label: str = "") -> pd.DataFrame:
    """Mean and std over episodes of every metric, one row per agent: ``label, agent, <metric>, <metric>_std``."""
    em = episode_metrics(traj, cfg)
    rows = []
    for a in range(cfg.n_agents):
        row = {"label": label, "agent": a}
        for k in METRICS:
            row[k] = float(em[k][:, a].mean())
            row[f"{k}_std"] = float(em[k][:, a].std())
        rows.append(row)
    return pd.DataFrame(rows)
