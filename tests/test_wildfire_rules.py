"""Each rule of the game on hand-built states (reference-env.md, "One step, in order").

Coordinates: trees are indexed ``[y, x]``, positions are ``(x, y)``; 0 healthy, 1 on fire, 2 burnt.
Actions: 0 still, 1 north (y - 1), 2 east (x + 1), 3 south (y + 1), 4 west (x - 1).

Statistical tests use fixed seeds and accept a frequency ``k / m`` when it lies within
``TOL_SE = 5`` standard errors of a binomial proportion, ``5 * sqrt(p (1 - p) / m)``, of the rule's
probability ``p`` (a false alarm about once in 1.7 million runs per check).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildfire import BatchedWildfire, GameConfig, Region, load_scenario

H, F, X = 0, 1, 2  # healthy, on fire, burnt
STILL, NORTH, EAST, SOUTH, WEST = range(5)
TOL_SE = 5.0


def small_config(n: int = 5, n_agents: int = 2, **kw) -> GameConfig:
    """An n x n game with one team holding one 1 x 1 region; agents start on the bottom row."""
    base = dict(
        n=n,
        n_agents=n_agents,
        teams=(tuple(range(n_agents)),),
        regions=(Region((n // 2, n // 2), 1, 1),),
        agent_starts=tuple((i, n - 1) for i in range(n_agents)),
    )
    base.update(kw)
    return GameConfig(**base)


def sim_in_state(cfg: GameConfig, trees, positions, batch: int = 1, seed: int = 0, t: int = 0):
    """A frozen-mode simulator of ``batch`` copies of one hand-built state."""
    sim = BatchedWildfire(cfg, batch_size=batch, seed=seed, autoreset=False)
    sim.set_state(None, np.asarray(trees), np.asarray(positions), t)
    return sim


def step_all(sim: BatchedWildfire, actions):
    """Step every game with the same per-agent ``actions``."""
    return sim.step(np.broadcast_to(np.asarray(actions), (sim.batch_size, sim.n_agents)))


def assert_frequency(hits: int, m: int, p: float) -> None:
    """``hits / m`` equals ``p`` exactly when p is 0 or 1, else within 5 binomial standard errors."""
    if p in (0.0, 1.0):
        assert hits == p * m
        return
    tol = TOL_SE * math.sqrt(p * (1 - p) / m)
    assert abs(hits / m - p) <= tol, f"frequency {hits / m:.4f} vs p = {p:.4f} (tolerance {tol:.4f})"


def burnt_grid(n: int = 5) -> np.ndarray:
    """An all-burnt grid: nothing can change unless cells are set otherwise."""
    return np.full((n, n), X, dtype=np.uint8)


# ---- moves ------------------------------------------------------------------------------------
STATIC = dict(alpha=0.0, beta=1.0, delta_beta=0.0)  # trees never change


def static_grid(n: int = 5) -> np.ndarray:
    """Burnt everywhere but one burning corner tree (keeps the game live, never spreads)."""
    g = burnt_grid(n)
    g[0, n - 1] = F
    return g


@pytest.mark.parametrize(
    ("action", "expected"),
    [(STILL, (2, 2)), (NORTH, (2, 1)), (EAST, (3, 2)), (SOUTH, (2, 3)), (WEST, (1, 2))],
)
def test_each_action_moves_one_cell_in_its_direction(action, expected):
    """0 still, 1 north (y - 1), 2 east (x + 1), 3 south (y + 1), 4 west (x - 1)."""
    sim = sim_in_state(small_config(**STATIC), static_grid(), [(2, 2), (0, 4)])
    step_all(sim, [action, STILL])
    assert tuple(sim.pos[0, 0]) == expected


@pytest.mark.parametrize(
    ("start", "action"),
    [((0, 2), WEST), ((4, 2), EAST), ((2, 0), NORTH), ((2, 4), SOUTH), ((0, 0), NORTH), ((0, 0), WEST)],
)
def test_walls_block_moves_out_of_the_forest(start, action):
    """A move into the wall ring leaves the agent where it was."""
    sim = sim_in_state(small_config(**STATIC), static_grid(), [start, (3, 3)])
    step_all(sim, [action, STILL])
    assert tuple(sim.pos[0, 0]) == start


def test_an_agent_that_stays_blocks_a_move_into_its_cell():
    """Agent 0 moving east into still agent 1 is blocked, in every move order."""
    sim = sim_in_state(small_config(**STATIC), static_grid(), [(1, 2), (2, 2)], batch=200)
    step_all(sim, [EAST, STILL])
    assert (sim.pos[:, 0] == (1, 2)).all() and (sim.pos[:, 1] == (2, 2)).all()


def test_two_agents_never_swap_places():
    """Facing agents moving into each other's cells both stay, in every move order."""
    sim = sim_in_state(small_config(**STATIC), static_grid(), [(1, 2), (2, 2)], batch=200)
    step_all(sim, [EAST, WEST])
    assert (sim.pos[:, 0] == (1, 2)).all() and (sim.pos[:, 1] == (2, 2)).all()


