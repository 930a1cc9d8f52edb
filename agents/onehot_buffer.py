"""SB3's ``RolloutBuffer`` that extracts the one-hot CSR of its observations once per rollout.

PPO reads every sample ``n_epochs`` times; ``OneHotMlpPolicy`` would otherwise rescan each
minibatch's dense observations (``agents.onehot_linear.extract_csr``, about 4 ms per 2048 rows
here) at every epoch. This buffer scans the whole rollout once, after SB3 flattens it, and
hands each minibatch its rows of that CSR as the attribute ``onehot_csr`` of the observation
tensor (SB3 passes that tensor object unchanged to the policy for Box observations). Minibatch
tensors are wrapped without the second copy SB3 makes (the fancy indexing already copied).

With ``dense_obs=False`` (what ``agents.algos.buffer_for`` asks for ``OneHotMlpPolicy``, which
reads nothing but the CSR) a minibatch's observations are not copied at all (2048 x 1281
floats, about 2 ms per minibatch here): the tensor handed out has their shape and dtype but
zero strides and no values, carries the CSR, and is marked ``onehot_only``, which
``OneHotMlpExtractor`` checks so that it can never be read as values.

Observations that are not the game's one-hot layout (e.g. the central learner's global state)
get no CSR and are always copied: the policy then does what it does without this buffer. Leans
on SB3 2.9's ``RolloutBuffer._get_samples`` (tests/test_agents_blas.py checks the samples equal
SB3's).
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.type_aliases import RolloutBufferSamples

from .onehot_linear import CSR, extract_csr, infer_layout

__all__ = ["OneHotRolloutBuffer", "take_rows"]


@njit(cache=True, nogil=True)
def _take_kernel(indptr, idx, rows, out_ptr, out_idx):  # pragma: no cover - compiled
    k = 0
    for j in range(rows.shape[0]):
        out_ptr[j] = k
        r = rows[j]
        for q in range(indptr[r], indptr[r + 1]):
            out_idx[k] = idx[q]
            k += 1
    out_ptr[rows.shape[0]] = k


def take_rows(csr: CSR, rows: np.ndarray) -> CSR:
    """The CSR of rows ``rows`` (in that order) of ``csr``."""
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    nnz = int((csr.indptr[rows + 1] - csr.indptr[rows]).sum())
    out_ptr = np.empty(rows.shape[0] + 1, dtype=np.int64)
    out_idx = np.empty(nnz + 1, dtype=np.int32)
    _take_kernel(csr.indptr, csr.idx, rows, out_ptr, out_idx)
    return CSR(out_ptr, out_idx, csr.t[rows], csr.n_planes, csr.plane)


class OneHotRolloutBuffer(RolloutBuffer):
    """``RolloutBuffer`` whose minibatch observations carry their rows of a once-per-rollout CSR
    (``dense_obs=False``: and nothing else, see the module)."""

    def __init__(self, *args, dense_obs: bool = True, **kwargs) -> None:
        self.dense_obs = dense_obs
        super().__init__(*args, **kwargs)

    def reset(self) -> None:
        super().reset()
        self._csr: CSR | None = None
        self._csr_of: np.ndarray | None = None  # the flattened observation array the CSR is of
        self._layout: tuple[int, int] | None | bool = getattr(self, "_layout", False)

    def _rollout_csr(self) -> CSR | None:
        obs = self.observations
        if self._csr_of is obs:
            return self._csr
        self._csr_of, self._csr = obs, None
        if self._layout is False:  # first rollout: is this observation one-hot at all?
            try:
                self._layout = infer_layout(int(np.prod(self.obs_shape)))
            except ValueError:
                self._layout = None
        if self._layout is not None and obs.ndim == 2 and obs.dtype == np.float32:
            try:
                self._csr = extract_csr(torch.from_numpy(obs), *self._layout)
            except ValueError:
                self._layout = None  # not the game's observation: never try again
        return self._csr

    def _get_samples(self, batch_inds: np.ndarray, env=None) -> RolloutBufferSamples:
        if env is not None or self.device.type != "cpu":
            return super()._get_samples(batch_inds, env)
        csr = self._rollout_csr()
        if csr is not None and not self.dense_obs:  # shape and dtype without values (see the module)
            obs = torch.zeros((), dtype=torch.float32).expand(len(batch_inds), *self.observations.shape[1:])
            obs.onehot_only = True
        else:
            obs = torch.as_tensor(self.observations[batch_inds])
        rest = (
            self.actions[batch_inds].astype(np.float32, copy=False),
            self.values[batch_inds].flatten(),
            self.log_probs[batch_inds].flatten(),
            self.advantages[batch_inds].flatten(),
            self.returns[batch_inds].flatten(),
        )
        if csr is not None:
            obs.onehot_csr = take_rows(csr, batch_inds)
        return RolloutBufferSamples(obs, *(torch.as_tensor(a) for a in rest))
