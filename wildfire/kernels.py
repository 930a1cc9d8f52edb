"""Numba kernels of the batched simulator: one step of many games, and their observations.

All randomness comes in as arrays of uniforms drawn by the caller from one seeded
``numpy.random.Generator``, so the kernels are pure functions of their inputs.
Tree states: 0 healthy, 1 on fire, 2 burnt. Positions are forest ``(x, y)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .layout import ACTION_DELTAS, BURNT, FIRST_AGENT_PLANE, HEALTHY, ON_FIRE, WALL_PLANE

_IGNITING, _BURNING_OUT = 3, 4  # transient marks inside one synchronous update

# neighbour offsets used for spread, in the order of the survival table q[d]
NEIGHBOUR_DELTAS = np.array([[0, -1], [1, 0], [0, 1], [-1, 0]], dtype=np.int64)  # N, E, S, W


@njit(cache=True)
def step_games(
    trees,
    pos,
    t,
    live,
    actions,
    order_keys,
    fire_u,
    q,
    p_out_free,
    p_out_agent,
    horizon,
    region_masks,
    agent_team,
    cooperative,
    w,
    rewards,
    social,
    new_fires,
    new_fires_region,
    counts,
    terminated,
    truncated,
):  # pragma: no cover - compiled
    """Advance every live game one step in place; write per-game outputs.

    ``q[d, y, x]`` is the probability that a burning neighbour in direction ``d`` does *not*
    ignite tree ``(x, y)`` (eq. 14 / eq. 21-22). ``p_out_*`` are the burn-out probabilities
    without and with an agent above (eq. 15).
    """
    n_games = actions.shape[0]
    n = trees.shape[1]
    occ = np.zeros((n, n), dtype=np.bool_)
    for b in range(n_games):
        terminated[b] = False
        truncated[b] = False
        if not live[b]:
            _clear_outputs(b, rewards, social, new_fires, new_fires_region)
            continue
        t[b] += 1
        # 1. moves, one agent at a time in a random order; walls and agents block
        _move_agents(pos[b], actions[b], order_keys[b], n)
        # 2. synchronous tree update from the pre-update grid
        _mark_occupied(occ, pos[b], True)
        _mark_updates(trees[b], occ, fire_u[b], q, p_out_free, p_out_agent)
        _mark_occupied(occ, pos[b], False)
        # 3. finalise, count, rewards
        n_new, burning = _finalise_trees(trees[b], region_masks, new_fires_region[b], counts[b])
        new_fires[b] = n_new
        social[b] = 0.0 - 0.5 * n_new
        _write_rewards(rewards[b], n_new, new_fires_region[b], agent_team, cooperative, w)
        if burning == 0:
            terminated[b] = True
            live[b] = False
        elif t[b] >= horizon:
            truncated[b] = True
            live[b] = False


@njit(cache=True)
def _clear_outputs(b, rewards, social, new_fires, new_fires_region):  # pragma: no cover - compiled
    """Zero the step outputs of game ``b``, which is over."""
    social[b] = 0.0
    new_fires[b] = 0
    for a in range(rewards.shape[1]):
        rewards[b, a] = 0.0
    for r in range(new_fires_region.shape[1]):
        new_fires_region[b, r] = 0


@njit(cache=True)
def _move_agents(pos, actions, order_keys, n):  # pragma: no cover - compiled
    """Move the agents of one game one at a time in the order of ``order_keys``; walls and agents block."""
    n_agents = actions.shape[0]
    order = np.argsort(order_keys)
    for k in range(n_agents):
        i = order[k]
        act = actions[i]
        if act == 0:
            continue
        nx = pos[i, 0] + ACTION_DELTAS[act, 0]
        ny = pos[i, 1] + ACTION_DELTAS[act, 1]
        if nx < 0 or ny < 0 or nx >= n or ny >= n:
            continue
        free = True
        for j in range(n_agents):
            if j != i and pos[j, 0] == nx and pos[j, 1] == ny:
                free = False
                break
        if free:
            pos[i, 0] = nx
            pos[i, 1] = ny


@njit(cache=True)
def _mark_occupied(occ, pos, value):  # pragma: no cover - compiled
    """Set (or clear) the cells under the agents of one game in ``occ``."""
    for a in range(pos.shape[0]):
        occ[pos[a, 1], pos[a, 0]] = value


@njit(cache=True)
def _mark_updates(g, occ, fire_u, q, p_out_free, p_out_agent):  # pragma: no cover - compiled
    """Mark the trees of one grid that ignite or burn out, reading the pre-update grid."""
    n = g.shape[0]
    for y in range(n):
        for x in range(n):
            s = g[y, x]
            if s == HEALTHY:
                keep = 1.0
                for d in range(4):
                    yy = y + NEIGHBOUR_DELTAS[d, 1]
                    xx = x + NEIGHBOUR_DELTAS[d, 0]
                    if 0 <= yy < n and 0 <= xx < n:
                        sn = g[yy, xx]
                        if sn == ON_FIRE or sn == _BURNING_OUT:
                            keep *= q[d, y, x]
                if fire_u[y, x] < 1.0 - keep:
                    g[y, x] = _IGNITING
            elif s == ON_FIRE:
                p = p_out_agent if occ[y, x] else p_out_free
                if fire_u[y, x] < p:
                    g[y, x] = _BURNING_OUT


@njit(cache=True)
def _finalise_trees(g, region_masks, fires_region, counts):  # pragma: no cover - compiled
    """Apply the marks of one grid; write its counts and new fires per region; return the new fires
    and the trees on fire."""
    n = g.shape[0]
    n_regions = region_masks.shape[0]
    n_new = 0
    for r in range(n_regions):
        fires_region[r] = 0
    healthy = 0
    burning = 0
    for y in range(n):
        for x in range(n):
            s = g[y, x]
            if s == _IGNITING:
                g[y, x] = ON_FIRE
                n_new += 1
                burning += 1
                for r in range(n_regions):
                    if region_masks[r, y, x]:
                        fires_region[r] += 1
            elif s == _BURNING_OUT:
                g[y, x] = BURNT
            elif s == ON_FIRE:
                burning += 1
            elif s == HEALTHY:
                healthy += 1
    counts[0] = healthy
    counts[1] = burning
    counts[2] = n * n - healthy - burning
    return n_new, burning


@njit(cache=True)
def _write_rewards(rewards, n_new, fires_region, agent_team, cooperative, w):  # pragma: no cover - compiled
    """Each agent's reward of one game: the shared one, or its own region's fires plus ``w`` times the others'."""
    for a in range(rewards.shape[0]):
        if cooperative:
            rewards[a] = 0.0 - 0.5 * n_new
        else:
            own = fires_region[agent_team[a]]
            rewards[a] = 0.0 - 0.5 * (own + w * (n_new - own))