def test_agents_can_enter_trees_in_any_state():
    """Healthy, burning and burnt trees can all be entered."""
    g = static_grid()
    g[2, 1], g[2, 3], g[1, 2] = H, F, X
    sim = sim_in_state(small_config(**STATIC), g, [(2, 2), (0, 4)], batch=3)
    sim.step(np.array([[WEST, STILL], [EAST, STILL], [NORTH, STILL]]))
    assert sim.pos[:, 0].tolist() == [[1, 2], [3, 2], [2, 1]]


def test_random_move_order_lets_a_follower_enter_a_cell_just_left_half_the_time():
    """Agent 1 leaves east; agent 0 behind it follows iff agent 1 moved first (p = 1/2)."""
    m = 4000
    sim = sim_in_state(small_config(**STATIC), static_grid(), [(1, 2), (2, 2)], batch=m, seed=1)
    step_all(sim, [EAST, EAST])
    assert (sim.pos[:, 1] == (3, 2)).all()  # the leader always moves
    followed = (sim.pos[:, 0] == (2, 2)).all(axis=1)
    stayed = (sim.pos[:, 0] == (1, 2)).all(axis=1)
    assert (followed | stayed).all()
    assert_frequency(int(followed.sum()), m, 0.5)


def test_random_move_order_is_a_uniform_permutation_of_three_agents():
    """In a column of three moving east, the last moves iff the order is 2, 1, 0 (p = 1/6)."""
    m = 6000
    cfg = small_config(n_agents=3, **STATIC)
    sim = sim_in_state(cfg, static_grid(), [(0, 2), (1, 2), (2, 2)], batch=m, seed=2)
    step_all(sim, [EAST, EAST, EAST])
    moved = sim.pos[:, :, 0] - np.array([0, 1, 2])
    assert (moved[:, 2] == 1).all()
    assert_frequency(int(moved[:, 1].sum()), m, 1 / 2)  # agent 2 before agent 1
    assert_frequency(int(moved[:, 0].sum()), m, 1 / 6)  # 2 before 1 before 0
    assert not ((moved[:, 0] == 1) & (moved[:, 1] == 0)).any()


def test_two_agents_racing_for_one_cell_each_win_half_the_time():
    """Agents on both sides of a free cell move into it: the first in the order wins."""
    m = 4000
    sim = sim_in_state(small_config(**STATIC), static_grid(), [(1, 2), (3, 2)], batch=m, seed=3)
    step_all(sim, [EAST, WEST])
    won0 = (sim.pos[:, 0] == (2, 2)).all(axis=1)
    won1 = (sim.pos[:, 1] == (2, 2)).all(axis=1)
    assert (won0 ^ won1).all()
    assert_frequency(int(won0.sum()), m, 0.5)


# ---- ignition ---------------------------------------------------------------------------------
NEIGHBOURS = [(2, 1), (3, 2), (2, 3), (1, 2)]  # (x, y) of the N, E, S, W neighbours of (2, 2)


def ignition_state(f: int) -> np.ndarray:
    """Healthy (2, 2) with f burning neighbours, everything else burnt but a far burning corner."""
    g = burnt_grid()
    g[0, 4] = F  # keeps the game live when f = 0
    g[2, 2] = H
    for x, y in NEIGHBOURS[:f]:
        g[y, x] = F
    return g


@pytest.mark.parametrize("f", [0, 1, 2, 3, 4])
def test_ignition_probability_is_one_minus_survival_to_the_power_of_burning_neighbours(f):
    """Eq. 14: a healthy tree with f burning neighbours ignites with 1 - (1 - alpha)^f."""
    alpha, m = 0.3, 20000
    cfg = small_config(alpha=alpha, beta=1.0, delta_beta=0.0)
    sim = sim_in_state(cfg, ignition_state(f), [(0, 0), (4, 4)], batch=m, seed=10 + f)
    r = step_all(sim, [STILL, STILL])
    ignited = sim.trees[:, 2, 2] == F
    assert_frequency(int(ignited.sum()), m, 1 - (1 - alpha) ** f)
    assert (r.new_fires == ignited).all()


