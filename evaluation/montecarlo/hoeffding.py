"""How many Monte Carlo episodes a state needs: Hoeffding's inequality with the game's return range."""

from __future__ import annotations

import math
from dataclasses import dataclass

from wildfire import GameConfig

SCOPES = ("state", "all-states", "d0-mean")
DEFAULT_SCOPE = "d0-mean"  # the paper's: the error of the average over d0 (``evaluate``'s default)


def return_range(cfg: GameConfig) -> float:
    """Width of the interval holding every discounted social return: ``0.5 * (n^2 - fire_size^2)``.

    Each ignition costs -0.5 and at most ``n^2 - fire_size^2`` trees can ignite, so
    ``G`` lies in ``[-0.5 (n^2 - f^2), 0]``; discounting (gamma <= 1) can only shrink ``|G|``, and
    since the bound is attained only if all ignitions came at t = 0 we keep the undiscounted width.
    """
    return 0.5 * (cfg.n * cfg.n - cfg.fire_size * cfg.fire_size)


@dataclass(frozen=True)
class HoeffdingPlan:
    """The episode count and the bound it rests on."""

    episodes: int
    epsilon: float
    delta: float
    scope: str
    value_range: float
    n_states: int

    def describe(self) -> str:
        """One line for the log: M and the inequality used."""
        r, e, d, s = self.value_range, self.epsilon, self.delta, self.n_states
        if self.scope == "state":
            f = f"M >= R^2 ln(2/delta) / (2 eps^2), per state, R = {r:g}"
        elif self.scope == "all-states":
            f = f"M >= R^2 ln(2 |S0| / delta) / (2 eps^2), all {s} states at once (union bound), R = {r:g}"
        else:
            f = f"M >= R^2 ln(2/delta) / (2 |S0| eps^2), error of the d0-mean of {s} states, R = {r:g}"
        return f"Hoeffding: {f}, eps = {e:g}, delta = {d:g} -> M = {self.episodes}"


def hoeffding_episodes(
    cfg: GameConfig, epsilon: float, delta: float, scope: str = "state", n_states: int | None = None
) -> HoeffdingPlan:
    """Episodes per state so that ``P(|V_hat - V| >= epsilon) <= delta`` (Hoeffding, range R).

    ``scope``: ``state`` (each state's estimate on its own), ``all-states`` (every state at once,
    union bound over |S0|) or ``d0-mean`` (the paper's ``|E_{s~d0}[V_hat(s) - V(s)]|``: an average
    of |S0| M independent returns).
    """
    if not (isinstance(epsilon, (int, float)) and epsilon > 0):
        raise ValueError(f"epsilon = {epsilon!r} is invalid: a number > 0")
    if not (isinstance(delta, (int, float)) and 0 < delta < 1):
        raise ValueError(f"delta = {delta!r} is invalid: a probability in (0, 1)")
    if scope not in SCOPES:
        raise ValueError(f"scope = {scope!r} is invalid: one of {list(SCOPES)}")
    s = len(cfg.initial_fire_centers()) if n_states is None else int(n_states)
    r = return_range(cfg)
    if scope == "state":
        m = r * r * math.log(2.0 / delta) / (2.0 * epsilon**2)
    elif scope == "all-states":
        m = r * r * math.log(2.0 * s / delta) / (2.0 * epsilon**2)
    else:
        m = r * r * math.log(2.0 / delta) / (2.0 * s * epsilon**2)
    return HoeffdingPlan(max(1, math.ceil(m)), float(epsilon), float(delta), scope, r, s)
