"""SB3 actors -> the weights-only policy format of ``agents.inference.policy_format`` (and in-memory joint policies)."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from wildfire import GameConfig

from .mlp import MLPActor, MLPJointPolicy
from .policy_format import save_policy

_ACT_NAMES = {nn.Tanh: "tanh", nn.ReLU: "relu"}


def actor_layers(policy) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The actor of an SB3 ``ActorCriticPolicy``: ``mlp_extractor.policy_net`` Linears, then ``action_net``."""
    layers = [
        (m.weight.detach().clone(), m.bias.detach().clone())
        for m in policy.mlp_extractor.policy_net
        if isinstance(m, nn.Linear)
    ]
    layers.append((policy.action_net.weight.detach().clone(), policy.action_net.bias.detach().clone()))
    return layers


def activation_name(policy) -> str:
    """``tanh`` or ``relu`` for the policy's activation class."""
    cls = policy.activation_fn
    if cls not in _ACT_NAMES:
        raise ValueError(f"activation {cls.__name__} has no weights-only equivalent: Tanh or ReLU")
    return _ACT_NAMES[cls]


def actor_extractor(policy) -> tuple[dict, dict[str, torch.Tensor]] | None:
    """``(spec, tensors)`` of the actor's feature extractor, or None for a plain flatten (MLP)."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    from ..networks.torus_cnn import TorusCnnExtractor

    ext = policy.pi_features_extractor
    if isinstance(ext, TorusCnnExtractor):
        return ext.spec(), ext.tensors()
    if isinstance(ext, FlattenExtractor):
        return None
    raise ValueError(f"feature extractor {type(ext).__name__} has no weights-only equivalent")


def _extractors(kind: str, policies: list) -> dict[str, tuple] | None:
    ex = [actor_extractor(p) for p in policies]
    if all(e is None for e in ex):
        return None
    names = [f"agent{i}" for i in range(len(policies))] if kind == "separate" else [kind]
    return dict(zip(names, ex, strict=True))


def _nets(kind: str, policies: list) -> dict[str, list]:
    if kind == "separate":
        return {f"agent{i}": actor_layers(p) for i, p in enumerate(policies)}
    return {kind: actor_layers(policies[0])}


def export_policy(
    folder: str | Path, kind: str, policies: list, config: GameConfig, extra: dict | None = None
) -> Path:
    """Write ``policy.json`` + ``policy.safetensors`` for the SB3 policies of a run."""
    p0 = policies[0]
    arch = [m.out_features for m in p0.mlp_extractor.policy_net if isinstance(m, nn.Linear)]
    in_size = config.state_size if kind == "central" else config.obs_size
    return save_policy(
        folder,
        kind,
        _nets(kind, policies),
        config.n_agents,
        in_size,
        arch,
        activation_name(p0),
        extra,
        _extractors(kind, policies),
    )


def joint_policy(kind: str, policies: list, config: GameConfig, extra: dict | None = None) -> MLPJointPolicy:
    """The same joint policy that ``load_policy`` would rebuild from an export, in memory."""
    act = activation_name(policies[0])
    nets = _nets(kind, policies)
    ext = _extractors(kind, policies) or {}
    meta = {"kind": kind, "n_agents": config.n_agents, "nets": list(nets), "activation": act, **(extra or {})}
    if ext:
        meta["extractor"] = next(iter(ext.values()))[0]
    return MLPJointPolicy(meta, [MLPActor(layers, act, ext.get(name)) for name, layers in nets.items()])


def with_actor(joint: MLPJointPolicy, agent: int, policy) -> MLPJointPolicy:
    """``joint`` (kind ``separate``) with agent ``agent``'s actor replaced by SB3 ``policy``'s actor
    (a unilateral deviation); the other actors are shared, not copied."""
    if joint.kind != "separate":
        raise ValueError(
            f"joint policy kind = {joint.kind!r} is invalid here: 'separate' (one net per agent)"
        )
    if activation_name(policy) != joint.meta["activation"]:
        raise ValueError(
            f"activation {activation_name(policy)!r} differs from the joint policy's {joint.meta['activation']!r}"
        )
    actors = list(joint.actors)
    actors[agent] = MLPActor(actor_layers(policy), activation_name(policy), actor_extractor(policy))
    return MLPJointPolicy(dict(joint.meta), actors)


_FORMAT_KEYS = (
    "format",
    "kind",
    "n_agents",
    "obs_size",
    "input",
    "net_arch",
    "activation",
    "n_actions",
    "nets",
    "extractor",
)


def save_joint_policy(folder: str | Path, joint: MLPJointPolicy, config: GameConfig) -> Path:
    """Write an in-memory joint policy (e.g. ``with_actor``'s) in the weights-only format."""
    nets = {name: a.layers for name, a in zip(joint.meta["nets"], joint.actors, strict=True)}
    ext = {name: a.extractor for name, a in zip(joint.meta["nets"], joint.actors, strict=True)}
    arch = [int(w.shape[0]) for w, _ in joint.actors[0].layers[:-1]]
    in_size = config.state_size if joint.kind == "central" else config.obs_size
    extra = {k: v for k, v in joint.meta.items() if k not in _FORMAT_KEYS}
    return save_policy(
        folder,
        joint.kind,
        nets,
        config.n_agents,
        in_size,
        arch,
        joint.meta["activation"],
        extra,
        ext if any(e is not None for e in ext.values()) else None,
    )