@pytest.mark.parametrize("f", [1, 2, 3, 4])
def test_alpha_one_always_and_alpha_zero_never_ignites(f):
    """alpha = 1 ignites every tree next to a fire; alpha = 0 none."""
    for alpha, expected in ((1.0, F), (0.0, H)):
        cfg = small_config(alpha=alpha, beta=1.0, delta_beta=0.0)
        sim = sim_in_state(cfg, ignition_state(f), [(0, 0), (4, 4)], batch=50)
        step_all(sim, [STILL, STILL])
        assert (sim.trees[:, 2, 2] == expected).all()


def test_fire_spreads_only_to_the_four_neighbours_and_synchronously():
    """With alpha = 1 one step ignites exactly the 4-neighbours of the old fire, not further."""
    cfg = small_config(alpha=1.0, beta=1.0, delta_beta=0.0)
    g = np.zeros((5, 5), dtype=np.uint8)
    g[2, 2] = F
    sim = sim_in_state(cfg, g, [(0, 0), (4, 4)])
    r = step_all(sim, [STILL, STILL])
    expected = np.zeros((5, 5), dtype=np.uint8)
    expected[2, 1:4] = F
    expected[1:4, 2] = F
    np.testing.assert_array_equal(sim.trees[0], expected)
    assert r.new_fires[0] == 4


def test_burnt_trees_stay_burnt_and_do_not_spread():
    """Burnt is final; a burnt neighbour does not ignite anything."""
    cfg = small_config(alpha=1.0, beta=1.0, delta_beta=0.0)
    g = np.zeros((5, 5), dtype=np.uint8)
    g[2, 2], g[0, 0] = X, F
    sim = sim_in_state(cfg, g, [(4, 0), (4, 4)])
    step_all(sim, [STILL, STILL])
    assert sim.trees[0, 2, 2] == X
    assert sim.trees[0, 2, 1] == H and sim.trees[0, 1, 2] == H


def test_a_tree_ignited_in_a_step_cannot_burn_out_in_it():
    """With alpha = 1 and burn-out certain, the old fire burns out and the new one is on fire."""
    cfg = small_config(alpha=1.0, beta=0.0, delta_beta=0.0)
    g = burnt_grid()
    g[2, 2], g[2, 3] = F, H
    sim = sim_in_state(cfg, g, [(0, 0), (4, 4)])
    step_all(sim, [STILL, STILL])
    assert sim.trees[0, 2, 2] == X and sim.trees[0, 2, 3] == F


# ---- wind (windy1's field, eq. 22 with the wind read at the burning neighbour) ---------------
def windy_config(down: float, cross: float, up: float) -> GameConfig:
    """windy1 with the given spread rates; fires never burn out."""
    return load_scenario("windy1", wind=dict(alpha_down=down, alpha_cross=cross, alpha_up=up), beta=1.0)


def spread_from(cfg: GameConfig, fire: tuple[int, int], batch: int = 1, seed: int = 0):
    """One still step from one burning tree among healthy neighbours (all else burnt)."""
    g = burnt_grid(cfg.n)
    x, y = fire
    g[y, x] = F
    for dx, dy in ((0, -1), (1, 0), (0, 1), (-1, 0)):
        if 0 <= x + dx < cfg.n and 0 <= y + dy < cfg.n:
            g[y + dy, x + dx] = H
    sim = sim_in_state(cfg, g, [(0, 0), (cfg.n - 1, cfg.n - 1)], batch=batch, seed=seed)
    step_all(sim, [STILL, STILL])
    return sim


def ignited_neighbours(sim: BatchedWildfire, fire: tuple[int, int]) -> set[str]:
    """Which of the N/E/S/W neighbours of ``fire`` burn in game 0."""
    x, y = fire
    names = {"N": (x, y - 1), "E": (x + 1, y), "S": (x, y + 1), "W": (x - 1, y)}
    n = sim.n
    return {k for k, (cx, cy) in names.items() if 0 <= cx < n and 0 <= cy < n and sim.trees[0, cy, cx] == F}


