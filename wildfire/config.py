"""Typed, immutable configuration of one wildfire game, validated before any work starts.

Coordinates are forest coordinates: ``(x, y)``, x the column (east), y the row (south), both
0-based over the ``n x n`` forest (README.md, "The scenarios"). The published environment
counts from its wall ring, i.e. its ``(x, y)`` is ours plus ``(1, 1)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from .checks import check_int
from .layout import obs_planes

Setting = Literal["mg", "mmdp"]
SETTINGS: tuple[str, ...] = ("mg", "mmdp")
# The largest forest: an agent's observation is C x (n + 1)^2 values, the input of the first layer
# (n = 64, 2 agents: 21,126 inputs, 5.4M weights of a 256-unit layer per net); beyond it the networks
# and the batched games no longer fit a machine's memory (the shipped forests are 15 x 15 and 20 x 20).
MAX_N = 64


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the field, the value and what is allowed."""


def _fail(field_name: str, value: Any, allowed: str) -> None:
    raise ConfigError(f"{field_name} = {value!r} is invalid: {allowed}")


@dataclass(frozen=True)
class Region:
    """A rectangular selfish region: ``center (x, y)`` and odd ``width x height`` in cells."""

    center: tuple[int, int]
    width: int
    height: int

    @property
    def x_range(self) -> tuple[int, int]:
        """Inclusive column range ``(x_min, x_max)``."""
        h = (self.width - 1) // 2
        return self.center[0] - h, self.center[0] + h

    @property
    def y_range(self) -> tuple[int, int]:
        """Inclusive row range ``(y_min, y_max)``."""
        h = (self.height - 1) // 2
        return self.center[1] - h, self.center[1] + h

    def contains(self, x: int, y: int) -> bool:
        """Whether forest cell ``(x, y)`` lies inside the region."""
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        return x0 <= x <= x1 and y0 <= y <= y1


@dataclass(frozen=True)
class Wind:
    """Spread rates of eq. 22: downstream, cross-wind and upstream of the wind at the burning tree."""

    alpha_down: float
    alpha_cross: float
    alpha_up: float


@dataclass(frozen=True)
class GameConfig:
    """Everything that defines one game (paper Sec. V.A/V.B); defaults are the paper's Sec. V.B values.

    ``teams[k]`` lists the agents of team k, and team k is selfish about ``regions[k]``; members
    of a team share their region's reward (eq. 16/23). ``setting`` picks the agents' reward: ``"mg"``
    (eq. 23 per team) or ``"mmdp"`` (eq. 17 for every agent).
    """

    n: int = 15
    n_agents: int = 2
    teams: tuple[tuple[int, ...], ...] = ((0,), (1,))
    regions: tuple[Region, ...] = (Region((11, 5), 3, 3), Region((11, 12), 3, 3))
    agent_starts: tuple[tuple[int, int], ...] = ((11, 5), (11, 12))
    fire_size: int = 3
    alpha: float = 0.15
    beta: float = 0.9
    delta_beta: float = 0.7
    wind: Wind | None = None
    altruism_weight: float = 0.2
    horizon: int = 100
    gamma: float = 0.99
    setting: Setting = "mg"
    name: str = "custom"
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        validate(self)

    # ---- derived quantities -------------------------------------------------------------
    @property
    def agent_team(self) -> tuple[int, ...]:
        """Team index of each agent."""
        team = [0] * self.n_agents
        for k, members in enumerate(self.teams):
            for a in members:
                team[a] = k
        return tuple(team)

    @property
    def n_channels(self) -> int:
        """Observation channels: healthy, on fire, burnt, wall, then one per other agent."""
        return obs_planes(self.n_agents)

    @property
    def obs_size(self) -> int:
        """Length of one agent's flat observation: ``C * (n+1)^2 + 1``."""
        return self.n_channels * (self.n + 1) ** 2 + 1

    @property
    def state_size(self) -> int:
        """Length of the global state: ``(3 + N) * n^2 + 1`` (tree one-hot, agent planes, time)."""
        return (3 + self.n_agents) * self.n * self.n + 1

    @property
    def fire_center_range(self) -> tuple[int, int]:
        """Inclusive range of fire-center coordinates where the initial fire fits (both axes)."""
        h = (self.fire_size - 1) // 2
        return h, self.n - 1 - h

    def initial_fire_centers(self) -> list[tuple[int, int]]:
        """The states S0: every fire center ``(x, y)``, in row-major order (y outer, x inner)."""
        lo, hi = self.fire_center_range
        return [(x, y) for y in range(lo, hi + 1) for x in range(lo, hi + 1)]

    def replace(self, **changes: Any) -> GameConfig:
        """A copy with some fields changed, validated like the original."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (the scenario-file schema), for JSON/YAML run records."""
        d: dict[str, Any] = {
            "name": self.name,
            "n": self.n,
            "n_agents": self.n_agents,
            "teams": [list(t) for t in self.teams],
            "regions": [{"center": list(r.center), "size": [r.width, r.height]} for r in self.regions],
            "agent_starts": [list(p) for p in self.agent_starts],
            "fire_size": self.fire_size,
            "alpha": self.alpha,
            "beta": self.beta,
            "delta_beta": self.delta_beta,
            "wind": None if self.wind is None else dataclasses.asdict(self.wind),
            "altruism_weight": self.altruism_weight,
            "horizon": self.horizon,
            "gamma": self.gamma,
            "setting": self.setting,
        }
        if self.description:
            d["description"] = self.description
        return d


