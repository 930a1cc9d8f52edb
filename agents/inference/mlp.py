"""Trained actors for inference: MLP networks rebuilt from the weights-only format, as joint
policies (shared, separate or central) that act in the batched simulator.

The first layer is computed straight from the game state (``first_layer``), the rest in numpy,
which is several times faster than torch for these small layers on the CPU.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from wildfire import BatchedWildfire
from wildfire.layout import N_ACTIONS, wall_action_masks

_ACTIVATIONS = {"tanh": torch.tanh, "relu": torch.relu}


def sample_categorical(
    logits: torch.Tensor | np.ndarray, rng: np.random.Generator, deterministic: bool
) -> np.ndarray:
    """Draw one action per row of ``logits`` by inverse CDF with uniforms from ``rng``
    (reproducible from the numpy seed alone), or take the argmax."""
    z = logits.numpy() if isinstance(logits, torch.Tensor) else logits
    if deterministic:
        return z.argmax(axis=-1).astype(np.int64)
    z = z.astype(np.float64)
    p = np.exp(z - z.max(axis=-1, keepdims=True))
    cdf = p.cumsum(axis=-1)
    u = rng.random((cdf.shape[0], 1)) * cdf[:, -1:]
    return np.minimum((cdf <= u).sum(axis=1), cdf.shape[1] - 1).astype(np.int64)


_NP_ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x, out: np.maximum(x, 0.0, out=out)}


class MLPActor:
    """One actor network, obs -> hidden (activation) -> logits, for inference.

    Three exact ways to get logits: from dense observations (``logits_dense``), from the active
    indices of the one-hot observation (``logits_sparse``, an embedding bag), and straight from
    the simulator's trees and positions (``logits_from_state``: the first layer as an all-healthy
    base plus one weight row per burning or burnt tree and other agent, see
    ``agents.inference.first_layer``; numpy after it, which is several times faster than torch for these
    small layers on CPU).
    """

    def __init__(
        self,
        layers: list[tuple[torch.Tensor, torch.Tensor]],
        activation: str = "tanh",
        extractor: tuple[dict, dict[str, torch.Tensor]] | None = None,
    ) -> None:
        if extractor is not None and extractor[0].get("type") != "torus_cnn":
            raise ValueError(f"extractor type = {extractor[0].get('type')!r} is invalid: 'torus_cnn'")
        self.extractor = extractor
        if activation not in _ACTIVATIONS:
            raise ValueError(f"activation = {activation!r} is invalid: one of {sorted(_ACTIVATIONS)}")
        self.layers = [(w.float().contiguous(), b.float().contiguous()) for w, b in layers]
        self.activation = activation
        self.act_fn = _ACTIVATIONS[activation]
        w0 = self.layers[0][0]
        self._emb = w0[:, :-1].t().contiguous()  # (in - 1, hidden): rows to sum
        self._w_time = w0[:, -1].contiguous()
        self._np_layers = [(w.numpy().T.copy(), b.numpy().copy()) for w, b in self.layers]
        self._tables: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}

    def _tail(self, h: torch.Tensor) -> torch.Tensor:
        h = self.act_fn(h + self.layers[0][1])
        for w, b in self.layers[1:-1]:
            h = self.act_fn(F.linear(h, w, b))
        w, b = self.layers[-1]
        return F.linear(h, w, b)

    @torch.inference_mode()
    def logits_dense(self, x: torch.Tensor) -> torch.Tensor:
        """Logits for dense inputs ``(M, in)`` (through the feature extractor, if any)."""
        if self.extractor is not None:
            from ..networks.torus_cnn import torus_cnn_features

            x = torus_cnn_features(x, *self.extractor)
        return self._tail(F.linear(x, self.layers[0][0]))

    def _no_extractor(self, what: str) -> None:
        if self.extractor is not None:
            raise ValueError(f"{what} needs the plain MLP actor; this one has a feature extractor")

    @torch.inference_mode()
    def logits_sparse(self, idx: torch.Tensor, time: torch.Tensor) -> torch.Tensor:
        """Logits for one-hot inputs given as active indices ``(M, K)`` and the time ``(M,)``."""
        self._no_extractor("logits_sparse")
        h = F.embedding_bag(idx, self._emb, mode="sum") + time[:, None] * self._w_time
        return self._tail(h)

    def logits_from_state(self, sim: BatchedWildfire, agents: np.ndarray) -> np.ndarray:
        """Logits ``(B, len(agents), n_out)`` of the observations of ``agents`` in every game."""
        if self.extractor is not None:
            obs = torch.from_numpy(sim.obs[:, agents].reshape(-1, sim.obs.shape[-1]))
            return self.logits_dense(obs).numpy().reshape(sim.batch_size, agents.size, -1)
        from .first_layer import first_layer_from_state, first_layer_tables

        key = (sim.n, sim.n_agents)
        if key not in self._tables:
            self._tables[key] = first_layer_tables(self._np_layers[0][0].T, sim.n, sim.n_agents)
        h0, d_state, d_agent, w_time = self._tables[key]
        b = sim.batch_size
        h = np.empty((b, agents.size, h0.shape[-1]), dtype=np.float32)
        first_layer_from_state(
            sim.trees,
            sim.pos,
            sim.t,
            sim.config.horizon,
            agents,
            h0,
            d_state,
            d_agent,
            w_time,
            self._np_layers[0][1],
            h,
        )
        h = h.reshape(b * agents.size, -1)
        act = _NP_ACTIVATIONS[self.activation]
        act(h, out=h)
        for w, bias in self._np_layers[1:-1]:
            h = h @ w
            h += bias
            act(h, out=h)
        w, bias = self._np_layers[-1]
        out = h @ w
        out += bias
        return out.reshape(b, agents.size, -1)


class MLPJointPolicy:
    """A trained joint policy (shared, separate or central) loaded from the weights-only format."""

    needs_dense_obs = False  # the first layer is computed from trees and positions (or the global state)

    def __init__(self, meta: dict, actors: list[MLPActor]) -> None:
        self.meta = meta
        self.kind = meta["kind"]
        self.n_agents = int(meta["n_agents"])
        self.actors = actors
        self.name = meta.get("name", self.kind)
        if meta.get("extractor"):
            self.needs_dense_obs = True  # a feature extractor reads the dense observation

    def act(self, sim: BatchedWildfire, rng: np.random.Generator, deterministic: bool = False) -> np.ndarray:
        if sim.n_agents != self.n_agents:
            raise ValueError(f"policy has {self.n_agents} agents, the game {sim.n_agents}")
        b, n = sim.batch_size, sim.n_agents
        if self.kind == "central":
            logits = self.actors[0].logits_dense(torch.from_numpy(sim.global_state())).numpy()
            logits = self._masked(sim, logits.reshape(b, n, N_ACTIONS))
            return sample_categorical(logits.reshape(b * n, N_ACTIONS), rng, deterministic).reshape(b, n)
        if self.kind == "shared":
            logits = self.actors[0].logits_from_state(sim, np.arange(n))
        else:
            logits = np.concatenate(
                [self.actors[i].logits_from_state(sim, np.array([i])) for i in range(n)], axis=1
            )
        logits = self._masked(sim, logits)
        # agent-major order, as before: all games of agent 0, then agent 1, ...
        flat = sample_categorical(logits.transpose(1, 0, 2).reshape(n * b, -1), rng, deterministic)
        return flat.reshape(n, b).T.copy()

    def _masked(self, sim: BatchedWildfire, logits: np.ndarray) -> np.ndarray:
        """``logits (B, N, 5)`` with moves into the wall ring at -inf when the policy was trained
        with that mask (``"action_mask": "walls"``, MaskablePPO); unchanged otherwise."""
        if self.meta.get("action_mask") != "walls":
            return logits
        return np.where(wall_action_masks(sim.pos, sim.n), logits, -np.inf).astype(logits.dtype)
