"""``nn.Linear`` whose products run in bfloat16: mixed precision for CPUs with AVX512-BF16.

Why: the paper's obs-256-256 networks spend most of a PPO update in the hidden layers' six
``2048 x 256 @ 256 x 256`` products, which one float32 core here computes at its FMA peak
(about 3 ms each). With AVX512-BF16 (this machine's AMD EPYC) torch's oneDNN kernel multiplies
bfloat16 inputs, accumulating in float32, about 2.3x faster (1.3 ms).

What changes: the weight, bias, optimiser state and output stay float32 (the weights are the
float32 master copy that is saved and exported); each product's inputs and result are rounded
to bfloat16 (8 significant bits, relative error at most 2^-9 per rounding) in the forward and
both backward products. Training takes another trajectory than float32's, not another learning
problem; evaluation computes the exported float32 network exactly. Written with differentiable
torch ops, so double backward (TRPO) works. On CPUs without native bfloat16 products the layers
stay float32 (``bf16_layers`` warns), since emulated bfloat16 would be slower, not faster.
"""

from __future__ import annotations

import warnings

import torch
import torch.nn.functional as F
from torch import nn

from .blas_layers import BlasLinear, relink_linear

__all__ = ["Bf16Linear", "bf16_layers", "bf16_supported"]


def bf16_supported() -> bool:
    """Whether this CPU multiplies bfloat16 natively (AVX512-BF16 or AMX), so the layers gain."""
    cpu = torch.cpu
    return bool(
        getattr(cpu, "_is_avx512_bf16_supported", lambda: False)()
        or getattr(cpu, "_is_amx_tile_supported", lambda: False)()
    )


class Bf16Linear(nn.Linear):
    """``nn.Linear`` (same float32 parameters and state dict) whose product is computed in
    bfloat16 and returned as float32; the bias is added in float32."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.device.type != "cpu" or self.weight.dtype != torch.float32:
            return super().forward(x)
        out = F.linear(x.to(torch.bfloat16), self.weight.to(torch.bfloat16)).float()
        return out + self.bias if self.bias is not None else out


def effective_hidden_dtype(requested: str | None) -> str:
    """The hidden layers' dtype a run gets on this CPU: ``bfloat16`` only where it was asked for
    and the CPU has native products (``bf16_layers`` keeps float32 elsewhere)."""
    return "bfloat16" if requested == "bfloat16" and bf16_supported() else "float32"


def bf16_layers(seq: nn.Sequential) -> nn.Sequential:
    """Replace every plain dense layer of ``seq`` (``nn.Linear`` or ``BlasLinear``, not other
    subclasses such as the one-hot first layer) by a ``Bf16Linear`` sharing its parameters; a
    no-op with a warning where the CPU has no native bfloat16 products."""
    if not bf16_supported():
        warnings.warn(
            "hidden_dtype bfloat16: this CPU has no native bfloat16 products (AVX512-BF16 or AMX); "
            "keeping float32 hidden layers",
            RuntimeWarning,
            stacklevel=2,
        )
        return seq
    for k, m in enumerate(seq):
        if type(m) in (nn.Linear, BlasLinear):
            seq[k] = relink_linear(m, Bf16Linear)
    return seq