CONFIG_KEYS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(GameConfig))


def _check_prob(name: str, p: Any) -> None:
    if not isinstance(p, (int, float)) or isinstance(p, bool) or not 0.0 <= float(p) <= 1.0:
        _fail(name, p, "a probability in [0, 1]")


def _check_int(name: str, v: Any, lo: int) -> None:
    check_int(name, v, lo, error=ConfigError)


def _check_cell(name: str, cell: Any, n: int) -> None:
    ok = (
        isinstance(cell, tuple)
        and len(cell) == 2
        and all(isinstance(c, int) and not isinstance(c, bool) for c in cell)
    )
    if not ok:
        _fail(name, cell, "a cell (x, y) of two integers")
    if not (0 <= cell[0] < n and 0 <= cell[1] < n):
        _fail(name, cell, f"a cell inside the {n} x {n} forest (0 <= x, y <= {n - 1})")


def validate(cfg: GameConfig) -> None:
    """Raise ``ConfigError`` naming the first invalid field; called on construction."""
    _validate_sizes(cfg)
    _validate_dynamics(cfg)
    _validate_teams(cfg)
    _validate_regions(cfg)
    _validate_starts(cfg)


def _validate_sizes(cfg: GameConfig) -> None:
    """The forest, agent count, horizon and fire size."""
    why = "the observation and the first layer grow as (n + 1)^2"
    check_int("n", cfg.n, 2, MAX_N, why=why, error=ConfigError)
    _check_int("n_agents", cfg.n_agents, 1)
    _check_int("horizon", cfg.horizon, 1)
    _check_int("fire_size", cfg.fire_size, 1)
    if cfg.fire_size % 2 == 0:
        _fail("fire_size", cfg.fire_size, "an odd size (the fire needs a center cell)")
    if cfg.fire_size > cfg.n:
        _fail("fire_size", cfg.fire_size, f"at most the forest size n = {cfg.n}")


