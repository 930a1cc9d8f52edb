"""An SB3 model's training state as ``<name>.safetensors`` + ``<name>.json``, read without unpickling.

SB3's ``save``/``load`` go through pickle (cloudpickled ``data`` entries, ``torch.save``d
parameters), so loading a crafted zip runs its code. This toolkit never loads one: a model is
rebuilt from its run's config, then its tensors (network and optimiser state) come from the
safetensors file and its scalars (step counters, optimiser settings, the episode window) from
the JSON file. Checkpoints, resumes, warm starts and critics all read this format.
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path
from typing import Any

from wildfire.files import atomic_write, atomic_write_json

FORMAT = "wildfire-spoa/sb3-state/1"
COUNTERS = ("num_timesteps", "_n_updates", "_episode_num")  # what SB3's learn() continues from
TENSORS, SCALARS = ".safetensors", ".json"


class ModelStateError(ValueError):
    """A model-state file pair is missing, corrupt, or does not fit the model."""


def state_files(stem: Path) -> tuple[Path, Path]:
    """The two files of the state saved under ``stem`` (``<stem>.safetensors``, ``<stem>.json``)."""
    stem = Path(stem)
    return stem.with_name(stem.name + TENSORS), stem.with_name(stem.name + SCALARS)


def has_state(stem: Path) -> bool:
    """Whether both files of ``stem``'s state exist."""
    return all(p.is_file() for p in state_files(stem))


def check_state(stem: Path) -> dict:
    """The JSON half of ``stem``'s state, checked without loading torch (an input check): both files
    exist and the JSON is this format; ``ModelStateError`` naming the file otherwise."""
    t_path, j_path = state_files(stem)
    for p in (t_path, j_path):
        if not p.is_file():
            raise ModelStateError(f"{p}: missing (a model state is {t_path.name} + {j_path.name})")
    try:
        doc = json.loads(j_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ModelStateError(f"{j_path}: not a readable JSON model state ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ModelStateError(f"{j_path}: format is not {FORMAT!r}")
    return doc


def networks_only(stem: Path) -> bool:
    """Whether ``stem``'s state holds the networks alone (``save_networks_only``: no optimiser
    state), as ``results/models`` keeps a finished run."""
    return not check_state(stem).get("optimisers")


def _jsonable(v: Any) -> Any:
    if isinstance(v, tuple | list):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if hasattr(v, "item") and not hasattr(v, "detach"):  # numpy scalars, not tensors
        return v.item()
    return v


def _tupled(v: Any) -> Any:
    """JSON lists back to the tuples torch's optimisers write (``betas``); ``params`` stays a list."""
    return tuple(v) if isinstance(v, list) else v


def save_model_state(model, stem: Path) -> None:
    """Every tensor of ``model.get_parameters()`` (policy and optimiser) and its step counters,
    each file written atomically."""
    import torch
    from safetensors.torch import save_file

    tensors: dict[str, torch.Tensor] = {}
    optimisers: dict[str, Any] = {}
    modules: list[str] = []
    for obj, sd in model.get_parameters().items():
        if isinstance(sd.get("param_groups"), list) and isinstance(sd.get("state"), dict):
            scalars: dict[str, dict[str, Any]] = {}
            for idx, st in sd["state"].items():
                for key, val in st.items():
                    if isinstance(val, torch.Tensor):
                        tensors[f"{obj}/state/{idx}/{key}"] = val.detach().cpu().contiguous()
                    else:
                        scalars.setdefault(str(idx), {})[key] = _jsonable(val)
            optimisers[obj] = {
                "param_groups": _jsonable(sd["param_groups"]),
                "scalars": scalars,
                "indices": [str(i) for i in sd["state"]],
            }
        else:
            modules.append(obj)
            for key, val in sd.items():
                tensors[f"{obj}/{key}"] = val.detach().cpu().contiguous()
    scalars_doc = {
        "format": FORMAT,
        "algo": type(model).__name__,
        "modules": modules,
        "optimisers": optimisers,
        "counters": {c: int(getattr(model, c, 0)) for c in COUNTERS},
        "ep_info_buffer": [_jsonable(e) for e in (model.ep_info_buffer or [])],
    }
    t_path, j_path = state_files(stem)
    atomic_write(t_path, lambda p: save_file(tensors, str(p), metadata={"format": FORMAT}), suffix=TENSORS)
    atomic_write_json(j_path, scalars_doc)


def save_networks_only(src: Path, stem: Path) -> None:
    """The state under ``src`` without its optimisers, under ``stem``: the networks alone, which a
    warm start (``load_model_state(..., optimisers=False)``) reads; a third of the size for Adam."""
    from safetensors.torch import load_file, save_file

    doc = dict(check_state(src))
    flat = load_file(str(state_files(src)[0]))
    keep = {k: v for k, v in flat.items() if k.split("/", 1)[0] in doc.get("modules", [])}
    doc["optimisers"] = {}
    t_path, j_path = state_files(stem)
    atomic_write(t_path, lambda p: save_file(keep, str(p), metadata={"format": FORMAT}), suffix=TENSORS)
    atomic_write_json(j_path, doc)


def read_model_state(stem: Path) -> tuple[dict[str, dict], dict]:
    """``(parameters, scalars)``: the ``get_parameters()``-shaped dict and the JSON document of the
    state under ``stem``; ``ModelStateError`` naming the file if either is missing or unreadable."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    doc = check_state(stem)
    t_path = state_files(stem)[0]
    try:
        flat = load_file(str(t_path))
    except (OSError, SafetensorError) as e:
        raise ModelStateError(f"{t_path}: not a readable safetensors file ({e})") from None
    params: dict[str, dict] = {}
    for obj in doc.get("modules", []):
        prefix = f"{obj}/"
        params[obj] = {
            k[len(prefix) :]: v for k, v in flat.items() if k.startswith(prefix) and "/state/" not in k
        }
    for obj, opt in doc.get("optimisers", {}).items():
        state: dict[int, dict[str, Any]] = {}
        for idx in opt["indices"]:
            entry = {k: v for k, v in opt["scalars"].get(idx, {}).items()}
            prefix = f"{obj}/state/{idx}/"
            entry.update({k[len(prefix) :]: v for k, v in flat.items() if k.startswith(prefix)})
            state[int(idx)] = entry
        groups = [
            {k: (v if k == "params" else _tupled(v)) for k, v in g.items()} for g in opt["param_groups"]
        ]
        params[obj] = {"state": state, "param_groups": groups}
    return params, doc


def load_model_state(model, stem: Path, counters: bool = True, optimisers: bool = True) -> None:
    """Load the state under ``stem`` into ``model`` (built from the run's own config, so its
    shapes match); ``counters=False`` keeps the model's own step counts, ``optimisers=False`` its
    own optimiser state (a warm start of the network alone)."""
    params, doc = read_model_state(stem)
    if not optimisers:
        params = {k: v for k, v in params.items() if k in doc.get("modules", [])}
    try:
        model.set_parameters(params, exact_match=optimisers, device=model.device)
    except (ValueError, RuntimeError, KeyError) as e:
        raise ModelStateError(f"{state_files(stem)[0]}: does not fit this model ({e})") from None
    if counters:
        for c in COUNTERS:
            setattr(model, c, int(doc.get("counters", {}).get(c, 0)))
        # SB3's learn(reset_num_timesteps=False) keeps a buffer that exists: its logged episode means
        # then cover the episodes before the resume too
        model.ep_info_buffer = deque(doc.get("ep_info_buffer", []), maxlen=model._stats_window_size)
        model.ep_success_buffer = deque(maxlen=model._stats_window_size)
