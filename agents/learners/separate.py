"""Separate learners (the paper's MG, independent PPO): one SB3 learner per agent, in lockstep.

Each agent i has a normal SB3 ``PPO`` (or ``TRPO``) built on a placeholder VecEnv of B slots
with the right spaces; one joint ``SharedVecEnv`` of B games is stepped with everyone's actions
and agent i's rows ``i::N`` fill agent i's own ``RolloutBuffer`` (its values, log-probabilities,
rewards, truncation bootstrap), then every learner's ``train()`` runs. This mirrors SB3 2.9's
``OnPolicyAlgorithm.collect_rollouts`` / ``learn`` and calls private methods (``_setup_learn``,
``_update_info_buffer``, ``_update_current_progress_remaining``), hence the version pin.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.utils import obs_as_tensor

from wildfire import GameConfig

from ..envs.fast import SharedVecEnv
from ..envs.placeholder import PlaceholderVecEnv
from ..hyperparams import sb3_kwargs
from .algos import buffer_for, policy_for
from .base import Trainer
from .callbacks import WildfireStatsCallback

SUPPORTED_SB3 = "2.9."


def check_sb3_version(version: str = stable_baselines3.__version__) -> None:
    """The lockstep loop leans on SB3 internals: refuse versions it was not checked against."""
    if not version.startswith(SUPPORTED_SB3):
        raise RuntimeError(
            f"stable-baselines3 {version} is not supported by agents.learners.separate: it relies on SB3 "
            f"{SUPPORTED_SB3}x internals (_setup_learn, _update_info_buffer); pin stable-baselines3==2.9.*"
        )


class SeparateTrainer(Trainer):
    """N learners, each with its own network, optimiser, rollout buffer and rewards."""

    sharing = "separate"

    def __init__(
        self,
        config: GameConfig,
        hp: dict[str, Any],
        algo: str = "ppo",
        seed: int = 0,
        device: str = "cpu",
        tensorboard_log: str | None = None,
        verbose: int = 0,
    ) -> None:
        check_sb3_version()
        super().__init__(config, hp, algo, seed)
        self.n_agents = n = config.n_agents
        self.n_games = b = hp["n_envs"]
        self.env = SharedVecEnv(config, b, seed=seed)
        kw = sb3_kwargs(hp, self.cls, b)
        policy = policy_for(algo, hp["policy"], self.sharing)
        self.placeholder = PlaceholderVecEnv(b, self.env.observation_space, self.env.action_space)
        self.models = [
            self.cls(
                policy,
                self.placeholder,
                seed=seed * 1000 + i,
                device=device,
                tensorboard_log=tensorboard_log,
                verbose=verbose,
                **kw,
                **buffer_for(algo, policy),
            )
            for i in range(n)
        ]
        self.stats = WildfireStatsCallback(n, n)
        self._obs: np.ndarray | None = None

    @property
    def agent_steps(self) -> int:
        return int(sum(m.num_timesteps for m in self.models))

    def learn(self, total_agent_steps: int, callbacks: list[BaseCallback] = ()) -> None:
        """Train all learners in lockstep until ``total_agent_steps`` (all agents together)."""
        n, b = self.n_agents, self.n_games
        per_learner = max(0, total_agent_steps // n - self.models[0].num_timesteps)
        if per_learner <= 0:
            return
        cbs = []
        totals = []
        for i, m in enumerate(self.models):
            cb_in = CallbackList([self.stats, *callbacks]) if i == 0 else None
            total, cb = m._setup_learn(per_learner, cb_in, False, f"agent{i}", False)
            totals.append(total)
            cbs.append(cb)
        if self._obs is None:
            self._obs = self.env.reset()
            for m in self.models:
                m._last_episode_starts = np.ones(b, dtype=bool)
        for i, m in enumerate(self.models):
            m._last_obs = self._obs[i::n].copy()
        callback = cbs[0]
        callback.on_training_start({"total_timesteps": totals[0], **locals()}, globals())
        iteration = 0
        while self.models[0].num_timesteps < totals[0]:
            if not self._collect(callback):
                break
            iteration += 1
            for m, total in zip(self.models, totals, strict=True):
                m._update_current_progress_remaining(m.num_timesteps, total)
                m.dump_logs(iteration)
            self._update()
        callback.on_training_end()

    def _update(self) -> None:
        """Every learner's PPO (or TRPO) update on its own rollout buffer, one after another."""
        for m in self.models:
            m.train()

    def _act(self) -> list[tuple[np.ndarray, th.Tensor, th.Tensor]]:
        """Per agent: ``(actions, values, log_probs)`` of its policy at its last observations."""
        outs = []
        with th.no_grad():
            for m in self.models:
                actions, values, log_probs = m.policy(obs_as_tensor(m._last_obs, m.device))
                outs.append((actions.cpu().numpy(), values, log_probs))
        return outs

    def _collect(self, callback: BaseCallback) -> bool:
        """One rollout of ``n_steps`` into every learner's buffer (SB3's collect_rollouts, per agent)."""
        n, b, models = self.n_agents, self.n_games, self.models
        n_steps = models[0].n_steps
        for m in models:
            m.policy.set_training_mode(False)
            m.rollout_buffer.reset()
        callback.on_rollout_start()
        joint = np.zeros((b, n), dtype=np.int64)
        for _ in range(n_steps):
            outs = self._act()
            for i, (actions, _, _) in enumerate(outs):
                joint[:, i] = actions
            new_obs, rewards, dones, infos = self.env.step(joint.reshape(-1))
            for m in models:
                m.num_timesteps += b
            callback.update_locals({"infos": infos, "dones": dones, "rewards": rewards, "new_obs": new_obs})
            if not callback.on_step():
                return False
            for i, m in enumerate(models):
                infos_i, dones_i = infos[i::n], dones[i::n]
                r_i = rewards[i::n].astype(np.float32).copy()
                m._update_info_buffer(infos_i, dones_i)
                trunc = [g for g in range(b) if dones_i[g] and infos_i[g].get("TimeLimit.truncated", False)]
                if trunc:
                    term = np.stack([infos_i[g]["terminal_observation"] for g in trunc])
                    with th.no_grad():
                        v = m.policy.predict_values(obs_as_tensor(term, m.device)).cpu().numpy().ravel()
                    r_i[trunc] += m.gamma * v
                actions, values, log_probs = outs[i]
                m.rollout_buffer.add(
                    m._last_obs, actions.reshape(-1, 1), r_i, m._last_episode_starts, values, log_probs
                )
                m._last_obs = new_obs[i::n].copy()
                m._last_episode_starts = dones_i.copy()
            self._obs = new_obs
        for m in models:
            with th.no_grad():
                values = m.policy.predict_values(obs_as_tensor(m._last_obs, m.device))
            m.rollout_buffer.compute_returns_and_advantage(last_values=values, dones=m._last_episode_starts)
        callback.update_locals({"infos": [], "dones": dones})
        callback.on_rollout_end()
        return True

    def model_names(self) -> list[str]:
        return [f"agent{i}" for i in range(self.n_agents)]
