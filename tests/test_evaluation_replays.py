"""Replays: recorded apart from the Monte Carlo (values unchanged), faithful to the simulator, resumable."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from agents.inference.policy_format import load_policy
from evaluation.montecarlo.episodes import evaluate_states, simulate
from evaluation.montecarlo.folder_names import EPISODES_FILE, EVAL_FILE, REPLAYS_FILE, VALUES_FILE
from evaluation.montecarlo.replays import (
    episode_summary,
    has_replays,
    load_replays,
    record_replays,
    replay_streams,
    trajectory,
)
from evaluation.montecarlo.store import run_evaluation
from evaluation.report.behaviour import Trajectories, episode_metrics
from wildfire import BatchedWildfire, load_scenario

from helpers import fake_run

torch.set_num_threads(1)
STATES = [(7, 7), (2, 2), (10, 8)]


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    cfg = load_scenario("scenario1", setting="mg")
    run = fake_run(tmp_path_factory.mktemp("rep") / "run", cfg, seed=3)
    return cfg, load_policy(run)


def full_recording(policy, cfg, centers, seed):
    """Every state of the replay pass's episodes, played by hand from the replay streams."""
    sim_rng, pol_rng = replay_streams(seed)
    sim = BatchedWildfire(cfg, batch_size=len(centers), seed=0, autoreset=False)
    sim.rng = sim_rng
    sim.reset(fire_centers=np.asarray(centers))
    trees, pos = [sim.trees.copy()], [sim.pos.copy()]
    with torch.inference_mode():
        for _ in range(cfg.horizon):
            if not sim.live.any():
                break
            sim.step(policy.act(sim, pol_rng))
            trees.append(sim.trees.copy())
            pos.append(sim.pos.copy())
    return np.stack(trees), np.stack(pos), sim.t.copy()


def test_replays_reproduce_the_simulator(setup):
    cfg, policy = setup
    rep = record_replays(policy, cfg, np.asarray(STATES), seed=5)
    assert rep.length.shape == (3, 1) and rep.pos.shape == (3, 1, cfg.horizon + 1, cfg.n_agents, 2)
    # the same loop as montecarlo.simulate: its returns, lengths and burnt trees, exactly
    sim_rng, pol_rng = replay_streams(5)
    st = simulate(policy, cfg, np.asarray(STATES), sim_rng, pol_rng, compact=False)
    for s in range(3):
        summ = episode_summary(rep, cfg, s)
        assert summ["social_return"] == st.returns[s]
        assert summ["length"] == st.length[s] and summ["burnt"] == st.burnt[s]
    # every state rebuilt from the changes equals the state played by hand
    trees, pos, length = full_recording(policy, cfg, STATES, 5)
    for s in range(3):
        tr = trajectory(rep, cfg, s)
        n_states = int(length[s]) + 1
        np.testing.assert_array_equal(tr.trees[:, 0], trees[:n_states, s])
        np.testing.assert_array_equal(tr.pos[:, 0], pos[:n_states, s])
        full = Trajectories(
            trees[:n_states, s : s + 1], pos[:n_states, s : s + 1].astype(np.int64), length[s : s + 1]
        )
        want = episode_metrics(full, cfg)
        got = episode_summary(rep, cfg, s)["metrics"]
        for k, v in want.items():
            assert got[k] == pytest.approx(v[0].tolist(), abs=1e-12), k


def test_evaluation_values_do_not_depend_on_replays(setup, tmp_path):
    cfg, policy = setup
    out = run_evaluation(policy, cfg, tmp_path / "ev", 6, seed=2, centers=STATES, batch_size=8)
    assert (out / REPLAYS_FILE).exists() and has_replays(out, json.loads((out / EVAL_FILE).read_text()))
    mem = evaluate_states(policy, cfg, 6, seed=2, centers=STATES, batch_size=8)
    with np.load(out / EPISODES_FILE) as z:
        np.testing.assert_array_equal(z["returns"], mem.returns.astype(np.float32))
    rep = load_replays(out)
    assert rep.seed == 2 and rep.centers.tolist() == [list(c) for c in STATES]
    # a finished evaluation without replays gets them, and nothing else changes
    before = (out / EPISODES_FILE).read_bytes(), (out / VALUES_FILE).read_bytes()
    (out / REPLAYS_FILE).unlink()
    run_evaluation(policy, cfg, out, 6, seed=2, centers=STATES, batch_size=8)
    assert ((out / EPISODES_FILE).read_bytes(), (out / VALUES_FILE).read_bytes()) == before
    again = load_replays(out)
    np.testing.assert_array_equal(again.changes, rep.changes)
    np.testing.assert_array_equal(again.pos, rep.pos)


def test_bad_replay_count(setup):
    cfg, policy = setup
    with pytest.raises(ValueError, match="episodes = 0 is invalid"):
        record_replays(policy, cfg, np.asarray(STATES), seed=0, episodes=0)
