"""Equivalence with the published environment (wildfire-environment 0.2.1), skipped when absent.

Its coordinates are ours + (1, 1) (a wall ring; ``size = n + 2``). Its ``reset(state=...)`` hands
positions to agents in grid scan order (x outer, then y) and ignores burnt trees and the step, so
the helpers below sort positions into scan order (and use that order as agent index order on both
sides), then write burnt trees, the fire counter and the step into its objects directly.

Distribution tests (fixed seeds) compare per-episode outcomes of the two implementations from the
same initial fire under the same fixed policy: a mean difference is accepted when
``|mean_a - mean_b| <= 5 * sqrt(var_a / m_a + var_b / m_b)`` (5 standard errors of the difference of
two independent sample means), and whole distributions by the two-sample Kolmogorov-Smirnov
statistic ``D <= c * sqrt((m_a + m_b) / (m_a m_b))`` with ``c = sqrt(-ln(alpha / 2) / 2)`` at
``alpha = 1e-4`` (conservative for these discrete outcomes).
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from wildfire import BatchedWildfire, GameConfig, load_scenario

pytestmark = [
    pytest.mark.published,
    pytest.mark.filterwarnings("ignore:.*Box bound precision lowered:UserWarning"),
]
pytest.importorskip("wildfire_environment")

from wildfire_environment.envs import WildfireEnv  # noqa: E402

from wildfire.published import published_env  # noqa: E402

H, F, X = 0, 1, 2
TOL_SE = 5.0
KS_C = math.sqrt(-math.log(1e-4 / 2) / 2)


def seed_published(seed: int) -> None:
    """The published env draws from the global ``random`` and ``np.random`` streams."""
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002


def scan_order(positions) -> list[tuple[int, int]]:
    """Positions sorted the way the published ``reset(state=...)`` assigns them (x, then y)."""
    return sorted((int(x), int(y)) for x, y in positions)


def published_set_state(env: WildfireEnv, trees: np.ndarray, positions, t: int = 0) -> list[np.ndarray]:
    """Put the published env into a full state (positions already in scan order); its observations."""
    fire = [(x + 1, y + 1) for y, x in np.argwhere(trees == F)]
    env.reset(state=env.construct_state(fire, [(x + 1, y + 1) for x, y in positions], 0))
    for y, x in np.argwhere(trees == X):
        for grid in (env.helper_grid, env.grid):
            obj = grid.get(x + 1, y + 1)
            if obj.type == "tree":
                obj.state = X
        env.unburnt_trees.remove(env.helper_grid.get(x + 1, y + 1))
    env.burnt_trees = int((trees == X).sum())
    env.trees_on_fire = int((trees == F).sum())
    env.step_count = t
    return env._get_obs()


def random_state(cfg: GameConfig, rng: np.random.Generator):
    """Random trees (healthy, burning, burnt), distinct agent cells in scan order, a step count."""
    p = rng.dirichlet([1.0, 1.0, 1.0])
    trees = rng.choice(3, size=(cfg.n, cfg.n), p=p).astype(np.uint8)
    cells = rng.choice(cfg.n * cfg.n, size=cfg.n_agents, replace=False)
    positions = scan_order([(c % cfg.n, c // cfg.n) for c in cells])
    return trees, positions, int(rng.integers(0, cfg.horizon + 1))


# ---- (a) observations, exactly ----------------------------------------------------------------
@pytest.mark.parametrize(("name", "n_states"), [("scenario1", 40), ("agents4", 25), ("agents6", 10)])
def test_observations_equal_the_published_env_on_random_states(name, n_states):
    """Every value of every agent's observation is identical, for random full states."""
    cfg = load_scenario(name)
    seed_published(0)
    env = published_env(cfg)
    sim = BatchedWildfire(cfg, 1)
    rng = np.random.default_rng(0)
    for _ in range(n_states):
        trees, positions, t = random_state(cfg, rng)
        theirs = published_set_state(env, trees, positions, t)
        ours = sim.set_state(None, trees, positions, t)[0]
        for a in range(cfg.n_agents):
            assert theirs[a].dtype == np.float32 and theirs[a].shape == ours[a].shape
            np.testing.assert_array_equal(ours[a], theirs[a])


