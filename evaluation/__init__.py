"""Monte Carlo evaluation of joint policies, sPoA/ePoA (paper Sec. IV.B, V.C-V.D), figures and reports.

By job: ``montecarlo`` (the Monte Carlo engine: Algorithm 1, evaluation folders, policies,
replays, Hoeffding), ``poa`` (sPoA, ePoA, dPoA and their intervals, pairing), ``trust`` (the Nash
gap, the MMDP side against cooperative references), ``states`` (sPoA at states sampled
mid-fire), ``predictor`` (the learned sPoA predictor), ``report`` (Table 3, figures, sections,
the explorer); ``scheduling`` is the protocol that runs their pieces of work. This face exports
the few names most callers need.
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> module: imported on first use, so that importing the package (the main job's
# command-line parsing) does not load torch and pandas
_EXPORTS = {
    "hoeffding_episodes": "montecarlo.hoeffding",
    "return_range": "montecarlo.hoeffding",
    "EpisodeStats": "montecarlo.episodes",
    "evaluate_states": "montecarlo.episodes",
    "PoAResult": "poa.metrics",
    "compute_poa": "poa.metrics",
    "spoa_values": "poa.metrics",
    "EVAL_FORMAT": "montecarlo.store",
    "EvalData": "montecarlo.store",
    "combine_evaluations": "montecarlo.store",
    "load_evaluation": "montecarlo.store",
    "run_evaluation": "montecarlo.store",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
