"""Warm start by behaviour cloning: before PPO, fit each learner's policy to a scripted expert's
actions (cross-entropy) and its value net to the discounted returns of the recorded play.

Hyperparameter ``warm_start`` (``agents/hyperparams/ppo.yml``; its fields and checks in
``agents.hyperparams.warm_start``). Round 0 records the expert's own play; each later
round (DAgger) lets the clone play, sampled, and labels its states with the expert's actions, so
the clone learns to recover from its own mistakes. Valid for the MMDP side (V* is at least any
policy's value: starting near the expert only moves where the search begins); on the MG side it
can bias which equilibrium is found. Hand-written because ``imitation`` pins SB3 ~2.2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from wildfire import BatchedWildfire, GameConfig


@dataclass
class Demonstrations:
    """Recorded states with the expert's actions and the discounted return-to-go of the play.
    ``obs`` is the learner's input per slot (bits as uint8, the time feature apart)."""

    bits: np.ndarray  # (S, K, D - 1) uint8
    time: np.ndarray  # (S, K) float32
    actions: np.ndarray  # (S, K) int64 per agent slot, or (S, 1, N): one slot's joint action
    returns: np.ndarray  # (S, K) float32

    def __len__(self) -> int:
        return len(self.actions)

    @staticmethod
    def concat(parts: list[Demonstrations]) -> Demonstrations:
        return Demonstrations(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in ("bits", "time", "actions", "returns"))
        )


def record(
    config: GameConfig, expert, player, games: int, gamma: float, seed: int, central: bool = False
) -> Demonstrations:
    """``games`` games from d0 played by ``player`` (sampled actions), labelled with ``expert``'s
    actions. Per agent slot: its observation and its reward of the setting; ``central``: one slot
    per game, the global state, the joint action and the social reward."""
    sim = BatchedWildfire(config, games, seed=seed, autoreset=False, dense_obs=True)
    sim.reset()
    rng = np.random.default_rng(seed + 1)
    bits, times, acts, rews, live = [], [], [], [], []
    for _ in range(config.horizon):
        if not sim.live.any():
            break
        obs = sim.global_state()[:, None, :] if central else sim.obs
        label = expert.act(sim, rng, deterministic=True)
        move = label if player is expert else player.act(sim, rng)
        bits.append(obs[..., :-1].astype(np.uint8))
        times.append(obs[..., -1].astype(np.float32))
        acts.append(label)
        live.append(sim.live.copy())
        r = sim.step(move)
        rews.append((r.social_reward[:, None] if central else r.rewards).copy())  # sim buffers
    rew = np.stack(rews)  # (T, B, K)
    ret = np.zeros_like(rew, dtype=np.float32)
    acc = np.zeros(rew.shape[1:], dtype=np.float32)
    for t in range(len(rew) - 1, -1, -1):
        acc = rew[t] + gamma * acc
        ret[t] = acc
    keep = np.stack(live).reshape(-1)  # (T * B,): the steps of games still running
    a = np.stack(acts).reshape(len(keep), -1)  # (T * B, N): per agent slot, or the joint action
    return Demonstrations(
        np.stack(bits).reshape(len(keep), *bits[0].shape[1:])[keep],
        np.stack(times).reshape(len(keep), -1)[keep],
        (a[:, None, :] if central else a)[keep],
        ret.reshape(len(keep), -1)[keep],
    )