@pytest.mark.parametrize("center", [(1, 1), (7, 7), (13, 2), (11, 12)])
def test_reset_observations_equal_the_published_env_for_initial_fires(center):
    """From a chosen initial fire (construct_state + reset(state=...)) the first observations agree."""
    cfg = load_scenario("scenario1")
    env = published_env(cfg)
    fire = [(center[0] + dx + 1, center[1] + dy + 1) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]
    theirs, _ = env.reset(state=env.construct_state(fire, [(x + 1, y + 1) for x, y in cfg.agent_starts], 0))
    ours = BatchedWildfire(cfg, 1).reset(fire_centers=center)[0]
    for a in range(cfg.n_agents):
        np.testing.assert_array_equal(ours[a], theirs[str(a)])


# ---- deterministic dynamics: whole trajectories, exactly -------------------------------------
def fixed_actions(t: int) -> list[int]:
    """A fixed joint action sequence: each agent loops around a rectangle through the fire's
    columns, agent 0 in rows 5..7, agent 1 in rows 10..12, so they never meet (moves commute)."""
    seq0 = [4] * 4 + [3] * 2 + [2] * 4 + [1] * 2  # (11, 5) -> (7, 5) -> (7, 7) -> (11, 7) -> back
    seq1 = [4] * 4 + [1] * 2 + [2] * 4 + [3] * 2  # (11, 12) -> (7, 12) -> (7, 10) -> (11, 10) -> back
    return [seq0[t % len(seq0)], seq1[t % len(seq1)]]


@pytest.mark.parametrize(
    ("alpha", "beta", "delta_beta", "horizon"),
    [(1.0, 0.0, 0.0, 100), (1.0, 1.0, 0.0, 30), (1.0, 1.0, 1.0, 40), (0.0, 1.0, 1.0, 100)],
    ids=["wave-terminates", "spread-truncates", "retardant-only-under-agents", "no-spread"],
)
@pytest.mark.parametrize("setting", ["mg", "mmdp"])
def test_deterministic_trajectories_equal_the_published_env(alpha, beta, delta_beta, horizon, setting):
    """With probabilities 0 or 1 and non-conflicting moves, both envs follow one trajectory:
    equal observations every step, equal rewards but on the final step (published: 0), same end."""
    cfg = load_scenario(
        "scenario1", alpha=alpha, beta=beta, delta_beta=delta_beta, horizon=horizon, setting=setting
    )
    env = published_env(cfg)
    sim = BatchedWildfire(cfg, 1)
    center = (7, 7)
    fire = [(center[0] + dx + 1, center[1] + dy + 1) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]
    env.reset(state=env.construct_state(fire, [(x + 1, y + 1) for x, y in cfg.agent_starts], 0))
    sim.reset(fire_centers=center)
    for t in range(horizon):
        act = fixed_actions(t)
        theirs, their_rew, their_done, _ = env.step({"0": act[0], "1": act[1]})
        r = sim.step(np.array([act]))
        for a in range(2):
            np.testing.assert_array_equal(r.obs[0, a], theirs[str(a)])
        assert bool(r.done[0]) == their_done
        if their_done:
            assert [their_rew["0"], their_rew["1"]] == [0, 0]
            assert env.step_count == r.t[0] and env.burnt_trees == r.burnt[0]
            break
        np.testing.assert_allclose(r.rewards[0], [their_rew["0"], their_rew["1"]], rtol=1e-6)
    else:
        pytest.fail("the episode did not end within the horizon")


# ---- (b) outcome distributions ---------------------------------------------------------------
def still_actions(t: int) -> list[int]:
    """Both agents stay put."""
    return [0, 0]


def firefight_actions(t: int) -> list[int]:
    """Scenario 1's agents walk into the fire at (9, 8) and sweep it (rows 7 and 10, never meet)."""
    lead0, lead1 = [3, 3, 4, 4], [1, 1, 4, 4]  # to (9, 7) and (9, 10)
    if t < 4:
        return [lead0[t], lead1[t]]
    return [2, 4] if t % 2 == 0 else [4, 2]


