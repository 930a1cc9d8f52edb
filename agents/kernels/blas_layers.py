"""``nn.Linear`` and ``nn.Tanh`` computed with numpy (its OpenBLAS) instead of torch's CPU kernels.

Why: on this machine (AMD EPYC with AVX-512, one thread) numpy takes the tanh of ``2048 x 256``
float32 in 0.2 ms against torch's 1.4 ms, and multiplies ``2048 x 256 @ 256 x 256`` in 2.7 ms
against 3.1 to 3.7 ms; the paper's obs-256-256 networks spend most of a PPO update there.

``BlasLinear`` and ``BlasTanh`` are the torch modules themselves (same parameters, state dict,
initialisation, maths); only the kernels differ. Forward and backward run in numpy for CPU
float32/float64 tensors, in torch otherwise. A backward that autograd records (double backward,
``create_graph=True``, e.g. TRPO's Fisher-vector products) is written with torch ops, so higher
derivatives stay exact. ``blas_layers(seq)`` swaps them into an ``nn.Sequential`` in place.

Thread count: numpy's BLAS threads are not torch's; ``agents.kernels.threads.limit_threads`` sets both.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

__all__ = ["BlasLinear", "BlasTanh", "blas_layers", "numpy_path", "relink_linear"]

_DTYPES = (torch.float32, torch.float64)


def numpy_path(*tensors: torch.Tensor) -> bool:
    """Whether these tensors can go through numpy: all on the CPU, one real float dtype."""
    t0 = tensors[0]
    return t0.dtype in _DTYPES and all(t.device.type == "cpu" and t.dtype == t0.dtype for t in tensors)


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().numpy()


class _LinearFn(torch.autograd.Function):
    """``x W^T + b`` with numpy's matmul, forward and (unrecorded) backward."""

    @staticmethod
    def forward(ctx, x, weight, bias):
        out = _np(x) @ _np(weight).T
        if bias is not None:
            out += _np(bias)
        ctx.save_for_backward(x, weight)
        ctx.has_bias = bias is not None
        return torch.from_numpy(out)

    @staticmethod
    def backward(ctx, g):
        x, weight = ctx.saved_tensors
        need_x, need_w, need_b = ctx.needs_input_grad
        need_b = need_b and ctx.has_bias
        if torch.is_grad_enabled():  # create_graph: torch ops, so autograd can differentiate them
            return (
                g @ weight if need_x else None,
                g.T @ x if need_w else None,
                g.sum(0) if need_b else None,
            )
        gn = _np(g)
        return (
            torch.from_numpy(gn @ _np(weight)) if need_x else None,
            torch.from_numpy(gn.T @ _np(x)) if need_w else None,
            torch.from_numpy(gn.sum(0)) if need_b else None,
        )


class _TanhFn(torch.autograd.Function):
    """``tanh(x)`` with numpy; the backward ``g (1 - y^2)`` from the saved output."""

    @staticmethod
    def forward(ctx, x):
        y = torch.from_numpy(np.tanh(_np(x)))
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, g):
        (y,) = ctx.saved_tensors
        if torch.is_grad_enabled():
            return g * (1 - y * y)  # differentiable: y carries this function's graph
        return torch.ops.aten.tanh_backward(g, y)


class BlasLinear(nn.Linear):
    """``nn.Linear`` whose product runs in numpy on the CPU (torch elsewhere); see the module."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != 2 or not numpy_path(x, self.weight):
            return super().forward(x)
        return _LinearFn.apply(x, self.weight, self.bias)


class BlasTanh(nn.Tanh):
    """``nn.Tanh`` computed by numpy on the CPU (torch elsewhere)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not numpy_path(x):
            return super().forward(x)
        return _TanhFn.apply(x)


def relink_linear(m: nn.Linear, cls: type[nn.Linear], **kwargs) -> nn.Linear:
    """A ``cls`` (an ``nn.Linear`` subclass) holding ``m``'s own weight and bias objects: no
    parameter is allocated or initialised, so no random numbers are drawn."""
    new = nn.utils.skip_init(
        cls,
        m.in_features,
        m.out_features,
        bias=m.bias is not None,
        device=m.weight.device,
        dtype=m.weight.dtype,
        **kwargs,
    )
    new.weight = m.weight
    if m.bias is not None:
        new.bias = m.bias
    return new


def blas_layers(seq: nn.Sequential) -> nn.Sequential:
    """Replace every plain ``nn.Linear`` and ``nn.Tanh`` of ``seq`` by its Blas twin, sharing the
    parameters (no random numbers drawn); subclasses of ``nn.Linear`` are left alone."""
    for k, m in enumerate(seq):
        if type(m) is nn.Linear:
            seq[k] = relink_linear(m, BlasLinear)
        elif type(m) is nn.Tanh:
            seq[k] = BlasTanh()
    return seq
