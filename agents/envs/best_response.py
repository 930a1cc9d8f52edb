"""``BestResponseVecEnv``: the game as one agent's single-agent problem, the others frozen.

One slot per game: slot g is agent ``agent`` of game g, with its own observation row and its own
reward of the game's setting (eq. 23 in ``mg``); every other agent acts by a frozen joint policy
(``MLPJointPolicy``, kind ``separate`` or ``shared``), its actions drawn from its logits
(``logits_from_state``) with the env's own seeded generator. Auto-reset, episode infos,
``TimeLimit.truncated`` and ``terminal_observation`` as ``agents.envs.fast.SharedVecEnv``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from wildfire import GameConfig
from wildfire.layout import N_ACTIONS, wall_action_masks

from ..inference.mlp import MLPJointPolicy, sample_categorical
from .fast import _WildfireVecEnvBase


class BestResponseVecEnv(_WildfireVecEnvBase):
    """Agent ``agent`` learns; the others follow ``frozen`` (one slot per game)."""

    def __init__(
        self, config: GameConfig, n_games: int, frozen: MLPJointPolicy, agent: int, seed: int | None = None
    ) -> None:
        n = config.n_agents
        if not 0 <= int(agent) < n:
            raise ValueError(f"agent = {agent!r} is invalid: an index in 0..{n - 1}")
        if frozen.kind not in ("separate", "shared") or frozen.n_agents != n:
            raise ValueError(
                f"frozen policy ({frozen.kind}, {frozen.n_agents} agents) is invalid: a separate or shared "
                f"policy of the game's {n} agents"
            )
        obs = spaces.Box(0.0, 1.0, (config.obs_size,), dtype=np.float32)
        super().__init__(config, n_games, seed, int(n_games), obs, spaces.Discrete(N_ACTIONS))
        self.frozen, self.agent = frozen, int(agent)
        self.others = np.array([j for j in range(n) if j != self.agent], dtype=np.int64)
        self._rng = self._others_rng(seed)
        self._learner_actions = np.zeros(self.n_games, dtype=np.int64)

    @staticmethod
    def _others_rng(seed: int | None) -> np.random.Generator:
        """The frozen agents' action stream: its own stream of ``seed`` (apart from the game's)."""
        return np.random.default_rng(None if seed is None else [int(seed), 1])

    def reset(self):
        if self._seeds[0] is not None:
            self._rng = self._others_rng(self._seeds[0])
        return super().reset()

    def _observe(self) -> np.ndarray:
        return self.sim.obs[:, self.agent].copy()

    def action_masks(self) -> np.ndarray:
        """(B, 5) bool masks of the learning agent that forbid moves into the wall ring."""
        return wall_action_masks(self.sim.pos, self.sim.n)[:, self.agent]

    def others_actions(self) -> np.ndarray:
        """(B, N - 1) actions of the frozen agents in the current state, sampled from their logits
        (moves into the wall ring masked when the frozen policy was trained with that mask)."""
        pol, sim = self.frozen, self.sim
        logits = np.concatenate(
            [
                pol.actors[j if pol.kind == "separate" else 0].logits_from_state(sim, np.array([j]))
                for j in self.others
            ],
            axis=1,
        )
        if pol.meta.get("action_mask") == "walls":
            logits = np.where(wall_action_masks(sim.pos, sim.n)[:, self.others], logits, -np.inf)
        flat = sample_categorical(logits.transpose(1, 0, 2).reshape(-1, N_ACTIONS), self._rng, False)
        return flat.reshape(self.others.size, self.n_games).T

    def step_async(self, actions: np.ndarray) -> None:
        self._learner_actions = np.asarray(actions).reshape(self.n_games).astype(np.int64)

    def step_wait(self):
        joint = np.empty((self.n_games, self.n_agents), dtype=np.int64)
        joint[:, self.others] = self.others_actions()
        joint[:, self.agent] = self._learner_actions
        r = self.sim.step(joint)
        i = self.agent
        self._returns += r.rewards
        obs = self._observe()
        rewards = r.rewards[:, i].astype(np.float32)
        dones = r.done.copy()
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for g in np.flatnonzero(dones):
            infos[g] = self._end_info(r, g, self._episode_stats(r, g), r.final_obs[g, i], self._returns[g, i])
            self._returns[g] = 0.0
        return obs, rewards, dones, infos
