"""Where a recorded evaluation lies now. Reports and merged evaluations name evaluation folders by
the absolute path they had; these find them again once a runs folder has moved, and follow a merge
(of merges) down to the evaluation that produced one state's numbers."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .folder_names import EVAL_FILE
from .policies import policy_identity
from .store import EvalData, load_evaluation


def _holds(folder: Path, policy: dict[str, Any] | None) -> bool:
    """Whether ``folder`` is an evaluation, of ``policy`` when one is given."""
    meta = folder / EVAL_FILE
    if not meta.exists():
        return False
    if policy is None:
        return True
    recorded = json.loads(meta.read_text()).get("policy") or {}
    return policy_identity(recorded) == policy_identity(policy)


def find_evaluation(path: str | Path, bases: list[Path], policy: dict[str, Any] | None = None) -> Path:
    """The evaluation folder recorded as ``path``: the longest tail of it that is one under ``bases``
    (the runs folder first: it may have moved, or been named from another working directory), else
    ``path`` as written; with ``policy`` (the record beside the path), only a folder of that policy."""
    p = Path(path)
    parts = p.parts[1:] if p.is_absolute() else p.parts
    for k in range(len(parts)):
        for base in bases:
            cand = base.joinpath(*parts[k:])
            if _holds(cand, policy):
                return cand
    if _holds(p, policy):
        return p
    of = f" of the policy {policy.get('name')!r}" if policy else ""
    raise FileNotFoundError(f"evaluation folder {path}{of} not found under {', '.join(map(str, bases))}")


def state_evaluation(ev: EvalData, i: int, bases: list[Path], loaded: dict[str, EvalData]) -> EvalData:
    """The evaluation that produced state ``i`` of ``ev``: ``ev`` itself, or for a merge the source
    that won state ``i``, followed through merges of merges; ``loaded`` caches sources by record."""
    while ev.meta["policy"].get("type") == "combined":
        src = ev.meta["sources"][int(ev.values.loc[i, "source"])]
        name = src["folder"]
        if name not in loaded:
            loaded[name] = load_evaluation(find_evaluation(name, bases, src.get("policy")))
        ev = loaded[name]
    return ev
