"""bfloat16 hidden products (``agents.kernels.bf16_layers``, ``policy_kwargs.hidden_dtype``).

Tolerance, derived from bfloat16's unit roundoff u = 2^-8 (8 significant bits): each product
term x_i w_i has both factors rounded (relative error <= 2u + u^2) and the float32-accumulated
sum is rounded once more (u), so ``|y_bf16 - y| <= 3.01 u (|x| |W|^T) + 1e-6`` elementwise, and
alike for both backward products (the bound is about 1% of the outputs' spread here). A layer
with a wrong or transposed operand fails by the outputs' whole spread; the test also checks the
result differs from float32's, so it does compute in bfloat16.
"""

from __future__ import annotations

import pytest
import torch
from torch import nn

from agents.hyperparams import HyperparamError, resolve, validate
from agents.kernels import bf16_layers as bf16
from agents.kernels.bf16_layers import Bf16Linear
from agents.kernels.blas_layers import BlasLinear
from agents.kernels.onehot_linear import OneHotLinear
from agents.networks.onehot_mlp import OneHotMlpPolicy

from helpers import make_policy, observations

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")
U = 2.0**-8
needs_bf16 = pytest.mark.skipif(not bf16.bf16_supported(), reason="no native bfloat16 products on this CPU")


def bound(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return 3.01 * U * (a.abs() @ b.abs()) + 1e-6


def test_forward_and_backward_within_bfloat16_rounding():
    torch.manual_seed(0)
    ref = nn.Linear(256, 64)
    mine = nn.utils.skip_init(Bf16Linear, 256, 64)
    mine.weight, mine.bias = ref.weight, ref.bias
    x = torch.randn(500, 256, requires_grad=True)
    g = torch.randn(500, 64)
    outs = []
    for m in (ref, mine):
        x.grad, ref.weight.grad, ref.bias.grad = None, None, None
        y = m(x)
        (y * g).sum().backward()
        outs.append((y.detach(), x.grad.clone(), ref.weight.grad.clone(), ref.bias.grad.clone()))
    (y0, gx0, gw0, gb0), (y1, gx1, gw1, gb1) = outs
    w = ref.weight.detach()
    assert y1.dtype == gx1.dtype == gw1.dtype == torch.float32
    assert ((y1 - y0).abs() <= bound(x.detach(), w.T)).all()
    assert ((gx1 - gx0).abs() <= bound(g, w)).all()
    assert ((gw1 - gw0).abs() <= bound(g.T, x.detach())).all()
    torch.testing.assert_close(gb1, gb0)  # the bias is added in float32
    assert (y1 != y0).any()  # it does compute in bfloat16 (else this test proves nothing)


def test_double_backward_runs():
    """TRPO differentiates the gradient: the layer is torch ops, so autograd can."""
    lin = Bf16Linear(8, 4)
    x = torch.randn(5, 8)
    y = torch.tanh(lin(x)).pow(2).sum()
    (gw,) = torch.autograd.grad(y, lin.weight, create_graph=True)
    (hv,) = torch.autograd.grad((gw * torch.ones_like(gw)).sum(), lin.weight)
    assert torch.isfinite(hv).all() and hv.abs().sum() > 0


@needs_bf16
def test_policy_hidden_layers_bfloat16_and_state_dict_unchanged():
    ref = make_policy(OneHotMlpPolicy, 1281)
    p = make_policy(OneHotMlpPolicy, 1281, hidden_dtype="bfloat16")
    for net in (p.mlp_extractor.policy_net, p.mlp_extractor.value_net):
        assert isinstance(net[0], OneHotLinear)  # the first layer stays exact float32
        assert type(net[2]) is Bf16Linear
    sd0, sd1 = ref.state_dict(), p.state_dict()
    assert list(sd0) == list(sd1) and all(sd0[k].dtype == sd1[k].dtype == torch.float32 for k in sd0)
    p.load_state_dict(sd0)
    obs = torch.from_numpy(observations("scenario1", "mmdp", games=4, steps=10)[:64])
    with torch.no_grad():
        lp0 = ref.get_distribution(obs).distribution.logits
        lp1 = p.get_distribution(obs).distribution.logits
    # same weights: logits agree to bfloat16 rounding through two layers (loose: 0.05 absolute,
    # far below the size of the logits' spread that a wrong layer would give)
    assert (lp1 - lp0).abs().max() < 0.05 and (lp1 != lp0).any()


def test_unsupported_cpu_keeps_float32_with_a_warning(monkeypatch):
    monkeypatch.setattr(bf16, "bf16_supported", lambda: False)
    seq = nn.Sequential(BlasLinear(4, 4), nn.Tanh())
    with pytest.warns(RuntimeWarning, match="no native bfloat16"):
        bf16.bf16_layers(seq)
    assert type(seq[0]) is BlasLinear
    with pytest.warns(RuntimeWarning, match="keeping float32 hidden layers"):
        p = make_policy(OneHotMlpPolicy, 1281, hidden_dtype="bfloat16")
    for net in (p.mlp_extractor.policy_net, p.mlp_extractor.value_net):
        assert type(net[2]) is BlasLinear and net[2].weight.dtype == torch.float32


def test_supported_cpu_gets_bfloat16_layers(monkeypatch):
    """Probe says yes (whatever this CPU is): plain dense layers become Bf16Linear holding the
    same parameter objects, other modules stay, and nothing warns (RuntimeWarning is an error)."""
    monkeypatch.setattr(bf16, "bf16_supported", lambda: True)
    seq = nn.Sequential(OneHotLinear(1281, 8), nn.Tanh(), BlasLinear(8, 4), nn.Linear(4, 3))
    params = [m.weight for m in seq if hasattr(m, "weight")]
    bf16.bf16_layers(seq)
    assert [type(m) for m in seq] == [OneHotLinear, nn.Tanh, Bf16Linear, Bf16Linear]
    assert [m.weight for m in seq if hasattr(m, "weight")] == params
    p = make_policy(OneHotMlpPolicy, 1281, hidden_dtype="bfloat16")
    for net in (p.mlp_extractor.policy_net, p.mlp_extractor.value_net):
        assert type(net[0]) is OneHotLinear and type(net[2]) is Bf16Linear


@pytest.mark.parametrize("native", [False, True])
def test_the_run_records_the_dtype_this_cpu_gives_it(monkeypatch, native):
    monkeypatch.setattr(bf16, "bf16_supported", lambda: native)
    assert bf16.effective_hidden_dtype("bfloat16") == ("bfloat16" if native else "float32")
    assert bf16.effective_hidden_dtype("float32") == bf16.effective_hidden_dtype(None) == "float32"


@pytest.mark.parametrize(("avx512_bf16", "amx"), [(False, False), (True, False), (False, True), (True, True)])
def test_probe_reads_both_private_torch_checks(monkeypatch, avx512_bf16, amx):
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16, raising=False)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx, raising=False)
    assert bf16.bf16_supported() is (avx512_bf16 or amx)


