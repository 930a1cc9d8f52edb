"""A scenario is its content: the game's fields, hashed, name a game wherever its runs and
evaluations are matched, and a scenario file named like a shipped scenario must hold that game.

``game.json`` of a run holds ``GameConfig.to_dict()``; ``game_hash`` of it (or of a config) is the
run's game. The reward setting and the description are left out: an MG run and an MMDP run of one
scenario play one game, and a description is prose.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from .config import ConfigError, GameConfig
from .scenarios import config_from_dict, load_scenario, scenario_names

NOT_THE_GAME = ("setting", "description")  # fields of a GameConfig that leave its game unchanged
SCENARIO_SUFFIXES = (".yaml", ".yml")


def _number(v: Any) -> Any:
    """``v`` with every number a float, so ``1`` and ``1.0`` in a file name one game."""
    if isinstance(v, dict):
        return {k: _number(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_number(x) for x in v]
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    return v


def game_fields(game: GameConfig | dict[str, Any]) -> dict[str, Any]:
    """The game's fields (a config, or its ``to_dict()`` as ``game.json`` holds it, with the fields
    it lacks at their defaults) without ``NOT_THE_GAME``."""
    if not isinstance(game, GameConfig):
        try:
            game = config_from_dict(dict(game))
        except (ConfigError, TypeError):  # not a valid game: its fields as they are
            pass
    d = game.to_dict() if isinstance(game, GameConfig) else dict(game)
    return {k: v for k, v in d.items() if k not in NOT_THE_GAME}


def game_hash(game: GameConfig | dict[str, Any]) -> str:
    """A stable SHA-256 of the game (``game_fields``): equal for one game however its file spells it."""
    text = json.dumps(_number(game_fields(game)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def game_differences(a: GameConfig | dict[str, Any], b: GameConfig | dict[str, Any]) -> list[str]:
    """The fields where game ``b`` differs from game ``a``, each as ``field a -> b``."""
    fa, fb = game_fields(a), game_fields(b)
    return [
        f"{k} {fa.get(k)!r} -> {fb.get(k)!r}"
        for k in sorted(set(fa) | set(fb))
        if _number(fa.get(k)) != _number(fb.get(k))
    ]


def check_scenario_file(source: str | Path, cfg: GameConfig) -> None:
    """Refuse (``ConfigError``) a scenario file ``source``, loaded as ``cfg``, that is named like a
    shipped scenario but holds another game: its runs would be taken for the shipped game's."""
    path = Path(source)
    if path.suffix not in SCENARIO_SUFFIXES or not path.is_file() or cfg.name not in scenario_names():
        return
    diff = game_differences(load_scenario(cfg.name), cfg)
    if diff:
        raise ConfigError(
            f"scenario file {path} is named like the shipped scenario {cfg.name!r} but differs from it (shipped "
            f"-> this file: {'; '.join(diff)}): give the file another name (its name names the game and its runs)"
        )


def resolve_scenario(source: str | Path) -> GameConfig:
    """The game a scenario name or file gives (``load_scenario``), refused where a file named like a
    shipped scenario differs from it (``check_scenario_file``)."""
    cfg = load_scenario(source)
    check_scenario_file(source, cfg)
    return cfg
