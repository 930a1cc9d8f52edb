"""The one-hot first layer (``agents.kernels.onehot_linear``) equals the dense layer, forward and backward.

Tolerance: float32 rounding relative to the scale of the compared tensor,
``|a - b| <= 1e-5 * max|b| + 1e-5 * |b|`` (the two sum the same terms in different orders).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

from agents.inference.export import actor_layers
from agents.kernels.csr import extract_csr
from agents.kernels.onehot_linear import OneHotLinear
from agents.networks.onehot_mlp import OneHotMlpPolicy
from wildfire import load_scenario
from wildfire.layout import infer_layout

from helpers import close, make_policy, observations

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

SCENARIOS = [("scenario1", "mmdp"), ("scenario1", "mg"), ("agents4", "mg"), ("scenario3", "mmdp")]


def check_layer(x: torch.Tensor, hidden: int = 256, seed: int = 0) -> None:
    torch.manual_seed(seed)
    dense = nn.Linear(x.shape[1], hidden)
    nn.init.normal_(dense.weight, std=0.3)
    nn.init.normal_(dense.bias, std=0.3)
    mine = OneHotLinear(x.shape[1], hidden)
    mine.load_state_dict(dense.state_dict())
    g = torch.randn(x.shape[0], hidden)
    yd, ym = dense(x), mine(x)
    close(ym, yd)
    (yd * g).sum().backward()
    (ym * g).sum().backward()
    close(mine.weight.grad, dense.weight.grad)
    close(mine.bias.grad, dense.bias.grad)
    close(mine.weight.grad[:, -1], dense.weight.grad[:, -1])  # time column, on its own scale


@pytest.mark.parametrize("name,setting", SCENARIOS)
def test_onehot_layer_equals_dense(name, setting):
    obs = observations(name, setting)
    x = torch.from_numpy(obs)
    assert (x[:, -1] > 0).float().mean() > 0.5  # mostly t > 0
    cfg = load_scenario(name, setting=setting)
    c, p = infer_layout(cfg.obs_size)
    assert (c, p) == (3 + cfg.n_agents, (cfg.n + 1) ** 2)
    assert x[:, p : 3 * p].sum(1).max() > 60  # some states with many burning / burnt trees
    check_layer(x)


def test_wall_cross_and_fallback_entries():
    """Every game observation's wall plane is a cross and takes one table row; a one-hot input
    whose wall plane is not a cross takes one row per wall cell; both exact."""
    obs = observations("scenario1", "mmdp", games=8, steps=20)
    c, p = infer_layout(obs.shape[1])
    csr = extract_csr(torch.from_numpy(obs), c, p)
    per_row = np.diff(csr.indptr)
    nonzero = (obs[:, p : c * p] != 0).sum(1)
    side = int(round(p**0.5))
    np.testing.assert_array_equal(per_row, nonzero - (2 * side - 1) + 1)
    odd = obs.copy()
    rng = np.random.default_rng(3)
    for r in range(0, len(odd), 2):  # a wall cell turned healthy, a healthy one turned wall
        walls = np.flatnonzero(odd[r, 3 * p : 4 * p])
        healthy = np.flatnonzero(odd[r, :p])
        w, h = rng.choice(walls), rng.choice(healthy)
        odd[r, 3 * p + w], odd[r, w] = 0.0, 1.0
        odd[r, h], odd[r, 3 * p + h] = 0.0, 1.0
    csr = extract_csr(torch.from_numpy(odd), c, p)
    per_row = np.diff(csr.indptr)
    nonzero = (odd[:, p : c * p] != 0).sum(1)
    np.testing.assert_array_equal(per_row[0::2], nonzero[0::2])
    check_layer(torch.from_numpy(odd), hidden=64)


@pytest.mark.parametrize("kind", ["dense", "two_planes", "half", "nan", "agent_half", "no_plane"])
def test_non_onehot_input_raises(kind):
    obs = observations("scenario1", "mmdp", games=4, steps=10)
    c, p = infer_layout(obs.shape[1])
    x = obs.copy()
    if kind == "dense":
        x = np.random.default_rng(0).random(x.shape, dtype=np.float32)
    elif kind == "two_planes":
        x[3, 5] = x[3, p + 5] = 1.0
    elif kind == "half":
        x[2, 7], x[2, p + 7] = 0.5, 0.5
    elif kind == "nan":
        x[1, 2 * p + 3] = np.nan
    elif kind == "agent_half":
        x[0, 4 * p + 9] = 0.5
    else:
        x[3, :] = 0.0
    layer = OneHotLinear(obs.shape[1], 8)
    with pytest.raises(ValueError, match="not a one-hot observation"):
        layer(torch.from_numpy(x))
    # and again: there is no mode that falls back to a dense product after a refusal
    with pytest.raises(ValueError, match="not a one-hot observation"):
        layer(torch.from_numpy(x))


def test_layout_inference():
    assert infer_layout(1281) == (5, 256)
    assert infer_layout(1793) == (7, 256)
    assert infer_layout(1281, n_planes=5) == (5, 256)
    with pytest.raises(ValueError):
        infer_layout(1281, n_planes=3)
    with pytest.raises(ValueError):
        OneHotLinear(1282, 4)


@pytest.mark.parametrize("name,setting", [("scenario1", "mmdp"), ("agents4", "mg")])
def test_policy_equals_mlp_policy(name, setting):
    """Same seed -> same initial parameters as SB3's MlpPolicy; same values, log-probs, entropy
    and gradients of every parameter for a PPO-like loss; export reads the same actor."""
    obs = observations(name, setting, games=16, steps=30)
    x = torch.from_numpy(obs)
    dense, mine = make_policy(ActorCriticPolicy, x.shape[1]), make_policy(OneHotMlpPolicy, x.shape[1])
    assert isinstance(mine.mlp_extractor.policy_net[0], OneHotLinear)
    assert isinstance(mine.mlp_extractor.value_net[0], OneHotLinear)
    for (k, a), (k2, b) in zip(dense.state_dict().items(), mine.state_dict().items(), strict=True):
        assert k == k2
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    acts = torch.from_numpy(np.random.default_rng(0).integers(0, 5, len(x)))
    adv = torch.linspace(-1, 1, len(x))
    outs = []
    for p in (dense, mine):
        v, lp, ent = p.evaluate_actions(x, acts)
        loss = -(lp * adv).mean() + ((v.flatten() - 1) ** 2).mean() - 0.01 * ent.mean()
        loss.backward()
        outs.append((v, lp, ent, p.predict_values(x)))
    for a, b in zip(*outs, strict=True):
        close(b.detach(), a.detach())
    for (k, a), b in zip(dense.named_parameters(), mine.parameters(), strict=True):
        assert a.grad is not None and b.grad is not None, k
        close(b.grad, a.grad)
    for (wa, ba), (wb, bb) in zip(actor_layers(dense), actor_layers(mine), strict=True):
        torch.testing.assert_close(wa, wb, rtol=0, atol=0)
        torch.testing.assert_close(ba, bb, rtol=0, atol=0)


def test_csr_shared_between_nets(monkeypatch):
    """One SB3 forward extracts the observations once for both first layers."""
    import agents.kernels.onehot_linear as ol

    obs = torch.from_numpy(observations("scenario1", "mmdp", games=4, steps=10))
    p = make_policy(OneHotMlpPolicy, obs.shape[1])
    calls = []
    real = ol.extract_csr
    monkeypatch.setattr(ol, "extract_csr", lambda *a: calls.append(1) or real(*a))
    with torch.no_grad():
        p(obs)
    p.evaluate_actions(obs, torch.zeros(len(obs), dtype=torch.long))
    assert len(calls) == 2


def test_save_load(tmp_path):
    cfg = load_scenario("scenario1", setting="mmdp")
    from agents.envs.fast import SharedVecEnv

    env = SharedVecEnv(cfg, 2, seed=0)
    model = PPO(
        OneHotMlpPolicy, env, n_steps=16, batch_size=32, n_epochs=1, seed=0, policy_kwargs={"net_arch": [32]}
    )
    model.learn(64)
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    assert type(loaded.policy) is OneHotMlpPolicy
    obs = torch.from_numpy(observations("scenario1", "mmdp", games=4, steps=10))
    with torch.no_grad():
        torch.testing.assert_close(loaded.policy.predict_values(obs), model.policy.predict_values(obs))


def test_double_backward_equals_dense():
    """Second derivatives (TRPO's Fisher-vector products go through the weight gradient)."""
    x = torch.from_numpy(observations("scenario1", "mmdp", games=8, steps=20))
    torch.manual_seed(0)
    dense = nn.Linear(x.shape[1], 32)
    mine = OneHotLinear(x.shape[1], 32)
    mine.load_state_dict(dense.state_dict())
    vw, vb = torch.randn(32, x.shape[1]), torch.randn(32)
    res = []
    for m in (dense, mine):
        y = torch.tanh(m(x))
        gw, gb = torch.autograd.grad(y.pow(3).sum(), (m.weight, m.bias), create_graph=True)
        hw, hb = torch.autograd.grad((gw * vw).sum() + (gb * vb).sum(), (m.weight, m.bias))
        res.append((gw.detach(), gb.detach(), hw, hb))
    for a, b in zip(*res, strict=True):
        close(b, a)


def test_inference_tables_follow_in_place_updates():
    """Without autograd the layer reuses its tables while the parameters are unchanged; an
    optimiser step that does not bump ``_version`` (torch's fused Adam) still reaches them."""
    x = torch.from_numpy(observations("scenario1", "mmdp", games=4, steps=20))
    torch.manual_seed(3)
    dense = nn.Linear(x.shape[1], 64)
    mine = OneHotLinear(x.shape[1], 64)
    mine.load_state_dict(dense.state_dict())
    opt = torch.optim.Adam(mine.parameters(), lr=0.05, fused=True)
    for _ in range(3):
        with torch.no_grad():
            close(mine(x), dense(x))
            close(mine(x), dense(x))  # second call: from the cache
        version = mine.weight._version
        opt.zero_grad()
        mine(x).pow(2).mean().backward()
        opt.step()
        assert mine.weight._version == version  # the case a version check would miss
        dense.load_state_dict(mine.state_dict())
