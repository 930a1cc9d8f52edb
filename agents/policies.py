"""Joint policies that act in the batched simulator: baselines, and trained actors loaded from
weights-only files (safetensors + JSON, never unpickled).

A joint policy maps the simulator's current state to actions ``(B, N)``; anything with
``act(sim, rng, deterministic=False)`` plugs in wherever a trained policy does (evaluation,
GIFs, reports).

Weights-only format (``policy.json`` + ``policy.safetensors`` in a run folder):
``policy.json`` holds ``{"format": "wildfire-spoa/policy-v1", "kind": "shared" | "separate" |
"central", "n_agents", "obs_size", "input": "obs" | "state", "net_arch", "activation",
"n_actions", "nets"}``; the tensors are ``{net}.{k}.weight/bias`` for hidden layer k (PyTorch
``Linear`` layout, ``(out, in)``) and ``{net}.action.weight/bias``. ``shared`` uses one net for
every agent, ``separate`` net i for agent i, ``central`` one net over the global state whose
``N * n_actions`` logits are the agents' action logits in index order. An optional
``"action_mask": "walls"`` (MaskablePPO runs) forbids moves into the wall ring at every step, as in
training. An optional ``"extractor"`` entry (e.g. ``{"type": "torus_cnn", ...}``, ``agents.torus_cnn``) puts a feature
extractor with tensors ``{net}.extractor.{name}`` in front of each net; such policies read the
dense observation.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import torch
from torch.nn import functional as F

from wildfire import BatchedWildfire

POLICY_FORMAT = "wildfire-spoa/policy-v1"
N_ACTIONS = 5
_ACTIVATIONS = {"tanh": torch.tanh, "relu": torch.relu}


@runtime_checkable
class JointPolicy(Protocol):
    """Anything that picks every agent's action in every game of a simulator. A policy that does
    not read ``sim.obs`` says so with ``needs_dense_obs = False`` (evaluation then skips writing it)."""

    def act(self, sim: BatchedWildfire, rng: np.random.Generator, deterministic: bool = False) -> np.ndarray:
        """Actions ``(B, N)`` in 0..4 for the simulator's current state."""
        ...


class StillPolicy:
    """Every agent stays put (action 0)."""

    name = "still"
    needs_dense_obs = False  # reads nothing of the simulator

    def act(self, sim: BatchedWildfire, rng: np.random.Generator, deterministic: bool = False) -> np.ndarray:
        return np.zeros((sim.batch_size, sim.n_agents), dtype=np.int64)


class RandomPolicy:
    """Uniform random actions."""

    name = "random"
    needs_dense_obs = False

    def act(self, sim: BatchedWildfire, rng: np.random.Generator, deterministic: bool = False) -> np.ndarray:
        return rng.integers(0, N_ACTIONS, size=(sim.batch_size, sim.n_agents), dtype=np.int64)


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
    ``agents.first_layer``; numpy after it, which is several times faster than torch for these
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
            from .torus_cnn import torus_cnn_features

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
            sim.trees, sim.pos, sim.t, sim.config.horizon, agents,
            h0, d_state, d_agent, w_time, self._np_layers[0][1], h,
        )  # fmt: skip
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
        from .vec_env import wall_action_masks

        return np.where(wall_action_masks(sim), logits, -np.inf).astype(logits.dtype)


