"""Observations, the simulator's batch machinery (seeding, resets, auto-reset, freeze) and the PettingZoo env."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import wildfire
from wildfire import BatchedWildfire, GameConfig, Region, load_scenario, scenario_names

H, F, X = 0, 1, 2


def tiny_config(**kw) -> GameConfig:
    """A 3 x 3 forest with two agents (one team each), horizon 10."""
    base = dict(
        n=3,
        n_agents=2,
        teams=((0,), (1,)),
        regions=(Region((0, 0), 1, 1), Region((2, 2), 1, 1)),
        agent_starts=((0, 0), (2, 1)),
        fire_size=1,
        horizon=10,
    )
    base.update(kw)
    return GameConfig(**base)


def planes(rows: list[str], agent_at: tuple[int, int], n_channels: int = 5) -> np.ndarray:
    """One-hot ``(C, m, m)`` observation from a picture: H healthy, F fire, B burnt, W wall per
    cell; the other agent's (row, column) in channel 4."""
    code = {"H": 0, "F": 1, "B": 2, "W": 3}
    m = len(rows)
    out = np.zeros((n_channels, m, m), dtype=np.float32)
    for r, line in enumerate(rows):
        for c, ch in enumerate(line.split()):
            out[code[ch], r, c] = 1.0
    out[4, agent_at[0], agent_at[1]] = 1.0
    return out


# ---- observations -----------------------------------------------------------------------------
TREES = np.array([[H, F, X], [X, H, F], [F, F, H]], dtype=np.uint8)  # [y, x]


def test_observation_of_a_hand_made_state_matches_the_hand_computed_array():
    """Ego-centric toroidal (n+1)^2 grid, one wall row and column, channel-major, then t / horizon.

    Agent 0 at forest (0, 0) = walled (1, 1): forest cell (x, y) lands at column x, row y; the
    walls fold onto row 3 and column 3; agent 1 at (2, 1) lands at row 1, column 2. Agent 1 at
    walled (3, 2): x = 2, 0, 1 land at columns 0, 2, 3 (wall column 1); y = 1, 2, 0 at rows 0, 1, 3
    (wall row 2); agent 0 lands at row 3, column 2.
    """
    sim = BatchedWildfire(tiny_config(), 1)
    obs = sim.set_state(None, TREES, [(0, 0), (2, 1)], t=7)
    agent0 = planes(["H F B W", "B H F W", "F F H W", "W W W W"], agent_at=(1, 2))
    agent1 = planes(["F W B H", "H W F F", "W W W W", "B W H F"], agent_at=(3, 2))
    for a, expected in enumerate((agent0, agent1)):
        np.testing.assert_array_equal(obs[0, a, :-1], expected.ravel())
        assert obs[0, a, -1] == np.float32(0.7)
    assert obs.dtype == np.float32 and obs.shape == (1, 2, 5 * 16 + 1)


def test_other_agent_channels_skip_the_observer_in_index_order():
    """With three agents, agent 1 sees agent 0 in channel 4 and agent 2 in channel 5."""
    cfg = tiny_config(
        n_agents=3, teams=((0, 1, 2),), regions=(Region((1, 1), 1, 1),), agent_starts=((0, 0), (1, 1), (2, 2))
    )
    obs = BatchedWildfire(cfg, 1).set_state(None, TREES, [(0, 0), (1, 1), (2, 2)])
    o = obs[0, 1, :-1].reshape(6, 4, 4)
    assert o[4, 3, 3] == 1 and o[4].sum() == 1  # agent 0 at offset (-1, -1) -> (3, 3)
    assert o[5, 1, 1] == 1 and o[5].sum() == 1  # agent 2 at offset (+1, +1)
    assert obs[0, 1, -1] == 0.0


def test_every_observation_is_one_hot_per_cell():
    """Each torus cell has exactly one tree-or-wall bit; each other-agent plane exactly one bit."""
    cfg = load_scenario("agents4")
    sim = BatchedWildfire(cfg, 16, seed=0, autoreset=True)
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs = sim.step(rng.integers(0, 5, (16, 4))).obs
    m = cfg.n + 1
    o = obs[..., :-1].reshape(16, 4, cfg.n_channels, m, m)
    np.testing.assert_array_equal(o[:, :, :4].sum(axis=2), 1.0)
    np.testing.assert_array_equal(o[:, :, 4:].sum(axis=(3, 4)), 1.0)
    assert o[:, :, 3].sum(axis=(2, 3)).tolist() == [[2 * m - 1] * 4] * 16  # one wall row + column


