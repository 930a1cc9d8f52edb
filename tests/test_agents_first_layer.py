"""The first layer computed from the game state (``agents.inference.first_layer``) equals the dense layer."""

import numpy as np
import pytest
import torch

import wildfire
from agents.inference.mlp import MLPActor, MLPJointPolicy, sample_categorical


def _actor(cfg, seed: int) -> MLPActor:
    g = torch.Generator().manual_seed(seed)
    sizes = [cfg.obs_size, 64, 32, 5]
    layers = [
        (torch.randn(o, i, generator=g) * i**-0.5, torch.randn(o, generator=g))
        for i, o in zip(sizes[:-1], sizes[1:], strict=True)
    ]
    return MLPActor(layers, "tanh")


def _mid_episode(cfg, games: int, steps: int) -> wildfire.BatchedWildfire:
    sim = wildfire.BatchedWildfire(cfg, games, seed=11, autoreset=True)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        sim.step(rng.integers(0, 5, (games, cfg.n_agents)))
    return sim


@pytest.mark.parametrize("scenario", ["scenario1", "agents4", "agents6", "windy1"])
def test_logits_from_state_equal_dense_logits(scenario):
    cfg = wildfire.load_scenario(scenario)
    sim = _mid_episode(cfg, 32, 37)
    assert (sim.trees == 2).any() and (sim.t > 0).any()  # burnt trees and a non-zero time feature
    actor = _actor(cfg, 1)
    agents = np.arange(cfg.n_agents)
    got = actor.logits_from_state(sim, agents)
    for i in agents:
        want = actor.logits_dense(torch.from_numpy(sim.obs[:, i])).numpy()
        # float32 sums of a few hundred terms of size ~1: 1e-4 absolute is ~100 ulps at this scale
        np.testing.assert_allclose(got[:, i], want, atol=1e-4, rtol=0)


def test_separate_policy_acts_like_its_dense_networks():
    cfg = wildfire.load_scenario("scenario1")
    sim = _mid_episode(cfg, 64, 20)
    actors = [_actor(cfg, 2), _actor(cfg, 3)]
    pol = MLPJointPolicy({"kind": "separate", "n_agents": 2}, actors)
    got = pol.act(sim, np.random.default_rng(5))
    dense = np.concatenate(
        [a.logits_dense(torch.from_numpy(sim.obs[:, i])).numpy() for i, a in enumerate(actors)]
    )
    want = sample_categorical(dense, np.random.default_rng(5), False).reshape(2, 64).T
    assert (got == want).mean() > 0.99  # equal up to a draw landing within float error of a CDF edge
    det = pol.act(sim, np.random.default_rng(0), deterministic=True)
    np.testing.assert_array_equal(det, dense.argmax(axis=1).reshape(2, 64).T)
