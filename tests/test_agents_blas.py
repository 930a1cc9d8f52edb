"""The numpy-kernel layers (``agents.kernels.blas_layers``) equal torch's, to every derivative order used;
the once-per-rollout CSR buffer (``agents.kernels.rollout_buffer``) hands out exactly SB3's samples.

Tolerance for float32 comparisons: rounding relative to the compared tensor's scale,
``|a - b| <= 1e-5 * max|b|`` (the two libraries sum the same products in different orders);
float64 gradchecks use torch's defaults.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.buffers import RolloutBuffer
from torch import nn

from agents.hyperparams import resolve
from agents.kernels.blas_layers import BlasLinear, BlasTanh, blas_layers
from agents.kernels.csr import OneHotBatch, extract_csr, take_rows
from agents.kernels.onehot_linear import OneHotLinear
from agents.kernels.rollout_buffer import OneHotRolloutBuffer
from agents.learners.separate import SeparateTrainer
from agents.learners.single import SingleTrainer
from agents.networks.onehot_mlp import OneHotMlpPolicy
from wildfire import load_scenario
from wildfire.layout import infer_layout

from helpers import TINY_HP, close, make_policy, observations

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")


def test_blas_sequential_equals_torch():
    torch.manual_seed(0)
    ref = nn.Sequential(nn.Linear(40, 64), nn.Tanh(), nn.Linear(64, 32), nn.Tanh())
    mine = blas_layers(nn.Sequential(*[m for m in ref]))  # same parameter objects
    assert isinstance(mine[0], BlasLinear) and isinstance(mine[1], BlasTanh)
    assert mine[0].weight is ref[0].weight
    x = torch.randn(300, 40, requires_grad=True)
    g = torch.randn(300, 32)
    outs = []
    for m in (ref, mine):
        x.grad = None
        for p in ref.parameters():
            p.grad = None
        y = m(x) if m is mine else nn.functional.tanh(m[2](nn.functional.tanh(m[0](x))))
        (y * g).sum().backward()
        outs.append([y.detach(), x.grad.clone(), *[p.grad.clone() for p in ref.parameters()]])
    for a, b in zip(*outs, strict=True):
        close(b, a)


def test_blas_second_derivatives():
    """float64 gradcheck and gradgradcheck (the recorded backward is torch ops)."""
    torch.manual_seed(1)
    lin = BlasLinear(6, 4).double()
    x = torch.randn(5, 6, dtype=torch.float64, requires_grad=True)

    def f(x, w, b):
        lin.weight, lin.bias = nn.Parameter(w), nn.Parameter(b)
        return BlasTanh()(lin(x))

    def g(x, w, b):  # functional form so gradcheck differentiates the parameters too
        from agents.kernels.blas_layers import _LinearFn, _TanhFn

        return _TanhFn.apply(_LinearFn.apply(x, w, b))

    w = lin.weight.detach().clone().requires_grad_(True)
    b = lin.bias.detach().clone().requires_grad_(True)
    assert torch.autograd.gradcheck(g, (x, w, b))
    assert torch.autograd.gradgradcheck(g, (x, w, b))
    with torch.no_grad():
        ref = torch.tanh(x @ w.T + b)
    torch.testing.assert_close(f(x, w, b), ref)


def test_non_cpu_or_other_dtype_falls_back():
    lin = BlasLinear(3, 2)
    x16 = torch.randn(4, 3, dtype=torch.bfloat16)
    y = lin.to(torch.bfloat16)(x16)  # bfloat16: torch's kernel
    assert y.dtype == torch.bfloat16
    x3 = torch.randn(2, 4, 3)
    torch.testing.assert_close(BlasLinear(3, 2)(x3).shape, torch.Size([2, 4, 2]))


def test_policy_hidden_layers_are_blas():
    p = make_policy(OneHotMlpPolicy, 1281)
    for net in (p.mlp_extractor.policy_net, p.mlp_extractor.value_net):
        assert isinstance(net[0], OneHotLinear)
        assert [type(m) for m in net[1:]] == [BlasTanh, BlasLinear, BlasTanh]


def fill(buf_cls, obs: np.ndarray, n_envs: int = 4, seed: int = 0):
    """A buffer of len(obs) // n_envs steps filled with ``obs`` and seeded random rest."""
    rng = np.random.default_rng(seed)
    steps = len(obs) // n_envs
    space = gym.spaces.Box(0.0, 1.0, (obs.shape[1],), np.float32)
    buf = buf_cls(steps, space, gym.spaces.Discrete(5), device="cpu", n_envs=n_envs)
    for s in range(steps):
        buf.add(
            obs[s * n_envs : (s + 1) * n_envs],
            rng.integers(0, 5, (n_envs, 1)),
            rng.normal(size=n_envs).astype(np.float32),
            rng.random(n_envs) < 0.05,
            torch.from_numpy(rng.normal(size=n_envs).astype(np.float32)),
            torch.from_numpy(rng.normal(size=n_envs).astype(np.float32)),
        )
    buf.compute_returns_and_advantage(torch.zeros(n_envs), np.zeros(n_envs, dtype=bool))
    return buf


