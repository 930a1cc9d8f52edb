"""A VecEnv that only declares spaces and a slot count: what a separate learner is built on,
since the joint env is stepped by the lockstep loop, never by the learner itself."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv


class PlaceholderVecEnv(VecEnv):
    """Spaces and slot count for one learner; never stepped (the joint env is)."""

    def __init__(self, num_envs: int, observation_space: spaces.Space, action_space: spaces.Space) -> None:
        self.render_mode = None
        super().__init__(num_envs, observation_space, action_space)

    def reset(self):
        return np.zeros((self.num_envs, *self.observation_space.shape), dtype=np.float32)

    def step_async(self, actions) -> None:
        raise RuntimeError("a separate learner's placeholder env is stepped by SeparateTrainer only")

    def step_wait(self):
        raise RuntimeError("a separate learner's placeholder env is stepped by SeparateTrainer only")

    def close(self) -> None:
        pass

    def get_attr(self, attr_name, indices=None):
        return [None for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None) -> None:
        pass

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [None for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]
