"""``SingleTrainer``: one SB3 learner over one VecEnv of the game.

``shared`` (the MMDP reduction): one parameter-shared network over (game, agent) slots, through
the fast VecEnv or, with ``vec_env="supersuit"``, SuperSuit over the PettingZoo env.
``central``: one joint-action learner over games (global state in, ``MultiDiscrete`` out).
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from wildfire import GameConfig

from ..envs.fast import CentralVecEnv, SharedVecEnv
from ..hyperparams import sb3_kwargs
from .algos import VEC_ENVS, buffer_for, policy_for
from .base import Trainer
from .callbacks import WildfireStatsCallback


class SingleTrainer(Trainer):
    """One SB3 learner: parameter-shared over (game, agent) slots, or central over games."""

    def __init__(
        self,
        config: GameConfig,
        hp: dict[str, Any],
        sharing: str = "shared",
        algo: str = "ppo",
        seed: int = 0,
        device: str = "cpu",
        tensorboard_log: str | None = None,
        verbose: int = 0,
        vec_env: str = "fast",
    ) -> None:
        super().__init__(config, hp, algo, seed)
        self.sharing, self.vec_env = sharing, vec_env
        n = config.n_agents
        if vec_env not in VEC_ENVS or (vec_env == "supersuit" and sharing != "shared"):
            raise ValueError(
                f"vec_env = {vec_env!r} is invalid: 'fast', or 'supersuit' with sharing 'shared'"
            )
        if vec_env == "supersuit":
            from ..envs.supersuit import make_supersuit_vec_env

            self.env = make_supersuit_vec_env(config, hp["n_envs"], seed=seed)
            self.steps_per_model_step, self.slots_per_game = 1, n
        elif sharing == "shared":
            self.env = SharedVecEnv(config, hp["n_envs"], seed=seed)
            self.steps_per_model_step, self.slots_per_game = 1, n
        elif sharing == "central":
            self.env = CentralVecEnv(config, hp["n_envs"], seed=seed)
            self.steps_per_model_step, self.slots_per_game = n, 1
        else:
            raise ValueError(f"sharing = {sharing!r} is invalid here: 'shared' or 'central'")
        kw = sb3_kwargs(hp, self.cls, self.env.num_envs)
        policy = policy_for(algo, hp["policy"], sharing)
        self.models = [
            self.cls(
                policy,
                self.env,
                seed=seed,
                device=device,
                tensorboard_log=tensorboard_log,
                verbose=verbose,
                **kw,
                **buffer_for(algo, policy),
            )
        ]
        self.stats = WildfireStatsCallback(n, self.slots_per_game)

    @property
    def model(self):
        """The one SB3 model."""
        return self.models[0]

    @property
    def agent_steps(self) -> int:
        """Agent-steps trained so far."""
        return int(self.model.num_timesteps) * self.steps_per_model_step

    def learn(self, total_agent_steps: int, callbacks: list[BaseCallback] = ()) -> None:
        """Train until ``total_agent_steps`` (continuing the step count)."""
        remaining = max(0, total_agent_steps - self.agent_steps) // self.steps_per_model_step
        if remaining <= 0:
            return
        self.model.learn(
            remaining,
            callback=CallbackList([self.stats, *callbacks]),
            reset_num_timesteps=False,
            tb_log_name=self.sharing,
        )

    def model_names(self) -> list[str]:
        return ["model"]