def test_probe_missing_from_torch_means_unsupported(monkeypatch):
    """The checks are private torch functions: a torch without them gives False, not an error,
    and the layers then stay float32 with the warning."""
    monkeypatch.delattr(torch.cpu, "_is_avx512_bf16_supported", raising=False)
    monkeypatch.delattr(torch.cpu, "_is_amx_tile_supported", raising=False)
    assert not hasattr(torch.cpu, "_is_avx512_bf16_supported")
    assert not hasattr(torch.cpu, "_is_amx_tile_supported")
    assert bf16.bf16_supported() is False
    seq = nn.Sequential(BlasLinear(4, 4))
    with pytest.warns(RuntimeWarning, match="no native bfloat16"):
        bf16.bf16_layers(seq)
    assert type(seq[0]) is BlasLinear


def test_hidden_dtype_is_validated_before_training():
    hp = resolve("scenario1", "mmdp", "quick", ["policy_kwargs.hidden_dtype:float16"])
    assert hp["policy_kwargs"]["net_arch"] == [256, 256]  # the dotted override kept the rest
    with pytest.raises(HyperparamError, match="hidden_dtype = 'float16' is invalid"):
        validate(hp)
    hp = resolve("scenario1", "mmdp", "quick", ["policy:MlpPolicy", "policy_kwargs.hidden_dtype:bfloat16"])
    with pytest.raises(HyperparamError, match="only OneHotMlpPolicy"):
        validate(hp)
    with pytest.raises(ValueError, match="hidden_dtype"):
        make_policy(OneHotMlpPolicy, 1281, hidden_dtype="half")


def test_dotted_override_into_a_non_mapping_is_refused():
    with pytest.raises(HyperparamError, match="n_steps is 64, not a mapping"):
        resolve("scenario1", "mmdp", "quick", ["n_steps.x:1"])
