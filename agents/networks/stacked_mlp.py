"""``StackedActorCritic``: N agents' SB3 MLP actor-critics as one batched network.

Each SB3 parameter becomes one tensor with a leading agent axis, so a forward of every agent is
one batched product per layer; the one-hot first layer is a sum of weight rows per agent
(``agents.kernels.onehot_linear``), exact forward and backward; tanh runs in numpy, as in the
agents' own SB3 networks (``agents.kernels.blas_layers``), and a layer that is a ``Bf16Linear``
there multiplies in bfloat16 here too (inputs rounded, float32 bias and result). Any subset of the agents can be
run (the others get zero gradients), as the team learner does once some agents stopped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch as th
from torch import nn

from ..kernels.bf16_layers import Bf16Linear
from ..kernels.blas_layers import BlasTanh
from ..kernels.csr import CSR, extract_csr
from ..kernels.onehot_linear import OneHotLinear, gather_tables, rows_backward, rows_forward

__all__ = ["StackedActorCritic"]


class _StackedRows(th.autograd.Function):
    """``(W (N, H, D), b (N, H), csrs) -> (K, M, H)``: the rows ``csrs[k]`` through the one-hot
    first layer of agent ``agents[k]`` (all N in order when None), with the exact weight and
    bias gradients of each; the other agents' gradients are 0."""

    @staticmethod
    def forward(ctx, weight, bias, csrs, tables=None, agents=None):
        agents = list(range(len(csrs))) if agents is None else agents
        out = np.stack(
            [
                rows_forward(weight[a], bias[a], c, tables[a] if tables else None)
                for a, c in zip(agents, csrs, strict=True)
            ]
        )
        ctx.csrs, ctx.agents, ctx.shape = csrs, agents, (weight.shape, bias.shape)
        return th.from_numpy(out)

    @staticmethod
    def backward(ctx, grad_out):
        g = grad_out.detach().float().contiguous().numpy()
        w_shape, b_shape = ctx.shape
        gw = np.empty(tuple(w_shape), dtype=np.float32)
        gb = np.empty(tuple(b_shape), dtype=np.float32)
        idle = [a for a in range(w_shape[0]) if a not in ctx.agents]
        gw[idle], gb[idle] = 0.0, 0.0
        for k, (a, c) in enumerate(zip(ctx.agents, ctx.csrs, strict=True)):
            rows_backward(g[k], c, gw[a], gb[a])
        return th.from_numpy(gw), th.from_numpy(gb), None, None, None


@dataclass
class _Net:
    """One MLP (the actor's or the critic's) as stacked layers: names of the SB3 parameters."""

    layers: list[tuple[str, str]]  # (weight name, bias name), first to last, head included
    onehot: bool  # the first layer takes the one-hot rows
    bf16: list[bool]  # per layer: its product runs in bfloat16 (a Bf16Linear in the SB3 network)


