"""The greedy firefighter baseline: registered, valid actions, heads for the fire, beats random."""

from __future__ import annotations

import numpy as np

from agents.inference.baselines import JointPolicy, make_baseline
from agents.learners.callbacks import evaluate_healthy
from wildfire import BatchedWildfire, load_scenario


def test_greedy_registered_and_moves_towards_fire():
    cfg = load_scenario("scenario1", setting="mmdp")
    pol = make_baseline("greedy", cfg)
    assert isinstance(pol, JointPolicy)
    sim = BatchedWildfire(cfg, 4, seed=0)
    sim.reset(fire_centers=(3, 3))
    a = pol.act(sim, np.random.default_rng(0))
    assert a.shape == (4, 2) and set(a.ravel()) <= {1, 4}  # from (11, 5)/(11, 12): west or north


def test_greedy_beats_random():
    cfg = load_scenario("scenario1", setting="mmdp")
    g = evaluate_healthy(make_baseline("greedy", cfg), cfg, 64, seed=1)["healthy_fraction"]
    r = evaluate_healthy(make_baseline("random", cfg), cfg, 64, seed=1)["healthy_fraction"]
    assert g > r + 0.2, (g, r)
