"""The per-agent optimiser steps of the team learner, on stacked parameters: each agent's slice
gets the gradient clip and the Adam step its own SB3 learner would give it."""

from __future__ import annotations

import torch as th

__all__ = ["ADAM_BETAS", "batched_adam_step", "clip_per_agent"]

ADAM_BETAS = (0.9, 0.999)  # torch's Adam defaults, which SB3's PPO keeps


def clip_per_agent(grads: list[th.Tensor], max_norm: float) -> th.Tensor:
    """Scale each agent's slice of the stacked gradients as ``clip_grad_norm_`` would its own
    (the norm over all its parameters; factor ``min(1, max / (norm + 1e-6))``); its norms ``(N,)``."""
    n = grads[0].shape[0]
    norms = th.linalg.vector_norm(
        th.stack([th.linalg.vector_norm(g.reshape(n, -1), dim=1) for g in grads]), dim=0
    )
    coef = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(coef.view(-1, *([1] * (g.dim() - 1))))
    return norms


def batched_adam_step(
    params: list[th.Tensor],
    moments: list[tuple[th.Tensor, th.Tensor]],
    steps: list[list[th.Tensor]],
    active: th.Tensor,
    lr: float,
    eps: float,
    fused: bool = False,
) -> None:
    """torch's Adam (``torch.optim.adam.adam``, no weight decay) on the rows ``active`` of stacked
    parameters, each agent with its own moments and step counts ``steps[agent][param]`` (float32
    scalars, as torch keeps them); the other rows stay as they were. ``fused``: torch's fused
    kernel, as the runs' ``optimizer_kwargs`` ask."""
    from torch.optim.adam import adam

    rows = [i for i in range(active.shape[0]) if bool(active[i])]
    if not rows:
        return
    with th.no_grad():
        adam(
            [p[i] for i in rows for p in params],
            [p.grad[i] for i in rows for p in params],
            [m[i] for i in rows for m, _ in moments],
            [v[i] for i in rows for _, v in moments],
            [],
            [steps[i][k] for i in rows for k in range(len(params))],
            foreach=False if fused else None,
            fused=fused,
            amsgrad=False,
            beta1=ADAM_BETAS[0],
            beta2=ADAM_BETAS[1],
            lr=lr,
            weight_decay=0.0,
            eps=eps,
            maximize=False,
        )
