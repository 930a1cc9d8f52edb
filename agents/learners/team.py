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

import numpy as np
import torch as th
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from ..kernels.csr import extract_csr, take_rows
from ..networks.stacked_mlp import StackedActorCritic
from .per_agent_steps import batched_adam_step, clip_per_agent
from .separate import SeparateTrainer

__all__ = ["TeamTrainer", "serves"]

POLICIES = ("OneHotMlpPolicy", "MlpPolicy")  # the networks it stacks: an MLP on the flat observation


def serves(algo: str, policy: str) -> bool:
    """Whether the team learner computes separate ``algo`` learners of ``policy`` (else lockstep)."""
    return algo == "ppo" and policy in POLICIES


class TeamTrainer(SeparateTrainer):
    """``SeparateTrainer`` whose rollout forward and PPO update run batched over the agents, in
    the agents' own networks' precision (``hidden_dtype`` bfloat16 where this CPU has it)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not serves(self.algo, self.hp["policy"]):
            raise ValueError(
                f"algo {self.algo!r} with policy {self.hp['policy']!r} is invalid for the team learner: "
                f"algo 'ppo' and a policy of {list(POLICIES)} (the lockstep learner serves the others)"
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
                live = [i for i in range(n) if active[i]]  # the agents whose epochs go on
                if not live:
                    break
                idx = perms[live, start : start + batch]
                take = th.from_numpy(idx)
                x = (
                    [take_rows(csrs[i], idx[k]) for k, i in enumerate(live)]
                    if self.net.layout is not None
                    else th.stack([csrs[i][take[k]] for k, i in enumerate(live)])
                )
                mb = {key: th.gather(v[live], 1, take) for key, v in stacked.items()}
                asked = None if len(live) == n else live
                loss, kl, parts = _ppo_loss(self.net, x, mb, clip, clip_vf, m0, asked)
                keep = th.ones(len(live), dtype=th.bool) if m0.target_kl is None else kl <= 1.5 * m0.target_kl
                for k, i in enumerate(live):  # SB3 logs the minibatch that stops it too
                    for key, v in parts.items():
                        logs[key][i].append(float(v[k]))
                    logs["kl"][i].append(float(kl[k]))
                    last_loss[i] = float(loss[k].detach())
                    active[i] = bool(keep[k])
                if not bool(keep.any()):
                    break
                for p in params:
                    p.grad = None
                (loss * keep).sum().backward()
                clip_per_agent([p.grad for p in params], float(m0.max_grad_norm))
                batched_adam_step(params, self._moments, self._steps, active, lr, eps, fused)
                self.net.version += 1
            for i, m in enumerate(models):
                m._n_updates += int(started[i])
            if not bool(active.any()):
                break
        self._push()
        for i, m in enumerate(models):
            _record(m, logs, i, float(last_loss[i]), clip, clip_vf)


def _flat_rollout(buf) -> dict[str, np.ndarray]:
    """A rollout buffer's scalars per row, flattened as SB3's ``get`` does."""
    return {
        "actions": RolloutBuffer.swap_and_flatten(buf.actions).reshape(-1).astype(np.int64),
        "values": RolloutBuffer.swap_and_flatten(buf.values).reshape(-1).astype(np.float32),
        "log_probs": RolloutBuffer.swap_and_flatten(buf.log_probs).reshape(-1).astype(np.float32),
        "advantages": RolloutBuffer.swap_and_flatten(buf.advantages).reshape(-1).astype(np.float32),
        "returns": RolloutBuffer.swap_and_flatten(buf.returns).reshape(-1).astype(np.float32),
    }


def _rollout_input(net: StackedActorCritic, bufs: list):
    """Every agent's rollout observations in SB3's flattened row order, as the network reads them:
    the one-hot CSR scanned from the buffer in place (its rows then reordered), or dense rows."""
    if net.layout is None:
        return net.rows(
            [RolloutBuffer.swap_and_flatten(b.observations).astype(np.float32, copy=False) for b in bufs]
        )
    steps, envs = bufs[0].observations.shape[:2]
    order = (np.arange(steps)[None, :] * envs + np.arange(envs)[:, None]).reshape(-1)
    out = []
    for b in bufs:
        obs = np.ascontiguousarray(b.observations, dtype=np.float32).reshape(steps * envs, -1)
        out.append(take_rows(extract_csr(th.from_numpy(obs), *net.layout), order))
    return out


def _ppo_loss(
    net: StackedActorCritic, x, mb: dict, clip: float, clip_vf: float | None, m0, agents: list[int] | None
):
    """Per agent asked ``(loss (K,), approx_kl (K,), parts)``: SB3's PPO loss on its minibatch."""
    logits, values = net.forward(x, agents)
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