def test_observation_indices_are_the_ones_of_the_dense_observation():
    """``obs_indices()`` lists exactly the non-zero entries of ``obs`` (time feature aside)."""
    cfg = load_scenario("agents4")
    sim = BatchedWildfire(cfg, 8, seed=1, autoreset=True)
    rng = np.random.default_rng(1)
    for _ in range(25):
        r = sim.step(rng.integers(0, 5, (8, 4)))
    idx = sim.obs_indices()
    assert idx.shape == (8, 4, sim.n_obs_indices)
    for b in range(8):
        for a in range(4):
            np.testing.assert_array_equal(np.sort(idx[b, a]), np.flatnonzero(r.obs[b, a, :-1]))
    np.testing.assert_array_equal(sim.time_feature(), r.obs[:, 0, -1])


def test_global_state_holds_tree_planes_agent_planes_and_time():
    """``global_state()``: one-hot trees [y, x], one plane per agent in index order, t / horizon."""
    sim = BatchedWildfire(tiny_config(), 1)
    sim.set_state(None, TREES, [(0, 0), (2, 1)], t=3)
    s = sim.global_state()[0]
    assert s.shape == (5 * 9 + 1,)
    p = s[:-1].reshape(5, 3, 3)
    for k in range(3):
        np.testing.assert_array_equal(p[k], (TREES == k).astype(np.float32))
    assert p[3, 0, 0] == 1 and p[3].sum() == 1 and p[4, 1, 2] == 1 and p[4].sum() == 1
    assert s[-1] == np.float32(0.3)


# ---- batch machinery --------------------------------------------------------------------------
def rollout(sim: BatchedWildfire, steps: int, seed: int) -> list[np.ndarray]:
    """Random actions for ``steps`` steps; every reported array, copied."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        r = sim.step(rng.integers(0, 5, (sim.batch_size, sim.n_agents)))
        out += [r.obs.copy(), r.rewards.copy(), r.social_reward.copy(), r.new_fires_region.copy()]
        out += [r.t, r.terminated.copy(), r.truncated.copy(), r.burnt.copy(), sim.trees.copy()]
    return out


@pytest.mark.parametrize("autoreset", [False, True])
def test_same_seed_and_batch_give_bit_identical_trajectories(autoreset):
    """Everything the simulator reports is a function of (seed, B, actions)."""
    cfg = load_scenario("scenario1")
    a = rollout(BatchedWildfire(cfg, 32, seed=123, autoreset=autoreset), 120, seed=9)
    b = rollout(BatchedWildfire(cfg, 32, seed=123, autoreset=autoreset), 120, seed=9)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = rollout(BatchedWildfire(cfg, 32, seed=124, autoreset=autoreset), 120, seed=9)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_reset_with_seed_restarts_the_random_stream():
    """``reset(seed=s)`` then a rollout equals a fresh simulator's with seed s."""
    cfg = load_scenario("scenario3")
    sim = BatchedWildfire(cfg, 8, seed=1)
    rollout(sim, 10, seed=0)
    sim.reset(seed=5)
    fresh = BatchedWildfire(cfg, 8)
    fresh.reset(seed=5)
    a, b = rollout(sim, 40, seed=3), rollout(fresh, 40, seed=3)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_reset_of_some_games_leaves_the_others_alone():
    """``reset(games=[...])`` touches only those games."""
    cfg = load_scenario("scenario1")
    sim = BatchedWildfire(cfg, 4, seed=0)
    rollout(sim, 5, seed=0)
    before = sim.trees.copy(), sim.pos.copy(), sim.t.copy(), sim.obs.copy()
    sim.reset(games=[1, 3], fire_centers=(7, 7))
    for arr, old in zip((sim.trees, sim.pos, sim.t, sim.obs), before, strict=True):
        np.testing.assert_array_equal(arr[[0, 2]], old[[0, 2]])
    assert (sim.t[[1, 3]] == 0).all() and (sim.trees[[1, 3]] == F).sum() == 18
    assert (sim.obs[[1, 3], :, -1] == 0).all()


def first_done_step(cfg: GameConfig, batch: int, seed: int):
    """Step a freeze-mode and an auto-reset simulator in lockstep until a game first ends."""
    frozen = BatchedWildfire(cfg, batch, seed=seed, autoreset=False)
    auto = BatchedWildfire(cfg, batch, seed=seed, autoreset=True)
    still = np.zeros((batch, cfg.n_agents), dtype=np.int64)
    while True:
        rf, ra = frozen.step(still), auto.step(still)
        if rf.done.any():
            return frozen, auto, rf, ra


