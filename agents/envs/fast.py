"""SB3 ``VecEnv``s straight over the batched simulator (the fast paths).

``SharedVecEnv``: one slot per (game, agent), row ``g * N + i`` (SuperSuit's order), each agent's
own reward of the setting. ``CentralVecEnv``: one slot per game, the global state, the joint
action ``MultiDiscrete([5] * N)`` and the social reward. Both auto-reset; on truncation at the
horizon the info carries ``TimeLimit.truncated`` and ``terminal_observation`` so PPO bootstraps.
A finished episode's info carries ``episode`` = ``{"r", "l", "t", "healthy_fraction", "burnt"}``
(VecMonitor's keys plus the game's), so SB3's episode buffer and our callbacks work unwrapped.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from wildfire import BatchedWildfire, GameConfig
from wildfire.layout import N_ACTIONS, wall_action_masks


class _WildfireVecEnvBase(VecEnv):
    """Shared plumbing: the simulator, seeding through ``VecEnv.seed``, attribute access."""

    def __init__(
        self,
        config: GameConfig,
        n_games: int,
        seed: int | None,
        num_envs: int,
        obs_space,
        act_space,
        autoreset=True,
    ):
        self.config = config
        self.n_games = int(n_games)
        self.n_agents = config.n_agents
        self.sim = BatchedWildfire(config, self.n_games, seed=seed, autoreset=autoreset)
        self._returns = np.zeros((self.n_games, self.n_agents), dtype=np.float64)
        self._actions: np.ndarray | None = None
        self._t_start = time.time()
        self.render_mode = None
        super().__init__(num_envs, obs_space, act_space)

    def reset(self):
        seed = self._seeds[0]
        self.sim.reset(seed=seed)
        self._reset_seeds()
        self._returns[:] = 0.0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._observe()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.n_games, self.n_agents)

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        if method_name == "action_masks":
            masks = self.action_masks()
            return [masks[k] for k in self._get_indices(indices)]
        fn = getattr(self, method_name)
        return [fn(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def _episode_stats(self, r, g: int) -> dict[str, float]:
        return {
            "l": int(r.t[g]),
            "t": round(time.time() - self._t_start, 6),
            "healthy_fraction": float(r.healthy[g]) / self.config.n**2,
            "burnt": int(r.burnt[g]),
        }

    @staticmethod
    def _end_info(r, g: int, stats: dict[str, float], terminal_obs: np.ndarray, ret: float) -> dict[str, Any]:
        """The info of a slot whose game ``g`` just finished: the terminal observation, whether
        the horizon cut it (PPO bootstraps then), the game's outcome and the slot's return."""
        return {
            "terminal_observation": terminal_obs.copy(),
            "TimeLimit.truncated": bool(r.truncated[g] and not r.terminated[g]),
            "healthy_fraction": stats["healthy_fraction"],
            "burnt": stats["burnt"],
            "episode": {"r": float(ret), **stats},
        }


class SharedVecEnv(_WildfireVecEnvBase):
    """One slot per (game, agent), for a parameter-shared learner (or per-agent row slices)."""

    def __init__(self, config: GameConfig, n_games: int, seed: int | None = None) -> None:
        obs = spaces.Box(0.0, 1.0, (config.obs_size,), dtype=np.float32)
        super().__init__(config, n_games, seed, n_games * config.n_agents, obs, spaces.Discrete(N_ACTIONS))

    def _observe(self) -> np.ndarray:
        return self.sim.obs.reshape(self.num_envs, -1).copy()

    def action_masks(self) -> np.ndarray:
        """(B * N, 5) bool masks that forbid moves into the wall ring."""
        return wall_action_masks(self.sim.pos, self.sim.n).reshape(self.num_envs, 5)

    def step_wait(self):
        r = self.sim.step(self._actions)
        n = self.n_agents
        self._returns += r.rewards
        obs = self._observe()
        rewards = r.rewards.reshape(-1).astype(np.float32)
        done = r.done
        dones = np.repeat(done, n)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for g in np.flatnonzero(done):
            stats = self._episode_stats(r, g)
            for i in range(n):
                infos[g * n + i] = self._end_info(r, g, stats, r.final_obs[g, i], self._returns[g, i])
            self._returns[g] = 0.0
        return obs, rewards, dones, infos


class CentralVecEnv(_WildfireVecEnvBase):
    """One slot per game: global state in, joint action out, the social reward (the MMDP)."""

    def __init__(self, config: GameConfig, n_games: int, seed: int | None = None) -> None:
        obs = spaces.Box(0.0, 1.0, (config.state_size,), dtype=np.float32)
        act = spaces.MultiDiscrete([5] * config.n_agents)
        super().__init__(config, n_games, seed, n_games, obs, act, autoreset=False)

    def _observe(self) -> np.ndarray:
        return self.sim.global_state()

    def action_masks(self) -> np.ndarray:
        """(B, 5 * N) bool masks (MaskablePPO's MultiDiscrete layout)."""
        return wall_action_masks(self.sim.pos, self.sim.n).reshape(self.num_envs, -1)

    def step_wait(self):
        sim = self.sim
        r = sim.step(self._actions)
        self._returns[:, 0] += r.social_reward
        obs = self._observe()  # before the reset below: the final states of finished games
        done = r.done.copy()
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        finished = np.flatnonzero(done)
        for g in finished:
            infos[g] = self._end_info(r, g, self._episode_stats(r, g), obs[g], self._returns[g, 0])
            self._returns[g] = 0.0
        rewards = r.social_reward.astype(np.float32).copy()
        if finished.size:
            sim.reset(games=finished)
            obs[finished] = sim.global_state()[finished]
        return obs, rewards, done, infos
