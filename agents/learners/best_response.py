"""``BestResponseTrainer``: a PPO best response of one agent to the others' frozen policies.

The learner sees agent i's slots of ``BestResponseVecEnv`` (one per game, its own MG reward) and
counts agent i's steps only. Warm start: ``PPO.load`` of the run's ``agent{i}.zip`` (its network
and optimiser state; ``OneHotMlpPolicy`` with its ``OneHotRolloutBuffer``) with the step count
set to 0 and the hyperparameters of ``hp`` (the run's ``config.json`` ones, with any overrides);
from scratch: a fresh PPO with ``hp``. Either way the
run's learning-rate schedule restarts over the best response's budget (progress 1 -> 0 from its
first to its last step; a saved model's own schedule would sit at its end, where ``lin_``
schedules give 0). Saving, checkpoints and resuming follow ``Trainer``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from wildfire import GameConfig

from ..envs.best_response import BestResponseVecEnv
from ..hyperparams import sb3_kwargs
from ..inference.export import save_joint_policy, with_actor
from ..inference.mlp import MLPJointPolicy
from .algos import buffer_for, policy_for
from .base import Trainer
from .callbacks import WildfireStatsCallback


class BestResponseTrainer(Trainer):
    """One PPO learner for agent ``agent`` against ``frozen`` (the other agents' policies)."""

    sharing = "separate"

    def __init__(
        self,
        config: GameConfig,
        hp: dict[str, Any],
        frozen: MLPJointPolicy,
        agent: int,
        seed: int = 0,
        warm_start: str | Path | None = None,
        device: str = "cpu",
        tensorboard_log: str | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(config, hp, "ppo", seed)
        self.frozen, self.agent = frozen, int(agent)
        self.env = BestResponseVecEnv(config, hp["n_envs"], frozen, agent, seed=seed)
        kw = sb3_kwargs(hp, self.cls, self.env.num_envs)
        if warm_start is None:
            policy = policy_for("ppo", hp["policy"], self.sharing)
            model = self.cls(policy, self.env, seed=seed, device=device, tensorboard_log=tensorboard_log,
                             verbose=verbose, **kw, **buffer_for("ppo", policy))  # fmt: skip
        else:
            # the saved network and optimiser state; the hyperparameters of ``hp`` (the run's, with any
            # overrides), the learning-rate schedule among them
            load_kw = {k: v for k, v in kw.items() if k != "policy_kwargs"}
            model = self.cls.load(warm_start, env=self.env, device=device, seed=seed, tensorboard_log=tensorboard_log,
                                  verbose=verbose, **load_kw)  # fmt: skip
            model.num_timesteps = 0  # the budget counts the best response's own steps
            model._episode_num = 0
        self.models = [model]
        self.stats = WildfireStatsCallback(1, 1)

    @property
    def model(self):
        """The one SB3 model."""
        return self.models[0]

    @property
    def agent_steps(self) -> int:
        """Agent i's steps trained so far (one slot per game)."""
        return int(self.model.num_timesteps)

    def learn(self, total_agent_steps: int, callbacks: list[BaseCallback] = ()) -> None:
        """Train until ``total_agent_steps`` of agent i (the first whole rollout at or past it)."""
        remaining = max(0, total_agent_steps - self.agent_steps)
        if remaining <= 0:
            return
        self.model._last_obs = None  # a loaded model's last observation is not this env's: reset it
        self.model.learn(remaining, callback=CallbackList([self.stats, *callbacks]), reset_num_timesteps=False,
                         tb_log_name=f"best_response{self.agent}")  # fmt: skip

    def model_files(self) -> list[str]:
        return ["best_response.zip"]

    def _load_env(self):
        return self.env

    def joint_policy(self) -> MLPJointPolicy:
        """The deviation: the frozen joint policy with agent i's actor replaced by the learner's."""
        return with_actor(self.frozen, self.agent, self.model.policy)

    def export(self, folder: Path) -> Path:
        """The deviation's ``policy.json`` + ``policy.safetensors`` (a separate joint policy)."""
        return save_joint_policy(folder, self.joint_policy(), self.config)
