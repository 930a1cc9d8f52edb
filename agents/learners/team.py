"""The batched team learner: N independent PPO learners computed as one batched network.

The mathematics are those of ``separate.SeparateTrainer``'s N SB3 ``PPO`` learners: per agent its
own parameters, Adam moments and step count, PPO loss, advantage normalisation, gradient-norm
clip, minibatch order and ``target_kl`` stop. Only the arithmetic is shared: the agents' weights
are stacked on a leading axis, so a rollout step is one forward of all N actors and a minibatch
one forward and one backward of every agent's loss (the losses are summed: the agents' parameters
are disjoint, so each gets the gradient of its own). The one-hot first layers are sums of weight
rows (``agents.kernels.onehot_linear``), the others batched matrix products.

The N SB3 models stay the home of the state: the stacked copy is read from them when learning
starts and written back after every update, so saving, resuming, exporting (the ``separate``
weights-only format), warm starts and best responses see the same models as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch as th
from stable_baselines3.common.utils import explained_variance
from torch import nn
from torch.nn import functional as F

from ..kernels.csr import CSR, extract_csr, take_rows
from ..kernels.onehot_linear import OneHotLinear, gather_tables, rows_backward, rows_forward
from .separate import SeparateTrainer

__all__ = ["StackedActorCritic", "TeamTrainer", "batched_adam_step", "clip_per_agent", "serves"]

ADAM_BETAS = (0.9, 0.999)  # torch's Adam defaults, which SB3's PPO keeps
POLICIES = ("OneHotMlpPolicy", "MlpPolicy")  # the networks it stacks: an MLP on the flat observation


def serves(algo: str, policy: str) -> bool:
    """Whether the team learner computes separate ``algo`` learners of ``policy`` (else lockstep)."""
    return algo == "ppo" and policy in POLICIES


class _StackedRows(th.autograd.Function):
    """``(W (N, H, D), b (N, H), csrs) -> (N, M, H)``: agent i's rows ``csrs[i]`` through its own
    one-hot first layer, with the exact weight and bias gradients of each."""

    @staticmethod
    def forward(ctx, weight, bias, csrs, tables=None):
        out = np.stack(
            [rows_forward(weight[i], bias[i], c, tables[i] if tables else None) for i, c in enumerate(csrs)]
        )
        ctx.csrs = csrs
        return th.from_numpy(out)

    @staticmethod
    def backward(ctx, grad_out):
        g = grad_out.detach().float().contiguous().numpy()
        n, hidden = g.shape[0], g.shape[2]
        c0 = ctx.csrs[0]
        gw = np.empty((n, hidden, c0.n_planes * c0.plane + 1), dtype=np.float32)
        gb = np.empty((n, hidden), dtype=np.float32)
        for i, c in enumerate(ctx.csrs):
            rows_backward(g[i], c, gw[i], gb[i])
        return th.from_numpy(gw), th.from_numpy(gb), None, None


@dataclass
class _Net:
    """One MLP (the actor's or the critic's) as stacked layers: names of the SB3 parameters."""

    layers: list[tuple[str, str]]  # (weight name, bias name), first to last, head included
    onehot: bool  # the first layer takes the one-hot rows


class StackedActorCritic:
    """The N agents' SB3 ``ActorCriticPolicy`` networks (MLP, discrete actions) as stacked leaf
    tensors ``(N, ...)``, one per SB3 parameter name, in the policies' parameter order."""

    def __init__(self, policies: list) -> None:
        p0 = policies[0]
        ext = p0.mlp_extractor
        if type(p0.features_extractor).__name__ != "FlattenExtractor" or not p0.share_features_extractor:
            raise ValueError("the team learner serves MLP policies (OneHotMlpPolicy or MlpPolicy)")
        self.activation = p0.activation_fn()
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
        layers = [
            (f"{prefix}.{k}.weight", f"{prefix}.{k}.bias")
            for k, m in enumerate(seq)
            if isinstance(m, nn.Linear)
        ]
        layers.append((f"{head}.weight", f"{head}.bias"))
        return _Net(layers, isinstance(seq[0], OneHotLinear))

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

    def _forward(self, net: _Net, x) -> th.Tensor:
        h = x
        for k, (wn, bn) in enumerate(net.layers):
            w, b = self.params[wn], self.params[bn]
            if k == 0 and net.onehot:
                h = _StackedRows.apply(w, b, x, self._inference_tables(net))
            else:
                h = th.baddbmm(b.unsqueeze(1), h, w.transpose(1, 2))
            if k < len(net.layers) - 1:
                h = self.activation(h)
        return h

    def forward(self, x) -> tuple[th.Tensor, th.Tensor]:
        """``(logits (N, M, A), values (N, M))`` for the per-agent input ``x`` (``rows``)."""
        return self._forward(self.actor, x), self._forward(self.critic, x).squeeze(-1)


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


