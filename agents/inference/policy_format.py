"""The weights-only policy format (``policy.json`` + ``policy.safetensors`` in a run folder):
written by training's export, read by evaluation, never unpickled.

``policy.json`` holds ``{"format": "wildfire-spoa/policy-v1", "kind": "shared" | "separate" |
"central", "n_agents", "obs_size", "input": "obs" | "state", "net_arch", "activation",
"n_actions", "nets"}``; the tensors are ``{net}.{k}.weight/bias`` for hidden layer k (PyTorch
``Linear`` layout, ``(out, in)``) and ``{net}.action.weight/bias``. ``shared`` uses one net for
every agent, ``separate`` net i for agent i, ``central`` one net over the global state whose
``N * n_actions`` logits are the agents' action logits in index order. An optional
``"action_mask": "walls"`` (MaskablePPO runs) forbids moves into the wall ring at every step, as in
training. An optional ``"extractor"`` entry (e.g. ``{"type": "torus_cnn", ...}``,
``agents.networks.torus_cnn``) puts a feature extractor with tensors ``{net}.extractor.{name}`` in
front of each net; such policies read the dense observation.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from wildfire.files import atomic_write, atomic_write_text, read_json
from wildfire.layout import N_ACTIONS

from ..run_folder import POLICY_META, POLICY_WEIGHTS
from .mlp import MLPActor, MLPJointPolicy

POLICY_FORMAT = "wildfire-spoa/policy-v1"
KINDS = ("shared", "separate", "central")


class PolicyFileError(ValueError):
    """A policy folder's files are missing, foreign or corrupt; the message names the file."""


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

    if kind not in KINDS:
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
    atomic_write(folder / POLICY_WEIGHTS, lambda tmp: save_file(tensors, str(tmp)))
    atomic_write_text(folder / POLICY_META, json.dumps(meta, indent=2))
    return folder


def read_policy_meta(folder: str | Path) -> dict:
    """``policy.json`` of a policy folder, checked: both files there (as files), the JSON readable
    and of this format. ``PolicyFileError`` names the file otherwise."""
    folder = Path(folder)
    meta_path, w_path = folder / POLICY_META, folder / POLICY_WEIGHTS
    for f in (meta_path, w_path):
        if f.is_dir():
            raise PolicyFileError(f"{f} is a folder, not the policy's file")
    if not meta_path.exists() or not w_path.exists():
        raise PolicyFileError(f"{folder} is not a policy folder: needs {POLICY_META} and {POLICY_WEIGHTS}")
    try:
        meta = read_json(meta_path)
    except (OSError, ValueError) as e:
        raise PolicyFileError(str(e)) from None
    if not isinstance(meta, dict) or meta.get("format") != POLICY_FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise PolicyFileError(f"{meta_path}: format = {got!r}, expected {POLICY_FORMAT!r}")
    return meta


def load_policy(folder: str | Path) -> MLPJointPolicy:
    """Load a joint policy from ``policy.json`` + ``policy.safetensors``; no unpickling.
    Missing, foreign or corrupt files, or weights of other shapes than ``policy.json`` describes,
    raise ``PolicyFileError`` naming the file."""
    from safetensors.torch import load_file

    folder = Path(folder)
    meta = read_policy_meta(folder)
    w_path = folder / POLICY_WEIGHTS
    try:
        tensors = load_file(str(w_path))
    except Exception as e:  # safetensors raises its own error type for corrupt files
        raise PolicyFileError(f"{w_path} is corrupt ({type(e).__name__}: {e})") from None
    try:
        for name in meta["nets"]:
            check_shapes(meta, tensors, name)
        actors = [_actor(meta, tensors, name) for name in meta["nets"]]
    except KeyError as e:
        raise PolicyFileError(f"{folder}: {POLICY_META} names {e} but the weights file lacks it") from None
    except ShapeError as e:
        raise PolicyFileError(f"{folder / POLICY_META} does not describe {w_path.name}: {e}") from None
    if meta["kind"] == "separate" and len(actors) != meta["n_agents"]:
        raise PolicyFileError(
            f"{folder / POLICY_META}: kind 'separate' needs one net per agent, found {len(actors)}"
        )
    return MLPJointPolicy(meta, actors)


def expected_shapes(meta: dict, name: str) -> dict[str, tuple[int, ...]]:
    """The shape of every Linear tensor of net ``name`` that ``policy.json`` implies: hidden layer
    k maps ``net_arch[k - 1]`` (the input for k = 0; unknown behind a feature extractor) to
    ``net_arch[k]``, the action layer ``net_arch[-1]`` to the logits."""
    arch = [int(h) for h in meta["net_arch"]]
    n_out = int(meta.get("n_actions", N_ACTIONS)) * (
        int(meta["n_agents"]) if meta["kind"] == "central" else 1
    )
    first_in = None if meta.get("extractor") or "obs_size" not in meta else int(meta["obs_size"])
    ins = [first_in, *arch]
    shapes: dict[str, tuple[int, ...]] = {}
    for k, (h, i) in enumerate(zip([*arch, n_out], ins, strict=True)):
        key = f"{name}.{k}" if k < len(arch) else f"{name}.action"
        shapes[f"{key}.weight"] = (h, -1 if i is None else i)
        shapes[f"{key}.bias"] = (h,)
    return shapes


class ShapeError(ValueError):
    """A weights file's tensors are not the shapes its ``policy.json`` implies."""


def check_shapes(meta: dict, tensors: dict[str, torch.Tensor], name: str) -> None:
    """Raise ``ShapeError`` when net ``name``'s tensors are not those ``expected_shapes`` gives
    (another ``net_arch``, a layer more or less), naming the first that differs."""
    want = expected_shapes(meta, name)
    have = {k for k in tensors if k.startswith(f"{name}.") and not k.startswith(f"{name}.extractor.")}
    extra = sorted(have - set(want))
    if extra:
        raise ShapeError(f"net_arch {meta['net_arch']} has no layer for {extra[0]}")
    for key, shape in want.items():
        got = tuple(tensors[key].shape)
        if len(got) != len(shape) or any(w not in (-1, g) for w, g in zip(shape, got, strict=False)):
            spelled = tuple("any" if w == -1 else w for w in shape)
            raise ShapeError(f"{key} has shape {got}, net_arch {meta['net_arch']} implies {spelled}")


def _actor(meta: dict, tensors: dict[str, torch.Tensor], name: str) -> MLPActor:
    layers = [
        (tensors[f"{name}.{k}.weight"], tensors[f"{name}.{k}.bias"]) for k in range(len(meta["net_arch"]))
    ]
    layers.append((tensors[f"{name}.action.weight"], tensors[f"{name}.action.bias"]))
    ext = None
    if meta.get("extractor"):
        pre = f"{name}.extractor."
        ext = (meta["extractor"], {k[len(pre) :]: v for k, v in tensors.items() if k.startswith(pre)})
    return MLPActor(layers, meta["activation"], ext)