def test_buffer_samples_equal_sb3_and_carry_their_csr():
    obs = observations("scenario1", "mmdp", games=16, steps=40)
    obs = obs[: len(obs) // 4 * 4]
    ref, mine = fill(RolloutBuffer, obs), fill(OneHotRolloutBuffer, obs)
    c, p = infer_layout(obs.shape[1])
    np.random.seed(5)  # noqa: NPY002 - SB3's buffers shuffle with the legacy global RNG
    a = list(ref.get(64))
    np.random.seed(5)  # noqa: NPY002
    b = list(mine.get(64))
    assert len(a) == len(b) > 2
    pol = make_policy(OneHotMlpPolicy, obs.shape[1])
    for sa, sb in zip(a, b, strict=True):
        for ta, tb in zip(sa, sb, strict=True):
            torch.testing.assert_close(tb, ta, rtol=0, atol=0)
        assert not isinstance(sa.observations, OneHotBatch) and isinstance(sb.observations, OneHotBatch)
        got, want = sb.observations.csr, extract_csr(sa.observations, c, p)
        for f in ("indptr", "t"):
            np.testing.assert_array_equal(getattr(got, f), getattr(want, f))
        np.testing.assert_array_equal(got.idx[: got.indptr[-1]], want.idx[: want.indptr[-1]])
        act = sa.actions.long().flatten()
        with torch.no_grad():
            for x, y in zip(
                pol.evaluate_actions(sb.observations, act),
                pol.evaluate_actions(sa.observations, act),
                strict=True,
            ):
                torch.testing.assert_close(x, y, rtol=0, atol=0)


def test_buffer_refuses_other_observations():
    obs = np.random.default_rng(0).random((64, 1281), dtype=np.float32)  # right size, not one-hot
    buf = fill(OneHotRolloutBuffer, obs)
    with pytest.raises(ValueError, match="not a one-hot observation"):
        next(iter(buf.get(16)))
    with pytest.raises(ValueError, match="no one-hot observation layout"):
        fill(OneHotRolloutBuffer, np.zeros((64, 7), np.float32))


def test_take_rows():
    obs = torch.from_numpy(observations("scenario1", "mmdp", games=4, steps=10))
    c, p = infer_layout(obs.shape[1])
    full = extract_csr(obs, c, p)
    rows = np.array([5, 0, 5, len(obs) - 1])
    got, want = take_rows(full, rows), extract_csr(obs[rows], c, p)
    np.testing.assert_array_equal(got.indptr, want.indptr)
    np.testing.assert_array_equal(got.idx[: got.indptr[-1]], want.idx[: want.indptr[-1]])


@pytest.mark.parametrize("kind", ["shared", "separate"])
def test_trainers_use_the_buffer(kind):
    cfg = load_scenario("scenario1", setting="mmdp" if kind == "shared" else "mg")
    hp = resolve(cfg.name, "mmdp" if kind == "shared" else "mg", "quick", TINY_HP)
    tr = SingleTrainer(cfg, hp, "shared", seed=0) if kind == "shared" else SeparateTrainer(cfg, hp, seed=0)
    assert all(type(m.rollout_buffer) is OneHotRolloutBuffer for m in tr.models)
    tr.learn(64)
    assert tr.agent_steps >= 64
    mlp = resolve(cfg.name, "mmdp", "quick", ["n_envs:2", "n_steps:16", "batch_size:16", "policy:MlpPolicy"])
    assert (
        type(SingleTrainer(load_scenario("scenario1", setting="mmdp"), mlp, "shared").model.rollout_buffer)
        is RolloutBuffer
    )


def test_buffer_without_dense_obs_gives_the_same_policy_outputs():
    """``dense_obs=False``: minibatches carry only the CSR; every policy entry point SB3's PPO
    and TRPO call (evaluate_actions, get_distribution, predict_values) gives exactly what the
    copied observations give, and anything that would read the values is refused."""
    obs = observations("scenario1", "mmdp", games=16, steps=40)
    obs = obs[: len(obs) // 4 * 4]
    ref = fill(OneHotRolloutBuffer, obs)
    mine = fill(lambda *a, **k: OneHotRolloutBuffer(*a, dense_obs=False, **k), obs)
    pol = make_policy(OneHotMlpPolicy, obs.shape[1])
    np.random.seed(7)  # noqa: NPY002 - SB3's buffers shuffle with the legacy global RNG
    a = list(ref.get(64))
    np.random.seed(7)  # noqa: NPY002
    b = list(mine.get(64))
    for sa, sb in zip(a, b, strict=True):
        assert isinstance(sb.observations, OneHotBatch) and not sb.observations.has_values
        assert sb.observations.shape == sa.observations.shape
        assert sb.observations.stride() == (0, 0)  # nothing copied
        act = sa.actions.long().flatten()
        with torch.no_grad():
            pairs = [
                (pol.evaluate_actions(sb.observations, act), pol.evaluate_actions(sa.observations, act)),
                (
                    (pol.get_distribution(sb.observations).distribution.logits,),
                    (pol.get_distribution(sa.observations).distribution.logits,),
                ),
                ((pol.predict_values(sb.observations),), (pol.predict_values(sa.observations),)),
            ]
        for xs, ys in pairs:
            for x, y in zip(xs, ys, strict=True):
                torch.testing.assert_close(x, y, rtol=0, atol=0)
    act = b[0].actions.long().flatten()
    # a path that would read the values densely (float64 weights) is refused
    dense = make_policy(OneHotMlpPolicy, obs.shape[1]).double()
    with pytest.raises(RuntimeError, match="cannot be read densely"):
        dense.evaluate_actions(b[0].observations, act)
    # a copy of the placeholder (what a replaced sample would be) holds zeros: refused, not trained on
    with pytest.raises(ValueError, match="not a one-hot observation"):
        pol.evaluate_actions(b[0].observations.clone(), act)
    assert type(b[0].observations.clone()) is torch.Tensor  # torch never passes the CSR on
    # a batch whose CSR went missing or does not fit is refused
    lost = b[0].observations.as_subclass(OneHotBatch)
    with pytest.raises(RuntimeError, match="without a CSR"):
        pol.evaluate_actions(lost, act)