def save_policy(
    folder: str | Path,
    kind: str,
    nets: dict[str, list[tuple[torch.Tensor, torch.Tensor]]],
    n_agents: int,
    obs_size: int,
    net_arch: list[int],
    activation: str = "tanh",
    extra: dict | None = None,
    extractors: dict[str, tuple[dict, dict[str, torch.Tensor]]] | None = None,
) -> Path:
    """Write ``policy.json`` and ``policy.safetensors`` (atomically) for ``load_policy``.

    ``nets`` maps net names (``shared``; ``agent0``...; ``central``) to their Linear layers
    ``(weight, bias)``, hidden layers first, the action layer last; ``extractors`` the same names
    to ``(spec, tensors)`` of a feature extractor in front (one spec for all nets).
    """
    from safetensors.torch import save_file

    if kind not in ("shared", "separate", "central"):
        raise ValueError(f"kind = {kind!r} is invalid: 'shared', 'separate' or 'central'")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tensors: dict[str, torch.Tensor] = {}
    for name, layers in nets.items():
        for k, (w, b) in enumerate(layers[:-1]):
            tensors[f"{name}.{k}.weight"] = w.detach().cpu().float().contiguous()
            tensors[f"{name}.{k}.bias"] = b.detach().cpu().float().contiguous()
        w, b = layers[-1]
        tensors[f"{name}.action.weight"] = w.detach().cpu().float().contiguous()
        tensors[f"{name}.action.bias"] = b.detach().cpu().float().contiguous()
    spec = None
    if extractors:
        if set(extractors) != set(nets) or kind == "central":
            raise ValueError("extractors: one per net, and none for a central policy")
        specs = [e[0] for e in extractors.values()]
        if any(sp != specs[0] for sp in specs):
            raise ValueError("extractors: every net needs the same extractor spec")
        spec = specs[0]
        for name, (_, ts) in extractors.items():
            for key, v in ts.items():
                tensors[f"{name}.extractor.{key}"] = v.detach().cpu().float().contiguous()
    meta = {
        "format": POLICY_FORMAT,
        "kind": kind,
        "n_agents": n_agents,
        "obs_size": obs_size,
        "input": "state" if kind == "central" else "obs",
        "net_arch": list(net_arch),
        "activation": activation,
        "n_actions": N_ACTIONS,
        "nets": list(nets),
        **({"extractor": spec} if spec else {}),
        **(extra or {}),
    }
    tmp = folder / "policy.safetensors.part"
    save_file(tensors, str(tmp))
    tmp.replace(folder / "policy.safetensors")
    tmpj = folder / "policy.json.part"
    tmpj.write_text(json.dumps(meta, indent=2))
    tmpj.replace(folder / "policy.json")
    return folder


def load_policy(folder: str | Path) -> MLPJointPolicy:
    """Load a joint policy from ``policy.json`` + ``policy.safetensors``; no unpickling."""
    from safetensors.torch import load_file

    folder = Path(folder)
    meta_path, w_path = folder / "policy.json", folder / "policy.safetensors"
    if not meta_path.exists() or not w_path.exists():
        raise FileNotFoundError(f"{folder} is not a policy folder: needs policy.json and policy.safetensors")
    meta = json.loads(meta_path.read_text())
    if meta.get("format") != POLICY_FORMAT:
        raise ValueError(f"{meta_path}: format = {meta.get('format')!r}, expected {POLICY_FORMAT!r}")
    tensors = load_file(str(w_path))
    actors = []
    for name in meta["nets"]:
        layers = []
        for k in range(len(meta["net_arch"])):
            layers.append((tensors[f"{name}.{k}.weight"], tensors[f"{name}.{k}.bias"]))
        layers.append((tensors[f"{name}.action.weight"], tensors[f"{name}.action.bias"]))
        ext = None
        if meta.get("extractor"):
            pre = f"{name}.extractor."
            ext = (meta["extractor"], {k[len(pre) :]: v for k, v in tensors.items() if k.startswith(pre)})
        actors.append(MLPActor(layers, meta["activation"], ext))
    if meta["kind"] == "separate" and len(actors) != meta["n_agents"]:
        raise ValueError(f"{meta_path}: kind 'separate' needs one net per agent, found {len(actors)}")
    return MLPJointPolicy(meta, actors)


def _greedy(config=None):
    from .greedy import GreedyPolicy

    return GreedyPolicy(config)


BASELINES: dict[str, type] = {"still": StillPolicy, "random": RandomPolicy, "greedy": _greedy}


def make_baseline(name: str, config=None) -> JointPolicy:
    """A baseline joint policy by name (``still``, ``random``, ``greedy``...) for a game config."""
    if name not in BASELINES:
        raise ValueError(f"policy = {name!r} is invalid: one of {sorted(BASELINES)} or a run folder")
    cls = BASELINES[name]
    try:
        return cls(config)
    except TypeError:
        return cls()
