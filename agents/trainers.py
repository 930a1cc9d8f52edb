"""Trainers: one SB3 learner over a fast VecEnv (shared, central), with save/load and export.

Every trainer counts ``agent_steps`` (games x agents x steps) and offers ``learn``, ``save``,
``load``, ``export`` and ``joint_policy``; ``agents.separate.SeparateTrainer`` is the same for
one learner per agent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from wildfire import GameConfig

from .algos import algo_class, buffer_for, policy_for
from .callbacks import WildfireStatsCallback
from .export import export_policy, joint_policy
from .hyperparams import sb3_kwargs
from .vec_env import CentralVecEnv, SharedVecEnv


def atomic_save(model, path: Path) -> None:
    """``model.save`` to a temporary file, then rename."""
    tmp = path.with_name(path.stem + ".part.zip")
    model.save(tmp)
    tmp.replace(path)


class SingleTrainer:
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
        self.config, self.hp, self.sharing, self.algo, self.seed = config, hp, sharing, algo, seed
        n = config.n_agents
        if vec_env not in ("fast", "supersuit") or (vec_env == "supersuit" and sharing != "shared"):
            raise ValueError(
                f"vec_env = {vec_env!r} is invalid: 'fast', or 'supersuit' with sharing 'shared'"
            )
        if vec_env == "supersuit":
            from .supersuit_env import make_supersuit_vec_env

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
        self.cls = algo_class(algo)
        kw = sb3_kwargs(hp, self.cls, self.env.num_envs)
        self.model = self.cls(
            policy_for(algo, hp["policy"]), self.env, seed=seed, device=device,
            tensorboard_log=tensorboard_log, verbose=verbose, **kw, **buffer_for(algo, hp["policy"]),
        )  # fmt: skip
        self.stats = WildfireStatsCallback(n, self.slots_per_game)

    @property
    def models(self) -> list:
        return [self.model]

    @property
    def agent_steps(self) -> int:
        """Agent-steps trained so far."""
        return int(self.model.num_timesteps) * self.steps_per_model_step

    def learn(
        self, total_agent_steps: int, callbacks: list[BaseCallback] = (), progress: bool = False
    ) -> None:
        """Train until ``total_agent_steps`` (continuing the step count)."""
        remaining = max(0, total_agent_steps - self.agent_steps) // self.steps_per_model_step
        if remaining <= 0:
            return
        self.model.learn(
            remaining, callback=CallbackList([self.stats, *callbacks]), reset_num_timesteps=False,
            tb_log_name=self.sharing, progress_bar=progress,
        )  # fmt: skip

    def model_files(self) -> list[str]:
        return ["model.zip"]

    def save(self, folder: Path) -> None:
        """The SB3 model zip (weights, optimiser state, step count)."""
        folder.mkdir(parents=True, exist_ok=True)
        atomic_save(self.model, folder / "model.zip")

    def load(self, folder: Path, device: str = "cpu") -> None:
        """Replace the model by the one saved in ``folder`` (resume)."""
        tb = self.model.tensorboard_log
        self.model = self.cls.load(folder / "model.zip", env=self.env, device=device)
        self.model.tensorboard_log = tb

    def export(self, folder: Path) -> Path | None:
        """The weights-only policy (None for recurrent policies, which the format cannot hold)."""
        if self.algo == "recurrent_ppo":
            return None
        return export_policy(folder, self.sharing, [self.model.policy], self.config, self._meta())

    def _meta(self) -> dict:
        mask = {"action_mask": "walls"} if self.algo == "maskable_ppo" else {}  # as in training
        return {"algo": self.algo, **mask}

    def joint_policy(self):
        return (
            None
            if self.algo == "recurrent_ppo"
            else joint_policy(self.sharing, [self.model.policy], self.config, self._meta())
        )