def _validate_dynamics(cfg: GameConfig) -> None:
    """The probabilities, discount, setting and wind."""
    for name in ("alpha", "beta", "delta_beta", "altruism_weight"):
        _check_prob(name, getattr(cfg, name))
    if cfg.delta_beta > cfg.beta:
        _fail(
            "delta_beta", cfg.delta_beta, f"at most beta = {cfg.beta} (eq. 15 needs 0 <= delta_beta <= beta)"
        )
    if not isinstance(cfg.gamma, (int, float)) or not 0.0 <= cfg.gamma <= 1.0:
        _fail("gamma", cfg.gamma, "a discount factor in [0, 1]")
    if cfg.setting not in SETTINGS:
        _fail("setting", cfg.setting, f"one of {list(SETTINGS)}")
    if cfg.wind is not None:
        if not isinstance(cfg.wind, Wind):
            _fail("wind", cfg.wind, "None or Wind(alpha_down, alpha_cross, alpha_up)")
        for name in ("alpha_down", "alpha_cross", "alpha_up"):
            _check_prob(f"wind.{name}", getattr(cfg.wind, name))


def _validate_teams(cfg: GameConfig) -> None:
    """The teams partition the agents."""
    members = [a for t in cfg.teams for a in t]
    if (
        not isinstance(cfg.teams, tuple)
        or any(not isinstance(t, tuple) or len(t) == 0 for t in cfg.teams)
        or sorted(members) != list(range(cfg.n_agents))
    ):
        _fail(
            "teams",
            cfg.teams,
            f"non-empty teams that partition the agents 0..{cfg.n_agents - 1}, each agent in exactly one team",
        )


def _validate_regions(cfg: GameConfig) -> None:
    """One odd-sized rectangle inside the forest per team."""
    if len(cfg.regions) != len(cfg.teams):
        _fail("regions", f"{len(cfg.regions)} regions", f"one region per team ({len(cfg.teams)} teams)")
    for k, r in enumerate(cfg.regions):
        _validate_region(k, r, cfg.n)


def _validate_region(k: int, r: Any, n: int) -> None:
    """Region ``k``: its type, odd sizes, center, and that it lies inside the n x n forest."""
    if not isinstance(r, Region):
        _fail(f"regions[{k}]", r, "a Region(center, width, height)")
    for dim in ("width", "height"):
        v = getattr(r, dim)
        _check_int(f"regions[{k}].{dim}", v, 1)
        if v % 2 == 0:
            _fail(f"regions[{k}].{dim}", v, "an odd size (the region needs a center cell)")
    _check_cell(f"regions[{k}].center", r.center, n)
    (x0, x1), (y0, y1) = r.x_range, r.y_range
    if x0 < 0 or y0 < 0 or x1 >= n or y1 >= n:
        _fail(
            f"regions[{k}]",
            f"center {r.center}, {r.width} x {r.height} (x {x0}..{x1}, y {y0}..{y1})",
            f"a rectangle inside the {n} x {n} forest",
        )


def _validate_starts(cfg: GameConfig) -> None:
    """One distinct start cell inside the forest per agent."""
    if len(cfg.agent_starts) != cfg.n_agents:
        _fail("agent_starts", cfg.agent_starts, f"one start per agent ({cfg.n_agents} agents)")
    for i, p in enumerate(cfg.agent_starts):
        _check_cell(f"agent_starts[{i}]", p, cfg.n)
    if len(set(cfg.agent_starts)) != len(cfg.agent_starts):
        dup = next(p for p in cfg.agent_starts if cfg.agent_starts.count(p) > 1)
        _fail("agent_starts", cfg.agent_starts, f"distinct cells; two agents start on {dup}")


def fire_center_error(cfg: GameConfig, center: Any) -> str | None:
    """Why ``center`` is not a valid initial fire center, or ``None`` if it is."""
    lo, hi = cfg.fire_center_range
    try:
        x, y = (int(c) for c in center)
    except (TypeError, ValueError):
        return f"fire_center = {center!r} is invalid: a cell (x, y) of two integers"
    if not (lo <= x <= hi and lo <= y <= hi):
        return (
            f"fire_center = {(x, y)!r} is invalid: the {cfg.fire_size} x {cfg.fire_size} fire must fit "
            f"inside the forest, so {lo} <= x, y <= {hi}"
        )
    return None