# forest cells of windy1 (n = 15, walled side 17): east wind in the bulk, west wind in the central
# block (forest 4..9 in x and y), (0, +1) in the bands y = 0 and y = 14.
@pytest.mark.parametrize(
    ("fire", "down", "cross", "up"),
    [
        ((2, 11), {"E"}, {"N", "S"}, {"W"}),  # bulk: wind east
        ((6, 6), {"W"}, {"N", "S"}, {"E"}),  # central block: wind west
        ((7, 0), {"S"}, {"E", "W"}, set()),  # top band: wind (0, +1); nothing north of row 0
        ((7, 14), set(), {"E", "W"}, {"N"}),  # bottom band: wind (0, +1); nothing south of row 14
    ],
)
def test_wind_spreads_downwind_crosswind_and_upwind_at_their_own_rates(fire, down, cross, up):
    """Eq. 22: the rate is alpha_down, alpha_cross or alpha_up by <W(burning tree), direction>."""
    assert ignited_neighbours(spread_from(windy_config(1.0, 0.0, 0.0), fire), fire) == down
    assert ignited_neighbours(spread_from(windy_config(0.0, 1.0, 0.0), fire), fire) == cross
    assert ignited_neighbours(spread_from(windy_config(0.0, 0.0, 1.0), fire), fire) == up


def test_wind_is_read_at_the_burning_neighbour_on_a_zone_border():
    """Fire at (3, 6) (east wind) spreads east into the west-wind block at alpha_down (the paper)."""
    fire = (3, 6)
    assert "E" in ignited_neighbours(spread_from(windy_config(1.0, 0.0, 0.0), fire), fire)
    assert "E" not in ignited_neighbours(spread_from(windy_config(0.0, 0.0, 1.0), fire), fire)


def test_wind_ignition_with_two_burning_neighbours_multiplies_survival():
    """Eq. 21: a tree between an upwind and a downwind fire ignites with 1 - (1-a_down)(1-a_up)."""
    down, cross, up, m = 0.4, 0.3, 0.2, 20000
    cfg = windy_config(down, cross, up)
    g = burnt_grid(cfg.n)
    g[11, 2], g[11, 3], g[11, 4] = F, H, F  # bulk zone, wind east: (2,11) -> (3,11) is downwind
    sim = sim_in_state(cfg, g, [(0, 0), (14, 14)], batch=m, seed=20)
    step_all(sim, [STILL, STILL])
    assert_frequency(int((sim.trees[:, 11, 3] == F).sum()), m, 1 - (1 - down) * (1 - up))


def test_wind_config_matches_the_no_wind_game_when_all_rates_equal_alpha():
    """With alpha_down = alpha_cross = alpha_up = alpha the windy game is the plain one."""
    a = load_scenario("windy1", wind=dict(alpha_down=0.15, alpha_cross=0.15, alpha_up=0.15))
    b = load_scenario("windy1", wind=None)
    sa, sb = BatchedWildfire(a, 64, seed=5), BatchedWildfire(b, 64, seed=5)
    rng = np.random.default_rng(0)
    for _ in range(20):
        act = rng.integers(0, 5, (64, 2))
        sa.step(act)
        sb.step(act)
    np.testing.assert_array_equal(sa.trees, sb.trees)


# ---- burn-out ---------------------------------------------------------------------------------
def burnout_run(beta: float, delta_beta: float, agent_on_fire: bool, m: int, seed: int):
    """One still step of a single burning tree at (2, 2), with or without an agent above it."""
    cfg = small_config(alpha=0.0, beta=beta, delta_beta=delta_beta)
    g = burnt_grid()
    g[2, 2] = F
    first = (2, 2) if agent_on_fire else (0, 0)
    sim = sim_in_state(cfg, g, [first, (4, 4)], batch=m, seed=seed)
    r = step_all(sim, [STILL, STILL])
    return sim, r


@pytest.mark.parametrize("agent_on_fire", [False, True])
def test_burn_out_probability_with_and_without_retardant(agent_on_fire):
    """Eq. 15: a burning tree burns out with 1 - beta, or 1 - beta + delta_beta under an agent."""
    beta, delta_beta, m = 0.6, 0.3, 20000
    sim, r = burnout_run(beta, delta_beta, agent_on_fire, m, seed=30 + agent_on_fire)
    out = sim.trees[:, 2, 2] == X
    assert_frequency(int(out.sum()), m, 1 - beta + delta_beta * agent_on_fire)
    assert (r.terminated == out).all()  # the only fire: out means the episode is over