def test_autoreset_keeps_the_final_observation_and_restarts_the_game():
    """A finished game's last obs is in ``final_obs``; ``obs`` is its next episode's first."""
    cfg = load_scenario("scenario1")
    frozen, auto, rf, ra = first_done_step(cfg, 64, seed=4)
    done = np.flatnonzero(rf.done)
    live = np.flatnonzero(~rf.done)
    np.testing.assert_array_equal(ra.final_obs[done], rf.obs[done])
    np.testing.assert_array_equal(ra.obs[live], rf.obs[live])
    for name in ("rewards", "t", "terminated", "truncated", "burnt", "healthy", "on_fire"):
        np.testing.assert_array_equal(getattr(ra, name), getattr(rf, name))
    assert (ra.obs[done, :, -1] == 0).all() and (auto.t[done] == 0).all()
    assert ((auto.trees[done] == F).sum(axis=(1, 2)) == 9).all() and (auto.trees[done] != X).all()
    assert (auto.pos[done] == np.array(cfg.agent_starts)).all()


def test_freeze_mode_keeps_finished_games_still_with_zero_reward():
    """Without auto-reset a finished game does not change and reports nothing until reset."""
    cfg = load_scenario("scenario1")
    frozen, _, rf, _ = first_done_step(cfg, 64, seed=4)
    done = np.flatnonzero(rf.done)
    trees, pos, t, obs = (
        frozen.trees[done].copy(),
        frozen.pos[done].copy(),
        frozen.t[done].copy(),
        rf.obs[done].copy(),
    )
    rng = np.random.default_rng(0)
    for _ in range(5):
        r = frozen.step(rng.integers(0, 5, (64, 2)))
        assert (r.rewards[done] == 0).all() and (r.social_reward[done] == 0).all()
        assert (r.new_fires[done] == 0).all() and not r.done[done].any()
    np.testing.assert_array_equal(frozen.trees[done], trees)
    np.testing.assert_array_equal(frozen.pos[done], pos)
    np.testing.assert_array_equal(frozen.t[done], t)
    np.testing.assert_array_equal(frozen.obs[done], obs)


def test_reported_counts_match_a_recount_of_the_grid():
    """healthy / on_fire / burnt of every step equal ``counts()`` (freeze mode)."""
    sim = BatchedWildfire(load_scenario("agents6"), 16, seed=2)
    rng = np.random.default_rng(2)
    for _ in range(40):
        r = sim.step(rng.integers(0, 5, (16, 6)))
        np.testing.assert_array_equal(np.stack([r.healthy, r.on_fire, r.burnt], 1), sim.counts())


def test_set_state_rejects_invalid_states():
    """Tree codes, cells, shared cells and step counts are checked."""
    sim = BatchedWildfire(tiny_config(), 1)
    with pytest.raises(ValueError, match="trees"):
        sim.set_state(None, np.full((3, 3), 3), [(0, 0), (1, 1)])
    with pytest.raises(ValueError, match="inside"):
        sim.set_state(None, TREES, [(0, 0), (3, 1)])
    with pytest.raises(ValueError, match="share a cell"):
        sim.set_state(None, TREES, [(1, 1), (1, 1)])
    with pytest.raises(ValueError, match="step counts"):
        sim.set_state(None, TREES, [(0, 0), (1, 1)], t=11)


# ---- the PettingZoo env -----------------------------------------------------------------------
@pytest.mark.parametrize("name", scenario_names())
def test_parallel_api_test_passes_for_every_scenario(name):
    """PettingZoo's API conformance test."""
    parallel_api_test(wildfire.parallel_env(name), num_cycles=1000)


@pytest.mark.parametrize("name", scenario_names())
def test_parallel_seed_test_passes_for_every_scenario(name):
    """Same seed, same episodes (PettingZoo's seed test)."""
    parallel_seed_test(lambda: wildfire.parallel_env(name), num_cycles=500)


