"""The Nash gap's statistics from paired Monte Carlo returns (pure: arrays in, table and summary out).

For agent i, ``before[i]`` and ``after[i]`` are ``(S, M)`` discounted returns of agent i's own
reward, episode e of state s played with the same random streams before (the run's joint
policy) and after (agent i deviating to its best response), so ``d[s, e] = after - before`` are
paired differences. Normal-approximation 95% intervals (z = 1.96):

- per state: ``gain_s = mean_e d[s, e]``, ``se_s = sd_e(d[s, e]) / sqrt(M)`` (ddof 1),
  CI ``gain_s +- z se_s``;
- over d0 (uniform over S0): ``gain = mean_s gain_s``, ``se = sqrt(sum_s se_s^2) / S``;
- NashConv (Lanctot et al. 2017), the sum of the agents' gains: the same formulas applied to the
  per-episode sums ``D[s, e] = sum_i d_i[s, e]`` (which carries the agents' correlation, the
  ``before`` episodes being the same trajectories for every agent).

``relative_gain = gain / |V_i|`` with ``V_i`` the d0 value before (None when ``V_i = 0``).
A learned best response bounds the true gap from below.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np
import pandas as pd

Z95 = NormalDist().inv_cdf(0.975)  # 1.959964...
CSV_COLUMNS = ["x", "y", "agent", "v_before", "v_after", "gain", "ci_low", "ci_high"]
LOWER_BOUND_NOTE = (
    "Each gain is that of a learned best response (PPO for a finite budget), not of the best one: "
    "it estimates a lower bound on agent i's true gain from deviating, and the NashConv a lower bound "
    "on the true NashConv; an equilibrium verdict holds against the deviations this learner found."
)


def paired_gain(d: np.ndarray, z: float = Z95) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Per-state means and standard errors of paired differences ``d (S, M)``, and their d0 mean
    with its CI (see the module doc)."""
    d = np.asarray(d, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] < 2:
        raise ValueError(f"paired differences of shape {d.shape} are invalid: (S, M) with M >= 2")
    mean = d.mean(axis=1)
    se = d.std(axis=1, ddof=1) / np.sqrt(d.shape[1])
    gain = float(mean.mean())
    se0 = float(np.sqrt((se**2).sum()) / d.shape[0])
    return mean, se, {"gain": gain, "se": se0, "ci_low": gain - z * se0, "ci_high": gain + z * se0}


def gap_statistics(
    before: np.ndarray, after: np.ndarray, centers: np.ndarray, z: float = Z95
) -> tuple[pd.DataFrame, dict]:
    """``before``, ``after``: ``(N, S, M)`` own returns per agent; ``centers`` ``(S, 2)``.

    Returns the per-state table (``CSV_COLUMNS``, agent-major) and the summary: ``agents`` (per
    agent ``agent``, ``gain``, ``se``, ``ci_low``, ``ci_high``, ``relative_gain``, ``v_before``,
    ``v_after``), ``nashconv`` (``value``, ``se``, ``ci_low``, ``ci_high``) and ``verdict``.
    """
    before, after = np.asarray(before, np.float64), np.asarray(after, np.float64)
    centers = np.asarray(centers)
    if before.shape != after.shape or before.ndim != 3 or centers.shape != (before.shape[1], 2):
        raise ValueError(
            f"before {before.shape}, after {after.shape}, centers {centers.shape}: need (N, S, M), (N, S, M), (S, 2)"
        )
    rows, agents = [], []
    for i in range(before.shape[0]):
        mean, se, s = paired_gain(after[i] - before[i], z)
        vb_s, va_s = before[i].mean(axis=1), after[i].mean(axis=1)
        rows.append(pd.DataFrame({
            "x": centers[:, 0].astype(int), "y": centers[:, 1].astype(int), "agent": i,
            "v_before": vb_s, "v_after": va_s, "gain": mean, "ci_low": mean - z * se, "ci_high": mean + z * se,
        }))  # fmt: skip
        vb = float(vb_s.mean())
        agents.append({
            "agent": i, **s, "relative_gain": s["gain"] / abs(vb) if vb != 0 else None,
            "v_before": vb, "v_after": float(va_s.mean()),
        })  # fmt: skip
    _, _, nc = paired_gain((after - before).sum(axis=0), z)
    nashconv = {"value": nc["gain"], "se": nc["se"], "ci_low": nc["ci_low"], "ci_high": nc["ci_high"]}
    table = pd.concat(rows, ignore_index=True)[CSV_COLUMNS]
    return table, {"agents": agents, "nashconv": nashconv, "verdict": verdict(agents)}


def verdict(agents: list[dict]) -> str:
    """In words: which agents gain significantly by deviating (CI above 0), or else the
    epsilon of an epsilon-equilibrium at 95% (the largest upper CI bound, floored at 0)."""
    gainers = [a for a in agents if a["ci_low"] > 0]
    if gainers:
        parts = []
        for a in gainers:
            rel = (
                "" if a["relative_gain"] is None else f", {100 * a['relative_gain']:.1f}% of |V_{a['agent']}|"
            )
            parts.append(
                f"agent {a['agent']} gains {a['gain']:.3f} [95% CI {a['ci_low']:.3f}, {a['ci_high']:.3f}]{rel}"
            )
        return f"{'; '.join(parts)} by deviating: the MG side is not at equilibrium"
    eps = max(0.0, max(a["ci_high"] for a in agents))
    return (
        f"an epsilon-equilibrium with epsilon = {eps:.3f} at 95% (no agent's gain CI lies above 0; "
        "against learned deviations, a lower bound on the true gap)"
    )