def test_beta_one_never_burns_out_and_full_retardant_always_puts_out():
    """beta = 1: no burn-out without an agent; delta_beta = 1: always out under an agent."""
    sim, _ = burnout_run(1.0, 1.0, agent_on_fire=False, m=100, seed=0)
    assert (sim.trees[:, 2, 2] == F).all()
    sim, _ = burnout_run(1.0, 1.0, agent_on_fire=True, m=100, seed=0)
    assert (sim.trees[:, 2, 2] == X).all()


def test_retardant_acts_where_the_agent_stands_after_its_move():
    """Moving onto a fire puts it out this step (delta_beta = beta = 1); moving off does not."""
    cfg = small_config(alpha=0.0, beta=1.0, delta_beta=1.0)
    g = burnt_grid()
    g[2, 2], g[0, 4] = F, F
    sim = sim_in_state(cfg, g, [(1, 2), (4, 0)], batch=1)
    step_all(sim, [EAST, SOUTH])  # agent 0 onto (2, 2); agent 1 leaves the fire at (4, 0)
    assert sim.trees[0, 2, 2] == X
    assert sim.trees[0, 0, 4] == F


# ---- rewards ----------------------------------------------------------------------------------
def reward_config(setting: str, w: float = 0.25) -> GameConfig:
    """9 x 9, four agents in two teams; region 0 is x, y in 1..3, region 1 is x, y in 5..7."""
    return GameConfig(
        n=9,
        n_agents=4,
        teams=((0, 1), (2, 3)),
        regions=(Region((2, 2), 3, 3), Region((6, 6), 3, 3)),
        agent_starts=((0, 0), (8, 0), (0, 4), (8, 4)),
        alpha=1.0,
        beta=1.0,
        delta_beta=0.0,
        altruism_weight=w,
        setting=setting,
    )


def reward_state() -> np.ndarray:
    """Burnt but for three fires with healthy neighbours: 2 new fires in region 0, 1 in region 1,
    2 outside both (alpha = 1 makes the step deterministic)."""
    g = burnt_grid(9)
    g[2, 2], g[1, 2], g[2, 3] = F, H, H  # fire (2,2); healthy (2,1), (3,2): region 0
    g[6, 6], g[5, 6] = F, H  # fire (6,6); healthy (6,5): region 1
    g[8, 0], g[8, 1], g[7, 0] = F, H, H  # fire (0,8); healthy (1,8), (0,7): outside
    return g


@pytest.mark.parametrize("w", [0.0, 0.25, 1.0])
def test_mg_rewards_weigh_own_region_fires_fully_and_others_by_w(w):
    """Eq. 16/23: team k gets -0.5 * (new fires in region k + w * new fires elsewhere)."""
    cfg = reward_config("mg", w)
    sim = sim_in_state(cfg, reward_state(), cfg.agent_starts)
    r = step_all(sim, [STILL] * 4)
    assert r.new_fires[0] == 5 and r.new_fires_region[0].tolist() == [2, 1]
    team0, team1 = -0.5 * (2 + w * 3), -0.5 * (1 + w * 4)
    np.testing.assert_allclose(r.rewards[0], [team0, team0, team1, team1], rtol=1e-6)
    assert r.social_reward[0] == -2.5


def test_mmdp_rewards_are_the_social_reward_for_every_agent():
    """Eq. 17: every agent gets -0.5 * all new fires; regions only count for metrics."""
    cfg = reward_config("mmdp")
    sim = sim_in_state(cfg, reward_state(), cfg.agent_starts)
    r = step_all(sim, [STILL] * 4)
    assert r.rewards[0].tolist() == [-2.5] * 4
    assert r.social_reward[0] == -2.5 and r.new_fires_region[0].tolist() == [2, 1]


def test_counts_are_reported_after_the_update():
    """healthy, on_fire and burnt of the step result match the grid and ``counts()``."""
    cfg = reward_config("mg")
    sim = sim_in_state(cfg, reward_state(), cfg.agent_starts)
    r = step_all(sim, [STILL] * 4)
    assert (r.healthy[0], r.on_fire[0], r.burnt[0]) == (0, 8, 81 - 8)
    assert sim.counts()[0].tolist() == [0, 8, 73]


