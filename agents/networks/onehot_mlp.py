"""``OneHotMlpPolicy``: the paper's MLP actor-critic (Table 2) for the game's one-hot observations.

SB3's ``ActorCriticPolicy`` with the same network, parameters, initialisation and maths as
``MlpPolicy``; only how it is computed differs (``agents/kernels``): the first policy and value
layers are sums of weight rows from the observation's CSR (``OneHotLinear``), extracted once per
forward and shared by both nets, or taken from the ``OneHotBatch`` the rollout buffer hands out;
the hidden layers and tanh run in numpy (``BlasLinear``) or, as an option, in bfloat16.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from torch import nn

from ..hyperparams import HIDDEN_DTYPES
from ..kernels.bf16_layers import bf16_layers
from ..kernels.blas_layers import blas_layers
from ..kernels.csr import CSR, OneHotBatch
from ..kernels.onehot_linear import OneHotLinear, onehot_first_layer

__all__ = ["OneHotMlpExtractor", "OneHotMlpPolicy"]


def _first(seq: nn.Sequential) -> OneHotLinear:
    return seq[0]


def _rest(seq: nn.Sequential, h: torch.Tensor) -> torch.Tensor:
    for m in list(seq)[1:]:
        h = m(h)
    return h


class OneHotMlpExtractor(MlpExtractor):
    """SB3's ``MlpExtractor`` whose first policy and value layers are ``OneHotLinear`` and whose
    other dense layers and tanh run in numpy or bfloat16. A ``OneHotBatch`` is read through the
    CSR it carries (and must carry one); any other input is scanned for its CSR, and raises
    ``ValueError`` if it is not a batch of the game's observations."""

    def __init__(
        self,
        feature_dim,
        net_arch,
        activation_fn,
        device="auto",
        n_planes: int | None = None,
        hidden_dtype: str = "float32",
    ) -> None:
        super().__init__(feature_dim, net_arch=net_arch, activation_fn=activation_fn, device=device)
        if not len(self.policy_net) or not len(self.value_net):
            raise ValueError("OneHotMlpPolicy needs at least one hidden layer in both nets (net_arch)")
        for seq in (self.policy_net, self.value_net):
            onehot_first_layer(seq, n_planes)
            blas_layers(seq)
            if hidden_dtype == "bfloat16":
                bf16_layers(seq)

    def _csr(self, features: torch.Tensor, layer: OneHotLinear) -> CSR:
        """The batch's CSR: the one a ``OneHotBatch`` carries, else extracted now."""
        if not isinstance(features, OneHotBatch):
            return layer.extract(features)
        csr = features.csr
        if csr is None or (csr.n_planes, csr.plane, csr.t.shape[0]) != (
            layer.n_planes,
            layer.plane,
            features.shape[0],
        ):
            raise RuntimeError(
                "a OneHotBatch reached OneHotMlpExtractor without a CSR that fits it: the rollout "
                "buffer's samples were replaced on the way to the policy"
            )
        return csr

    def _dense_ok(self, features: torch.Tensor) -> bool:
        """Whether the dense path may read ``features``: never a placeholder without values."""
        if isinstance(features, OneHotBatch) and not features.has_values:
            raise RuntimeError(
                "a OneHotBatch without values (OneHotRolloutBuffer(dense_obs=False)) cannot be read "
                "densely (another device or dtype?): build the buffer with dense_obs=True"
            )
        return True

    def _fast(self, features: torch.Tensor) -> bool:
        return _first(self.policy_net).fast_path(features) or not self._dense_ok(features)

    @staticmethod
    def _plain(features: torch.Tensor) -> torch.Tensor:
        return features.as_subclass(torch.Tensor) if isinstance(features, OneHotBatch) else features

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if not self._fast(features):
            return super().forward(features)
        pi, vf = _first(self.policy_net), _first(self.value_net)
        csr, x = self._csr(features, pi), self._plain(features)
        return _rest(self.policy_net, pi.forward_csr(x, csr)), _rest(self.value_net, vf.forward_csr(x, csr))

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        if not self._fast(features):
            return super().forward_actor(features)
        pi = _first(self.policy_net)
        return _rest(self.policy_net, pi.forward_csr(self._plain(features), self._csr(features, pi)))

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        if not self._fast(features):
            return super().forward_critic(features)
        vf = _first(self.value_net)
        return _rest(self.value_net, vf.forward_csr(self._plain(features), self._csr(features, vf)))


class OneHotMlpPolicy(ActorCriticPolicy):
    """SB3's MLP actor-critic with the first policy and value layers computed as sums of weight
    rows (exact). Extra keywords: ``onehot_planes`` (C; read off the input size if omitted) and
    ``hidden_dtype`` (``float32``, the default and exact, or ``bfloat16``: the hidden layers'
    products in bfloat16, ``agents.kernels.bf16_layers``). It serves ego-centric observations
    only (shared and separate learners); the central learner's global state uses ``MlpPolicy``."""

    def __init__(
        self, *args, onehot_planes: int | None = None, hidden_dtype: str = "float32", **kwargs
    ) -> None:
        if hidden_dtype not in HIDDEN_DTYPES:
            raise ValueError(
                f"policy_kwargs.hidden_dtype = {hidden_dtype!r}: expected one of {HIDDEN_DTYPES}"
            )
        self.onehot_planes = onehot_planes
        self.hidden_dtype = hidden_dtype
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = OneHotMlpExtractor(
            self.features_dim,
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            device=self.device,
            n_planes=self.onehot_planes,
            hidden_dtype=self.hidden_dtype,
        )

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.update(onehot_planes=self.onehot_planes, hidden_dtype=self.hidden_dtype)
        return data
