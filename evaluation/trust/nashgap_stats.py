"""The Nash gap's statistics from paired Monte Carlo returns (pure: arrays in, table and summary out).

For agent i, ``before[i]`` and ``after[i]`` are ``(S, M)`` discounted returns of agent i's own
reward, episode e of state s played with the same random streams before (the run's joint
policy) and after (agent i deviating to its chosen deviation), so ``d[s, e] = after - before``
are paired differences. The deviation is chosen (``choose``) on another stream than the one
these come from, so the maximum over candidates does not bias the gain reported here. Normal-approximation 95% intervals (z = 1.96):

- per state: ``gain_s = mean_e d[s, e]``, ``se_s = sd_e(d[s, e]) / sqrt(M)`` (ddof 1),
  CI ``gain_s +- z se_s``;
- over d0 (uniform over S0): ``gain = mean_s gain_s``, ``se = sqrt(sum_s se_s^2) / S``;
- NashConv (Lanctot et al. 2017; OpenSpiel's ``exploitability.nash_conv``): the sum over agents
  of ``max(0, gain_i)``, an agent's improvement being at least 0 because it can always keep its
  policy; so NashConv >= 0 by construction. Its interval maps each agent's interval at level
  ``1 - 0.05 / N`` (Bonferroni, z = Phi^-1(1 - 0.05 / (2N))) through ``max(0, .)`` and sums the
  bounds: all N hold together with probability >= 95%, so the sum's interval does too.

``relative_gain = gain / |V_i|`` with ``V_i`` the d0 value before (None when ``V_i = 0``).
A learned best response bounds the true gap from below, and never proves an equilibrium.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np
import pandas as pd

from ..poa.intervals import standard_error

Z95 = NormalDist().inv_cdf(0.975)  # 1.959964...
CSV_COLUMNS = ["x", "y", "agent", "v_before", "v_after", "gain", "ci_low", "ci_high"]
LOWER_BOUND_NOTE = (
    "Each gain is that of the best deviation found by learned best responses (PPO for a finite budget), "
    "not of the best one: it estimates a lower bound on agent i's true gain from deviating, and the "
    "NashConv a lower bound on the true NashConv. No gain found proves no equilibrium, and a gain "
    "near 0 does not prove one."
)


def paired_gain(d: np.ndarray, z: float = Z95) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Per-state means and standard errors of paired differences ``d (S, M)``, and their d0 mean
    with its CI (see the module doc)."""
    d = np.asarray(d, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] < 2:
        raise ValueError(f"paired differences of shape {d.shape} are invalid: (S, M) with M >= 2")
    mean = d.mean(axis=1)
    se = standard_error(d)
    gain = float(mean.mean())
    se0 = float(np.sqrt((se**2).sum()) / d.shape[0])
    return mean, se, {"gain": gain, "se": se0, "ci_low": gain - z * se0, "ci_high": gain + z * se0}


def choose(gains: list[float]) -> int:
    """The index of the largest of the candidates' selection gains, the first of equal ones (so the
    unchanged policy, listed first with gain 0, stays unless a deviation gains)."""
    return max(range(len(gains)), key=lambda k: (gains[k], -k))


def gap_statistics(
    before: np.ndarray,
    after: np.ndarray,
    centers: np.ndarray,
    chosen: list[str] | None = None,
    z: float = Z95,
    agents: list[int] | None = None,
) -> tuple[pd.DataFrame, dict]:
    """``before``, ``after``: ``(N, S, M)`` own returns per agent; ``centers`` ``(S, 2)``;
    ``chosen``: each agent's deviation by name (none: not named); ``agents``: their indices (none:
    0 to N - 1).

    Returns the per-state table (``CSV_COLUMNS``, agent-major) and the summary: ``agents`` (per
    agent ``agent``, ``deviation``, ``gain``, ``se``, ``ci_low``, ``ci_high``, ``relative_gain``,
    ``v_before``, ``v_after``), ``nashconv`` (``value``, ``ci_low``, ``ci_high``) and ``verdict``.
    """
    before, after = np.asarray(before, np.float64), np.asarray(after, np.float64)
    centers = np.asarray(centers)
    if before.shape != after.shape or before.ndim != 3 or centers.shape != (before.shape[1], 2):
        raise ValueError(
            f"before {before.shape}, after {after.shape}, centers {centers.shape}: need (N, S, M), (N, S, M), (S, 2)"
        )
    ids = list(range(before.shape[0])) if agents is None else list(agents)
    rows, agents = [], []
    for k, i in enumerate(ids):
        mean, se, s = paired_gain(after[k] - before[k], z)
        vb_s, va_s = before[k].mean(axis=1), after[k].mean(axis=1)
        rows.append(
            pd.DataFrame(
                {
                    "x": centers[:, 0].astype(int),
                    "y": centers[:, 1].astype(int),
                    "agent": i,
                    "v_before": vb_s,
                    "v_after": va_s,
                    "gain": mean,
                    "ci_low": mean - z * se,
                    "ci_high": mean + z * se,
                }
            )
        )
        vb = float(vb_s.mean())
        agents.append(
            {
                "agent": i,
                "deviation": None if chosen is None else chosen[k],
                **s,
                "relative_gain": s["gain"] / abs(vb) if vb != 0 else None,
                "v_before": vb,
                "v_after": float(va_s.mean()),
            }
        )
    table = pd.concat(rows, ignore_index=True)[CSV_COLUMNS]
    return table, {"agents": agents, "nashconv": nash_conv(agents), "verdict": verdict(agents)}


def nash_conv(agents: list[dict], level: float = 0.95) -> dict[str, float]:
    """``sum_i max(0, gain_i)`` with its Bonferroni interval (module doc); ``agents`` as in
    ``gap_statistics``'s summary (``gain`` and ``se`` per agent)."""
    n = len(agents)
    z = NormalDist().inv_cdf(1 - (1 - level) / (2 * n))
    lo = sum(max(0.0, a["gain"] - z * a["se"]) for a in agents)
    hi = sum(max(0.0, a["gain"] + z * a["se"]) for a in agents)
    return {
        "value": sum(max(0.0, a["gain"]) for a in agents),
        "ci_low": lo,
        "ci_high": hi,
        "level": level,
        "z_per_agent": z,
    }


def verdict(agents: list[dict]) -> str:
    """In words, only what learned deviations can show: each agent's best deviation found with its
    CI; "not at equilibrium" where one gains significantly (CI above 0). Never an equilibrium
    claim: a deviation not found may still exist."""
    parts = []
    for a in agents:
        rel = "" if a["relative_gain"] is None else f", {100 * a['relative_gain']:.1f}% of |V_{a['agent']}|"
        found = f" ({a['deviation']})" if a.get("deviation") else ""
        parts.append(
            f"agent {a['agent']}: the best deviation found{found} gains {a['gain']:.3f} "
            f"[95% CI {a['ci_low']:.3f}, {a['ci_high']:.3f}]{rel}"
        )
    gainers = [str(a["agent"]) for a in agents if a["ci_low"] > 0]
    if gainers:
        tail = "; ".join(f"agent {g} gains significantly by deviating" for g in gainers)
        tail += ": the MG side is not at equilibrium"
    else:
        tail = (
            "no deviation found gains significantly; a learned best response bounds the gap from below "
            "and cannot show that the MG side is at equilibrium"
        )
    return f"{'; '.join(parts)}. {tail}"
