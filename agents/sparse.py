"""The first layer as an embedding bag: exact for any input, fast for one-hot ones.

``SparseInputLinear`` is an ``nn.Linear`` (same parameters, layout and initialisation) whose
forward sums the weight columns of the nonzero inputs, scaled by their values, with
``F.embedding_bag``; autograd then touches only those columns. ``OneHotMlpPolicy`` is SB3's
``ActorCriticPolicy`` with the first layer of its policy and value nets swapped for it.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn
from torch.nn import functional as F


class _SparseMatmul(torch.autograd.Function):
    """``x @ W.T`` with the forward as an embedding bag over the nonzeros of ``x``; the weight
    gradient ``g.T @ x`` is dense (PyTorch's embedding-bag backward is slower on CPU)."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
        rows, cols = torch.nonzero(x, as_tuple=True)
        counts = torch.bincount(rows, minlength=x.shape[0])
        offsets = torch.cumsum(counts, 0) - counts
        w_t = weight.detach().t().contiguous()
        out = F.embedding_bag(cols, w_t, offsets, mode="sum", per_sample_weights=x[rows, cols])
        ctx.save_for_backward(x, weight)
        return out

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        x, weight = ctx.saved_tensors
        grad_x = grad_out @ weight if ctx.needs_input_grad[0] else None
        grad_w = grad_out.t() @ x if ctx.needs_input_grad[1] else None
        return grad_x, grad_w


class SparseInputLinear(nn.Linear):
    """``nn.Linear`` computed as ``sum_j x_j W[:, j] + b`` over the nonzero ``x_j`` of each row."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != 2:
            return super().forward(x)
        out = _SparseMatmul.apply(x, self.weight)
        return out + self.bias if self.bias is not None else out


def sparsify_first_layer(seq: nn.Sequential) -> None:
    """Replace the first ``nn.Linear`` of ``seq`` by a ``SparseInputLinear`` sharing its parameters."""
    for k, m in enumerate(seq):
        if isinstance(m, nn.Linear):
            new = SparseInputLinear(m.in_features, m.out_features, bias=m.bias is not None)
            new.weight = m.weight
            if m.bias is not None:
                new.bias = m.bias
            seq[k] = new
            return
    raise ValueError("no nn.Linear layer to replace")


class OneHotMlpPolicy(ActorCriticPolicy):
    """SB3's MLP actor-critic whose first policy and value layers are embedding bags (same maths)."""

    def _build_mlp_extractor(self) -> None:
        super()._build_mlp_extractor()
        sparsify_first_layer(self.mlp_extractor.policy_net)
        sparsify_first_layer(self.mlp_extractor.value_net)