class TeamTrainer(SeparateTrainer):
    """``SeparateTrainer`` whose rollout forward and PPO update run batched over the agents."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.algo != "ppo":
            raise ValueError(
                f"algo = {self.algo!r} is invalid for the team learner: 'ppo' (lockstep serves others)"
            )
        self.net = StackedActorCritic([m.policy for m in self.models])
        self.rngs = [np.random.default_rng([self.seed, i]) for i in range(self.n_agents)]
        self._moments: list[tuple[th.Tensor, th.Tensor]] = []
        self._steps: list[list[th.Tensor]] = []

    # --- state exchange with the SB3 models ------------------------------------------------------
    def _pull(self) -> None:
        """Parameters and Adam state from the SB3 models (fresh, loaded or warm-started)."""
        policies = [m.policy for m in self.models]
        self.net.pull(policies)
        self._moments = [(th.zeros_like(p), th.zeros_like(p)) for p in self.net.tensors()]
        self._steps = []
        for i, pol in enumerate(policies):
            opt, own = pol.optimizer, []
            for k, p in enumerate(pol.parameters()):
                st = opt.state.get(p) or {}
                if st:
                    self._moments[k][0][i].copy_(st["exp_avg"])
                    self._moments[k][1][i].copy_(st["exp_avg_sq"])
                own.append(th.tensor(float(st.get("step", 0.0)), dtype=th.float32))
            self._steps.append(own)

    def _push(self) -> None:
        """Parameters and Adam state back into the SB3 models (what saves and exports read)."""
        policies = [m.policy for m in self.models]
        self.net.push(policies)
        for i, pol in enumerate(policies):
            opt = pol.optimizer
            for k, p in enumerate(pol.parameters()):
                if float(self._steps[i][k]) == 0:
                    continue
                m, v = self._moments[k]
                opt.state[p] = {
                    "step": self._steps[i][k].clone(),
                    "exp_avg": m[i].clone(),
                    "exp_avg_sq": v[i].clone(),
                }

    def learn(self, total_agent_steps: int, callbacks=()) -> None:
        self._pull()
        super().learn(total_agent_steps, callbacks)

    # --- the batched rollout step and update -----------------------------------------------------
    def _act(self) -> list[tuple[np.ndarray, th.Tensor, th.Tensor]]:
        with th.no_grad():
            logits, values = self.net.forward(self.net.rows([m._last_obs for m in self.models]))
            dist = th.distributions.Categorical(logits=logits)
            actions = dist.sample()
            log_probs = dist.log_prob(actions)
        acts = actions.numpy()
        return [(acts[i], values[i].reshape(-1, 1), log_probs[i]) for i in range(self.n_agents)]

    def _update(self, orders=None) -> None:
        """One PPO update of every agent on its own rollout buffer (SB3 2.9's ``PPO.train``, batched).

        ``orders(agent, epoch)``, if given, returns that agent's row permutation for the epoch
        (the tests replay SB3's); by default each agent draws its own."""
        models, n = self.models, self.n_agents
        m0 = models[0]
        for m in models:
            m.policy.set_training_mode(True)
            m._update_learning_rate(m.policy.optimizer)
        lr = float(m0.lr_schedule(m0._current_progress_remaining))  # the agents' counts are equal
        clip = float(m0.clip_range(m0._current_progress_remaining))
        clip_vf = (
            None if m0.clip_range_vf is None else float(m0.clip_range_vf(m0._current_progress_remaining))
        )
        data = [_flat_rollout(m.rollout_buffer) for m in models]
        csrs = _rollout_input(self.net, [m.rollout_buffer for m in models])
        n_rows = data[0]["actions"].shape[0]
        batch = m0.batch_size or n_rows
        active = th.ones(n, dtype=th.bool)
        logs = {k: [[] for _ in range(n)] for k in ("pg", "vf", "ent", "kl", "clip")}
        stacked = {k: th.from_numpy(np.stack([d[k] for d in data])) for k in data[0]}
        params = self.net.tensors()
        eps = float(m0.policy.optimizer.defaults["eps"])
        fused = bool(m0.policy.optimizer.defaults.get("fused"))
        last_loss = th.zeros(n)
        for epoch in range(m0.n_epochs):
            started = active.clone()  # SB3 counts an epoch in _n_updates once it starts it
            for i in range(n):
                if started[i]:
                    logs["kl"][i] = []  # SB3 logs the last epoch's approx_kl
            perms = np.stack(
                [orders(i, epoch) if orders else self.rngs[i].permutation(n_rows) for i in range(n)]
            )
            for start in range(0, n_rows, batch):
                if not bool(active.any()):
                    break
                idx = perms[:, start : start + batch]
                take = th.from_numpy(idx)
                x = (
                    [take_rows(c, idx[i]) for i, c in enumerate(csrs)]
                    if self.net.layout is not None
                    else th.stack([csrs[i][take[i]] for i in range(n)])
                )
                mb = {k: th.gather(v, 1, take) for k, v in stacked.items()}
                loss, kl, parts = _ppo_loss(self.net, x, mb, clip, clip_vf, m0)
                was = active.clone()
                if m0.target_kl is not None:
                    active &= kl <= 1.5 * m0.target_kl
                for i in range(n):
                    if was[i]:
                        for k, v in parts.items():
                            logs[k][i].append(float(v[i]))
                        logs["kl"][i].append(float(kl[i]))
                for p in params:
                    p.grad = None
                (loss * active).sum().backward()
                clip_per_agent([p.grad for p in params], float(m0.max_grad_norm))
                batched_adam_step(params, self._moments, self._steps, active, lr, eps, fused)
                self.net.version += 1
                last_loss = th.where(was, loss.detach(), last_loss)
            for i, m in enumerate(models):
                m._n_updates += int(started[i])
            if not bool(active.any()):
                break
        self._push()
        for i, m in enumerate(models):
            _record(m, logs, i, float(last_loss[i]), clip, clip_vf)

    def model_names(self) -> list[str]:
        return [f"agent{i}" for i in range(self.n_agents)]


def _flat(a: np.ndarray) -> np.ndarray:
    """A rollout array ``(n_steps, n_envs, ...)`` flattened as SB3's ``get`` does (row ``env * n_steps + step``)."""
    return np.ascontiguousarray(a.swapaxes(0, 1).reshape(a.shape[0] * a.shape[1], *a.shape[2:]))


def _flat_rollout(buf) -> dict[str, np.ndarray]:
    """A rollout buffer's scalars per row, flattened as SB3's ``get`` does."""
    return {
        "actions": _flat(buf.actions).reshape(-1).astype(np.int64),
        "values": _flat(buf.values).reshape(-1).astype(np.float32),
        "log_probs": _flat(buf.log_probs).reshape(-1).astype(np.float32),
        "advantages": _flat(buf.advantages).reshape(-1).astype(np.float32),
        "returns": _flat(buf.returns).reshape(-1).astype(np.float32),
    }


def _rollout_input(net: StackedActorCritic, bufs: list):
    """Every agent's rollout observations in SB3's flattened row order, as the network reads them:
    the one-hot CSR scanned from the buffer in place (its rows then reordered), or dense rows."""
    if net.layout is None:
        return net.rows([_flat(b.observations).astype(np.float32, copy=False) for b in bufs])
    steps, envs = bufs[0].observations.shape[:2]
    order = (np.arange(steps)[None, :] * envs + np.arange(envs)[:, None]).reshape(-1)
    out = []
    for b in bufs:
        obs = np.ascontiguousarray(b.observations, dtype=np.float32).reshape(steps * envs, -1)
        out.append(take_rows(extract_csr(th.from_numpy(obs), *net.layout), order))
    return out


def _ppo_loss(net: StackedActorCritic, x, mb: dict, clip: float, clip_vf: float | None, m0):
    """Per agent ``(loss (N,), approx_kl (N,), parts)``: SB3's PPO loss on each agent's minibatch."""
    logits, values = net.forward(x)
    logp_all = F.log_softmax(logits, dim=-1)
    log_prob = logp_all.gather(2, mb["actions"].unsqueeze(-1)).squeeze(-1)
    entropy = -(logp_all.exp() * logp_all).sum(-1)
    adv = mb["advantages"]
    if m0.normalize_advantage and adv.shape[1] > 1:
        adv = (adv - adv.mean(1, keepdim=True)) / (adv.std(1, keepdim=True) + 1e-8)
    ratio = th.exp(log_prob - mb["log_probs"])
    pg = -th.min(adv * ratio, adv * th.clamp(ratio, 1 - clip, 1 + clip)).mean(1)
    if clip_vf is None:
        pred = values
    else:
        pred = mb["values"] + th.clamp(values - mb["values"], -clip_vf, clip_vf)
    vf = ((mb["returns"] - pred) ** 2).mean(1)
    ent = -entropy.mean(1)
    loss = pg + m0.ent_coef * ent + m0.vf_coef * vf
    with th.no_grad():
        log_ratio = log_prob - mb["log_probs"]
        kl = ((th.exp(log_ratio) - 1) - log_ratio).mean(1)
        clipped = ((ratio - 1).abs() > clip).float().mean(1)
    return loss, kl, {"pg": pg.detach(), "vf": vf.detach(), "ent": ent.detach(), "clip": clipped}


def _record(m, logs: dict, i: int, loss: float, clip: float, clip_vf: float | None) -> None:
    """SB3's ``train/*`` records for agent i's model."""
    buf = m.rollout_buffer
    m.logger.record("train/entropy_loss", float(np.mean(logs["ent"][i])))
    m.logger.record("train/policy_gradient_loss", float(np.mean(logs["pg"][i])))
    m.logger.record("train/value_loss", float(np.mean(logs["vf"][i])))
    m.logger.record("train/approx_kl", float(np.mean(logs["kl"][i])))
    m.logger.record("train/clip_fraction", float(np.mean(logs["clip"][i])))
    m.logger.record("train/loss", loss)
    m.logger.record(
        "train/explained_variance", explained_variance(buf.values.flatten(), buf.returns.flatten())
    )
    m.logger.record("train/n_updates", m._n_updates, exclude="tensorboard")
    m.logger.record("train/clip_range", clip)
    if clip_vf is not None:
        m.logger.record("train/clip_range_vf", clip_vf)