@pytest.mark.parametrize(("name", "setting"), [("scenario1", "mg"), ("agents4", "mmdp"), ("windy1", "mg")])
def test_env_and_simulator_give_the_same_trajectories(name, setting):
    """Same seed, same actions: the env reports exactly what a B = 1 simulator does."""
    env = wildfire.parallel_env(name, setting=setting)
    sim = BatchedWildfire(load_scenario(name, setting=setting), 1)
    rng = np.random.default_rng(0)
    for episode in range(5):
        obs, _ = env.reset(seed=episode)
        sim_obs = sim.reset(seed=episode)
        while True:
            for i, a in enumerate(env.possible_agents):
                np.testing.assert_array_equal(obs[a], sim_obs[0, i])
            act = rng.integers(0, 5, env.config.n_agents)
            obs, rew, term, trunc, infos = env.step(dict(zip(env.possible_agents, act.tolist(), strict=True)))
            r = sim.step(act[None])
            sim_obs = r.obs
            assert [rew[a] for a in env.possible_agents] == r.rewards[0].tolist()
            info = infos[env.possible_agents[0]]
            assert info["social_reward"] == r.social_reward[0] and info["new_fires"] == r.new_fires[0]
            assert (info["healthy"], info["on_fire"], info["burnt"]) == (
                r.healthy[0],
                r.on_fire[0],
                r.burnt[0],
            )
            assert all(term[a] == r.terminated[0] and trunc[a] == r.truncated[0] for a in env.possible_agents)
            if r.done[0]:
                break
        assert env.agents == []


def test_env_spaces_and_agent_names():
    """uav_0..uav_{N-1}, Discrete(5) actions, float32 Box observations of C (n+1)^2 + 1."""
    env = wildfire.parallel_env("agents4")
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2", "uav_3"]
    assert env.action_space("uav_2").n == 5
    space = env.observation_space("uav_0")
    assert space.shape == (7 * 16 * 16 + 1,) and space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert all(space.contains(o) for o in obs.values())
    assert env.state().shape == env.state_space.shape


def test_reset_with_a_fire_center_option_starts_that_fire():
    """``options={"fire_center": (x, y)}`` lights the 3 x 3 square there (forest coordinates)."""
    env = wildfire.parallel_env("scenario1")
    env.reset(seed=0, options={"fire_center": (3, 10)})
    burning = np.argwhere(env.sim.trees[0] == F)  # (y, x)
    assert sorted(map(tuple, burning.tolist())) == [(y, x) for y in (9, 10, 11) for x in (2, 3, 4)]
    with pytest.raises(ValueError, match="fire_center"):
        env.reset(options={"fire_center": (14, 3)})


def test_reset_with_a_state_option_starts_from_that_state():
    """``options={"state": ...}`` sets trees, positions and step."""
    env = wildfire.parallel_env(tiny_config())
    obs, info = env.reset(options={"state": {"trees": TREES, "positions": [(0, 0), (2, 1)], "t": 7}})
    assert obs["uav_0"][-1] == np.float32(0.7)
    assert info["uav_0"] == {"healthy": 3, "on_fire": 4, "burnt": 2}


def test_infos_hold_the_metrics_and_the_final_healthy_fraction():
    """Every step's info has the social reward and counts; the last adds healthy_fraction."""
    env = wildfire.parallel_env("scenario1")
    env.reset(seed=3)
    keys = {"social_reward", "new_fires", "healthy", "on_fire", "burnt"}
    while env.agents:
        _, _, term, trunc, infos = env.step({a: 0 for a in env.agents})
        info = infos["uav_0"]
        assert keys <= set(info) and infos["uav_0"] is not infos["uav_1"]
        done = term["uav_0"] or trunc["uav_0"]
        assert ("healthy_fraction" in info) == done
    assert info["healthy_fraction"] == info["healthy"] / 225


def test_step_after_the_end_needs_a_reset():
    """Stepping a finished episode raises."""
    env = wildfire.parallel_env(tiny_config(alpha=0.0, beta=0.0, delta_beta=0.0))
    env.reset(seed=0)
    env.step({"uav_0": 0, "uav_1": 0})
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"uav_0": 0, "uav_1": 0})


def test_rgb_array_render_is_an_image_and_no_mode_renders_nothing():
    """``render_mode="rgb_array"`` gives an (H, W, 3) uint8 frame."""
    env = wildfire.parallel_env("scenario1", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    plain = wildfire.parallel_env("scenario1")
    plain.reset(seed=0)
    assert plain.render() is None


def test_pickled_copies_do_not_replay_each_other():
    """SuperSuit copies envs by pickling: unseeded copies must still play different episodes."""
    import pickle

    env = wildfire.parallel_env("scenario1")
    a, b = pickle.loads(pickle.dumps(env)), pickle.loads(pickle.dumps(env))
    for e in (a, b):
        e.reset()
        while e.agents:
            e.step({ag: 0 for ag in e.agents})
    # the burnt scars of two all-still episodes from d0 coincide with probability ~0
    fires = [tuple(np.argwhere(e.sim.trees[0] == 2).ravel()) for e in (a, b)]
    assert fires[0] != fires[1]
