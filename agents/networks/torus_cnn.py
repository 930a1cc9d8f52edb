"""A small convolution over the ego-centric torus: a feature extractor beside the paper's MLP.

The observation (``wildfire.layout``) is C planes of ``(n+1) x (n+1)`` cells seen from the
agent (its cell at the origin, coordinates wrapping), plus ``t / horizon``. A fire front looks
the same wherever it is relative to the agent, so convolutions with circular padding (the
torus has no edge) share what the MLP must learn cell by cell. ``TorusCnnExtractor``:
``conv(k x k, circular, stride) -> ReLU`` per entry of ``channels`` / ``strides``, flatten,
append the time, ``Linear -> ReLU`` to ``features_dim``; the policy and value MLPs (``net_arch``) follow, as SB3
builds them. Named option ``policy: TorusCnnPolicy`` (agents/hyperparams/ppo.yml ``conv``).

``torus_cnn_features`` is the same computation from exported tensors, for the weights-only
policies that evaluation loads (``agents.inference.policy_format``).
"""

from __future__ import annotations

import math

import gymnasium as gym
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.nn import functional as F

from wildfire.layout import infer_layout

__all__ = ["TorusCnnExtractor", "TorusCnnPolicy", "torus_cnn_features"]


class TorusCnnExtractor(BaseFeaturesExtractor):
    """Circular-padded convolutions over the observation's planes, then one dense layer."""

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        channels: tuple[int, ...] | list[int] = (8, 8),
        kernel: int = 3,
        strides: tuple[int, ...] | list[int] | None = None,
        features_dim: int = 256,
        n_planes: int | None = None,
    ) -> None:
        super().__init__(observation_space, features_dim)
        if len(observation_space.shape) != 1:
            raise ValueError(
                f"TorusCnnExtractor takes flat observations, got shape {observation_space.shape}"
            )
        if not channels or not all(isinstance(c, int) and c > 0 for c in channels):
            raise ValueError(f"channels = {channels!r} is invalid: a non-empty list of positive integers")
        if not isinstance(kernel, int) or kernel < 1 or kernel % 2 == 0:
            raise ValueError(f"kernel = {kernel!r} is invalid: an odd integer >= 1")
        strides = [1] * (len(channels) - 1) + [2] if strides is None else list(strides)
        if len(strides) != len(channels) or not all(isinstance(v, int) and v >= 1 for v in strides):
            raise ValueError(f"strides = {strides!r} is invalid: one integer >= 1 per entry of channels")
        self.n_planes, plane = infer_layout(int(observation_space.shape[0]), n_planes)
        self.side = math.isqrt(plane)
        self.channels, self.kernel, self.strides = list(channels), kernel, strides
        layers: list[nn.Module] = []
        c_in, side = self.n_planes, self.side
        for c, st in zip(self.channels, strides, strict=True):
            layers += [
                nn.Conv2d(c_in, c, kernel, stride=st, padding=kernel // 2, padding_mode="circular"),
                nn.ReLU(),
            ]
            c_in, side = c, (side + 2 * (kernel // 2) - kernel) // st + 1
        self.convs = nn.Sequential(*layers)
        self.linear = nn.Linear(c_in * side * side + 1, features_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        grid = obs[:, :-1].reshape(-1, self.n_planes, self.side, self.side)
        h = self.convs(grid).flatten(1)
        return F.relu(self.linear(torch.cat([h, obs[:, -1:]], dim=1)))

    def spec(self) -> dict:
        """What rebuilds it from exported tensors (``policy.json``'s ``extractor``)."""
        return {
            "type": "torus_cnn",
            "n_planes": self.n_planes,
            "side": self.side,
            "channels": self.channels,
            "kernel": self.kernel,
            "strides": self.strides,
            "features_dim": self.features_dim,
        }

    def tensors(self) -> dict[str, torch.Tensor]:
        """``conv{j}.weight/bias`` and ``linear.weight/bias``, detached CPU float32."""
        out = {}
        convs = [m for m in self.convs if isinstance(m, nn.Conv2d)]
        for j, m in enumerate(convs):
            out[f"conv{j}.weight"], out[f"conv{j}.bias"] = m.weight, m.bias
        out["linear.weight"], out["linear.bias"] = self.linear.weight, self.linear.bias
        return {k: v.detach().cpu().float().contiguous() for k, v in out.items()}


def torus_cnn_features(obs: torch.Tensor, spec: dict, tensors: dict[str, torch.Tensor]) -> torch.Tensor:
    """``TorusCnnExtractor.forward`` from a ``spec()`` and its ``tensors()`` (inference)."""
    c, side, k = int(spec["n_planes"]), int(spec["side"]), int(spec["kernel"])
    h = obs[:, :-1].reshape(-1, c, side, side)
    for j, st in enumerate(spec["strides"]):
        h = F.pad(h, (k // 2,) * 4, mode="circular") if k > 1 else h
        h = F.relu(F.conv2d(h, tensors[f"conv{j}.weight"], tensors[f"conv{j}.bias"], stride=int(st)))
    h = torch.cat([h.flatten(1), obs[:, -1:]], dim=1)
    return F.relu(F.linear(h, tensors["linear.weight"], tensors["linear.bias"]))


class TorusCnnPolicy(ActorCriticPolicy):
    """SB3's actor-critic with ``TorusCnnExtractor`` (shared by the policy and value nets) in
    front of the ``net_arch`` MLPs; ``features_extractor_kwargs`` set channels, kernel, size."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("features_extractor_class", TorusCnnExtractor)
        super().__init__(*args, **kwargs)
