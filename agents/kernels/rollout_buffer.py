"""SB3's ``RolloutBuffer`` that extracts the one-hot CSR of its observations once per rollout.

PPO reads every sample ``n_epochs`` times; ``OneHotMlpPolicy`` would otherwise rescan each
minibatch's dense observations (``extract_csr``, about 4 ms per 2048 rows) at every epoch. This
buffer scans the whole rollout once, after SB3 flattens it, and hands each minibatch its rows
of that CSR inside a typed sample: the observations are a ``OneHotBatch`` (``agents.kernels.csr``)
whose ``csr`` field the policy reads. Minibatch tensors are wrapped without the second copy SB3
makes (the fancy indexing already copied).

With ``dense_obs=False`` (what ``agents.learners.algos.buffer_for`` asks for ``OneHotMlpPolicy``,
which reads nothing but the CSR) a minibatch's observations are not copied at all (2048 x 1281
floats, about 2 ms per minibatch): the batch has their shape and dtype but zero strides and
zeros, and ``has_values`` False, so it can never be read as values.

The observations must be the game's (``wildfire.layout``): anything else raises ``ValueError``
at the first minibatch. Leans on SB3 2.9's ``RolloutBuffer._get_samples`` (the tests check the
samples equal SB3's).
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.type_aliases import RolloutBufferSamples

from wildfire.layout import infer_layout

from .csr import CSR, extract_csr, onehot_batch, take_rows

__all__ = ["OneHotRolloutBuffer"]


class OneHotRolloutBuffer(RolloutBuffer):
    """``RolloutBuffer`` whose minibatch observations are ``OneHotBatch``es carrying their rows of
    a once-per-rollout CSR (``dense_obs=False``: and no values, see the module)."""

    def __init__(self, *args, dense_obs: bool = True, **kwargs) -> None:
        self.dense_obs = dense_obs
        super().__init__(*args, **kwargs)
        self._layout = infer_layout(int(np.prod(self.obs_shape)))

    def reset(self) -> None:
        super().reset()
        self._csr: CSR | None = None
        self._csr_of: np.ndarray | None = None  # the flattened observation array the CSR is of

    def _rollout_csr(self) -> CSR:
        obs = self.observations
        if self._csr_of is not obs:
            self._csr = extract_csr(
                torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)), *self._layout
            )
            self._csr_of = obs
        return self._csr

    def _get_samples(self, batch_inds: np.ndarray, env=None) -> RolloutBufferSamples:
        if env is not None or self.device.type != "cpu":
            return super()._get_samples(batch_inds, env)
        csr = self._rollout_csr()
        if self.dense_obs:
            obs = torch.as_tensor(self.observations[batch_inds])
        else:  # shape and dtype without values (see the module)
            obs = torch.zeros((), dtype=torch.float32).expand(len(batch_inds), *self.observations.shape[1:])
        rest = (
            self.actions[batch_inds].astype(np.float32, copy=False),
            self.values[batch_inds].flatten(),
            self.log_probs[batch_inds].flatten(),
            self.advantages[batch_inds].flatten(),
            self.returns[batch_inds].flatten(),
        )
        batch = onehot_batch(obs, take_rows(csr, batch_inds), has_values=self.dense_obs)
        return RolloutBufferSamples(batch, *(torch.as_tensor(a) for a in rest))
