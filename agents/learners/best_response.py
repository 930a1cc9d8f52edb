"""``BestResponseTrainer``: a PPO best response of one agent to the others' frozen policies.

The learner sees agent i's slots of ``BestResponseVecEnv`` (one per game, its own MG reward) and
counts agent i's steps only. Warm start: a PPO of ``hp`` given the network of a saved model (the run's ``agent{i}``, or an
MMDP team's shared ``model``; ``model_state``: nothing unpickled) with a fresh optimiser, its step
count left at 0; from scratch: a fresh PPO with ``hp``. Either way the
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
from .model_state import load_model_state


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
        policy = policy_for("ppo", hp["policy"], self.sharing)
        model = self.cls(
            policy,
            self.env,
            seed=seed,
            device=device,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            **kw,
            **buffer_for("ppo", policy),
        )
        if warm_start is not None:
            # the saved network into a model of ``hp`` with a fresh optimiser: the saved Adam moments
            # belong to another training's gradients and would scale the first steps far past the
            # rate; its step counts stay 0, since the budget counts the best response's own
            load_model_state(model, Path(warm_start), counters=False, optimisers=False)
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
        self.model.learn(
            remaining,
            callback=CallbackList([self.stats, *callbacks]),
            reset_num_timesteps=False,
            tb_log_name=f"best_response{self.agent}",
        )

    def model_names(self) -> list[str]:
        return ["best_response"]

    def joint_policy(self) -> MLPJointPolicy:
        """The deviation: the frozen joint policy with agent i's actor replaced by the learner's."""
        return with_actor(self.frozen, self.agent, self.model.policy)

    def export(self, folder: Path) -> Path:
        """The deviation's ``policy.json`` + ``policy.safetensors`` (a separate joint policy)."""
        return save_joint_policy(folder, self.joint_policy(), self.config)
