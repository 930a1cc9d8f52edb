"""The first layer of an actor, computed straight from the game state (inference only).

The observation is one-hot: every torus cell shows exactly one of healthy / on fire / burnt /
wall, plus one cell per other agent, plus the time. So ``W x`` is a sum of weight columns, and
it can be split by what is common to every state: for an agent at ``(ax, ay)``

    W x = H0[ay, ax] + sum_{non-healthy trees} D_s[rel] + sum_{other agents j} A_j[rel] + t/T * w_t

where ``H0`` is the pre-activation of an all-healthy forest seen from that position (walls
included), ``D_s = W[s] - W[healthy]`` per relative cell and ``rel`` the cell's position in the
agent's ego-centric torus. Only burning and burnt trees cost anything, which is exact (up to
float rounding) and far cheaper than 1281 dense products or 258 embedding rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wildfire.layout import obs_planes

from ..kernels.row_sums import add_rows


def first_layer_tables(w1: np.ndarray, n: int, n_agents: int) -> tuple[np.ndarray, ...]:
    """Tables ``(h0, d_state, d_agent, w_time)`` from a dense first-layer weight ``(H, D)``:
    ``h0 (n, n, H)`` per agent position, ``d_state (2 (n+1)^2, H)`` the burning rows then the
    burnt rows per relative cell, ``d_agent (N - 1, n+1, n+1, H)``, ``w_time (H,)``."""
    m = n + 1
    hidden, d = w1.shape
    c = obs_planes(n_agents)
    if d != c * m * m + 1:
        raise ValueError(f"first layer has {d} inputs, the game's observation {c * m * m + 1}")
    wt = np.ascontiguousarray(w1[:, :-1].T, dtype=np.float64).reshape(c, m, m, hidden)
    healthy, wall = wt[0], wt[3]
    # walls sit in row n - ay and column n - ax of the torus
    pos = np.arange(n)
    wall_row = (n - pos)[:, None] == np.arange(m)[None, :]  # [ay, r]
    wall_col = (n - pos)[:, None] == np.arange(m)[None, :]  # [ax, c]
    is_wall = wall_row[:, None, :, None] | wall_col[None, :, None, :]  # [ay, ax, r, c]
    h0 = healthy.sum(axis=(0, 1))[None, None, :] + np.einsum(
        "pqrc,rch->pqh", is_wall.astype(np.float64), wall - healthy
    )
    d_state = np.concatenate(
        [(wt[1] - healthy).reshape(m * m, hidden), (wt[2] - healthy).reshape(m * m, hidden)]
    )
    d_agent = wt[4:]
    f32 = np.float32
    return (
        np.ascontiguousarray(h0, dtype=f32),
        np.ascontiguousarray(d_state, dtype=f32),
        np.ascontiguousarray(d_agent, dtype=f32),
        np.ascontiguousarray(w1[:, -1], dtype=f32),
    )


@njit(cache=True, nogil=True)
def first_layer_from_state(trees, pos, t, horizon, agents, h0, d_state, d_agent, w_time, bias, out):
    """``out[b, i] = W obs(b, agents[i]) + bias`` for every game b, from trees and positions.

    Per game: one scan for the non-healthy trees (their table offsets ``(s - 1) m^2``), then per
    agent their rows at the agent's relative cells, summed by ``add_rows`` (torus wrap by one
    compare, no division)."""
    n_games, n = trees.shape[0], trees.shape[1]
    m = n + 1
    mm = m * m
    n_agents = pos.shape[1]
    hidden = out.shape[2]
    ys = np.empty(n * n, dtype=np.int64)
    xs = np.empty(n * n, dtype=np.int64)
    ss = np.empty(n * n, dtype=np.int64)
    offs = np.empty(n * n, dtype=np.int64)
    acc = np.empty(hidden, dtype=np.float32)
    for b in range(n_games):
        k = 0
        for y in range(n):
            for x in range(n):
                s = trees[b, y, x]
                ys[k] = y
                xs[k] = x
                ss[k] = (s - 1) * mm
                k += s != 0
        tt = np.float32(t[b] / horizon)
        for i in range(agents.shape[0]):
            a = agents[i]
            ax = pos[b, a, 0]
            ay = pos[b, a, 1]
            for q in range(k):
                r = ys[q] - ay
                if r < 0:
                    r += m
                c = xs[q] - ax
                if c < 0:
                    c += m
                offs[q] = ss[q] + r * m + c
            base = h0[ay, ax]
            for h in range(hidden):
                acc[h] = base[h] + bias[h] + tt * w_time[h]
            add_rows(acc, d_state, offs, 0, k)
            ch = 0
            for j in range(n_agents):
                if j == a:
                    continue
                r = pos[b, j, 1] - ay
                if r < 0:
                    r += m
                c = pos[b, j, 0] - ax
                if c < 0:
                    c += m
                row = d_agent[ch, r, c]
                for h in range(hidden):
                    acc[h] += row[h]
                ch += 1
            o = out[b, i]
            for h in range(hidden):
                o[h] = acc[h]
