"""Monte Carlo evaluation of joint policies, sPoA/ePoA (paper Sec. IV.B, V.C-V.D), figures and reports.

Modules: ``hoeffding`` (episode counts), ``montecarlo`` (Algorithm 1 in the batched simulator),
``store`` (evaluation folders on disk), ``policies`` (what ``--policy`` names), ``poa`` (sPoA,
ePoA, dPoA, confidence intervals, FDR-controlled critical states, sPoS), ``optimality`` (the MMDP
side against cooperative references), ``nashgap_stats`` (the Nash gap's statistics),
``behaviour`` (Sec. V.C metrics), ``replays`` (seeded episodes kept for the explorer), ``plots``
(figures), and the commands ``evaluate``, ``spoa``, ``report``, ``nashgap``, ``explorer``.
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> module: imported on first use, so that ``from evaluation import nashgap`` (the main job's
# command-line parsing) does not load torch and pandas through montecarlo and poa
_EXPORTS = {
    "hoeffding_episodes": "hoeffding",
    "return_range": "hoeffding",
    "EpisodeStats": "montecarlo",
    "evaluate_states": "montecarlo",
    "PoAResult": "poa",
    "compute_poa": "poa",
    "spoa_values": "poa",
    "EVAL_FORMAT": "store",
    "EvalData": "store",
    "combine_evaluations": "store",
    "load_evaluation": "store",
    "run_evaluation": "store",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