@njit(cache=True)
def write_observations(trees, pos, t, horizon, games, out):  # pragma: no cover - compiled
    """Write the published env's ego-centric toroidal observation of every agent of ``games``.

    For agent a at forest ``(ax, ay)``, walled cell ``(X, Y)`` lands at column
    ``(X - ax - 1) mod (n+1)`` and row ``(Y - ay - 1) mod (n+1)``; the two wall columns (rows)
    fold onto one. Channels: healthy, on fire, burnt, wall, then other agents in index order;
    ``[channel, row, column]`` flattened, then ``t / horizon``.
    """
    n = trees.shape[1]
    m = n + 1
    plane = m * m
    n_agents = pos.shape[1]
    last = out.shape[2] - 1
    for gi in range(games.shape[0]):
        b = games[gi]
        g = trees[b]
        tt = np.float32(t[b] / horizon)
        for a in range(n_agents):
            o = out[b, a]
            o[:] = 0.0
            ax = pos[b, a, 0]
            ay = pos[b, a, 1]
            wall_col = n - ax  # column where walled X = 0 (and X = n+1) lands
            wall_row = n - ay
            for r in range(m):
                base = r * m
                if r == wall_row:
                    for c in range(m):
                        o[WALL_PLANE * plane + base + c] = 1.0
                    continue
                y = (ay + r) % m  # forest row for this observation row (r != wall_row)
                c = 0
                x = ax
                while c < m:
                    if c == wall_col:
                        o[WALL_PLANE * plane + base + c] = 1.0
                        x = 0
                    else:
                        o[g[y, x] * plane + base + c] = 1.0
                        x += 1
                    c += 1
            k = FIRST_AGENT_PLANE
            for j in range(n_agents):
                if j == a:
                    continue
                r = (pos[b, j, 1] - ay) % m
                c = (pos[b, j, 0] - ax) % m
                o[k * plane + r * m + c] = 1.0
                k += 1
            o[last] = tt


@njit(cache=True)
def write_states(trees, pos, t, horizon, out):  # pragma: no cover - compiled
    """Global state per game: one-hot tree planes (healthy, on fire, burnt), one plane per agent
    in index order, each ``[row, column]`` over the n x n forest, then ``t / horizon``."""
    n_games = trees.shape[0]
    n = trees.shape[1]
    plane = n * n
    n_agents = pos.shape[1]
    last = out.shape[1] - 1
    for b in range(n_games):
        o = out[b]
        o[:] = 0.0
        g = trees[b]
        for y in range(n):
            for x in range(n):
                o[g[y, x] * plane + y * n + x] = 1.0
        for a in range(n_agents):
            o[(3 + a) * plane + pos[b, a, 1] * n + pos[b, a, 0]] = 1.0
        o[last] = np.float32(t[b] / horizon)


@njit(cache=True)
def write_observation_indices(trees, pos, games, out):  # pragma: no cover - compiled
    """The non-zero entries of ``write_observations`` (all but the time feature) as flat indices.

    The observation is one-hot per cell, so each agent's has exactly ``K = (n+1)^2 + N - 1``
    ones: one per torus cell (its tree or wall channel), one per other agent. ``out[b, a]`` gets
    those K indices, cells in row-major order, then the other agents in index order. A dense
    first layer then equals a sum of K weight columns plus the time column (an embedding bag).
    """
    n = trees.shape[1]
    m = n + 1
    plane = m * m
    n_agents = pos.shape[1]
    for gi in range(games.shape[0]):
        b = games[gi]
        g = trees[b]
        for a in range(n_agents):
            o = out[b, a]
            ax = pos[b, a, 0]
            ay = pos[b, a, 1]
            wall_col = n - ax
            wall_row = n - ay
            k = 0
            for r in range(m):
                base = r * m
                if r == wall_row:
                    for c in range(m):
                        o[k] = WALL_PLANE * plane + base + c
                        k += 1
                    continue
                y = (ay + r) % m
                x = ax
                for c in range(m):
                    if c == wall_col:
                        o[k] = WALL_PLANE * plane + base + c
                        x = 0
                    else:
                        o[k] = g[y, x] * plane + base + c
                        x += 1
                    k += 1
            ch = FIRST_AGENT_PLANE
            for j in range(n_agents):
                if j == a:
                    continue
                r = (pos[b, j, 1] - ay) % m
                c = (pos[b, j, 0] - ax) % m
                o[k] = ch * plane + r * m + c
                k += 1
                ch += 1
