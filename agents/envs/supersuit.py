"""The standard shared path: SuperSuit over the PettingZoo env, with the fixes of docs/stack.md.

``pettingzoo_env_to_vec_env_v1`` then ``concat_vec_envs_v1(..., base_class="stable_baselines3")``
(row ``c * N + j`` is copy c, agent j, as in the fast path), then ``VecMonitor``. Fixes:
(3) each copy's RNG is drawn afresh at its first unseeded reset, so pickled copies differ;
(7) truncation sets ``TimeLimit.truncated`` in every agent's info (SuperSuit adds the
``terminal_observation``), so PPO bootstraps; (1, 2) the SB3 wrapper has ``seed`` and answers
attribute queries from itself. Only ``num_cpus=0`` is offered: problems 4 to 6 of docs/stack.md concern worker
processes, which bought no speed here (the update dominates).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecMonitor

from wildfire import GameConfig, WildfireParallelEnv


class TimeLimitWildfireEnv(WildfireParallelEnv):
    """The PettingZoo env with ``TimeLimit.truncated`` on truncation and per-copy fresh RNGs."""

    _seeded = False

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is None and not self._seeded:
            self.sim.seed(np.random.SeedSequence().entropy)
        self._seeded = True
        return super().reset(seed=seed, options=options)

    def step(self, actions):
        obs, rewards, terms, truncs, infos = super().step(actions)
        for a in infos:
            if truncs[a] and not terms[a]:
                infos[a]["TimeLimit.truncated"] = True
        return obs, rewards, terms, truncs, infos


def _sb3_wrapper_class():
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class SeededSB3VecEnvWrapper(SB3VecEnvWrapper):
        """SuperSuit's SB3 wrapper plus ``seed`` and attribute access (docs/stack.md, problems 1 and 2)."""

        _pending_seed: int | None = None

        def seed(self, seed: int | None = None):
            self._pending_seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def reset(self, seed=None, options=None):
            seed = self._pending_seed if seed is None else seed
            self._pending_seed = None
            observations, self.reset_infos = self.venv.reset(seed=seed)
            return observations

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name) for _ in self._get_indices(indices)]

        def has_attr(self, attr_name) -> bool:
            return hasattr(self, attr_name)

        def set_attr(self, attr_name, value, indices=None) -> None:
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise AttributeError(
                f"the SuperSuit path does not offer {method_name!r}: use the fast path (--vec-env fast)"
            )

    return SeededSB3VecEnvWrapper


def make_supersuit_vec_env(config: GameConfig, n_games: int, seed: int | None = None) -> VecMonitor:
    """``n_games`` copies x N agents as one SB3 VecEnv with episode statistics."""
    import supersuit as ss

    venv = ss.pettingzoo_env_to_vec_env_v1(TimeLimitWildfireEnv(config))
    venv = ss.concat_vec_envs_v1(venv, n_games, num_cpus=0, base_class="gymnasium")
    venv = _sb3_wrapper_class()(venv)
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv, info_keywords=("healthy_fraction", "burnt"))