class StackedActorCritic:
    """The N agents' SB3 ``ActorCriticPolicy`` networks (MLP, discrete actions) as stacked leaf
    tensors ``(N, ...)``, one per SB3 parameter name, in the policies' parameter order."""

    def __init__(self, policies: list) -> None:
        p0 = policies[0]
        ext = p0.mlp_extractor
        if type(p0.features_extractor).__name__ != "FlattenExtractor" or not p0.share_features_extractor:
            raise ValueError("the team learner serves MLP policies (OneHotMlpPolicy or MlpPolicy)")
        act = p0.activation_fn()
        self.activation = BlasTanh() if type(act) is nn.Tanh else act  # numpy's tanh, as the SB3 nets
        self.names = [n for n, _ in p0.named_parameters()]
        self.params = {
            n: th.stack([dict(p.named_parameters())[n].detach() for p in policies])
            .clone()
            .requires_grad_(True)
            for n in self.names
        }
        self.actor = self._net(ext.policy_net, "mlp_extractor.policy_net", "action_net")
        self.critic = self._net(ext.value_net, "mlp_extractor.value_net", "value_net")
        first = ext.policy_net[0]
        self.layout = (first.n_planes, first.plane) if isinstance(first, OneHotLinear) else None
        self.version = 0  # bumped by whoever changes the parameters: the inference tables' key
        self._tables: tuple[int, dict[str, list]] | None = None

    @staticmethod
    def _net(seq: nn.Sequential, prefix: str, head: str) -> _Net:
        dense = [(k, m) for k, m in enumerate(seq) if isinstance(m, nn.Linear)]
        layers = [(f"{prefix}.{k}.weight", f"{prefix}.{k}.bias") for k, _ in dense]
        layers.append((f"{head}.weight", f"{head}.bias"))
        bf16 = [isinstance(m, Bf16Linear) for _, m in dense] + [False]  # the heads stay float32
        return _Net(layers, isinstance(seq[0], OneHotLinear), bf16)

    @property
    def n_agents(self) -> int:
        return int(self.params[self.names[0]].shape[0])

    def tensors(self) -> list[th.Tensor]:
        """The stacked parameters in the policies' parameter order."""
        return [self.params[n] for n in self.names]

    def pull(self, policies: list) -> None:
        """Copy the policies' current parameters into the stacks."""
        self.version += 1
        with th.no_grad():
            for n in self.names:
                for i, p in enumerate(policies):
                    self.params[n][i].copy_(dict(p.named_parameters())[n])

    def push(self, policies: list) -> None:
        """Copy the stacks into the policies' parameters."""
        with th.no_grad():
            for i, p in enumerate(policies):
                own = dict(p.named_parameters())
                for n in self.names:
                    own[n].copy_(self.params[n][i])

    def rows(self, obs: list[np.ndarray] | list[CSR]) -> list[CSR] | th.Tensor:
        """The per-agent input: each agent's CSR (one-hot first layers) or its stacked dense rows."""
        if self.layout is None:
            return th.as_tensor(np.stack(obs), dtype=th.float32)
        return [o if isinstance(o, CSR) else extract_csr(th.from_numpy(o), *self.layout) for o in obs]

    def _inference_tables(self, net: _Net) -> list | None:
        """Each agent's gather tables of ``net``'s first layer, built once per parameter version
        (a rollout reads them at every step; training rebuilds them, its weights move)."""
        if th.is_grad_enabled():
            return None
        if self._tables is None or self._tables[0] != self.version:
            self._tables = (self.version, {})
        cache = self._tables[1]
        wn, bn = net.layers[0]
        if wn not in cache:
            w, b = self.params[wn].detach(), self.params[bn].detach()
            cache[wn] = [gather_tables(w[i], b[i], *self.layout) for i in range(self.n_agents)]
        return cache[wn]

    def _forward(self, net: _Net, x, agents: list[int] | None) -> th.Tensor:
        pick = None if agents is None else th.tensor(agents)
        h = x
        for k, (wn, bn) in enumerate(net.layers):
            w, b = self.params[wn], self.params[bn]
            if k == 0 and net.onehot:
                h = _StackedRows.apply(w, b, x, self._inference_tables(net), agents)
            else:
                if pick is not None:
                    w, b = w[pick], b[pick]
                if net.bf16[k]:  # Bf16Linear's product, batched
                    h = th.bmm(h.to(th.bfloat16), w.transpose(1, 2).to(th.bfloat16)).float() + b.unsqueeze(1)
                else:
                    h = th.baddbmm(b.unsqueeze(1), h, w.transpose(1, 2))
            if k < len(net.layers) - 1:
                h = self.activation(h)
        return h

    def forward(self, x, agents: list[int] | None = None) -> tuple[th.Tensor, th.Tensor]:
        """``(logits (K, M, A), values (K, M))`` of agents ``agents`` (all N when None) for their
        inputs ``x`` (``rows``, one per agent asked)."""
        return self._forward(self.actor, x, agents), self._forward(self.critic, x, agents).squeeze(-1)
