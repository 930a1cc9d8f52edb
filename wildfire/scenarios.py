"""Named scenarios: YAML data files shipped in ``wildfire/scenarios/``, loaded into ``GameConfig``.

A file holds any ``GameConfig`` field except ``name`` (the file's stem); missing fields take the
paper's defaults (an empty file is refused: write ``{}`` for the default game). ``load_scenario`` also takes a path to a user's own ``.yaml`` file.
"""

from __future__ import annotations

import difflib
import re
from importlib import resources
from pathlib import Path
from typing import Any

from .config import CONFIG_KEYS, ConfigError, GameConfig, Region, Wind
from .files import read_yaml

_FILE_KEYS = tuple(k for k in CONFIG_KEYS if k != "name")
ALTRUISM_VARIANT = re.compile(r"^(?P<base>.+)-w(?P<w>[0-9]+(?:\.[0-9]+)?)$")  # <base>-w<w>: eq. 23's weight w


def _scenario_dir() -> Path:
    return Path(str(resources.files("wildfire") / "scenarios"))


def scenario_names() -> list[str]:
    """Names of every shipped scenario, sorted."""
    return sorted(p.stem for p in _scenario_dir().glob("*.yaml"))


def _as_cell(field_name: str, v: Any) -> tuple[int, int]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ConfigError(f"{field_name} = {v!r} is invalid: a cell [x, y] of two integers")
    return tuple(v)  # type: ignore[return-value]


def _region(k: int, v: Any) -> Region:
    if isinstance(v, Region):
        return v
    if not isinstance(v, dict) or set(v) != {"center", "size"}:
        raise ConfigError(
            f"regions[{k}] = {v!r} is invalid: a mapping {{center: [x, y], size: [width, height]}}"
        )
    size = v["size"]
    if not isinstance(size, (list, tuple)) or len(size) != 2:
        raise ConfigError(f"regions[{k}].size = {size!r} is invalid: [width, height]")
    return Region(_as_cell(f"regions[{k}].center", v["center"]), size[0], size[1])


def _wind(v: Any) -> Wind | None:
    if v is None or isinstance(v, Wind):
        return v
    keys = {"alpha_down", "alpha_cross", "alpha_up"}
    if not isinstance(v, dict) or set(v) != keys:
        raise ConfigError(f"wind = {v!r} is invalid: null (no wind) or a mapping with exactly {sorted(keys)}")
    return Wind(**v)


def config_from_dict(data: dict[str, Any], name: str = "custom") -> GameConfig:
    """Build a validated ``GameConfig`` from scenario-file data (plain lists and dicts)."""
    unknown = sorted(set(data) - set(CONFIG_KEYS))
    if unknown:
        hints = {k: difflib.get_close_matches(k, _FILE_KEYS, n=1) for k in unknown}
        msg = ", ".join(f"{k!r}" + (f" (did you mean {h[0]!r}?)" if h else "") for k, h in hints.items())
        raise ConfigError(f"unknown scenario key(s) {msg}; allowed keys: {list(_FILE_KEYS)}")
    kw: dict[str, Any] = dict(data)
    kw.setdefault("name", name)
    if "teams" in kw:
        t = kw["teams"]
        if not isinstance(t, (list, tuple)) or not all(isinstance(m, (list, tuple)) for m in t):
            raise ConfigError(f"teams = {t!r} is invalid: a list of lists of agent indices")
        kw["teams"] = tuple(tuple(m) for m in t)
    if "regions" in kw:
        if not isinstance(kw["regions"], (list, tuple)):
            raise ConfigError(f"regions = {kw['regions']!r} is invalid: a list of regions")
        kw["regions"] = tuple(_region(k, r) for k, r in enumerate(kw["regions"]))
    if "agent_starts" in kw:
        s = kw["agent_starts"]
        if not isinstance(s, (list, tuple)):
            raise ConfigError(f"agent_starts = {s!r} is invalid: a list of cells [x, y]")
        kw["agent_starts"] = tuple(_as_cell(f"agent_starts[{i}]", p) for i, p in enumerate(s))
        kw.setdefault("n_agents", len(kw["agent_starts"]))
    if "wind" in kw:
        kw["wind"] = _wind(kw["wind"])
    return GameConfig(**kw)


def _read_file(path: Path, name: str | Path) -> Any:
    """A scenario file's data; a folder, a file that is not YAML or an empty one (which would run
    the default game unnoticed) is a ``ConfigError``."""
    try:
        data = read_yaml(path)
    except (OSError, ValueError) as e:
        raise ConfigError(f"scenario = {str(name)!r} is invalid: {e}") from None
    if data is None:
        raise ConfigError(
            f"scenario = {str(name)!r} is invalid: {path} is empty; a scenario file holds the config keys "
            "that differ from the defaults (write {} for the default game)"
        )
    return data


def altruism_variant(base: str, w: float) -> str:
    """The name of scenario ``base`` at altruism weight ``w`` (``scenario1-w1.0``)."""
    return f"{base}-w{float(w)!r}"


def _variant_of(path: Path, stem: str) -> tuple[Path, float] | None:
    """``(base file, w)`` when ``stem`` is ``<base>-w<w>`` and the base's file exists beside ``path``."""
    m = ALTRUISM_VARIANT.match(stem)
    if m is None:
        return None
    base = path.with_name(f"{m.group('base')}{path.suffix}")
    return (base, float(m.group("w"))) if base.exists() else None


def load_scenario(name: str | Path, **overrides: Any) -> GameConfig:
    """The config of a shipped scenario (by name) or of a ``.yaml`` file (by path), with overrides.

    Overrides use the file's schema (e.g. ``alpha=0.2``, ``setting="mmdp"``,
    ``wind={"alpha_down": 0.2, ...}``) and are validated like the file. ``<base>-w<w>`` without a
    file of its own is scenario ``<base>`` at altruism weight ``w`` (eq. 23), e.g. the w = 1 control
    of any scenario.
    """
    path = Path(name)
    user_file = path.suffix in (".yaml", ".yml") and (path.exists() or _variant_of(path, path.stem))
    if user_file:
        stem = path.stem
    else:
        path = _scenario_dir() / f"{name}.yaml"
        stem = str(name)
    variant = None if path.exists() else _variant_of(path, stem)
    if not path.exists() and variant is None:
        names = scenario_names()
        close = difflib.get_close_matches(str(name), names, n=3, cutoff=0.5)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise ConfigError(
            f"scenario = {str(name)!r} is invalid: not a shipped scenario nor a .yaml file.{hint} "
            f"Shipped scenarios: {', '.join(names)}"
        )
    data = _read_file(variant[0] if variant else path, name)
    if not isinstance(data, dict):
        raise ConfigError(
            f"scenario file {path} must hold a mapping of config keys, not {type(data).__name__}"
        )
    if "name" in data:
        raise ConfigError(f"scenario file {path}: key 'name' is not allowed (the name is the file's stem)")
    if variant:
        data["altruism_weight"] = variant[1]
    data.update(overrides)
    return config_from_dict(data, name=stem)
