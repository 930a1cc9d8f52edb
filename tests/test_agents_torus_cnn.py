"""The torus convolution option (``agents.networks.torus_cnn``): wraps on the cell grid, trains, exports
exactly to the weights-only format, evaluates, and refuses the combinations it cannot serve."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.hyperparams import HyperparamError, resolve, validate
from agents.inference.policy_format import load_policy
from agents.learners.algos import AlgoError, check_policy
from agents.learners.separate import SeparateTrainer
from agents.learners.single import SingleTrainer
from agents.networks.torus_cnn import TorusCnnExtractor, torus_cnn_features
from agents.train import main
from evaluation.montecarlo.folder_names import VALUES_FILE
from evaluation.montecarlo.store import run_evaluation
from wildfire import BatchedWildfire, load_scenario

from helpers import TINY_HP, observations

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")


def test_convolutions_wrap_on_the_torus():
    """Rolling every plane of the observation by (dy, dx) cells rolls the stride-1 feature maps
    by the same amount: the padding is circular on the (n+1) x (n+1) grid, not across planes."""
    obs = torch.from_numpy(observations("scenario1", "mmdp", games=2, steps=10))
    space = gym.spaces.Box(0.0, 1.0, (obs.shape[1],), np.float32)
    torch.manual_seed(0)
    ext = TorusCnnExtractor(space, channels=[4, 4], strides=[1, 1])
    c, s = ext.n_planes, ext.side
    grid = obs[:, :-1].reshape(-1, c, s, s)
    rolled = torch.cat([grid.roll((3, -5), dims=(2, 3)).flatten(1), obs[:, -1:]], dim=1)
    with torch.no_grad():
        a = ext.convs(grid)
        b = ext.convs(rolled[:, :-1].reshape(-1, c, s, s))
    torch.testing.assert_close(b, a.roll((3, -5), dims=(2, 3)), rtol=1e-5, atol=1e-6)
    spec, tensors = ext.spec(), ext.tensors()
    with torch.no_grad():
        torch.testing.assert_close(torus_cnn_features(obs, spec, tensors), ext(obs), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    "kw,needle", [({"channels": []}, "channels"), ({"kernel": 2}, "kernel"), ({"strides": [1]}, "strides")]
)
def test_bad_extractor_arguments(kw, needle):
    space = gym.spaces.Box(0.0, 1.0, (1281,), np.float32)
    with pytest.raises(ValueError, match=needle):
        TorusCnnExtractor(space, **kw)


@pytest.mark.parametrize("sharing", ["shared", "separate"])
def test_trains_and_exports_exactly(tmp_path, sharing):
    setting = "mmdp" if sharing == "shared" else "mg"
    cfg = load_scenario("scenario1", setting=setting)
    hp = resolve("scenario1", setting, "conv", TINY_HP)
    validate(hp)
    tr = SingleTrainer(cfg, hp, "shared", seed=0) if sharing == "shared" else SeparateTrainer(cfg, hp, seed=0)
    tr.learn(64)
    tr.export(tmp_path)
    pol = load_policy(tmp_path)
    assert pol.needs_dense_obs and pol.meta["extractor"]["type"] == "torus_cnn"
    sim = BatchedWildfire(cfg, 6, seed=1, dense_obs=True)
    sim.reset()
    sim.step(np.ones((6, cfg.n_agents), dtype=np.int64))
    for i, model in enumerate(tr.models):
        obs = torch.from_numpy(sim.obs[:, i].copy())
        with torch.no_grad():
            want = model.policy.get_distribution(obs).distribution.logits
        actor = pol.actors[0 if sharing == "shared" else i]
        got = torch.from_numpy(actor.logits_from_state(sim, np.array([i]))[:, 0])
        torch.testing.assert_close(torch.log_softmax(got, 1), want, rtol=1e-5, atol=1e-5)
    run_evaluation(pol, cfg, tmp_path / "ev", 3, seed=0, batch_size=8, centers=[(7, 7), (3, 4)])
    assert (tmp_path / "ev" / VALUES_FILE).exists()


def test_refused_where_it_cannot_serve(tmp_path, capsys):
    with pytest.raises(AlgoError, match="maskable_ppo"):
        check_policy("maskable_ppo", "shared", "TorusCnnPolicy")
    with pytest.raises(AlgoError, match="central"):
        check_policy("ppo", "central", "TorusCnnPolicy")
    check_policy("ppo", "separate", "TorusCnnPolicy")
    with pytest.raises(HyperparamError, match="policy = 'CnnPolicy' is invalid"):
        validate(resolve("scenario1", "mmdp", "quick", ["policy:CnnPolicy"]))
    assert main(["-f", str(tmp_path), "--block", "conv", "--sharing", "central", "--setting", "mmdp"]) == 2
    assert "TorusCnnPolicy is invalid with --sharing central" in capsys.readouterr().err