# ---- termination and truncation ---------------------------------------------------------------
def test_episode_terminates_when_no_tree_burns():
    """The last fire burning out ends the episode as terminated, not truncated."""
    sim, r = burnout_run(0.0, 0.0, agent_on_fire=False, m=1, seed=0)
    assert r.terminated[0] and not r.truncated[0] and r.t[0] == 1


def test_episode_is_truncated_at_the_horizon_with_fire_left():
    """A fire that never burns out: truncated at step == horizon, never before."""
    cfg = small_config(alpha=0.0, beta=1.0, delta_beta=0.0, horizon=5)
    sim = sim_in_state(cfg, static_grid(), [(0, 0), (1, 0)])
    for t in range(1, 6):
        r = step_all(sim, [STILL, STILL])
        assert r.t[0] == t and not r.terminated[0]
        assert r.truncated[0] == (t == 5)


def test_termination_wins_over_truncation_on_the_last_step():
    """If the last fire burns out on the horizon step, the episode is terminated only."""
    cfg = small_config(alpha=0.0, beta=0.0, delta_beta=0.0, horizon=5)
    sim = sim_in_state(cfg, static_grid(), [(0, 0), (1, 0)], t=4)
    r = step_all(sim, [STILL, STILL])
    assert r.terminated[0] and not r.truncated[0] and r.t[0] == 5


def test_ignitions_on_the_truncating_step_are_rewarded():
    """The paper counts every ignition, also on the final step (the published env zeroes it)."""
    cfg = small_config(alpha=1.0, beta=1.0, delta_beta=0.0, horizon=5, setting="mmdp")
    g = burnt_grid()
    g[2, 2], g[2, 3] = F, H
    sim = sim_in_state(cfg, g, [(0, 0), (1, 0)], t=4)
    r = step_all(sim, [STILL, STILL])
    assert r.truncated[0] and r.new_fires[0] == 1
    assert r.rewards[0].tolist() == [-0.5, -0.5] and r.social_reward[0] == -0.5


# ---- initial states S0 and d0 -----------------------------------------------------------------
@pytest.mark.parametrize(("scenario", "count"), [("scenario1", 169), ("agents6", 324)])
def test_s0_holds_every_center_where_the_initial_fire_fits(scenario, count):
    """S0: 13 x 13 = 169 centers for n = 15, 18 x 18 = 324 for n = 20, all with 1 <= x, y <= n-2."""
    cfg = load_scenario(scenario)
    centers = cfg.initial_fire_centers()
    assert len(centers) == count == len(set(centers))
    xs, ys = np.array(centers).T
    assert xs.min() == ys.min() == 1 and xs.max() == ys.max() == cfg.n - 2


def test_reset_to_a_fire_center_lights_the_3x3_square_around_it():
    """reset(fire_centers=c) burns exactly the 3 x 3 square at c; agents at their starts, t = 0."""
    cfg = load_scenario("scenario1")
    sim = BatchedWildfire(cfg, 2)
    sim.reset(fire_centers=[(1, 1), (13, 7)])
    expected = np.zeros((2, 15, 15), dtype=np.uint8)
    expected[0, 0:3, 0:3] = F
    expected[1, 6:9, 12:15] = F
    np.testing.assert_array_equal(sim.trees, expected)
    assert (sim.pos == np.array(cfg.agent_starts)).all() and (sim.t == 0).all()


def test_reset_rejects_a_fire_center_where_the_square_does_not_fit():
    """A center on the forest edge is not in S0."""
    sim = BatchedWildfire(load_scenario("scenario1"), 1)
    with pytest.raises(ValueError, match="fire_center"):
        sim.reset(fire_centers=(0, 5))


def test_d0_draws_fire_centers_uniformly_over_s0():
    """Each of the 169 centers is drawn with p = 1/169 (5 binomial standard errors per cell)."""
    cfg = load_scenario("scenario1")
    sim = BatchedWildfire(cfg, 1, seed=7)
    m = 169 * 400
    c = sim.sample_fire_centers(m)
    assert c.min() == 1 and c.max() == 13
    counts = np.zeros((15, 15), dtype=np.int64)
    np.add.at(counts, (c[:, 1], c[:, 0]), 1)
    assert counts[0].sum() == counts[:, 0].sum() == counts[14].sum() == counts[:, 14].sum() == 0
    p = 1 / 169
    tol = TOL_SE * math.sqrt(p * (1 - p) / m)
    assert np.abs(counts[1:14, 1:14] / m - p).max() <= tol
