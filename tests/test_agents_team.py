"""The batched team learner does N independent SB3 PPO updates, batched.

Tolerance: after one update (2 epochs x 2 minibatches = 4 Adam steps per agent) every parameter
of every agent is within ``ATOL + RTOL |p|`` of what its own SB3 learner reaches from the same
weights, rollout and minibatch order. The two paths sum the same float32 products in another
order (numpy BLAS against torch's batched products), a relative error of a few float32 ulps
(1.2e-7) per product, i.e. about 1e-6 of a gradient; Adam's step is ``lr m / (sqrt(v) + eps)``,
so a gradient error of relative size r moves a step by at most ``lr r`` while |g| >> eps (1e-5);
below eps the step is ``lr g / eps``, still at most ``lr``. Four steps of lr 3e-4 differing by
1e-3 of a step at most (r ~ 1e-6 ... 1e-3 where gradients nearly cancel): ATOL = 4 * 3e-4 * 1e-3
~ 1.2e-6, rounded up to 2e-6; RTOL 1e-5 covers the float32 rounding of the weights themselves.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from stable_baselines3.common.logger import configure

from agents.hyperparams import resolve
from agents.kernels.bf16_layers import bf16_supported
from agents.learners import make_trainer
from agents.learners.per_agent_steps import batched_adam_step, clip_per_agent
from agents.learners.separate import SeparateTrainer
from agents.learners.team import TeamTrainer
from wildfire import load_scenario

ATOL, RTOL = 2e-6, 1e-5
HP = ["n_envs:4", "n_steps:16", "batch_size:32", "n_epochs:2", "learning_rate:3.0e-4", "max_grad_norm:0.5"]


def _collected(scenario: str, extra: list[str]) -> TeamTrainer:
    cfg = load_scenario(scenario, setting="mg")
    tr = TeamTrainer(cfg, resolve(scenario, "mg", None, HP + extra), seed=3)
    for i, m in enumerate(tr.models):
        m._setup_learn(10_000, None, False, f"agent{i}", False)
        m.set_logger(configure(None, []))
    tr._pull()
    tr._obs = tr.env.reset()
    n = tr.n_agents
    for i, m in enumerate(tr.models):
        m._last_obs = tr._obs[i::n].copy()
        m._last_episode_starts = np.ones(tr.n_games, dtype=bool)
    from stable_baselines3.common.callbacks import CallbackList

    cb = CallbackList([])
    cb.init_callback(tr.models[0])
    assert tr._collect(cb)
    return tr


def _snapshot(tr) -> list[tuple[dict, dict, dict]]:
    out = []
    for m in tr.models:
        buf = m.rollout_buffer
        arrays = {
            k: getattr(buf, k).copy()
            for k in (
                "observations",
                "actions",
                "rewards",
                "returns",
                "episode_starts",
                "values",
                "log_probs",
                "advantages",
            )
        }
        out.append(
            (copy.deepcopy(m.policy.state_dict()), copy.deepcopy(m.policy.optimizer.state_dict()), arrays)
        )
    return out


def _restore(tr, snap) -> None:
    for m, (sd, osd, arrays) in zip(tr.models, snap, strict=True):
        m.policy.load_state_dict(sd)
        m.policy.optimizer.load_state_dict(osd)
        for k, v in arrays.items():
            setattr(m.rollout_buffer, k, v.copy())
        m.rollout_buffer.generator_ready = False


@pytest.mark.parametrize(
    ("scenario", "extra"),
    [
        ("scenario1", []),
        ("scenario1", ["target_kl:0.0001"]),
        ("agents4", ["ent_coef:0.05", "clip_range:0.1"]),
        # the agents' hidden products in bfloat16 (float32 where the CPU has none): the same
        # roundings of the same inputs, so the float32 tolerance still holds
        ("scenario1", ["policy_kwargs.hidden_dtype:bfloat16"]),
    ],
)
def test_one_update_equals_each_agents_own_sb3_update(scenario, extra, monkeypatch):
    """From the same weights, rollout and minibatch orders, every agent's parameters, Adam moments
    and update count after one batched update equal its own SB3 ``PPO.train`` (module docstring)."""
    tr = _collected(scenario, extra)
    if "policy_kwargs.hidden_dtype:bfloat16" in extra:  # the hidden layer, as the SB3 networks have it
        assert tr.net.actor.bf16 == tr.net.critic.bf16 == [False, bf16_supported(), False]
    n, rows = tr.n_agents, tr.n_games * tr.models[0].n_steps
    rng = np.random.default_rng(7)
    perms = [[rng.permutation(rows) for _ in range(2)] for _ in range(n)]
    snap = _snapshot(tr)
    tr._update(orders=lambda i, e: perms[i][e])
    team = [{k: v.detach().clone() for k, v in m.policy.state_dict().items()} for m in tr.models]
    team_opt = [copy.deepcopy(m.policy.optimizer.state_dict()) for m in tr.models]
    team_updates = [m._n_updates for m in tr.models]
    _restore(tr, snap)
    for m in tr.models:
        m._n_updates = 0
    for i, m in enumerate(tr.models):
        queue = list(perms[i])
        monkeypatch.setattr(np.random, "permutation", lambda size, q=queue: q.pop(0))
        m.train()
    for i, m in enumerate(tr.models):
        assert m._n_updates == team_updates[i], (i, m._n_updates, team_updates[i])
        for k, v in m.policy.state_dict().items():
            torch.testing.assert_close(team[i][k], v, atol=ATOL, rtol=RTOL, msg=f"agent {i} {k}")
        own = m.policy.optimizer.state_dict()["state"]
        for idx, st in own.items():
            got = team_opt[i]["state"][idx]
            assert float(got["step"]) == float(st["step"])
            torch.testing.assert_close(got["exp_avg"], st["exp_avg"], atol=1e-6, rtol=1e-4)
    if extra == ["target_kl:0.0001"]:  # this bound stops the two agents in different epochs
        assert len(set(team_updates)) == 2, team_updates


def test_adam_and_clip_act_per_agent():
    """An inactive agent's row of parameters and moments stays as it was; a clipped agent's
    gradient has norm max_norm, an unclipped one keeps its own."""
    p = torch.zeros(2, 3, requires_grad=True)
    p.grad = torch.tensor([[3.0, 4.0, 0.0], [0.1, 0.0, 0.0]])
    norms = clip_per_agent([p.grad], 1.0)
    torch.testing.assert_close(norms, torch.tensor([5.0, 0.1]))
    torch.testing.assert_close(p.grad[0].norm(), torch.tensor(1.0), atol=1e-5, rtol=0)
    torch.testing.assert_close(p.grad[1], torch.tensor([0.1, 0.0, 0.0]))
    moments = [(torch.zeros(2, 3), torch.zeros(2, 3))]
    steps = [[torch.tensor(0.0)], [torch.tensor(0.0)]]
    batched_adam_step([p], moments, steps, torch.tensor([True, False]), 0.1, 1e-5)
    assert [float(s[0]) for s in steps] == [1.0, 0.0]
    assert torch.equal(p[1].detach(), torch.zeros(3)) and torch.equal(moments[0][0][1], torch.zeros(3))
    ref = torch.zeros(3, requires_grad=True)
    ref.grad = p.grad[0].clone()
    opt = torch.optim.Adam([ref], lr=0.1, eps=1e-5)
    opt.step()
    torch.testing.assert_close(p[0].detach(), ref.detach())


def test_make_trainer_picks_the_team_learner_for_ppo_only():
    """Separate PPO learners are batched; TRPO keeps the lockstep learner."""
    cfg = load_scenario("scenario1", setting="mg")
    hp = resolve("scenario1", "mg", None, ["n_envs:2", "n_steps:16", "batch_size:16"])
    assert type(make_trainer(cfg, hp, "separate", "ppo")) is TeamTrainer
    assert type(make_trainer(cfg, hp, "separate", "trpo")) is SeparateTrainer
    with pytest.raises(
        ValueError, match="algo 'trpo' with policy 'OneHotMlpPolicy' is invalid for the team learner"
    ):
        TeamTrainer(cfg, hp, algo="trpo")