def published_outcomes(cfg: GameConfig, center, policy, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Per-episode outcomes of the published env. Ignitions per step are counted from its counters
    (Δ trees on fire + Δ burnt trees), the final step included: its zeroed final reward is not used."""
    seed_published(seed)
    env = published_env(cfg)
    fire = [(center[0] + dx + 1, center[1] + dy + 1) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]
    state = env.construct_state(fire, [(x + 1, y + 1) for x, y in cfg.agent_starts], 0)
    out = {k: [] for k in ("burnt", "healthy", "length", "terminated", "social_return", "discounted")}
    for _ in range(episodes):
        env.reset(state=state)
        ret = disc = 0.0
        done = False
        while not done:
            before = env.trees_on_fire + env.burnt_trees
            act = policy(env.step_count)
            _, _, done, _ = env.step({str(i): a for i, a in enumerate(act)})
            social = -0.5 * (env.trees_on_fire + env.burnt_trees - before)
            ret += social
            disc += cfg.gamma ** (env.step_count - 1) * social
        out["burnt"].append(env.burnt_trees)
        out["healthy"].append(cfg.n**2 - env.trees_on_fire - env.burnt_trees)
        out["length"].append(env.step_count)
        out["terminated"].append(env.trees_on_fire == 0)
        out["social_return"].append(ret)
        out["discounted"].append(disc)
    return {k: np.asarray(v, dtype=np.float64) for k, v in out.items()}


def batched_outcomes(cfg: GameConfig, center, policy, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Per-episode outcomes of ``episodes`` frozen-mode games run together; rewards are eq. 17."""
    sim = BatchedWildfire(cfg, episodes, seed=seed, autoreset=False)
    sim.reset(fire_centers=center)
    ret = np.zeros(episodes)
    disc = np.zeros(episodes)
    out = {k: np.zeros(episodes) for k in ("burnt", "healthy", "length", "terminated")}
    for t in range(cfg.horizon):
        r = sim.step(np.tile(policy(t), (episodes, 1)))
        ret += r.social_reward
        disc += cfg.gamma**t * r.social_reward
        for k, v in (
            ("burnt", r.burnt),
            ("healthy", r.healthy),
            ("length", r.t),
            ("terminated", r.terminated),
        ):
            out[k][r.done] = v[r.done]
    assert not sim.live.any()
    return {**out, "social_return": ret, "discounted": disc}


def assert_same_mean(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """|mean difference| within 5 standard errors of the difference of two sample means."""
    se = math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    diff = abs(a.mean() - b.mean())
    assert diff <= TOL_SE * max(se, 1e-12), (
        f"{what}: means {a.mean():.3f} vs {b.mean():.3f}, 5 SE = {5 * se:.3f}"
    )


def assert_same_distribution(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """Two-sample Kolmogorov-Smirnov statistic below its alpha = 1e-4 critical value."""
    grid = np.union1d(a, b)
    cdf_a = np.searchsorted(np.sort(a), grid, side="right") / a.size
    cdf_b = np.searchsorted(np.sort(b), grid, side="right") / b.size
    d = np.abs(cdf_a - cdf_b).max()
    crit = KS_C * math.sqrt((a.size + b.size) / (a.size * b.size))
    assert d <= crit, f"{what}: KS D = {d:.3f} > {crit:.3f}"


@pytest.mark.slow  # thousands of episodes of the published env
@pytest.mark.parametrize(
    ("center", "policy", "episodes"),
    [((7, 7), still_actions, 100), ((9, 8), firefight_actions, 100)],
    ids=["central-fire-all-still", "fire-9-8-fixed-sequence"],
)
def test_outcome_distributions_equal_the_published_env(center, policy, episodes):
    """Burnt and healthy trees at the end, episode length, extinction rate and the social return
    (undiscounted and gamma-discounted) agree within sampling error."""
    cfg = load_scenario("scenario1")
    theirs = published_outcomes(cfg, center, policy, episodes, seed=11)
    ours = batched_outcomes(cfg, center, policy, 4000, seed=11)
    for key in ("burnt", "healthy", "length", "terminated", "social_return", "discounted"):
        assert_same_mean(ours[key], theirs[key], key)
    for key in ("burnt", "length", "social_return"):
        assert_same_distribution(ours[key], theirs[key], key)