def clone(policy, demos: Demonstrations, slots: list[int], spec: dict, vf_coef: float, seed: int) -> dict:
    """Fit ``policy`` (an SB3 actor-critic) to the demonstrations' actions and returns of ``slots``
    with its own optimizer class, fresh, for ``spec['epochs']`` passes; returns the last epoch's
    accuracy (most likely action = expert's), cross-entropy and value loss."""
    bits = demos.bits[:, slots].reshape(-1, demos.bits.shape[-1])
    time = demos.time[:, slots].reshape(-1, 1)
    acts = demos.actions[:, slots].reshape(len(bits), -1).squeeze(-1)
    rets = demos.returns[:, slots].reshape(-1)
    opt = torch.optim.Adam(policy.parameters(), lr=spec["learning_rate"], eps=1e-5)
    gen = np.random.default_rng(seed)
    policy.set_training_mode(True)
    stats: dict[str, float] = {}
    for epoch in range(spec["epochs"]):
        last = epoch == spec["epochs"] - 1
        order = gen.permutation(len(bits))
        ce_sum = v_sum = hit = 0.0
        for lo in range(0, len(order), spec["batch_size"]):
            idx = order[lo : lo + spec["batch_size"]]
            obs = torch.from_numpy(np.concatenate([bits[idx].astype(np.float32), time[idx]], axis=1))
            a = torch.from_numpy(acts[idx])
            values, log_prob, _ = policy.evaluate_actions(obs, a)
            ce = -log_prob.mean()
            v_loss = torch.nn.functional.mse_loss(values.flatten(), torch.from_numpy(rets[idx]))
            loss = ce + vf_coef * v_loss
            opt.zero_grad()
            loss.backward()
            opt.step()
            if last:  # the accuracy of the last epoch only: it costs a forward pass
                with torch.no_grad():
                    dist = policy.get_distribution(obs)
                    mode = dist.mode().reshape(a.shape)
                    hit += float((mode == a).reshape(len(idx), -1).all(dim=1).sum())
            ce_sum += float(ce.detach()) * len(idx)
            v_sum += float(v_loss.detach()) * len(idx)
        stats = {
            "accuracy": hit / len(order),
            "cross_entropy": ce_sum / len(order),
            "value_loss": v_sum / len(order),
        }
    policy.set_training_mode(False)
    return stats


def warm_start(trainer, spec: dict, gamma: float, vf_coef: float, seed: int) -> list[dict]:
    """Clone ``spec['expert']`` into every learner of ``trainer`` (shared: all agents' slots into
    the one network; separate: agent i's into learner i; central: the joint action), with DAgger
    rounds; returns one line of statistics per round (samples, accuracy, losses, the clone's
    healthy fraction over 64 games)."""
    from ..inference.baselines import make_baseline
    from .callbacks import evaluate_healthy

    cfg, n = trainer.config, trainer.config.n_agents
    expert = make_baseline(spec["expert"], cfg)
    central = trainer.sharing == "central"
    groups = (
        [list(range(n))] if trainer.sharing == "shared" else [[0]] if central else [[i] for i in range(n)]
    )
    parts: list[Demonstrations] = []
    lines = []
    for k in range(spec["rounds"]):
        player = expert if k == 0 else trainer.joint_policy()
        parts.append(record(cfg, expert, player, spec["games"], gamma, seed * 7919 + k, central))
        demos = Demonstrations.concat(parts)
        fits = [
            clone(m.policy, demos, g, spec, vf_coef, seed + k)
            for m, g in zip(trainer.models, groups, strict=True)
        ]
        line = {
            "round": k,
            "samples": len(demos),
            **{f: float(np.mean([s[f] for s in fits])) for f in fits[0]},
        }
        line["healthy_fraction_64"] = evaluate_healthy(trainer.joint_policy(), cfg, 64, seed=4242 + k)[
            "healthy_fraction"
        ]
        lines.append(line)
    return lines


def warm_start_run(trainer, hp: dict, folder, seed: int) -> list[dict]:
    """``warm_start`` with the run's ``gamma`` and ``vf_coef`` (SB3's 0.5 if unset); its statistics and minutes are
    written to ``<folder>/warm_start.json`` (``run_folder.WARM_START``)."""
    import time
    from pathlib import Path

    from wildfire.files import atomic_write_json

    from ..run_folder import WARM_START

    t = time.time()
    lines = warm_start(trainer, hp["warm_start"], float(hp["gamma"]), float(hp.get("vf_coef", 0.5)), seed)
    atomic_write_json(
        Path(folder) / WARM_START, {"rounds": lines, "minutes": round((time.time() - t) / 60, 3)}
    )
    return lines
