"""Monte Carlo evaluation of joint policies, sPoA/ePoA (paper Sec. IV.B, V.C-V.D), figures and reports.

Modules: ``hoeffding`` (episode counts), ``montecarlo`` (Algorithm 1 in the batched simulator),
``store`` (evaluation folders on disk), ``policies`` (what ``--policy`` names), ``poa`` (sPoA,
ePoA, dPoA, confidence intervals, FDR-controlled critical states, sPoS), ``optimality`` (the MMDP
side against cooperative references), ``nashgap_stats`` (the Nash gap's statistics),
``behaviour`` (Sec. V.C metrics), ``replays`` (seeded episodes kept for the explorer), ``plots``
(figures), and the commands ``evaluate``, ``spoa``, ``report``, ``nashgap``, ``explorer``.
"""

from .hoeffding import hoeffding_episodes, return_range
from .montecarlo import EpisodeStats, evaluate_states
from .poa import PoAResult, compute_poa, spoa_values
from .store import EVAL_FORMAT, EvalData, combine_evaluations, load_evaluation, run_evaluation

__all__ = [
    "EVAL_FORMAT",
    "EpisodeStats",
    "EvalData",
    "PoAResult",
    "combine_evaluations",
    "compute_poa",
    "evaluate_states",
    "hoeffding_episodes",
    "load_evaluation",
    "return_range",
    "run_evaluation",
    "spoa_values",
]
